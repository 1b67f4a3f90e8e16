"""Unit conversions used at the edges (CLI, reports, YAML). Everything inside the code is SI."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Union

if TYPE_CHECKING:
    import numpy as np

# a float or a numpy array of them: each conversion works elementwise and returns the same kind
Real = Union[float, "np.ndarray"]

RAD_PER_ARCMIN: float = math.pi / (180.0 * 60.0)
RAD_PER_ARCSEC: float = math.pi / (180.0 * 3600.0)
RAD_PER_DEG: float = math.pi / 180.0
RAD_S_PER_RPM: float = 2.0 * math.pi / 60.0
STANDARD_GRAVITY_M_S2: float = 9.80665
ZERO_CELSIUS_K: float = 273.15


def rad_to_arcmin(angle_rad: Real) -> Real:
    """Angle in rad -> arcmin (works on floats and numpy arrays)."""
    return angle_rad / RAD_PER_ARCMIN


def rad_to_arcsec(angle_rad: Real) -> Real:
    """Angle in rad -> arcsec."""
    return angle_rad / RAD_PER_ARCSEC


def rpm_to_rad_s(speed_rpm: Real) -> Real:
    """Speed in rpm -> rad/s."""
    return speed_rpm * RAD_S_PER_RPM


def rad_s_to_rpm(speed_rad_s: Real) -> Real:
    """Speed in rad/s -> rpm."""
    return speed_rad_s / RAD_S_PER_RPM


def nm_per_rad_to_nm_per_arcmin(stiffness_nm_per_rad: Real) -> Real:
    """Torsional stiffness Nm/rad -> Nm/arcmin."""
    return stiffness_nm_per_rad * RAD_PER_ARCMIN


def celsius_to_kelvin(temperature_c: Real) -> Real:
    """Temperature in degrees Celsius -> K."""
    return temperature_c + ZERO_CELSIUS_K


def kelvin_to_celsius(temperature_k: Real) -> Real:
    """Temperature in K -> degrees Celsius."""
    return temperature_k - ZERO_CELSIUS_K


def m_s2_to_g(accel_m_s2: Real) -> Real:
    """Acceleration m/s^2 -> g (standard gravity)."""
    return accel_m_s2 / STANDARD_GRAVITY_M_S2
