"""Dynamics core: element library, assembly, compiled stepping kernel, modal analysis. No rclpy here."""

from rv_sim_node.dynamics.assembly import Fidelity, Model, build_model
from rv_sim_node.dynamics.integrator import SimulationDiverged, Simulator, SteadyCase

__all__ = ["Fidelity", "Model", "build_model", "SimulationDiverged", "Simulator", "SteadyCase"]
