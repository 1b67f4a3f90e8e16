"""Kinematics of an RV-type reducer from its four tooth counts: the ratio and the characteristic frequencies.

Part of the contract because both the simulator and the analysis of real rig data need it (to label spectral peaks),
and the analysis must not depend on the simulator.

i = 1 + (z_planet / z_sun) * z_pin / (z_pin - z_cycloid)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


def ratio_from_teeth(z_sun: int, z_planet: int, z_pin: int, z_cycloid: int) -> float:
    """i = 1 + (z_planet/z_sun) * z_pin/(z_pin - z_cycloid)."""
    return 1.0 + (z_planet / z_sun) * z_pin / (z_pin - z_cycloid)


@dataclass(frozen=True)
class CharacteristicFrequencies:
    """Characteristic frequencies in Hz at a given input speed (magnitudes); `orders`: in orders of the output
    revolution. teeth: (z_sun, z_planet, z_pin, z_cycloid)."""

    input_rpm: float
    ratio: float
    teeth: tuple[int, int, int, int]
    input_shaft_hz: float
    output_hz: float
    crank_rotation_hz: float
    first_stage_mesh_hz: float
    second_stage_mesh_hz: float
    pin_pass_hz: float

    def frequencies_hz(self) -> dict[str, float]:
        d = asdict(self)
        return {k: d[k] for k in ("input_shaft_hz", "output_hz", "crank_rotation_hz", "first_stage_mesh_hz",
                                  "second_stage_mesh_hz", "pin_pass_hz")}

    def orders(self) -> dict[str, float]:
        """Each frequency in orders of the output revolution: the same at every speed, 0 rpm too (the frequencies
        with the output at one revolution per second; dividing by the output's frequency failed at 0 rpm)."""
        return characteristic_frequencies_from_teeth(*self.teeth, 60.0 * self.ratio).frequencies_hz()


def characteristic_frequencies_from_teeth(z_sun: int, z_planet: int, z_pin: int, z_cycloid: int, input_rpm: float
                                          ) -> CharacteristicFrequencies:
    """Input shaft, output, crank rotation relative to the carrier, first-stage mesh, second-stage (cycloid-pin or
    PRVT) mesh, pin pass. Seed 002 Table 4 at 1215 rpm: 20.25, 0.25, 10, 320, 390, 400 Hz."""
    i = ratio_from_teeth(z_sun, z_planet, z_pin, z_cycloid)
    f_in = abs(input_rpm) / 60.0
    f_out = f_in / i
    f_crank = (f_in - f_out) * z_sun / z_planet
    return CharacteristicFrequencies(float(input_rpm), i, (z_sun, z_planet, z_pin, z_cycloid), f_in, f_out, f_crank,
                                     z_sun * (f_in - f_out), z_cycloid * f_crank, z_pin * f_crank)
