"""Encode and decode between numpy sample blocks and the contract's messages (see contract.py for the layouts)."""

from __future__ import annotations

import math

import numpy as np

from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.contract import FRAMES, JOINTS

FLOAT64 = 8  # sensor_msgs/PointField.FLOAT64


def split_stamp(t_s: float) -> tuple[int, int]:
    """Seconds -> (sec, nanosec) of a builtin_interfaces/Time."""
    sec = math.floor(t_s)
    return int(sec), int(round((t_s - sec) * 1e9)) % 1_000_000_000


def set_stamp(msg_stamp, t_s: float) -> None:
    """Set a builtin_interfaces/Time from seconds."""
    msg_stamp.sec, msg_stamp.nanosec = split_stamp(t_s)


def stamp_to_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def block_layout(block: SampleBlock) -> tuple[tuple[str, ...], bytes]:
    """The block layout of contract.py: the field names and the little-endian FLOAT64 table (seq, t_offset_s,
    channels...). Shared by the rclpy encoder below and the ROS-free bag writer (rv_rig.bag)."""
    names = ("seq", "t_offset_s") + tuple(block.channels)
    table = np.empty((block.n, len(names)), dtype="<f8")
    table[:, 0] = block.seq()
    table[:, 1] = block.period_s * np.arange(block.n)
    table[:, 2:] = block.data
    return names, table.tobytes()


def block_to_pointcloud2(block: SampleBlock):
    """A SampleBlock as a sensor_msgs/PointCloud2 (layout in contract.py)."""
    from sensor_msgs.msg import PointCloud2, PointField

    msg = PointCloud2()
    set_stamp(msg.header.stamp, block.t0_s)
    msg.header.frame_id = FRAMES.get(block.stream, block.stream)
    names, data = block_layout(block)
    msg.fields = [PointField(name=n, offset=8 * i, datatype=FLOAT64, count=1) for i, n in enumerate(names)]
    msg.height = 1
    msg.width = block.n
    msg.is_bigendian = False
    msg.point_step = 8 * len(names)
    msg.row_step = msg.point_step * block.n
    msg.data = data
    msg.is_dense = bool(np.all(np.isfinite(block.data)))
    return msg


class BlockDecodeError(ValueError):
    """A PointCloud2 that does not follow the block layout."""


def pointcloud2_to_block(msg, stream: str) -> SampleBlock:
    """Decode a block message (an rclpy message or a rosbags one: the same attributes); raises BlockDecodeError
    (never a bare exception) when it does not fit the layout."""
    names = [f.name for f in msg.fields]
    if names[:2] != ["seq", "t_offset_s"] or any(f.datatype != FLOAT64 for f in msg.fields):
        raise BlockDecodeError(f"{stream}: fields {names} are not the block layout (seq, t_offset_s, channels...)")
    n_fields = len(names)
    if msg.point_step != 8 * n_fields or msg.height != 1 or len(msg.data) != msg.width * msg.point_step:
        raise BlockDecodeError(f"{stream}: size mismatch (width {msg.width}, point_step {msg.point_step}, "
                               f"{len(msg.data)} bytes)")
    if msg.width < 1:
        raise BlockDecodeError(f"{stream}: empty block")
    table = np.frombuffer(bytes(msg.data), dtype=">f8" if msg.is_bigendian else "<f8").reshape(msg.width, n_fields)
    seq0 = int(table[0, 0])
    period = float(table[1, 1] - table[0, 1]) if msg.width > 1 else math.nan
    if msg.width > 1 and not period > 0:
        raise BlockDecodeError(f"{stream}: sample period {period} is not positive")
    channels = tuple(names[2:])
    units = tuple(_unit_of(c) for c in channels)
    return SampleBlock(stream, stamp_to_s(msg.header.stamp), period if msg.width > 1 else 1.0, seq0, channels,
                       units, np.array(table[:, 2:], dtype=float))


def _unit_of(channel: str) -> str:
    for suffix, unit in (("_rad", "rad"), ("_nm", "N.m"), ("_m_s2", "m/s^2"), ("_rad_s", "rad/s")):
        if channel.endswith(suffix):
            return unit
    return ""


def joint_state(t_s: float, position_rad, velocity_rad_s, effort_nm):
    """sensor_msgs/JointState of the input and output shafts (display rate)."""
    from sensor_msgs.msg import JointState

    msg = JointState()
    set_stamp(msg.header.stamp, t_s)
    msg.header.frame_id = FRAMES["encoders"]
    msg.name = list(JOINTS)
    msg.position = [float(x) for x in position_rad]
    msg.velocity = [float(x) for x in velocity_rad_s]
    msg.effort = [float(x) for x in effort_nm]
    return msg


def wrench(t_s: float, torque_nm: float, frame: str):
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    set_stamp(msg.header.stamp, t_s)
    msg.header.frame_id = frame
    msg.wrench.torque.z = float(torque_nm)
    return msg


def imu(t_s: float, accel_m_s2):
    from sensor_msgs.msg import Imu

    msg = Imu()
    set_stamp(msg.header.stamp, t_s)
    msg.header.frame_id = FRAMES["accel"]
    msg.orientation_covariance[0] = -1.0  # no orientation estimate
    msg.angular_velocity_covariance[0] = -1.0
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (float(a) for a in accel_m_s2)
    return msg


def figures_to_diagnostics(t_s: float, report_dict: dict, hardware_id: str = "rv_rig"):
    """Live figures as a DiagnosticArray: one status per figure family, keys 'name [unit]', values as text."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    set_stamp(arr.header.stamp, t_s)
    for family in ("stiffness", "te", "vibration", "efficiency", "hysteresis"):
        r = report_dict.get(family)
        if r is None:
            continue
        st = DiagnosticStatus()
        st.name = f"rv_analysis/{family}"
        st.hardware_id = hardware_id
        st.level = DiagnosticStatus.OK if r.get("valid", True) else DiagnosticStatus.WARN
        st.message = r.get("reason", "") or "ok"
        units = r.get("units", {})
        for k, v in r.items():
            if k in ("units", "valid", "reason") or isinstance(v, (list, dict)):
                if k in ("peaks", "order_peaks") and v:
                    st.values.append(KeyValue(key=k, value="; ".join(
                        f"{p['frequency']:.6g} {p['label']}".strip() for p in v)))
                continue
            unit = units.get(k, "")
            st.values.append(KeyValue(key=f"{k} [{unit}]" if unit else k, value=repr(v)))
        arr.status.append(st)
    tare = report_dict.get("angle_tare")
    if tare is not None:
        st = DiagnosticStatus(name="rv_analysis/angle_tare", hardware_id=hardware_id, message=tare["source"],
                              level=DiagnosticStatus.OK if tare["tared"] else DiagnosticStatus.WARN)
        st.values = [KeyValue(key="input_rad [rad]", value=repr(tare["input_rad"])),
                     KeyValue(key="output_rad [rad]", value=repr(tare["output_rad"]))]
        arr.status.append(st)
    return arr


def diagnostics_to_figures(arr) -> dict[str, dict[str, str]]:
    """The inverse of figures_to_diagnostics, as text: {family: {key: value}}."""
    out = {}
    for st in arr.status:
        fam = st.name.split("/", 1)[-1]
        out[fam] = {kv.key.split(" [")[0]: kv.value for kv in st.values}
        out[fam]["_level"] = str(int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else st.level)
        out[fam]["_message"] = st.message
    return out
