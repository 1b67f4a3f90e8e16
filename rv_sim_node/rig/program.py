"""Test programs: YAML lists of readable steps, as a rig's sequencer runs them.

    name: seed002_run
    steps:
      - ramp_speed: {to_rpm: 1215, over_s: 0.1, profile: smooth}
      - ramp_load: {to_nm: 412, over_s: 0.1, profile: smooth}
      - hold: {duration_s: 0.6}

Step kinds: STEP_DOCS, with their parameters in STEP_PARAMS (`rv-rig programs --steps` prints both). Speeds are the
input's, loads the output's; a positive load brakes positive rotation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from rv_sim_node.params.errors import ParameterError, Problem
from rv_sim_node.params.reducer import Reducer
from rv_sim_node.params.yamlfile import read_yaml_file, require_mapping

RPM = 2.0 * math.pi / 60.0

STEP_DOCS: dict[str, str] = {
    "ramp_speed": "drive in speed control, its setpoint ramped to to_rpm over over_s (profile linear or smooth)",
    "speed_sweep": "a linear speed sweep from from_rpm to to_rpm over over_s (resonance search)",
    "reverse": "the speed setpoint ramped to minus its value over over_s",
    "ramp_load": "the load machine's torque ramped to to_nm, or to to_percent_rated (one of the two), over over_s",
    "hold": "keep every setpoint for duration_s",
    "hold_until_settled": "keep every setpoint until the case thermometer's readings over the last window_s change "
                          "by at most rate_k_per_h (their least-squares slope; a temperature-rise test's end; a held "
                          "case: one window), at most max_s; window_s must hold 5 readings",
    "lock_input": "clamp the input where it stands (hysteresis and lost-motion tests)",
    "release_input": "back to speed control at zero speed",
    "torque_cycle": "the load 0 -> +A -> 0 -> -A -> 0 (A = amplitude_percent_rated), cycles times, at "
                    "rate_percent_per_s",
    "rotate_output": "drive in position control, the output turned by degrees at output_rpm",
    "brake": "the load machine as a brake of torque_nm opposing the motion",
    "free_load": "no load torque",
}
STEP_PARAMS: dict[str, dict[str, tuple[type, bool]]] = {
    # kind: {param: (type, required)}
    "ramp_speed": {"to_rpm": (float, True), "over_s": (float, True), "profile": (str, False)},
    "speed_sweep": {"from_rpm": (float, True), "to_rpm": (float, True), "over_s": (float, True)},
    "reverse": {"over_s": (float, True), "profile": (str, False)},
    "ramp_load": {"to_nm": (float, False), "to_percent_rated": (float, False), "over_s": (float, True),
                  "profile": (str, False)},
    "hold": {"duration_s": (float, True)},
    "hold_until_settled": {"rate_k_per_h": (float, True), "window_s": (float, True), "max_s": (float, True)},
    "lock_input": {},
    "release_input": {},
    "torque_cycle": {"amplitude_percent_rated": (float, True), "cycles": (int, True),
                     "rate_percent_per_s": (float, True)},
    "rotate_output": {"degrees": (float, True), "output_rpm": (float, True)},
    "brake": {"torque_nm": (float, True)},
    "free_load": {},
}


@dataclass(frozen=True)
class Step:
    kind: str
    params: dict

    def describe(self) -> str:
        args = ", ".join(f"{k}={v}" for k, v in self.params.items())
        return f"{self.kind}({args})"


@dataclass
class Program:
    """A named list of steps, with its source and the reducer variants it is meant to be run with."""

    name: str
    steps: list[Step]
    description: str = ""
    source: str = ""
    variants: list[dict] = field(default_factory=list)


def _profile(name: str) -> Callable[[np.ndarray], np.ndarray]:
    if name == "linear":
        return lambda x: x
    # Adams' STEP function (seed 002's input ramp): cubic 3x^2 - 2x^3
    return lambda x: x * x * (3.0 - 2.0 * x)


def parse_program(data: object, source: str) -> Program:
    """Validate a parsed program; every problem names the step and what is wrong."""
    problems: list[Problem] = []
    data = require_mapping(data, source)
    unknown = set(data) - {"name", "description", "source", "steps", "variants"}
    for k in sorted(unknown):
        problems.append(Problem(k, data[k], "unknown field (known: name, description, source, steps, variants)"))
    steps_raw = data.get("steps")
    if not isinstance(steps_raw, list) or not steps_raw:
        problems.append(Problem("steps", steps_raw, "must be a non-empty list of steps"))
        steps_raw = []
    steps: list[Step] = []
    for i, raw in enumerate(steps_raw):
        where = f"steps[{i}]"
        if not isinstance(raw, dict) or len(raw) != 1:
            problems.append(Problem(where, raw, "each step is a mapping with one key, the step kind"))
            continue
        ((kind, params),) = raw.items()
        where = f"steps[{i}] ({kind})"
        if kind not in STEP_PARAMS:
            problems.append(Problem(where, kind, f"unknown step kind (known: {', '.join(STEP_PARAMS)})"))
            continue
        params = params or {}
        if not isinstance(params, dict):
            problems.append(Problem(where, params, "step parameters must be a mapping"))
            continue
        spec = STEP_PARAMS[kind]
        clean: dict = {}
        for key, value in params.items():
            if key not in spec:
                problems.append(Problem(f"{where}.{key}", value,
                                        f"unknown parameter (known: {', '.join(spec) or 'none'})"))
                continue
            tp, _ = spec[key]
            if tp is str:
                if value not in ("linear", "smooth"):
                    problems.append(Problem(f"{where}.{key}", value, "must be linear or smooth"))
                clean[key] = value
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                problems.append(Problem(f"{where}.{key}", value, "must be a finite number"))
                continue
            if tp is int and int(value) != value:
                problems.append(Problem(f"{where}.{key}", value, "must be an integer"))
                continue
            clean[key] = tp(value)
        for key, (_, required) in spec.items():
            if required and key not in params:
                problems.append(Problem(f"{where}.{key}", None, "required parameter is missing"))
        for key in ("over_s", "duration_s"):
            if key in clean and clean[key] < 0.0:
                problems.append(Problem(f"{where}.{key}", clean[key], "must not be negative"))
        if kind in ("speed_sweep", "torque_cycle", "rotate_output", "hold_until_settled"):
            for key in ("over_s", "cycles", "rate_percent_per_s", "output_rpm", "amplitude_percent_rated",
                        "rate_k_per_h", "window_s", "max_s"):
                # (a negative over_s is reported above)
                if key in clean and clean[key] <= 0 and not (key == "over_s" and clean[key] < 0):
                    problems.append(Problem(f"{where}.{key}", clean[key], "must be positive"))
        if kind == "hold_until_settled" and 0.0 < clean.get("window_s", 0.0) and \
                clean.get("max_s", math.inf) < clean["window_s"]:
            problems.append(Problem(f"{where}.max_s", clean["max_s"],
                                    f"must be at least window_s ({clean['window_s']:g} s): the criterion needs a "
                                    "whole window"))
        if kind == "ramp_load" and ("to_nm" in clean) == ("to_percent_rated" in clean):
            problems.append(Problem(where, params, "give exactly one of to_nm or to_percent_rated"))
        steps.append(Step(kind, clean))
    variants = data.get("variants", [])
    if not isinstance(variants, list) or not all(isinstance(v, dict) for v in variants):
        problems.append(Problem("variants", variants, "must be a list of mappings"))
        variants = []
    if problems:
        raise ParameterError(source, problems)
    return Program(str(data.get("name", Path(source).stem)), steps, str(data.get("description", "")),
                   str(data.get("source", "")), variants)


PROGRAM_PACKAGE = "rv_sim_node.programs"


def list_programs() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files(PROGRAM_PACKAGE).iterdir() if p.name.endswith(".yaml"))


def load_program(name_or_path: str | Path) -> Program:
    """Load a shipped program by name or a YAML file."""
    path = Path(name_or_path)
    if not (path.suffix in (".yaml", ".yml") or path.exists()):
        path = Path(str(resources.files(PROGRAM_PACKAGE).joinpath(f"{name_or_path}.yaml")))
        if not path.is_file():
            raise ParameterError(str(name_or_path), [Problem(
                "program", str(name_or_path), f"unknown program; shipped: {', '.join(list_programs())}")])
    return parse_program(read_yaml_file(path, "test program"), str(path))


@dataclass
class Segment:
    """What one step asks of the rig over its duration; functions take local time (s, array). A step that ends on
    a condition (hold_until_settled: settle_rate_k_per_s) lasts at most duration_s."""

    step: Step
    duration_s: float
    drive: str  # "speed" | "position" | "locked"
    speed_rad_s: Callable[[np.ndarray], np.ndarray] | None = None
    # from the segment's start angle; None in position drive: hold where the last move left the input
    position_delta_rad: Callable[[np.ndarray], np.ndarray] | None = None
    load: str = "torque"  # "torque" | "brake" | "free"
    load_nm: Callable[[np.ndarray], np.ndarray] | None = None
    brake_nm: float = 0.0
    end_speed_rad_s: float = 0.0
    end_load_nm: float = 0.0
    # hold_until_settled: the step ends once the least-squares slope of the case thermometer's readings over the last
    # settle_window_s is at most settle_rate_k_per_s (rig.settling; None: the step lasts duration_s)
    settle_rate_k_per_s: float | None = None
    settle_window_s: float = 0.0


def _const(x: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda t: np.full(np.shape(t), x, dtype=float)


def _ramp(a: float, b: float, over: float, profile: str) -> Callable[[np.ndarray], np.ndarray]:
    shape = _profile(profile)
    if over <= 0.0:
        return _const(b)
    return lambda t: a + (b - a) * shape(np.clip(np.asarray(t) / over, 0.0, 1.0))


def top_input_speed_rad_s(segs: list[Segment], samples: int = 201) -> float:
    """The highest input speed (rad/s, either way) the segments command, sampled over each one's duration."""
    top = 0.0
    for seg in segs:
        if seg.speed_rad_s is not None:
            t = np.linspace(0.0, seg.duration_s, samples if seg.duration_s > 0.0 else 1)
            top = max(top, float(np.max(np.abs(seg.speed_rad_s(t)))))
    return top


def segments(program: Program, rated_torque_nm: float, ratio: float) -> list[Segment]:
    """Compile a program into segments, tracking the speed and load setpoints from step to step."""
    speed, load, drive, load_mode, brake = 0.0, 0.0, "speed", "torque", 0.0
    out: list[Segment] = []
    for st in program.steps:
        p = st.params
        prof = p.get("profile", "smooth")
        seg: Segment
        if st.kind == "ramp_speed":
            target = p["to_rpm"] * RPM
            seg = Segment(st, p["over_s"], "speed", speed_rad_s=_ramp(speed, target, p["over_s"], prof))
            speed, drive = target, "speed"
        elif st.kind == "speed_sweep":
            a, b = p["from_rpm"] * RPM, p["to_rpm"] * RPM
            seg = Segment(st, p["over_s"], "speed", speed_rad_s=_ramp(a, b, p["over_s"], "linear"))
            speed, drive = b, "speed"
        elif st.kind == "reverse":
            seg = Segment(st, p["over_s"], "speed", speed_rad_s=_ramp(speed, -speed, p["over_s"], prof))
            speed, drive = -speed, "speed"
        elif st.kind == "ramp_load":
            target = p["to_nm"] if "to_nm" in p else p["to_percent_rated"] / 100.0 * rated_torque_nm
            seg = Segment(st, p["over_s"], drive, speed_rad_s=_const(speed), load="torque",
                          load_nm=_ramp(load, target, p["over_s"], prof))
            load, load_mode = target, "torque"
        elif st.kind == "hold":
            seg = Segment(st, p["duration_s"], drive, speed_rad_s=_const(speed))
        elif st.kind == "hold_until_settled":
            seg = Segment(st, p["max_s"], drive, speed_rad_s=_const(speed),
                          settle_rate_k_per_s=p["rate_k_per_h"] / 3600.0, settle_window_s=p["window_s"])
        elif st.kind == "lock_input":
            seg = Segment(st, 0.0, "locked")
            speed, drive = 0.0, "locked"
        elif st.kind == "release_input":
            seg = Segment(st, 0.0, "speed", speed_rad_s=_const(0.0))
            speed, drive = 0.0, "speed"
        elif st.kind == "torque_cycle":
            amp = p["amplitude_percent_rated"] / 100.0 * rated_torque_nm
            quarter = p["amplitude_percent_rated"] / p["rate_percent_per_s"]
            period = 4.0 * quarter
            base = load

            def cycle(t: ArrayLike, amp: float = amp, period: float = period, base: float = base) -> np.ndarray:
                x = np.mod(np.asarray(t), period) / period  # triangle 0 -> +1 -> 0 -> -1 -> 0
                tri = np.where(x < 0.25, 4 * x, np.where(x < 0.75, 2 - 4 * x, 4 * x - 4))
                return base + amp * tri
            seg = Segment(st, period * p["cycles"], drive, speed_rad_s=_const(speed), load="torque", load_nm=cycle)
        elif st.kind == "rotate_output":
            delta_in = math.radians(p["degrees"]) * ratio
            w = math.copysign(p["output_rpm"] * RPM * ratio, delta_in)
            dur = abs(delta_in / w)
            ramp_t = min(0.1 * dur, 0.5)  # smooth start and stop of the move
            seg = Segment(st, dur + ramp_t, "position",
                          position_delta_rad=_move(delta_in, dur + ramp_t, ramp_t),
                          speed_rad_s=_move_speed(delta_in, dur + ramp_t, ramp_t))
            speed, drive = 0.0, "position"
        elif st.kind == "brake":
            seg = Segment(st, 0.0, drive, speed_rad_s=_const(speed), load="brake", brake_nm=p["torque_nm"])
            load_mode, brake = "brake", p["torque_nm"]
        elif st.kind == "free_load":
            seg = Segment(st, 0.0, drive, speed_rad_s=_const(speed), load="free")
            load_mode, load = "free", 0.0
        else:  # pragma: no cover - parse_program rejects unknown kinds
            raise ValueError(st.kind)
        if seg.load == "torque" and seg.load_nm is None:
            seg.load = load_mode
            seg.load_nm = _const(load)
            seg.brake_nm = brake
        seg.end_speed_rad_s = speed
        seg.end_load_nm = load
        out.append(seg)
    return out


def step_at(segs: list[Segment], t_s: float, tol_s: float = 0.0, starts: dict[int, float] | None = None
            ) -> Step | None:
    """The step that program time t_s (s from the program's start) falls in; None past the program's end. A time
    within tol_s (and 1e-9 relative) of a step's end counts as that step's (the last one's included). starts: the
    start times (s) of the steps known to have begun, by index; the steps from the latest one that began by t_s
    take their durations from it (a step that ends on a condition may end before its longest duration)."""
    first, end = 0, 0.0
    for k, start_s in (starts or {}).items():
        if k >= first and start_s <= t_s + tol_s and 0 <= k < len(segs):
            first, end = k, start_s
    for seg in segs[first:]:
        end += seg.duration_s
        tol = max(tol_s, 1e-9 * max(1.0, end))
        if t_s < end - tol:
            return seg.step
    return segs[-1].step if segs and abs(t_s - end) <= tol else None


def _move(delta: float, total: float, ramp_t: float) -> Callable[[np.ndarray], np.ndarray]:
    """Trapezoidal-speed move of `delta` over `total` seconds with ramps of ramp_t (position profile)."""
    w = delta / (total - ramp_t)

    def pos(t: ArrayLike) -> np.ndarray:
        t = np.clip(np.asarray(t, float), 0.0, total)
        acc = w / ramp_t
        p1 = 0.5 * acc * np.minimum(t, ramp_t) ** 2
        p2 = w * np.clip(t - ramp_t, 0.0, total - 2 * ramp_t)
        t3 = np.clip(t - (total - ramp_t), 0.0, ramp_t)
        p3 = w * t3 - 0.5 * acc * t3 ** 2
        return p1 + p2 + p3
    return pos


def _move_speed(delta: float, total: float, ramp_t: float) -> Callable[[np.ndarray], np.ndarray]:
    w = delta / (total - ramp_t)

    def vel(t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, float)
        up = np.clip(t / ramp_t, 0.0, 1.0)
        down = np.clip((total - t) / ramp_t, 0.0, 1.0)
        return w * np.minimum(up, down)
    return vel


def apply_variant(reducer: Reducer, variant: dict) -> Reducer:
    """A program variant's reducer overrides. Supported: damping_ratio (every element damping ratio of the reducer,
    as seed 001's damping coefficient 0.03 / 0.06)."""
    import dataclasses

    unknown = set(variant) - {"damping_ratio"}
    if unknown:
        raise ParameterError("variant", [Problem(f"variants.{k}", variant[k], "unknown variant key (known: "
                                                 "damping_ratio)") for k in sorted(unknown)])
    if "damping_ratio" not in variant:
        return reducer
    z = float(variant["damping_ratio"])
    if not 0.0 <= z <= 1.0:
        raise ParameterError("variant", [Problem("variants.damping_ratio", z, "out of range, allowed [0, 1]")])
    fs = dataclasses.replace(reducer.first_stage, mesh_damping_ratio=z)
    s2 = reducer.second_stage
    s2 = dataclasses.replace(s2, contact_damping_ratio=z) if hasattr(s2, "contact_damping_ratio") else \
        dataclasses.replace(s2, mesh_damping_ratio=z)
    cr = dataclasses.replace(reducer.cranks, crank_bearing_damping_ratio=z, support_bearing_damping_ratio=z,
                             torsion_damping_ratio=z)
    ca = dataclasses.replace(reducer.carrier, main_bearing_damping_ratio=z)
    return dataclasses.replace(reducer, first_stage=fs, second_stage=s2, cranks=cr, carrier=ca)
