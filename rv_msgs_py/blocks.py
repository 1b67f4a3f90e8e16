"""The one sample-block type that flows through the whole house.

A block is a run of equally spaced samples of one stream (several channels sampled together): the simulator's sensors
make them, the ROS contract turns them into messages and back, bags store those messages, readers turn bags and CSV
files back into blocks, and the estimators consume them. Sample k of a block was taken at t0_s + k * period_s and has
sequence number seq0 + k: a consumer detects loss from the sequence numbers, and a new run (the sim's reset, a
rig driver's restart, a looped replay) from their going back to where the run began (starts_new_run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rv_msgs_py.files import written_whole


@dataclass(frozen=True)
class SampleBlock:
    """Equally spaced samples of one stream: data[k, c] is channel c at t0_s + k*period_s (SI units). A block of
    one sample read from a message carries no period (the layout's period is t_offset_s[1] - t_offset_s[0]): its
    period_s is NaN, and the stream it joins gives it one (rv_analysis.signals.assemble)."""

    stream: str
    t0_s: float
    period_s: float
    seq0: int
    channels: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray

    def __post_init__(self) -> None:
        if self.data.ndim != 2 or self.data.shape[1] != len(self.channels):
            raise ValueError(f"block {self.stream}: data shape {self.data.shape} does not match "
                             f"{len(self.channels)} channels")
        if len(self.units) != len(self.channels):
            raise ValueError(f"block {self.stream}: {len(self.units)} units for {len(self.channels)} channels")
        if not (self.period_s > 0.0 or (math.isnan(self.period_s) and self.n <= 1)):
            raise ValueError(f"block {self.stream}: sample period must be positive, got {self.period_s}")

    @property
    def n(self) -> int:
        return int(self.data.shape[0])

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.period_s

    @property
    def has_period(self) -> bool:
        """False for a single sample read from a message, which carries no period."""
        return not math.isnan(self.period_s)

    def times_s(self) -> np.ndarray:
        if self.n <= 1:
            return np.full(self.n, self.t0_s)
        return self.t0_s + self.period_s * np.arange(self.n)

    @property
    def t_last_s(self) -> float:
        """Time of the last sample (t0_s for a block of one or none)."""
        return self.t0_s + (self.n - 1) * self.period_s if self.n > 1 else self.t0_s

    def seq(self) -> np.ndarray:
        return self.seq0 + np.arange(self.n, dtype=np.int64)

    def channel(self, name: str) -> np.ndarray:
        return channel_column(self.data, self.channels, name, self.stream)


def starts_new_run(run_first_seq0: int | None, seq0: int) -> bool:
    """Whether a block whose first sequence number is seq0 starts a new run of its stream, whose current run began
    at run_first_seq0 (None: no block yet): its sequence numbers go back to or before that run's start, as after
    the sim's reset, a rig driver's restart or a looped replay. A block going back less is a duplicate or out of
    order, and stays in its run."""
    return run_first_seq0 is not None and seq0 <= run_first_seq0


@dataclass(frozen=True)
class SequenceStep:
    """What a block's first sequence number says about its stream (SequenceTracker.step)."""

    restart: bool = False  # it starts a new run (starts_new_run): nothing is lost across a restart
    missing: int = 0  # samples skipped between the stream's previous blocks and this one (lost upstream)
    duplicate: bool = False  # it goes back inside its run: a resent or out-of-order block


class SequenceTracker:
    """The sequence-number accounting of block streams, per stream: loss (the DDS message_lost event under-reports,
    so loss is counted from the numbers), duplicates, and new runs. The analysis node, the recorder and the live
    figures each keep one."""

    def __init__(self) -> None:
        self._next: dict[str, int] = {}  # one past the highest sequence number seen in the stream's current run
        self._run_first: dict[str, int] = {}  # the first sequence number of the stream's current run

    def step(self, stream: str, seq0: int, n: int) -> SequenceStep:
        """Account for the next block of `stream`: first sequence number seq0, n samples."""
        restart = starts_new_run(self._run_first.get(stream), seq0)
        expected = None if restart else self._next.get(stream)
        self._next[stream] = max(expected or 0, seq0 + n)
        if expected is None:  # the stream's first block, or a new run's
            self._run_first[stream] = seq0
            return SequenceStep(restart=restart)
        return SequenceStep(missing=max(0, seq0 - expected), duplicate=seq0 < expected)

    @property
    def streams(self) -> list[str]:
        """The streams seen, in the order their first blocks came."""
        return list(self._next)


def channel_column(data: np.ndarray, channels: tuple[str, ...], name: str, stream: str) -> np.ndarray:
    """The column of channel `name` in a (samples, channels) table; KeyError naming the stream's channels."""
    try:
        return data[:, channels.index(name)]
    except ValueError:
        raise KeyError(f"stream {stream!r} has no channel {name!r} (has {', '.join(channels)})") from None


def stream_period_s(blocks: list[SampleBlock]) -> float:
    """A stream's sample period: its first block of more than one sample gives it. Blocks of one sample carry none
    (a rig driver that publishes every sample alone, the thermometer's 10 Hz, a block's remainder): with only those,
    the period is the median of their stamps' steps over their sequence numbers' steps. ValueError when neither
    gives one."""
    period = next((b.period_s for b in blocks if b.has_period), None)
    if period is not None:
        return period
    seq = np.array([b.seq0 for b in blocks], dtype=float)
    t = np.array([b.t0_s for b in blocks])
    order = np.argsort(seq, kind="stable")
    dseq, dt = np.diff(seq[order]), np.diff(t[order])
    steps = dt[dseq > 0] / dseq[dseq > 0]
    steps = steps[np.isfinite(steps) & (steps > 0)]
    if not len(steps):
        raise ValueError(f"stream {blocks[0].stream if blocks else '?'}: no sample period (blocks of one sample, "
                         "and no two of them with increasing sequence numbers and stamps)")
    return float(np.median(steps))


def concatenate(blocks: list[SampleBlock]) -> SampleBlock:
    """Join consecutive blocks of one stream (no gap check: see rv_analysis for that); blocks of one sample each
    take their period from their stamps (stream_period_s)."""
    if not blocks:
        raise ValueError("no blocks to concatenate")
    b0 = blocks[0]
    period = stream_period_s(blocks) if sum(b.n for b in blocks) > 1 else b0.period_s
    return SampleBlock(b0.stream, b0.t0_s, period, b0.seq0, b0.channels, b0.units,
                       np.concatenate([b.data for b in blocks]))


def save_blocks_npz(path: str, blocks: dict[str, SampleBlock], meta: dict | None = None) -> None:
    """Write whole streams (one block each) to an .npz file: the format `rv-rig simulate --program` writes and
    `rv-rig analyze` reads. meta: JSON-serializable run context, stored as a string."""
    import json

    arrays: dict[str, np.ndarray] = {"streams": np.array(sorted(blocks))}
    for name, b in blocks.items():
        arrays[f"{name}.data"] = b.data
        arrays[f"{name}.header"] = np.array([b.t0_s, b.period_s, float(b.seq0)])
        arrays[f"{name}.channels"] = np.array(b.channels)
        arrays[f"{name}.units"] = np.array(b.units)
    arrays["meta_json"] = np.array(json.dumps(meta or {}, default=str))
    with written_whole(path) as temp:
        np.savez_compressed(temp, **arrays)


def load_blocks_npz(path: str) -> tuple[dict[str, SampleBlock], dict]:
    """Read a file written by save_blocks_npz: (streams, meta). ValueError naming the file for one that is not an
    npz archive (truncated, or another format) or whose contents are corrupt."""
    import os
    import zipfile
    import zlib

    if os.path.isfile(path) and not zipfile.is_zipfile(path):
        raise ValueError(f"{path}: not an npz archive (a zip of .npy arrays): the file is truncated or of another "
                         f"format")
    try:
        return _read_blocks_npz(path)
    except _NotAStreamFile:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, KeyError) as exc:  # a damaged or missing member
        raise ValueError(f"{path}: a corrupt npz archive ({exc})") from None


class _NotAStreamFile(ValueError):
    """An npz archive that holds no sensor streams."""


def _read_blocks_npz(path: str) -> tuple[dict[str, SampleBlock], dict]:
    import json

    with np.load(path, allow_pickle=False) as z:
        if "streams" not in z.files:
            raise _NotAStreamFile(f"{path}: not an rv-rig sensor-stream file (no 'streams' entry): `rv-rig "
                                  f"simulate --program` writes one; a constant case's file holds the model's series "
                                  f"instead")
        out = {}
        for name in z["streams"].tolist():
            t0, period, seq0 = z[f"{name}.header"].tolist()
            out[name] = SampleBlock(name, t0, period, int(seq0), tuple(z[f"{name}.channels"].tolist()),
                                    tuple(z[f"{name}.units"].tolist()), z[f"{name}.data"])
        meta = json.loads(str(z["meta_json"])) if "meta_json" in z.files else {}
    return out, meta
