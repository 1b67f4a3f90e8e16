"""Offline analysis of rosbag2 bags: a bag of the contract's blocks reads back exactly; bad files give clear errors."""

import numpy as np
import pytest

from rv_analysis.bagreader import BagError, blocks_from_bag
from rv_sim_node.params import load_reducer
from rv_sim_node.rig import Rig, load_program


def _write_bag(path, blocks):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    pc2 = store.types["sensor_msgs/msg/PointCloud2"]
    pf = store.types["sensor_msgs/msg/PointField"]
    header = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for b in blocks:
            if b.stream not in conns:
                conns[b.stream] = w.add_connection(f"/rv/blocks/{b.stream}", "sensor_msgs/msg/PointCloud2",
                                                   typestore=store)
            names = ("seq", "t_offset_s") + b.channels
            table = np.empty((b.n, len(names)), "<f8")
            table[:, 0] = b.seq()
            table[:, 1] = b.period_s * np.arange(b.n)
            table[:, 2:] = b.data
            sec = int(b.t0_s)
            msg = pc2(header=header(stamp=stamp(sec=sec, nanosec=int(round((b.t0_s - sec) * 1e9))), frame_id="x"),
                      height=1, width=b.n, fields=[pf(name=n, offset=8 * i, datatype=8, count=1)
                                                   for i, n in enumerate(names)],
                      is_bigendian=False, point_step=8 * len(names), row_step=8 * len(names) * b.n,
                      data=np.frombuffer(table.tobytes(), np.uint8), is_dense=True)
            w.write(conns[b.stream], int(b.t0_s * 1e9), store.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))


@pytest.fixture(scope="module")
def rig_blocks():
    rig = Rig(load_reducer("seed002_rv"), load_program("seed002_run"))
    out = []
    for bl in rig.blocks(block_s=0.01, duration_s=0.2):
        out += bl
    return out


def test_bag_of_blocks_reads_back_exactly(tmp_path, rig_blocks):
    _write_bag(tmp_path / "bag", rig_blocks)
    got = blocks_from_bag(tmp_path / "bag")
    for stream in ("encoders", "torque", "accel"):
        ref = [b for b in rig_blocks if b.stream == stream]
        assert len(got[stream]) == len(ref)
        for a, b in zip(got[stream], ref):
            assert a.seq0 == b.seq0 and a.channels == b.channels and np.array_equal(a.data, b.data)
            assert a.period_s == pytest.approx(b.period_s, rel=1e-12) and a.t0_s == pytest.approx(b.t0_s, abs=1e-9)


def test_bad_bags_give_clear_errors(tmp_path, rig_blocks):
    with pytest.raises(BagError, match="no such file"):
        blocks_from_bag(tmp_path / "missing")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not a readable rosbag2 bag"):
        blocks_from_bag(junk)
    _write_bag(tmp_path / "good", rig_blocks)
    mcap = next((tmp_path / "good").glob("*.mcap"))
    data = mcap.read_bytes()
    trunc = tmp_path / "trunc.mcap"
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError):
        blocks_from_bag(trunc)


def test_foreign_bag_without_block_topics(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / "foreign", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        w.write(c, 1, store.serialize_cdr(store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"))
    with pytest.raises(BagError, match="none of the block topics"):
        blocks_from_bag(tmp_path / "foreign")
