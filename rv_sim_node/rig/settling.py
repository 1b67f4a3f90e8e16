"""When a hold_until_settled step ends: the least-squares slope of the case thermometer's readings over a trailing
window, as a bench's controller judges a temperature-rise test from the readings it has (with their noise and
resolution), never from a temperature it cannot see.

The slope of a line fitted to the readings, not the difference of the window's two ends: one noisy or rounded reading
at either end would move a two-point difference by its whole error, where the fit averages every reading in the
window (its standard error is sigma / sqrt(sum (t - t_mean)^2): 0.01 K of noise at 10 Hz over 1 s gives 0.011 K/s,
over 10 min 8e-7 K/s)."""

from __future__ import annotations

import math

import numpy as np

from rv_sim_node.params.errors import Problem

MIN_SETTLE_READINGS = 5  # the fewest thermometer readings a settling window may hold: a slope of 2-4 is mostly noise


class TrailingSlope:
    """The least-squares slope (unit/s) of readings (t_s, y) over a trailing window of window_s, in O(1) a query:
    prefix sums of t, y, t^2 and t*y, each reading taken relative to the first one kept (so that the sums stay well
    conditioned over hours), the readings before the window dropped as it moves on."""

    def __init__(self, window_s: float):
        self.window_s = float(window_s)
        self._ty = np.empty((64, 2))  # the kept readings (t, y), relative to the origin
        self._sums = np.zeros((65, 4))  # row k: the sums of (t, y, t^2, t y) over the first k readings kept
        self._n = 0
        self._origin = (0.0, 0.0)  # (t_s, y) of the first reading kept

    def add(self, t_s: np.ndarray, y: np.ndarray) -> None:
        """Append readings (times increasing, after every reading added before)."""
        t_s, y = np.asarray(t_s, dtype=float), np.asarray(y, dtype=float)
        if not len(t_s):
            return
        if self._n == 0:
            self._origin = (float(t_s[0]), float(y[0]))
        self._append(t_s - self._origin[0], y - self._origin[1])

    def slope(self, now_s: float) -> tuple[float, int]:
        """The slope of the readings at times in [now_s - window_s, now_s] (unit/s) and how many there are; NaN with
        fewer than two. Queries go forward in time: the readings before a query's window may be dropped."""
        n = self._n
        # (1 ns of slack: a reading whose time is the window's start, as sums of periods round it, is in it)
        lo = int(np.searchsorted(self._ty[:n, 0], now_s - self.window_s - self._origin[0] - 1e-9, side="left"))
        count = n - lo
        if count < 2:
            return math.nan, count
        st, sy, stt, sty = self._sums[n] - self._sums[lo]
        sxx = stt - st * st / count
        sxy = sty - st * sy / count
        if lo > len(self._ty) // 2:  # the readings before the window are no longer needed
            self._drop(lo)
        return (float(sxy / sxx) if sxx > 0.0 else math.nan), count

    def _append(self, tt: np.ndarray, yy: np.ndarray) -> None:
        k, n = len(tt), self._n
        if n + k > len(self._ty):
            size = max(2 * len(self._ty), n + k)
            ty, sums = np.empty((size, 2)), np.zeros((size + 1, 4))
            ty[:n], sums[:n + 1] = self._ty[:n], self._sums[:n + 1]
            self._ty, self._sums = ty, sums
        self._ty[n:n + k, 0], self._ty[n:n + k, 1] = tt, yy
        terms = np.empty((k, 4))
        terms[:, 0], terms[:, 1], terms[:, 2], terms[:, 3] = tt, yy, tt * tt, tt * yy
        np.cumsum(terms, axis=0, out=self._sums[n + 1:n + k + 1])
        self._sums[n + 1:n + k + 1] += self._sums[n]
        self._n = n + k

    def _drop(self, lo: int) -> None:
        """Forget the first lo readings; the rest are re-based on the first one left (origin and sums alike)."""
        kept = self._ty[lo:self._n].copy()
        t0, y0 = kept[0]
        self._origin = (self._origin[0] + t0, self._origin[1] + y0)
        self._n = 0
        self._append(kept[:, 0] - t0, kept[:, 1] - y0)


def settling_window_problems(windows: list[tuple[str, float]], thermometer_rate_hz: float) -> list[Problem]:
    """Each settling step's window (field path, window_s) must hold MIN_SETTLE_READINGS of the thermometer's
    readings at its rate_hz."""
    least_s = MIN_SETTLE_READINGS / thermometer_rate_hz
    return [Problem(path, window_s, f"must hold at least {MIN_SETTLE_READINGS} readings of the case thermometer (at "
                                    f"{thermometer_rate_hz:g} Hz): at least {least_s:g} s")
            for path, window_s in windows if window_s < least_s * (1.0 - 1e-12)]
