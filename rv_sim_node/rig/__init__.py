"""The virtual rig: drive and load machines with their controllers, test programs, sensors. No rclpy here."""

from rv_sim_node.rig.config import RigConfig, default_rig_config, load_rig_config
from rv_sim_node.rig.program import Program, list_programs, load_program
from rv_sim_node.rig.rig import Rig, RigRun

__all__ = ["RigConfig", "default_rig_config", "load_rig_config", "Program", "list_programs", "load_program", "Rig",
           "RigRun"]
