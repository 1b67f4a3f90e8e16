"""rv-rig: the command line on top of the packages (orchestration that needs the simulator and the analysis)."""
