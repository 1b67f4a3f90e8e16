"""rv_analysis: the figures a reducer test rig reports, from sample blocks - live (streaming) and offline alike.

Depends on rv_msgs_py and numpy/scipy only (never on rv_sim_node): it runs on real rig data with no simulator.
"""
