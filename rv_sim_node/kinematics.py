"""Exact kinematics of RV and PRVT reducers: ratio and characteristic frequencies.

i = 1 + (z_planet / z_sun) * z_pin / (z_pin - z_cycloid)

(for the PRVT of seed 000: z1, z2, z5, z4 in place of z_sun, z_planet, z_pin, z_cycloid).

Seed 002 states i1 = 3, i2 = 40 and "i = 3 x 40 = 120", then a rated ratio of 81 "due to additional constraints".
That is wrong: the carrier is the output of both stages at once (the cranks turn in it), so the stages do not simply
multiply. With the carrier as output and the pin housing fixed, the crank turns relative to the carrier by
-(z_sun/z_planet)(theta_in - theta_out), and the disc, which keeps the carrier's orientation, rolls on the fixed pins:
z_cycloid * phi_crank = z_pin * (phi_crank + theta_out). Eliminating phi_crank gives the formula above, = 81 for
z 16/32/39/40, which is seed 002 Table 1's rated ratio and reproduces its Table 4 frequencies exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

from rv_msgs_py.kinematics import (  # noqa: F401  (re-exported)
    CharacteristicFrequencies,
    characteristic_frequencies_from_teeth,
    ratio_from_teeth,
)

from rv_sim_node.params.reducer import CycloidStage, Reducer


@dataclass(frozen=True)
class StageTeeth:
    """The four tooth counts that fix the kinematics."""

    z_sun: int
    z_planet: int
    z_pin: int
    z_cycloid: int

    def as_tuple(self) -> tuple[int, int, int, int]:
        """(z_sun, z_planet, z_pin, z_cycloid): the order of ratio_from_teeth and rv_analysis's ReducerInfo.teeth."""
        return (self.z_sun, self.z_planet, self.z_pin, self.z_cycloid)


def stage_teeth(reducer: Reducer) -> StageTeeth:
    """Tooth counts of either reducer type."""
    s2 = reducer.second_stage
    if isinstance(s2, CycloidStage):
        return StageTeeth(reducer.first_stage.z_sun, reducer.first_stage.z_planet, s2.z_pin, s2.z_cycloid)
    return StageTeeth(reducer.first_stage.z_sun, reducer.first_stage.z_planet, s2.z5, s2.z4)


def reduction_ratio(reducer: Reducer) -> float:
    """Exact reduction ratio of a reducer."""
    return ratio_from_teeth(*stage_teeth(reducer).as_tuple())


def characteristic_frequencies(reducer: Reducer, input_rpm: float) -> CharacteristicFrequencies:
    """Input shaft, output, crank rotation relative to the carrier, first-stage mesh, cycloid-pin (or PRVT) mesh,
    pin pass. Seed 002 Table 4 at 1215 rpm: 20.25, 0.25, 10, 320, 390, 400 Hz."""
    return characteristic_frequencies_from_teeth(*stage_teeth(reducer).as_tuple(), input_rpm)
