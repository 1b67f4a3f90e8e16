"""The contract's message encoding: stamps, and the display messages the sim node refills per sample."""

import dataclasses
import math

import numpy as np
import pytest

from rv_msgs_py.codec import split_stamp


@pytest.mark.parametrize("t_s, expected", [
    (0.0, (0, 0)), (1.25, (1, 250_000_000)), (2.9999999999999996, (3, 0)),  # a hair below a second: the next one
    (1.9999999994, (1, 999_999_999)), (-0.5, (-1, 500_000_000)), (1797846291.5, (1797846291, 500_000_000))])
def test_split_stamp_rounds_to_the_nearest_nanosecond(t_s, expected):
    sec, nsec = split_stamp(t_s)
    assert (sec, nsec) == expected and 0 <= nsec < 1_000_000_000


@pytest.mark.parametrize("t_s", [math.nan, math.inf, -math.inf])
def test_split_stamp_refuses_a_time_that_is_not_finite(t_s):
    with pytest.raises(ValueError, match="finite time"):
        split_stamp(t_s)


def test_stamps_of_sample_sums_never_jump_a_second():
    # sample periods summed, as a clock's times are: some land a hair below a whole second (0.9999999999999062);
    # their stamps ascend with the samples, never a second too few
    times = np.cumsum(np.full(30000, 1e-4))
    stamps = np.array([sum(x * w for x, w in zip(split_stamp(t), (1.0, 1e-9))) for t in times])
    assert np.all(np.diff(stamps) > 0) and np.max(np.abs(stamps - times)) < 1e-9


def test_display_messages_are_the_serialized_messages_of_each_sample():
    """What the sim node publishes as bytes deserializes to the message with the sample's stamp and values (rclpy's
    own serializer leaves stale memory in the alignment padding, so the bytes themselves are compared only in
    length; ours has zeros there)."""
    pytest.importorskip("rclpy")
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu, JointState

    from rv_msgs_py.codec import DisplayMessages, set_stamp
    from rv_msgs_py.contract import FLANGE_FRAMES, FRAMES, JOINTS

    d = DisplayMessages()
    rng = np.random.default_rng(3)
    for t_s in (0.0, 10.5, 2.9999999999999996, 1797846291.123456789):
        pos, vel, eff = rng.normal(size=2) * 100, rng.normal(size=2), rng.normal(size=2) * 400
        if t_s == 0.0:
            vel = np.array([math.nan, math.nan])  # the first sample has no speed yet
        js = JointState()
        set_stamp(js.header.stamp, t_s)
        js.header.frame_id = FRAMES["encoders"]
        js.name = list(JOINTS)
        js.position, js.velocity, js.effort = ([float(x) for x in a] for a in (pos, vel, eff))
        got = d.joint_state(t_s, pos, vel, eff)
        back = deserialize_message(got, JointState)
        ref = serialize_message(js)
        assert len(got) == len(ref)
        assert all(g == 0 for g, r in zip(got, ref) if g != r)  # where they differ (padding), ours is zero
        if t_s == 0.0:  # NaN != NaN: the rest field by field
            assert np.isnan(back.velocity).all()
            back.velocity = js.velocity = [0.0, 0.0]
        assert back == js
        for frame, tq in ((FLANGE_FRAMES["input"], eff[0]), (FLANGE_FRAMES["output"], eff[1])):
            w = WrenchStamped()
            set_stamp(w.header.stamp, t_s)
            w.header.frame_id = frame
            w.wrench.torque.z = float(tq)
            got = d.wrench(t_s, tq, frame)
            assert deserialize_message(got, WrenchStamped) == w and len(got) == len(serialize_message(w))
        acc = rng.normal(size=3) * 9.8
        imu = Imu()
        set_stamp(imu.header.stamp, t_s)
        imu.header.frame_id = FRAMES["accel"]
        imu.orientation_covariance[0] = -1.0
        imu.angular_velocity_covariance[0] = -1.0
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (float(a) for a in acc)
        got = d.imu(t_s, acc)
        assert deserialize_message(got, Imu) == imu and len(got) == len(serialize_message(imu))


def test_block_messages_are_the_serialized_pointcloud2_of_each_block():
    """The sim node publishes its blocks as bytes from a template per stream and length: each deserializes to
    block_to_pointcloud2's message (stamp, fields, width, data, is_dense), whatever the block's length (a template
    each), an empty block too."""
    pytest.importorskip("rclpy")
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import PointCloud2

    from rv_msgs_py.blocks import SampleBlock
    from rv_msgs_py.codec import BlockDecodeError, BlockMessages, block_to_pointcloud2, pointcloud2_to_block

    bm = BlockMessages()
    rng = np.random.default_rng(5)
    chans = ("housing_accel_x_m_s2", "housing_accel_y_m_s2", "housing_accel_z_m_s2")
    for k, (n, t0) in enumerate([(256, 0.01), (256, 2.9999999999999996), (101, 0.0), (256, 1797846291.5), (7, 3.0),
                                 (0, 4.0)]):
        data = rng.normal(size=(n, 3))
        if k == 1:
            data[3, 1] = np.nan  # not dense
        b = SampleBlock("accel", t0, 1.0 / 25600.0, 256 * k, chans, ("m/s^2",) * 3, data)
        got = bm.block(b)
        ref = block_to_pointcloud2(b)
        ref_bytes = serialize_message(ref)
        assert len(got) == len(ref_bytes)
        assert all(g == 0 for g, r in zip(got, ref_bytes) if g != r)  # where they differ (padding), ours is zero
        msg = deserialize_message(got, PointCloud2)
        assert msg == ref and msg.is_dense == (k != 1)
        if n == 0:  # decoded, an empty block is refused as any other would be
            with pytest.raises(BlockDecodeError, match="empty"):
                pointcloud2_to_block(msg, "accel")
            continue
        back = pointcloud2_to_block(msg, "accel")
        assert back.seq0 == 256 * k and back.n == n and np.array_equal(back.data, data, equal_nan=True)
    assert len(bm._templates) == 4  # 256, 101, 7 and 0 samples


def _one_sample_messages(block):
    """Each sample of `block` as a message of its own, as a rig driver that publishes every sample alone does."""
    from rv_msgs_py.blocks import SampleBlock
    from rv_msgs_py.codec import block_to_pointcloud2

    return [block_to_pointcloud2(SampleBlock(block.stream, float(t), block.period_s, block.seq0 + k,
                                             block.channels, block.units, block.data[k:k + 1]))
            for k, t in enumerate(block.times_s())]


def test_a_block_of_one_sample_takes_its_period_from_its_stream():
    """A message of one sample carries no period (t_offset_s[1] - t_offset_s[0]): it was decoded with a period of
    1 s, so that a stream ending in such a block was refused as a whole ("sample period changes from 0.0001 to 1.0
    s"), and one made of them alone had its times stretched to a second per sample. Such a block now carries no
    period, and its stream gives it one: a longer block's, or the stamps' steps over the sequence numbers'."""
    pytest.importorskip("rclpy")
    from rv_analysis.bagreader import blocks_from_bag
    from rv_analysis.figures import ReducerInfo, analyze
    from rv_analysis.signals import assemble
    from rv_analysis.streaming import StreamingFigures
    from rv_msgs_py.blocks import concatenate
    from rv_msgs_py.codec import block_to_pointcloud2, pointcloud2_to_block

    blocks = blocks_from_bag("bags/seed002_run")
    info = ReducerInfo(81.0, 412.0)
    ref = analyze(blocks, info)
    # the torque stream's last sample in a message of its own
    last = blocks["torque"][-1]
    tail = pointcloud2_to_block(_one_sample_messages(last)[-1], "torque")
    assert math.isnan(tail.period_s) and not tail.has_period and tail.t_last_s == tail.t0_s
    head = pointcloud2_to_block(block_to_pointcloud2(dataclasses.replace(last, data=last.data[:-1])), "torque")
    split = dict(blocks, torque=blocks["torque"][:-1] + [head, tail])
    got = analyze(split, info)
    assert got.stiffness.mean_nm_per_arcmin == ref.stiffness.mean_nm_per_arcmin
    assert got.te.peak_to_peak_arcsec == ref.te.peak_to_peak_arcsec
    # a torque stream of one-sample messages alone (its stamps as published, to the nanosecond)
    whole = concatenate(blocks["torque"])
    singles = [pointcloud2_to_block(m, "torque") for m in _one_sample_messages(whole)]
    s = assemble(singles)
    assert s.period_s == pytest.approx(whole.period_s, rel=1e-6) and s.report.gaps == []
    assert np.allclose(s.t_s, whole.times_s(), atol=1e-9, rtol=0)
    got = analyze(dict(blocks, torque=singles), info)
    assert got.stiffness.mean_nm_per_arcmin == pytest.approx(ref.stiffness.mean_nm_per_arcmin, rel=1e-9)
    # live: the streaming analysis takes them one by one. Its window ends at the newest sample all streams have,
    # here the accelerometer's, whose stamp rounds 0.5 ns below the encoders' last sample at 0.8 s: the window
    # takes the samples within a stamp's nanosecond of its end (it left that one out, and K 2e-5 N.m/arcmin off)
    live = StreamingFigures(info, window_s=10.0)
    for b in blocks["encoders"] + blocks["torque"] + blocks["accel"]:
        live.update(b)
    assert live.result().stiffness.mean_nm_per_arcmin == ref.stiffness.mean_nm_per_arcmin
    live = StreamingFigures(info, window_s=10.0)
    for b in blocks["encoders"] + singles[:-1000] + blocks["accel"]:
        live.update(b)
    for b in singles[-1000:]:
        live.update(b)
    assert live.result().stiffness.mean_nm_per_arcmin == pytest.approx(ref.stiffness.mean_nm_per_arcmin, rel=1e-9)
    # one sample alone has no period
    with pytest.raises(ValueError, match="no sample period"):
        assemble(singles[:1])


@pytest.mark.parametrize("namespace, problem", [
    ("/rv", None), ("rv2", None), ("/rig_2/rv", None), ("/_x", None),
    ("/", "the root"), ("", "the root"), ("//", "the root"),
    ("/a//b", "an empty token"), ("/rv/", "an empty token"), ("rv/", "an empty token"),
    ("/1abc", "the token '1abc'"), ("/rv~x", "the token 'rv~x'"), ("/r v", "the token 'r v'"), ("/rv-2", "the token"),
])
def test_a_topic_namespace_follows_ros_2_name_rules_and_is_not_the_root(namespace, problem):
    """The namespace the contract's topics go under (`rv-rig run --namespace`, the nodes' `namespace`): rcl's
    name rules, checked before any topic is made (a bad one failed at the nodes' first topic, as rcl's
    "Invalid topic name", after the run had started them), and never the root, where /diagnostics is."""
    from rv_msgs_py.contract import block_topic, namespace_problem

    got = namespace_problem(namespace)
    if problem is None:
        assert got is None and block_topic(namespace, "encoders").endswith("/blocks/encoders")
    else:
        assert got is not None and got.startswith(problem), got
