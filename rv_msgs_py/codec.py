"""Encode and decode between numpy sample blocks and the contract's messages (see contract.py for the layouts)."""

from __future__ import annotations

import array
import contextlib
import math
import os
import struct
import sys
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np

from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.contract import FIGURE_FAMILIES, FRAMES, JOINTS
from rv_msgs_py.units import kelvin_to_celsius

if TYPE_CHECKING:  # the message packages are imported where a message is built
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import PointCloud2

FLOAT64 = 8  # sensor_msgs/PointField.FLOAT64


def split_stamp(t_s: float) -> tuple[int, int]:
    """Seconds -> (sec, nanosec) of a builtin_interfaces/Time, to the nearest nanosecond: a time a hair below a
    whole second (2.9999999999999996, as sums of sample periods give) is the next second, nanosec 0. A time that is
    not finite has no stamp: ValueError naming it."""
    if not math.isfinite(t_s):
        raise ValueError(f"a stamp needs a finite time, got {t_s!r} s")
    sec = math.floor(t_s)
    nsec = int(round((t_s - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return int(sec), nsec


def set_stamp(msg_stamp: Time, t_s: float) -> None:
    """Set a builtin_interfaces/Time from seconds."""
    msg_stamp.sec, msg_stamp.nanosec = split_stamp(t_s)


def stamp_to_s(stamp: Time) -> float:
    """A builtin_interfaces/Time in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def block_layout(block: SampleBlock) -> tuple[tuple[str, ...], bytes]:
    """The block layout of contract.py: the field names and the little-endian FLOAT64 table (seq, t_offset_s,
    channels...). Shared by the rclpy encoder below and the ROS-free bag writer (rv_rig.bag)."""
    names = ("seq", "t_offset_s") + tuple(block.channels)
    table = np.empty((block.n, len(names)), dtype="<f8")
    table[:, 0] = block.seq()
    table[:, 1] = block.period_s * np.arange(block.n) if block.n > 1 else 0.0  # k x period exactly
    table[:, 2:] = block.data
    return names, table.tobytes()


def block_to_pointcloud2(block: SampleBlock) -> PointCloud2:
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


def pointcloud2_to_block(msg: PointCloud2, stream: str) -> SampleBlock:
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
    # one sample carries no period (NaN): the stream it joins gives it one (rv_analysis.signals.assemble)
    period = float(table[1, 1] - table[0, 1]) if msg.width > 1 else math.nan
    if msg.width > 1 and not period > 0:
        raise BlockDecodeError(f"{stream}: sample period {period} is not positive")
    channels = tuple(names[2:])
    units = tuple(_unit_of(c) for c in channels)
    return SampleBlock(stream, stamp_to_s(msg.header.stamp), period, seq0, channels, units,
                       np.array(table[:, 2:], dtype=float))


def _unit_of(channel: str) -> str:
    for suffix, unit in (("_rad", "rad"), ("_nm", "N.m"), ("_m_s2", "m/s^2"), ("_rad_s", "rad/s")):
        if channel.endswith(suffix):
            return unit
    return ""


@contextlib.contextmanager
def _stderr_closed() -> Iterator[None]:
    """File descriptor 2 on /dev/null for the block (C libraries' prints included), restored after it."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class _SerializedTemplate:
    """A message's serialized CDR (rclpy's own serializer) with the offsets of its per-sample fields, found by
    serializing it with a distinct marker in each of them: a sample packs its values over the markers, and the bytes
    are what serializing the message with those values gives (tested against rclpy's serializer). rclpy leaves the
    alignment padding as it finds it in memory: each byte whose zeroing leaves the message as it is (padding) is
    zeroed, so that nothing but the message goes out (only nonzero bytes are tried: a uint8 data field, zeros but
    its marker, costs no trials). The trials run with stderr closed at the file level, since the deserializer prints
    a line there for every length they break."""

    SEC_MARK, NSEC_MARK = 0x7A3B5C1D, 0x1D5C3B7A  # int32, and uint32 below 1e9

    def __init__(self, msg: object, markers: list[float], data_marker: bytes | None = None) -> None:
        """msg holds SEC_MARK/NSEC_MARK (set here), a marker double per entry of `markers` and, where given,
        data_marker at the start of its uint8 data (data_offset: where it starts in the bytes)."""
        from rclpy.serialization import deserialize_message, serialize_message

        msg.header.stamp.sec, msg.header.stamp.nanosec = self.SEC_MARK, self.NSEC_MARK
        self.buf = bytearray(serialize_message(msg))
        with _stderr_closed():
            for i in range(4, len(self.buf)):  # after the encapsulation header
                if self.buf[i]:
                    trial = bytearray(self.buf)
                    trial[i] = 0
                    try:
                        same = deserialize_message(bytes(trial), type(msg)) == msg
                    except Exception:  # noqa: BLE001 - a byte the layout needs (a length): not padding
                        same = False
                    if same:
                        self.buf[i] = 0
        if deserialize_message(bytes(self.buf), type(msg)) != msg:
            raise RuntimeError(f"serialized template of {type(msg).__name__}: padding could not be told apart")
        # the byte order the serializer chose (the encapsulation header: CDR_LE 00 01, CDR_BE 00 00)
        order = "<" if self.buf[1] == 1 else ">"
        self.stamp_fmt, self.double_fmt = struct.Struct(order + "iI"), struct.Struct(order + "d")
        self.stamp_offset = self._find(self.stamp_fmt.pack(self.SEC_MARK, self.NSEC_MARK))
        self.offsets = [self._find(self.double_fmt.pack(m)) for m in markers]
        self.data_offset = self._find(data_marker) if data_marker is not None else -1

    def _find(self, pattern: bytes) -> int:
        at = self.buf.find(pattern)
        if at < 0 or self.buf.find(pattern, at + 1) >= 0:
            raise RuntimeError(f"serialized template: marker {pattern.hex()} found {0 if at < 0 else 'twice'}")
        return at

    def fill(self, t_s: float, values: Sequence[float] = (), data: bytes = b"", after_data: int | None = None
             ) -> bytes:
        """The message's bytes at stamp t_s with `values` in the marked doubles and, for a template with a data
        marker, `data` at data_offset (its marked length) and `after_data` in the byte after it."""
        self.stamp_fmt.pack_into(self.buf, self.stamp_offset, *split_stamp(t_s))
        for off, x in zip(self.offsets, values):
            self.double_fmt.pack_into(self.buf, off, x)
        if data:
            self.buf[self.data_offset:self.data_offset + len(data)] = data
        if after_data is not None:
            self.buf[self.data_offset + len(data)] = after_data
        return bytes(self.buf)


class BlockMessages:
    """Sample blocks as serialized sensor_msgs/PointCloud2 for Publisher.publish(bytes): the bytes deserialize to
    block_to_pointcloud2's message (tested). A template per stream, fields and block length (a run's blocks of a
    stream have one length but the last); a block packs its stamp, its table (block_layout) and is_dense (the
    field after the data) into it. Here a 256 x 3 block took 49 us to build and 22 us to publish as a message,
    three of them in every tenth control period."""

    DATA_MARK = bytes.fromhex("5a3c9e17c3a5e1f0")

    def __init__(self) -> None:
        self._templates: dict[tuple, _SerializedTemplate] = {}

    def block(self, block: SampleBlock) -> bytes:
        names, data = block_layout(block)
        key = (block.stream, names, block.n)
        tpl = self._templates.get(key)
        if tpl is None:
            proto = block_to_pointcloud2(block)
            if block.n:
                proto.data = self.DATA_MARK + bytes(len(data) - len(self.DATA_MARK))
                proto.is_dense = True
            tpl = self._templates[key] = _SerializedTemplate(proto, [], self.DATA_MARK if block.n else None)
        if not block.n:  # no data, and dense
            return tpl.fill(block.t0_s)
        return tpl.fill(block.t0_s, data=data, after_data=bool(np.all(np.isfinite(block.data))))


class DisplayMessages:
    """The display topics' messages (contract.py), serialized, for Publisher.publish(bytes): sensor_msgs/JointState
    of the input and output shafts, a geometry_msgs/WrenchStamped per torque flange (torque about z),
    sensor_msgs/Imu of the housing accelerometer (no orientation or rate estimate: covariance[0] = -1),
    sensor_msgs/Temperature of the case thermometer (degrees Celsius, variance 0: unknown). Each topic's
    bytes are built once by rclpy's serializer, and a sample packs its stamp and values into them: the bytes a
    subscriber receives are those of the message (tested), without building nested messages per sample and topic
    and without rclpy's conversion of each (here ~15 us to build and 11-15 us to publish a message, 3 us to publish
    bytes: at 1 kHz and four topics, most of a control period's budget)."""

    def __init__(self) -> None:
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import Imu, JointState, Temperature

        js = JointState()
        js.header.frame_id = FRAMES["encoders"]
        js.name = list(JOINTS)
        marks = [1.0e-250 * (k + 1) for k in range(6)]
        js.position, js.velocity, js.effort = (array.array("d", marks[k:k + 2]) for k in (0, 2, 4))
        self._js = _SerializedTemplate(js, marks)
        imu = Imu()
        imu.header.frame_id = FRAMES["accel"]
        imu.orientation_covariance[0] = -1.0
        imu.angular_velocity_covariance[0] = -1.0
        a = imu.linear_acceleration
        a.x, a.y, a.z = marks[:3]
        self._imu = _SerializedTemplate(imu, marks[:3])
        temp = Temperature()
        temp.header.frame_id = FRAMES["temperature"]
        temp.temperature = marks[0]
        self._temperature = _SerializedTemplate(temp, marks[:1])
        self._wrench_type = WrenchStamped
        self._wrenches: dict[str, _SerializedTemplate] = {}

    def joint_state(self, t_s: float, position_rad: Sequence[float], velocity_rad_s: Sequence[float],
                    effort_nm: Sequence[float]) -> bytes:
        """The shafts' angles (rad), speeds (rad/s) and torques (N.m), input then output, at t_s."""
        p, v, e = position_rad, velocity_rad_s, effort_nm
        return self._js.fill(t_s, (float(p[0]), float(p[1]), float(v[0]), float(v[1]), float(e[0]), float(e[1])))

    def wrench(self, t_s: float, torque_nm: float, frame: str) -> bytes:
        """A flange's torque (N.m, about z of `frame`) at t_s."""
        tpl = self._wrenches.get(frame)
        if tpl is None:
            msg = self._wrench_type()
            msg.header.frame_id = frame
            msg.wrench.torque.z = 1.0e-250
            tpl = self._wrenches[frame] = _SerializedTemplate(msg, [1.0e-250])
        return tpl.fill(t_s, (float(torque_nm),))

    def imu(self, t_s: float, accel_m_s2: Sequence[float]) -> bytes:
        """The housing acceleration (m/s^2, x radial, y tangential, z axial) at t_s."""
        return self._imu.fill(t_s, (float(accel_m_s2[0]), float(accel_m_s2[1]), float(accel_m_s2[2])))

    def temperature(self, t_s: float, temperature_k: float) -> bytes:
        """The case temperature at t_s, given in K, sent in degrees Celsius (sensor_msgs/Temperature's unit)."""
        return self._temperature.fill(t_s, (float(kelvin_to_celsius(temperature_k)),))


def figures_to_diagnostics(t_s: float, report_dict: dict, hardware_id: str = "rv_rig") -> DiagnosticArray:
    """Live figures as a DiagnosticArray: one status per figure family, keys 'name [unit]', values as text."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    set_stamp(arr.header.stamp, t_s)
    for family in FIGURE_FAMILIES:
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
                elif k == "positions" and v:  # a lost-motion test's cycles: output angle and lost motion each
                    st.values.append(KeyValue(key="positions [deg: arcmin]", value="; ".join(
                        f"{p['output_position_deg']:.6g}: {p['lost_motion_arcmin']:.6g}" for p in v)))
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


def diagnostics_to_figures(arr: DiagnosticArray) -> dict[str, dict[str, str]]:
    """The inverse of figures_to_diagnostics, as text: {family: {key: value}}."""
    out = {}
    for st in arr.status:
        fam = st.name.split("/", 1)[-1]
        out[fam] = {kv.key.split(" [")[0]: kv.value for kv in st.values}
        out[fam]["_level"] = str(int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else st.level)
        out[fam]["_message"] = st.message
    return out
