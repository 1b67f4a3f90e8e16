"""Transmission error TE = theta_out - theta_in / i (seed 002): peak-to-peak and RMS in arcsec, spectrum against
frequency and against orders of the output revolution, peaks labelled by the reducer's characteristic frequencies."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rv_analysis.results import Result, invalid
from rv_analysis.spectra import Peak, amplitude_spectrum, find_peaks, order_spectrum
from rv_msgs_py.definitions import transmission_error_rad
from rv_msgs_py.units import RAD_PER_ARCSEC


@dataclass
class TEResult(Result):
    peak_to_peak_arcsec: float = math.nan
    rms_arcsec: float = math.nan  # about the mean
    mean_arcsec: float = math.nan
    output_speed_rpm: float = math.nan
    freq_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    spectrum_arcsec: np.ndarray = field(default_factory=lambda: np.zeros(0))
    orders: np.ndarray = field(default_factory=lambda: np.zeros(0))
    order_spectrum_arcsec: np.ndarray = field(default_factory=lambda: np.zeros(0))
    peaks: list[Peak] = field(default_factory=list)
    order_peaks: list[Peak] = field(default_factory=list)


# TE is the output's deviation from the ideal kinematics as the shafts turn: over a stretch at rest it is only the
# constant twist and the noise about it. A quarter input revolution holds 4 first-stage mesh cycles of a 16-tooth sun.
MIN_INPUT_TURN_RAD = 0.5 * math.pi


def transmission_error(t_s: np.ndarray, theta_in_rad: np.ndarray, theta_out_rad: np.ndarray, ratio: float,
                       characteristic_hz: dict[str, float] | None = None, n_peaks: int = 10) -> TEResult:
    """TE figures over the given samples (equally spaced in time), invalid when the input turns less than a quarter
    revolution over them. The order spectrum is computed when the output turns by at least a quarter revolution
    (resampled to a uniform output-angle grid)."""
    t = np.asarray(t_s, float)
    units = {"peak_to_peak_arcsec": "arcsec", "rms_arcsec": "arcsec", "mean_arcsec": "arcsec",
             "output_speed_rpm": "rpm", "spectrum_arcsec": "arcsec (amplitude)",
             "order_spectrum_arcsec": "arcsec (amplitude)"}
    if len(t) < 8:
        return invalid(TEResult, "fewer than 8 samples", *(t[[0, -1]] if len(t) else (math.nan, math.nan)),
                       units=units)
    te = transmission_error_rad(theta_in_rad, theta_out_rad, ratio) / RAD_PER_ARCSEC
    if not np.all(np.isfinite(te)):
        return invalid(TEResult, f"{int(np.sum(~np.isfinite(te)))} NaN sample(s)", float(t[0]), float(t[-1]),
                       units=units)
    in_span = float(np.asarray(theta_in_rad)[-1] - np.asarray(theta_in_rad)[0])
    if abs(in_span) < MIN_INPUT_TURN_RAD:
        return invalid(TEResult, f"the input turns {math.degrees(in_span):.3g} deg over the samples: TE needs the "
                                 f"shafts turning (at least {math.degrees(MIN_INPUT_TURN_RAD):g} deg of input); at "
                                 "rest it would be the twist's noise", float(t[0]), float(t[-1]), units=units)
    fs = (len(t) - 1) / (t[-1] - t[0])
    f, amp = amplitude_spectrum(te, fs)
    out_span = float(np.asarray(theta_out_rad)[-1] - np.asarray(theta_out_rad)[0])
    w_out = out_span / (t[-1] - t[0])
    chars = characteristic_hz or {}
    res = TEResult(t_start_s=float(t[0]), t_end_s=float(t[-1]), units=units, peak_to_peak_arcsec=float(np.ptp(te)),
                   rms_arcsec=float(np.std(te)), mean_arcsec=float(np.mean(te)),
                   output_speed_rpm=w_out * 60.0 / (2.0 * math.pi), freq_hz=f, spectrum_arcsec=amp,
                   peaks=find_peaks(f, amp, chars, n_peaks, f_min=0.5 * f[1] if len(f) > 1 else 0.0))
    if abs(out_span) >= 0.5 * math.pi:
        o, oamp = order_spectrum(te, np.asarray(theta_out_rad, float))
        res.orders, res.order_spectrum_arcsec = o, oamp
        f_out = abs(w_out) / (2.0 * math.pi)
        ochars = {k: v / f_out for k, v in chars.items()} if f_out > 0 else {}
        res.order_peaks = find_peaks(o, oamp, ochars, n_peaks, f_min=0.5)
    return res
