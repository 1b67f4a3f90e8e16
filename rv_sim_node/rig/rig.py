"""The rig: a reducer model between a servo drive and a load machine, run by a program or by commands, streaming
its sensors as sample blocks.

Streams (all SI):
- ``encoders`` at the encoder rate: input_angle_rad (input shaft), output_angle_rad (output flange), multi-turn.
- ``torque`` at the torque-flange rate: input_torque_nm, output_torque_nm (positive when the load brakes).
- ``accel`` at the accelerometer rate: housing_accel_x/y/z_m_s2 (radial, tangential, axial at the mounting point).
- ``temperature`` at the thermometer rate: case_temperature_k, held or, where the reducer gives the housing's heat
  capacity and resistance, from the heat balance (rig.thermal) of the friction's heat, which warms the oil and thins
  it (the bearings' lubricant moment follows, params.Friction).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from rv_msgs_py.blocks import SampleBlock, concatenate
from rv_msgs_py.units import kelvin_to_celsius, rad_s_to_rpm
from rv_sim_node.dynamics.assembly import Fidelity, build_model
from rv_sim_node.dynamics.integrator import NO_CONTROL, Stepper, plan_step
from rv_sim_node.dynamics.modal import modal_analysis
from rv_sim_node.dynamics.outputs import FrictionHeat
from rv_sim_node.params.errors import ParameterError
from rv_sim_node.params.schema import range_problems
from rv_sim_node.params.reducer import Reducer, walther_viscosity_m2_s
from rv_sim_node.rig.config import RigConfig, default_rig_config, sensor_rate_problems
from rv_sim_node.rig.program import Program, Segment, segments, top_input_speed_rad_s
from rv_sim_node.rig.settling import TrailingSlope, settling_window_problems
from rv_sim_node.rig.sensors import Accelerometer, Clock, Encoder, Thermometer, TorqueSensor, true_signals
from rv_sim_node.rig.thermal import CaseThermal

ENCODER_CHANNELS = ("input_angle_rad", "output_angle_rad")
TORQUE_CHANNELS = ("input_torque_nm", "output_torque_nm")
ACCEL_CHANNELS = ("housing_accel_x_m_s2", "housing_accel_y_m_s2", "housing_accel_z_m_s2")
TEMPERATURE_CHANNELS = ("case_temperature_k",)
# the heat balance's update period, s: it takes the mean of the friction's heat at every HEAT_STRIDE-th step of the
# run since its last update (two force evaluations each), where the case's time constant is minutes (a test's 5 J/K
# case: seconds). 29 steps, a prime, are 0.46 of a mesh period of seed002_rv at 1215 rpm (62.5 steps of 50 us), so
# the samples walk over the mesh cycle: 69 of them in an update, over 32 mesh periods. (Every 7th step and every
# 10 ms cost 16 % of rv40e_class's rig time in 1 ms control periods: `rv-rig bench rig`.)
THERMAL_PERIOD_S = 0.1
HEAT_STRIDE = 29
# the bearings' lubricant moment is retaken at the case temperature when that has moved by this much since the last
# time (the viscosity of a VG 100 oil changes by ~0.07 % per 0.01 K at 40 C)
VISCOSITY_UPDATE_K = 0.01
# Rig.blocks' arguments: their ranges (spec metadata, for range_problems)
RUN_RULES: dict[str, dict] = {"block_s": {"lo": 0.0, "lo_open": True, "note": " s"},
                              "duration_s": {"lo": 0.0, "lo_open": True, "note": " s (or none: to the program's end)"}}


@dataclass
class Commands:
    """What the rig's controllers are asked to do now (program or external commands)."""

    drive: str = "speed"  # speed | position | locked
    speed_rad_s: float = 0.0
    position_rad: float | None = None
    load: str = "torque"  # torque | brake | free
    load_nm: float = 0.0
    brake_nm: float = 0.0


@dataclass
class RigRun:
    """A whole run collected into one block per stream, with the program's step log."""

    streams: dict[str, SampleBlock]
    step_log: list[tuple[float, str]]
    stats: dict = field(default_factory=dict)


def describe_settling(entry: dict) -> str:
    """One line for a hold_until_settled step's outcome (an entry of Rig.settle_log)."""
    how = "settled" if entry["settled"] else "did not settle"
    rate = "-" if not math.isfinite(entry["rate_k_per_h"]) else f"{entry['rate_k_per_h']:.4g}"
    return (f"{entry['step']} {how} after {entry['after_s']:.1f} s at t = {entry['t_s']:.1f} s: case "
            f"{kelvin_to_celsius(entry['case_temperature_k']):.3f} C, its thermometer's readings changing {rate} K/h "
            f"over the last {entry['window_s']:g} s ({entry['readings']} readings, least squares)")


class Rig:
    """Run `reducer` on the rig. With a program the sequencer drives the setpoints; without one (or after it ends)
    the rig obeys command() calls, which take effect at the next step (hardware-in-the-loop)."""

    def __init__(self, reducer: Reducer, program: Program | None = None, config: RigConfig | None = None,
                 fidelity: Fidelity | str = Fidelity.TORSIONAL, resolve_hz: float | None = None,
                 seed: int | None = None):
        self.reducer = reducer
        self.model = build_model(reducer, fidelity)
        self.config = default_rig_config(reducer, config, seed)
        problems = sensor_rate_problems(self.config.sensors)  # a config built in code has not met its file's rules
        if problems:
            raise ParameterError("rig config", problems)
        m = self.model
        # one segment per program step
        self.segments: list[Segment] = segments(program, reducer.rated.torque_nm, m.ratio) if program else []
        problems = settling_window_problems(
            [(f"steps[{i}] ({seg.step.kind}).window_s", seg.settle_window_s) for i, seg in enumerate(self.segments)
             if seg.settle_rate_k_per_s is not None], self.config.sensors.case_thermometer.rate_hz)
        if problems:  # the program and the rig config are each valid alone; a settling step needs both
            assert program is not None  # only a program has settling steps
            raise ParameterError(f"program {program.name} on this rig's case thermometer", problems)
        f_max = max(modal_analysis(m).frequencies_hz())
        enc_rate = self.config.sensors.input_encoder.rate_hz
        # the step resolves the meshes' stiffness harmonics up to the program's top speed, or the rated input speed
        # if that is higher (the rig obeys commands after its program, and without one)
        rated_rad_s = reducer.rated.output_speed_rad_s * m.ratio
        top_rpm = rad_s_to_rpm(max(top_input_speed_rad_s(self.segments), rated_rad_s))
        self.plan = plan_step(m, 1.0 / enc_rate, resolve_hz, f_max_hz=f_max, input_rpm=top_rpm)
        self.h = self.plan.h_s
        self.stepper = Stepper(m, self.h, m.q_nominal, np.zeros(m.n), held=[])
        # controller gains from the rigid-body inertia seen by the drive
        j_eq = float(np.sum(m.mass * m.rigid_velocity ** 2))
        d = self.config.drive
        wb = 2.0 * math.pi * d.speed_bandwidth_hz
        self.ctrl = NO_CONTROL.copy()
        self.ctrl[:7] = (1.0, m.drive, j_eq * wb, j_eq * wb * wb / 4.0, 2.0 * math.pi * d.position_bandwidth_hz,
                         d.torque_limit_nm, 0.0)
        self.ctrl[7:11] = (0.0, m.load, 0.0, self.config.load.brake_smoothing_rad_s)
        self.cmd = Commands()
        self.program = program
        self.seg_index = 0
        self.seg_t0 = 0.0
        self.seg_end_s = 0.0  # the current step's end (a step that ends on a condition: its latest, until it does)
        self._program_end_s = 0.0  # where the program ended (once done)
        # hold_until_settled: the slope of the thermometer's readings since the step began, the last one judged
        # (K/s, with its number of readings), and each such step's outcome
        self._settling: TrailingSlope | None = None
        self._settle_rate: tuple[float, int] = (math.nan, 0)
        self.settle_log: list[dict] = []
        self.seg_angle0 = 0.0
        self.lock_angle = 0.0
        self.step_log: list[tuple[float, str]] = []
        # (spawn's first children are the same whatever their number: a fourth stream left the others' noise as it was)
        rng = np.random.SeedSequence(self.config.seed).spawn(4)
        s = self.config.sensors
        self.enc_in, self.enc_out = Encoder(s.input_encoder), Encoder(s.output_encoder)
        self.tq_in = TorqueSensor(s.input_torque, np.random.default_rng(rng[0]))
        self.tq_out = TorqueSensor(s.output_torque, np.random.default_rng(rng[1]))
        self.acc = Accelerometer(s.accelerometer, np.random.default_rng(rng[2]))
        self.thermo = Thermometer(s.case_thermometer, np.random.default_rng(rng[3]))
        self.clk_enc, self.clk_tq, self.clk_acc = Clock(enc_rate), Clock(s.input_torque.rate_hz), \
            Clock(s.accelerometer.rate_hz)
        self.clk_temp = Clock(s.case_thermometer.rate_hz)
        # the case: at the reducer's case temperature where it gives one (the run's start), else the room's; held, or
        # warmed by the friction's heat (the heat balance, where the housing gives its capacity and resistance)
        hs = reducer.housing
        given_k = reducer.friction.case_temperature_k
        self.case_temperature_k = given_k if given_k is not None else self.config.ambient_temperature_k
        self.thermal = CaseThermal(hs.thermal_capacity_j_per_k, hs.thermal_resistance_k_w,
                                   self.config.ambient_temperature_k, hs.lubricant_thermal_capacity_j_per_k,
                                   hs.lubricant_to_case_resistance_k_w) if hs.heat_balance else None
        # the lubricant's node (rig.thermal): at the case's temperature at the start, and always with one node
        self.lubricant_temperature_k = self.case_temperature_k
        self._friction_heat = FrictionHeat(m) if self.thermal is not None else None
        # whether the bearings' lubricant moment follows the warming case (a property of the model, taken once)
        self._viscosity_follows = self.thermal is not None and m.viscosity_follows_temperature
        self.heat_w = 0.0  # the friction's heat in the last steps (W; the heat balance's)
        self._viscosity_k = self.lubricant_temperature_k  # where the bearings' lubricant moment was last taken
        self._last_temperature_k = self.case_temperature_k  # at the last sensed time (self._last[0])
        self._temperature_knots: list[tuple[float, float]] = []  # (t, T) of the updates since the last block
        self._thermal_t = 0.0  # the heat balance's last update, s
        self._heat_rows: list[tuple[np.ndarray, np.ndarray]] = []  # the states (q, v) sampled since then
        self._last = (0.0, self.stepper.q.copy(), self.stepper.v.copy(), self.stepper.a.copy())
        self._enc_dofs = np.array([m.sun, m.carrier], dtype=np.int64)
        couplings = [m.springs[m.spring_index(name)] for name in ("input_coupling", "output_coupling")]
        self._spr_dofs = np.array([[sp.i, sp.j] for sp in couplings], dtype=np.int64)
        self._spr_coef = np.array([[sp.a, sp.b, sp.k, sp.c] for sp in couplings])
        # generalized accelerations -> the accelerometer point's x (radial) and y (tangential) acceleration:
        # housing.x, housing.y (bending-torsional only) and r * housing.theta''
        acc_terms = [(m.dof("housing.theta"), (0.0, reducer.housing.accelerometer_radius_m))]
        for name, coef in (("housing.x", (1.0, 0.0)), ("housing.y", (0.0, 1.0))):
            if name in m.dof_names:
                acc_terms.append((m.dof(name), coef))
        self._acc_dofs = np.array([d for d, _ in acc_terms], dtype=np.int64)
        self._acc_coef = np.array([c for _, c in acc_terms], dtype=float)
        self._begin_segment()

    # ----- commands (hardware in the loop) -----
    def command(self, *, input_speed_rpm: float | None = None, input_position_rad: float | None = None,
                load_torque_nm: float | None = None, lock_input: bool | None = None,
                brake_torque_nm: float | None = None) -> None:
        """Set a setpoint; it takes effect at the next step. Values must be finite (ValueError otherwise)."""
        for name, val in (("input_speed_rpm", input_speed_rpm), ("input_position_rad", input_position_rad),
                          ("load_torque_nm", load_torque_nm), ("brake_torque_nm", brake_torque_nm)):
            if val is not None and not math.isfinite(val):
                raise ValueError(f"command {name} = {val!r}: must be a finite number")
        c = self.cmd
        if lock_input is True:
            c.drive = "locked"
            self.lock_angle = float(self.stepper.q[self.model.drive])
        elif lock_input is False and c.drive == "locked":
            c.drive, c.speed_rad_s = "speed", 0.0
        if input_speed_rpm is not None:
            c.drive, c.speed_rad_s = "speed", input_speed_rpm * 2.0 * math.pi / 60.0
        if input_position_rad is not None:
            c.drive, c.position_rad = "position", float(input_position_rad)
        if load_torque_nm is not None:
            c.load, c.load_nm = "torque", float(load_torque_nm)
        if brake_torque_nm is not None:
            c.load, c.brake_nm = "brake", float(brake_torque_nm)

    @property
    def t(self) -> float:
        return self.stepper.t

    @property
    def program_done(self) -> bool:
        return self.seg_index >= len(self.segments)

    def warm_up(self, duration_s: float = 1e-3) -> float:
        """Compile, or load from the cache, the kernel code this rig's stepping runs, by advancing a throwaway copy
        for duration_s; this rig's state, noise streams and program position stay as they were. Returns the wall
        time it took, s (about two minutes on a cold cache, milliseconds on a warm one)."""
        t0 = time.perf_counter()
        for _ in self.throwaway_blocks(duration_s, duration_s):
            pass
        return time.perf_counter() - t0

    def throwaway_blocks(self, duration_s: float, block_s: float) -> Iterator[list[SampleBlock]]:
        """Each block_s interval's sensor blocks of a throwaway copy of this rig advanced for duration_s; this rig's
        state, noise streams and program position stay as they were (warm_up; the sim node's templates)."""
        rig = copy.deepcopy(self)
        for _ in range(max(1, round(duration_s / block_s))):
            yield rig.advance(block_s)

    def program_duration_s(self) -> float:
        """The program's planned duration, s: the sum of its steps' (a step that ends on a condition counts its
        longest)."""
        return sum(s.duration_s for s in self.segments)

    def program_end_s(self) -> float:
        """Where the program ends, s of sim time: where it ended, or where it will at the latest (a step that ends
        on a condition may bring that forward)."""
        if self.program_done:
            return self._program_end_s
        return self.seg_end_s + sum(s.duration_s for s in self.segments[self.seg_index + 1:])

    # ----- stepping -----
    def _begin_segment(self) -> None:
        while self.seg_index < len(self.segments):
            seg = self.segments[self.seg_index]
            self.seg_t0 = self.t
            self.seg_end_s = self.t + seg.duration_s
            self.seg_angle0 = float(self.stepper.q[self.model.drive])
            if seg.drive == "locked":
                self.lock_angle = self.seg_angle0
            self.step_log.append((self.t, seg.step.describe()))
            self._settling = TrailingSlope(seg.settle_window_s) if seg.settle_rate_k_per_s is not None else None
            self._settle_rate = (math.nan, 0)
            if seg.duration_s > 0.5 * self.h:
                return
            self._end_segment_state(seg)
            self.seg_index += 1
        self._program_end_s = self.t

    def _end_segment_state(self, seg: Segment) -> None:
        c = self.cmd
        c.drive = seg.drive
        c.speed_rad_s = seg.end_speed_rad_s
        if seg.drive == "position" and seg.position_delta_rad is not None:
            c.position_rad = self.seg_angle0 + float(seg.position_delta_rad(np.array([seg.duration_s]))[0])
        c.load = seg.load
        c.load_nm = seg.end_load_nm
        c.brake_nm = seg.brake_nm

    def _setpoints(self, t_end: np.ndarray) -> tuple[str, np.ndarray, np.ndarray, str, np.ndarray, float]:
        """Drive mode, position and speed setpoints, load mode, load torque and brake torque over the steps: one
        value per step in a program's segment, one for all of them under commands (they hold until the next
        period)."""
        if not self.program_done:
            seg = self.segments[self.seg_index]
            tau = t_end - self.seg_t0
            spd = seg.speed_rad_s(tau) if seg.speed_rad_s is not None else np.zeros_like(tau)
            if seg.drive == "position" and seg.position_delta_rad is not None:
                pos = self.seg_angle0 + seg.position_delta_rad(tau)
            elif seg.drive == "position":  # a step after a move (hold, ramp_load): hold the move's target
                c = self.cmd
                pos = np.full_like(tau, c.position_rad if c.position_rad is not None else self.seg_angle0)
            else:
                pos = np.zeros_like(tau)
            load = seg.load_nm(tau) if seg.load_nm is not None else np.zeros_like(tau)
            return seg.drive, pos, spd, seg.load, load, seg.brake_nm
        c = self.cmd
        pos = np.array([c.position_rad if c.position_rad is not None else 0.0])
        spd = np.array([c.speed_rad_s if c.drive == "speed" else 0.0])
        return c.drive, pos, spd, c.load, np.array([c.load_nm]), c.brake_nm

    def _advance_steps(self, n: int) -> tuple[np.ndarray, ...]:
        m, st = self.model, self.stepper
        t_end = st.t + self.h * np.arange(1, n + 1)
        drive, pos, spd, load, load_nm, brake = self._setpoints(t_end)
        if drive == "locked":
            st.set_held([m.drive])
            self.ctrl[0] = 0.0
            self.ctrl[6] = 0.0
        else:
            st.set_held([])
            self.ctrl[0] = 1.0 if drive == "speed" else 2.0
        self.ctrl[7] = 1.0 if load == "brake" else 0.0
        self.ctrl[9] = brake
        lim = self.config.load.torque_limit_nm
        ext = np.zeros((len(load_nm) if load == "torque" else 1, m.n))  # one row per step, or one for all
        if load == "torque":
            ext[:, m.load] = -np.clip(load_nm, -lim, lim)
        lock = self.lock_angle

        def held_fn(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            k = len(st.held)
            if k == 0:  # the drive turning: nothing imposed (the kernel reads none of these)
                none = np.empty((len(t), 0))
                return none, none, none
            return np.full((len(t), k), lock), np.zeros((len(t), k)), np.zeros((len(t), k))

        sp = np.empty((len(pos), 2))
        sp[:, 0] = pos
        sp[:, 1] = spd
        return st.advance(n, held_fn, lambda t: ext, 1, self.ctrl, sp)

    def advance(self, duration_s: float) -> list[SampleBlock]:
        """Step the rig by duration_s (rounded to whole steps); returns the sensor blocks of that interval."""
        n_total = max(1, round(duration_s / self.h))
        rounds = []
        while n_total > 0:  # one round, unless a settling step's longest duration ends inside the interval
            parts, n_total, settle_due = self._advance_parts(n_total)
            # the sensors need t, q, v, a of every step (not the controller outputs, parts[4])
            if len(parts) == 1:  # a control period inside one program step (the usual case)
                blocks = self._sense(*parts[0][:4])
            else:
                t, q, v, a = (np.concatenate([p[i] for p in parts]) for i in range(4))
                blocks = self._sense(t, q, v, a)
            if self._settling is not None and not self.program_done:
                self._judge_settling(blocks, settle_due)
            rounds.append(blocks)
        if len(rounds) == 1:
            return rounds[0]
        joined: dict[str, list[SampleBlock]] = {}
        for blocks in rounds:
            for b in blocks:
                joined.setdefault(b.stream, []).append(b)
        return [concatenate(bs) for bs in joined.values()]

    def _advance_parts(self, n_total: int) -> tuple[list[tuple[np.ndarray, ...]], int, bool]:
        """Step up to n_total steps, one part per program step met; stop early where a settling step's longest
        duration ends, so that its readings up to there are judged first. Returns the parts, the steps left and
        whether it stopped there."""
        parts = []
        while n_total > 0:
            n = n_total
            if not self.program_done:
                left = round((self.seg_end_s - self.t) / self.h)
                n = max(1, min(n, left))
            parts.append(self._advance_steps(n))
            self._warm(*parts[-1][:3])
            n_total -= n
            if not self.program_done and self.t >= self.seg_end_s - 0.5 * self.h:
                seg = self.segments[self.seg_index]
                if seg.settle_rate_k_per_s is not None:
                    return parts, n_total, True
                self._next_segment(seg)
        return parts, 0, False

    def _next_segment(self, seg: Segment) -> None:
        self._end_segment_state(seg)
        self.seg_index += 1
        self._begin_segment()

    def _warm(self, t: np.ndarray, q: np.ndarray, v: np.ndarray) -> None:
        """The case's heat balance over the steps just taken (times t, states q, v): every THERMAL_PERIOD_S of sim
        time, the temperatures (the lubricant's and the case's, rig.thermal) after the friction's mean heat since the
        last update (at every HEAT_STRIDE-th step of the run; none of those steps: the last heat), and the bearings'
        lubricant moment at the lubricant's new temperature. Each update's (t, T_case) is a knot of the
        thermometer's readings."""
        if self.thermal is None or self._friction_heat is None:
            return
        first = (-(self.stepper.step_count - len(t) + 1)) % HEAT_STRIDE  # the row of the run's next HEAT_STRIDE-th
        if len(t) > first:
            self._heat_rows.append((q[first::HEAT_STRIDE], v[first::HEAT_STRIDE]))
        dt = float(t[-1]) - self._thermal_t
        if dt < THERMAL_PERIOD_S - 0.5 * self.h:
            return
        if self._heat_rows:
            qs, vs = (np.concatenate([r[i] for r in self._heat_rows]) for i in range(2))
            self.heat_w = float(np.mean(self._friction_heat(self.stepper.tables, qs, vs)))
            self._heat_rows = []
        self.lubricant_temperature_k, self.case_temperature_k = self.thermal.temperatures_after_k(
            self.lubricant_temperature_k, self.case_temperature_k, self.heat_w, dt)
        self._thermal_t = float(t[-1])
        self._temperature_knots.append((self._thermal_t, self.case_temperature_k))
        if self._viscosity_follows and abs(self.lubricant_temperature_k - self._viscosity_k) >= VISCOSITY_UPDATE_K:
            fr = self.reducer.friction
            self._viscosity_k = self.lubricant_temperature_k
            self.stepper.set_lubricant_viscosity(walther_viscosity_m2_s(
                self.lubricant_temperature_k, fr.lubricant_viscosity_40c_m2_s, fr.lubricant_viscosity_100c_m2_s))

    def _judge_settling(self, blocks: list[SampleBlock], due: bool) -> None:
        """hold_until_settled, at the end of each advance that brought case thermometer readings and where its longest
        duration ends (due): once the step has lasted its window, end it now if the least-squares slope of its
        readings over the last window (their noise and resolution included: what a bench's controller has) is at
        most its rate, as a controller acting on the reading at the end of the period it arrived in would; where it
        is due, end it either way. Each such step's outcome goes to settle_log."""
        seg = self.segments[self.seg_index]
        temp = next((b for b in blocks if b.stream == "temperature"), None)
        if temp is not None:
            t = temp.times_s()
            keep = t >= self.seg_t0 - 1e-9  # readings of the step before this one are not its
            assert self._settling is not None
            self._settling.add(t[keep], temp.data[keep, 0])
            if self.t - self.seg_t0 >= seg.settle_window_s - 0.5 * self.h:
                self._settle_rate = self._settling.slope(self.t)
        settled = abs(self._settle_rate[0]) <= seg.settle_rate_k_per_s  # False while NaN: not judged yet
        if settled or due:
            self.seg_end_s = min(self.seg_end_s, self.t)
            self._log_settling(seg, settled)
            self._next_segment(seg)

    def settling_status(self) -> dict | None:
        """While a hold_until_settled step runs: its judgement so far (the readings' slope over the last window, K/h,
        NaN before the step has lasted one window; how many readings it fitted; the step's rate and window), for a
        live display; None otherwise."""
        if self._settling is None or self.program_done:
            return None
        seg = self.segments[self.seg_index]
        return {**self._settling_judgement(seg), "limit_k_per_h": seg.settle_rate_k_per_s * 3600.0}

    def _settling_judgement(self, seg: Segment) -> dict:
        """The settling step's judgement as it stands: the readings' slope (K/h), how many it fitted, its window (s)
        and how long the step has run (s)."""
        rate_k_s, readings = self._settle_rate
        return {"rate_k_per_h": rate_k_s * 3600.0, "readings": readings, "window_s": seg.settle_window_s,
                "after_s": self.t - self.seg_t0}

    def _log_settling(self, seg: Segment, settled: bool) -> None:
        self.settle_log.append({"step": seg.step.describe(), "t_s": self.t, "settled": settled,
                                "case_temperature_k": self.case_temperature_k, **self._settling_judgement(seg)})

    def _sense(self, t: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> list[SampleBlock]:
        t0, q0, v0, a0 = self._last
        knots = [(t0, self._last_temperature_k)] + self._temperature_knots
        self._temperature_knots = []
        self._last_temperature_k = self.case_temperature_k
        self._last = (t[-1], q[-1].copy(), v[-1].copy(), a[-1].copy())
        tt = np.concatenate([[t0], t])
        (k_enc, ts_enc), (k_tq, ts_tq), (k_acc, ts_acc), (k_tc, ts_tc) = (
            c.take(tt[-1]) for c in (self.clk_enc, self.clk_tq, self.clk_acc, self.clk_temp))
        enc, tq, acc = true_signals(tt, q0, v0, a0, q, v, a, ts_enc, ts_tq, ts_acc, self._enc_dofs, self._spr_dofs,
                                    self._spr_coef, self._acc_dofs, self._acc_coef)
        blocks = []
        if len(ts_enc):  # encoders: cubic Hermite of the shaft angles between step ends
            ang = np.empty_like(enc)
            self.enc_in.measure(enc[:, 0], ang[:, 0])
            self.enc_out.measure(enc[:, 1], ang[:, 1])
            blocks.append(SampleBlock("encoders", float(ts_enc[0]), 1.0 / self.clk_enc.rate, k_enc, ENCODER_CHANNELS,
                                      ("rad", "rad"), ang))
        if len(ts_tq):  # torque flanges: the coupling torques, linear between step ends
            cols = np.empty_like(tq)
            self.tq_in.measure(tq[:, 0], cols[:, 0])
            self.tq_out.measure(tq[:, 1], cols[:, 1])
            blocks.append(SampleBlock("torque", float(ts_tq[0]), 1.0 / self.clk_tq.rate, k_tq, TORQUE_CHANNELS,
                                      ("N.m", "N.m"), cols))
        if len(ts_acc):  # accelerometer: housing acceleration at the mounting point (x radial, y tangential, z axial)
            blocks.append(SampleBlock("accel", float(ts_acc[0]), 1.0 / self.clk_acc.rate, k_acc, ACCEL_CHANNELS,
                                      ("m/s^2",) * 3, self.acc.measure(acc)))
        if len(ts_tc):  # case thermometer: the case temperature, linear between the heat balance's updates
            kt, kv = zip(*knots)
            reading_k = self.thermo.measure(np.interp(ts_tc, kt, kv))[:, None]
            blocks.append(SampleBlock("temperature", float(ts_tc[0]), 1.0 / self.clk_temp.rate, k_tc,
                                      TEMPERATURE_CHANNELS, ("K",), reading_k))
        return blocks

    def blocks(self, block_s: float = 0.01, duration_s: float | None = None) -> Iterator[list[SampleBlock]]:
        """Yield each block interval's sensor blocks until the program ends (or until sim time duration_s)."""
        problems = range_problems({"block_s": block_s, "duration_s": duration_s}, RUN_RULES)
        if problems:
            raise ParameterError("rig run", problems)
        while self.t < self._run_end_s(duration_s) - 0.5 * self.h:
            yield self.advance(min(block_s, self._run_end_s(duration_s) - self.t))

    def _run_end_s(self, duration_s: float | None) -> float:
        return duration_s if duration_s is not None else self.program_end_s()

    def collect(self, block_s: float = 0.01, duration_s: float | None = None,
                progress: Callable[[float, float, float], None] | None = None) -> RigRun:
        """Run to the end (or duration_s) and collect each stream into one block. progress(t_s, end_s, wall_s) after
        each block: end_s the run's end as known then (a step that ends on a condition may bring it forward)."""
        acc: dict[str, list[SampleBlock]] = {}
        wall0 = time.perf_counter()
        for blocks in self.blocks(block_s, duration_s):
            for b in blocks:
                acc.setdefault(b.stream, []).append(b)
            if progress is not None:
                progress(self.t, self._run_end_s(duration_s), time.perf_counter() - wall0)
        wall = time.perf_counter() - wall0
        stats = dict(self.stepper.stats, sim_s=self.t, wall_s=wall, realtime_factor=self.t / wall if wall else 0.0,
                     h_s=self.h, case_temperature_k=self.case_temperature_k,
                     lubricant_temperature_k=self.lubricant_temperature_k, friction_heat_w=self.heat_w,
                     settling=list(self.settle_log))
        return RigRun({k: concatenate(v) for k, v in acc.items()}, self.step_log, stats)
