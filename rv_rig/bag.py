"""rosbag2 bags written with the mcap library: the directory layout `ros2 bag info` / `ros2 bag play` of a Jazzy
install read (metadata.yaml version 9, `<bag>_<k>.mcap` files, profile ros2, ros2msg schemas, cdr messages, offered
QoS in each channel's metadata, zstd chunks), the run's context as MCAP metadata records, splitting by size and by
duration, a free-space floor, and recovery of a bag whose writer was killed (everything up to the last complete
chunk)."""

from __future__ import annotations

import json
import shutil
import socket
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

from rv_msgs_py.contract import BLOCK_STREAMS, DEFAULT_NAMESPACE, block_topic

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

    from rv_msgs_py.blocks import SampleBlock


BLOCK_MSGTYPE = "sensor_msgs/msg/PointCloud2"
# rv_msgs_py.contract.qos_blocks() as a publisher offers it, in rmw's enum values (keep_last 500, reliable, volatile):
# for bags written without rclpy (the sample bags, the bag benchmark, tests); a test checks it against the contract
BLOCK_QOS_OFFER = {"history": 1, "depth": 500, "reliability": 1, "durability": 2}


def qos_yaml(q: dict) -> list[dict]:
    """rosbag2's offered_qos_profiles entry for one publisher; q holds the rmw enum values (history, depth,
    reliability, durability), e.g. from an rclpy QoSProfile. Empty: none recorded."""
    if not q:
        return []
    inf = {"sec": 9223372036, "nsec": 854775807}
    return [{"history": int(q["history"]), "depth": int(q["depth"]), "reliability": int(q["reliability"]),
             "durability": int(q["durability"]), "deadline": inf, "lifespan": inf, "liveliness": 1,
             "liveliness_lease_duration": inf, "avoid_ros_namespace_conventions": False}]


def block_to_cdr(store: Typestore, block: SampleBlock) -> bytes:
    """A sample block as the contract's PointCloud2, CDR-serialized with a rosbags typestore: the way to write block
    messages into a bag without a ROS installation (layout and stamp from rv_msgs_py.codec)."""
    import numpy as np

    from rv_msgs_py.codec import FLOAT64, block_layout, split_stamp
    from rv_msgs_py.contract import FRAMES

    pc2, pf = store.types["sensor_msgs/msg/PointCloud2"], store.types["sensor_msgs/msg/PointField"]
    header, stamp = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    names, data = block_layout(block)
    sec, nsec = split_stamp(block.t0_s)
    msg = pc2(header=header(stamp=stamp(sec=sec, nanosec=nsec), frame_id=FRAMES.get(block.stream, block.stream)),
              height=1, width=block.n, fields=[pf(name=n, offset=8 * i, datatype=FLOAT64, count=1)
                                               for i, n in enumerate(names)],
              is_bigendian=False, point_step=8 * len(names), row_step=8 * len(names) * block.n,
              data=np.frombuffer(data, np.uint8), is_dense=bool(np.all(np.isfinite(block.data))))
    return bytes(store.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))


class _NoAliases(yaml.SafeDumper):
    def ignore_aliases(self, data: object) -> bool:  # plain YAML for rosbag2's parser: no &anchors
        return True


def _dump(obj: object) -> str:
    return yaml.dump(obj, Dumper=_NoAliases, sort_keys=False)


class DiskFloorReached(RuntimeError):
    """Free space fell below the floor: the bag was closed cleanly before the disk filled up."""


@dataclass
class _Topic:
    name: str
    msgtype: str
    qos: list[dict]
    count: int = 0
    channel_id: int = -1  # in the current file; -1: not registered there yet


@dataclass
class _File:
    path: Path
    start_ns: int = 0
    end_ns: int = 0
    count: int = 0


class Rosbag2Writer:
    """Write a rosbag2 MCAP bag. context: the run's context (preset, parameters, program...), stored as MCAP
    metadata records in every file (values JSON-encoded)."""

    def __init__(self, path: str | Path, context: dict | None = None, split_size_bytes: int = 0,
                 split_duration_s: float = 0.0, min_free_bytes: int = 200 * 2 ** 20, chunk_size: int = 256 * 1024):
        from rosbags.typesys import Stores, get_typestore

        self.dir = Path(path)
        if self.dir.exists():
            raise FileExistsError(f"{self.dir} exists: refusing to overwrite a bag")
        self.dir.mkdir(parents=True)
        self.context = {"software": "rv-rig", "host": socket.gethostname(),
                        "start_time_utc": datetime.now(timezone.utc).isoformat(), **(context or {})}
        self.split_size = split_size_bytes
        self.split_ns = int(split_duration_s * 1e9)
        self.min_free = min_free_bytes
        self.chunk_size = chunk_size
        self.store = get_typestore(Stores.ROS2_JAZZY)
        self.topics: dict[str, _Topic] = {}
        # the order the first file registered its channels in: every later file registers them in this order, and
        # metadata.yaml lists the topics in it, so that a topic's place in metadata.yaml is its channel id in every
        # file (rosbags' reader matches them by that)
        self._order: list[str] = []
        self.files: list[_File] = []
        self._fh = None
        self._w = None
        self._schemas: dict[str, int] = {}
        self.closed = False
        self.custom_data: dict[str, str] = {}  # into metadata.yaml (e.g. samples lost upstream per topic)
        self._open_file()
        self._write_metadata()

    def add_topic(self, name: str, msgtype: str, qos: dict | None = None, deferred: bool = False) -> None:
        """A topic and the QoS its publisher offered (qos_yaml's dict). deferred: its channel is registered in the
        first file at the topic's first message (or at the file's close, if it has none), so that set_offered_qos can
        still change what the channel records (a recorder learns its publishers' offers by discovery, after it
        subscribed); later files register every channel at their start."""
        self.topics[name] = _Topic(name, msgtype, qos_yaml(qos or {}))
        if not deferred:
            self._register(self.topics[name])

    def add_block_topics(self, streams: tuple[str, ...] | list[str] = BLOCK_STREAMS,
                         namespace: str = DEFAULT_NAMESPACE) -> None:
        """The contract's block topics of `streams` under `namespace`, each as a PointCloud2 publisher offering the
        contract's block QoS (BLOCK_QOS_OFFER): a bag written without ROS, as the recorder writes a rig's."""
        for stream in streams:
            self.add_topic(block_topic(namespace, stream), BLOCK_MSGTYPE, BLOCK_QOS_OFFER)

    def set_offered_qos(self, name: str, offers: list[dict]) -> bool:
        """The QoS each of the topic's publishers offered (qos_yaml's dicts), for its channels and metadata.yaml;
        False, and nothing changes, once the topic's channel is written: readers match a channel to its topic in
        metadata.yaml by these offers too (rosbags does), so both must stay the same (as ros2 bag record, which
        writes the offers it saw when it subscribed)."""
        if self.is_written(name):
            return False
        self.topics[name].qos = [e for q in offers for e in qos_yaml(q)]
        return True

    def is_written(self, name: str) -> bool:
        """Whether the topic's channel is registered (its offers are then fixed)."""
        return name in self._order

    def _register(self, t: _Topic) -> None:
        if t.name not in self._order:
            self._order.append(t.name)
        if t.msgtype not in self._schemas:
            text, _ = self.store.generate_msgdef(t.msgtype, ros_version=2)
            self._schemas[t.msgtype] = self._w.register_schema(t.msgtype, "ros2msg", text.encode())
        t.channel_id = self._w.register_channel(t.name, "cdr", self._schemas[t.msgtype],
                                                {"offered_qos_profiles": _dump(t.qos)})

    def _open_file(self) -> None:
        from mcap.writer import CompressionType, Writer

        f = _File(self.dir / f"{self.dir.name}_{len(self.files)}.mcap")
        self.files.append(f)
        self._fh = open(f.path, "wb")
        self._w = Writer(self._fh, chunk_size=self.chunk_size, compression=CompressionType.ZSTD)
        self._w.start(profile="ros2", library="rv-rig")
        self._w.add_metadata("rv_rig_context", {k: json.dumps(v, default=str) for k, v in self.context.items()})
        self._schemas = {}
        for t in self.topics.values():
            t.channel_id = -1
        for name in list(self._order):
            self._register(self.topics[name])

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        if self.closed:
            return
        f = self.files[-1]
        if f.count and ((self.split_size and self._fh.tell() >= self.split_size) or
                        (self.split_ns and t_ns - f.start_ns >= self.split_ns)):
            self._close_file()
            self._open_file()
            f = self.files[-1]
        if f.count % 500 == 0 and shutil.disk_usage(self.dir).free < self.min_free:
            self.close()
            raise DiskFloorReached(f"free space below {self.min_free / 2 ** 20:.0f} MiB: bag {self.dir} closed")
        t = self.topics[topic]
        if t.channel_id < 0:
            self._register(t)
        self._w.add_message(t.channel_id, log_time=t_ns, data=data, publish_time=t_ns, sequence=t.count)
        t.count += 1
        f.start_ns = min(f.start_ns, t_ns) if f.count else t_ns  # a recorder may write held messages late
        f.end_ns = max(f.end_ns, t_ns)
        f.count += 1

    def _close_file(self) -> None:
        for t in self.topics.values():  # every topic has its channel in every file, with or without messages
            if t.channel_id < 0:
                self._register(t)
        self._w.finish()
        self._fh.close()

    def close(self) -> None:
        if self.closed:
            return
        self._close_file()
        self.closed = True
        self._write_metadata()

    def _write_metadata(self) -> None:
        ordered = {n: self.topics[n] for n in self._order}
        ordered.update({n: t for n, t in self.topics.items() if n not in ordered})  # still unregistered: last
        write_metadata(self.dir, self.files, ordered, self.custom_data)


def write_metadata(bag_dir: Path, files: list, topics: dict, custom_data: dict | None = None) -> None:
    """metadata.yaml (rosbag2 version 9) for the files and topics."""
    starts = [f.start_ns for f in files if f.count]
    ends = [f.end_ns for f in files if f.count]
    start = min(starts) if starts else 0
    info = {"version": 9, "storage_identifier": "mcap", "relative_file_paths": [f.path.name for f in files],
            "duration": {"nanoseconds": (max(ends) - start) if ends else 0},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(f.count for f in files),
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.msgtype, "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos, "type_description_hash": ""},
                 "message_count": t.count} for t in topics.values()],
            "compression_format": "", "compression_mode": "", "custom_data": dict(custom_data or {}),
            "ros_distro": "jazzy",
            "files": [{"path": f.path.name, "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                       "duration": {"nanoseconds": f.end_ns - f.start_ns}, "message_count": f.count}
                      for f in files]}
    (bag_dir / "metadata.yaml").write_text(_dump({"rosbag2_bagfile_information": info}))


@dataclass
class RecoveryReport:
    bag: str
    files: list[str] = field(default_factory=list)
    messages: int = 0
    truncated_files: int = 0
    rewritten_files: int = 0  # the files cut short or without their footer; the others are left as they were


def _rewrite_mcap(fpath: Path, schemas: dict, channels: dict, msgs: list, metas: list) -> None:
    """Write fpath anew (through a temporary file beside it) from its records read back: metadata, schemas,
    channels and messages, with the summary and index a whole MCAP file ends with."""
    from mcap.writer import CompressionType, Writer

    tmp = fpath.with_suffix(".recovered")
    with open(tmp, "wb") as fo:
        w = Writer(fo, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="rv-rig recover")
        for m in metas:
            w.add_metadata(m.name, m.metadata)
        sid = {k: w.register_schema(s.name, s.encoding, s.data) for k, s in schemas.items()}
        cid = {k: w.register_channel(c.topic, c.message_encoding, sid.get(c.schema_id, 0), c.metadata)
               for k, c in channels.items()}
        for m in msgs:
            w.add_message(cid[m.channel_id], log_time=m.log_time, data=m.data, publish_time=m.publish_time,
                          sequence=m.sequence)
        w.finish()
    tmp.replace(fpath)


def recover(bag_dir: str | Path) -> RecoveryReport:
    """Rebuild a valid bag from MCAP files cut short (SIGKILL, power loss): every message of every complete chunk is
    kept; each file that was cut short or lacks its footer is rewritten with its summary and index (a whole file is
    left as it is), and metadata.yaml is rebuilt."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    d = Path(bag_dir)
    if not d.is_dir():
        what = "not a directory" if d.exists() else "no such directory"
        raise FileNotFoundError(f"{d}: {what} (a bag is a directory of .mcap files)")
    files = sorted(d.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"{d}: no .mcap files to recover")
    rep = RecoveryReport(str(d))
    out_files, topics = [], {}
    for fpath in files:
        schemas, channels, msgs, metas = {}, {}, [], []
        truncated = False
        whole = False  # read to its footer: the file has its summary and index already
        with open(fpath, "rb") as fh:
            try:
                for rec in StreamReader(fh, skip_magic=False).records:
                    if isinstance(rec, Footer):
                        whole = True
                    elif isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        msgs.append(rec)
                    elif isinstance(rec, Metadata):
                        metas.append(rec)
            except (McapError, EOFError, ValueError, OSError, Exception):  # noqa: BLE001 - the cut end of the file
                truncated = True
        rep.truncated_files += truncated
        whole = whole and not truncated
        rep.rewritten_files += not whole
        msgs = [m for m in msgs if m.channel_id in channels]  # a message of a channel the cut took away is lost
        if not whole:
            _rewrite_mcap(fpath, schemas, channels, msgs, metas)
        f = _File(fpath)
        for m in msgs:
            c = channels[m.channel_id]
            t = topics.setdefault(c.topic, _Topic(c.topic, schemas[c.schema_id].name if c.schema_id in schemas
                                                  else "", yaml.safe_load(c.metadata.get("offered_qos_profiles",
                                                                                         "[]")) or []))
            t.count += 1
            f.start_ns = m.log_time if not f.count else min(f.start_ns, m.log_time)
            f.end_ns = max(f.end_ns, m.log_time)
            f.count += 1
        out_files.append(f)
        rep.files.append(fpath.name)
        rep.messages += f.count
    write_metadata(d, out_files, topics)
    return rep
