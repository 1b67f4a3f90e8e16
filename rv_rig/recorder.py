"""The recorder node: the contract's topics, serialized CDR as received, into a rosbag2 MCAP bag (rv_rig.bag):
the QoS each topic's publishers offered (found by discovery, as ros2 bag record does; a best-effort publisher is
followed by a best-effort subscription, which a reliable one would not match) in the channels and metadata.yaml,
the run's context as MCAP metadata, zstd chunks, split by size / duration, stopping cleanly above a free-space
floor, sequence gaps counted per block topic. Closes the bag on SIGINT/SIGTERM; after a
SIGKILL, `rv-rig bag recover DIR` rebuilds it.

A topic's first messages can arrive before discovery reports the publisher that sent them (seen under load for
every block topic). They are held, not written, until its publishers are discovered (polled every OFFER_POLL_S) or
for at most `offer_grace_s` (then written with no offers, and a warning): a channel's offers cannot change once it is
written, and without them a replay falls back to the contract's QoS.

    python -m rv_rig.recorder --ros-args -p output:=bags/run -p namespace:=/rv
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile

from rv_msgs_py.blocks import SequenceTracker
from rv_msgs_py.contract import (BLOCK_STREAMS, TOPICS, block_topic, qos_blocks, qos_commands,
                                 qos_display, qos_figures, topic)
from rv_msgs_py.ros import (NAMESPACE_PARAM_HELP, new_peer_endpoints, other_type_text, param_descriptor,
                            topic_namespace, warn_unknown_parameters)
from rv_rig.qos import from_rclpy

OFFER_POLL_S = 0.5  # s between looks at each topic's publishers and their offered QoS


def contract_topics(ns: str) -> list[tuple[str, str, object]]:
    """(topic, ROS type, QoS) of every topic the contract defines (services aside)."""
    out = [(block_topic(ns, s), "sensor_msgs/msg/PointCloud2", qos_blocks()) for s in BLOCK_STREAMS]
    out += [(topic(ns, TOPICS["joint_states"]), "sensor_msgs/msg/JointState", qos_display()),
            (topic(ns, TOPICS["torque_input"]), "geometry_msgs/msg/WrenchStamped", qos_display()),
            (topic(ns, TOPICS["torque_output"]), "geometry_msgs/msg/WrenchStamped", qos_display()),
            (topic(ns, TOPICS["imu"]), "sensor_msgs/msg/Imu", qos_display()),
            (topic(ns, TOPICS["temperature"]), "sensor_msgs/msg/Temperature", qos_display()),
            (topic(ns, TOPICS["figures"]), "diagnostic_msgs/msg/DiagnosticArray", qos_figures()),
            ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", qos_figures())]
    out += [(topic(ns, TOPICS[k]), "std_msgs/msg/Float64", qos_commands())
            for k in ("cmd_input_speed", "cmd_input_position", "cmd_load_torque")]
    out.append((topic(ns, TOPICS["cmd_lock_input"]), "std_msgs/msg/Bool", qos_commands()))
    return out


def message_class(rtype: str) -> type:
    """'sensor_msgs/msg/PointCloud2' -> the Python message class."""
    import importlib

    pkg, kind, name = rtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("rv_recorder")
        p, d = self.declare_parameter, param_descriptor
        p("output", "bags/run", d("the bag's directory (rosbag2 layout; must not exist yet)"))
        p("namespace", "", d(NAMESPACE_PARAM_HELP))
        p("split_size_mb", 0.0, d("start a new .mcap file past this size, MiB (0: never)", 0.0, 1e7))
        p("split_duration_s", 0.0, d("start a new .mcap file past this much recorded time, s (0: never)", 0.0, 1e7))
        p("min_free_mb", 200.0, d("stop cleanly (exit code 3) when the disk's free space falls below this, MiB", 0.0,
                                  1e15))
        p("context_file", "", d("JSON of the run's context (preset, program, ...) for the bag's MCAP metadata"))
        p("offer_grace_s", 2.0, d("hold a topic's first messages at most this long for its publishers' QoS offers, s",
                                  0.0, 60.0))
        warn_unknown_parameters(self)
        from rv_rig.bag import Rosbag2Writer

        g = lambda n: self.get_parameter(n).value  # noqa: E731
        out = Path(g("output"))
        context = json.loads(Path(g("context_file")).read_text()) if g("context_file") else {}
        try:
            self.writer = Rosbag2Writer(out, context=context, split_size_bytes=int(g("split_size_mb") * 2 ** 20),
                                        split_duration_s=float(g("split_duration_s")),
                                        min_free_bytes=int(g("min_free_mb") * 2 ** 20))
        except OSError as exc:  # it exists, or cannot be made: the parameter and the OS's reason
            why = "it exists, and a bag is never overwritten" if out.exists() else exc.strerror or str(exc)
            raise ValueError(f"output = {str(out)!r}: cannot start a bag there: {why}") from None
        self.path = out
        self.offer_grace_s = float(g("offer_grace_s"))
        self.held: dict[str, list[tuple[int, bytes]]] = {}  # topic: its messages while its publishers are unknown
        self.held_since: dict[str, float] = {}  # topic: monotonic time of its first held message, s
        self.sequences = SequenceTracker()  # per block topic
        self.lost: dict[str, int] = {}
        from sensor_msgs.msg import PointCloud2

        self._pc2 = PointCloud2
        self.subs: dict[str, tuple] = {}  # topic: (subscription, type, QoS)
        self.offers: dict[str, dict[bytes, dict]] = {}  # topic: {publisher gid: its offered QoS}
        self.looked_at: set[tuple[str, bytes]] = set()  # (topic, publisher gid) whose type was checked
        ns = topic_namespace(self, g("namespace"))
        topics = contract_topics(ns)
        block_topics = {block_topic(ns, s) for s in BLOCK_STREAMS}
        for name, rtype, qos in topics:
            # no offers until its publishers are discovered (a topic nobody published records none, as the replay
            # then says; it falls back to the contract's QoS)
            self.writer.add_topic(name, rtype, None, deferred=True)
        # the block topics' subscriptions last: the sim starts a run once each block topic has its subscribers, and
        # discovery announces a node's subscriptions in the order they are made, so that the others are matched by
        # then (made first, the display topics' were matched up to 0.3 s into a run: its first readings lost)
        for name, rtype, qos in sorted(topics, key=lambda t: t[0] in block_topics):
            self._subscribe(name, rtype, qos)
        self.create_timer(OFFER_POLL_S, self._follow_offers)
        self.get_logger().info(f"recording {len(self.writer.topics)} topics to {out}")

    def _subscribe(self, name: str, rtype: str, qos: QoSProfile) -> None:
        """A raw subscription, without rclpy's default QoS event handlers (waitables its executor takes through on
        every spin, one spin per message: its 32 cost ~0.12-0.17 ms of CPU per message, 22-28 % of the recorder's CPU
        over 6 s of seed002_run, 2026-12-24). What they would warn of is in the look at each topic's publishers
        (_update_offers): a best-effort publisher is followed, a publisher of another type is named; this
        subscription's other policies (volatile, no deadline or lease) match any publisher's."""
        from rclpy.event_handler import SubscriptionEventCallbacks

        quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
        sub = self.create_subscription(message_class(rtype), name, lambda data, n=name: self._write(n, data), qos,
                                       raw=True, event_callbacks=quiet)
        self.subs[name] = (sub, rtype, qos)

    def _update_offers(self, name: str) -> None:
        """Record the QoS the topic's publishers offer (metadata.yaml's offered_qos_profiles, as ros2 bag record
        does), and follow a best-effort publisher: a reliable subscription would not match it and record nothing."""
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        infos = self.get_publishers_info_by_topic(name)
        sub, rtype, qos = self.subs[name]
        for i in new_peer_endpoints(infos, name, self.looked_at):  # (as QosWatch names a publisher of another type)
            text = other_type_text(name, i, rtype, "subscription", "publisher")
            if text is not None:
                self.get_logger().warning(f"{text} (the contract's): it is not recorded")
        infos = [i for i in infos if i.topic_type == rtype]
        known = self.offers.setdefault(name, {})
        new = {bytes(i.endpoint_gid): asdict(from_rclpy(i.qos_profile)) for i in infos}
        if new.keys() - known.keys():
            known.update(new)
            self.writer.set_offered_qos(name, list(known.values()))  # until its first message only
        if qos.reliability == ReliabilityPolicy.RELIABLE and any(
                i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
            self.destroy_subscription(sub)
            self._subscribe(name, rtype, QoSProfile(history=qos.history, depth=qos.depth,
                                                    reliability=ReliabilityPolicy.BEST_EFFORT,
                                                    durability=DurabilityPolicy.VOLATILE))
            self.get_logger().warning(f"{name}: a publisher offers best effort, so it is recorded best effort "
                                      "(the contract asks for reliable: samples can be lost)")

    def _follow_offers(self) -> None:
        for name in self.subs:
            self._update_offers(name)
        for name in list(self.held):
            waited_s = time.monotonic() - self.held_since[name]
            if self.offers.get(name) or waited_s >= self.offer_grace_s:
                if not self.offers.get(name):
                    self.get_logger().warning(f"{name}: no publisher discovered {waited_s:.1f} s after its first "
                                              "message: recorded with no offered QoS")
                self._flush_held(name)

    def _flush_held(self, name: str) -> None:
        for t_ns, data in self.held.pop(name, []):
            self._write_now(name, t_ns, data)
        self.held_since.pop(name, None)

    def _write_now(self, name: str, t_ns: int, data: bytes) -> None:
        from rv_rig.bag import DiskFloorReached

        try:
            self.writer.write(name, t_ns, data)
        except DiskFloorReached as exc:
            self.get_logger().error(str(exc))
            raise SystemExit(3) from None

    def _write(self, name: str, data: bytes) -> None:
        t_ns = self.get_clock().now().nanoseconds
        if name not in self.offers:
            self._update_offers(name)  # a message before the first poll: its channel records the offers
        if name in self.held or (not self.offers.get(name) and self.offer_grace_s > 0.0
                                 and not self.writer.is_written(name)):
            self.held.setdefault(name, []).append((t_ns, data))  # until its publishers are discovered
            self.held_since.setdefault(name, time.monotonic())
        else:
            self._write_now(name, t_ns, data)
        if "/blocks/" in name:
            from rclpy.serialization import deserialize_message

            msg = deserialize_message(data, self._pc2)
            if msg.width and len(msg.data) >= 8:
                import struct

                seq0 = int(struct.unpack_from("<d", bytes(msg.data[:8]))[0])
                missing = self.sequences.step(name, seq0, msg.width).missing  # none across a new run (a reset)
                if missing:
                    self.lost[name] = self.lost.get(name, 0) + missing

    def close(self) -> None:
        for name in list(self.held):  # publishers still unknown: the messages are kept, with no offers
            self._flush_held(name)
        self.writer.custom_data["rv_rig.samples_lost_upstream"] = json.dumps(
            {t: self.lost.get(t, 0) for t in self.sequences.streams})
        self.writer.close()
        counts = {t.name: t.count for t in self.writer.topics.values()}
        print(f"rv_recorder: closed {self.path}: {sum(counts.values())} messages in {len(self.writer.files)} file(s); "
              f"samples lost upstream: {self.lost or 'none'}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    from rv_msgs_py.ros import run_node

    return run_node(RecorderNode, "rv_recorder", lambda n: n.close(), argv, drain_s=0.5)


if __name__ == "__main__":
    sys.exit(main())
