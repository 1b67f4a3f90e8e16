"""What the analysis needs to know of a simulated reducer (rv_analysis.figures.ReducerInfo), from its parameters.

It sits here, above both packages, since rv_analysis never imports rv_sim_node (it runs on real rig data too)."""

from __future__ import annotations

from rv_analysis.figures import ReducerInfo
from rv_sim_node.kinematics import reduction_ratio, stage_teeth
from rv_sim_node.params.reducer import Reducer


def reducer_info(reducer: Reducer) -> ReducerInfo:
    """The reducer's exact ratio, rated torque (N.m) and tooth counts (for the spectra's line labels)."""
    return ReducerInfo(reduction_ratio(reducer), reducer.rated.torque_nm, stage_teeth(reducer).as_tuple())
