"""The reducer's heat balance on the rig. By default one lumped thermal mass (housing, gears and lubricant at one case
temperature) warmed by the friction's heat and cooled to the room through one thermal resistance,

    C dT/dt = P(t) - (T - T_ambient) / R,

C the heat capacity (J/K), R the resistance from the case to the room (K/W: 1 / (h A) for a surface A cooled with a
film coefficient h, natural convection and radiation together ~10-15 W/(m2 K) at a reducer's size). Its time
constant R C is minutes to an hour, its rise at steady heat P is P R.

Where the housing also gives the lubricant's own heat capacity C_l and its resistance to the case R_l (the oil, the
bearings and gears it wets: where the friction's heat is made), the balance has two nodes,

    C_l dT_l/dt = P(t) - (T_l - T) / R_l,
    C   dT/dt   = (T_l - T) / R_l - (T - T_ambient) / R,

the case thermometer reads T, and the oil runs P R_l warmer than the case at steady heat. Either way the oil's
viscosity follows the lubricant's temperature (params.Friction, Walther's equation), and with it Palmgren's moment in
the bearings: the loop a catalogue's efficiency-against-temperature curve and a running-in test show.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg


@dataclass(frozen=True)
class CaseThermal:
    """The heat balance: the case's heat capacity (J/K), its thermal resistance to the room (K/W), the room's
    temperature (K), and optionally the lubricant's node: its heat capacity (J/K) and resistance to the case (K/W),
    both or neither (params.reducer.Housing checks that)."""

    capacity_j_k: float
    resistance_k_w: float
    ambient_k: float
    lubricant_capacity_j_k: float | None = None
    lubricant_resistance_k_w: float | None = None
    # the two-node system's modes: x(t) = x_inf + S^-1/2 U exp(-lambda t) U^T S^1/2 (x0 - x_inf), S the capacities
    _modes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False,
                                                                      compare=False)

    def __post_init__(self) -> None:
        if (self.lubricant_capacity_j_k is None) != (self.lubricant_resistance_k_w is None):
            raise ValueError("the lubricant's node takes both its heat capacity and its resistance to the case")
        if self.two_nodes:
            g_l, g = 1.0 / self.lubricant_resistance_k_w, 1.0 / self.resistance_k_w
            conductance = np.array([[g_l, -g_l], [-g_l, g_l + g]])  # W/K, symmetric positive definite
            root_c = np.sqrt([self.lubricant_capacity_j_k, self.capacity_j_k])
            rates, shapes = scipy.linalg.eigh(conductance / np.outer(root_c, root_c))  # 1/s, both > 0
            object.__setattr__(self, "_modes", (rates, shapes, root_c))

    @property
    def two_nodes(self) -> bool:
        """Whether the lubricant has a node of its own (else it is at the case temperature)."""
        return self.lubricant_capacity_j_k is not None

    @property
    def time_constant_s(self) -> float:
        """The case's R C; with the lubricant's node, the slower of the two modes' time constants."""
        if not self.two_nodes:
            return self.capacity_j_k * self.resistance_k_w
        assert self._modes is not None
        return 1.0 / float(self._modes[0][0])

    def steady_temperature_k(self, heat_w: float) -> float:
        """The temperature the case settles at under a constant heat_w (W)."""
        return self.ambient_k + heat_w * self.resistance_k_w

    def steady_lubricant_temperature_k(self, heat_w: float) -> float:
        """The temperature the lubricant settles at under a constant heat_w (W): the case's, plus P R_l."""
        return self.steady_temperature_k(heat_w) + heat_w * (self.lubricant_resistance_k_w or 0.0)

    def temperature_after_k(self, temperature_k: float, heat_w: float, dt_s: float) -> float:
        """One node: the case temperature (K) dt_s after temperature_k under a constant heat_w over that time: the
        exact solution T_inf + (T - T_inf) exp(-dt / (R C)), T_inf = steady_temperature_k(heat_w), so that a step of
        any length is stable and a run's temperature does not depend on how it was cut into blocks (to roundoff)."""
        t_inf = self.steady_temperature_k(heat_w)
        return t_inf + (temperature_k - t_inf) * math.exp(-dt_s / (self.capacity_j_k * self.resistance_k_w))

    def temperatures_after_k(self, lubricant_k: float, case_k: float, heat_w: float,
                             dt_s: float) -> tuple[float, float]:
        """The lubricant's and the case's temperatures (K) dt_s after (lubricant_k, case_k) under a constant heat_w,
        the heat made in the lubricant's node: the exact solution of the linear system over the step, as
        temperature_after_k's (one node: both the case's)."""
        if not self.two_nodes:
            t = self.temperature_after_k(case_k, heat_w, dt_s)
            return t, t
        assert self._modes is not None
        rates, shapes, root_c = self._modes
        x_inf = np.array([self.steady_lubricant_temperature_k(heat_w), self.steady_temperature_k(heat_w)])
        y = shapes.T @ (root_c * (np.array([lubricant_k, case_k]) - x_inf))
        x = x_inf + (shapes @ (np.exp(-rates * dt_s) * y)) / root_c
        return float(x[0]), float(x[1])
