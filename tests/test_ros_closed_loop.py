"""Hardware in the loop: an external position controller closes a loop through the sim over DDS."""

import time

import numpy as np
import pytest

from rosproc import call_trigger, run_position_loop, spin_until, start, stop

pytest.importorskip("rclpy")

MAX_SETTLING_LAG_S = 0.03  # the sim's median lag behind its schedule up to which the loop's settling is judged


def test_external_controller_holds_output_setpoint_and_latency(ros_env):
    # default 1 ms control period (10 ms blocks): commands act from the next 1 kHz control period, and joint_states
    # go out with the period that sampled them. Latency figures depend on the machine's load: bench/bench_hil.py
    # measures them (against a per-block baseline); here they are printed, and the structure is asserted
    period_s = 0.001
    res = run_position_loop(ros_env, duration_s=8.0, control_period_s=period_s)
    out, arr = res["sim_output"], res["log"]
    assert len(arr), out
    assert res["commands_applied"], out[-2000:]
    off, js = res["command_offset_s"], res["js_latency_s"]
    # a command acts from the first control period that starts after its arrival: never before it (a causal rig),
    # never more than a period (+ its first step, 50 us) after it, whatever the load (times on the schedule)
    h_s = 50e-6
    assert h_s - 1e-6 <= off["min"] and off["max"] <= period_s + h_s + 1e-6, off
    # a joint state is stamped with its sample's time on the schedule (ROS time) and published once its period is
    # computed: never before its stamp
    assert np.all(js > 0.0), js.min()
    print(f"\n{res['commands_applied']} commands applied by the sim {off['min'] * 1e3:.3f}-{off['max'] * 1e3:.3f} ms "
          f"after arrival (p50 {off['p50'] * 1e3:.3f} ms, p99 {off['p99'] * 1e3:.3f} ms, schedule time base); "
          f"joint_states latency p50 {np.median(js) * 1e3:.3f} ms, p99 {np.percentile(js, 99) * 1e3:.3f} ms; "
          f"command-to-effect {', '.join(f'{x * 1e3:.1f}' for x in res['command_to_effect_all_s'])} ms; "
          f"the sim's median lag behind its schedule {res['median_lag_s'] * 1e3:.1f} ms; a period's work p50 "
          f"{res['period_work_s']['p50'] * 1e3:.3f} ms, p99 {res['period_work_s']['p99'] * 1e3:.3f} ms")
    assert 0.0 < res["period_work_s"]["p50"] <= res["period_work_s"]["p99"] <= res["period_work_s"]["max"], out
    # the rest needs a sim that keeps its realtime schedule: one running behind it delays the feedback by its lag,
    # and this loop (20 rad/s) oscillates beyond ~50 ms. On a host slowed to half speed (its rig bench at 15x instead
    # of 28x) the node fell 50-400 ms behind in 1 ms periods and the loop into a +-0.2 rad limit cycle, whatever the
    # kernel: the host is then too slow for 1 kHz HIL (the node reports it as overruns and drift; bench/bench_hil.py
    # measures it), which says nothing about the rig
    if res["median_lag_s"] is None or res["median_lag_s"] > MAX_SETTLING_LAG_S:
        pytest.skip(f"the sim ran {res['median_lag_s']} s behind its realtime schedule (median; a period's work "
                    f"p50 {res['period_work_s']['p50'] * 1e3:.3f} ms): this host cannot hold 1 kHz control periods "
                    f"now, so the loop is not judged ({out[-400:]})")
    assert res["period_work_s"]["p50"] < period_s, out[-2000:]  # a kept schedule: a period's work fits in it
    assert res["commands_applied"] > 1000, out[-2000:]
    assert len(res["command_to_effect_all_s"]) == 3, out[-2000:]  # each step's first command was seen to act
    assert np.all(js < 5.0), js.max()  # not long after its stamp (the first one too: a sim-time stamp would be 1970)
    # 2.2-2.8 ms in the bench on an idle machine (per block: 20 ms); the median of the 3 steps, so that one host
    # stall (187 ms once in a full-suite run here) does not decide it
    assert res["command_to_effect_s"] < 0.1
    # settled within 2 % (+ twist) over the last second; the longest wait between two joint states says whether a
    # stall of the host broke the loop (the output runs on at the last commanded speed while no feedback comes)
    late = arr[arr[:, 0] > arr[-1, 0] - 1.0]
    gaps = np.diff(arr[:, 0])
    assert np.all(np.abs(late[:, 2] - 0.02) < 0.02 * 0.02 + 2e-5), (
        late[-5:], f"longest joint_states gap {gaps.max() * 1e3:.1f} ms at t = {arr[np.argmax(gaps), 0]:.3f} s")


def test_start_stop_reset_and_tare_services(ros_env, tmp_path):
    """The services, and the analysis node across a reset: the new run's sequence numbers restart, and its figures
    are the new run's alone (they mixed both runs' samples in sequence order: K 0.08 N.m/arcmin)."""
    import json

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import PointCloud2

    from rv_msgs_py.contract import qos_blocks, qos_figures

    # the sim starts on the service call, once its own writers have matched this node's block subscriptions and the
    # analysis node's (the graph lists a subscription before the writer has matched it: on a slow stretch, a cold
    # suite of 2026-12-24, the analysis node then saw only the first run's last block and none of its thermometer
    # readings, and so no restart of that stream)
    sim = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="realtime", autostart=False,
                wait_for_subscribers=2, wait_timeout_s=120.0)
    summary = tmp_path / "analysis.json"
    analysis = start("rv_analysis.node", ros_env, summary_file=str(summary))
    rclpy.init()
    node = rclpy.create_node("rv_test_services")
    status = {}

    def on_diag(msg):
        for st in msg.status:
            if st.name == "rv_sim_node":
                status.update({kv.key: kv.value for kv in st.values}, message=st.message)

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos_figures())
    encoder_samples = []
    node.create_subscription(PointCloud2, "/rv/blocks/encoders", lambda m: encoder_samples.append(m.width),
                             qos_blocks())
    for stream in ("torque", "accel", "temperature"):  # the sim waits for 2 on every block topic
        node.create_subscription(PointCloud2, f"/rv/blocks/{stream}", lambda m: None, qos_blocks())

    call = lambda name: call_trigger(node, f"/rv/{name}")  # noqa: E731

    spin = lambda seconds: spin_until(node, lambda: False, seconds)  # noqa: E731

    try:
        spin_until(node, lambda: bool(status), 60.0, 0.1)  # the node's first diagnostics (startup takes a few s)
        assert status.get("message") == "stopped" and float(status["sim_time_s"]) == 0.0
        assert "once every block topic has 2 matched subscriber(s)" in call("sim/start")
        # the first block says the run began (the wait for the matches is the sim's): it stops some 0.4 s later
        spin_until(node, lambda: bool(encoder_samples), 120.0, 0.01)
        assert encoder_samples, status
        spin(0.4)
        assert "stopped" in call("sim/stop")
        spin(1.5)
        t_stopped = float(status["sim_time_s"])
        assert 0.1 < t_stopped <= 0.8
        spin(1.2)
        assert float(status["sim_time_s"]) == t_stopped  # stopped means stopped
        assert "reset" in call("sim/reset")
        spin(1.2)
        assert float(status["sim_time_s"]) == 0.0
        # every sample of the stopped run went out, its last partial block at the reset (samples 0 .. t * 10 kHz)
        assert sum(encoder_samples) == round(t_stopped * 1e4) + 1, (sum(encoder_samples), t_stopped)
        assert "tare cleared" in call("analysis/tare")
        # the whole program after the reset: 0.8 s
        assert "running" in call("sim/start")
        spin_until(node, lambda: status.get("message") == "done", 60.0, 0.1)
        assert status.get("message") == "done", status
        # a start after the end is refused, naming the way on (an answer of "running" ran nothing)
        assert call_trigger(node, "/rv/sim/start", success=False) == \
            "the run ended at t = 0.8000 s: sim/reset starts it over"
        spin(1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        sim_out = stop(sim)
        analysis_out = stop(analysis)
    assert "2 subscriber(s) on every block topic: starting" in sim_out, sim_out
    got = json.loads(summary.read_text())
    assert all(c["restarts"] == 1 and c["missing"] == 0 for c in got["counts"].values()), got["counts"]
    assert "sequence numbers restart at 0 (a new run)" in analysis_out
    fig = got["figures"]
    assert fig["stiffness"]["mean_nm_per_arcmin"] == pytest.approx(224.9, rel=0.01)  # the statics' 224.9
    assert fig["angle_tare"]["tared"] and fig["streams"]["encoders"]["samples"] == 8001


def test_fast_pacing_sim_time_goes_on_across_a_reset(ros_env, tmp_path):
    """In fast pacing the stamps and /clock are sim time, which the reset took back to 0: ROS time went back, and
    the analysis node on use_sim_time saw the new run at the old run's times. Now they go on from the old run's end;
    the analysis node takes the new run as one (its sequence numbers restart) and gives its figures."""
    import json

    import rclpy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2

    from rv_msgs_py.codec import stamp_to_s
    from rv_msgs_py.contract import BLOCK_STREAMS, qos_blocks, qos_clock

    summary = tmp_path / "analysis.json"
    analysis = start("rv_analysis.node", ros_env, summary_file=str(summary), use_sim_time=True)
    rclpy.init()
    node = rclpy.create_node("rv_test_fast_reset")
    clock: list[float] = []
    stamps: list[tuple[float, int]] = []  # (first sample's stamp, its sequence number) of each encoder block
    node.create_subscription(Clock, "/clock", lambda m: clock.append(stamp_to_s(m.clock)), qos_clock())

    def on_block(m):
        import struct

        stamps.append((stamp_to_s(m.header.stamp), int(struct.unpack_from("<d", bytes(m.data[:8]))[0])))

    node.create_subscription(PointCloud2, "/rv/blocks/encoders", on_block, qos_blocks())
    # the sim starts once the analysis node and this one subscribed to every block topic
    for s in [s for s in BLOCK_STREAMS if s != "encoders"]:  # all: one short, the sim would wait out its timeout
        node.create_subscription(PointCloud2, f"/rv/blocks/{s}", lambda m: None, qos_blocks())
    sim = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="fast", wait_for_subscribers=2,
                wait_timeout_s=120.0)

    try:
        spin_until(node, lambda: len(stamps) >= 80, 120.0)
        assert len(stamps) == 80, stop(sim)[-2000:]
        assert "reset" in call_trigger(node, "/rv/sim/reset")
        spin_until(node, lambda: len(stamps) >= 160, 60.0)
        spin_until(node, lambda: False, 1.5)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        out = stop(sim)
        stop(analysis)
    # each run (the reset's too) started on its 2 subscribers, not on the wait's timeout
    assert out.count("2 subscriber(s) on every block topic: starting") == 2, out[-3000:]
    assert len(stamps) == 160 and stamps[80][1] == 0
    assert stamps[80][0] == pytest.approx(0.801, abs=1e-9)  # the old run's end, 0.8 s, and a control period
    assert all(b[0] > a[0] for a, b in zip(stamps, stamps[1:]))
    assert all(b >= a for a, b in zip(clock, clock[1:])) and clock[-1] == pytest.approx(1.601, abs=1e-9)
    got = json.loads(summary.read_text())
    assert got["counts"]["encoders"]["restarts"] == 1 and got["counts"]["encoders"]["samples"] == 16002
    assert got["figures"]["stiffness"]["mean_nm_per_arcmin"] == pytest.approx(224.9, rel=0.01)
    assert got["figures"]["t_end_s"] == pytest.approx(1.601, abs=1e-6)


def test_commands_act_after_a_stop_and_restart(ros_env):
    """Stamps go on from where a stop left them, but commands are timed on the restarted schedule: a command sent
    after a 2 s pause acts within a few periods (held until the sim's stamps caught up with it, it would wait 2 s).
    On a host too slow to hold the schedule the sim falls behind it again after the restart, and the command waits
    for the sim to reach its arrival: the bound scales with the sim's pace measured before the stop (0.45x realtime
    once here, the command then acting after 690 ms; the wrong timing would take 2 s at full pace)."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from rv_msgs_py.codec import stamp_to_s
    from rv_msgs_py.contract import qos_commands, qos_display

    sim = start("rv_sim_node.node", ros_env, program="", pacing="realtime", display_rate_hz=1000.0)
    rclpy.init()
    node = rclpy.create_node("rv_test_restart")
    pub = node.create_publisher(Float64, "/rv/cmd/input_speed", qos_commands())
    seen: list[tuple[float, float, float]] = []  # (arrival monotonic s, input speed rad/s, stamp s)
    node.create_subscription(JointState, "/rv/joint_states",
                             lambda m: seen.append((time.monotonic(), m.velocity[0], stamp_to_s(m.header.stamp))),
                             qos_display())

    call = lambda name: call_trigger(node, f"/rv/{name}")  # noqa: E731

    try:
        spin_until(node, lambda: len(seen) > 200, 60.0, 0.01)
        assert len(seen) > 200, stop(sim)[-2000:]
        # the sim's pace over its last 100 joint states (sim seconds per wall second; 1 on a host that keeps up)
        pace = (seen[-1][2] - seen[-101][2]) / max(seen[-1][0] - seen[-101][0], 1e-9)
        bound_s = 0.5 / min(1.0, max(pace, 0.05))
        call("sim/stop")
        spin_until(node, lambda: False, 2.0, 0.01)
        call("sim/start")
        spin_until(node, lambda: False, 0.3, 0.01)
        sent = time.monotonic()
        for _ in range(5):
            pub.publish(Float64(data=10.0))
            spin_until(node, lambda: False, 0.01, 0.01)
        spin_until(node, lambda: any(t > sent and abs(w - 10.0) < 0.5 for t, w, _ in seen), 3.0 * bound_s, 0.01)
        acted = [t for t, w, _ in seen if t > sent and abs(w - 10.0) < 0.5]
        assert acted, [w for t, w, _ in seen if t > sent][-10:]
        print(f"\ncommand after a 2 s stop: input speed reached in {(acted[0] - sent) * 1e3:.1f} ms (sim pace "
              f"{pace:.2f}x realtime before the stop, bound {bound_s * 1e3:.0f} ms)")
        assert acted[0] - sent < bound_s
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(sim)
