"""Definitions of the quantities a reducer rig reports, shared by the simulator and the analysis.

Sign conventions (the rig's contract):
- Angles are the accumulated (multi-turn) shaft angles in rad, positive in the input's driving direction; the output
  of an RV reducer turns the same way as its input, so theta_out ~ theta_in / i.
- twist = theta_in / i - theta_out (rad, at the output): positive when the output lags, i.e. under a positive
  (braking) load torque.
- TE = theta_out - theta_in / i (rad, at the output), seed 002's Delta E; TE = -twist.
- Dynamic torsional stiffness, seed 000 eq. (8): K = i * T / (theta_in - i * theta_out) = T / twist.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def transmission_error_rad(theta_in_rad: ArrayLike, theta_out_rad: ArrayLike, ratio: float) -> np.ndarray:
    """TE = theta_out - theta_in / i (seed 002), rad at the output."""
    return np.asarray(theta_out_rad) - np.asarray(theta_in_rad) / ratio


def twist_rad(theta_in_rad: ArrayLike, theta_out_rad: ArrayLike, ratio: float) -> np.ndarray:
    """Torsional twist at the output, theta_in / i - theta_out (rad)."""
    return np.asarray(theta_in_rad) / ratio - np.asarray(theta_out_rad)


def dynamic_torsional_stiffness_nm_per_rad(torque_out_nm: ArrayLike, theta_in_rad: ArrayLike, theta_out_rad: ArrayLike,
                                           ratio: float) -> np.ndarray:
    """Seed 000 eq. (8): K = i*T / (theta_in - i*theta_out), in Nm/rad.

    Samples with (numerically) zero twist give NaN rather than inf, so that a caller's NaN handling marks them.
    """
    torque = np.asarray(torque_out_nm, dtype=float)
    denom = np.asarray(theta_in_rad, dtype=float) - ratio * np.asarray(theta_out_rad, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = ratio * torque / denom
    return np.where(np.abs(denom) > 1e-15, k, np.nan)
