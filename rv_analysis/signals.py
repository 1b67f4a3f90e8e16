"""Sample blocks in, clean aligned arrays out: gap and duplicate detection from sequence numbers and stamps, NaN
accounting, alignment of streams at different rates on one time base, unwrapping and taring of angles.

Nothing here interpolates across a gap: samples on a common time base that fall in a gap (or next to a NaN) are
marked invalid, and the estimators refuse or split windows that contain them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.signal

from rv_analysis.spectra import require_sample_rate
from rv_msgs_py.blocks import SampleBlock, channel_column, starts_new_run, stream_period_s


@dataclass
class Gap:
    """Missing samples in a stream: `missing` samples after sequence number `after_seq` (time t_s)."""

    stream: str
    after_seq: int
    missing: int
    t_s: float


@dataclass
class StreamReport:
    """What was wrong with a stream's blocks: gaps, duplicates, out-of-order or jittered blocks, NaN samples."""

    stream: str
    samples: int = 0
    gaps: list[Gap] = field(default_factory=list)
    duplicates: int = 0
    out_of_order: int = 0
    nan_samples: int = 0
    max_stamp_jitter_s: float = 0.0
    earlier_runs: int = 0  # runs before the one assembled (the sequence numbers restarted: see runs_of)
    earlier_run_samples: int = 0  # their samples, left out

    @property
    def missing(self) -> int:
        return sum(g.missing for g in self.gaps)

    def ok(self) -> bool:
        return not self.gaps and not self.duplicates and not self.out_of_order and not self.nan_samples


@dataclass
class Stream:
    """One stream's samples on its own clock: times, sequence numbers, data, and a per-sample validity mask."""

    name: str
    channels: tuple[str, ...]
    units: tuple[str, ...]
    period_s: float
    t_s: np.ndarray
    seq: np.ndarray
    data: np.ndarray
    valid: np.ndarray
    report: StreamReport

    def channel(self, name: str) -> np.ndarray:
        return channel_column(self.data, self.channels, name, self.name)


def runs_of(blocks: list[SampleBlock]) -> list[list[SampleBlock]]:
    """A stream's blocks, in the order they arrived (a bag's order), split into runs at each restart of their
    sequence numbers (starts_new_run)."""
    runs: list[list[SampleBlock]] = []
    for b in blocks:
        if not runs or starts_new_run(runs[-1][0].seq0, b.seq0):
            runs.append([])
        runs[-1].append(b)
    return runs


def assemble(blocks: list[SampleBlock], stamp_tolerance: float = 0.25) -> Stream:
    """Join one stream's blocks in sequence order; drop duplicates, record gaps (by sequence number) and stamp
    jitter (a block's t0 against the time its sequence number implies), mark NaN samples invalid. Blocks whose
    sequence numbers restart (runs_of) make several runs: the last is assembled, the earlier ones are counted in
    the report and left out (their sequence numbers would interleave with its)."""
    if not blocks:
        raise ValueError("no blocks")
    name = blocks[0].stream
    report = StreamReport(name)
    runs = runs_of(blocks)
    if len(runs) > 1:
        report.earlier_runs = len(runs) - 1
        report.earlier_run_samples = sum(b.n for r in runs[:-1] for b in r)
        blocks = runs[-1]
    period = stream_period_s(blocks)
    seqs, ts, datas = [], [], []
    last_seq0 = None
    for b in blocks:
        if b.stream != name or b.channels != blocks[0].channels:
            raise ValueError(f"mixed streams: {name!r} and {b.stream!r}")
        if b.has_period and abs(b.period_s - period) > 1e-12 * period:
            raise ValueError(f"stream {name}: sample period changes from {period} to {b.period_s} s")
        if last_seq0 is not None and b.seq0 < last_seq0:
            report.out_of_order += 1
        last_seq0 = b.seq0
        seqs.append(b.seq())
        ts.append(b.times_s())
        datas.append(b.data)
    seq = np.concatenate(seqs)
    t = np.concatenate(ts)
    data = np.concatenate(datas).astype(float)
    order = np.argsort(seq, kind="stable")
    seq, t, data = seq[order], t[order], data[order]
    keep = np.ones(len(seq), bool)
    keep[1:] = seq[1:] != seq[:-1]
    report.duplicates = int(np.sum(~keep))
    seq, t, data = seq[keep], t[keep], data[keep]
    if len(seq) > 1:
        jumps = np.nonzero(np.diff(seq) > 1)[0]
        for j in jumps:
            report.gaps.append(Gap(name, int(seq[j]), int(seq[j + 1] - seq[j] - 1), float(t[j])))
        # stamps against the sequence clock: t - (t_first + (seq - seq_first) * period)
        dev = t - (t[0] + (seq - seq[0]) * period)
        report.max_stamp_jitter_s = float(np.max(np.abs(dev)))
        if report.max_stamp_jitter_s > stamp_tolerance * period:
            # stamps disagree with the sequence numbers: trust the sequence clock, the stamp of the first sample
            t = t[0] + (seq - seq[0]) * period
    valid = np.all(np.isfinite(data), axis=1)
    report.nan_samples = int(np.sum(~valid))
    report.samples = len(seq)
    return Stream(name, blocks[0].channels, blocks[0].units, period, t, seq, data, valid, report)


def lowpass(x: np.ndarray, fs_hz: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Causal Butterworth low-pass (scipy.signal.butter, second-order sections), started in steady state at the first
    sample's value so that a series that starts steady has no start-up step. Two signals through it keep their
    time alignment (same delay), which is what a ratio of them, like eq. (8)'s stiffness, needs."""
    x = np.asarray(x, float)
    require_sample_rate(fs_hz)
    if not (np.isfinite(cutoff_hz) and 0.0 < cutoff_hz < 0.5 * fs_hz):
        raise ValueError(f"low-pass cut-off {cutoff_hz!r} Hz: must lie in (0, {0.5 * fs_hz:g}) Hz (Nyquist)")
    if len(x) == 0:
        return x.copy()
    sos = scipy.signal.butter(order, cutoff_hz, fs=fs_hz, output="sos")
    y, _ = scipy.signal.sosfilt(sos, x, zi=scipy.signal.sosfilt_zi(sos) * x[0])
    return y


def _centred_mean(x: np.ndarray, w: int) -> np.ndarray:
    """NaN-aware centred moving mean over w samples (shortened to fit at the ends): a window holding a NaN is NaN."""
    n = len(x)
    c = np.concatenate([[0.0], np.cumsum(np.where(np.isfinite(x), x, 0.0))])
    bad = np.concatenate([[0], np.cumsum(~np.isfinite(x))])
    lo = np.clip(np.arange(n) - w // 2, 0, n - w)
    mean = (c[lo + w] - c[lo]) / w
    mean[(bad[lo + w] - bad[lo]) > 0] = np.nan
    return mean


def _smoothed(t_s: np.ndarray, x: np.ndarray, smooth_s: float) -> tuple[np.ndarray, int]:
    """x smoothed by a centred moving mean over smooth_s taken twice (a triangular window 2 smooth_s wide), and the
    mean's length in samples."""
    t = np.asarray(t_s, float)
    x = np.asarray(x, float)
    n = len(x)
    dt = (t[-1] - t[0]) / (n - 1) if n > 1 else 1.0
    w = max(1, min(n, int(round(smooth_s / dt)) if dt > 0 else 1))
    return _centred_mean(_centred_mean(x, w), w), w


def held_stretches(t_s: np.ndarray, angle_rad: np.ndarray, max_speed_rad_s: float, min_s: float,
                   smooth_s: float = 0.01) -> list[tuple[int, int]]:
    """Index ranges [i0, i1) over which a shaft is held: its speed (the angle's central differences, smoothed as
    steady_tail_start smooths, so that encoder counts do not count) stays within +-max_speed_rad_s for at least
    min_s. A NaN sample ends a stretch. For a clamped input, whose static torque cycles give lost motion."""
    t = np.asarray(t_s, float)
    th = np.asarray(angle_rad, float)
    if len(t) < 3:
        return []
    speed, _ = _smoothed(t, np.gradient(th, t), smooth_s)
    held = np.abs(speed) <= max_speed_rad_s  # NaN counts as not held
    edges = np.diff(np.concatenate([[0], held.astype(np.int8), [0]]))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    return [(int(a), int(b)) for a, b in zip(starts, ends) if t[b - 1] - t[a] >= min_s]


def _smoothed_to_last_whole(t_s: np.ndarray, x: np.ndarray, smooth_s: float, start: int) -> tuple[np.ndarray, int]:
    """x smoothed as _smoothed does, and the last sample both windows cover whole (its triangle reaches the last
    sample; the last sample itself where none from `start` on is): the judgements below stop there, since nearer the
    end the windows are one-sided and a ripple no longer averages out (one-sided, seed000_prvt's last value was
    1.25 N.m off its steady mean)."""
    mean, w = _smoothed(t_s, x, smooth_s)
    n = len(x)
    return mean, (n - 1 - w if n - 1 - w >= start else n - 1)


def steady_tail_start(t_s: np.ndarray, x: np.ndarray, band: float, smooth_s: float = 0.01) -> int:
    """Index where the trailing stretch of x begins over which x, smoothed over smooth_s (a centred moving mean
    taken twice: a triangular window 2 smooth_s wide, so that mesh-frequency ripple and sensor noise do not count),
    stays within +-band of its final smoothed value. A NaN sample ends the stretch. 0 when all of x is steady,
    len(x) when not even the last sample is. Twice, because one mean's sidelobes let a strong line through:
    seed000_prvt's output torque carries a 111 N.m line at 1560 Hz (its internal mesh's second harmonic beside mode
    2), which one 10 ms mean leaves as a 5.8 N.m ripple, 1.9 % of rated, so that its TE was never reported."""
    n = len(x)
    if n == 0:
        return 0
    mean, last = _smoothed_to_last_whole(t_s, x, smooth_s, 0)
    if not np.isfinite(mean[last]):
        return n
    off = ~(np.abs(mean[:last + 1] - mean[last]) <= band)  # NaN counts as off
    idx = np.nonzero(off)[0]
    return int(idx[-1] + 1) if len(idx) else 0


def tail_ripple(t_s: np.ndarray, x: np.ndarray, start: int, smooth_s: float = 0.01) -> float:
    """Peak-to-peak of x smoothed over smooth_s as steady_tail_start smooths it, over samples start.. up to the last
    one both windows cover whole (a load's ripple about its mean, with sensor noise and lines far above 1/smooth_s
    left out); NaN where no such sample is finite."""
    if len(x) == 0:
        return math.nan
    mean, last = _smoothed_to_last_whole(t_s, x, smooth_s, start)
    seg = mean[start:last + 1]
    seg = seg[np.isfinite(seg)]
    return float(np.ptp(seg)) if len(seg) else math.nan


def unwrap_angle(angle_rad: np.ndarray, t_s: np.ndarray | None = None) -> np.ndarray:
    """Unwrap an angle that may come modulo 2 pi (a single-turn encoder, a rig's CSV); a multi-turn angle passes
    unchanged (no step between neighbouring samples exceeds pi).

    NaN samples stay NaN. The signal is split into runs at NaN samples and, given the sample times t_s, at missing
    samples (a time step over 1.5 median steps). Each run is unwrapped with np.unwrap (at most half a turn between
    samples). Across a break, the turns the missing samples may hide are found from the speed just before it: the
    next run is shifted by the whole turns that bring its first sample nearest to the extrapolation.
    """
    a = np.asarray(angle_rad, float)
    out = a.copy()
    idx = np.nonzero(np.isfinite(a))[0]
    if len(idx) == 0:
        return out
    t = np.arange(len(a), dtype=float) if t_s is None else np.asarray(t_s, float)
    split = np.diff(idx) > 1
    if t_s is not None and len(idx) > 2:
        dt = np.diff(t[idx])
        split |= dt > 1.5 * np.median(dt)
    breaks = np.nonzero(split)[0]
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [len(idx)]])
    prev = None
    for s0, s1 in zip(starts, ends):
        run = idx[s0:s1]
        seg = np.unwrap(a[run])
        if prev is not None:
            p_idx, p_val = prev
            speed = (p_val[-1] - p_val[-2]) / (t[p_idx[-1]] - t[p_idx[-2]]) if len(p_idx) > 1 else 0.0
            predicted = p_val[-1] + speed * (t[run[0]] - t[p_idx[-1]])
            seg = seg + 2.0 * np.pi * np.round((predicted - seg[0]) / (2.0 * np.pi))
        out[run] = seg
        prev = (run, seg)
    return out


class AngleUnwrapper:
    """unwrap_angle block by block: each block continues from the last two finite samples of the one before, so a
    stream unwrapped as it arrives equals the whole stream unwrapped at once (the live path keeps one per channel)."""

    def __init__(self) -> None:
        self._t = np.empty(0)
        self._x = np.empty(0)

    def feed(self, t_s: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
        """The block's samples unwrapped (times t_s, s)."""
        all_t = np.concatenate([self._t, np.asarray(t_s, float)])
        out = unwrap_angle(np.concatenate([self._x, np.asarray(angle_rad, float)]), all_t)[len(self._x):]
        all_x = np.concatenate([self._x, out])
        last = np.nonzero(np.isfinite(all_x))[0][-2:]
        self._t, self._x = all_t[last], all_x[last]
        return out


def unwrap_stream(stream: Stream, channels: tuple[str, ...]) -> Stream:
    """A copy of `stream` with the given angle channels unwrapped (see unwrap_angle)."""
    data = stream.data.copy()
    for c in channels:
        k = stream.channels.index(c)
        data[:, k] = unwrap_angle(data[:, k], stream.t_s)
    return replace(stream, data=data)


@dataclass(frozen=True)
class AngleTare:
    """Zero offsets of the input and output angles (rad, subtracted from the readings): the encoders' zeros are
    arbitrary, and the twist that enters the stiffness must be zero at no load. `source` says where they came from;
    `complete`: later samples cannot change it (the no-load run at the start has ended)."""

    input_rad: float = 0.0
    output_rad: float = 0.0
    source: str = "none"
    tared: bool = False
    complete: bool = True

    def apply(self, theta_in_rad: np.ndarray, theta_out_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return theta_in_rad - self.input_rad, theta_out_rad - self.output_rad


DEFAULT_TARE_BAND = 0.02  # |output torque| <= 2 % rated counts as no load
DEFAULT_TARE_MAX_S = 1.0  # the tare averages at most the first second of the no-load run


def _twist_at_zero_torque(twist: np.ndarray, torque_nm: np.ndarray) -> float:
    """The twist a run's samples give at zero torque: the intercept of their least-squares line on the torque
    (their mean where the torque does not vary). A run that opens as the load starts to rise holds torques up to
    the no-load band (2 % of rated): its mean twist would be the elastic twist of their mean torque (te_accuracy on
    seed002_rv: 0.012 arcmin, its dynamic stiffness at 10 % rated 7 % high). Where the torque is sensor noise about
    zero the line's slope is noise too, and the intercept the mean to within slope x mean torque."""
    var = float(np.var(torque_nm))
    if len(twist) < 3 or not var > 0.0:
        return float(np.mean(twist))
    slope = float(np.mean((torque_nm - np.mean(torque_nm)) * (twist - np.mean(twist)))) / var
    return float(np.mean(twist) - slope * np.mean(torque_nm))


def no_load_tare(theta_in_rad: np.ndarray, theta_out_rad: np.ndarray, torque_out_nm: np.ndarray, ratio: float,
                 rated_torque_nm: float, t_s: np.ndarray, band: float = DEFAULT_TARE_BAND,
                 max_s: float = DEFAULT_TARE_MAX_S) -> AngleTare:
    """The tare a test engineer takes before loading: from the run of no-load samples (|T_out| <= band * rated,
    all three finite) that opens the data, at most max_s long. The output angle is zeroed at its first sample and
    the input angle so that the twist theta_in / i - theta_out at zero torque over the run is zero (the run's mean
    twist, corrected for the torques it holds: _twist_at_zero_torque). Data that opens loaded
    is left as read (tared=False, source says why): a torque zero crossing later on (a hysteresis cycle, a
    reversal) sits inside the lost motion and is no tare."""
    th_in = np.asarray(theta_in_rad, float)
    th_out = np.asarray(theta_out_rad, float)
    tq = np.asarray(torque_out_nm, float)
    t = np.asarray(t_s, float)
    fin = np.isfinite(th_in) & np.isfinite(th_out) & np.isfinite(tq)
    first = np.nonzero(fin)[0]
    if len(first) == 0:
        return AngleTare(source="not tared: no valid sample", complete=False)
    i0 = first[0]
    ok = fin[i0:] & (np.abs(tq[i0:]) <= band * rated_torque_nm) & (t[i0:] - t[i0] <= max_s)
    n = int(np.argmin(ok)) if not ok.all() else len(ok)
    if n == 0:
        return AngleTare(source=f"not tared: the data opens loaded (|T_out| > {band * 100:g} % rated)")
    run = slice(i0, i0 + n)
    out0 = float(th_out[run][0])
    in0 = _twist_at_zero_torque(th_in[run] - ratio * th_out[run], tq[run]) + ratio * out0
    return AngleTare(in0, out0, f"no-load run at the start (|T_out| <= {band * 100:g} % rated): {n} samples, "
                                f"t = {t[run][0]:.4f} to {t[run][-1]:.4f} s", True, complete=n < len(ok))


# samples of two streams closer than this fraction of a sample period were taken at one instant: stamps count
# nanoseconds, and times near ROS time's 1.8e9 s are rounded to 0.24 us, so a window's end (another stream's newest
# sample) takes the samples within it of the period
SAME_INSTANT_FRACTION = 0.01


def in_window(t_s: np.ndarray, start_s: float, end_s: float, period_s: float) -> np.ndarray:
    """Mask of the sample times t_s (a stream's, its sample period period_s) in [start_s, end_s], its ends taking
    the samples within SAME_INSTANT_FRACTION of a period of them."""
    tol = SAME_INSTANT_FRACTION * period_s
    return (t_s >= start_s - tol) & (t_s <= end_s + tol)


@dataclass
class Aligned:
    """Several streams on one time base: arrays by 'stream.channel' name, a joint validity mask."""

    t_s: np.ndarray
    columns: dict[str, np.ndarray]
    valid: np.ndarray
    rate_hz: float
    reports: dict[str, StreamReport]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]


class NoOverlapError(ValueError):
    """Streams (within a time range) that share no stretch of time to align on."""


def align(streams: dict[str, Stream], rate_hz: float | None = None, t_range: tuple[float, float] | None = None
          ) -> Aligned:
    """Put streams on one time base (default: the slowest stream's clock) by linear interpolation between
    neighbouring valid samples; a base instant whose neighbours straddle a gap or a NaN is invalid. NoOverlapError
    where they share no time (within t_range)."""
    if not streams:
        raise ValueError("no streams to align")
    base = min(streams.values(), key=lambda s: 1.0 / s.period_s)
    lo = max(s.t_s[0] for s in streams.values())
    hi = min(s.t_s[-1] for s in streams.values())
    if t_range is not None:
        lo, hi = max(lo, t_range[0]), min(hi, t_range[1])
    if hi <= lo:
        raise NoOverlapError("the streams do not overlap in time" + (" within the window" if t_range else ""))
    if rate_hz is None:
        # the slowest stream's own sample instants: no interpolation for it, nor for streams on the same clock
        rate = 1.0 / base.period_s
        t = base.t_s[in_window(base.t_s, lo, hi, base.period_s)]
    else:
        rate = rate_hz
        t = lo + np.arange(int(np.floor((hi - lo) * rate + 1e-9)) + 1) / rate
    n = len(t)
    cols: dict[str, np.ndarray] = {}
    valid = np.ones(n, bool)
    for s in streams.values():
        idx = np.clip(np.searchsorted(s.t_s, t, side="right") - 1, 0, len(s.t_s) - 2)
        t0, t1 = s.t_s[idx], s.t_s[idx + 1]
        w = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        contiguous = (s.seq[idx + 1] - s.seq[idx]) == 1
        ok = contiguous & s.valid[idx] & s.valid[idx + 1]
        exact = np.abs(t - t0) < 1e-6 * s.period_s
        ok |= exact & s.valid[idx]
        valid &= ok
        for c_i, c in enumerate(s.channels):
            col = s.data[idx, c_i] * (1.0 - w) + s.data[idx + 1, c_i] * w
            col = np.where(exact, s.data[idx, c_i], col)
            cols[f"{s.name}.{c}"] = np.where(ok, col, np.nan)
    return Aligned(t, cols, valid, rate, {k: s.report for k, s in streams.items()})
