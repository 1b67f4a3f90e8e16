"""A minimal recorder node: every topic of the contract, serialized CDR as received, into a rosbag2 MCAP bag
(directory with metadata.yaml, written by the rosbags writer). Closes the bag properly on SIGINT/SIGTERM.

    python -m rv_rig.recorder --ros-args -p output:=bags/run -p namespace:=/rv
"""

from __future__ import annotations

import sys
from pathlib import Path

from rclpy.node import Node

from rv_msgs_py.contract import BLOCK_STREAMS, DEFAULT_NAMESPACE, TOPICS, block_topic, qos_blocks, qos_commands, \
    qos_display, qos_figures, topic


def contract_topics(ns: str) -> list[tuple[str, str, object]]:
    """(topic, ROS type, QoS) of every topic the contract defines (services aside)."""
    out = [(block_topic(ns, s), "sensor_msgs/msg/PointCloud2", qos_blocks()) for s in BLOCK_STREAMS]
    out += [(topic(ns, TOPICS["joint_states"]), "sensor_msgs/msg/JointState", qos_display()),
            (topic(ns, TOPICS["torque_input"]), "geometry_msgs/msg/WrenchStamped", qos_display()),
            (topic(ns, TOPICS["torque_output"]), "geometry_msgs/msg/WrenchStamped", qos_display()),
            (topic(ns, TOPICS["imu"]), "sensor_msgs/msg/Imu", qos_display()),
            (topic(ns, TOPICS["figures"]), "diagnostic_msgs/msg/DiagnosticArray", qos_figures()),
            ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", qos_figures())]
    out += [(topic(ns, TOPICS[k]), "std_msgs/msg/Float64", qos_commands())
            for k in ("cmd_input_speed", "cmd_input_position", "cmd_load_torque")]
    out.append((topic(ns, TOPICS["cmd_lock_input"]), "std_msgs/msg/Bool", qos_commands()))
    return out


def message_class(rtype: str):
    """'sensor_msgs/msg/PointCloud2' -> the Python message class."""
    import importlib

    pkg, kind, name = rtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("rv_recorder")
        self.declare_parameter("output", "bags/run")
        self.declare_parameter("namespace", DEFAULT_NAMESPACE)
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        out = Path(self.get_parameter("output").value)
        if out.exists():
            raise ValueError(f"output {out} exists: refusing to overwrite a bag")
        out.parent.mkdir(parents=True, exist_ok=True)
        self.writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.path = out
        store = get_typestore(Stores.ROS2_JAZZY)
        self.counts: dict[str, int] = {}
        for name, rtype, qos in contract_topics(self.get_parameter("namespace").value):
            conn = self.writer.add_connection(name, rtype, typestore=store)
            self.counts[name] = 0
            self.create_subscription(message_class(rtype), name, lambda data, c=conn, n=name: self._write(c, n, data),
                                     qos, raw=True)
        self.get_logger().info(f"recording {len(self.counts)} topics to {out}")

    def _write(self, conn, name: str, data: bytes) -> None:
        self.writer.write(conn, self.get_clock().now().nanoseconds, data)
        self.counts[name] += 1

    def close(self) -> None:
        self.writer.close()
        print(f"rv_recorder: closed {self.path}: {sum(self.counts.values())} messages", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    from rv_msgs_py.ros import run_node

    return run_node(RecorderNode, "rv_recorder", lambda n: n.close(), argv)


if __name__ == "__main__":
    sys.exit(main())
