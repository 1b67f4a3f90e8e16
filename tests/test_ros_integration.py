"""Integration over real DDS (localhost only, a test-chosen domain): nodes in separate processes, a real MCAP bag read
back by two independent readers."""

import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from rv_msgs_py.contract import BLOCK_STREAMS

from rosproc import (call_trigger, run_rig, sim_status_messages, spin_until, spin_while_running, start, stop,
                     wait)

pytest.importorskip("rclpy")

SIXTY_S = {"name": "steady_60s", "description": "1215 rpm, rated load, 60 s", "source": "test",
           "steps": [{"ramp_speed": {"to_rpm": 1215, "over_s": 0.1}}, {"ramp_load": {"to_nm": 412, "over_s": 0.1}},
                     {"hold": {"duration_s": 59.8}}]}


def _program(tmp: Path, data: dict) -> str:
    p = tmp / f"{data['name']}.yaml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


def test_sixty_seconds_realtime_zero_loss_and_bag_reads_back(ros_env, tmp_path):
    res = run_rig(ros_env, tmp_path, _program(tmp_path, SIXTY_S), timeout=240)
    counts = res["counts"]
    assert counts["encoders"]["samples"] == 600001 and counts["torque"]["samples"] == 600001
    assert counts["accel"]["samples"] == 1536001
    assert all(c["missing"] == 0 and c["gaps"] == 0 and c["bad"] == 0 for c in counts.values()), counts
    print(f"\nblock latency (receive - last sample stamp): {res['block_latency_s']}")
    bag = res["bag"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    mcap_files = sorted(bag.glob("*.mcap"))
    assert mcap_files
    # independent reader 1: mcap + mcap-ros2-support, decoding every message
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    by_topic: dict[str, int] = {}
    decoded_blocks = 0
    for f in mcap_files:
        with open(f, "rb") as fh:
            for _schema, channel, _message, ros_msg in make_reader(fh, decoder_factories=[DecoderFactory()]) \
                    .iter_decoded_messages():
                by_topic[channel.topic] = by_topic.get(channel.topic, 0) + 1
                if channel.topic == "/rv/blocks/encoders":
                    assert [fd.name for fd in ros_msg.fields][:2] == ["seq", "t_offset_s"]
                    decoded_blocks += 1
    assert by_topic["/rv/blocks/encoders"] == by_topic["/rv/blocks/torque"] == by_topic["/rv/blocks/accel"] == 6000
    assert decoded_blocks == 6000
    # independent reader 2: rosbags AnyReader
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        counts2 = {c.topic: c.msgcount for c in reader.connections}
        for conn, _t, raw in reader.messages(connections=[c for c in reader.connections
                                                          if c.topic == "/rv/blocks/accel"][:1]):
            msg = reader.deserialize(raw, conn.msgtype)
            assert msg.width == 256 or msg.width == 257 or msg.width == 255
            break
    for t, n in by_topic.items():
        assert counts2[t] == n, t


def test_fast_pacing_with_clock_gives_the_realtime_figures(ros_env, tmp_path):
    rt = run_rig(ros_env, tmp_path, "seed002_run", "realtime", record=False)
    fast = run_rig(ros_env, tmp_path, "seed002_run", "fast", record=False)
    for r in (rt, fast):
        assert all(c["missing"] == 0 for c in r["counts"].values()), r["counts"]
    for fam, key in (("stiffness", "mean_nm_per_arcmin"), ("stiffness", "peak_to_peak_nm_per_arcmin"),
                     ("te", "peak_to_peak_arcsec"), ("te", "rms_arcsec"), ("vibration", "rms_m_s2")):
        a, b = rt["figures"][fam][key], fast["figures"][fam][key]
        assert a == pytest.approx(b, rel=1e-6), (fam, key)


def _run_sim_watching_diagnostics(ros_env: dict, on_status: Callable[[dict[str, str]], object], **params
                                  ) -> tuple[int, str]:
    """The sim node with params (exit_when_done; waiting for this process's block subscriptions, so that discovery
    has matched it before its program starts) beside a /diagnostics listener: on_status(the values of each
    rv_sim_node status). Its exit code and output."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import PointCloud2

    from rv_msgs_py.contract import qos_blocks, qos_figures

    rclpy.init()
    node = rclpy.create_node("rv_test_diagnostics_listener")

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "rv_sim_node":
                on_status({v.key: v.value for v in st.values})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos_figures())
    for s in BLOCK_STREAMS:
        node.create_subscription(PointCloud2, f"/rv/blocks/{s}", lambda m: None, qos_blocks())
    sim = start("rv_sim_node.node", ros_env, exit_when_done=True, wait_for_subscribers=1, **params)
    try:
        out = spin_while_running(node, sim, after_s=1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return sim.returncode, out


def _settling_case(tmp_path: Path, capacity_j_k: float, max_s: float, lubricant: dict | None = None
                   ) -> tuple[str, str]:
    """rv40e_class with a case of capacity_j_k (R C = 0.6 s per J/K, 14.6 K rise at rated load; lubricant: its
    housing's lubricant-node fields) as a preset file, and a program that runs it up and holds until the case settles
    at 0.1 K/s over 1 s: their paths."""
    from rv_sim_node.params import preset_path

    data = yaml.safe_load(preset_path("rv40e_class").read_text(encoding="utf-8"))
    data["housing"]["thermal_capacity_j_per_k"] = capacity_j_k
    data["housing"].update(lubricant or {})
    preset = tmp_path / "rv40e_small_case.yaml"
    preset.write_text(yaml.safe_dump(data), encoding="utf-8")
    program = _program(tmp_path, {"name": "settle", "steps": [
        {"ramp_speed": {"to_rpm": 1215, "over_s": 0.1}}, {"ramp_load": {"to_percent_rated": 100, "over_s": 0.1}},
        {"hold_until_settled": {"rate_k_per_h": 360, "window_s": 1.0, "max_s": max_s}}]})
    return str(preset), program


def test_the_sim_node_ends_its_program_when_a_settling_step_settles_and_logs_it(ros_env, tmp_path):
    """hold_until_settled in the node (fast pacing, no subscribers): rv40e_class with a 5 J/K case settles at
    0.1 K/s over 1 s about 12 s after its load comes on; the program, planned for up to 60.2 s, ends there."""
    preset, program = _settling_case(tmp_path, capacity_j_k=5.0, max_s=60.0)
    sim = start("rv_sim_node.node", ros_env, preset=preset, program=program, pacing="fast",
                exit_when_done=True)
    out = wait(sim, 300)
    assert sim.returncode == 0, out
    settled = re.search(r"hold_until_settled\(.*\) settled after ([0-9.]+) s at t = ([0-9.]+) s", out)
    done = re.search(r"done at t = ([0-9.]+) s", out)
    assert settled and done, out
    assert 10.0 < float(settled.group(1)) < 15.0 and float(done.group(1)) == pytest.approx(
        float(settled.group(2)), abs=0.06), out


def test_the_sim_node_s_diagnostics_say_how_a_settling_step_s_judgement_stands(ros_env, tmp_path):
    """Realtime, rv40e_class with a 1 J/K case (R C = 0.6 s): while hold_until_settled runs, /diagnostics carries
    the slope of the thermometer's readings over its window, their number and its limit (nan and 0 before one
    window), falling toward the limit; the step ends ~3.3 s after it begins, once the slope is within it. A
    lubricant's node of 0.1 J/K, 0.01 K/W from the case (a lead of ~0.24 K at rated load) puts the oil's temperature
    beside them, rising."""
    preset, program = _settling_case(tmp_path, capacity_j_k=1.0, max_s=30.0, lubricant={
        "lubricant_thermal_capacity_j_per_k": 0.1, "lubricant_to_case_resistance_k_w": 0.01})
    reports: list[dict[str, str]] = []  # the settling step's reports
    returncode, out = _run_sim_watching_diagnostics(
        ros_env, lambda kv: reports.append(kv) if kv.get("program_step_index") == "2" else None,
        preset=preset, program=program, pacing="realtime")
    assert returncode == 0, out
    settled = re.search(r"hold_until_settled\(.*\) settled after ([0-9.]+) s", out)
    assert settled and 2.5 < float(settled.group(1)) < 4.5, out
    during = [r for r in reports if "settling_rate_k_per_h" in r]
    assert during and during[0]["settling_readings"] == "0" and during[0]["settling_rate_k_per_h"] == "nan", reports
    judged = [float(r["settling_rate_k_per_h"]) for r in during if r["settling_readings"] == "11"]
    assert len(judged) >= 2 and all(rate > 360.0 for rate in judged), during  # before it ended, above its limit
    assert judged == sorted(judged, reverse=True)  # the case warming ever more slowly
    assert all(r["settling_limit_k_per_h"] == "360" and r["settling_window_s"] == "1" for r in during)
    oil_c = [float(r["lubricant_temperature_c"]) for r in during]
    assert oil_c == sorted(oil_c) and oil_c[-1] > oil_c[0] + 1.0 and oil_c[-1] > 20.0, oil_c


def test_the_sim_node_warns_of_peers_that_cannot_match_without_per_spin_event_handlers(ros_env):
    """The sim node's endpoints carry none of rclpy's QoS event handlers (waitables its executor takes through on
    every spin: ~190 us of a 1 ms period), and its 1 Hz look at the graph gives their warnings instead, once per
    peer: a reliable subscription to the best-effort joint_states, a best-effort publisher of a reliable command,
    a command published with another type. A compatible peer gets none."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    from rv_msgs_py.contract import qos_commands, qos_display

    rclpy.init()
    peer = rclpy.create_node("rv_test_peer")
    reliable = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
    best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    got = []
    peer.create_subscription(JointState, "/rv/joint_states", lambda m: None, reliable)
    peer.create_subscription(JointState, "/rv/joint_states", got.append, qos_display())  # compatible
    peer.create_publisher(Float64, "/rv/cmd/load_torque", best_effort)
    peer.create_publisher(Float64, "/rv/cmd/input_position", qos_commands())  # compatible
    peer.create_publisher(String, "/rv/cmd/input_speed", qos_commands())
    sim = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="realtime", duration_s=4.0,
                exit_when_done=True)
    try:
        out = spin_while_running(peer, sim)
    finally:
        peer.destroy_node()
        rclpy.try_shutdown()
    assert sim.returncode == 0, out
    warned = [line for line in out.splitlines() if "no messages pass between them" in line]
    assert len(warned) == 3, out
    assert any("/rv/joint_states: a subscription of /rv_test_peer has a QoS this node's publisher cannot match "
               "(ERROR: Best effort publisher and reliable subscription)" in w for w in warned), warned
    assert any("/rv/cmd/load_torque: a publisher of /rv_test_peer has a QoS this node's subscription cannot match"
               in w and "Best effort publisher and reliable subscription" in w for w in warned), warned
    assert any("/rv/cmd/input_speed: a publisher of /rv_test_peer has type std_msgs/msg/String, this node's "
               "subscription std_msgs/msg/Float64" in w for w in warned), warned
    assert got, "the compatible subscription received no joint states"


def test_the_sim_node_reports_each_program_step_on_diagnostics_as_it_begins(ros_env, tmp_path):
    """/diagnostics names each program step within the control period it begins in, not at the next 1 Hz status:
    four steps in 1 s of sim time, run in fast pacing (well under a second of wall time), are each reported, with
    their starts."""
    program = _program(tmp_path, {"name": "four_steps", "steps": [
        {"ramp_speed": {"to_rpm": 600, "over_s": 0.2}}, {"hold": {"duration_s": 0.3}},
        {"ramp_load": {"to_nm": 100, "over_s": 0.2}}, {"hold": {"duration_s": 0.3}}]})
    seen: dict[int, tuple[float, float]] = {}  # step index: (its start, the sim time of its first report)
    returncode, out = _run_sim_watching_diagnostics(
        ros_env, lambda kv: seen.setdefault(int(kv["program_step_index"]), (float(kv["program_step_start_s"]),
                                                                         float(kv["sim_time_s"]))),
        program=program, pacing="fast")
    assert returncode == 0, out
    assert {1, 2, 3} <= seen.keys(), (seen, out)
    for k, start_s in ((1, 0.2), (2, 0.5), (3, 0.7)):
        reported_start_s, at_s = seen[k]
        assert reported_start_s == pytest.approx(start_s, abs=1e-6)
        assert start_s <= at_s <= start_s + 0.001 + 1e-6, (k, seen[k])  # within the period it began in


def test_the_wait_for_subscribers_times_out_from_when_the_model_is_ready(ros_env):
    """With nobody subscribed the sim starts anyway after wait_timeout_s, counted from when its model is ready: a
    cold kernel compile (minutes) must not use up the wait (it used to count from the node's start)."""
    import re

    p = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="fast", duration_s=0.05, exit_when_done=True,
              wait_for_subscribers=1, wait_timeout_s=1.0)
    out = wait(p, 300)
    assert p.returncode == 0, out
    stamp = {}
    for line in out.splitlines():
        m = re.match(r"\[(?:INFO|WARN)\] \[(\d+\.\d+)\]", line)
        if m and "model ready" in line:
            stamp["ready"] = float(m[1])
        elif m and "starting anyway" in line:
            stamp["start"] = float(m[1])
    assert "only [0, 0, 0, 0] subscriber(s) after 1.0 s: starting anyway" in out, out
    assert stamp["start"] - stamp["ready"] >= 0.9, (stamp, out)
    # fast pacing has no wall-clock schedule: the sim's account names no lag (it gave a negative one)
    assert re.search(r"done at t = 0\.0500 s \(\d+ blocks, fast pacing: no schedule to lag behind; ", out), out


def test_without_autostart_the_wait_for_subscribers_counts_from_the_start_request(ros_env):
    """A sim that idles (autostart false) longer than wait_timeout_s still waits that long after `sim/start`: the wait
    counted from when the model was ready, so a later start gave up at once. Meanwhile /diagnostics say it waits."""
    import rclpy

    p = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="fast", duration_s=0.05, exit_when_done=True,
              autostart=False, wait_for_subscribers=1, wait_timeout_s=2.0)
    rclpy.init()
    node = rclpy.create_node("rv_test_wait_from_start")
    messages = sim_status_messages(node)
    try:
        spin_until(node, lambda: bool(messages), 300.0)  # the model is ready
        spin_until(node, lambda: False, 3.0)  # idle past the timeout
        assert set(messages) == {"stopped"}, messages
        start_request_s = time.time()  # the log's stamps are the system clock's
        answer = call_trigger(node, "/rv/sim/start")
        assert "once every block topic has 1 matched subscriber(s)" in answer, answer
        out = spin_while_running(node, p, timeout=60.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(p)
    assert p.returncode == 0, out
    gave_up = re.search(r"\[WARN\] \[(\d+\.\d+)\].*only \[0, 0, 0, 0\] subscriber\(s\) after 2.0 s: "
                        r"starting anyway", out)
    assert gave_up, out
    assert float(gave_up[1]) - start_request_s >= 1.9, (start_request_s, out)
    assert "waiting for subscribers" in messages and messages[-1] == "done", messages
    assert "done at t = 0.0500 s" in out


def test_after_a_reset_the_run_waits_for_subscribers_again(ros_env):
    """Each run waits for its subscribers, the one after sim/reset too, its timeout counted from the reset: the wait's
    count used to drop to 0 once the first run had started, so the run after a reset began at once, to nobody."""
    import rclpy

    p = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="fast", duration_s=0.05,
              wait_for_subscribers=1, wait_timeout_s=2.0)
    rclpy.init()
    node = rclpy.create_node("rv_test_wait_after_reset")
    messages = sim_status_messages(node)
    try:
        spin_until(node, lambda: "done" in messages, 300.0)  # the first run: the wait's timeout, then 0.05 s
        assert "done" in messages, stop(p)[-2000:]
        reset_request_s = time.time()  # the log's stamps are the system clock's
        answer = call_trigger(node, "/rv/sim/reset")
        assert answer == "program reset to t = 0: running once every block topic has 1 matched subscriber(s)"
        del messages[:]
        spin_until(node, lambda: "waiting for subscribers" in messages and messages[-1] == "done", 60.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        out = stop(p)
    # (the first run's own `waiting` status may come before this node's subscription matched: not judged here)
    assert "waiting for subscribers" in messages and messages[-1] == "done", messages
    gave_up = [float(m[1]) for m in re.finditer(r"\[WARN\] \[(\d+\.\d+)\].*only \[0, 0, 0, 0\] subscriber\(s\) "
                                                r"after 2.0 s: starting anyway", out)]
    assert len(gave_up) == 2, out
    assert gave_up[1] - reset_request_s >= 1.9, (reset_request_s, out)
    assert out.count("done at t = 0.0500 s") == 2, out


def test_bad_startup_parameters_refuse_to_start(ros_env, tmp_path):
    """Each node refuses a bad parameter at start-up, naming it, its value and what it must be, with exit code 2.
    The cases start together (each refusal is a process's start-up: ~2.5 s of imports, one after the other 21 s)."""
    (tmp_path / "binary.yaml").write_bytes(b"\x89PNG\r\n\x1a\n")
    (tmp_path / "old_bag").mkdir()
    cases = [
        ("rv_sim_node.node", {"preset": str(tmp_path / "binary.yaml")},
         ["refusing to start", "<file> = 'byte 0': not UTF-8 text"]),
        ("rv_sim_node.node", {"preset": "rv9000"}, ["unknown preset"]),
        ("rv_sim_node.node", {"pacing": "warp"}, ["pacing"]),
        ("rv_sim_node.node", {"block_s": 5.0}, ["refusing to start"]),
        # a sensor rate: below a sample per block, or one the accelerometer's anti-alias filter (10 kHz) would
        # alias at
        ("rv_sim_node.node", {"encoder_rate_hz": 50.0}, ["refusing to start", "encoder_rate_hz = 50", "100-1e6"]),
        ("rv_sim_node.node", {"accel_rate_hz": 12800.0},
         ["refusing to start", "accelerometer.bandwidth_hz = 10000.0", "5760"]),
        # the analysis node's and the recorder's parameters
        ("rv_analysis.node", {"ratio": 0.5}, ["refusing to start", "ratio", "0.5", "Min: 1.0"]),
        ("rv_analysis.node", {"namespace": "/1abc"},
         ["refusing to start: parameter namespace = '/1abc': the token '1abc': a ROS 2 namespace is tokens"]),
        ("rv_analysis.node", {"window_s": 2}, ["refusing to start", "'window_s' to '2' of type 'INTEGER', expecting "
                                               "type 'DOUBLE'", "give its value with a decimal point, e.g. 2.0 for 2"]),
        ("rv_analysis.node", {"teeth": [16, 32]}, ["refusing to start", "teeth = [16, 32]", "4 tooth counts"]),
        ("rv_analysis.node", {"summary_file": str(tmp_path / "no_such_dir" / "summary.json")},
         ["refusing to start", "no_such_dir/summary.json': cannot be written"]),
        ("rv_analysis.node", {"window_s": 10.0, "thermal_window_s": 5.0},
         ["refusing to start", "thermal_window_s = 5: must not be below window_s = 10"]),
        ("rv_rig.recorder", {"split_size_mb": -1.0}, ["refusing to start", "split_size_mb", "-1.0", "Min: 0.0"]),
        ("rv_rig.recorder", {"output": str(tmp_path / "old_bag")},
         [f"refusing to start: output = '{tmp_path / 'old_bag'}': cannot start a bag there: it exists"]),
    ]
    procs = [start(module, ros_env, **params) for module, params, _ in cases]
    for p, (module, params, words) in zip(procs, cases):
        out = wait(p, 120)
        assert p.returncode == 2 and all(w in out for w in words), (module, params, out)


def test_a_parameter_a_node_has_not_is_named_in_a_warning_with_the_closest_it_has(ros_env, tmp_path):
    """rclpy ignores an override of a parameter a node never declares without a word, so that a typo (`fidelty`)
    ran the default. Each node warns of them at start-up, naming the nearest parameter it has, and runs on."""
    sim = start("rv_sim_node.node", ros_env, fidelty="bending_torsional", duration_s=0.01, pacing="fast",
                exit_when_done=True)
    analysis = start("rv_analysis.node", ros_env, widow_s=2.0, zzz=1)
    recorder = start("rv_rig.recorder", ros_env, output=str(tmp_path / "bag"), splitsize_mb=3.0)
    try:
        sim_out = wait(sim, 120)
        time.sleep(1.0)
    finally:
        outs = [stop(analysis), stop(recorder)]
    assert sim.returncode == 0, sim_out
    assert "[rv_sim_node]: ignoring parameter(s) fidelty (did you mean fidelity?): rv_sim_node has no such " \
           "parameter\n" in sim_out and ", torsional, pacing fast" in sim_out, sim_out
    assert "[rv_analysis_node]: ignoring parameter(s) widow_s (did you mean window_s?), zzz: rv_analysis_node has " \
           "no such parameter\n" in outs[0] and "window 1.0 s" in outs[0], outs[0]
    assert "[rv_recorder]: ignoring parameter(s) splitsize_mb (did you mean split_size_mb?): rv_recorder has no " \
           "such parameter\n" in outs[1], outs[1]
    for out in (sim_out, *outs):  # the parameters they have: no warning
        assert out.count("ignoring parameter(s)") == 1, out


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "sigint"])
def test_a_signal_during_a_cold_model_preparation_stops_the_sim_node_at_once(ros_env, tmp_path, signum):
    """On a cold kernel cache the sim node prepares its model for a minute or more (the compile) before its first
    spin: a SIGTERM or Ctrl-C then must not wait for the compile's end. It ends within seconds, code 0 as a stopped
    node, saying it stopped while starting."""
    env = dict(ros_env, NUMBA_CACHE_DIR=str(tmp_path / "cold_cache"))
    proc = subprocess.Popen([sys.executable, "-m", "rv_sim_node.node"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)
    reader.start()
    end = time.monotonic() + 60.0
    while not any("preparing the model" in line for line in lines) and time.monotonic() < end:
        time.sleep(0.05)
    assert any("preparing the model" in line for line in lines), "".join(lines)
    time.sleep(4.0)  # into the compile (over a minute on a cold cache)
    assert proc.poll() is None, "".join(lines)
    sent = time.monotonic()
    proc.send_signal(signum)
    try:
        proc.wait(timeout=20.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError("the node went on preparing its model after the signal:\n" + "".join(lines))
    took_s = time.monotonic() - sent
    reader.join(timeout=5.0)
    out = "".join(lines)
    assert proc.returncode == 0, out
    assert f"rv_sim_node: stopped while starting ({signum.name}), before the node's first spin" in out, out
    assert "Traceback" not in out and "model ready" not in out, out
    assert took_s < 10.0, took_s  # 1.1-1.6 s measured here


def test_nan_command_and_malformed_block_are_logged_and_survived(ros_env, tmp_path):
    import rclpy
    from sensor_msgs.msg import PointCloud2, PointField
    from std_msgs.msg import Float64

    from rv_msgs_py.contract import qos_blocks, qos_commands

    prog = _program(tmp_path, {"name": "steady_4s", "steps": [{"ramp_speed": {"to_rpm": 600, "over_s": 0.1}},
                                                               {"hold": {"duration_s": 3.9}}]})
    rclpy.init()
    node = rclpy.create_node("rv_test_bad_input")
    pub_cmd = node.create_publisher(Float64, "/rv/cmd/input_speed", qos_commands())
    pub_bad = node.create_publisher(PointCloud2, "/rv/blocks/encoders", qos_blocks())
    stop_evt = threading.Event()

    def spam():
        while not stop_evt.is_set():
            pub_cmd.publish(Float64(data=float("nan")))
            bad = PointCloud2(width=1, height=1, point_step=8, row_step=8, data=b"\0" * 8,
                              fields=[PointField(name="junk", offset=0, datatype=8, count=1)])
            pub_bad.publish(bad)
            time.sleep(0.2)

    th = threading.Thread(target=spam, daemon=True)
    th.start()
    try:
        res = run_rig(ros_env, tmp_path, prog, record=False, timeout=120)
    finally:
        stop_evt.set()
        th.join()
        node.destroy_node()
        rclpy.try_shutdown()
    assert "command ignored" in res["outputs"]["sim"] and "finite" in res["outputs"]["sim"]
    assert res["counts"]["encoders"]["bad"] > 0
    assert "malformed block ignored" in res["outputs"]["analysis"]
    good = res["counts"]
    assert good["torque"]["samples"] == 40001 and good["accel"]["samples"] == 102401


def test_replayed_bag_gives_the_live_figures(ros_env, tmp_path):
    live = run_rig(ros_env, tmp_path, "seed002_run", "realtime", record=True)
    bag = live["bag"]
    summary = tmp_path / "replay_analysis.json"
    # the replay and its analysis node on a domain of their own (still localhost only): on the live run's domain,
    # endpoints of its nodes that have not yet left the graph can satisfy --wait-for-subscribers, so that the replay
    # starts before this analysis node subscribed (the likely cause of one CI failure: the analysis node got 0
    # encoder and torque blocks and the last 13 of 80 accelerometer ones, from a bag that holds all of them)
    replay_env = dict(ros_env, ROS_DOMAIN_ID=str(201 + int(ros_env["ROS_DOMAIN_ID"]) % 30))
    assert replay_env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    analysis = start("rv_analysis.node", replay_env, summary_file=str(summary))
    try:
        rep = subprocess.run([sys.executable, "-m", "rv_rig.cli", "replay", str(bag), "--topics",
                              *(f"/rv/blocks/{s}" for s in BLOCK_STREAMS), "--wait-for-subscribers", "1"],
                             env=replay_env, capture_output=True, text=True, timeout=120)
        assert rep.returncode == 0, rep.stderr
        time.sleep(1.0)
    finally:
        stop(analysis)
    import json

    replayed = json.loads(summary.read_text())
    assert replayed["counts"] == live["counts"]
    for fam, key in (("stiffness", "mean_nm_per_arcmin"), ("te", "peak_to_peak_arcsec"), ("vibration", "rms_m_s2")):
        assert replayed["figures"][fam][key] == pytest.approx(live["figures"][fam][key], rel=1e-12), (fam, key)
    # seed002_run opens at rest without load: both took the same tare from that run
    assert live["figures"]["angle_tare"]["tared"] and replayed["figures"]["angle_tare"] == live["figures"]["angle_tare"]


def test_analysis_node_on_the_accelerometer_stream_alone_reports_vibration(ros_env, tmp_path):
    """Block streams arrive in any order, and a rig may wire an accelerometer only: the node's figures timer must take
    a window with no encoder samples (its report's time was NaN, and stamping it crashed the node: seen once in the
    main job, when the first accelerometer block beat the first encoder block to a figures tick)."""
    import json

    summary = tmp_path / "accel_only.json"
    analysis = start("rv_analysis.node", ros_env, summary_file=str(summary), figures_rate_hz=20.0)
    try:
        rep = subprocess.run([sys.executable, "-m", "rv_rig.cli", "replay", "bags/seed002_run", "--topics",
                              "/rv/blocks/accel", "--wait-for-subscribers", "1"], env=ros_env, capture_output=True,
                             text=True, timeout=120)
        assert rep.returncode == 0, rep.stderr
        time.sleep(1.0)  # figures ticks after the last block too
        alive = analysis.poll() is None
    finally:
        out = stop(analysis)
    assert alive and analysis.returncode == 0, out
    s = json.loads(summary.read_text())
    assert s["counts"]["accel"]["samples"] == 20481 and s["counts"]["encoders"]["samples"] == 0
    fig = s["figures"]
    assert fig["stiffness"] is None and fig["te"] is None
    assert fig["vibration"]["rms_m_s2"] > 0 and 0.7 < fig["t_end_s"] < 0.8


def test_analysis_node_on_best_effort_blocks_says_why_it_gets_none_and_takes_them_when_told(ros_env, tmp_path):
    """A rig driver may publish its blocks best effort (sensor-data QoS), which the contract's reliable subscription
    does not match: the node received nothing and said nothing of it. It now names the policy and the parameter
    to set, and with block_reliability:=best_effort it takes them. The driver here: the sample bag replayed with
    a ros2-bag-play-style override file making every block topic best effort."""
    import json

    topics = [f"/rv/blocks/{s}" for s in BLOCK_STREAMS]
    overrides = tmp_path / "best_effort.yaml"
    overrides.write_text(yaml.safe_dump({t: {"reliability": "best_effort"} for t in topics}))
    outs, summaries = {}, {}
    for reliability in ("reliable", "best_effort"):
        summary = tmp_path / f"{reliability}.json"
        analysis = start("rv_analysis.node", ros_env, summary_file=str(summary), block_reliability=reliability)
        replay = [sys.executable, "-m", "rv_rig.cli", "replay", "bags/seed002_run", "--topics", *topics,
                  "--qos-overrides", str(overrides)]
        try:
            if reliability == "reliable":  # no match, so no subscriber to wait for: the bag looped for 6 s
                rep = subprocess.Popen([*replay, "--loop"], env=ros_env, stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL)
                time.sleep(6.0)
                stop(rep)
            else:
                rep = subprocess.run([*replay, "--wait-for-subscribers", "1"], env=ros_env, capture_output=True,
                                     text=True, timeout=120)
                assert rep.returncode == 0, rep.stderr
                time.sleep(1.0)
        finally:
            outs[reliability] = stop(analysis)
        summaries[reliability] = json.loads(summary.read_text())
    assert all(c["messages"] == 0 for c in summaries["reliable"]["counts"].values())
    assert "/rv/blocks/encoders: a publisher offers a QoS this node's reliable subscription cannot match " \
           "(RELIABILITY)" in outs["reliable"] and "block_reliability:=best_effort" in outs["reliable"]
    got = summaries["best_effort"]
    assert all(c["messages"] > 0 for c in got["counts"].values()), got["counts"]
    assert "cannot match" not in outs["best_effort"]
    assert got["figures"]["vibration"]["rms_m_s2"] > 0


def _params_file(tmp: Path, example: str, node: str, **changes) -> str:
    """examples/<example> with `changes` made to node's parameters, written to tmp."""
    params = yaml.safe_load((Path("examples") / example).read_text())
    params[node]["ros__parameters"].update(changes)
    f = tmp / example
    f.write_text(yaml.safe_dump(params))
    return str(f)


def test_the_example_params_files_list_every_parameter_each_node_declares(ros_env, tmp_path):
    import rclpy

    from rv_analysis.node import AnalysisNode
    from rv_rig.recorder import RecorderNode
    from rv_sim_node.node import SimNode

    rclpy.init(args=["--ros-args", "-p", f"output:={tmp_path / 'bag'}"])
    try:
        for cls, example in ((SimNode, "sim_node_params.yaml"), (AnalysisNode, "analysis_node_params.yaml"),
                             (RecorderNode, "recorder_params.yaml")):
            node = cls()
            try:
                listed = yaml.safe_load((Path("examples") / example).read_text())[node.get_name()]["ros__parameters"]
                rclpy_own = {"use_sim_time", "start_type_description_service"}  # every rclpy node declares them
                declared = {name for name in node._parameters if name not in rclpy_own}
                assert set(listed) - rclpy_own == declared, (example, sorted(declared ^ set(listed)))
                for name, value in listed.items():  # each example value is one the node takes
                    assert type(node.get_parameter(name).value) is type(value), (example, name, value)
            finally:
                if hasattr(node, "close"):
                    node.close()
                node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_every_node_runs_from_its_example_params_file(ros_env, tmp_path):
    """The three nodes as a ROS user starts them: `--ros-args --params-file` with the files in examples/ (the sim in
    fast pacing for 0.3 s of rv40e_class's hysteresis program, the analysis on its /clock)."""
    import json

    def run(module: str, params_file: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", module, "--ros-args", "--params-file", params_file],
                                env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    summary, bag = tmp_path / "summary.json", tmp_path / "bag"
    # the example rig config at other rates: the node's rate parameters, left at 0, take the file's
    rig = yaml.safe_load(Path("examples/rig_config.yaml").read_text())
    for name in ("input_encoder", "output_encoder"):
        rig["sensors"][name]["rate_hz"] = 5000.0
    rig["sensors"]["accelerometer"].update(rate_hz=12800.0, bandwidth_hz=5000.0)
    (tmp_path / "rig.yaml").write_text(yaml.safe_dump(rig))
    rec = run("rv_rig.recorder", _params_file(tmp_path, "recorder_params.yaml", "rv_recorder", output=str(bag)))
    ana = run("rv_analysis.node", _params_file(tmp_path, "analysis_node_params.yaml", "rv_analysis_node",
                                               summary_file=str(summary), use_sim_time=True))
    sim = run("rv_sim_node.node", _params_file(tmp_path, "sim_node_params.yaml", "rv_sim_node", pacing="fast",
                                               duration_s=0.3, exit_when_done=True, wait_for_subscribers=2,
                                               rig_config=str(tmp_path / "rig.yaml")))
    try:
        sim_out = wait(sim, 600)  # run alone on a cold cache, the sim compiles the kernel first (1-3 min)
        time.sleep(1.0)
    finally:
        ana_out, rec_out = stop(ana), stop(rec)
    assert sim.returncode == 0, sim_out
    assert "rv40e_class, program hysteresis" in sim_out and "done at t = 0.3000 s" in sim_out
    assert "ratio 81, rated 412 N.m, window 1.0 s (thermal 1800.0 s), under /rv" in ana_out, ana_out
    assert f"recording 15 topics to {bag}" in rec_out and "samples lost upstream: none" in rec_out, rec_out
    counts = json.loads(summary.read_text())["counts"]
    assert counts["encoders"]["samples"] == 1501 and counts["accel"]["samples"] == 3841, counts
    assert counts["torque"]["samples"] == 3001, counts
    assert (bag / "metadata.yaml").exists()


def test_recorder_sigterm_closes_the_bag_and_disk_floor_stops_cleanly(ros_env, tmp_path):
    rec = start("rv_rig.recorder", ros_env, output=str(tmp_path / "bag"))
    sim = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="realtime", exit_when_done=True,
                wait_for_subscribers=1)
    wait(sim, 120)
    time.sleep(0.5)
    rec.send_signal(signal.SIGTERM)
    out = wait(rec, 30)
    assert "closed" in out and "samples lost upstream" in out
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "bag"]) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    assert counts["/rv/blocks/encoders"] == 80
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert "rv_rig.samples_lost_upstream" in meta["custom_data"]
    # a free-space floor above what the disk has: the recorder stops at its first message, with a clear line
    rec = start("rv_rig.recorder", ros_env, output=str(tmp_path / "full"), min_free_mb=1e12)
    sim = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="fast", exit_when_done=True,
                wait_for_subscribers=1)
    wait(sim, 120)
    out = wait(rec, 30)
    assert rec.returncode == 3 and "free space below" in out
    with AnyReader([tmp_path / "full"]) as r:  # closed properly: still a valid bag
        assert r.message_count >= 0


def test_nodes_in_a_ros_namespace_put_the_contract_under_it(ros_env, tmp_path):
    """`--ros-args -r __ns:=/rig2`, the ROS way to run a second rig: the topics followed the `namespace` parameter
    alone (default /rv), so that the remap left them where they were. Left empty (the default), the parameter now
    takes the node's namespace."""
    import json

    def run(module: str, *params: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", module, "--ros-args", "-r", "__ns:=/rig2",
                                 *[x for p in params for x in ("-p", p)]],
                                env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    summary, bag = tmp_path / "summary.json", tmp_path / "bag"
    rec = run("rv_rig.recorder", f"output:={bag}")
    ana = run("rv_analysis.node", f"summary_file:={summary}", "use_sim_time:=true")
    sim = run("rv_sim_node.node", "pacing:=fast", "duration_s:=0.2", "exit_when_done:=true",
              "wait_for_subscribers:=2")
    try:
        sim_out = wait(sim, 300)
        time.sleep(1.0)
    finally:
        ana_out, rec_out = stop(ana), stop(rec)
    assert sim.returncode == 0 and "under /rig2" in sim_out, sim_out
    assert "under /rig2" in ana_out, ana_out
    assert "recording 15 topics" in rec_out and "samples lost upstream: none" in rec_out, rec_out
    assert json.loads(summary.read_text())["counts"]["encoders"]["samples"] == 2001
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        topics = {c.topic for c in r.connections}
    assert "/rig2/blocks/encoders" in topics and "/diagnostics" in topics and not any(
        t.startswith("/rv/") for t in topics), topics


# A node whose build is stopped while its code runs as a callback from C (as numba's compile runs llvmlite's
# object-cache hook): the callback signals the process itself, so that the handler raises inside it, where the
# exception cannot unwind. Then the build either fails on it (numba: "no compiled object yet") or goes on.
_BUILD_STOPPED_IN_A_C_CALLBACK = """
import ctypes, os, signal, sys, time
from rv_msgs_py.ros import run_node

def in_a_c_callback():
    compare = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
    def hook(a, b):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.2)  # the handler runs here, inside the callback
        return 0
    items = (ctypes.c_int * 2)(2, 1)
    ctypes.CDLL(None).qsort(items, 2, ctypes.sizeof(ctypes.c_int), compare(hook))

def fails_after():
    in_a_c_callback()
    raise RuntimeError("no compiled object yet")

def goes_on():
    in_a_c_callback()
    time.sleep(60.0)

def in_one_long_c_call():  # no bytecode runs in the main thread, so neither does the signal's Python handler
    import hashlib, threading
    threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM)).start()
    hashlib.pbkdf2_hmac("sha256", b"p", b"s", 200_000_000)  # one C call of a minute or more, the GIL released

sys.exit(run_node({"fails": fails_after, "goes_on": goes_on, "in_c": in_one_long_c_call}[sys.argv[1]],
                  "probe_node", None, [], stop_while_building=True))
"""


@pytest.mark.parametrize("after", ["fails", "goes_on", "in_c"])
def test_a_stop_inside_a_callback_from_c_or_a_long_c_call_still_stops_the_build(ros_env, after):
    """A stop inside a callback from C: the exception it raises is swallowed by the C caller (handed to
    sys.unraisablehook); a build that fails on it right after is read as the stop, one that goes on is ended by the
    watchdog (STOP_WATCHDOG_S). A stop during one long C call, where no Python handler can run: the watchdog, told
    by the C-level handler (signal.set_wakeup_fd), ends it. Each time the node ends, code 0, with its one line and
    no traceback."""
    from rv_msgs_py.ros import STOP_WATCHDOG_S

    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-c", _BUILD_STOPPED_IN_A_C_CALLBACK, after], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    took_s = time.monotonic() - t0
    assert out.returncode == 0, out.stderr
    assert out.stderr.strip().splitlines()[-1] == "probe_node: stopped while starting (SIGTERM), before the node's " \
        "first spin", out.stderr
    assert "Traceback" not in out.stderr and "Exception ignored" not in out.stderr, out.stderr
    assert out.stderr.count("stopped while starting") == 1, out.stderr
    if after != "fails":
        assert STOP_WATCHDOG_S <= took_s < STOP_WATCHDOG_S + 10.0, took_s
