"""The `rv-rig` command line. Every subcommand prints a human-readable report, or JSON with --json."""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rv_rig.qos import QOS_MODES
from rv_rig.replay import WAIT_FOR_SUBSCRIBERS_S

if TYPE_CHECKING:  # the analysis and the model are imported by the commands that use them (start-up time)
    from rv_analysis.figures import ReducerInfo
    from rv_sim_node.dynamics.integrator import PreparingHeartbeat
    from rv_sim_node.dynamics.outputs import ElementOutputs
    from rv_sim_node.params.reducer import Friction, Reducer


class _Throttle:
    """Progress lines at most every `every_s` seconds of wall time (and always the last one)."""

    def __init__(self, every_s: float = 0.5):
        self.every_s = every_s
        self.last = -1e9

    def due(self, wall_s: float, final: bool = False) -> bool:
        if final or wall_s - self.last >= self.every_s:
            self.last = wall_s
            return True
        return False


class _Parser(argparse.ArgumentParser):
    """argparse that reads `-1e3`, `-4.12E2` and `-inf` as negative values, not as options: its own matcher takes
    only `-5` and `-0.5`, so `--load-nm -1e3` failed with "expected one argument". Subparsers are of the same
    class (add_subparsers uses type(self)); no option of rv-rig looks like a number."""

    _NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = self._NEGATIVE_NUMBER


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _noise_seed(text: str) -> int:
    from rv_sim_node.rig.config import SEED_MAX

    value = int(text)
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be an integer in 0..{SEED_MAX}, got {value}")
    return value


def _topic_namespace(text: str) -> str:
    from rv_msgs_py.contract import namespace_problem

    problem = namespace_problem(text)
    if problem:
        raise argparse.ArgumentTypeError(f"{text!r} is {problem}" if problem.startswith("the root") else
                                         f"{text!r} holds {problem}")
    return text


def _positive_finite(text: str) -> float:
    value = float(text)
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {value}")
    return value


def _seconds_from_first_sample(text: str) -> float:
    value = float(text)
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite time >= 0 s (from the first sample), got {value}")
    return value


def _nice_increment(text: str) -> int:
    from rv_rig.run import MAX_NICE  # here, not at the top: every command would pay for run's imports

    value = int(text)
    if not 0 <= value <= MAX_NICE:
        raise argparse.ArgumentTypeError(f"must be 0-{MAX_NICE}, got {value}")
    return value


def _emit(args: argparse.Namespace, data: dict, text: str) -> None:
    from rv_analysis.results import dumps_strict

    print(dumps_strict(data, indent=2) if args.json else text)


FIELD_FILES = ("reducer", "rig")
FIELD_FILE_INTRO = {
    "reducer": ["Reducer file fields (YAML). A field's name ends with its SI unit; the same quantity in a customary",
                "unit takes that unit's suffix instead (eccentricity_m or eccentricity_mm). Every preset's file",
                "(rv_sim_node/presets/) is a template; a file is given wherever a preset's name is."],
    "rig": ["Rig config fields (YAML, `--rig-config`, the sim node's `rig_config`): the drive, the load machine and",
            "the sensors (examples/rig_config.yaml holds them all). A section left out takes the defaults (the",
            "torque flanges sized to the reducer); a section given needs its 'required' fields. A field's name ends",
            "with its SI unit, or a customary unit's suffix takes it instead (ambient_temperature_c)."]}


def _fields_text(kind: str, docs: list) -> str:
    """A parameter file's fields, one line each, under their section's heading (a section with variants once per
    variant)."""
    lines = FIELD_FILE_INTRO[kind] + [
        "Columns: field, SI unit ('1': a pure number), default ('required'; 'none': left out), allowed range",
        "([ ] closed, ( ) open; '-': any value), meaning and the customary units' names."]
    heading = None
    width = max(len(d.path.rsplit(".", 1)[-1]) for d in docs)
    for d in docs:
        section = d.path.rsplit(".", 1)[0] if "." in d.path else "(top level)"
        head = f"{section}" + (f" ({d.variant})" if d.variant else "")
        if head != heading:
            lines += ["", head]
            heading = head
        name = d.path.rsplit(".", 1)[-1]
        default = ("required" if d.required else "none" if d.default is None else "''" if d.default == "" else
                   f"{d.default:.6g}" if isinstance(d.default, float) else str(d.default))
        also = f"; also {', '.join(d.customary_names)}" if d.customary_names else ""
        doc = "; ".join(x for x in (d.doc, also.removeprefix("; ")) if x)
        lines.append(f"  {name:<{width}}  {d.unit:<8} {default:<14} {d.range or '-':<22} {doc}".rstrip())
    return "\n".join(lines)


def cmd_presets(args: argparse.Namespace) -> int:
    from rv_sim_node.kinematics import reduction_ratio
    from rv_sim_node.params import list_presets, load_reducer

    if args.fields:
        import dataclasses

        from rv_sim_node.params.reducer import Reducer
        from rv_sim_node.params.schema import field_docs
        from rv_sim_node.rig.config import RigConfig

        docs = field_docs(Reducer if args.fields == "reducer" else RigConfig)
        _emit(args, {"file": args.fields, "fields": [dataclasses.asdict(d) for d in docs]},
              _fields_text(args.fields, docs))
        return 0
    rows = []
    for name in list_presets():
        r = load_reducer(name)
        rows.append({"name": name, "type": r.second_stage.type, "ratio": reduction_ratio(r),
                     "rated_torque_nm": r.rated.torque_nm, "cranks": r.first_stage.n_planets,
                     "description": r.description, "source": r.source, "assumed": r.assumed})
    text = "\n".join(f"{x['name']:14s} {x['type']:32s} i = {x['ratio']:<7.4g} {x['rated_torque_nm']:6g} Nm  "
                     f"{x['description']}" for x in rows)
    _emit(args, {"presets": rows}, text)
    return 0


def cmd_programs(args: argparse.Namespace) -> int:
    from rv_sim_node.rig import list_programs, load_program
    from rv_sim_node.rig.program import STEP_DOCS, STEP_PARAMS

    if args.steps:  # the step kinds a program may use: the reference for writing one
        kinds = [{"kind": k, "parameters": {p: {"type": tp.__name__, "required": req}
                                            for p, (tp, req) in STEP_PARAMS[k].items()}, "description": STEP_DOCS[k]}
                 for k in STEP_PARAMS]
        width = max(len(k) for k in STEP_PARAMS)
        def params(r: dict) -> str:
            return ", ".join(p if q["required"] else p + "?" for p, q in r["parameters"].items())
        text = "\n".join(f"{r['kind']:{width}s} {{{params(r)}}}\n{'':{width}s} {r['description']}" for r in kinds) + \
            "\n(p? optional; profile is linear or smooth, smooth by default)"
        _emit(args, {"step_kinds": kinds}, text)
        return 0
    rows = []
    for name in list_programs():
        p = load_program(name)
        rows.append({"name": name, "description": p.description, "source": p.source,
                     "steps": [s.describe() for s in p.steps], "variants": p.variants})
    width = max((len(r["name"]) for r in rows), default=0)
    text = "\n".join(f"{r['name']:{width}s} {r['description']}" for r in rows)
    _emit(args, {"programs": rows}, text)
    return 0


SET_HELP = ("set a reducer field for this run, section.key=value as a study names it, edge units by suffix "
            "(friction.case_temperature_c=0, errors.e_rep_um=5, friction.crank_bearings.coefficient=0.003); "
            "repeatable, each checked against its range and the file's rules")


def _reducer(args: argparse.Namespace) -> Reducer:
    """The preset or file args.preset names, with the --set settings applied (none: as loaded)."""
    from rv_sim_node.params import load_reducer

    red = load_reducer(args.preset)
    if not args.set:
        return red
    from rv_rig.sweep.study import apply_settings

    return apply_settings(red, args.set)


def _preparing(args: argparse.Namespace) -> PreparingHeartbeat:
    """Says that the model is being prepared (what a cold kernel cache costs), and returns a PreparingHeartbeat, not
    yet started, that says every 30 s that it still is (nothing with --quiet)."""
    from rv_sim_node.dynamics.integrator import PreparingHeartbeat, kernel_cache_note, still_preparing_note

    if args.quiet:
        return PreparingHeartbeat(None)

    def report(elapsed_s: float) -> None:
        print(f"rv-rig simulate: {still_preparing_note(elapsed_s)}", file=sys.stderr, flush=True)

    print(f"rv-rig simulate: preparing the model; {kernel_cache_note()}", file=sys.stderr, flush=True)
    return PreparingHeartbeat(report)


def _simulate_program(args: argparse.Namespace) -> int:
    from rv_analysis.streamtables import save_stream_tables
    from rv_msgs_py.blocks import save_blocks_npz
    from rv_msgs_py.units import kelvin_to_celsius
    from rv_sim_node.rig import Rig, load_program
    from rv_sim_node.rig.program import apply_variant
    from rv_sim_node.rig.rig import describe_settling

    red = _reducer(args)
    prog = load_program(args.program)
    if args.variant is not None:
        if not 0 <= args.variant < len(prog.variants):
            print(f"rv-rig simulate: program {prog.name} has {len(prog.variants)} variant(s)", file=sys.stderr)
            return 2
        red = apply_variant(red, prog.variants[args.variant])
    from rv_sim_node.rig.config import load_rig_config

    cfg = load_rig_config(args.rig_config, red) if args.rig_config else None
    with _preparing(args):
        rig = Rig(red, prog, config=cfg, fidelity=args.fidelity, resolve_hz=args.resolve_hz, seed=args.seed)
        rig.warm_up()  # loads (or compiles) the kernel first, so that the real-time factor reported is the run's
    throttle = _Throttle()

    def progress(t: float, end: float, wall: float) -> None:
        if not args.quiet and throttle.due(wall, final=t >= end - 1e-9):
            # a step that ends on a condition (hold_until_settled) ahead: the end is its latest
            up_to = "up to " if any(seg.settle_rate_k_per_s is not None for seg in rig.segments[rig.seg_index:]) else ""
            print(f"\r  {prog.name}: {t:8.3f} / {up_to}{end:.3f} s simulated "
                  f"({t / wall if wall else 0:.2f} x real time)",
                  end="", file=sys.stderr, flush=True)

    run = rig.collect(duration_s=args.duration, progress=progress)
    if not args.quiet:
        print(file=sys.stderr)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    from rv_rig.reducer_info import reducer_info

    info = reducer_info(red)  # the run's reducer (its variant's, --set's): what analyze needs of it
    meta = {"preset": args.preset, "program": prog.name, "fidelity": args.fidelity, "seed": rig.config.seed,
            "ratio": info.ratio, "rated_torque_nm": info.rated_torque_nm, "teeth": list(info.teeth),
            "step_log": run.step_log,
            "variant": prog.variants[args.variant] if args.variant is not None else None,
            "settings": list(args.set)}
    files = None
    if out.suffix.lower() == ".npz":
        save_blocks_npz(str(out), run.streams, meta)
    else:
        files = [str(p) for p in save_stream_tables(out, run.streams, meta)]
    summary = {"out": str(out), **({"files": files} if files else {}), "preset": args.preset, "program": prog.name,
               "sim_s": run.stats["sim_s"],
               "realtime_factor": run.stats["realtime_factor"], "step_s": run.stats["h_s"],
               "unconverged_steps": run.stats["unconverged_steps"],
               "streams": {k: {"samples": b.n, "rate_hz": b.rate_hz, "channels": list(b.channels)}
                           for k, b in run.streams.items()}}
    where = f"{out}/ ({', '.join(Path(f).name for f in files)})" if files else str(out)
    text = "\n".join([f"wrote {where}: {prog.name} on {args.preset}, {run.stats['sim_s']:.3f} s at "
                      f"{run.stats['realtime_factor']:.2f} x real time"] +
                     [f"  {k}: {v['samples']} samples at {v['rate_hz']:g} Hz ({', '.join(v['channels'])})"
                      for k, v in summary["streams"].items()])
    if rig.thermal is not None:  # the case's heat balance (rig.thermal)
        summary["case_temperature_end_c"] = kelvin_to_celsius(rig.case_temperature_k)
        summary["friction_heat_w"] = rig.heat_w
        text += (f"\n  case {summary['case_temperature_end_c']:.3f} C at the end ({rig.heat_w:.3g} W of friction heat; "
                 f"heat balance: time constant {rig.thermal.time_constant_s:.0f} s, room "
                 f"{kelvin_to_celsius(rig.thermal.ambient_k):g} C)")
        if rig.thermal.two_nodes:  # the lubricant's node of its own
            summary["lubricant_temperature_end_c"] = kelvin_to_celsius(rig.lubricant_temperature_k)
            text += f"; lubricant {summary['lubricant_temperature_end_c']:.3f} C"
    if run.stats["settling"]:  # hold_until_settled steps
        summary["settling"] = run.stats["settling"]
        text += "".join(f"\n  {describe_settling(e)}" for e in run.stats["settling"])
    _emit(args, summary, text)
    return 0


def cmd_kinematics(args: argparse.Namespace) -> int:
    from rv_sim_node.kinematics import characteristic_frequencies
    from rv_sim_node.params import ParameterError, Problem, load_reducer

    if not math.isfinite(args.input_rpm):
        raise ParameterError("the command line", [Problem("--input-rpm", args.input_rpm, "must be a finite number")])
    cf = characteristic_frequencies(load_reducer(args.preset), args.input_rpm)
    hz, orders = cf.frequencies_hz(), cf.orders()
    lines = [f"{args.preset}: i = 1 + (z_planet/z_sun) * z_pin/(z_pin - z_cycloid) = {cf.ratio:.6g}, "
             f"input {args.input_rpm:g} rpm", f"{'':22s}{'Hz':>12s}{'orders of output':>20s}"]
    lines += [f"{k.removesuffix('_hz'):22s}{hz[k]:12.6g}{orders[k]:20.6g}" for k in hz]
    _emit(args, {"preset": args.preset, "input_rpm": args.input_rpm, "ratio": cf.ratio, "frequencies_hz": hz,
                 "orders": orders}, "\n".join(lines))
    return 0


def cmd_modes(args: argparse.Namespace) -> int:
    from rv_sim_node.dynamics import build_model
    from rv_sim_node.dynamics.modal import modal_analysis

    res = modal_analysis(build_model(_reducer(args), args.fidelity), args.load_nm)
    lines = [f"{args.preset} ({res.fidelity}) at {res.load_nm:g} Nm, mean mesh stiffness; "
             f"{res.rigid_modes} rigid-body mode(s) left out"]
    for i, m in enumerate(res.modes[: args.count]):
        kin = ", ".join(f"{k} {v:.0%}" for k, v in sorted(m.kinetic_share.items(), key=lambda x: -x[1])[:3])
        strain = ", ".join(f"{k} {v:.0%}" for k, v in sorted(m.strain_share.items(), key=lambda x: -x[1])[:3])
        lines.append(f"{i + 1:3d} {m.frequency_hz:10.1f} Hz  kinetic: {kin}  |  strain: {strain}")
    data = {"preset": args.preset, "fidelity": res.fidelity, "load_nm": res.load_nm, "rigid_modes": res.rigid_modes,
            "modes": [m.__dict__ for m in res.modes[: args.count]]}
    _emit(args, data, "\n".join(lines))
    return 0


def cmd_statics(args: argparse.Namespace) -> int:
    from rv_msgs_py.units import RAD_PER_ARCMIN
    from rv_sim_node.params import ParameterError, Problem
    from rv_sim_node.kinematics import reduction_ratio
    from rv_sim_node.statics import static_figures, static_twist_rad

    problems = []
    if not (math.isfinite(args.band) and 0.0 < args.band <= 0.5):
        problems.append(Problem("--band", args.band, "must be in (0, 0.5], a fraction of rated torque"))
    if args.points < 3:
        problems.append(Problem("--points", args.points, "must be >= 3"))
    pos = args.output_position_deg
    if pos is not None and not (math.isfinite(pos) and abs(pos) <= 360.0):
        problems.append(Problem("--output-position-deg", pos, "must be a finite angle in [-360, 360] deg"))
    if problems:
        raise ParameterError("the command line", problems)
    red = _reducer(args)
    rated = red.rated.torque_nm
    # at an output position: the input locked at ratio x that angle, each mesh at its phase there
    angle = None if pos is None else math.radians(pos) * reduction_ratio(red)
    fig = static_figures(red, args.fidelity, args.band, angle)
    # the lost-motion band's ends are on the curve too: below them the contacts take up their clearance
    torques = np.union1d(np.linspace(-rated, rated, args.points), [-args.band * rated, args.band * rated])
    twist = static_twist_rad(red, torques, args.fidelity, angle) / RAD_PER_ARCMIN
    tangent = np.gradient(torques, twist)  # N.m/arcmin along the curve
    data = {"preset": args.preset, "fidelity": args.fidelity, "rated_torque_nm": rated, "band": args.band,
            "output_position_deg": pos,
            "torsional_rigidity_nm_per_arcmin": fig.torsional_rigidity_nm_per_arcmin,
            "lost_motion_arcmin": fig.lost_motion_arcmin, "twist_at_rated_arcmin": fig.twist_at_rated_arcmin,
            "curve": {"torque_nm": torques, "twist_arcmin": twist, "tangent_stiffness_nm_per_arcmin": tangent}}
    where = "the meshes at their mean stiffness (the average over their cycles)" if pos is None else \
        f"at output position {pos:g} deg (the meshes at their phase there)"
    lines = [f"{args.preset} ({args.fidelity}), input locked, static solutions (no friction moment at rest: loading "
             f"and unloading follow one curve), {where}",
             f"  torsional rigidity {fig.torsional_rigidity_nm_per_arcmin:.2f} N.m/arcmin (slope between 50 % and "
             f"100 % of rated {rated:g} N.m, both directions)",
             f"  lost motion {fig.lost_motion_arcmin:.3f} arcmin (twist at +{args.band:.0%} less twist at "
             f"-{args.band:.0%} of rated)",
             f"  twist at rated torque {fig.twist_at_rated_arcmin:.3f} arcmin",
             f"  {'torque N.m':>12s} {'twist arcmin':>14s} {'tangent N.m/arcmin':>20s}"]
    lines += [f"  {t:12.1f} {w:14.4f} {k:20.2f}" for t, w, k in zip(torques, twist, tangent)]
    _emit(args, data, "\n".join(lines))
    return 0


# what `simulate --out` writes, by its suffix: a program's sensor streams have a sample rate each, so they go into
# one .npz or, with no suffix, a directory of one Parquet table per stream (`rv-rig analyze` reads both); a constant
# case's series share one rate, so they fit one .npz or one Parquet table
SIMULATE_OUT_SUFFIXES = {"program": (".npz", ""), "constant": (".npz", ".parquet")}
SIMULATE_OUT_RULES = {
    "program": "must end in .npz, or name a directory (no suffix) for Parquet tables (a test program)",
    "constant": "must end in .npz or .parquet (a constant case)"}


def cmd_simulate(args: argparse.Namespace) -> int:
    from rv_sim_node.params import ParameterError, Problem

    case = "program" if args.program is not None else "constant"
    allowed = SIMULATE_OUT_SUFFIXES[case]
    suffix = Path(args.out).suffix.lower()
    if suffix not in allowed:  # np.savez would append .npz to any other name
        raise ParameterError("simulate", [Problem("--out", args.out, SIMULATE_OUT_RULES[case])])
    if suffix == "":
        from rv_analysis.streamtables import target_problem

        problem = target_problem(args.out)
        if problem:
            raise ParameterError("simulate", [Problem("--out", args.out, problem)])
    from rv_msgs_py.files import unwritable

    problem = unwritable(Path(args.out) if suffix == "" else Path(args.out).parent)
    if problem:  # found now, not after the run
        raise ParameterError("simulate", [Problem("--out", args.out, problem)])
    if args.program is not None:
        return _simulate_program(args)
    if args.duration is None:
        args.duration = 1.0
    from rv_msgs_py.units import RAD_PER_ARCMIN, RAD_PER_ARCSEC
    from rv_sim_node.dynamics import Simulator, SteadyCase, build_model

    red = _reducer(args)
    load = red.rated.torque_nm if args.load_nm is None else args.load_nm
    model = build_model(red, args.fidelity)
    case = SteadyCase(args.input_rpm, load, args.duration, args.output_rate)
    heartbeat = _preparing(args).start()  # until the first chunk is out: the kernel is then loaded or compiled
    throttle = _Throttle()

    def progress(t: float, wall: float) -> None:
        heartbeat.stop()
        if not args.quiet and throttle.due(wall, final=t >= args.duration - 1e-9):
            print(f"\r  simulated {t:8.3f} / {args.duration:g} s  ({t / wall if wall else 0:.2f} x real time)",
                  end="", file=sys.stderr, flush=True)

    try:
        res = Simulator(model, resolve_hz=args.resolve_hz).run_steady(case, progress=progress)
    finally:
        heartbeat.stop()
    if not args.quiet:
        print(file=sys.stderr)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write = res.to_parquet if out.suffix.lower() == ".parquet" else res.to_npz
    write(str(out), extra={"input_rpm": args.input_rpm, "load_nm": load, "settings": list(args.set)})
    from rv_analysis.stiffness import LOW_LOAD_FRACTION
    from rv_analysis.te import MIN_INPUT_TURN_RAD

    # the analysis's rules on the model's own series: seed 000's K = T / twist only where the output carries at least
    # LOW_LOAD_FRACTION of rated (below it the twist is lost motion and roundoff: at no load K read anything from -258
    # to 7809 N.m/arcmin), and no TE unless the input turns a quarter revolution (at rest it is the constant twist)
    floor_nm = LOW_LOAD_FRACTION * red.rated.torque_nm
    k = res.dynamic_stiffness_nm_per_rad * RAD_PER_ARCMIN
    k = k[np.isfinite(k) & (np.abs(res.torque_out_nm) >= floor_nm)]
    finite_k = bool(len(k))
    turning = abs(float(res.theta_in_rad[-1] - res.theta_in_rad[0])) >= MIN_INPUT_TURN_RAD
    why = {"dynamic_stiffness_mean_nm_per_arcmin": f"|output torque| below {floor_nm:.4g} N.m ({LOW_LOAD_FRACTION:.0%} "
                                                   "of rated) throughout: K = T / twist is lost motion and roundoff "
                                                   "there",
           "te_peak_to_peak_arcsec": "the input turns less than a quarter revolution: at rest TE is the constant "
                                     "twist"}
    why["dynamic_stiffness_pp_nm_per_arcmin"] = why["dynamic_stiffness_mean_nm_per_arcmin"]
    heat = {g: float(np.mean(p)) for g, p in res.friction_power_by_group_w.items()}
    summary = {"out": str(out), "preset": args.preset, "fidelity": model.fidelity.value, "samples": len(res.t_s),
               "step_s": res.plan.h_s, "resolved_hz": res.plan.resolved_hz,
               "stiffness_harmonics_hz": res.plan.stiffness_harmonics_hz,
               "realtime_factor": res.stats["realtime_factor"],
               "unconverged_steps": res.stats["unconverged_steps"],
               "mean_twist_arcmin": float(np.mean(res.twist_rad) / RAD_PER_ARCMIN),
               "te_peak_to_peak_arcsec": float(np.ptp(res.te_rad) / RAD_PER_ARCSEC) if turning else None,
               "dynamic_stiffness_mean_nm_per_arcmin": float(np.mean(k)) if finite_k else None,
               "dynamic_stiffness_pp_nm_per_arcmin": float(np.ptp(k)) if finite_k else None,
               "output_torque_mean_nm": float(np.mean(res.torque_out_nm)),
               "input_torque_mean_nm": float(np.mean(res.torque_in_nm)),
               "friction_power_mean_w": float(sum(heat.values())),
               **_lubricant_summary(red.friction),
               "friction_power_by_group_mean_w": heat,
               "peak_element_forces": _peak_element_forces(res.elements)}
    text = "\n".join([f"wrote {out} ({len(res.t_s)} samples at {args.output_rate:g} Hz, "
                      f"step {res.plan.h_s * 1e6:.2f} us resolving {res.plan.resolved_hz:.4g} Hz, "
                      f"{res.stats['realtime_factor']:.2f} x real time)"] +
                     [f"  {k_}: {v:.6g}" if isinstance(v, float) else
                      f"  {k_}: n/a ({why.get(k_, 'not available')})" if v is None else
                      f"  {k_}: {v}" for k_, v in summary.items()
                      if k_ not in ("out", "peak_element_forces", "friction_power_by_group_mean_w")] +
                     [f"  friction heat, {g.replace('_', ' ')}: {w:.6g} W"
                      for g, w in summary["friction_power_by_group_mean_w"].items()] +
                     [f"  peak {kind} {'torque' if kind == 'ring' else 'force'}: {p['force']:.6g} {p['unit']} "
                      f"({p['element']})"
                      for kind, p in summary["peak_element_forces"].items()])
    _emit(args, summary, text)
    return 0


def _lubricant_summary(fr: Friction) -> dict:
    """The lubricant's viscosity in the run (mm2/s) where the file gives one, and the case temperature it was taken
    at (C) where it follows the temperature."""
    from rv_msgs_py.units import kelvin_to_celsius

    out = {}
    if fr.viscosity_m2_s is not None:
        out["lubricant_viscosity_mm2_s"] = fr.viscosity_m2_s * 1e6
    if fr.case_temperature_k is not None:
        out["case_temperature_c"] = kelvin_to_celsius(fr.case_temperature_k)
    return out


def _peak_element_forces(el: ElementOutputs) -> dict:
    """Per element kind (bearing, mesh, ring): the element with the largest |force| over the run, and that force."""
    out = {}
    for kind in ("bearing", "mesh", "ring"):
        names = el.of_kind(kind)
        if not names:
            continue
        peaks = {n: float(np.max(np.abs(el.force[:, el.index(n)]))) for n in names}
        top = max(peaks, key=peaks.get)
        out[kind] = {"element": top, "force": peaks[top], "unit": el.units(top)[1]}
    return out


def _fmt(v: object, unit: str = "") -> str:
    """A report's figure with its unit; "-" for one the analysis has not got (None, or NaN in an invalid section)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.5g}{(' ' + unit) if unit else ''}"
    return str(v)


def format_report(d: dict) -> str:
    """Human-readable text of an AnalysisReport dict."""
    t0 = d.get("source_start_s", 0.0)
    lines = [f"window {d['t_start_s'] - t0:.6g} - {d['t_end_s'] - t0:.6g} s, input {_fmt(d['input_speed_rpm'], 'rpm')}"]
    for name, s in d["streams"].items():
        flag = "ok" if not (s["gaps"] or s["duplicates"] or s["nan_samples"] or s["out_of_order_blocks"]) else \
            f"{s['gaps']} gap(s) ({s['missing_samples']} missing), {s['duplicates']} duplicate(s), " \
            f"{s['nan_samples']} NaN, {s['out_of_order_blocks']} out-of-order block(s)"
        if s.get("earlier_runs"):
            flag += (f"; the last of {s['earlier_runs'] + 1} runs (its sequence numbers restarted: a sim reset, a "
                     f"driver restart or a looped replay), {s['earlier_run_samples']} earlier samples left out")
        lines.append(f"  stream {name}: {s['samples']} samples, {flag}")
    if d["missing_channels"]:
        lines.append("  not available: " + "; ".join(d["missing_channels"]))
    if "angle_tare" in d:
        lines.append(f"  angle tare: {d['angle_tare']['source']}")
    sections = {
        "stiffness": [("mean_nm_per_arcmin", "dynamic stiffness mean", "N.m/arcmin"),
                      ("peak_to_peak_nm_per_arcmin", "dynamic stiffness p-p", "N.m/arcmin"),
                      ("slope_nm_per_arcmin", "torque/twist robust slope", "N.m/arcmin"),
                      ("mean_twist_arcmin", "mean twist", "arcmin")],
        "hysteresis": [("rigidity_nm_per_arcmin", "torsional rigidity", "N.m/arcmin"),
                       ("lost_motion_arcmin", "lost motion (+-3 %)", "arcmin"),
                       ("hysteresis_loss_arcmin", "hysteresis loss", "arcmin"),
                       ("k1_nm_per_arcmin", "K1", "N.m/arcmin"), ("k2_nm_per_arcmin", "K2", "N.m/arcmin"),
                       ("k3_nm_per_arcmin", "K3", "N.m/arcmin")],
        "lost_motion": [("lost_motion_max_arcmin", "lost motion, max", "arcmin"),
                        ("lost_motion_mean_arcmin", "lost motion, mean", "arcmin"),
                        ("lost_motion_min_arcmin", "lost motion, min", "arcmin")],
        "te": [("peak_to_peak_arcsec", "TE peak-to-peak", "arcsec"), ("rms_arcsec", "TE RMS", "arcsec")],
        "vibration": [("rms_m_s2", "acceleration RMS", "m/s^2"), ("rms_g", "acceleration RMS", "g"),
                      ("peak_g", "acceleration peak", "g"), ("crest_factor", "crest factor", ""),
                      ("kurtosis", "kurtosis", ""), ("velocity_rms_mm_s", "velocity RMS 10-1000 Hz", "mm/s"),
                      ("iso_zone", "ISO 10816 zone", "")],
        "efficiency": [("efficiency", "efficiency", ""), ("input_power_w", "input power", "W"),
                       ("output_power_w", "output power", "W"), ("input_speed_ripple", "input speed ripple", ""),
                       ("output_speed_ripple", "output speed ripple", ""),
                       ("input_torque_mean_nm", "input torque mean", "N.m"),
                       ("no_load_running_torque_nm", "no-load running torque", "N.m"),
                       ("case_temperature_c", "case temperature", "C")],
        "thermal": [("case_temperature_mean_c", "case temperature mean", "C"),
                    ("case_temperature_start_c", "case temperature at start", "C"),
                    ("case_temperature_end_c", "case temperature at end", "C"),
                    ("rise_rate_k_per_min", "rise rate", "K/min"),
                    ("rise_rate_error_k_per_min", "rise rate's standard error", "K/min"),
                    ("rise_rate_end_k_per_min", "rise rate at the end", "K/min"),
                    ("steady_temperature_c", "steady temperature (fit)", "C"),
                    ("time_constant_s", "time constant (fit)", "s")],
    }
    for sec, rows in sections.items():
        r = d.get(sec)
        if r is None:
            continue
        head = f"  {sec}" + ("" if r["valid"] else f"  [invalid: {r['reason']}]") + \
            (f"  ({r['reason']})" if r["valid"] and r["reason"] else "")
        lines.append(head)
        lines += [f"    {label:28s} {_fmt(r.get(key), unit)}" for key, label, unit in rows]
        for p in r.get("positions") or []:  # a lost-motion test's cycles
            lines.append(f"    at output {p['output_position_deg']:7.2f} deg  {_fmt(p['lost_motion_arcmin'], 'arcmin')}"
                         f"  (t = {p['t_start_s'] - t0:.4g}-{p['t_end_s'] - t0:.4g} s; loop width at zero torque "
                         f"{_fmt(p['hysteresis_loss_arcmin'], 'arcmin')})")
        for key in ("peaks", "order_peaks"):
            if r.get(key):
                unit = "Hz" if key == "peaks" else "orders"
                lines.append(f"    {key.replace('_', ' ')}: " + ", ".join(
                    f"{p['frequency']:.5g} {unit}{(' ' + p['label']) if p['label'] else ''}" for p in r[key][:8]))
    return "\n".join(lines)


class SourceError(ValueError):
    """A run source that cannot be read, or lacks what the analysis needs to know, or an output place a command
    cannot write into; main() prints it as one line, exit code 2."""


def _load_source(source: str, mapping: str | None, preset: str | None, ratio: float | None,
                 rated: float | None, namespace: str | None = None) -> tuple[dict, ReducerInfo, tuple[float, float]]:
    """(streams, ReducerInfo, (times of the first and the last sample, s)) from a bag (its block topics under
    `namespace`; None: the one they are under), a simulate file or a CSV with its mapping."""
    from rv_analysis.bagreader import BagError, blocks_from_bag, run_context
    from rv_analysis.csvsource import MappingError, load_mapping, read_csv, read_parquet
    from rv_analysis.figures import ReducerInfo
    from rv_analysis.streamtables import StreamTableError, is_stream_table_directory, load_stream_tables
    from rv_msgs_py.blocks import load_blocks_npz

    src = Path(source)
    meta: dict = {}
    bag_preset: str | None = None  # the preset a bag's recorded context names
    bag_reducer: dict | None = None  # the reducer's fields as the run had them (rv-rig's bags since 12-22)
    parquet = src.suffix.lower() == ".parquet"
    try:
        if parquet or src.suffix.lower() in (".csv", ".txt"):
            if not mapping:
                kind = "a rig's Parquet export" if parquet else "a CSV source"
                raise SourceError(f"{src}: {kind} needs --mapping (see examples/rig_csv_mapping.yaml)" + (
                    "; a constant case's Parquet table (`rv-rig simulate --out X.parquet`) holds the model's series, "
                    "no sensor streams" if parquet else ""))
            m = load_mapping(mapping)
            streams = read_parquet(src, m) if parquet else read_csv(src, m)
            meta = {k: m[k] for k in ("ratio", "rated_torque_nm") if k in m}
        elif is_stream_table_directory(src):
            streams, meta = load_stream_tables(src)
        elif src.is_dir() or src.suffix in (".mcap", ".db3"):
            streams = blocks_from_bag(src, namespace)
            context = run_context(src)
            recorded = context.get("preset")
            bag_preset = recorded if isinstance(recorded, str) else None
            bag_reducer = context["reducer"] if isinstance(context.get("reducer"), dict) else None
            meta = {"preset": bag_preset} if bag_preset else {}
        elif src.suffix.lower() == ".npz" or not src.exists():
            try:
                streams, meta = load_blocks_npz(source)
            except ValueError as exc:  # its messages name the file
                raise SourceError(str(exc)) from None
        else:
            raise SourceError(f"{src}: not a source analyze reads: a rosbag2 bag (its directory, an .mcap or a .db3), "
                              f"an .npz or a directory of Parquet tables of `rv-rig simulate --program`, or a "
                              f".csv/.txt/.parquet with --mapping")
    except SourceError:
        raise
    except (BagError, MappingError, StreamTableError) as exc:
        raise SourceError(str(exc)) from None
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise SourceError(f"cannot read {source}: {exc}") from None
    if preset:
        meta = dict(meta, preset=preset)
    teeth, red = None, None
    if not preset and bag_reducer is not None:
        # the reducer as the run had it (its --set changes included), so that a bag needs no file beside it: a run
        # on a reducer file that has since moved was refused as "not available here"
        from rv_sim_node.params import ParameterError
        from rv_sim_node.params.reducer import reducer_from_dict

        try:
            red = reducer_from_dict(bag_reducer, f"{source}'s recorded reducer")
        except ParameterError:
            red = None  # another version's fields: the preset by its name, below
    teeth_recorded = meta.get("teeth")
    own_figures = (not preset and bag_preset is None and meta.get("ratio") is not None
                   and meta.get("rated_torque_nm") is not None)
    if red is None and meta.get("preset") and not (own_figures and teeth_recorded):
        from rv_sim_node.params import ParameterError, load_reducer

        try:
            red = load_reducer(meta["preset"])
        except ParameterError:
            if own_figures:  # a simulate file's own ratio and rating stand (its reducer file has moved)
                red = None
            elif preset or not bag_preset:  # the user's preset: its own error
                raise
            elif ratio is None or rated is None:  # else the user's figures stand in for the missing preset
                raise SourceError(f"{source} was recorded with preset {meta['preset']!r}, which is not available "
                                  "here: give --preset (or --ratio and --rated-torque-nm)") from None
    if red is not None:
        from rv_rig.reducer_info import reducer_info

        known = reducer_info(red)
        teeth = known.teeth
        meta.setdefault("ratio", known.ratio)
        meta.setdefault("rated_torque_nm", known.rated_torque_nm)
    if own_figures and isinstance(teeth_recorded, list) and len(teeth_recorded) == 4:
        teeth = tuple(int(z) for z in teeth_recorded)  # the run's own (a variant's, --set's), as its ratio
    ratio = ratio or meta.get("ratio")
    rated = rated or meta.get("rated_torque_nm")
    if ratio is None or rated is None:
        raise SourceError(f"{source} does not state the ratio and rated torque: give --preset (or --ratio and "
                          "--rated-torque-nm)")
    blocks = [b for v in streams.values() for b in (v if isinstance(v, list) else [v])]
    span = (min(b.t0_s for b in blocks), max(b.t_last_s for b in blocks))
    return streams, ReducerInfo(float(ratio), float(rated), teeth), span


def _window(source: str, span: tuple[float, float], start_s: float, end_s: float | None, names: tuple[str, str]
            ) -> tuple[float, float]:
    """The analysis window (start_s, end_s: s from the first sample; end None: to the end) in the source's own
    times; SourceError for one that ends before it starts or starts after the source's last sample."""
    first, last = span
    if end_s is not None and not end_s > start_s:
        raise SourceError(f"{names[1]} {end_s:g} s must be after {names[0]} {start_s:g} s")
    if start_s > last - first:
        raise SourceError(f"{names[0]} {start_s:g} s is past the end of {source}: its samples span "
                          f"{last - first:.3f} s")
    return first + start_s, first + end_s if end_s is not None else math.inf


def _writable_directory(path: str, flag: str) -> None:
    """Before any work that writes into the directory `path`: SourceError naming `flag` where files could not be
    written into it (rv_msgs_py.files.unwritable)."""
    from rv_msgs_py.files import unwritable

    problem = unwritable(path)
    if problem:
        raise SourceError(f"{flag}: {problem}")


def cmd_compare(args: argparse.Namespace) -> int:
    from rv_analysis.compare import figure_text, write_report
    from rv_analysis.figures import analyze
    from rv_msgs_py.blocks import concatenate

    sources = []  # both read and their windows checked, and the report's directory, before either is analysed
    for src, win, flag in ((args.a, args.window_a, "--window-a"), (args.b, args.window_b, "--window-b")):
        streams, info, span = _load_source(src, args.mapping, args.preset, args.ratio, args.rated_torque_nm,
                                           args.namespace)
        t_range = _window(src, span, win[0], win[1], (f"{flag} START", f"{flag} END")) if win else None
        sources.append((streams, info, t_range))
    _writable_directory(args.out, "--out")
    reps = [analyze(streams, info, t_range=t_range) for streams, info, t_range in sources]
    sts = [{k: concatenate(v) if isinstance(v, list) else v for k, v in streams.items()} for streams, _, _ in sources]
    path, rows, missing = write_report(reps[0], reps[1], sts[0], sts[1], sources[-1][1].ratio, args.out,
                                       (Path(args.a).name, Path(args.b).name), args.format)
    text = "\n".join([f"{r['metric']:26s} A {figure_text(r['A'], '.5g')}  B {figure_text(r['B'], '.5g')}  B-A "
                      f"{figure_text(r['difference'], '.4g')} ({figure_text(r['relative'], '.2%')}) {r['unit']}"
                      for r in rows] +
                     [f"could not compare: {m}" for m in missing] + [f"report: {path}"])
    _emit(args, {"report": str(path), "metrics": rows, "not_compared": missing}, text)
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    from rv_analysis.figures import analyze

    streams, info, span = _load_source(args.source, args.mapping, args.preset, args.ratio, args.rated_torque_nm,
                                       args.namespace)
    # --t-start / --t-end count from the first sample of the source (bags carry ROS time stamps)
    t_range = _window(args.source, span, args.t_start, args.t_end, ("--t-start", "--t-end"))
    if args.plots:
        _writable_directory(args.plots, "--plots")
    rep = analyze(streams, info, t_range=t_range)
    d = rep.to_dict()
    d["source_start_s"] = span[0]
    if args.plots:
        from rv_analysis.plots import write_plots

        d["plots"] = [str(p) for p in write_plots(rep, args.plots)]
    _emit(args, d, format_report(d) + ("\n  plots: " + ", ".join(d["plots"]) if d.get("plots") else ""))
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from rv_rig.run import BACKGROUND_NICE, run

    nice = BACKGROUND_NICE if args.background_nice is None else args.background_nice
    _writable_directory(args.bags, "--bags")  # found now, not by the recorder after the nodes have started
    return run(args.preset, args.program, args.fidelity, args.pacing, args.bags, args.seed, args.namespace, args.json,
               nice, rig_config=args.rig_config, settings=args.set)


def cmd_replay(args: argparse.Namespace) -> int:
    from rv_rig.replay import replay

    remap = {}
    for r in args.remap or []:
        if ":=" not in r:
            print(f"rv-rig replay: --remap takes OLD:=NEW, got {r!r}", file=sys.stderr)
            return 2
        old, new = r.split(":=", 1)
        remap[old] = new
    return replay(args.bag, args.rate, args.loop, args.start_offset, args.topics, remap, args.clock,
                  args.wait_for_subscribers, qos_mode=args.qos, qos_overrides=args.qos_overrides,
                  wait_timeout_s=args.wait_timeout)


def cmd_sweep(args: argparse.Namespace) -> int:
    from rv_rig.sweep.executors import DaskExecutor, ExecutorError, LocalExecutor
    from rv_rig.sweep.run import run_study
    from rv_rig.sweep.study import load_study

    study = load_study(args.study)  # every problem is reported here, before any case runs
    ex = DaskExecutor(args.scheduler, args.workers or 2) if args.executor == "dask" else LocalExecutor(args.workers)
    out = args.out or f"out/sweep_{study.name}"
    _writable_directory(out, "--out")
    try:
        s = run_study(study, out, ex, progress=not args.quiet)
    except ValueError as exc:
        print(f"rv-rig sweep: {exc}", file=sys.stderr)
        return 2
    except ExecutorError as exc:
        print(f"rv-rig sweep: {exc}", file=sys.stderr)
        return 1
    text = (Path(out) / "summary.md").read_text() + f"\ntable: {s['table']['csv']}, {s['table']['parquet']}\n" \
        f"plots: {', '.join(s['plots'])}"
    _emit(args, s, text)
    return 0 if not s["failed_cases"] else 1


def cmd_bag(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from rv_rig.bag import recover
    from rv_rig.qos import QosProfile, profile_from_offer

    if args.action == "recover":
        try:
            rep = recover(args.dir)
        except (FileNotFoundError, OSError) as exc:
            print(f"rv-rig bag recover: {exc}", file=sys.stderr)
            return 2
        _emit(args, rep.__dict__, f"recovered {rep.messages} messages in {len(rep.files)} file(s) of {rep.bag} "
                                  f"({rep.truncated_files} file(s) were cut short, {rep.rewritten_files} rewritten); "
                                  "metadata.yaml rebuilt")
        return 0
    from contextlib import closing

    from rv_analysis.bagreader import BagError, open_bag

    try:
        with closing(open_bag(args.dir)) as reader:
            info = {"duration_s": (reader.end_time - reader.start_time) * 1e-9, "messages": reader.message_count,
                    "topics": {c.topic: {"type": c.msgtype, "messages": c.msgcount, "offered_qos": [
                        asdict(profile_from_offer(q)) for q in getattr(c.ext, "offered_qos_profiles", None) or []]}
                               for c in reader.connections}}
    except BagError as exc:
        print(f"rv-rig bag info: {exc}", file=sys.stderr)
        return 2

    def offered(v: dict) -> str:
        descr = sorted({QosProfile(**q).describe() for q in v["offered_qos"]})
        return f"; offered {' | '.join(descr)}" if descr else "; no offered QoS recorded"

    _emit(args, info, f"{args.dir}: {info['messages']} messages, {info['duration_s']:.3f} s\n" + "\n".join(
        f"  {t}: {v['messages']} x {v['type']}{offered(v)}" for t, v in sorted(info["topics"].items())))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from rv_rig.bench import bench_core, bench_rig, format_core, format_rig

    if args.what == "core":
        res = bench_core()
        _emit(args, res, format_core(res))
    else:
        res = bench_rig()
        _emit(args, res, format_rig(res))
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from rv_rig import validate

    def progress(msg: str) -> None:
        if not args.json:
            print("  " + msg, file=sys.stderr)

    data = validate.run_all(progress)
    lines = [data["seed002_table4"]["study"]]
    lines += [f"  {r['component']:22s} model {r['model_hz']:8.4g} Hz  paper {r['paper_hz']:8.4g} Hz  "
              f"{'exact' if r['match'] else 'DIFFERENT'}" for r in data["seed002_table4"]["rows"]]
    s1 = data["seed001_table2"]
    lines += ["", s1["study"]] + [f"  mode {r['mode']}: model {r['model_hz']:9.1f} Hz (rotors held "
                                  f"{r['model_rotors_held_hz']:9.1f} Hz)   paper {r['paper_hz']:7d} Hz"
                                  for r in s1["rows"]] + ["  " + s1["note"]]
    s0 = data["seed000_sweeps"]
    lines += ["", s0["study"]]
    lp = f"below {s0['lowpass_hz']:g} Hz"
    for sw in s0["sweeps"]:
        unit = sw["slope_unit"].split("/")[-1].rstrip(")")
        lines.append(f"  {sw['error']} = " + " ".join(f"{x:g}" for x in sw["values"]) + f" {unit}")
        for band, name in (("lowpass", lp), ("full", "full band")):
            b = sw[band]
            lines.append(f"    {name:14s} p-p " + " ".join(f"{x:8.3f}" for x in b["pp_nm_per_arcmin"]) +
                         "   mean " + " ".join(f"{x:7.2f}" for x in b["mean_nm_per_arcmin"]))
        lines.append(f"    {'paper':14s} p-p " + " ".join(f"{x:8.2f}" for x in sw["paper_pp_nm_per_arcmin"]) +
                     "   mean " + " ".join(f"{x:7.2f}" for x in sw["paper_mean_nm_per_arcmin"]))
        b = sw["lowpass"]
        lines.append(f"    p-p slope {lp}: {b['pp_slope']:+.4g} +- {b['pp_slope_stderr']:.2g} {sw['slope_unit']} "
                     f"(over the range {b['pp_effect_over_range']:+.3g} Nm/arcmin, "
                     f"{b['pp_effect_percent_of_mean']:+.2g} % of K); mean {b['mean_effect_percent']:+.2g} %; "
                     f"full band {sw['full']['pp_slope']:+.4g}")
        lines.append(f"    paper: {sw['paper_pp_slope_from_its_table']:+.4g} {sw['slope_unit']} from its table "
                     f"({sw['paper_pp_slope_printed']} as printed): {sw['paper_finding']}; "
                     f"steps at the iteration limit: up to {sw['unconverged_steps_max']} of {sw['steps_per_case']}")
    r = s0["full_band_ripple"]
    lines.append(f"  Full band (nominal): the output torque's largest line is {r['line_hz']:.0f} Hz"
                 f"{(' (' + r['label'] + ')') if r['label'] else ''}, {r['torque_amplitude_nm']:.0f} N.m "
                 f"(p-p {r['torque_pp_nm']:.0f} N.m), next to mode {r['nearest_mode']} at "
                 f"{r['nearest_mode_hz']:.0f} Hz; the twist swings {r['twist_pp_arcmin']:.2f} arcmin p-p about "
                 f"{r['twist_mean_arcmin']:.2f}, so eq. (8) sample by sample is the vibration, not a stiffness.")
    lines.append("  " + s0["note"])
    h = data["rv40e_hysteresis"]
    lines += ["", h["study"], f"  torsional rigidity {h['rigidity_nm_per_arcmin']:.2f} Nm/arcmin (class 100-130), "
              f"lost motion {h['lost_motion_arcmin']:.3f} arcmin (class 0.3-0.6): "
              f"{'in class' if h['in_class'] else 'OUT OF CLASS'}"]
    te = data["seed002_te_peaks"]
    lines += ["", te["study"]]
    for c in te["cases"]:
        lines.append(f"  {c['case']}: TE p-p {c['te_peak_to_peak_arcsec']:.3f} arcsec over "
                     f"{c['te_window_s'][0]:.3f}-{c['te_window_s'][1]:.3f} s (steady load); peaks " + ", ".join(
            f"{p['hz']:.1f} Hz{(' ' + p['label']) if p['label'] else ''}" for p in c["peaks"][:8]))
    lines.append("  Table 4: " + ", ".join(f"{k.removesuffix('_hz')} {v:g} Hz" for k, v in te["table4_hz"].items()))
    lines.append("  " + te["note"])
    v = data["seed001_vibration"]
    lines += ["", v["study"]]
    lines += [f"  zeta {r['damping_ratio']:.2f} {r['input_rpm']:5d} rpm: RMS {r['rms_m_s2']:.4g} m/s^2, peak "
              f"{r['peak_g']:.3g} g (Table 5: {r['paper_peak_g']:g} g)" for r in v["rows"]]
    lines.append(f"  RMS rises 500 < 800 < 1000 rpm: {v['rms_rises_with_speed_500_800_1000']}; higher damping lowers "
                 f"it: {v['higher_damping_lowers_rms']}")
    lines.append("  " + v["note"])
    _emit(args, data, "\n".join(lines))
    return 0


FIDELITIES = ["torsional", "bending_torsional"]
NAMESPACE_HELP = ("ROS namespace of a bag's block topics (default: the one they are under; /rv unless the run "
                  "set another)")
FIDELITY_HELP = ("torsional: rotations only (seed 001); bending_torsional: adds the translations of sun, cranks, "
                 "discs, carrier and housing (seed 000) (default torsional)")


def build_parser() -> argparse.ArgumentParser:
    from rv_sim_node import __version__

    p = _Parser(prog="rv-rig", description="Virtual test rig for RV precision reducers.")
    p.add_argument("--version", action="version", version=f"rv-rig {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def add(name: str, fn: Callable[[argparse.Namespace], int], help_: str) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help_, description=help_)
        sp.add_argument("--json", action="store_true", help="print JSON instead of a report")
        sp.set_defaults(fn=fn)
        return sp

    sp = add("presets", cmd_presets, "list the shipped reducer presets")
    sp.add_argument("--fields", nargs="?", const="reducer", choices=FIELD_FILES, default=None,
                    help="instead, every field of a reducer file (the reference for writing one: a preset's file, "
                         "rv_sim_node/presets/NAME.yaml, is a template), or with 'rig' of a rig config "
                         "(examples/rig_config.yaml): its section, SI unit and the names that take it in a customary "
                         "unit, default or required, allowed range and meaning")
    sp = add("kinematics", cmd_kinematics, "exact ratio and characteristic frequencies of a preset")
    sp.add_argument("preset", help="preset name or YAML file")
    sp.add_argument("--input-rpm", type=float, default=1215.0, help="input speed, rpm (default 1215)")
    sp = add("modes", cmd_modes, "natural frequencies, mode shapes and energy shares at mean mesh stiffness")
    sp.add_argument("preset", help="preset name or YAML file")
    sp.add_argument("--fidelity", choices=FIDELITIES, default="torsional", help=FIDELITY_HELP)
    sp.add_argument("--load-nm", type=float, default=None, help="static load for the contact state (default rated)")
    sp.add_argument("--count", type=_positive_int, default=12, help="how many modes to print")
    sp.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=SET_HELP)
    sp = add("statics", cmd_statics, "the static torque-twist curve with the input locked: torsional rigidity, lost "
                                     "motion, twist at rated torque (the catalogue figures)")
    sp.add_argument("preset", help="preset name or YAML file")
    sp.add_argument("--fidelity", choices=FIDELITIES, default="torsional", help=FIDELITY_HELP)
    sp.add_argument("--points", type=int, default=21,
                    help="torques on the curve, -rated to +rated evenly (default 21), and the lost-motion band's ends")
    sp.add_argument("--band", type=float, default=0.03,
                    help="lost motion's torque band, a fraction of rated torque (default 0.03: +-3 %%)")
    sp.add_argument("--output-position-deg", type=float, default=None,
                    help="take the curve at this output position (deg from the nominal configuration, the input "
                         "locked at ratio x it), each mesh at its stiffness there; default: every mesh at its mean "
                         "stiffness")
    sp.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=SET_HELP)
    sp = add("programs", cmd_programs, "list the shipped test programs")
    sp.add_argument("--steps", action="store_true",
                    help="list the step kinds a program may use, with their parameters, instead")
    sp = add("run", cmd_run, "the main job: sim node + analysis node + recorder over ROS 2 (private domain, localhost "
                             "only), live figures, MCAP bag under bags/")
    sp.add_argument("preset", nargs="?", default="seed002_rv", help="preset name or YAML file (default seed002_rv)")
    sp.add_argument("--program", default="seed002_run",
                    help="test program name or YAML file (default seed002_run; rv-rig programs lists them)")
    sp.add_argument("--fidelity", choices=FIDELITIES, default="torsional", help=FIDELITY_HELP)
    sp.add_argument("--pacing", choices=["realtime", "fast"], default="realtime",
                    help="realtime: sim time follows the wall clock, as on the real rig; fast: as fast as the sim "
                         "goes, publishing /clock, the analysis on use_sim_time (default realtime)")
    sp.add_argument("--bags", default="bags", help="directory for the bag (default bags/)")
    sp.add_argument("--rig-config", default=None, help="rig YAML (drive, load, sensors: their rates, resolutions, "
                                                       "noise; see examples/rig_config.yaml)")
    sp.add_argument("--seed", type=_noise_seed, default=None, help="sensor noise seed (default 0, or the rig config's)")
    sp.add_argument("--namespace", type=_topic_namespace, default="/rv",
                    help="ROS namespace of the rig's topics (default /rv)")
    sp.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=SET_HELP)
    sp.add_argument("--background-nice", type=_nice_increment, default=None,
                    help="how much lower (nice, 0-19) the recorder's and the analysis node's CPU priority is than the "
                         "sim node's, so that the sim's realtime periods come first on a busy host (default 10; 0: "
                         "the same)")
    sp = add("simulate", cmd_simulate, "run a test program on the virtual rig (sensor streams: npz or Parquet "
                                       "tables), or a plain constant-speed, constant-load case (model time "
                                       "series: npz or Parquet)")
    sp.add_argument("preset", help="preset name or YAML file")
    sp.add_argument("--program", default=None, help="test program name or YAML file (rig with sensors)")
    sp.add_argument("--variant", type=int, default=None, help="index of the program's reducer variant")
    sp.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=SET_HELP)
    sp.add_argument("--seed", type=_noise_seed, default=None, help="sensor noise seed (default 0, or the rig config's)")
    sp.add_argument("--rig-config", default=None, help="rig YAML (drive, load, sensors; see examples/rig_config.yaml)")
    sp.add_argument("--input-rpm", type=float, default=1215.0,
                    help="input speed of the constant-speed case, rpm (default 1215)")
    sp.add_argument("--load-nm", type=float, default=None, help="braking load at the output (default rated)")
    sp.add_argument("--duration", type=float, default=None, help="simulated seconds (default 1, or the program)")
    sp.add_argument("--output-rate", type=float, default=10000.0, help="samples per second written (default 10000)")
    sp.add_argument("--fidelity", choices=FIDELITIES, default="torsional", help=FIDELITY_HELP)
    sp.add_argument("--resolve-hz", type=float, default=None,
                    help="highest frequency resolved by the step (default 2000 torsional, 5000 bending-torsional)")
    sp.add_argument("--out", required=True, help="output: .npz; a program also a directory (no suffix) of one "
                                                 "Parquet table per sensor stream; a constant case also .parquet (one "
                                                 "table, a column per series, DOF and element figure); units in the "
                                                 "Parquet field metadata")
    sp.add_argument("--quiet", action="store_true", help="no progress output")
    sp = add("sweep", cmd_sweep, "a tolerance or operating-point study (grid or Monte Carlo over the reducer's "
                                 "parameters, speed and load) on a process pool or a Dask cluster; resumable")
    from rv_rig.studies import shipped_studies

    sp.add_argument("study", help=f"study YAML file, or a shipped study's name ({', '.join(shipped_studies())})")
    sp.add_argument("--executor", choices=["local", "dask"], default="local",
                    help="local: a process pool on this machine; dask: a Dask cluster (default local)")
    sp.add_argument("--workers", type=_positive_int, default=None, help="processes (default: the cores; dask: 2)")
    sp.add_argument("--scheduler", default=None, help="dask scheduler address (default: a LocalCluster)")
    sp.add_argument("--out", default=None, help="output directory (default out/sweep_<study>)")
    sp.add_argument("--quiet", action="store_true", help="no progress output")
    sp = add("compare", cmd_compare, "the same analysis on two runs (e.g. simulated vs real rig data): metrics table, "
                                     "overlay plots, report")
    sp.add_argument("a", help="run A: bag directory / .mcap / .db3, run file (.npz) or directory of Parquet stream "
                              "tables, or a rig's CSV or Parquet export (with --mapping)")
    sp.add_argument("b", help="run B, the same kinds")
    sp.add_argument("--mapping", default=None, help="mapping YAML for CSV or Parquet rig exports")
    sp.add_argument("--namespace", default=None, help=NAMESPACE_HELP)
    sp.add_argument("--preset", default=None,
                    help="the reducer (default: the preset in the sources' recorded context, if any)")
    sp.add_argument("--ratio", type=_positive_finite, default=None,
                    help="reduction ratio (when the sources do not say)")
    sp.add_argument("--rated-torque-nm", type=_positive_finite, default=None,
                    help="rated torque (when the sources do not say)")
    sp.add_argument("--window-a", type=_seconds_from_first_sample, nargs=2, default=None, metavar=("START", "END"),
                    help="window of A, s from its first sample")
    sp.add_argument("--window-b", type=_seconds_from_first_sample, nargs=2, default=None, metavar=("START", "END"),
                    help="window of B, s from its first sample")
    sp.add_argument("--format", choices=["md", "html"], default="md", help="report format (default md)")
    sp.add_argument("--out", required=True, help="report directory")
    sp = add("bag", cmd_bag, "bag tools: info (topics, counts), recover (rebuild a bag whose recorder was killed)")
    sp.add_argument("action", choices=["info", "recover"], help="info or recover")
    sp.add_argument("dir", help="bag directory")
    sp = add("replay", cmd_replay, "publish a bag with its original timing and QoS (SIGUSR1 pauses/resumes)")
    sp.add_argument("bag", help="bag directory or .mcap file")
    sp.add_argument("--rate", type=float, default=1.0, help="time scale (2 = twice as fast)")
    sp.add_argument("--loop", action="store_true", help="start over at the end, until interrupted")
    sp.add_argument("--start-offset", type=float, default=0.0, help="seconds into the bag")
    sp.add_argument("--topics", nargs="+", default=None, help="only these topics")
    sp.add_argument("--remap", nargs="+", default=None, help="OLD:=NEW topic remappings")
    sp.add_argument("--clock", action="store_true", help="publish /clock from the bag's time")
    sp.add_argument("--qos", choices=QOS_MODES, default="recorded",
                    help="recorded: each topic with the QoS its publishers offered when it was recorded, where they "
                         "agreed (else the contract's); contract: the interface contract's (default: recorded)")
    sp.add_argument("--qos-overrides", default=None, metavar="FILE",
                    help="YAML of per-topic QoS, as ros2 bag play's --qos-profile-overrides-path: {topic: {history, "
                         "depth, reliability, durability}}, topics named as in the bag")
    sp.add_argument("--wait-for-subscribers", type=int, default=0, help="wait (--wait-timeout at most) for this "
                    "many subscribers on every topic before the first message")
    sp.add_argument("--wait-timeout", type=float, default=WAIT_FOR_SUBSCRIBERS_S, metavar="S",
                    help=f"how long --wait-for-subscribers waits before it publishes anyway, saying so (default "
                         f"{WAIT_FOR_SUBSCRIBERS_S:g} s)")
    sp = add("analyze", cmd_analyze, "all figures of a recorded run: a rosbag2 bag (MCAP or sqlite3) carrying the "
                                     "contract's block topics, or a file written by rv-rig simulate --program")
    sp.add_argument("source", help="bag directory / .mcap / .db3, run file (.npz) or directory of Parquet stream "
                                   "tables, or a rig's CSV or Parquet export (with --mapping)")
    sp.add_argument("--preset", default=None, help="the reducer (ratio, rating, teeth for peak labels; default: "
                                                   "the preset in the source's recorded context, if any)")
    sp.add_argument("--mapping", default=None, help="mapping YAML for a CSV or Parquet rig export")
    sp.add_argument("--namespace", default=None, help=NAMESPACE_HELP)
    sp.add_argument("--t-start", type=_seconds_from_first_sample, default=0.0,
                    help="start of the window, s from the first sample")
    sp.add_argument("--t-end", type=_seconds_from_first_sample, default=None,
                    help="end of the window, s from the first sample")
    sp.add_argument("--ratio", type=_positive_finite, default=None,
                    help="reduction ratio (when the source does not say)")
    sp.add_argument("--rated-torque-nm", type=_positive_finite, default=None,
                    help="rated torque (when the source does not say)")
    sp.add_argument("--plots", default=None, help="directory for PNG plots")
    sp = add("bench", cmd_bench, "speed benchmarks (core: the dynamics kernel against solve_ivp; rig: the whole "
                                 "rig with its sensors)")
    sp.add_argument("what", nargs="?", default="core", choices=["core", "rig"], help="core (default) or rig")
    add("validate", cmd_validate, "reproduce the seeds' studies and print model and paper side by side")
    return p


def main(argv: list[str] | None = None) -> int:
    from rv_sim_node.params import ParameterError

    from rv_sim_node.dynamics import SimulationDiverged
    from rv_sim_node.dynamics.linearize import StaticSolveError

    args = build_parser().parse_args(argv)
    try:
        return args.fn(args)
    except ParameterError as exc:
        print(f"rv-rig: {exc}", file=sys.stderr)
        return 2
    except StaticSolveError as exc:
        print(f"rv-rig {args.command}: {exc}; is the load within what the reducer can carry?", file=sys.stderr)
        return 1
    except SimulationDiverged as exc:
        print(f"rv-rig {args.command}: {exc}", file=sys.stderr)
        return 1
    except SourceError as exc:  # a source or an output place a command cannot take, found before its work
        print(f"rv-rig {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: no traceback; the files a command writes are whole or not there
        print(f"rv-rig {args.command}: interrupted{INTERRUPTED_NOTES.get(args.command, '')}", file=sys.stderr)
        return 130


# what an interrupted command leaves, where it is more than nothing
INTERRUPTED_NOTES = {"sweep": " (the cases finished so far are kept: the same command resumes from them)"}


if __name__ == "__main__":
    sys.exit(main())
