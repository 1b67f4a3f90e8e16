"""A run's sensor streams as Parquet tables, one file per stream in a directory, for pandas, polars or DuckDB.

`rv-rig simulate --program P --out DIR` writes them; `rv-rig analyze DIR` and `rv-rig compare` read them back into the
same sample blocks as a bag or an .npz. A stream's sample rate is its own (encoders, torque flanges, accelerometer),
so each has its own table:

    DIR/<stream>.parquet   columns t_s (float64, s), seq (int64), then one float64 column per channel in the
                           stream's order, each channel's unit in its field metadata ("unit", SI)

The schema metadata under "rv_rig" (JSON) holds the stream's layout (stream, t0_s, period_s, seq0) and the run's
context (preset, program, ratio, rated torque, ...), the same in every table. A table whose samples are not the
contiguous, equally spaced run its metadata states (rows dropped or reordered by a filter) is refused by name: the
estimators assume equally spaced samples, and a gap must come from the sequence numbers of a bag, not a table.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rv_analysis.results import dumps_strict
from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.files import written_whole

META_KEY = b"rv_rig"
SUFFIX = ".parquet"


class StreamTableError(ValueError):
    """A directory or table that is not a readable set of rv-rig stream tables."""


def is_stream_table_directory(path: str | Path) -> bool:
    """Whether path is a directory of stream tables: it holds .parquet files and is not a rosbag2 bag (no
    metadata.yaml, no .mcap or .db3)."""
    p = Path(path)
    if not p.is_dir() or (p / "metadata.yaml").exists():
        return False
    names = [c.name for c in p.iterdir()]
    return any(n.endswith(SUFFIX) for n in names) and not any(n.endswith((".mcap", ".db3")) for n in names)


def target_problem(directory: str | Path) -> str | None:
    """Why stream tables cannot be written to directory (None: they can): it must be new, empty, or hold stream
    tables only (an earlier run's, which are replaced)."""
    d = Path(directory)
    if d.exists() and not d.is_dir():
        return "exists and is not a directory"
    if d.is_dir():
        others = sorted(c.name for c in d.iterdir() if not c.name.endswith(SUFFIX))
        if others:
            return (f"holds other files ({', '.join(others[:3])}{', ...' if len(others) > 3 else ''}); stream tables "
                    f"go into a new or empty directory, or one of earlier stream tables")
    return None


def save_stream_tables(directory: str | Path, streams: dict[str, SampleBlock], meta: dict | None = None) -> list[Path]:
    """Write each stream (one block each) to directory/<stream>.parquet; returns the files in stream order.

    The directory is created; one that exists must be empty or hold stream tables only (target_problem), whose old
    tables are removed first, so that no stream of an earlier run is left beside this one's."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    d = Path(directory)
    problem = target_problem(d)
    if problem:
        raise StreamTableError(f"{d}: {problem}")
    for old in d.glob(f"*{SUFFIX}"):
        old.unlink()
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in sorted(streams):
        b = streams[name]
        if "/" in name or name in ("", ".", ".."):
            raise StreamTableError(f"stream name {name!r} cannot name a file")
        if "t_s" in b.channels or "seq" in b.channels:
            raise StreamTableError(f"stream {name}: a channel named t_s or seq clashes with the table's own columns")
        layout = {"stream": name, "t0_s": b.t0_s, "period_s": b.period_s, "seq0": b.seq0, "run": meta or {}}
        fields = [pa.field("t_s", pa.float64(), metadata={"unit": "s"}), pa.field("seq", pa.int64())]
        fields += [pa.field(c, pa.float64(), metadata={"unit": u}) for c, u in zip(b.channels, b.units)]
        columns = [b.times_s(), b.seq()] + [np.ascontiguousarray(b.data[:, k], dtype=float)
                                             for k in range(len(b.channels))]
        table = pa.table(columns, schema=pa.schema(fields, metadata={META_KEY: dumps_strict(layout, default=str)}))
        path = d / f"{name}{SUFFIX}"
        with written_whole(path) as temp:
            pq.write_table(table, temp, compression="zstd")
        paths.append(path)
    return paths


def load_stream_tables(directory: str | Path) -> tuple[dict[str, SampleBlock], dict]:
    """Read a directory written by save_stream_tables: (streams, the run's context)."""
    d = Path(directory)
    files = sorted(d.glob(f"*{SUFFIX}")) if d.is_dir() else []
    if not files:
        raise StreamTableError(f"{d}: no stream tables (*{SUFFIX}) there")
    streams: dict[str, SampleBlock] = {}
    run: dict = {}
    for path in files:
        block, run = _read_table(path)
        streams[block.stream] = block
    return streams, run


def _read_table(path: Path) -> tuple[SampleBlock, dict]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise StreamTableError(f"{path}: not a readable Parquet table ({exc})") from None
    raw = (table.schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise StreamTableError(f"{path}: no rv-rig stream layout in its schema metadata ('rv_rig'): not written by "
                               f"`rv-rig simulate --program`")
    try:
        layout = json.loads(raw)
    except ValueError as exc:
        raise StreamTableError(f"{path}: its stream layout is malformed ({exc})") from None
    if not isinstance(layout, dict) or "stream" not in layout:
        raise StreamTableError(f"{path}: not a stream table (its 'rv_rig' metadata names no stream; a constant "
                               f"case's table of model series is none)")
    try:
        stream, t0, period, seq0 = str(layout["stream"]), float(layout["t0_s"]), float(layout["period_s"]), \
            int(layout["seq0"])
    except (ValueError, KeyError, TypeError) as exc:
        raise StreamTableError(f"{path}: its stream layout is malformed (missing or bad {exc})") from None
    names = table.schema.names
    if names[:2] != ["t_s", "seq"] or len(names) < 3:
        raise StreamTableError(f"{path}: expected columns t_s, seq and at least one channel, found {names}")
    channels = tuple(names[2:])
    units = tuple(((table.schema.field(c).metadata or {}).get(b"unit", b"")).decode() for c in channels)
    seq = table.column("seq").to_numpy()
    n = len(seq)
    if not np.array_equal(seq, seq0 + np.arange(n, dtype=np.int64)):
        raise StreamTableError(f"{path}: its samples are not the contiguous run seq {seq0}..{seq0 + n - 1} its "
                               f"metadata states (rows dropped or reordered?)")
    t = table.column("t_s").to_numpy()
    if n and not np.allclose(t, t0 + period * np.arange(n), rtol=0.0, atol=1e-9 + 1e-9 * abs(t0)):
        raise StreamTableError(f"{path}: its t_s column is not t0_s + k * period_s ({t0:g} s, {period:g} s)")
    data = np.column_stack([table.column(c).to_numpy(zero_copy_only=False).astype(float) for c in channels]) \
        if n else np.zeros((0, len(channels)))
    try:
        block = SampleBlock(stream, t0, period, seq0, channels, units, data)
    except ValueError as exc:
        raise StreamTableError(f"{path}: {exc}") from None
    return block, layout.get("run") or {}
