"""Read the contract's block streams from a rosbag2 bag (MCAP or sqlite3, any recorder) into sample blocks.

Decoding uses rosbags (no ROS install needed), so a bag from a real rig analyzes like one from the simulator.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.codec import BlockDecodeError, pointcloud2_to_block
from rv_msgs_py.contract import BLOCK_STREAMS, DEFAULT_NAMESPACE, block_topic

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader


class BagError(ValueError):
    """The source is not a readable rosbag2 bag, or holds none of the contract's block topics."""


BAG_FILE_SUFFIXES = (".mcap", ".db3")  # the storage files of a rosbag2 bag that rosbags reads
CONTEXT_RECORD = "rv_rig_context"  # the MCAP metadata record in which rv-rig's recorder keeps the run's context


def run_context(path: str | Path) -> dict:
    """The run's context (preset, program, seed, ...) from the bag's MCAP metadata records, values JSON-decoded;
    {} when the bag has none (a real rig's recorder, a sqlite3 bag) or they cannot be read: the context is optional,
    the streams are what a bag must have."""
    import json

    from mcap.reader import make_reader

    p = Path(path)
    files = sorted(p.glob("*.mcap")) if p.is_dir() else [p] if p.suffix == ".mcap" else []
    context: dict = {}
    for f in files:
        try:
            with open(f, "rb") as fh:
                for record in make_reader(fh).iter_metadata():
                    if record.name == CONTEXT_RECORD:
                        context.update({k: json.loads(v) for k, v in record.metadata.items()})
        except Exception:  # noqa: BLE001 - a damaged file's context is left out; its streams report the damage
            continue
        if context:
            break
    return context


def block_namespaces(topics: list[str]) -> list[str]:
    """The namespaces under which `topics` hold any of the contract's block topics (<ns>/blocks/<stream>), sorted."""
    found = set()
    for t in topics:
        for s in BLOCK_STREAMS:
            suffix = block_topic("", s)  # /blocks/<stream>
            if t.endswith(suffix):
                found.add(t[: -len(suffix)] or "/")
    return sorted(found)


def open_bag(path: str | Path) -> AnyReader:
    """An opened rosbags AnyReader on the bag at `path` (its directory, or one of its .mcap files); the caller closes
    it. BagError, naming the path and why, where it cannot: no such path; a directory without metadata.yaml (a
    recorder that was killed leaves none, or MCAP files cut short: the error then names `rv-rig bag recover`);
    anything rosbags cannot read."""
    from rosbags.highlevel import AnyReader

    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    has_mcap = any(p.glob("*.mcap")) if p.is_dir() else p.suffix == ".mcap"
    recover = f"`rv-rig bag recover {p if p.is_dir() else p.parent}` rebuilds it"
    if p.is_dir() and not (p / "metadata.yaml").exists():
        if has_mcap:
            raise BagError(f"{p}: MCAP files but no metadata.yaml (a recorder killed before it closed the bag "
                           f"leaves none): {recover}")
        raise BagError(f"{p}: not a rosbag2 bag (its directory would hold metadata.yaml)")
    if p.is_file() and p.suffix not in BAG_FILE_SUFFIXES:
        raise BagError(f"{p}: not a rosbag2 bag (a bag is a directory holding metadata.yaml, or one of its "
                       f"{' or '.join(BAG_FILE_SUFFIXES)} files)")
    try:
        reader = AnyReader([p])  # a file of a kind rosbags does not know fails here, before open()
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags' errors for an unreadable file vary: one clear error
        hint = f"; if its recorder was killed, {recover}" if has_mcap else ""
        raise BagError(f"{p}: not a readable rosbag2 bag ({exc}){hint}") from None
    return reader


def blocks_from_bag(path: str | Path, namespace: str | None = None) -> dict[str, list[SampleBlock]]:
    """{stream: blocks} for every contract block topic in the bag under `namespace` (None: the one namespace the
    bag's block topics are under, /rv unless the run set another); BagError with a clear message otherwise."""
    p = Path(path)
    reader = open_bag(p)
    out: dict[str, list[SampleBlock]] = {}
    try:
        if namespace is None:
            found = block_namespaces([c.topic for c in reader.connections])
            if len(found) > 1:
                raise BagError(f"{p}: block topics under several namespaces ({', '.join(found)}): say which "
                               "(--namespace)")
            namespace = found[0] if found else DEFAULT_NAMESPACE
        wanted = {block_topic(namespace, s): s for s in BLOCK_STREAMS}
        conns = [c for c in reader.connections if c.topic in wanted]
        if not conns:
            topics = sorted({c.topic for c in reader.connections})
            raise BagError(f"{p}: none of the block topics {sorted(wanted)} "
                           f"(the bag has: {', '.join(topics) or 'none'})")
        try:
            for conn, _t, raw in reader.messages(connections=conns):
                stream = wanted[conn.topic]
                msg = reader.deserialize(raw, conn.msgtype)
                try:
                    out.setdefault(stream, []).append(pointcloud2_to_block(msg, stream))
                except BlockDecodeError as exc:
                    raise BagError(f"{p}: {exc}") from None
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - a truncated or corrupt file: one clear error
            raise BagError(f"{p}: unreadable past {sum(len(v) for v in out.values())} block(s): {exc}") from None
    finally:
        reader.close()
    if not out:
        raise BagError(f"{p}: the block topics hold no messages")
    return out
