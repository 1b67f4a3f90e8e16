"""The rig's ROS 2 interface contract: topic names, message types, QoS, frames, units, rates.

Everything here uses standard common_interfaces types only (a pip-only ROS install cannot build custom messages),
so that a real rig's driver can publish the same topics. All topics but /diagnostics and /clock live under a
namespace: the nodes' `namespace` parameter, else their own ROS namespace (__ns), /rv at the root
(rv_msgs_py.ros.topic_namespace).

| topic (under ns)            | type                              | QoS        | rate                  | content |
| blocks/encoders             | sensor_msgs/PointCloud2           | BLOCKS     | 100 msg/s (10 ms)     | input_angle_rad, output_angle_rad |
| blocks/torque               | sensor_msgs/PointCloud2           | BLOCKS     | 100 msg/s             | input_torque_nm, output_torque_nm |
| blocks/accel                | sensor_msgs/PointCloud2           | BLOCKS     | 100 msg/s             | housing_accel_x/y/z_m_s2 |
| blocks/temperature          | sensor_msgs/PointCloud2           | BLOCKS     | <= 100 msg/s (10 Hz)  | case_temperature_k (a block per sample at 10 Hz) |
| joint_states                | sensor_msgs/JointState            | DISPLAY    | <= 1 kHz (def. 200 Hz)| input_shaft, output_shaft: position rad, velocity rad/s, effort N.m |
| torque/input, torque/output | geometry_msgs/WrenchStamped       | DISPLAY    | display rate          | torque.z N.m, frame rv_input_flange / rv_output_flange |
| imu/housing                 | sensor_msgs/Imu                   | DISPLAY    | display rate          | linear_acceleration m/s^2 (orientation unknown: covariance[0] = -1) |
| temperature/case            | sensor_msgs/Temperature           | DISPLAY    | thermometer rate      | degrees Celsius (the message's unit), variance 0 (unknown) |
| cmd/input_speed             | std_msgs/Float64                  | COMMANDS   | any                   | rad/s, speed control |
| cmd/input_position          | std_msgs/Float64                  | COMMANDS   | any                   | rad (input shaft), position control |
| cmd/load_torque             | std_msgs/Float64                  | COMMANDS   | any                   | N.m, positive brakes positive rotation |
| cmd/lock_input              | std_msgs/Bool                     | COMMANDS   | any                   | clamp / release the input |
| figures                     | diagnostic_msgs/DiagnosticArray   | FIGURES    | configurable (2 Hz)   | live figures, one status per family, key "name [unit]" |
| /diagnostics                | diagnostic_msgs/DiagnosticArray   | FIGURES    | 1 Hz                  | node health (overruns, gaps) |
| sim/start, sim/stop, sim/reset | std_srvs/Trigger               | services   |                       | program control |
| analysis/tare               | std_srvs/Trigger                  | services   |                       | retake the angle tare from the no-load run that opens the blocks received next |
| /clock                      | rosgraph_msgs/Clock               | CLOCK      | per block (fast pacing) | sim time |

Block layout (PointCloud2, one message per block of one stream): header.stamp = time of the block's first sample,
header.frame_id = the stream's frame; height = 1, width = number of samples; fields, all FLOAT64 little-endian,
point_step = 8 * (2 + channels): "seq" (the sample's sequence number, exact to 2^53), "t_offset_s" (its time minus
the stamp: k * period exactly), then one field per channel named with its unit suffix (e.g. "input_angle_rad").
The sample period is t_offset_s[1] - t_offset_s[0] (a block of one sample carries none: its stream's other blocks
or their stamps give it); a consumer detects loss from "seq", and a new run (the sim's reset, a driver's restart)
from "seq" going back to where its run began (rv_msgs_py.blocks.starts_new_run). PointCloud2 is chosen
because it is the standard type that is stamped and self-describing (names, types, offsets per field) and carries
a table of any length in one message; MultiArray has no header, and the audio_common pattern needs a second topic.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # rclpy only where a QoS is asked for: the contract's names import without ROS
    from rclpy.qos import QoSProfile

DEFAULT_NAMESPACE = "/rv"
BLOCK_STREAMS = ("encoders", "torque", "accel", "temperature")
FRAMES = {"encoders": "rv_shafts", "torque": "rv_flanges", "accel": "rv_housing_accelerometer",
          "temperature": "rv_case_thermometer"}
# the display topics' frames of the two torque flanges (torque/input, torque/output: torque about z, positive in
# the shaft's positive sense); the torque blocks carry both flanges under FRAMES["torque"]
FLANGE_FRAMES = {"input": "rv_input_flange", "output": "rv_output_flange"}
JOINTS = ("input_shaft", "output_shaft")
# the figures topic's families, one DiagnosticStatus each ("rv_analysis/<family>"), in this order (rv_analysis
# computes them: rv_analysis.figures)
FIGURE_FAMILIES = ("stiffness", "hysteresis", "lost_motion", "te", "vibration", "efficiency", "thermal")
DEFAULT_BLOCK_S = 0.01
DEFAULT_DISPLAY_RATE_HZ = 200.0
MAX_DISPLAY_RATE_HZ = 1000.0


def namespace_problem(namespace: str) -> str | None:
    """Why `namespace` cannot hold the contract's topics, or None: ROS 2's name rules (tokens of letters, digits and
    underscores, none starting with a digit, between single slashes; absolute, or relative to the node's own
    namespace) and not the root, where /diagnostics is (the contract's topics are always under a namespace)."""
    import re

    tokens = namespace[1:].split("/") if namespace.startswith("/") else namespace.split("/")
    if not namespace.strip("/"):
        return "the root: the contract's topics go under a namespace (e.g. /rv, the default)"
    bad = [t for t in tokens if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", t)]
    if bad:
        what = "an empty token (a doubled or trailing slash)" if "" in bad else f"the token {bad[0]!r}"
        return (f"{what}: a ROS 2 namespace is tokens of letters, digits and underscores, none starting with a "
                f"digit, between single slashes")
    return None


def topic(namespace: str, name: str) -> str:
    """Absolute topic name under the namespace ('/rv' + 'blocks/encoders' -> '/rv/blocks/encoders')."""
    if name.startswith("/"):
        return name
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{name}"


def block_topic(namespace: str, stream: str) -> str:
    return topic(namespace, f"blocks/{stream}")


TOPICS = {
    "joint_states": "joint_states", "torque_input": "torque/input", "torque_output": "torque/output",
    "imu": "imu/housing", "temperature": "temperature/case", "cmd_input_speed": "cmd/input_speed",
    "cmd_input_position": "cmd/input_position",
    "cmd_load_torque": "cmd/load_torque", "cmd_lock_input": "cmd/lock_input", "figures": "figures",
    "srv_start": "sim/start", "srv_stop": "sim/stop", "srv_reset": "sim/reset", "srv_tare": "analysis/tare",
}


def qos_blocks() -> QoSProfile:
    """Lossless full-rate blocks: reliable, keep the last 500 blocks (5 s at 10 ms blocks)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=500, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def qos_display() -> QoSProfile:
    """Per-sample display topics for plotting tools: best effort, shallow."""
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


def qos_commands() -> QoSProfile:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def qos_figures() -> QoSProfile:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def qos_clock() -> QoSProfile:
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
