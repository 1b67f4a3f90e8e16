"""Housing vibration: band-limited acceleration RMS (m/s^2 and g), peak, crest factor, kurtosis, velocity RMS over
10-1000 Hz (mm/s) with its ISO 10816 / 20816 zone, Welch spectrum with kinematic peak labels, order spectrum
against the input shaft angle."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.fft
import scipy.stats

from rv_analysis.results import Result, invalid
from rv_analysis.spectra import Peak, find_peaks, order_spectrum, require_sample_rate, welch_psd
from rv_msgs_py.units import STANDARD_GRAVITY_M_S2

# ISO 10816-1 class I (small machines up to 15 kW, the size of a reducer bench): zone boundaries A/B, B/C, C/D in
# mm/s RMS over 10-1000 Hz. Other classes (ISO 10816-3 / 20816-3 groups) can be passed as iso_limits_mm_s.
ISO_10816_CLASS_I_MM_S = (0.71, 1.8, 4.5)


def iso_zone(velocity_rms_mm_s: float, limits: tuple[float, float, float] = ISO_10816_CLASS_I_MM_S) -> str:
    if not math.isfinite(velocity_rms_mm_s):
        return ""
    for zone, lim in zip("ABC", limits):
        if velocity_rms_mm_s <= lim:
            return zone
    return "D"


def _bandpass(x: np.ndarray, fs: float, lo: float, hi: float) -> np.ndarray:
    """Band-limit to [lo, hi] Hz in the frequency domain (zero phase, no start-up transient of a recursive filter:
    an RMS over the window is then exactly the RMS of the in-band content)."""
    n = x.shape[0]
    spec = scipy.fft.rfft(x - x.mean(axis=0), axis=0)
    f = scipy.fft.rfftfreq(n, 1.0 / fs)
    spec[(f < lo) | (f > hi)] = 0.0
    return scipy.fft.irfft(spec, n=n, axis=0)


def velocity_from_acceleration(a: np.ndarray, fs: float, lo: float, hi: float) -> np.ndarray:
    """Velocity in the band [lo, hi] Hz by integration in the frequency domain (a / (j omega), band-limited)."""
    require_sample_rate(fs)
    n = a.shape[0]
    spec = scipy.fft.rfft(a - a.mean(axis=0), axis=0)
    f = scipy.fft.rfftfreq(n, 1.0 / fs)
    band = (f >= lo) & (f <= hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(band, 1.0 / (2j * math.pi * f), 0.0)
    return scipy.fft.irfft(spec * gain[:, None], n=n, axis=0)


@dataclass
class VibrationResult(Result):
    band_hz: tuple[float, float] = (math.nan, math.nan)
    rms_m_s2: float = math.nan  # vector RMS over the axes
    rms_g: float = math.nan
    axis_rms_m_s2: list[float] = field(default_factory=list)
    peak_m_s2: float = math.nan
    peak_g: float = math.nan
    crest_factor: float = math.nan
    kurtosis: float = math.nan  # Pearson (3 for Gaussian) of the strongest axis
    velocity_rms_mm_s: float = math.nan
    iso_zone: str = ""
    freq_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    psd_m2_s4_per_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    peaks: list[Peak] = field(default_factory=list)
    orders: np.ndarray = field(default_factory=lambda: np.zeros(0))
    order_spectrum_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(0))


def vibration_figures(accel_m_s2: np.ndarray, fs: float, t0_s: float = 0.0,
                      band_hz: tuple[float, float] = (10.0, 10000.0),
                      velocity_band_hz: tuple[float, float] = (10.0, 1000.0),
                      iso_limits_mm_s: tuple[float, float, float] = ISO_10816_CLASS_I_MM_S,
                      characteristic_hz: dict[str, float] | None = None, input_angle_rad: np.ndarray | None = None,
                      n_peaks: int = 10) -> VibrationResult:
    """Figures of one or more acceleration axes (columns) sampled at fs. input_angle_rad (same samples) adds the
    order spectrum of the strongest axis against the input shaft."""
    require_sample_rate(fs)
    a = np.asarray(accel_m_s2, float)
    if a.ndim == 1:
        a = a[:, None]
    n = a.shape[0]
    t1 = t0_s + (n - 1) / fs if n else math.nan
    units = {"rms_m_s2": "m/s^2", "rms_g": "g", "peak_m_s2": "m/s^2", "peak_g": "g", "velocity_rms_mm_s": "mm/s",
             "psd_m2_s4_per_hz": "(m/s^2)^2/Hz", "band_hz": "Hz"}
    if n < 64:
        return invalid(VibrationResult, "fewer than 64 samples", t0_s, t1, units=units)
    if not np.all(np.isfinite(a)):
        return invalid(VibrationResult, f"{int(np.sum(~np.all(np.isfinite(a), axis=1)))} NaN sample(s)", t0_s, t1,
                       units=units)
    # the band-pass and the integration are FFTs of the whole record: a live window holds one sample more than its
    # length (25601 at 25.6 kHz, a prime: 12 ms an FFT against 0.6 ms for 25600), so the oldest samples that keep a
    # fast length go, where they are at most 0.1 % of the record
    m = int(scipy.fft.prev_fast_len(n, real=True))
    if m < n and n - m <= max(1, n // 1000):
        a = a[n - m:]
        input_angle_rad = input_angle_rad[n - m:] if input_angle_rad is not None else None
        t0_s += (n - m) / fs
    ab = _bandpass(a, fs, *band_hz)
    axis_rms = np.sqrt(np.mean(ab ** 2, axis=0))
    rms = float(np.sqrt(np.sum(axis_rms ** 2)))
    mag = np.sqrt(np.sum(ab ** 2, axis=1))
    peak = float(np.max(mag))
    strongest = int(np.argmax(axis_rms))
    vel = velocity_from_acceleration(a, fs, *velocity_band_hz) * 1e3
    v_rms = float(np.sqrt(np.sum(np.mean(vel ** 2, axis=0))))
    f, psd = welch_psd(a[:, strongest], fs)
    res = VibrationResult(t_start_s=t0_s, t_end_s=t1, units=units, band_hz=tuple(band_hz), rms_m_s2=rms,
                          rms_g=rms / STANDARD_GRAVITY_M_S2, axis_rms_m_s2=axis_rms.tolist(), peak_m_s2=peak,
                          peak_g=peak / STANDARD_GRAVITY_M_S2, crest_factor=peak / rms if rms > 0 else math.nan,
                          kurtosis=float(scipy.stats.kurtosis(ab[:, strongest], fisher=False)),
                          velocity_rms_mm_s=v_rms, iso_zone=iso_zone(v_rms, iso_limits_mm_s), freq_hz=f,
                          psd_m2_s4_per_hz=psd, peaks=find_peaks(f, np.sqrt(psd), characteristic_hz, n_peaks,
                                                                  f_min=band_hz[0]))
    if input_angle_rad is not None and abs(input_angle_rad[-1] - input_angle_rad[0]) > 4 * math.pi:
        res.orders, res.order_spectrum_m_s2 = order_spectrum(a[:, strongest], np.asarray(input_angle_rad, float))
    return res
