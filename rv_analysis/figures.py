"""All the figures of a run, from sample blocks: the pipeline the offline tools and the live node share.

blocks -> assemble (gaps, duplicates, NaN) -> unwrap the angles -> align on one time base -> tare the angles at no
load -> the figure functions.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from rv_analysis.efficiency import EfficiencyResult, efficiency_figures
from rv_analysis.results import Result, invalid
from rv_analysis.signals import (Aligned, AngleTare, NoOverlapError, Stream, StreamReport, align,
                                 assemble, in_window, no_load_tare, steady_tail_start, tail_ripple,
                                 unwrap_stream)
from rv_analysis.stiffness import (LOW_LOAD_FRACTION, DynamicStiffnessResult, HysteresisResult, LostMotionResult,
                                   dynamic_stiffness, hysteresis_figures, lost_motion_at_positions)
from rv_analysis.te import TEResult, transmission_error
from rv_analysis.thermal import ThermalResult, thermal_figures
from rv_analysis.vibration import VibrationResult, vibration_figures
from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.contract import FIGURE_FAMILIES
from rv_msgs_py.definitions import twist_rad
from rv_msgs_py.kinematics import characteristic_frequencies_from_teeth
from rv_msgs_py.units import kelvin_to_celsius, rad_s_to_rpm

ENC, TQ, ACC, TEMP = "encoders", "torque", "accel", "temperature"
CASE_TEMPERATURE = "case_temperature_k"
# TE is taken at constant load: over the window's trailing stretch whose output torque (smoothed: a 10 ms mean taken
# twice, signals.steady_tail_start) stays within this fraction of the rated torque. Before it, the elastic twist of a
# changing load would read as TE:
# seed002_run's 0 -> 412 N.m ramp adds 1.8 arcmin (412 / 227 N.m/arcmin) to a TE of about 1 arcsec p-p. 0.2 % leaves
# at most 0.2 % of the rated twist in the tail (0.22 arcsec on seed002_rv); the simulated flange's smoothed torque
# stays within 0.09 N.m (0.02 %) of its final value once the load has settled (seed000_prvt: 0.18 N.m, 0.06 %).
STEADY_LOAD_FRACTION = 0.002
# A rig's load machine may hold its mean but ripple about it (cogging, its own controller) at a few tens of Hz, which
# the 10 ms mean leaves in: a 20 Hz ripple of +-0.12 % of rated read as "not steady", and real rig data gave no TE.
# Where it gives the longer tail, the mean is judged over RIPPLE_SMOOTH_S (a triangle 100 ms wide:
# 20 Hz and its multiples are taken out, any line above 20 Hz is left at under 5 % of its amplitude, and a ramp still
# shows) with the same band, and the TE is taken over that tail, saying how much the load ripples there: the ripple's
# elastic twist (on seed002_rv, 1 % of rated p-p twists it 1.10 arcsec p-p) is then part of the TE, as on any rig.
# Up to MAX_LOAD_RIPPLE_FRACTION of rated peak to peak; beyond it the twist would swamp the TE, and none is given.
RIPPLE_SMOOTH_S = 0.05
MAX_LOAD_RIPPLE_FRACTION = 0.01
MIN_STEADY_S = 0.1  # shortest steady stretch that gives a TE (one crank revolution of seed002_rv at 1215 rpm)
# Efficiency and speed ripple are taken at steady running: over the tail of steady load (above) whose input speed,
# smoothed the same way, also stays within this fraction of its final value (a speed controller's ripple stays well
# inside it: seed002_run's smoothed input speed stays within 0.0003 % once at speed)
STEADY_SPEED_FRACTION = 0.005
MIN_EFFICIENCY_RPM = 1.0  # below this input speed no efficiency is reported (a clamped input, a hysteresis test)
IN_ANGLE, OUT_ANGLE = "input_angle_rad", "output_angle_rad"
IN_TQ, OUT_TQ = "input_torque_nm", "output_torque_nm"
# the report's figure families, in the order the reports list them
FAMILIES = FIGURE_FAMILIES  # the contract's: the figures topic carries one status per family


@dataclass(frozen=True)
class ReducerInfo:
    """What the analysis needs to know of the reducer (from a bag's metadata, a mapping file, or a preset)."""

    ratio: float
    rated_torque_nm: float
    teeth: tuple[int, int, int, int] | None = None  # z_sun, z_planet, z_pin, z_cycloid: for peak labels

    def characteristic_hz(self, input_rpm: float) -> dict[str, float]:
        if self.teeth is None or not math.isfinite(input_rpm) or abs(input_rpm) < 1e-6:
            return {}
        return characteristic_frequencies_from_teeth(*self.teeth, input_rpm).frequencies_hz()


@dataclass
class AnalysisReport(Result):
    streams: dict[str, StreamReport] = field(default_factory=dict)
    missing_channels: list[str] = field(default_factory=list)
    input_speed_rpm: float = math.nan
    angle_tare: AngleTare = field(default_factory=AngleTare)
    stiffness: DynamicStiffnessResult | None = None
    hysteresis: HysteresisResult | None = None
    lost_motion: LostMotionResult | None = None  # the clamped torque cycles' (a lost-motion test)
    te: TEResult | None = None
    vibration: VibrationResult | None = None
    efficiency: EfficiencyResult | None = None
    thermal: ThermalResult | None = None  # the case thermometer's (a temperature stream's)

    def to_dict(self, arrays: bool = False) -> dict:
        out = {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "valid": self.valid, "reason": self.reason,
               "input_speed_rpm": self.input_speed_rpm, "missing_channels": self.missing_channels,
               "angle_tare": {"input_rad": self.angle_tare.input_rad, "output_rad": self.angle_tare.output_rad,
                              "tared": self.angle_tare.tared, "source": self.angle_tare.source},
               "streams": {k: {"samples": r.samples, "gaps": len(r.gaps), "missing_samples": r.missing,
                               "duplicates": r.duplicates, "out_of_order_blocks": r.out_of_order,
                               "nan_samples": r.nan_samples, "max_stamp_jitter_s": r.max_stamp_jitter_s,
                               "earlier_runs": r.earlier_runs, "earlier_run_samples": r.earlier_run_samples}
                           for k, r in self.streams.items()}}
        for name in FAMILIES:
            v = getattr(self, name)
            out[name] = v.to_dict(arrays) if v is not None else None
        return out


def _as_streams(data: dict[str, SampleBlock | list[SampleBlock] | Stream]) -> dict[str, Stream]:
    """The data's streams assembled. The thermometer's is optional, and its blocks hold one sample each (10 Hz):
    a window with only one of them has no sample period (signals.assemble), and the figures go without it."""
    out = {}
    for k, v in data.items():
        if isinstance(v, Stream):
            out[k] = v
            continue
        blocks = [v] if isinstance(v, SampleBlock) else list(v)
        if k == TEMP and sum(b.n for b in blocks) < 2 and not any(b.has_period for b in blocks):
            continue
        out[k] = assemble(blocks)
    return out


def analyze(data: dict[str, SampleBlock | list[SampleBlock] | Stream], info: ReducerInfo,
            t_range: tuple[float, float] | None = None, hysteresis: bool | None = None,
            tare: AngleTare | None = None, thermal_t_range: tuple[float, float] | None = None) -> AnalysisReport:
    """Every figure the available channels allow, over t_range (default: all); the thermal figures over
    thermal_t_range where given (a live analysis's longer window: the case's time constant is minutes).
    hysteresis=None detects a clamped input (input speed below 0.1 rpm) with a torque cycle reaching half the rating;
    lost_motion is there when the data holds a torque cycle through +-3 % of rated with the input clamped (each
    one's, and over all of them).

    The encoder angles are unwrapped (single-turn encoders count modulo 2 pi) and tared: with `tare` if given, else
    from the no-load run that opens the data (not only t_range; see signals.no_load_tare). Without a torque stream,
    or when the data opens loaded, the angles are used as read and report.angle_tare says so."""
    streams = _as_streams(data)
    if ENC in streams and all(c in streams[ENC].channels for c in (IN_ANGLE, OUT_ANGLE)):
        streams[ENC] = unwrap_stream(streams[ENC], (IN_ANGLE, OUT_ANGLE))
    rep = AnalysisReport(streams={k: s.report for k, s in streams.items()})
    for name, chans in ((ENC, (IN_ANGLE, OUT_ANGLE)), (TQ, (IN_TQ, OUT_TQ)), (ACC, ())):
        if name not in streams:
            rep.missing_channels.append(name if not chans else ", ".join(f"{name}.{c}" for c in chans))
    al = None
    if ENC in streams:
        torque_streams = {k: streams[k] for k in (ENC, TQ) if k in streams}
        try:
            al = align(torque_streams, t_range=t_range)
        except NoOverlapError as exc:  # e.g. a window after the encoders' last sample: the other figures stand
            rep.missing_channels.append(f"{' and '.join(torque_streams)}: {exc} (no stiffness, TE or efficiency)")
    if al is not None:
        ok = al.valid
        rep.t_start_s, rep.t_end_s = float(al.t_s[0]), float(al.t_s[-1])
        th_in, th_out = al[f"{ENC}.{IN_ANGLE}"], al[f"{ENC}.{OUT_ANGLE}"]
        if tare is None:
            # over all the data (the streams are unwrapped already): the window's alignment when it is all of it
            whole = align(torque_streams) if t_range is not None and TQ in streams else al
            tare = tare_from_streams(streams, info, whole)
        rep.angle_tare = tare
        th_in, th_out = tare.apply(th_in, th_out)
        dur = al.t_s[-1] - al.t_s[0]
        rep.input_speed_rpm = float(rad_s_to_rpm((th_in[ok][-1] - th_in[ok][0]) / dur)) if ok.sum() > 1 \
            else math.nan
        chars = info.characteristic_hz(rep.input_speed_rpm)
        sel = np.nonzero(ok)[0]
        if len(sel) and not np.all(ok):
            rep.reason = f"{int(np.sum(~ok))} aligned sample(s) invalid (gaps or NaN): figures use the valid ones"
        rep.te = _te_at_steady_load(al, th_in, th_out, ok, info)
        if TQ in streams:
            t_out = al[f"{TQ}.{OUT_TQ}"]
            rated = info.rated_torque_nm
            floor_nm = LOW_LOAD_FRACTION * rated if math.isfinite(rated) and rated > 0.0 else 0.0
            rep.stiffness = dynamic_stiffness(t_out, th_in, th_out, info.ratio, al.t_s, min_torque_nm=floor_nm)
            if f"{TQ}.{IN_TQ}" in al.columns:
                rep.efficiency = _efficiency_at_steady_running(al, th_in, th_out, ok, info)
            else:
                rep.missing_channels.append(f"{TQ}.{IN_TQ} (no efficiency)")
            clamped = abs(rep.input_speed_rpm) < 0.1 if math.isfinite(rep.input_speed_rpm) else False
            if hysteresis or (hysteresis is None and clamped and np.nanmax(np.abs(t_out)) > 0.5 * info.rated_torque_nm):
                rep.hysteresis = hysteresis_figures(t_out, twist_rad(th_in, th_out, info.ratio),
                                                    info.rated_torque_nm, al.t_s)
            rep.lost_motion = lost_motion_at_positions(al.t_s, np.where(ok, th_in, np.nan), th_out, t_out,
                                                       info.ratio, info.rated_torque_nm)
    if ACC in streams:
        s = streams[ACC]
        sel = _in_range(s.t_s, t_range, s.period_s)
        a = s.data[sel]
        gaps = any(g.t_s >= s.t_s[sel][0] and g.t_s <= s.t_s[sel][-1] for g in s.report.gaps) if sel.any() else False
        ang = None
        if ENC in streams:
            e = streams[ENC]
            ang = np.interp(s.t_s[sel], e.t_s, e.channel(IN_ANGLE))
        # lines labelled at the speed of the steady tail that TE found (a run-up in the window lowers its mean)
        steady_rpm = rep.te.output_speed_rpm * info.ratio if rep.te is not None else math.nan
        chars = info.characteristic_hz(steady_rpm if math.isfinite(steady_rpm) else rep.input_speed_rpm)
        if gaps:
            a = np.full_like(a, np.nan)
        rep.vibration = vibration_figures(a, 1.0 / s.period_s, float(s.t_s[sel][0]) if sel.any() else 0.0,
                                          characteristic_hz=chars, input_angle_rad=ang)
        if gaps:
            rep.vibration.reason = "gap in the accelerometer stream inside the window"
    if not math.isfinite(rep.t_end_s):  # no encoder stream: the report spans what the other streams hold
        rep.t_start_s, rep.t_end_s = _span(streams.values(), t_range)
    if TEMP in streams and CASE_TEMPERATURE in streams[TEMP].channels:
        s = streams[TEMP]
        sel = _in_range(s.t_s, thermal_t_range if thermal_t_range is not None else t_range, s.period_s) & s.valid
        rep.thermal = thermal_figures(s.t_s[sel], s.channel(CASE_TEMPERATURE)[sel])
        if rep.efficiency is not None and math.isfinite(rep.efficiency.t_end_s):  # over its steady running
            rep.efficiency.case_temperature_c = _mean_case_temperature_c(s, rep.efficiency.t_start_s,
                                                                         rep.efficiency.t_end_s)
    rep.valid = all(r is None or r.valid for r in (rep.stiffness, rep.te, rep.vibration))
    return rep


def _mean_case_temperature_c(s: Stream, t0: float, t1: float) -> float:
    """The case thermometer's mean (degrees C) over [t0, t1] (s), each reading standing for half a sample period
    either side of its time; NaN without valid readings there (a span shorter than the thermometer's sample period
    may hold none)."""
    sel = (s.t_s >= t0 - 0.5 * s.period_s) & (s.t_s <= t1 + 0.5 * s.period_s) & s.valid
    return float(kelvin_to_celsius(np.mean(s.channel(CASE_TEMPERATURE)[sel]))) if sel.any() else math.nan


def _in_range(t_s: np.ndarray, t_range: tuple[float, float] | None, period_s: float) -> np.ndarray:
    """Mask of the sample times (s) inside t_range (default: all; signals.in_window)."""
    return np.ones(len(t_s), bool) if t_range is None else in_window(t_s, t_range[0], t_range[1], period_s)


def _span(streams: Iterable[Stream], t_range: tuple[float, float] | None) -> tuple[float, float]:
    """First and last sample time (s) of the streams inside t_range (default: all); NaN, NaN where there are none."""
    starts, ends = [], []
    for s in streams:
        t = s.t_s[_in_range(s.t_s, t_range, s.period_s)]
        if len(t):
            starts.append(float(t[0]))
            ends.append(float(t[-1]))
    return (min(starts), max(ends)) if starts else (math.nan, math.nan)


def tare_from_streams(data: dict[str, SampleBlock | list[SampleBlock] | Stream], info: ReducerInfo,
                      aligned: Aligned | None = None) -> AngleTare:
    """The no-load tare of the encoder angles from the opening samples of the encoder and torque streams (see
    signals.no_load_tare); `aligned`: those two streams, unwrapped and aligned over all their samples,
    when the caller has them."""
    streams = _as_streams(data)
    if ENC not in streams:
        return AngleTare(source="not tared: no encoder stream", complete=False)
    if TQ not in streams:
        return AngleTare(source="not tared: no torque stream to find the no-load samples")
    if aligned is None:
        enc = streams[ENC]
        if all(c in enc.channels for c in (IN_ANGLE, OUT_ANGLE)):
            enc = unwrap_stream(enc, (IN_ANGLE, OUT_ANGLE))
        aligned = align({ENC: enc, TQ: streams[TQ]})
    return no_load_tare(aligned[f"{ENC}.{IN_ANGLE}"], aligned[f"{ENC}.{OUT_ANGLE}"], aligned[f"{TQ}.{OUT_TQ}"],
                        info.ratio, info.rated_torque_nm, aligned.t_s)


@dataclass(frozen=True)
class SteadyLoad:
    """The window's steady-load tail: its first sample, whether it is long enough (MIN_STEADY_S, or half a shorter
    window), the load's ripple over it (N.m peak to peak of the 10 ms mean taken twice, a triangle 20 ms wide; NaN:
    not measured) when its 100 ms mean, not that one, is what stays within the band, how the tail was judged (for
    the figures' notes), and, where a ripple too large refused it, why."""

    start: int
    long_enough: bool
    ripple_nm: float = math.nan
    judged: str = f"output torque within +-{STEADY_LOAD_FRACTION:.1%} of rated"
    refusal: str = ""


def _tail_long_enough(t_s: np.ndarray, start: int) -> bool:
    if start == 0:
        return True
    span = float(t_s[-1] - t_s[start]) if start < len(t_s) - 1 else 0.0
    return span >= min(MIN_STEADY_S, 0.5 * float(t_s[-1] - t_s[0]))


def _steady_load(al: Aligned, ok: np.ndarray, info: ReducerInfo) -> SteadyLoad:
    """Where the window's steady-load tail begins: output torque (a 10 ms mean taken twice) within
    STEADY_LOAD_FRACTION of rated, or, where it gives the longer tail, its mean over RIPPLE_SMOOTH_S within the same
    band with a ripple up to MAX_LOAD_RIPPLE_FRACTION of rated peak to peak; all of it without a torque stream or a
    rating. A load without a ripple gives the same tail as before the longer mean was looked at: after a ramp, the
    longer mean settles later."""
    col = f"{TQ}.{OUT_TQ}"
    rated = info.rated_torque_nm
    if not (col in al.columns and math.isfinite(rated) and rated > 0.0):
        return SteadyLoad(0, True)
    t, x = al.t_s, np.where(ok, al[col], np.nan)
    band = STEADY_LOAD_FRACTION * rated
    start = steady_tail_start(t, x, band)
    # the longer mean's tail where it is the longer one: a load steady but for its ripple (whose last excursion from
    # the band, wherever the ripple's phase puts it, would otherwise cut the tail short: 0.136 s of a 2 s export)
    mean_start = steady_tail_start(t, x, band, smooth_s=RIPPLE_SMOOTH_S) if start > 0 else 0
    long_enough = _tail_long_enough(t, start)
    if not (mean_start < start and _tail_long_enough(t, mean_start)):
        return SteadyLoad(start, long_enough)
    ripple = tail_ripple(t, x, mean_start)
    if not ripple <= MAX_LOAD_RIPPLE_FRACTION * rated:
        return SteadyLoad(start, long_enough, refusal="" if long_enough else (
            f"; its {2e3 * RIPPLE_SMOOTH_S:.0f} ms mean is steady over {t[mean_start]:.3f}-{t[-1]:.3f} s, but its "
            f"20 ms mean ripples {ripple / rated:.2%} of rated peak to peak there (at most "
            f"{MAX_LOAD_RIPPLE_FRACTION:.0%})"))
    return SteadyLoad(mean_start, True, ripple, (
        f"output torque's {2e3 * RIPPLE_SMOOTH_S:.0f} ms mean within +-{STEADY_LOAD_FRACTION:.1%} of rated; its "
        f"20 ms mean ripples {ripple / rated:.2%} of rated peak to peak ({ripple:.3g} N.m) about it, whose elastic "
        f"twist is in the TE"))


def _efficiency_at_steady_running(al: Aligned, th_in: np.ndarray, th_out: np.ndarray, ok: np.ndarray,
                                  info: ReducerInfo) -> EfficiencyResult:
    """Efficiency and speed ripple over the window's tail of steady load and steady input speed (all of it when both
    are steady throughout; over the valid samples there). Before it, a run-up's kinetic energy would count as a loss
    (seed002_run's bag over its whole 0.8 s: 0.99925 against 0.99999 at steady running, seed002_rv having no
    friction) and its speed change as ripple (input 1.11 against 0.0045)."""
    t_all = al.t_s
    load = _steady_load(al, ok, info)
    start = load.start
    w_in = np.gradient(th_in, t_all) if len(t_all) > 2 else np.zeros_like(t_all)
    w_in = np.where(ok, w_in, np.nan)
    w_end = w_in[ok][-1] if np.any(ok) else math.nan
    if not (math.isfinite(w_end) and abs(rad_s_to_rpm(w_end)) >= MIN_EFFICIENCY_RPM):
        # the window ends at rest (a clamped input, a move or a run that has stopped): whatever turned before it
        # is not steady running, and its stops would count as losses
        return invalid(EfficiencyResult, f"the input turns at {rad_s_to_rpm(w_end):.3g} rpm at the window's end: no "
                                         "efficiency without rotation", float(t_all[0]), float(t_all[-1]))
    start = max(start, steady_tail_start(t_all, w_in, STEADY_SPEED_FRACTION * abs(w_end)))
    sel = np.arange(len(t_all)) >= start
    if not (load.long_enough and _tail_long_enough(t_all, start)):
        return invalid(EfficiencyResult, f"no steady running (input speed within +-{STEADY_SPEED_FRACTION:.1%}, "
                                         f"output torque within +-{STEADY_LOAD_FRACTION:.1%} of rated) for "
                                         f"{MIN_STEADY_S:g} s at the end of the window: a speed or load change would "
                                         f"count as a loss{load.refusal}", float(t_all[0]), float(t_all[-1]))
    sel &= ok
    res = efficiency_figures(t_all[sel], th_in[sel], th_out[sel], al[f"{TQ}.{IN_TQ}"][sel], al[f"{TQ}.{OUT_TQ}"][sel],
                             min_input_rpm=MIN_EFFICIENCY_RPM, rated_torque_nm=info.rated_torque_nm)
    if (start > 0 or math.isfinite(load.ripple_nm)) and res.valid:
        steady = (f"over the steady running {t_all[start]:.3f}-{t_all[-1]:.3f} s (input speed within "
                  f"+-{STEADY_SPEED_FRACTION:.1%}, {load.judged.removesuffix(', whose elastic twist is in the TE')})")
        res.reason = "; ".join(x for x in (steady, res.reason) if x)
    return res


def _te_at_steady_load(al: Aligned, th_in: np.ndarray, th_out: np.ndarray, ok: np.ndarray, info: ReducerInfo
                       ) -> TEResult:
    """TE over the window's steady-load tail (all of it without a torque stream or a rating, or when the load is
    steady throughout), over its longest valid run when it has gaps; its lines are labelled from the input speed
    over those samples (not the window's mean, which a run-up before them lowers)."""
    load = _steady_load(al, ok, info)
    start = load.start
    t, a, b, v = al.t_s[start:], th_in[start:], th_out[start:], ok[start:]
    if not load.long_enough:
        return invalid(TEResult, f"the load is not steady (within +-{STEADY_LOAD_FRACTION:.1%} of rated) for "
                                 f"{MIN_STEADY_S:g} s at the end of the window: TE would be the elastic twist"
                                 f"{load.refusal}", float(al.t_s[0]), float(al.t_s[-1]))
    rpm = float(rad_s_to_rpm((a[v][-1] - a[v][0]) / (t[v][-1] - t[v][0]))) if np.sum(v) > 1 else math.nan
    chars = info.characteristic_hz(rpm)
    res = transmission_error(t, a, b, info.ratio, chars) if np.all(v) else \
        _te_longest_run(t, a, b, v, info.ratio, chars)
    if start > 0:
        before = "a gap or NaN ends the steady stretch" if not np.all(ok[:start]) else "before it the load changes"
        note = f"TE over the steady-load tail {t[0]:.3f}-{t[-1]:.3f} s ({load.judged}); {before}"
        res.reason = "; ".join(x for x in (res.reason, note) if x)
    elif math.isfinite(load.ripple_nm):  # steady throughout, but for its ripple
        res.reason = "; ".join(x for x in (res.reason, f"TE over the whole window ({load.judged})") if x)
    if not np.all(ok):
        res.valid = False  # as every figure of a window with gaps
    return res


def _te_longest_run(t: np.ndarray, th_in: np.ndarray, th_out: np.ndarray, ok: np.ndarray, ratio: float,
                    chars: dict[str, float]) -> TEResult:
    """TE over the longest run of valid samples (a spectrum needs equally spaced samples), marked invalid."""
    idx = np.nonzero(ok)[0]
    if len(idx) == 0:
        return invalid(TEResult, "no valid samples")
    breaks = np.nonzero(np.diff(idx) > 1)[0]
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(idx) - 1]])
    k = int(np.argmax(ends - starts))
    run = idx[starts[k]:ends[k] + 1]
    res = transmission_error(t[run], th_in[run], th_out[run], ratio, chars)
    res.valid = False
    res.reason = f"gaps or NaN: TE over the longest valid run ({len(run)} of {len(ok)} samples)"
    return res
