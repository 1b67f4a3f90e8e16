"""Sample blocks in, clean aligned arrays out: gap and duplicate detection from sequence numbers and stamps, NaN
accounting, alignment of streams at different rates on one time base, unwrapping and taring of angles.

Nothing here interpolates across a gap: samples on a common time base that fall in a gap (or next to a NaN) are
marked invalid, and the estimators refuse or split windows that contain them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rv_msgs_py.blocks import SampleBlock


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
        try:
            return self.data[:, self.channels.index(name)]
        except ValueError:
            raise KeyError(f"stream {self.name!r} has no channel {name!r} (has {', '.join(self.channels)})"
                           ) from None


def assemble(blocks: list[SampleBlock], stamp_tolerance: float = 0.25) -> Stream:
    """Join one stream's blocks in sequence order; drop duplicates, record gaps (by sequence number) and stamp
    jitter (a block's t0 against the time its sequence number implies), mark NaN samples invalid."""
    if not blocks:
        raise ValueError("no blocks")
    name = blocks[0].stream
    report = StreamReport(name)
    period = blocks[0].period_s
    seqs, ts, datas = [], [], []
    last_seq0 = None
    for b in blocks:
        if b.stream != name or b.channels != blocks[0].channels:
            raise ValueError(f"mixed streams: {name!r} and {b.stream!r}")
        if abs(b.period_s - period) > 1e-12 * period:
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


def unwrap_angle(angle_rad: np.ndarray) -> np.ndarray:
    """Unwrap an angle that may come modulo 2 pi (single-turn encoders); multi-turn angles pass unchanged."""
    a = np.asarray(angle_rad, float)
    finite = np.isfinite(a)
    out = a.copy()
    if finite.any():
        out[finite] = np.unwrap(a[finite])
    return out


def tare(x: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Subtract the mean over `mask` (e.g. the no-load samples), or the first valid sample when no mask."""
    x = np.asarray(x, float)
    if mask is not None and np.any(mask & np.isfinite(x)):
        return x - np.mean(x[mask & np.isfinite(x)])
    finite = np.nonzero(np.isfinite(x))[0]
    return x - x[finite[0]] if len(finite) else x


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


def align(streams: dict[str, Stream], rate_hz: float | None = None, t_range: tuple[float, float] | None = None
          ) -> Aligned:
    """Put streams on one time base (default: the slowest stream's clock) by linear interpolation between
    neighbouring valid samples; a base instant whose neighbours straddle a gap or a NaN is invalid."""
    if not streams:
        raise ValueError("no streams to align")
    base = min(streams.values(), key=lambda s: 1.0 / s.period_s)
    lo = max(s.t_s[0] for s in streams.values())
    hi = min(s.t_s[-1] for s in streams.values())
    if t_range is not None:
        lo, hi = max(lo, t_range[0]), min(hi, t_range[1])
    if hi <= lo:
        raise ValueError("the streams do not overlap in time")
    if rate_hz is None:
        # the slowest stream's own sample instants: no interpolation for it, nor for streams on the same clock
        rate = 1.0 / base.period_s
        t = base.t_s[(base.t_s >= lo) & (base.t_s <= hi)]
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
