"""Spectra shared by the figures: amplitude spectra, Welch PSD, order spectra by resampling to a shaft-angle grid,
and peak labelling with the reducer's characteristic frequencies (harmonics and sidebands)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal


@dataclass
class Peak:
    frequency: float  # Hz, or orders for an order spectrum
    amplitude: float
    label: str


def require_sample_rate(fs_hz: float) -> None:
    """ValueError unless fs_hz is a sample rate (finite and > 0, Hz): the functions that take one say so first,
    instead of a ZeroDivisionError or numpy's "cannot convert float NaN to integer" further in."""
    if not (np.isfinite(fs_hz) and fs_hz > 0.0):
        raise ValueError(f"sample rate {fs_hz!r} Hz: must be finite and > 0")


def amplitude_spectrum(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum (Hann window, amplitude-corrected): a sine of amplitude A reads A."""
    require_sample_rate(fs)
    x = np.asarray(x, float)
    f, pxx = scipy.signal.periodogram(x - np.mean(x), fs=fs, window="hann", scaling="spectrum", detrend=False)
    return f, np.sqrt(2.0 * pxx)


def welch_psd(x: np.ndarray, fs: float, seg_s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density ((unit)^2/Hz), Hann segments of seg_s with 50 % overlap."""
    require_sample_rate(fs)
    n = max(16, min(len(x), int(round(seg_s * fs))))
    return scipy.signal.welch(np.asarray(x, float), fs=fs, nperseg=n, window="hann")


def angle_resample(x: np.ndarray, shaft_angle_rad: np.ndarray, samples_per_rev: int | None = None
                   ) -> tuple[np.ndarray, float]:
    """x resampled onto a uniform grid of the (monotonic) shaft angle: (x_on_grid, samples per revolution)."""
    a = np.asarray(shaft_angle_rad, float)
    if a[-1] < a[0]:
        a, x = -a, np.asarray(x)  # turning backwards: angle grid runs the other way
    if np.any(np.diff(a) <= 0):
        keep = np.concatenate([[True], np.diff(a) > 0])
        a, x = a[keep], np.asarray(x)[keep]
    span = a[-1] - a[0]
    if samples_per_rev is None:
        samples_per_rev = max(8, int(round(len(a) / (span / (2.0 * math.pi)))))
    n = int(span / (2.0 * math.pi) * samples_per_rev)
    grid = a[0] + np.arange(n) * (2.0 * math.pi / samples_per_rev)
    return np.interp(grid, a, x), float(samples_per_rev)


def order_spectrum(x: np.ndarray, shaft_angle_rad: np.ndarray, samples_per_rev: int | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum against orders of the given shaft's revolution (order tracking by angle resampling)."""
    xr, spr = angle_resample(x, shaft_angle_rad, samples_per_rev)
    return amplitude_spectrum(xr, spr)


def label_frequency(f: float, characteristic: dict[str, float], tol: float, max_harmonic: int = 10) -> str:
    """Name a spectral line after the characteristic frequencies: 'k x name' or 'k x mesh +- j x crank'."""
    best = ("", tol)
    for name, fc in characteristic.items():
        if fc <= 0:
            continue
        k = round(f / fc)
        if 1 <= k <= max_harmonic and abs(f - k * fc) < best[1]:
            best = (f"{k}x {name}" if k > 1 else name, abs(f - k * fc))
    if best[0]:
        return best[0]
    side = characteristic.get("crank_rotation_hz") or characteristic.get("crank_rotation")
    if side:
        for name, fc in characteristic.items():
            if "mesh" not in name or fc <= 0:
                continue
            for k in range(1, max_harmonic + 1):
                for j in (1, 2, 3):
                    for sgn in (1, -1):
                        if abs(f - (k * fc + sgn * j * side)) < tol:
                            return f"{k}x {name} {'+' if sgn > 0 else '-'} {j}x crank_rotation"
    return ""


# how far a line may lie from a characteristic frequency and still take its name, relative: the stretch a spectrum
# is taken on holds its speed within 0.5 % (smoothed), its mean within less. 1 % named a line at 2528 Hz on
# seed002_run "8x first-stage mesh - 1x crank rotation" (2550 Hz), 22 Hz off with 1.7 Hz bins, and with the crank
# sidebands 10 Hz apart it spanned two of them from 1 kHz up
LABEL_REL_TOLERANCE = 0.002


def find_peaks(freq: np.ndarray, amp: np.ndarray, characteristic: dict[str, float] | None = None, n: int = 10,
               rel_height: float = 0.02, f_min: float = 0.0) -> list[Peak]:
    """The n largest local maxima above rel_height of the largest, each labelled (tolerance: 2 bins or
    LABEL_REL_TOLERANCE of the frequency)."""
    sel = freq > f_min
    if not np.any(sel) or not np.any(amp[sel] > 0):
        return []
    idx, _ = scipy.signal.find_peaks(amp, height=rel_height * np.max(amp[sel]))
    idx = idx[freq[idx] > f_min]
    idx = idx[np.argsort(-amp[idx])][:n]
    df = freq[1] - freq[0] if len(freq) > 1 else 1.0
    out = []
    for i in sorted(idx, key=lambda i: freq[i]):
        tol = max(2.0 * df, LABEL_REL_TOLERANCE * freq[i])
        out.append(Peak(float(freq[i]), float(amp[i]),
                        label_frequency(freq[i], characteristic or {}, tol)))
    return out
