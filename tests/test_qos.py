"""The replay's QoS choice (rv_rig.qos, no rclpy): recorded offers, their disagreement, the contract's
fallback, override files and their errors; then over real DDS (localhost only), the QoS the replay's publishers
offer."""

import re
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from rv_rig.qos import (DURABILITY, HISTORY, RELIABILITY, QosOverrideError, QosProfile, choose_qos,
                               load_qos_overrides, parse_qos_overrides, recorded_profile)

BLOCKS = QosProfile(HISTORY["keep_last"], 500, RELIABILITY["reliable"], DURABILITY["volatile"])
BEST_EFFORT_7 = {"history": 1, "depth": 7, "reliability": 2, "durability": 2}


def test_agreeing_recorded_offers_are_followed():
    ch = choose_qos("/rv/blocks/torque", [BEST_EFFORT_7, dict(BEST_EFFORT_7, depth=3)], BLOCKS)
    assert ch.source == "recorded" and ch.note == ""
    assert ch.profile == QosProfile(1, 7, 2, 2)  # the first offer's history and depth
    assert ch.profile.describe() == "best_effort, volatile, keep_last 7"
    # an offer found by discovery: DDS does not carry the history (rmw's unknown, 3) or the depth
    assert QosProfile(3, 0, 1, 2).describe() == "reliable, volatile, unknown history"


def test_disagreeing_or_missing_offers_fall_back_to_the_contract():
    ch = choose_qos("/t", [BEST_EFFORT_7, dict(BEST_EFFORT_7, reliability=1)], BLOCKS)
    assert ch.source == "contract" and ch.profile == BLOCKS
    assert "2 recorded publishers offered different QoS" in ch.note and "best_effort" in ch.note \
        and "reliable" in ch.note
    ch = choose_qos("/t", [dict(BEST_EFFORT_7, durability=1), BEST_EFFORT_7], BLOCKS)
    assert ch.source == "contract" and "different QoS" in ch.note
    ch = choose_qos("/t", [], BLOCKS)
    assert ch.source == "contract" and ch.note == "the bag recorded no offered QoS"
    ch = choose_qos("/t", [dict(BEST_EFFORT_7, reliability=0)], BLOCKS)  # system default: nothing definite
    assert ch.source == "contract" and "no definite reliability" in ch.note


def test_a_recorded_offer_without_a_usable_history_takes_the_contracts():
    prof, why = recorded_profile([dict(BEST_EFFORT_7, depth=0)], BLOCKS)
    assert why == "" and prof == QosProfile(1, 500, 2, 2)
    prof, _ = recorded_profile([dict(BEST_EFFORT_7, history=0)], BLOCKS)
    assert prof == QosProfile(1, 500, 2, 2)
    prof, _ = recorded_profile([dict(BEST_EFFORT_7, history=2, depth=0)], BLOCKS)  # keep_all: depth unused
    assert prof == QosProfile(2, 0, 2, 2)


def test_contract_mode_and_overrides_on_defaults():
    assert choose_qos("/t", [BEST_EFFORT_7], BLOCKS, mode="contract").profile == BLOCKS
    ov = parse_qos_overrides({"/t": {"durability": "transient_local"}}, {"/t": BLOCKS})
    assert ov == {"/t": QosProfile(1, 500, 1, 1)}  # the rest from the defaults
    with pytest.raises(ValueError, match="qos mode: 'bag', expected one of recorded, contract"):
        choose_qos("/t", [], BLOCKS, mode="bag")


@pytest.mark.parametrize("data, message", [
    ({"/other": {"depth": 3}}, "topic '/other' is not in the bag (its topics: /t)"),
    ({"/t": {"reliability": "sometimes"}}, "/t: reliability = 'sometimes', allowed: system_default, reliable, "
                                           "best_effort, best_available"),
    ({"/t": {"history": 2}}, "/t: history = 2, allowed: system_default, keep_last, keep_all"),
    ({"/t": {"depth": 0}}, "/t: depth = 0, allowed: an integer in 1..100000"),
    ({"/t": {"depth": 2.5}}, "/t: depth = 2.5, allowed: an integer in 1..100000"),
    ({"/t": {"deadline": {"sec": 1, "nsec": 0}}}, "/t: unsupported policies deadline"),
    ({"/t": "reliable"}, "/t: expected a mapping of policies, got 'reliable'"),
    (["/t"], "expected a mapping of topic names to policies, got list"),
])
def test_bad_override_files_name_the_topic_field_and_value(data, message):
    with pytest.raises(QosOverrideError, match=message.replace(".", r"\.").replace("(", r"\(").replace(")", r"\)")):
        parse_qos_overrides(data, {"/t": BLOCKS})


def test_override_file_read_and_unreadable(tmp_path):
    f = tmp_path / "qos.yaml"
    f.write_text(yaml.safe_dump({"/t": {"reliability": "best_effort", "depth": 20}}))
    assert load_qos_overrides(f, {"/t": BLOCKS}) == {"/t": QosProfile(1, 20, 2, 2)}
    # one line each, naming the file and where in it (pyyaml's own message took six lines, with the file's text)
    f.write_text("/t: {reliability: [")
    with pytest.raises(QosOverrideError) as err:
        load_qos_overrides(f, {"/t": BLOCKS})
    assert str(err.value) == (f"QoS overrides {f}: line 1, column 20: not valid YAML: expected the node content, "
                              "but found '<stream end>'")
    f.write_bytes(b"/t: {depth: \xe9}\n")
    with pytest.raises(QosOverrideError) as err:
        load_qos_overrides(f, {"/t": BLOCKS})
    assert str(err.value) == (f"QoS overrides {f}: byte 12: not UTF-8 text (invalid continuation byte): a QoS "
                              "overrides file is YAML")
    with pytest.raises(QosOverrideError) as err:
        load_qos_overrides(tmp_path / "missing.yaml", {"/t": BLOCKS})
    assert str(err.value) == (f"QoS overrides {tmp_path / 'missing.yaml'}: cannot read QoS overrides: No such file or "
                              "directory")


def _torque_bag(path, n_blocks: int = 20):
    """A bag of n_blocks torque blocks whose publisher offered best effort, keep_last 7."""
    from rv_msgs_py.blocks import SampleBlock
    from rv_rig.bag import Rosbag2Writer, block_to_cdr

    w = Rosbag2Writer(path)
    w.add_topic("/rv/blocks/torque", "sensor_msgs/msg/PointCloud2", BEST_EFFORT_7)
    for k in range(n_blocks):
        b = SampleBlock("torque", k * 0.01, 1e-4, k * 100, ("input_nm", "output_nm"), ("N m", "N m"),
                        np.ones((100, 2)))
        w.write("/rv/blocks/torque", int(b.t0_s * 1e9) + 1, block_to_cdr(w.store, b))
    w.close()
    return path


def test_offers_written_by_our_bag_writer_read_back_and_are_followed(tmp_path):
    from rosbags.highlevel import AnyReader

    bag = _torque_bag(tmp_path / "b")
    with AnyReader([bag]) as r:
        (conn,) = r.connections
        ch = choose_qos(conn.topic, conn.ext.offered_qos_profiles, BLOCKS)
    assert ch.source == "recorded" and ch.profile == QosProfile(1, 7, 2, 2)


def test_the_block_offer_of_bags_written_without_ros_is_the_contract_s_block_qos():
    """Rosbag2Writer.add_block_topics (the sample bags, the bag benchmark, tests) offers BLOCK_QOS_OFFER, written out
    because those bags need no rclpy: it is the contract's qos_blocks() (rclpy.qos imported here, no node made)."""
    from rv_msgs_py.contract import qos_blocks
    from rv_rig.bag import BLOCK_QOS_OFFER
    from rv_rig.qos import from_rclpy

    assert QosProfile(**BLOCK_QOS_OFFER) == BLOCKS == from_rclpy(qos_blocks())


def test_deferred_channels_keep_metadata_and_channels_alike(tmp_path):
    """A recorder's topics take their offers until their first message, then keep them: rosbags matches a channel
    to its metadata.yaml topic by the offers too, so a later change would hide the topic's messages. Channels are
    numbered in the order of the first messages, and metadata.yaml follows that order; a topic without messages
    still gets its channel."""
    from rosbags.highlevel import AnyReader

    from rv_rig.bag import Rosbag2Writer, block_to_cdr
    from rv_msgs_py.blocks import SampleBlock

    w = Rosbag2Writer(tmp_path / "b", split_size_bytes=20000, chunk_size=4096)
    for s in ("encoders", "torque", "accel"):
        w.add_topic(f"/rv/blocks/{s}", "sensor_msgs/msg/PointCloud2", BEST_EFFORT_7, deferred=True)
    assert w.set_offered_qos("/rv/blocks/torque", [dict(BEST_EFFORT_7, reliability=1)])
    for k in range(40):
        b = SampleBlock("torque", k * 0.01, 1e-4, k * 100, ("a",), ("rad",), np.ones((100, 1)))
        w.write("/rv/blocks/torque", k + 1, block_to_cdr(w.store, b))
        if k == 0:
            assert not w.set_offered_qos("/rv/blocks/torque", [BEST_EFFORT_7])  # written: kept
            w.set_offered_qos("/rv/blocks/encoders", [dict(BEST_EFFORT_7, durability=1)])
        w.write("/rv/blocks/encoders", k + 1, block_to_cdr(w.store, b))
    w.close()
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(meta["relative_file_paths"]) >= 3
    assert [t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]] == [
        "/rv/blocks/torque", "/rv/blocks/encoders", "/rv/blocks/accel"]
    with AnyReader([tmp_path / "b"]) as r:
        counts = {c.topic: 0 for c in r.connections}
        for c, _, _ in r.messages():
            counts[c.topic] += 1
        first = {c.topic: c.ext.offered_qos_profiles[0] for c in r.connections}
    qos = {t: (q.reliability.value, q.durability.value) for t, q in first.items()}
    assert counts == {"/rv/blocks/torque": 40, "/rv/blocks/encoders": 40, "/rv/blocks/accel": 0}
    assert qos == {"/rv/blocks/torque": (1, 2), "/rv/blocks/encoders": (2, 1), "/rv/blocks/accel": (2, 2)}


def _offered_by_replay(env, bag, extra):
    """Replay `bag` and return the (reliability, durability, depth) its publisher offered on /rv/blocks/torque and
    how many messages a matching subscriber received."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import PointCloud2

    rclpy.init()
    node = rclpy.create_node("qos_probe")
    got = []
    # best effort and volatile: a subscription that matches any publisher
    node.create_subscription(PointCloud2, "/rv/blocks/torque", got.append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                                        durability=DurabilityPolicy.VOLATILE))
    proc = subprocess.Popen([sys.executable, "-m", "rv_rig.cli", "replay", str(bag), "--wait-for-subscribers", "1",
                             *extra], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    offered = None
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.02)
            if offered is None:
                infos = node.get_publishers_info_by_topic("/rv/blocks/torque")
                if infos:
                    q = infos[0].qos_profile
                    offered = (q.reliability, q.durability, q.depth)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.02)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
        rclpy.try_shutdown()
    assert proc.returncode == 0, err
    return offered, len(got), err


def test_replay_offers_the_recorded_qos_or_the_override(ros_env, tmp_path):
    pytest.importorskip("rclpy")
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    bag = _torque_bag(tmp_path / "b")
    offered, n, err = _offered_by_replay(ros_env, bag, [])
    assert "/rv/blocks/torque: recorded QoS, best_effort, volatile, keep_last 7" in err
    assert offered[:2] == (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)
    assert n > 0
    ov = tmp_path / "qos.yaml"
    ov.write_text(yaml.safe_dump({"/rv/blocks/torque": {"reliability": "reliable", "durability": "transient_local",
                                                        "depth": 30}}))
    offered, n, err = _offered_by_replay(ros_env, bag, ["--qos-overrides", str(ov)])
    assert "override QoS, reliable, transient_local, keep_last 30" in err
    assert offered[:2] == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
    assert n > 0
    offered, _, err = _offered_by_replay(ros_env, bag, ["--qos", "contract"])
    assert "contract QoS, reliable, volatile, keep_last 500" in err
    assert offered[:2] == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)


def test_replay_rejects_a_bad_override_file(ros_env, tmp_path):
    bag = _torque_bag(tmp_path / "b", 2)
    ov = tmp_path / "qos.yaml"
    ov.write_text(yaml.safe_dump({"/rv/blocks/torque": {"reliability": "maybe"}}))
    rep = subprocess.run([sys.executable, "-m", "rv_rig.cli", "replay", str(bag), "--qos-overrides", str(ov)],
                         env=ros_env, capture_output=True, text=True, timeout=60)
    assert rep.returncode == 2
    assert "/rv/blocks/torque: reliability = 'maybe', allowed:" in rep.stderr


@pytest.mark.parametrize("args, message", [
    (["--rate", "0"], "--rate must be a positive finite factor, got 0.0"),
    (["--rate", "nan"], "--rate must be a positive finite factor, got nan"),
    (["--rate", "inf"], "--rate must be a positive finite factor, got inf"),
    (["--start-offset", "-1"], "--start-offset must be a finite number of seconds >= 0, got -1.0"),
    (["--start-offset", "5"], "--start-offset 5 s is past the end of {bag}: its messages span 0.010 s"),
    (["--topics", "/rv/blocks/accel"], "{bag}: no matching topics (has ['/rv/blocks/torque'])"),
    (["--remap", "/rv/blocks/torque"], "--remap takes OLD:=NEW, got '/rv/blocks/torque'"),
])
def test_replay_refuses_bad_arguments_in_one_line_before_it_publishes(tmp_path, monkeypatch, capsys, args, message):
    """Each bad argument is one line naming it and its value, exit code 2, before rclpy starts (an offset past the
    bag's end used to replay nothing and exit 0)."""
    from rv_rig.cli import main

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # the network rule, though no node starts
    monkeypatch.setenv("ROS_DOMAIN_ID", "187")
    bag = _torque_bag(tmp_path / "b", 2)
    assert main(["replay", str(bag), *args]) == 2
    assert capsys.readouterr().err == f"rv-rig replay: {message.format(bag=bag)}\n"


def test_replay_of_a_killed_recorder_s_bag_names_bag_recover(ros_env, tmp_path):
    """A bag directory whose metadata.yaml is gone (a recorder killed before it closed the bag): one line, exit code
    2, naming the command that rebuilds it; after `bag recover` it replays."""
    bag = _torque_bag(tmp_path / "b", 2)
    (bag / "metadata.yaml").unlink()
    replay = [sys.executable, "-m", "rv_rig.cli", "replay", str(bag)]
    rep = subprocess.run(replay, env=ros_env, capture_output=True, text=True, timeout=60)
    assert rep.returncode == 2 and "Traceback" not in rep.stderr, rep.stderr
    assert rep.stderr == (f"rv-rig replay: {bag}: MCAP files but no metadata.yaml (a recorder killed before it closed "
                          f"the bag leaves none): `rv-rig bag recover {bag}` rebuilds it\n")
    assert subprocess.run([sys.executable, "-m", "rv_rig.cli", "bag", "recover", str(bag)], env=ros_env,
                          capture_output=True, timeout=60).returncode == 0
    rep = subprocess.run(replay, env=ros_env, capture_output=True, text=True, timeout=60)
    assert rep.returncode == 0, rep.stderr


def test_replay_waits_for_subscribers_at_most_its_timeout_and_says_so(ros_env, tmp_path):
    """--wait-for-subscribers with nobody listening: after --wait-timeout the replay publishes anyway, naming the
    topics short of subscribers; a timeout that is not a positive number is refused before anything is read."""
    bag = _torque_bag(tmp_path / "b", 2)
    replay = [sys.executable, "-m", "rv_rig.cli", "replay", str(bag), "--wait-for-subscribers", "1"]
    t0 = time.monotonic()
    rep = subprocess.run([*replay, "--wait-timeout", "0.5"], env=ros_env, capture_output=True, text=True, timeout=60)
    assert rep.returncode == 0, rep.stderr
    assert "after 0.5 s, fewer than 1 matched subscriber(s) on /rv/blocks/torque: publishing anyway" in rep.stderr
    assert time.monotonic() - t0 < 25.0  # not the default 30 s
    for bad in ("0", "-1", "nan"):
        rep = subprocess.run([*replay, "--wait-timeout", bad], env=ros_env, capture_output=True, text=True,
                             timeout=60)
        assert rep.returncode == 2 and "--wait-timeout must be a positive number of seconds" in rep.stderr


def test_recorder_records_the_offered_qos_and_follows_a_best_effort_publisher(ros_env, tmp_path):
    """A rig whose torque publisher is best effort (the contract asks for reliable): the recorder's reliable
    subscription would not match it; it must switch, record the blocks, and write the offers it discovered."""
    pytest.importorskip("rclpy")
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.highlevel import AnyReader

    from rosproc import spin_until, start, stop
    from rv_msgs_py.blocks import SampleBlock
    from rv_msgs_py.codec import block_to_pointcloud2
    from sensor_msgs.msg import PointCloud2

    rec = start("rv_rig.recorder", ros_env, output=str(tmp_path / "bag"), namespace="/rv", min_free_mb=1.0)
    rclpy.init()
    node = rclpy.create_node("rig_like")
    pubs = {"torque": node.create_publisher(PointCloud2, "/rv/blocks/torque", QoSProfile(
                depth=7, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)),
            "encoders": node.create_publisher(PointCloud2, "/rv/blocks/encoders", QoSProfile(
                depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))}
    from std_msgs.msg import String
    node.create_publisher(String, "/rv/cmd/input_speed", 10)  # another type on a contract topic: named, not recorded
    sent = 0
    try:
        # until the recorder's subscriptions match both publishers (the torque one after its switch)
        assert spin_until(node, lambda: all(p.get_subscription_count() for p in pubs.values()), 30.0), \
            "the recorder's subscriptions did not match both publishers in 30 s"
        time.sleep(1.0)
        for k in range(50):
            for s, p in pubs.items():
                p.publish(block_to_pointcloud2(SampleBlock(s, k * 0.01, 1e-4, k * 100, ("a_rad",), ("rad",),
                                                           np.full((100, 1), float(k)))))
            sent += 1
            time.sleep(0.01)
        time.sleep(0.5)
    finally:
        out = stop(rec)
        node.destroy_node()
        rclpy.try_shutdown()
    assert "/rv/blocks/torque: a publisher offers best effort, so it is recorded best effort" in out, out
    assert out.count("/rv/cmd/input_speed: a publisher of /rig_like has type std_msgs/msg/String, this node's "
                     "subscription std_msgs/msg/Float64 (the contract's): it is not recorded") == 1, out
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/rv/blocks/encoders"]["message_count"] == sent
    assert topics["/rv/blocks/torque"]["message_count"] >= sent * 0.9  # best effort on localhost
    offered = {n: [(q["reliability"], q["durability"]) for q in topics[n]["topic_metadata"]["offered_qos_profiles"]]
               for n in ("/rv/blocks/torque", "/rv/blocks/encoders")}
    assert offered == {"/rv/blocks/torque": [(2, 2)], "/rv/blocks/encoders": [(1, 2)]}
    # the MCAP channels carry the same offers (an independent reader), and the replay follows them
    with AnyReader([tmp_path / "bag"]) as r:
        conns = {c.topic: c for c in r.connections}
        ch = choose_qos("/rv/blocks/torque", conns["/rv/blocks/torque"].ext.offered_qos_profiles, BLOCKS)
    assert ch.source == "recorded" and ch.profile.reliability == RELIABILITY["best_effort"]
    assert ch.profile.depth == BLOCKS.depth  # discovery does not carry the depth: the contract's
    info = subprocess.run([sys.executable, "-m", "rv_rig.cli", "bag", "info", str(tmp_path / "bag")], env=ros_env,
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    assert re.search(r"/rv/blocks/torque: \d+ x sensor_msgs/msg/PointCloud2; offered best_effort, volatile, "
                     r"unknown history\n", info.stdout), info.stdout
    assert "/rv/cmd/load_torque: 0 x std_msgs/msg/Float64; no offered QoS recorded" in info.stdout  # no publisher
    assert "/rv/cmd/input_speed: 0 x std_msgs/msg/Float64; no offered QoS recorded" in info.stdout  # not its type


def test_plan_builds_overrides_on_the_recorded_choice(tmp_path):
    from rv_rig.qos import plan_qos

    f = tmp_path / "qos.yaml"
    f.write_text(yaml.safe_dump({"/a": {"durability": "transient_local"}}))
    contract = {"/a": BLOCKS, "/b": BLOCKS}
    plan = plan_qos({"/a": [BEST_EFFORT_7], "/b": [BEST_EFFORT_7, dict(BEST_EFFORT_7, reliability=1)]}, contract,
                    overrides_path=f)
    assert plan["/a"].source == "override" and plan["/a"].profile == QosProfile(1, 7, 2, 1)  # recorded + override
    assert plan["/b"].source == "contract" and "different QoS" in plan["/b"].note
    assert plan_qos({"/a": [BEST_EFFORT_7]}, {"/a": BLOCKS}, mode="contract")["/a"].profile == BLOCKS


def test_recorder_holds_first_messages_until_their_publisher_is_discovered(ros_env, tmp_path):
    """Under load a topic's first messages can arrive before discovery reports their publisher (then the channel,
    written at once, would record no offers for good). The recorder holds them until the publisher is discovered,
    or for offer_grace_s, then writes them all, in order. Discovery is made to lag here by hiding the publishers
    from the recorder's graph queries: encoders for the first 20 blocks, torque for the whole run."""
    pytest.importorskip("rclpy")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.highlevel import AnyReader

    from rv_msgs_py.blocks import SampleBlock
    from rv_msgs_py.codec import block_to_pointcloud2
    from rv_rig.recorder import OFFER_POLL_S, RecorderNode
    from sensor_msgs.msg import PointCloud2

    bag = tmp_path / "bag"
    rclpy.init(args=["--ros-args", "-p", f"output:={bag}", "-p", "min_free_mb:=1.0", "-p", "offer_grace_s:=1.5"])
    rec = RecorderNode()
    hidden = {"/rv/blocks/encoders", "/rv/blocks/torque"}
    real_query = rec.get_publishers_info_by_topic
    rec.get_publishers_info_by_topic = lambda name: [] if name in hidden else real_query(name)
    node = rclpy.create_node("rig_like")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    pubs = {s: node.create_publisher(PointCloud2, f"/rv/blocks/{s}", qos) for s in ("encoders", "torque")}
    ex = SingleThreadedExecutor()
    ex.add_node(rec)
    ex.add_node(node)

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)

    def publish(k):
        for s, p in pubs.items():
            p.publish(block_to_pointcloud2(SampleBlock(s, k * 0.01, 1e-4, k * 100, ("a_rad",), ("rad",),
                                                       np.full((100, 1), float(k)))))

    try:
        end = time.monotonic() + 30
        while time.monotonic() < end and not all(p.get_subscription_count() for p in pubs.values()):
            spin(0.05)
        for k in range(20):
            publish(k)
            spin(0.01)
        spin(0.2)
        assert len(rec.held["/rv/blocks/encoders"]) == 20 and not rec.writer.is_written("/rv/blocks/encoders")
        hidden.discard("/rv/blocks/encoders")  # its publisher is discovered now
        spin(OFFER_POLL_S + 0.3)
        assert "/rv/blocks/encoders" not in rec.held and rec.writer.is_written("/rv/blocks/encoders")
        for k in range(20, 30):
            publish(k)
            spin(0.01)
        spin(1.5)  # past the grace period: torque is written without offers
        assert "/rv/blocks/torque" not in rec.held
    finally:
        rec.close()
        ex.shutdown()
        node.destroy_node()
        rec.destroy_node()
        rclpy.try_shutdown()
    with AnyReader([bag]) as r:
        conns = {c.topic: c for c in r.connections}
        got = {t: [] for t in conns}
        for c, t_ns, raw in r.messages():
            got[c.topic].append((t_ns, r.deserialize(raw, c.msgtype).header.stamp.nanosec))
    offers = {t: [(q.reliability.value, q.durability.value) for q in conns[t].ext.offered_qos_profiles] for t in conns}
    assert offers["/rv/blocks/encoders"] == [(1, 2)]  # reliable, volatile: what its publisher offered
    assert offers["/rv/blocks/torque"] == []  # never discovered
    for t in ("/rv/blocks/encoders", "/rv/blocks/torque"):
        stamps = [s for _, s in got[t]]
        assert stamps == sorted(stamps) and len(stamps) == 30, (t, stamps)  # every block, in order
        assert [x for x, _ in got[t]] == sorted(x for x, _ in got[t])  # receive times kept
