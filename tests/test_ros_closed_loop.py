"""Hardware in the loop: an external position controller closes a loop through the sim over DDS."""

import math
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
    latency = state["effect_wall"] - state["first_cmd_wall"]
    print(f"\ncommand-to-effect latency (command published -> input speed seen in joint_states): "
          f"{latency * 1e3:.1f} ms")
    assert latency < 0.1
