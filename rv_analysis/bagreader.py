"""Read the contract's block streams from a rosbag2 bag (MCAP or sqlite3, any recorder) into sample blocks.

Decoding uses rosbags (no ROS install needed), so a bag from a real rig analyzes like one from the simulator.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.contract import BLOCK_STREAMS, DEFAULT_NAMESPACE, block_topic


class BagError(ValueError):
    """The source is not a readable rosbag2 bag, or holds none of the contract's block topics."""


def _to_block(msg, stream: str) -> SampleBlock:
    names = [f.name for f in msg.fields]
    if names[:2] != ["seq", "t_offset_s"] or any(f.datatype != 8 for f in msg.fields):
        raise BagError(f"{stream}: fields {names} are not the block layout")
    n_fields = len(names)
    data = np.frombuffer(bytes(msg.data), dtype=">f8" if msg.is_bigendian else "<f8")
    if data.size != msg.width * n_fields or msg.width < 1:
        raise BagError(f"{stream}: a block's data size does not match its width")
    table = data.reshape(msg.width, n_fields)
    period = float(table[1, 1] - table[0, 1]) if msg.width > 1 else 1.0
    t0 = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    from rv_msgs_py.codec import _unit_of

    chans = tuple(names[2:])
    return SampleBlock(stream, t0, period, int(table[0, 0]), chans, tuple(_unit_of(c) for c in chans),
                       np.array(table[:, 2:]))


def blocks_from_bag(path: str | Path, namespace: str = DEFAULT_NAMESPACE) -> dict[str, list[SampleBlock]]:
    """{stream: blocks} for every contract block topic in the bag; BagError with a clear message otherwise."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    try:
        reader = AnyReader([p])
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError) as exc:
        raise BagError(f"{p}: not a readable rosbag2 bag ({exc})") from None
    out: dict[str, list[SampleBlock]] = {}
    try:
        wanted = {block_topic(namespace, s): s for s in BLOCK_STREAMS}
        conns = [c for c in reader.connections if c.topic in wanted]
        if not conns:
            topics = sorted({c.topic for c in reader.connections})
            raise BagError(f"{p}: none of the block topics {sorted(wanted)} (the bag has: {', '.join(topics) or 'none'})")
        try:
            for conn, _t, raw in reader.messages(connections=conns):
                stream = wanted[conn.topic]
                out.setdefault(stream, []).append(_to_block(reader.deserialize(raw, conn.msgtype), stream))
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - a truncated or corrupt file: one clear error
            raise BagError(f"{p}: unreadable past {sum(len(v) for v in out.values())} block(s): {exc}") from None
    finally:
        reader.close()
    if not out:
        raise BagError(f"{p}: the block topics hold no messages")
    return out
