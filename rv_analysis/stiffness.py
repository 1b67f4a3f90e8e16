"""Torsional stiffness figures: the dynamic torsional stiffness of seed 000 eq. (8) over a window, the static
hysteresis figures of a torque cycle with the input clamped (rigidity, lost motion, hysteresis loss, K1/K2/K3), and
the lost motion of each clamped torque cycle of a multi-position lost-motion test."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rv_analysis.results import Result, invalid
from rv_analysis.signals import held_stretches, lowpass
from rv_msgs_py.definitions import dynamic_torsional_stiffness_nm_per_rad, twist_rad
from rv_msgs_py.units import RAD_PER_ARCMIN

# Dynamic stiffness is taken only where |output torque| >= this fraction of the rated torque: below it the twist is a
# few encoder counts inside the lost motion (rv40e_class: 0.45 arcmin at +-3 % rated), and seed 000's eq. (8) gives
# spikes, not a stiffness (seed002_run's unloaded first 0.1 s gave a p-p of 18,666 N.m/arcmin in every window).
LOW_LOAD_FRACTION = 0.1


def huber_slope(x: np.ndarray, y: np.ndarray, iterations: int = 20) -> float:
    """Robust slope of y on x: iteratively reweighted least squares with Huber weights (c = 1.345 sigma_MAD)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    w = np.ones_like(x)
    slope = math.nan
    for _ in range(iterations):
        sw = np.sum(w)
        xm, ym = np.sum(w * x) / sw, np.sum(w * y) / sw
        sxx = np.sum(w * (x - xm) ** 2)
        if sxx <= 0:
            return math.nan
        slope = np.sum(w * (x - xm) * (y - ym)) / sxx
        r = y - (ym + slope * (x - xm))
        s = 1.4826 * np.median(np.abs(r - np.median(r)))
        if s <= 0:
            break
        u = np.abs(r) / (1.345 * s)
        w = 1.0 / np.maximum(u, 1.0)
    return float(slope)


@dataclass
class DynamicStiffnessResult(Result):
    """K = i T / (theta_in - i theta_out) over the window (Nm/arcmin), and the robust slope of T on twist."""

    mean_nm_per_arcmin: float = math.nan
    peak_to_peak_nm_per_arcmin: float = math.nan
    slope_nm_per_arcmin: float = math.nan
    mean_twist_arcmin: float = math.nan
    samples: int = 0


def dynamic_stiffness(torque_out_nm: np.ndarray, theta_in_rad: np.ndarray, theta_out_rad: np.ndarray, ratio: float,
                      t_s: np.ndarray | None = None, min_twist_rad: float = 1e-7,
                      min_relative_twist_span: float = 0.2, min_torque_nm: float = 0.0,
                      lowpass_hz: float | None = None, settle_s: float = 0.0) -> DynamicStiffnessResult:
    """Seed 000 eq. (8) sample by sample; NaN samples, near-zero twist and samples whose |torque| is below
    min_torque_nm (N.m) are left out and reported. Near no load, K is a small torque over a twist of a few encoder
    counts inside the lost motion: it spikes to thousands of N.m/arcmin and says nothing of the stiffness (the
    analysis takes LOW_LOAD_FRACTION of the rated torque as the floor).

    lowpass_hz: torque and angles first pass the same causal Butterworth low-pass (`signals.lowpass`; needs t_s,
    uniform, and a series without NaN), so that K is the stiffness below that frequency: its ripple is then that of
    the load sharing over the crank and output revolutions, not the mesh-frequency vibration. settle_s: the first
    settle_s seconds feed the filter but not the figures."""
    t = np.asarray(t_s, float) if t_s is not None else np.arange(len(torque_out_nm), dtype=float)
    tq = np.asarray(torque_out_nm, float)
    th_in, th_out = np.asarray(theta_in_rad, float), np.asarray(theta_out_rad, float)
    units = {"mean_nm_per_arcmin": "N.m/arcmin", "peak_to_peak_nm_per_arcmin": "N.m/arcmin",
             "slope_nm_per_arcmin": "N.m/arcmin", "mean_twist_arcmin": "arcmin"}
    if lowpass_hz is not None:
        if t_s is None or len(t) < 2:
            raise ValueError("lowpass_hz needs the sample times t_s (two or more)")
        dt = np.diff(t)
        if np.any(np.abs(dt - dt[0]) > 1e-6 * dt[0]) or dt[0] <= 0:
            raise ValueError("lowpass_hz needs uniformly sampled t_s")
        if not (np.all(np.isfinite(tq)) and np.all(np.isfinite(th_in)) and np.all(np.isfinite(th_out))):
            return invalid(DynamicStiffnessResult, "NaN samples: the low-pass needs a series without gaps",
                           float(t[0]), float(t[-1]), units=units)
        fs = 1.0 / float(dt[0])
        # the filter is linear: filtering the angles one by one filters the twist, and eq. (8) stays in one place
        tq, th_in, th_out = (lowpass(x, fs, lowpass_hz) for x in (tq, th_in, th_out))
    if settle_s > 0.0:
        keep = t >= t[0] + settle_s
        t, tq, th_in, th_out = t[keep], tq[keep], th_in[keep], th_out[keep]
    tw = twist_rad(th_in, th_out, ratio)
    finite = np.isfinite(tq) & np.isfinite(tw)
    loaded = np.abs(np.where(finite, tq, 0.0)) >= min_torque_nm
    ok = finite & loaded & (np.abs(tw) > min_twist_rad)
    if len(t) == 0 or np.sum(ok) < 3:
        why = f" and |torque| >= {min_torque_nm:g} N.m" if min_torque_nm > 0.0 else ""
        return invalid(DynamicStiffnessResult, f"fewer than 3 valid samples with non-zero twist{why}",
                       t[0] if len(t) else math.nan, t[-1] if len(t) else math.nan, samples=int(np.sum(ok)),
                       units=units)
    k = dynamic_torsional_stiffness_nm_per_rad(tq[ok], th_in[ok], th_out[ok], ratio) * RAD_PER_ARCMIN
    slope = huber_slope(tw[ok] / RAD_PER_ARCMIN, tq[ok])
    notes = []
    span = np.ptp(tw[ok])
    if span < min_relative_twist_span * np.mean(np.abs(tw[ok])):
        slope = math.nan  # the load hardly varies: a slope of torque on twist is not defined by the data
        notes.append(f"twist spans {span / np.mean(np.abs(tw[ok])):.1%} of its mean: no torque/twist slope")
    n_nan = int(np.sum(~finite))
    n_low = int(np.sum(finite & ~loaded))
    n_zero = int(np.sum(~ok)) - n_nan - n_low
    reason = "; ".join(x for x in (f"{n_nan} NaN sample(s) left out" if n_nan else "",
                                   f"{n_low} low-load sample(s) left out (|torque| < {min_torque_nm:g} N.m)"
                                   if n_low else "",
                                   f"{n_zero} zero-twist sample(s) left out (K undefined)" if n_zero else "",
                                   *notes) if x)
    return DynamicStiffnessResult(t_start_s=float(t[0]), t_end_s=float(t[-1]), valid=n_nan == 0, reason=reason,
                                  units=units, mean_nm_per_arcmin=float(np.mean(k)),
                                  peak_to_peak_nm_per_arcmin=float(np.ptp(k)), slope_nm_per_arcmin=slope,
                                  mean_twist_arcmin=float(np.mean(tw[ok]) / RAD_PER_ARCMIN), samples=int(np.sum(ok)))


def _branch_crossings(torque: np.ndarray, twist: np.ndarray, level: float) -> tuple[list[float], list[float]]:
    """Twist where the torque crosses `level` while rising, and while falling (linear interpolation)."""
    d = torque - level
    idx = np.nonzero((d[:-1] < 0) & (d[1:] >= 0) | (d[:-1] > 0) & (d[1:] <= 0))[0]
    up, down = [], []
    for i in idx:
        w = d[i] / (d[i] - d[i + 1])
        x = twist[i] + w * (twist[i + 1] - twist[i])
        (up if torque[i + 1] > torque[i] else down).append(float(x))
    return up, down


def _mid_twist(torque: np.ndarray, twist: np.ndarray, level: float) -> float:
    """Twist at `level` on the loop's mid-curve: the mean of the rising- and the falling-branch crossings."""
    return _mid_of(*_branch_crossings(torque, twist, level))


def _mid_of(up: list[float], down: list[float]) -> float:
    """The mid-curve twist from one level's rising- and falling-branch crossings (_branch_crossings)."""
    if not up and not down:
        return math.nan
    if up and down:
        return 0.5 * (float(np.mean(up)) + float(np.mean(down)))
    return float(np.mean(up or down))


def _loop_width_at_zero(torque: np.ndarray, twist: np.ndarray, rated_torque_nm: float) -> float:
    """Loop width at zero torque (the hysteresis loss, in twist's unit): the mean of the widths at +-1 % of rated,
    just above and just below zero (a cycle that starts and ends at zero torque crosses zero on one branch only)."""
    widths = []
    for level in (0.01 * rated_torque_nm, -0.01 * rated_torque_nm):
        up0, down0 = _branch_crossings(torque, twist, level)
        if up0 and down0:
            widths.append(abs(float(np.mean(down0)) - float(np.mean(up0))))
    return float(np.mean(widths)) if widths else math.nan


@dataclass
class HysteresisResult(Result):
    """Static figures of a torque cycle with the input clamped (twist at the output)."""

    rigidity_nm_per_arcmin: float = math.nan  # mean of both directions, between the rigidity points
    rigidity_positive_nm_per_arcmin: float = math.nan
    rigidity_negative_nm_per_arcmin: float = math.nan
    lost_motion_arcmin: float = math.nan  # mid-curve twist at +band minus at -band
    hysteresis_loss_arcmin: float = math.nan  # loop width at zero torque
    twist_at_rated_arcmin: float = math.nan
    k1_nm_per_arcmin: float = math.nan
    k2_nm_per_arcmin: float = math.nan
    k3_nm_per_arcmin: float = math.nan
    t1_nm: float = math.nan
    t2_nm: float = math.nan
    rated_torque_nm: float = math.nan
    loop_torque_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    loop_twist_arcmin: np.ndarray = field(default_factory=lambda: np.zeros(0))


def hysteresis_figures(torque_nm: np.ndarray, twist_rad_: np.ndarray, rated_torque_nm: float,
                       t_s: np.ndarray | None = None, rigidity_points: tuple[float, float] = (0.5, 1.0),
                       lost_motion_band: float = 0.03, hd_breaks: tuple[float, float] = (0.25, 0.6),
                       rated_fraction_reached: float = 0.97) -> HysteresisResult:
    """Torsional rigidity (slope of the mid-curve between rigidity_points x rated, both directions; Nabtesco style),
    lost motion (mid-curve twist difference between +band and -band of rated; makers use 1-5 %, default 3 %),
    hysteresis loss (loop width at zero torque), and Harmonic Drive style K1 (0-T1), K2 (T1-T2), K3 (T2-rated) with
    T1, T2 = hd_breaks x rated. The cycle must reach rated_fraction_reached x rated both ways."""
    tq = np.asarray(torque_nm, float)
    tw = np.asarray(twist_rad_, float) / RAD_PER_ARCMIN
    t = np.asarray(t_s, float) if t_s is not None else np.arange(len(tq), dtype=float)
    ok = np.isfinite(tq) & np.isfinite(tw)
    units = {k: "N.m/arcmin" for k in ("rigidity_nm_per_arcmin", "rigidity_positive_nm_per_arcmin",
                                        "rigidity_negative_nm_per_arcmin", "k1_nm_per_arcmin", "k2_nm_per_arcmin",
                                        "k3_nm_per_arcmin")}
    units.update(lost_motion_arcmin="arcmin", hysteresis_loss_arcmin="arcmin", twist_at_rated_arcmin="arcmin",
                 t1_nm="N.m", t2_nm="N.m", rated_torque_nm="N.m")
    t0, t1_ = (float(t[0]), float(t[-1])) if len(t) else (math.nan, math.nan)
    if np.sum(ok) < 10:
        return invalid(HysteresisResult, "fewer than 10 valid samples", t0, t1_, units=units)
    if not np.all(ok):
        return invalid(HysteresisResult, f"{int(np.sum(~ok))} NaN sample(s) in the cycle: a loop with holes is not "
                                         "evaluated", t0, t1_, units=units)
    tr = rated_torque_nm
    if np.max(tq) < rated_fraction_reached * tr * max(rigidity_points) or \
            np.min(tq) > -rated_fraction_reached * tr * max(rigidity_points):
        return invalid(HysteresisResult, f"the cycle spans {np.min(tq):.4g} to {np.max(tq):.4g} N.m and does not reach "
                                         f"+-{max(rigidity_points) * tr:.4g} N.m", t0, t1_, units=units)

    def mid(level: float) -> float:
        return _mid_twist(tq, tw, level)

    pa, pb = rigidity_points
    k_pos = (pb - pa) * tr / (mid(pb * tr * 0.999) - mid(pa * tr))
    k_neg = (pb - pa) * tr / (mid(-pa * tr) - mid(-pb * tr * 0.999))
    band = lost_motion_band * tr
    lm = mid(band) - mid(-band)
    loss = _loop_width_at_zero(tq, tw, tr)
    b1, b2 = hd_breaks[0] * tr, hd_breaks[1] * tr
    th0 = 0.5 * (mid(0.01 * tr) + mid(-0.01 * tr))
    th1p, th2p, thrp = mid(b1), mid(b2), mid(0.999 * tr)
    th1n, th2n, thrn = mid(-b1), mid(-b2), mid(-0.999 * tr)
    k1 = 0.5 * (b1 / (th1p - th0) + b1 / (th0 - th1n))
    k2 = 0.5 * ((b2 - b1) / (th2p - th1p) + (b2 - b1) / (th1n - th2n))
    k3 = 0.5 * ((0.999 * tr - b2) / (thrp - th2p) + (0.999 * tr - b2) / (th2n - thrn))
    return HysteresisResult(t_start_s=t0, t_end_s=t1_, units=units, rigidity_nm_per_arcmin=0.5 * (k_pos + k_neg),
                            rigidity_positive_nm_per_arcmin=k_pos, rigidity_negative_nm_per_arcmin=k_neg,
                            lost_motion_arcmin=lm, hysteresis_loss_arcmin=loss,
                            twist_at_rated_arcmin=0.5 * (thrp - thrn), k1_nm_per_arcmin=k1, k2_nm_per_arcmin=k2,
                            k3_nm_per_arcmin=k3, t1_nm=b1, t2_nm=b2, rated_torque_nm=tr, loop_torque_nm=tq,
                            loop_twist_arcmin=tw)


# The input counts as clamped for a static lost-motion cycle while its smoothed speed stays below this (rad/s; 0.1 rpm:
# a clamp holds it to encoder counts, a move at the slowest programs' 5 rpm output runs the input at 405 rpm)
HELD_INPUT_RAD_S = 0.1 * 2.0 * math.pi / 60.0
MIN_HELD_S = 0.2  # shortest clamped stretch searched for a torque cycle


@dataclass
class LostMotionPosition:
    """One clamped torque cycle of a lost-motion test."""

    t_start_s: float
    t_end_s: float
    output_position_deg: float  # the output's (tared) angle where the cycle was taken, 0-360
    lost_motion_arcmin: float  # mid-curve twist at +band minus at -band
    hysteresis_loss_arcmin: float  # loop width at zero torque


@dataclass
class LostMotionResult(Result):
    """Lost motion at +-band of rated torque from every torque cycle taken with the input clamped (a static
    lost-motion test at several output positions, as the lost_motion program runs it), and over all of them."""

    band_fraction: float = 0.03
    lost_motion_max_arcmin: float = math.nan
    lost_motion_mean_arcmin: float = math.nan
    lost_motion_min_arcmin: float = math.nan
    positions: list[LostMotionPosition] = field(default_factory=list)
    # the cycles' loops one after the other, each ended by a NaN (the plots draw them apart; arrays=True only)
    loop_torque_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    loop_twist_arcmin: np.ndarray = field(default_factory=lambda: np.zeros(0))


def lost_motion_at_positions(t_s: np.ndarray, theta_in_rad: np.ndarray, theta_out_rad: np.ndarray,
                             torque_out_nm: np.ndarray, ratio: float, rated_torque_nm: float, band: float = 0.03,
                             held_rad_s: float = HELD_INPUT_RAD_S, min_held_s: float = MIN_HELD_S
                             ) -> LostMotionResult | None:
    """The lost motion of each stretch with the input held (signals.held_stretches) whose output torque cycles
    through +-band x rated (rising and falling through both levels): the mid-curve twist at +band less that at
    -band, as hysteresis_figures takes it, with the output position (deg) where it was taken; their maximum (what a
    catalogue's lost-motion limit bounds), mean and minimum. None when no such cycle is in the data."""
    t = np.asarray(t_s, float)
    th_in, th_out = np.asarray(theta_in_rad, float), np.asarray(theta_out_rad, float)
    tq = np.asarray(torque_out_nm, float)
    if not (math.isfinite(rated_torque_nm) and rated_torque_nm > 0.0):
        return None
    level = band * rated_torque_nm
    tw = twist_rad(th_in, th_out, ratio) / RAD_PER_ARCMIN
    found, loops = [], []
    for i0, i1 in held_stretches(t, th_in, held_rad_s, min_held_s):
        q, w = tq[i0:i1], tw[i0:i1]
        if not np.all(np.isfinite(q) & np.isfinite(w)):
            continue
        above, below = (_branch_crossings(q, w, lv) for lv in (level, -level))
        if not all(up and down for up, down in (above, below)):
            continue  # the torque does not cycle through the band here (a hold under constant load)
        found.append(LostMotionPosition(
            t_start_s=float(t[i0]), t_end_s=float(t[i1 - 1]),
            output_position_deg=float(np.degrees(th_out[i0])) % 360.0,
            lost_motion_arcmin=_mid_of(*above) - _mid_of(*below),
            hysteresis_loss_arcmin=_loop_width_at_zero(q, w, rated_torque_nm)))
        loops.append((q, w))
    if not found:
        return None
    lm = np.array([p.lost_motion_arcmin for p in found])
    return LostMotionResult(t_start_s=found[0].t_start_s, t_end_s=found[-1].t_end_s,
                            units={k: "arcmin" for k in ("lost_motion_max_arcmin", "lost_motion_mean_arcmin",
                                                         "lost_motion_min_arcmin")},
                            reason=f"{len(found)} clamped torque cycle(s) through +-{band:.0%} of rated",
                            band_fraction=band, lost_motion_max_arcmin=float(np.max(lm)),
                            lost_motion_mean_arcmin=float(np.mean(lm)), lost_motion_min_arcmin=float(np.min(lm)),
                            positions=found, loop_torque_nm=np.concatenate([np.append(q, np.nan) for q, _ in loops]),
                            loop_twist_arcmin=np.concatenate([np.append(w, np.nan) for _, w in loops]))
