"""rv_sim_node: the virtual rig on a ROS 2 graph (console script `rv_sim_node`).

A thin shell: declares the parameters, builds the Rig (plain Python), and on a timer advances it one control period
(default 1 ms) at a time. Each period's display samples (joint_states, flange torques, imu) go out at once, so that a
controller closing a loop on them sees them within the period; the full-rate sample blocks go out every block_s.
Commands and services go to the Rig between periods: a command acts from the first period that starts after
its arrival.

Pacing `realtime`: period k is computed when the wall clock reaches t0 + k * control_period_s (an absolute
schedule, so no drift accumulates). The timer calls once per period on its own steady schedule and skips the calls it
missed, so a call that finds several periods due computes them all (up to a block's worth); a period computed later
than one block after its deadline counts as an overrun. Pacing `fast`: as fast as it goes, with /clock published
after each block for use_sim_time consumers.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections import deque

import numpy as np

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2, Temperature
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Trigger
from geometry_msgs.msg import WrenchStamped

from rv_msgs_py import codec
from rv_msgs_py.blocks import SampleBlock
from rv_msgs_py.contract import (BLOCK_STREAMS, DEFAULT_BLOCK_S, DEFAULT_DISPLAY_RATE_HZ,
                                 FLANGE_FRAMES, MAX_DISPLAY_RATE_HZ, TOPICS, block_topic, qos_blocks, qos_clock,
                                 qos_commands, qos_display, qos_figures, topic)
from rv_msgs_py.ros import (NAMESPACE_PARAM_HELP, QosWatch, param_descriptor, topic_namespace,
                            warn_unknown_parameters)
from rv_msgs_py.units import kelvin_to_celsius
from rv_sim_node.dynamics import SimulationDiverged
from rv_sim_node.dynamics.integrator import PreparingHeartbeat, kernel_cache_note, still_preparing_note
from rv_sim_node.params import load_reducer
from rv_sim_node.rig import Rig, load_program
from rv_sim_node.rig.config import SEED_MAX
from rv_sim_node.rig.rig import describe_settling


LAG_SAMPLES = 5000
MIN_SENSOR_RATE_HZ = 100.0  # a sample in every 10 ms block at the least
# the sensor rate parameters: each one's rig-config channels, what its description calls them, the config's default
RATE_PARAMETERS = (("encoder_rate_hz", ("input_encoder", "output_encoder"), "both encoders'", "10000"),
                   ("torque_rate_hz", ("input_torque", "output_torque"), "both torque flanges'", "10000"),
                   ("accel_rate_hz", ("accelerometer",), "the accelerometer's", "25600"))


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("rv_sim_node")
        p, d = self.declare_parameter, param_descriptor
        p("preset", "seed002_rv", d("reducer preset name or YAML file"))
        p("program", "seed002_run", d("test program name or YAML file; empty: obey the command topics"))
        p("fidelity", "torsional", d("torsional | bending_torsional"))
        p("seed", -1, d("sensor noise seed (-1: the rig config's, default 0)", -1, SEED_MAX, integer=True))
        p("rig_config", "", d("rig YAML (drive, load, sensors); the rate and seed parameters, where set, override "
                              "its own"))
        p("namespace", "", d(NAMESPACE_PARAM_HELP))
        p("pacing", "realtime", d("realtime | fast"))
        p("block_s", DEFAULT_BLOCK_S, d("sample block length, s", 0.001, 0.1))
        p("control_period_s", 0.001, d("the rig advances in chunks of this length and takes commands between "
                                       "them (1 kHz: a command takes effect within one period), s", 0.0002, 0.1))
        p("display_rate_hz", DEFAULT_DISPLAY_RATE_HZ, d("per-sample display topics rate, Hz", 1.0,
                                                      MAX_DISPLAY_RATE_HZ))
        for name, _channels, what, default in RATE_PARAMETERS:
            p(name, 0.0, d(f"{what} sample rate, Hz (0: the rig config's, default {default}; else "
                           f"{MIN_SENSOR_RATE_HZ:g}-1e6)", 0.0, 1e6))
        p("duration_s", 0.0, d("stop after this sim time (0: the program's length, or run on)", 0.0, 1e7))
        p("autostart", True, d("start the program at once"))
        p("exit_when_done", False, d("shut down when the program (or duration) ends"))
        p("wait_for_subscribers", 0, d("start each run (the first, and each after sim/reset) only when this node's "
                                       "writer on every block topic has matched this many subscribers (reliable "
                                       "topics lose what is published before a subscriber matches)", 0, 100,
                                       integer=True))
        p("wait_timeout_s", 30.0, d("give up waiting for subscribers after this long from the model being ready "
                                    "(autostart), from sim/start or from sim/reset, s", 0.0, 3600.0))
        warn_unknown_parameters(self)
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        self.ns = topic_namespace(self, g("namespace"))
        self.pacing = g("pacing")
        if self.pacing not in ("realtime", "fast"):
            raise ValueError(f"parameter pacing = {self.pacing!r}: must be realtime or fast")
        if g("fidelity") not in ("torsional", "bending_torsional"):
            raise ValueError(f"parameter fidelity = {g('fidelity')!r}: must be torsional or bending_torsional")
        self.block_s = float(g("block_s"))
        self.chunk_s = min(float(g("control_period_s")), self.block_s)
        self.pending_blocks: dict[str, list] = {}  # stream: its control periods' blocks since the last block
        self.pending_s = 0.0
        self.reducer = load_reducer(g("preset"))
        self.program = load_program(g("program")) if g("program") else None
        self.fidelity = g("fidelity")
        self.seed = int(g("seed"))
        self.rig_config_file = str(g("rig_config"))
        self.duration_s = float(g("duration_s"))
        self.exit_when_done = bool(g("exit_when_done"))
        self.wait_for = int(g("wait_for_subscribers"))  # the configured count (0: no wait)
        self.waiting = self.wait_for > 0  # this run has not yet started on its subscribers (or the timeout)
        self.wait_timeout_s = float(g("wait_timeout_s"))
        self.rates = {name: float(g(name)) for name, *_ in RATE_PARAMETERS}  # 0: the rig config's
        for name, rate in self.rates.items():
            if 0.0 < rate < MIN_SENSOR_RATE_HZ:
                raise ValueError(f"parameter {name} = {rate:g}: must be 0 (the rig config's rate) or "
                                 f"{MIN_SENSOR_RATE_HZ:g}-1e6 Hz")
        self.display_rate_hz = float(g("display_rate_hz"))
        prepare_t0 = time.monotonic()
        self.get_logger().info(f"preparing the model ({self.reducer.name}, {self.fidelity}): {kernel_cache_note()}")
        with PreparingHeartbeat(lambda s: self.get_logger().info(still_preparing_note(s))):
            self._new_rig()
            self.block_msgs = codec.BlockMessages()
            self._warm_up()  # so that the first periods, and the schedule's start, wait for neither
        prepare_s = time.monotonic() - prepare_t0
        # the wait for subscribers counts from here: a cold kernel compile (minutes) must not use up its timeout
        self.wait_started = time.monotonic()
        self.running = bool(g("autostart"))
        qb, qd = qos_blocks(), qos_display()
        # the endpoints without rclpy's per-spin QoS event handlers, their warnings from a 1 Hz look at the graph
        watch = self.qos_watch = QosWatch(self, period_s=None)  # checked with the 1 Hz diagnostics
        self.pub_blocks = {s: watch.publisher(PointCloud2, block_topic(self.ns, s), qb) for s in BLOCK_STREAMS}
        self.pub_js = watch.publisher(JointState, topic(self.ns, TOPICS["joint_states"]), qd)
        self.pub_tin = watch.publisher(WrenchStamped, topic(self.ns, TOPICS["torque_input"]), qd)
        self.pub_tout = watch.publisher(WrenchStamped, topic(self.ns, TOPICS["torque_output"]), qd)
        self.pub_imu = watch.publisher(Imu, topic(self.ns, TOPICS["imu"]), qd)
        self.pub_temperature = watch.publisher(Temperature, topic(self.ns, TOPICS["temperature"]), qd)
        # serialized templates, a sample packing its stamp and values into its topic's (see rv_msgs_py.codec)
        self.display_msgs = codec.DisplayMessages()
        self.pub_diag = watch.publisher(DiagnosticArray, "/diagnostics", qos_figures())
        self.pub_clock = watch.publisher(Clock, "/clock", qos_clock()) if self.pacing == "fast" else None
        qc = qos_commands()
        watch.subscription(Float64, topic(self.ns, TOPICS["cmd_input_speed"]),
                           lambda m: self._cmd("input_speed_rpm", m.data * 60.0 / (2 * math.pi)), qc)
        watch.subscription(Float64, topic(self.ns, TOPICS["cmd_input_position"]),
                           lambda m: self._cmd("input_position_rad", m.data), qc)
        watch.subscription(Float64, topic(self.ns, TOPICS["cmd_load_torque"]),
                           lambda m: self._cmd("load_torque_nm", m.data), qc)
        watch.subscription(Bool, topic(self.ns, TOPICS["cmd_lock_input"]),
                           lambda m: self._cmd("lock_input", bool(m.data)), qc)
        self.create_service(Trigger, topic(self.ns, TOPICS["srv_start"]), self._srv_start)
        self.create_service(Trigger, topic(self.ns, TOPICS["srv_stop"]), self._srv_stop)
        self.create_service(Trigger, topic(self.ns, TOPICS["srv_reset"]), self._srv_reset)
        self.overruns = 0
        self.max_lag_s = 0.0
        self.pending_cmds: list[tuple[float, str, object]] = []  # (arrival ROS time s, command, value)
        self.lag_first: list[float] = []  # schedule lag of the first and the last LAG_SAMPLES control periods:
        self.lag_last: deque[float] = deque(maxlen=LAG_SAMPLES)  # their medians' difference is the drift
        self.cmd_offsets_s: list[float] = []  # schedule (ROS) time of a command's first step - its arrival, s
        # wall time of the last LAG_SAMPLES control periods' work (stepping, sensors, publishing), s: how much of a
        # period the node needs, the margin a realtime schedule has on this host
        self.work_s: deque[float] = deque(maxlen=LAG_SAMPLES)
        self.blocks_published = 0
        self.done = False
        self.failure = ""  # why the program stopped early (a diverged simulation), empty while it has not
        self.wall0: float | None = None
        self.sim0 = 0.0
        self.catch_up_periods = max(1, round(self.block_s / self.chunk_s))
        self.timer = self.create_timer(self.chunk_s if self.pacing == "realtime" else 0.0, self._tick)
        self.create_timer(1.0, self._each_second)
        self.get_logger().info(
            f"rv_sim_node: {self.reducer.name}, program {self.program.name if self.program else '(commands)'}, "
            f"{self.fidelity}, pacing {self.pacing}, step {self.rig.h * 1e6:.1f} us, "
            f"blocks of {self.block_s * 1e3:g} ms "
            f"under {self.ns}; model ready in {prepare_s:.1f} s")

    def _new_rig(self) -> None:
        from rv_sim_node.rig.config import default_rig_config, load_rig_config

        base = load_rig_config(self.rig_config_file, self.reducer) if self.rig_config_file else None
        cfg = default_rig_config(self.reducer, base, seed=self.seed if self.seed >= 0 else None)
        s = cfg.sensors
        s = dataclasses.replace(s, **{ch: dataclasses.replace(getattr(s, ch), rate_hz=self.rates[name])
                                      for name, channels, *_ in RATE_PARAMETERS if self.rates[name]
                                      for ch in channels})
        self.rig = Rig(self.reducer, self.program, config=dataclasses.replace(cfg, sensors=s),
                       fidelity=self.fidelity)
        self.settlings_logged = 0  # the rig's hold_until_settled outcomes logged so far
        self.steps_announced = len(self.rig.step_log)  # the program steps begun that /diagnostics has reported
        # display samples are taken from the input encoder's stream, every display_every-th
        self.display_every = max(1, round(s.input_encoder.rate_hz / self.display_rate_hz))
        self.time_offset_s = 0.0  # stamp time - sim time, s (realtime: ROS time's, 0 until started; fast: the
        # runs' before a reset, see _srv_reset)
        self.schedule_offset_s = 0.0  # ROS time - sim time on the current schedule, s
        self.last_encoder_sample = None  # for the display velocity across control periods
        self.warmup_display: dict = {}  # the first period's display samples, until the schedule gives their stamps

    @property
    def end_s(self) -> float:
        """Where the run ends, s of sim time: at its duration_s, or at its program's end (which a step that ends on
        a condition brings forward when it does), or never."""
        return self.duration_s or (self.rig.program_end_s() if self.program else math.inf)

    # commands and services
    def _cmd(self, name: str, value: float | bool) -> None:
        # held until the first control period that starts after its arrival (on the current schedule), as a real
        # rig's controller samples its setpoints at a period boundary: a command never acts before it arrived
        self.pending_cmds.append((self.get_clock().now().nanoseconds * 1e-9, name, value))

    def _apply_commands(self) -> None:
        """Apply the commands that arrived by the start of the period about to be computed (all of them before the
        schedule starts and in fast pacing); each one's offset (its first step's time on the schedule, ROS time -
        its arrival) is kept."""
        scheduled = self.pacing == "realtime" and self.wall0 is not None
        start_s = self.schedule_offset_s + self.rig.t  # ROS time at which the coming period starts
        keep = []
        for arrival_s, name, value in self.pending_cmds:
            if scheduled and arrival_s > start_s:
                keep.append((arrival_s, name, value))
                continue
            try:
                self.rig.command(**{name: value})
            except ValueError as exc:
                self.get_logger().warn(f"command ignored: {exc}")
                continue
            if scheduled:
                self.cmd_offsets_s.append(start_s + self.rig.h - arrival_s)
        self.pending_cmds = keep

    def _srv_start(self, req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        if self.done:  # nothing would run: say so, and what would
            how = "failed" if self.failure else "ended"
            resp.success, resp.message = False, f"the run {how} at t = {self.rig.t:.4f} s: sim/reset starts it over"
            return resp
        if not self.running:
            # a wait for subscribers counts from the start request (without autostart the node may idle for long)
            self.wait_started = time.monotonic()
        self.running, self.wall0 = True, None
        resp.success, resp.message = True, f"running from t = {self.rig.t:.4f} s"
        if self.waiting:
            resp.message += self._wait_note()
        return resp

    def _wait_note(self) -> str:
        return f" once every block topic has {self.wait_for} matched subscriber(s)"

    def _srv_stop(self, req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        self.running = False
        resp.success, resp.message = True, f"stopped at t = {self.rig.t:.4f} s"
        return resp

    def _srv_reset(self, req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        self._collect([], flush=True)  # the old run's last, partial block goes out first
        # in fast pacing the stamps and /clock are sim time: they go on across a reset, a control period after the
        # old run's end (ROS time never goes back: a node on use_sim_time would stall its timers until it caught up)
        epoch_s = self.time_offset_s + self.rig.t + self.chunk_s if self.pacing == "fast" else 0.0
        self._new_rig()
        self.time_offset_s = epoch_s
        self.done, self.wall0, self.failure = False, None, ""
        # the new run waits for its subscribers as the first did (a recorder that left would miss its start),
        # its timeout counting from here (or from sim/start, if it is stopped)
        self.waiting, self.wait_started = self.wait_for > 0, time.monotonic()
        resp.success, resp.message = True, "program reset to t = 0"
        if self.waiting and self.running:
            resp.message += f": running{self._wait_note()}"
        return resp

    # stepping
    def _tick(self) -> None:
        if not self.running or self.done:
            return
        if self.waiting and not self._subscribers_ready():
            return
        if self.wall0 is None:
            # this call's place on the timer's own schedule (the timer is steady: calls are late, never early)
            to_next_ns = self.timer.time_until_next_call() if self.pacing == "realtime" else None
            late_s = self.chunk_s - to_next_ns * 1e-9 if to_next_ns is not None else 0.0
            call_due = time.monotonic() - min(max(late_s, 0.0), self.chunk_s)  # monotonic s
            # the first period also warms the kernel: the schedule starts once it is out, on a timer call, so that
            # every later call finds its period due (one call per period: 4 per period cost the executor 4 wakes)
            self._apply_commands()
            if not self._advance():
                return
            next_due = call_due + math.ceil((time.monotonic() - call_due) / self.chunk_s) * self.chunk_s
            self.wall0, self.sim0 = next_due - 2.0 * self.chunk_s, self.rig.t - self.chunk_s
            # in realtime pacing the stamps are ROS time on that schedule (as a real rig's driver would stamp): sim
            # time t is the ROS time at which the period ending at t is due. The stamps keep the first start's
            # offset (after a stop they go on from where they stopped); commands are timed on the current schedule
            if self.pacing == "realtime":
                ros_minus_monotonic_s = self.get_clock().now().nanoseconds * 1e-9 - time.monotonic()
                self.schedule_offset_s = ros_minus_monotonic_s + self.wall0 - self.sim0
                if self.time_offset_s == 0.0:
                    self.time_offset_s = self.schedule_offset_s
                if self.warmup_display:
                    self._publish_display(self.warmup_display)
                    self.warmup_display = {}
        # the periods that are due (more than one after a late call, up to a block's worth: the timer skips the calls
        # it missed, so a late sim catches up here); the executor serves commands between calls
        for _ in range(self.catch_up_periods):
            due = self.wall0 + (self.rig.t + self.chunk_s - self.sim0)
            if self.rig.t >= self.end_s - 1e-9 or (self.pacing == "realtime" and time.monotonic() < due):
                break
            if self.pending_cmds:
                self._apply_commands()
            if not self._advance():
                return
            if self.pacing == "realtime":
                lag = time.monotonic() - (self.wall0 + (self.rig.t - self.sim0))
                self.max_lag_s = max(self.max_lag_s, lag)
                if lag > self.block_s:
                    self.overruns += 1
                if len(self.lag_first) < LAG_SAMPLES:
                    self.lag_first.append(lag)
                self.lag_last.append(lag)
            else:
                break  # fast pacing: one period per call, so that commands and services are served between them
        if self.rig.t >= self.end_s - 1e-9 and not self.done:
            self._collect([], flush=True)
            self.done = True
            self.get_logger().info(f"done at t = {self.rig.t:.4f} s ({self.blocks_published} blocks, "
                                   f"{self._schedule_account()}; {self._work_summary()})")
            self._diagnostics()
            if self.exit_when_done:
                # reliable topics: a writer destroyed before its readers acknowledged drops what is in flight
                # (the 60 s test lost a last block in 2 of 8 runs without this wait)
                for pub in self.pub_blocks.values():
                    if not pub.wait_for_all_acked(Duration(seconds=5.0)):
                        self.get_logger().warn(f"{pub.topic_name}: the last blocks were not acknowledged within 5 s")
                # and the final /diagnostics, the run's account of its schedule (`rv-rig run` reports it): a
                # program shorter than the diagnostics period has no other
                if not self.pub_diag.wait_for_all_acked(Duration(seconds=2.0)):
                    self.get_logger().warn("/diagnostics: the final status was not acknowledged within 2 s")
                raise SystemExit(0)

    def _schedule_account(self) -> str:
        """The run's account of its realtime schedule at its end (overruns, drift, lags, the commands' offsets); in
        fast pacing there is no wall-clock schedule to lag behind (commands act at once)."""
        if self.pacing != "realtime":
            return "fast pacing: no schedule to lag behind"
        lag = time.monotonic() - (self.wall0 + (self.rig.t - self.sim0)) if self.wall0 is not None else 0.0
        offs = np.array(self.cmd_offsets_s) * 1e3
        o_min, o_p50, o_p99, o_max = np.percentile(offs, [0, 50, 99, 100]) if len(offs) else (0.0,) * 4
        lag_med = float(np.median(self.lag_last)) if self.lag_last else 0.0
        drift = (lag_med - float(np.median(self.lag_first))) if self.lag_first else 0.0
        return (f"{self.overruns} overruns, drift {drift * 1e3:.3f} ms (median lag {lag_med * 1e3:.3f} ms, last vs "
                f"first {LAG_SAMPLES} periods), final lag {lag * 1e3:.3f} ms, max lag {self.max_lag_s * 1e3:.3f} ms, "
                f"{len(offs)} commands applied {o_min:.3f}-{o_max:.3f} ms after arrival, p50 {o_p50:.3f} ms, p99 "
                f"{o_p99:.3f} ms")

    def _advance(self) -> bool:
        """One control period of the rig, its blocks published. A simulation that diverged ends the program with an
        ERROR diagnostic and a log line naming the cause (exit code 1 when exit_when_done) instead of a traceback."""
        try:
            w0 = time.perf_counter()
            self._collect(self.rig.advance(min(self.chunk_s, self.end_s - self.rig.t)))
            self.work_s.append(time.perf_counter() - w0)
            for entry in self.rig.settle_log[self.settlings_logged:]:
                self.get_logger().info(describe_settling(entry))
            self.settlings_logged = len(self.rig.settle_log)
            if len(self.rig.step_log) != self.steps_announced:
                # a program step began: /diagnostics says which, and when, at once (not up to a second later), so
                # that a listener (`rv-rig run`) names the step of the figures that follow it
                self.steps_announced = len(self.rig.step_log)
                self._diagnostics()
            return True
        except SimulationDiverged as exc:
            self.failure = str(exc)
            self.done = True
            self.get_logger().error(f"simulation stopped: {exc}")
            self._diagnostics()
            if self.exit_when_done:
                raise SystemExit(1) from exc
            return False

    def _subscribers_ready(self) -> bool:
        counts = [pub.get_subscription_count() for pub in self.pub_blocks.values()]
        if min(counts) >= self.wait_for:
            self.get_logger().info(f"{min(counts)} subscriber(s) on every block topic: starting")
            self.waiting = False
            return True
        if time.monotonic() - self.wait_started > self.wait_timeout_s:
            self.get_logger().warn(f"only {counts} subscriber(s) after {self.wait_timeout_s} s: starting anyway")
            self.waiting = False
            return True
        return False

    def _collect(self, blocks: list[SampleBlock], flush: bool = False) -> None:
        """Publish a control period's display samples at once (a controller closing a loop on joint_states sees them
        within the period), and gather its sensor samples into blocks of block_s (one message per stream per
        block)."""
        from rv_msgs_py.blocks import concatenate

        if blocks and self.pacing == "realtime" and self.time_offset_s == 0.0:
            self.warmup_display = {b.stream: b for b in blocks}  # stamped once the schedule starts (_tick)
        elif blocks:
            self._publish_display({b.stream: b for b in blocks})
        for b in blocks:
            self.pending_blocks.setdefault(b.stream, []).append(b)
            if b.stream == "encoders":
                self.pending_s += b.n * b.period_s  # the block's length so far, on the encoders' clock
        if self.pending_blocks and (flush or self.pending_s >= self.block_s - 1e-9):
            out = [concatenate(v) for v in self.pending_blocks.values() if v]
            self.pending_blocks, self.pending_s = {}, 0.0
            self._publish_blocks(out)

    def _warm_up(self) -> None:
        """Serialize the first two blocks of each stream of a throwaway copy of the rig (Rig.throwaway_blocks, the
        rig's own state untouched): the kernel code its stepping runs is compiled or loaded from the cache, and
        BlockMessages builds a template per stream and block length (a few ms each; the first block has one sample
        more than the rest)."""
        for blocks in self.rig.throwaway_blocks(2 * self.block_s, self.block_s):
            for b in blocks:
                self.block_msgs.block(b)

    def _publish_blocks(self, blocks: list[SampleBlock]) -> None:
        for b in blocks:
            b = dataclasses.replace(b, t0_s=b.t0_s + self.time_offset_s) if self.time_offset_s else b
            self.pub_blocks[b.stream].publish(self.block_msgs.block(b))
            self.blocks_published += 1
        if self.pub_clock is not None:
            c = Clock()
            codec.set_stamp(c.clock, self.rig.t + self.time_offset_s)
            self.pub_clock.publish(c)

    def _publish_display(self, by: dict) -> None:
        """joint_states, the flange torques and the housing accelerometer (imu) at the display rate; the case
        temperature at its own (each thermometer sample)."""
        enc, tq, acc, tc = by.get("encoders"), by.get("torque"), by.get("accel"), by.get("temperature")
        if tc is not None:
            for k in range(tc.n):
                self.pub_temperature.publish(self.display_msgs.temperature(
                    self.time_offset_s + tc.t0_s + k * tc.period_s, tc.data[k, 0]))
        if enc is None or tq is None or not enc.n:
            return
        t_off = self.time_offset_s
        for k in range((-enc.seq0) % self.display_every, enc.n, self.display_every):
            t = enc.t0_s + k * enc.period_s
            if k:
                vel = (enc.data[k] - enc.data[k - 1]) / enc.period_s
            elif self.last_encoder_sample is not None:
                vel = (enc.data[0] - self.last_encoder_sample) / enc.period_s
            else:
                vel = [math.nan, math.nan]
            ki = min(k, tq.n - 1)
            self.pub_js.publish(self.display_msgs.joint_state(t_off + t, enc.data[k], vel, tq.data[ki]))
            self.pub_tin.publish(self.display_msgs.wrench(t_off + t, tq.data[ki, 0], FLANGE_FRAMES["input"]))
            self.pub_tout.publish(self.display_msgs.wrench(t_off + t, tq.data[ki, 1], FLANGE_FRAMES["output"]))
            if acc is not None and acc.n:
                ka = min(max(round((t - acc.t0_s) / acc.period_s), 0), acc.n - 1)  # the sample nearest t
                self.pub_imu.publish(self.display_msgs.imu(t_off + acc.t0_s + ka * acc.period_s, acc.data[ka]))
        self.last_encoder_sample = enc.data[-1]

    def _work_figures_s(self) -> tuple[float, float, float]:
        """p50, p99 and max of the last control periods' work (wall s: stepping, sensors, publishing)."""
        if not self.work_s:
            return 0.0, 0.0, 0.0
        p50, p99, top = np.percentile(np.fromiter(self.work_s, float), [50, 99, 100])
        return float(p50), float(p99), float(top)

    def _work_summary(self) -> str:
        p50, p99, top = self._work_figures_s()
        return (f"a period's work p50 {p50 * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms, max {top * 1e3:.3f} ms "
                f"({p50 / self.chunk_s * 100:.0f} % / {p99 / self.chunk_s * 100:.0f} % of the "
                f"{self.chunk_s * 1e3:g} ms period, last {len(self.work_s)} periods)")

    def _each_second(self) -> None:
        """The node's one slow timer: the look at its peers' QoS, and the diagnostics."""
        self.qos_watch.check()
        self._diagnostics()

    def _settling_values(self) -> list[tuple[str, str]]:
        """While a hold_until_settled step runs, how its judgement stands (the rig's settling_status): the slope of
        the case thermometer's readings over its window (K/h; nan before one window), their number, its limit."""
        status = self.rig.settling_status()
        if status is None:
            return []
        return [("settling_rate_k_per_h", f"{status['rate_k_per_h']:.6g}"),
                ("settling_readings", str(status["readings"])),
                ("settling_limit_k_per_h", f"{status['limit_k_per_h']:.6g}"),
                ("settling_window_s", f"{status['window_s']:g}")]

    def _thermal_values(self) -> list[tuple[str, str]]:
        """Where the heat balance has a lubricant's node (rig.thermal): the model's lubricant temperature, C (no
        sensor reads it; the case thermometer's stream is the case's)."""
        thermal = self.rig.thermal
        if thermal is None or not thermal.two_nodes:
            return []
        return [("lubricant_temperature_c", f"{kelvin_to_celsius(self.rig.lubricant_temperature_k):.4f}")]

    def _diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        st = DiagnosticStatus(name="rv_sim_node", hardware_id=self.reducer.name)
        st.level = DiagnosticStatus.WARN if self.overruns else DiagnosticStatus.OK
        st.message = "done" if self.done else ("stopped" if not self.running else
                                               "waiting for subscribers" if self.waiting else "running")
        if self.failure:
            st.level, st.message = DiagnosticStatus.ERROR, f"failed: {self.failure}"
        seg_start_s, seg = self.rig.step_log[-1] if self.rig.step_log else (0.0, "")
        for k, v in (("sim_time_s", f"{self.rig.t:.6f}"), ("overruns", str(self.overruns)),
                     ("max_lag_s", f"{self.max_lag_s:.6f}"), ("blocks_published", str(self.blocks_published)),
                     ("pacing", self.pacing), ("program_step", seg),
                     # the step's index in the program and its start, s of sim time (`rv-rig run` names each row's
                     # step from them: a step that ends on a condition moves the later ones)
                     ("program_step_index", str(len(self.rig.step_log) - 1)),
                     ("program_step_start_s", f"{seg_start_s:.6f}"),
                     ("unconverged_steps", str(self.rig.stepper.stats["unconverged_steps"])),
                     ("commands_applied", str(len(self.cmd_offsets_s))),
                     ("command_offset_max_s", f"{max(self.cmd_offsets_s, default=0.0):.6f}"),
                     *zip(("period_work_p50_s", "period_work_p99_s", "period_work_max_s"),
                          (f"{x:.6f}" for x in self._work_figures_s())),
                     *self._settling_values(), *self._thermal_values()):
            st.values.append(KeyValue(key=k, value=v))
        arr.status.append(st)
        self.pub_diag.publish(arr)


def main(argv: list[str] | None = None) -> int:
    from rv_msgs_py.ros import run_node

    return run_node(SimNode, "rv_sim_node", None, argv, stop_while_building=True)


if __name__ == "__main__":
    sys.exit(main())
