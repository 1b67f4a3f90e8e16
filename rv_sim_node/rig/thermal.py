"""The reducer's heat balance on the rig: one lumped thermal mass (housing, gears and lubricant at one case
temperature) warmed by the friction's heat and cooled to the room through one thermal resistance,

    C dT/dt = P(t) - (T - T_ambient) / R,

C the heat capacity (J/K), R the resistance from the case to the room (K/W: 1 / (h A) for a surface A cooled with a
film coefficient h, natural convection and radiation together ~10-15 W/(m2 K) at a reducer's size). Its time
constant R C is minutes to an hour, its rise at steady heat P is P R. The oil's viscosity follows the temperature
(params.Friction, Walther's equation), and with it Palmgren's moment in the bearings: the loop a catalogue's
efficiency-against-temperature curve and a running-in test show.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class CaseThermal:
    """The lumped case: heat capacity (J/K), thermal resistance to the room (K/W), the room's temperature (K)."""

    capacity_j_k: float
    resistance_k_w: float
    ambient_k: float

    @property
    def time_constant_s(self) -> float:
        return self.capacity_j_k * self.resistance_k_w

    def steady_temperature_k(self, heat_w: float) -> float:
        """The temperature the case settles at under a constant heat_w (W)."""
        return self.ambient_k + heat_w * self.resistance_k_w

    def temperature_after_k(self, temperature_k: float, heat_w: float, dt_s: float) -> float:
        """The case temperature (K) dt_s after temperature_k under a constant heat_w over that time: the exact
        solution T_inf + (T - T_inf) exp(-dt / (R C)), T_inf = steady_temperature_k(heat_w), so that a step of any
        length is stable and a run's temperature does not depend on how it was cut into blocks (to roundoff)."""
        t_inf = self.steady_temperature_k(heat_w)
        return t_inf + (temperature_k - t_inf) * math.exp(-dt_s / self.time_constant_s)
