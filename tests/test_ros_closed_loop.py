"""Hardware in the loop: an external position controller closes a loop through the sim over DDS."""

import math
import re
import time

import numpy as np
import pytest

from rosproc import start, stop

pytest.importorskip("rclpy")


def test_external_controller_holds_output_setpoint_and_latency(ros_env):
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from rv_msgs_py.contract import qos_commands, qos_display

    # default 1 ms control period (10 ms blocks): a command takes effect within one 1 kHz control period
    sim = start("rv_sim_node.node", ros_env, program="", pacing="realtime", duration_s=8.0, exit_when_done=True,
                display_rate_hz=1000.0, wait_for_subscribers=0)
    rclpy.init()
    node = rclpy.create_node("rv_test_position_controller")
    pub = node.create_publisher(Float64, "/rv/cmd/input_speed", qos_commands())
    ratio, kp = 81.0, 20.0  # output position loop: input speed = kp * i * error (1/s)
    log = []
    state = {"t0": None, "step_at": None, "first_cmd_wall": None, "effect_wall": None}

    def on_js(msg: JointState):
        now = time.monotonic()
        if state["t0"] is None:
            state["t0"] = now
        t = now - state["t0"]
        setpoint = 0.0 if t < 1.0 else 0.02  # rad at the output
        err = setpoint - msg.position[1]
        w = float(np.clip(kp * ratio * err, -60.0, 60.0))
        if setpoint and state["first_cmd_wall"] is None and abs(w) > 1.0:
            state["first_cmd_wall"] = now
        if state["first_cmd_wall"] and state["effect_wall"] is None and math.isfinite(msg.velocity[0]) \
                and abs(msg.velocity[0]) > 0.5:
            state["effect_wall"] = now
        pub.publish(Float64(data=w))
        log.append((t, setpoint, msg.position[1]))

    node.create_subscription(JointState, "/rv/joint_states", on_js, qos_display())
    t_end = time.monotonic() + 30
    while sim.poll() is None and time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.01)
    node.destroy_node()
    rclpy.try_shutdown()
    out = stop(sim)
    assert log, out
    arr = np.array(log)
    late = arr[arr[:, 0] > arr[-1, 0] - 1.0]
    assert np.all(np.abs(late[:, 2] - 0.02) < 0.02 * 0.02 + 2e-5), late[-5:]  # settled within 2 % (+ twist)
    m = re.search(r"(\d+) commands applied within ([\d.]+) ms of arrival", out)
    assert m and int(m.group(1)) > 1000, out[-2000:]
    p50_ms = float(re.search(r"p50 ([\d.]+) ms", out).group(1))
    p99_ms = float(re.search(r"p99 ([\d.]+) ms\)", out).group(1))
    print(f"\n{m.group(1)} commands applied by the sim within {float(m.group(2)):.3f} ms of arrival (p50 "
          f"{p50_ms:.3f} ms, p99 {p99_ms:.3f} ms, stamp time base)")
    # a command waits for the next 1 kHz control period (p50 0.67-0.73 ms on an idle machine); a neighbour's load on
    # this 2-core VM once pushed the median to 1.33 ms. Two periods still tell per-period application from per-block
    # (10 ms blocks: a median of ~5 ms); the tail is the schedule lag of a loaded machine
    assert p50_ms <= 2.0
    latency = state["effect_wall"] - state["first_cmd_wall"]
    print(f"\ncommand-to-effect latency (command published -> input speed seen in joint_states): "
          f"{latency * 1e3:.1f} ms")
    assert latency < 0.1


def test_start_stop_reset_and_tare_services(ros_env):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from std_srvs.srv import Trigger

    from rv_msgs_py.contract import qos_figures

    sim = start("rv_sim_node.node", ros_env, program="seed002_run", pacing="realtime", autostart=False)
    analysis = start("rv_analysis.node", ros_env)
    rclpy.init()
    node = rclpy.create_node("rv_test_services")
    status = {}

    def on_diag(msg):
        for st in msg.status:
            if st.name == "rv_sim_node":
                status.update({kv.key: kv.value for kv in st.values}, message=st.message)

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos_figures())

    def call(name):
        cli = node.create_client(Trigger, f"/rv/{name}")
        assert cli.wait_for_service(timeout_sec=30.0)
        fut = cli.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
        assert fut.result() is not None and fut.result().success
        return fut.result().message

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)

    try:
        end = time.monotonic() + 60.0
        while not status and time.monotonic() < end:  # the node's first diagnostics (startup takes a few s)
            rclpy.spin_once(node, timeout_sec=0.1)
        assert status.get("message") == "stopped" and float(status["sim_time_s"]) == 0.0
        assert "running" in call("sim/start")
        spin(0.5)
        assert "stopped" in call("sim/stop")
        spin(1.5)
        t_stopped = float(status["sim_time_s"])
        assert 0.1 < t_stopped <= 0.8
        spin(1.2)
        assert float(status["sim_time_s"]) == t_stopped  # stopped means stopped
        assert "reset" in call("sim/reset")
        spin(1.2)
        assert float(status["sim_time_s"]) == 0.0
        assert "tare cleared" in call("analysis/tare")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(sim)
        stop(analysis)
