"""Efficiency from the flange torques and shaft speeds, and input/output speed ripple."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rv_analysis.results import Result, invalid
from rv_analysis.signals import DEFAULT_TARE_BAND


@dataclass
class EfficiencyResult(Result):
    efficiency: float = math.nan  # mean power out of the reducer / mean power into it (see back_driven)
    back_driven: bool = False  # power flows from the load to the drive: efficiency = input power / output power
    input_power_w: float = math.nan
    output_power_w: float = math.nan
    input_speed_rpm: float = math.nan
    output_speed_rpm: float = math.nan
    input_speed_ripple: float = math.nan  # peak-to-peak / |mean|
    output_speed_ripple: float = math.nan
    input_torque_mean_nm: float = math.nan  # the flange torques' means over the window, N.m
    output_torque_mean_nm: float = math.nan
    # at no load (|T_out| within 2 % of rated, where the rating is given): the input torque along the input's
    # turning, N.m, the catalogues' "no-load running torque"; the efficiency is then not a figure (NaN, valid False)
    no_load_running_torque_nm: float = math.nan
    # the case thermometer's mean over the result's span (the temperature stream, where the data has one), degrees C
    case_temperature_c: float = math.nan


def efficiency_figures(t_s: np.ndarray, theta_in_rad: np.ndarray, theta_out_rad: np.ndarray, torque_in_nm: np.ndarray,
                       torque_out_nm: np.ndarray, min_input_rpm: float = 1.0, rated_torque_nm: float | None = None
                       ) -> EfficiencyResult:
    """Speeds by central differences of the encoder angles; powers T w; efficiency = P_out / P_in (the load's torque
    is positive when it brakes, so P_out = T_out w_out is the power delivered to the load). When both powers are
    negative the load drives the reducer (a lowering axis, a load machine motoring): it is back-driven, and its
    efficiency is the power that reaches the drive over the power the load puts in, P_in / P_out.

    With rated_torque_nm (N.m) given, an output torque whose mean is within DEFAULT_TARE_BAND of it is no load: no
    output power to speak of (its ratio to the input power is the load's speed ripple, not an efficiency: rv40e_class
    unloaded gave -0.0009 to 0.002), so the efficiency is NaN and the input torque along the input's turning is the
    no-load running torque."""
    t = np.asarray(t_s, float)
    units = {"input_power_w": "W", "output_power_w": "W", "input_speed_rpm": "rpm", "output_speed_rpm": "rpm",
             "efficiency": "1", "input_speed_ripple": "1", "output_speed_ripple": "1", "input_torque_mean_nm": "N.m",
             "output_torque_mean_nm": "N.m", "no_load_running_torque_nm": "N.m", "case_temperature_c": "C"}
    arrays = [np.asarray(x, float) for x in (theta_in_rad, theta_out_rad, torque_in_nm, torque_out_nm)]
    if len(t) < 3:
        return invalid(EfficiencyResult, "fewer than 3 samples", units=units)
    if not all(np.all(np.isfinite(x)) for x in arrays):
        return invalid(EfficiencyResult, "NaN samples", float(t[0]), float(t[-1]), units=units)
    w_in = np.gradient(arrays[0], t)
    w_out = np.gradient(arrays[1], t)
    p_in = float(np.mean(arrays[2] * w_in))
    p_out = float(np.mean(arrays[3] * w_out))
    rpm = 60.0 / (2.0 * math.pi)
    win, wout = float(np.mean(w_in)), float(np.mean(w_out))
    if abs(win) * rpm < min_input_rpm:
        return invalid(EfficiencyResult, f"input turning at {win * rpm:.3g} rpm: no efficiency without rotation",
                       float(t[0]), float(t[-1]), units=units, input_speed_rpm=win * rpm, output_speed_rpm=wout * rpm)
    back = p_in < 0.0 and p_out < 0.0
    if back:
        eff = p_in / p_out if abs(p_out) > 1e-9 else math.nan
    else:
        eff = p_out / p_in if abs(p_in) > 1e-9 else math.nan
    res = EfficiencyResult(t_start_s=float(t[0]), t_end_s=float(t[-1]), units=units, efficiency=eff,
                            back_driven=back, input_power_w=p_in, output_power_w=p_out, input_speed_rpm=win * rpm,
                            output_speed_rpm=wout * rpm,
                            input_speed_ripple=float(np.ptp(w_in) / abs(win)) if abs(win) > 1e-9 else math.nan,
                            output_speed_ripple=float(np.ptp(w_out) / abs(wout)) if abs(wout) > 1e-9 else math.nan,
                            input_torque_mean_nm=float(np.mean(arrays[2])),
                            output_torque_mean_nm=float(np.mean(arrays[3])),
                            valid=math.isfinite(eff),
                            reason=("no input power" if not math.isfinite(eff) else
                                    "back-driven: the load drives the reducer, efficiency = input / output power"
                                    if back else ""))
    if (rated_torque_nm is not None and math.isfinite(rated_torque_nm) and rated_torque_nm > 0.0
            and abs(res.output_torque_mean_nm) <= DEFAULT_TARE_BAND * rated_torque_nm):
        res.no_load_running_torque_nm = res.input_torque_mean_nm * math.copysign(1.0, res.input_speed_rpm)
        res.efficiency, res.valid = math.nan, False
        res.reason = (f"no load (output torque {res.output_torque_mean_nm:.3g} N.m, within {DEFAULT_TARE_BAND:.0%} "
                      f"of rated): no efficiency; the input torque {res.no_load_running_torque_nm:.4g} N.m at "
                      f"{res.input_speed_rpm:.5g} rpm is the no-load running torque")
    return res
