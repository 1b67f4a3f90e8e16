"""Typed, validated parameters: the reducer description and the presets shipped with the code."""

from rv_sim_node.params.errors import ParameterError, Problem
from rv_sim_node.params.reducer import Reducer, list_presets, load_reducer, preset_path

__all__ = ["ParameterError", "Problem", "Reducer", "load_reducer", "list_presets", "preset_path"]
