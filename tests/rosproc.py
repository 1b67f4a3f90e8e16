"""Helpers for the integration tests: nodes in separate processes over real DDS, localhost only."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

from rv_rig.run import _params


def start(module: str, env: dict, **params) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, *_params(**params)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def stop(proc: subprocess.Popen, timeout: float = 20.0) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


def wait(proc: subprocess.Popen, timeout: float) -> str:
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"process did not end in {timeout} s:\n{out}")
    return out or ""


def spin_until(node, pred, seconds: float, period_s: float = 0.05) -> bool:
    """Spin `node` until pred() holds or `seconds` have passed; whether it holds."""
    import rclpy

    end = time.monotonic() + seconds
    while time.monotonic() < end and not pred():
        rclpy.spin_once(node, timeout_sec=period_s)
    return bool(pred())


def spin_while_running(node, proc: subprocess.Popen, timeout: float = 300.0, after_s: float = 0.0) -> str:
    """Spin `node` (its callbacks run) while proc runs, at most timeout s, and after_s more for what is still in
    flight; then proc's output (rclpy shut down by the caller)."""
    spin_until(node, lambda: proc.poll() is not None, timeout)
    spin_until(node, lambda: False, after_s)
    return wait(proc, 30)


def sim_status_messages(node) -> list[str]:
    """A list that fills, as `node` spins, with the sim node's /diagnostics status messages (`stopped`, `waiting for
    subscribers`, `running`, `done`, ...), in arrival order."""
    from diagnostic_msgs.msg import DiagnosticArray

    from rv_msgs_py.contract import qos_figures

    messages: list[str] = []
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: messages.extend(st.message for st in m.status if st.name == "rv_sim_node"),
                             qos_figures())
    return messages


def call_trigger(node, service: str, success: bool = True) -> str:
    """Call a std_srvs/Trigger service from node (waits up to 30 s for it, 10 s for the answer); asserts the answer's
    success is `success` and returns its message."""
    import rclpy
    from std_srvs.srv import Trigger

    cli = node.create_client(Trigger, service)
    assert cli.wait_for_service(timeout_sec=30.0), f"no service {service}"
    fut = cli.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
    assert fut.result() is not None and fut.result().success == success, (service, fut.result())
    node.destroy_client(cli)
    return fut.result().message


def run_rig(env: dict, tmp: Path, program: str, pacing: str = "realtime", record: bool = True, extra_sim=None,
            timeout: float = 180.0, analysis_params=None) -> dict:
    """Recorder + analysis + sim (waits for both, exits when done). Returns the analysis summary and outputs."""
    summary = tmp / f"analysis_{pacing}.json"
    procs = {}
    if record:
        procs["recorder"] = start("rv_rig.recorder", env, output=str(tmp / f"bag_{pacing}"))
    procs["analysis"] = start("rv_analysis.node", env, summary_file=str(summary), use_sim_time=(pacing == "fast"),
                              **(analysis_params or {}))
    sim = start("rv_sim_node.node", env, program=program, pacing=pacing, exit_when_done=True,
                wait_for_subscribers=len(procs), **(extra_sim or {}))
    try:
        sim_out = wait(sim, timeout)
        time.sleep(1.0)
    finally:  # never leave nodes running behind a failed test
        outs = {k: stop(p) for k, p in procs.items()}
    outs["sim"] = sim_out
    assert sim.returncode == 0, sim_out
    data = json.loads(summary.read_text())
    data["outputs"] = outs
    data["bag"] = tmp / f"bag_{pacing}"
    return data


def run_position_loop(env: dict, duration_s: float = 8.0, steps_at_s: tuple[float, ...] = (1.0, 2.0, 3.0),
                      setpoint_rad: float = 0.02, **sim_params) -> dict:
    """Hardware in the loop: an external output-position controller (input speed = kp * i * error, clipped to
    +-60 rad/s) closes a loop through a sim node in realtime pacing over DDS, one command per joint_states message
    (1 kHz display rate). The output setpoint steps between 0 and setpoint_rad at each of steps_at_s after the first
    message (0 -> setpoint_rad at the first, back at the second, ...; an odd count ends at setpoint_rad).

    Returns the controller's log (wall time since the first message s, setpoint rad, output angle rad), the latency of
    each joint_states message (arrival ROS time - its stamp, s), the command-to-effect latency of each step (its first
    command -> the input speed seen in joint_states, s; `command_to_effect_all_s`) and their median
    (`command_to_effect_s`: one host stall on one step does not decide it), and the sim's output and its command
    figures (count; min, max, p50 and p99 of the offset from a command's arrival to its first step's time on the
    schedule, s), the median lag of its last periods behind their schedule (s; `median_lag_s`), and the wall time of
    a period's work (p50, p99, max, s; `period_work_s`)."""
    import math
    import re

    import numpy as np
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from rv_msgs_py.codec import stamp_to_s
    from rv_msgs_py.contract import qos_commands, qos_display

    sim = start("rv_sim_node.node", env, program="", pacing="realtime", duration_s=duration_s, exit_when_done=True,
                display_rate_hz=1000.0, wait_for_subscribers=0, **sim_params)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("rv_test_position_controller", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    pub = node.create_publisher(Float64, "/rv/cmd/input_speed", qos_commands())
    ratio, kp = 81.0, 20.0
    log, js_latency = [], []
    state = {"t0": None, "step": -1, "first_cmd_wall": None}
    effects: list[float] = []  # s, one per step whose effect was seen

    def on_js(msg: JointState) -> None:
        now = time.monotonic()
        js_latency.append(node.get_clock().now().nanoseconds * 1e-9 - stamp_to_s(msg.header.stamp))
        if state["t0"] is None:
            state["t0"] = now
        t = now - state["t0"]
        passed = sum(t >= s_ for s_ in steps_at_s)
        setpoint = setpoint_rad if passed % 2 else 0.0
        w = float(np.clip(kp * ratio * (setpoint - msg.position[1]), -60.0, 60.0))
        if passed and state["step"] < passed and abs(w) > 1.0:  # this step's first command
            state["step"], state["first_cmd_wall"] = passed, now
        if state["first_cmd_wall"] is not None and math.isfinite(msg.velocity[0]) \
                and abs(msg.velocity[0]) > 0.5 and np.sign(msg.velocity[0]) == np.sign(w):
            effects.append(now - state["first_cmd_wall"])
            state["first_cmd_wall"] = None
        pub.publish(Float64(data=w))
        log.append((t, setpoint, msg.position[1]))

    node.create_subscription(JointState, "/rv/joint_states", on_js, qos_display())
    t_end = time.monotonic() + duration_s + 30.0
    try:
        while sim.poll() is None and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        out = stop(sim)
    m = re.search(r"(\d+) commands applied ([\d.]+)-([\d.]+) ms after arrival, p50 ([\d.]+) ms, p99 ([\d.]+) ms",
                  out)
    lag = re.search(r"median lag ([\d.]+) ms", out)
    work = re.search(r"a period's work p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms", out)
    return {"log": np.array(log).reshape(-1, 3), "js_latency_s": np.array(js_latency),
            "command_to_effect_s": float(np.median(effects)) if effects else None, "command_to_effect_all_s": effects,
            "sim_output": out, "sim_returncode": sim.returncode,
            "median_lag_s": float(lag.group(1)) * 1e-3 if lag else None,
            "commands_applied": int(m.group(1)) if m else None,
            "period_work_s": {k: float(work.group(i)) * 1e-3 for k, i in (("p50", 1), ("p99", 2), ("max", 3))}
            if work else None,
            "command_offset_s": {k: float(m.group(i)) * 1e-3
                                 for k, i in (("min", 2), ("max", 3), ("p50", 4), ("p99", 5))} if m else None}
