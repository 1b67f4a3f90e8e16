"""`rv-rig run`: the main job. The sim node, the analysis node and a recorder in separate processes on a private
ROS domain (discovery on localhost only), a live table of the figures, an MCAP bag under bags/, a summary."""

from __future__ import annotations

import json
import math
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from rv_analysis.figures import ReducerInfo


def bag_label(preset: str) -> str:
    """The reducer's part of a run's bag name: the preset's name, or a reducer file's stem ('/work/my_rv.yaml' ->
    'my_rv'; the whole path made the bag's directory that path plus a suffix, beside the file and outside --bags),
    with anything but letters, digits, '-' and '_' made '_'."""
    name = Path(preset).stem if preset.lower().endswith((".yaml", ".yml")) or os.sep in preset else preset
    return re.sub(r"[^A-Za-z0-9_-]", "_", name) or "reducer"


def ros_env(domain_id: int | None = None) -> dict[str, str]:
    """The environment of every process of a run: DDS discovery on loopback only, on a private domain."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if domain_id is None:
        domain_id = int(env.get("ROS_DOMAIN_ID", "0")) or random.randint(101, 199)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    return env


def _stderr_fd() -> int | None:
    """This process's stderr as a file descriptor for the child processes' stdout (None, their own stdout, where
    stderr is no file: e.g. in a notebook)."""
    try:
        return sys.stderr.fileno()
    except (AttributeError, ValueError, OSError):
        return None


# How much lower the recorder's and the analysis node's CPU priority (nice) is than the sim node's: on a busy host
# (the three nodes and this process share two cores here) the sim's 1 ms periods then come first, as a rig
# controller's realtime loop does, and the others catch up in its idle time from their queues. Measured on
# seed002_run (2026-12-21, bench/bench_priorities.py and by hand), 10 runs each way by turns: a period's work p99
# 1.05-1.93 ms, 0-9 overruns at +10, against 1.70-4.72 ms, 0-129 overruns at the same priority; every sample received
# either way.
BACKGROUND_NICE = 10
# after a SIGINT, how long the nodes have to end by themselves (a terminal's Ctrl-C reaches them too) before they are
# sent one from here, s
INTERRUPT_GRACE_S = 2.0
MAX_NICE = 19
# a bag of up to this many bytes is analysed whole at the run's end (the figures a 1 s live window cannot hold: a
# hysteresis cycle, an output revolution's TE): ~80 ms per MiB here (rv40e_class's 8 s hysteresis run: 5.2 MiB in
# 0.42 s); a larger one (a 30 min temperature rise) is left to `rv-rig analyze BAG`, named in the summary
WHOLE_RUN_MAX_BYTES = 256 * 2 ** 20
# the whole run's figures the summary prints where they are valid, labelled as `rv-rig compare` labels them
# (rv_analysis.compare.METRICS)
WHOLE_RUN_FIGURES = {("stiffness", "mean_nm_per_arcmin"), ("hysteresis", "rigidity_nm_per_arcmin"),
                     ("hysteresis", "lost_motion_arcmin"), ("hysteresis", "hysteresis_loss_arcmin"),
                     ("lost_motion", "lost_motion_max_arcmin"), ("te", "peak_to_peak_arcsec"), ("vibration", "rms_g"),
                     ("efficiency", "efficiency")}


def lower_priority(pid: int, increment: int) -> int | None:
    """Raise process pid's nice value by increment (at most to 19), as an unprivileged user may; returns its new
    nice value, or None where the platform has no priorities or refuses (the run then goes on without)."""
    if increment <= 0 or not hasattr(os, "setpriority"):
        return None
    try:
        new = min(MAX_NICE, os.getpriority(os.PRIO_PROCESS, pid) + increment)
        os.setpriority(os.PRIO_PROCESS, pid, new)
        return new
    except OSError:
        return None


def _params(**kw) -> list[str]:
    out = ["--ros-args"]
    for k, v in kw.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        elif isinstance(v, (list, tuple)):
            v = "[" + ",".join(str(x) for x in v) + "]"
        elif v == "":
            v = "''"  # an empty string value must be quoted on the ROS command line
        out += ["-p", f"{k}:={v}"]
    return out


def run(preset: str, program: str, fidelity: str, pacing: str, bag_dir: str, seed: int | None, namespace: str,
        json_out: bool, background_nice: int = BACKGROUND_NICE, rig_config: str | None = None,
        settings: list[str] | None = None) -> int:
    """Run the main job; seed: the sensors' noise seed (None: the rig config's, default 0); rig_config: a rig YAML
    (drive, load, sensors; None: the defaults); background_nice: the niceness the recorder and the analysis node
    get above the sim node's (0: the same priority); settings: reducer fields changed for the run ('section.key=value',
    sweep.study.apply_settings; the sim node then loads the changed reducer from a file beside the run's summary).
    Returns the exit code (0: every node ended cleanly, the bag reads back, nothing lost)."""
    if not 0 <= background_nice <= MAX_NICE:
        raise ValueError(f"background_nice = {background_nice}: must be 0-{MAX_NICE}")
    from rv_rig.reducer_info import reducer_info
    from rv_sim_node.params import load_reducer
    from rv_sim_node.rig import load_program
    from rv_sim_node.rig.program import segments

    from rv_sim_node.rig.config import default_rig_config, load_rig_config

    red = load_reducer(preset)
    if settings:
        from rv_rig.sweep.study import apply_settings

        red = apply_settings(red, settings)
    prog = load_program(program)
    # loaded here as the sim node will load it, so that a bad file fails before any node starts and the bag's
    # context records the sensors the run has
    rig_cfg = default_rig_config(red, load_rig_config(rig_config, red) if rig_config else None, seed=seed)
    rig_config_path = str(Path(rig_config).resolve()) if rig_config else ""  # absolute, as the bag context keeps it
    info = reducer_info(red)
    env = ros_env()
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    bag = Path(bag_dir) / f"{bag_label(preset)}_{prog.name}_{stamp}"
    summary_file = Path(tempfile.mkdtemp(prefix="rv-rig-run-")) / "analysis.json"
    py = sys.executable
    log = sys.stderr
    out = _stderr_fd()  # the nodes' own prints go with the live table, so that stdout holds the summary alone
    changed = f" with {', '.join(settings)}" if settings else ""
    print(f"rv-rig run: {prog.name} on {preset}{changed} ({fidelity}, {pacing}), ROS_DOMAIN_ID "
          f"{env['ROS_DOMAIN_ID']} (localhost only), bag {bag}", file=log)
    import dataclasses

    from rv_sim_node import __version__

    reducer_fields = dataclasses.asdict(red)
    reducer_file = preset
    if settings:  # the changed reducer as a file the sim node loads (its fields in SI, as asdict gives them)
        import yaml

        reducer_file = str(summary_file.parent / "reducer.yaml")
        Path(reducer_file).write_text(yaml.safe_dump(reducer_fields, sort_keys=False), encoding="utf-8")
    context = {"preset": preset, "settings": list(settings or []), "reducer": reducer_fields,
               "program": prog.name,
               "program_steps": [s.describe() for s in prog.steps], "fidelity": fidelity, "pacing": pacing,
               "seed": rig_cfg.seed, "sensors": dataclasses.asdict(rig_cfg.sensors),
               "rig_config": rig_config_path,
               "rv_rig_version": __version__, "namespace": namespace}
    context_file = summary_file.parent / "context.json"
    context_file.write_text(json.dumps(context, default=str, indent=1))
    # Ctrl-C (SIGINT to the whole process group) or a SIGTERM to this process: the nodes stop as at the program's
    # end, the bag closes and the summary says what was recorded (a default SIGTERM would orphan the nodes). Set
    # before the nodes start, so that they start with SIGINT's default action, not an ignored SIGINT this process
    # may have inherited (a shell's background job), which they would keep until their own handlers are set.
    interrupted: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: interrupted.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    procs = {
        "recorder": subprocess.Popen([py, "-m", "rv_rig.recorder", *_params(
            output=str(bag), namespace=namespace, context_file=str(context_file))], env=env, stdout=out),
        "analysis": subprocess.Popen([py, "-m", "rv_analysis.node", *_params(
            namespace=namespace, ratio=info.ratio, rated_torque_nm=info.rated_torque_nm,
            teeth=list(info.teeth), summary_file=str(summary_file),
            use_sim_time=(pacing == "fast"))], env=env, stdout=out),
    }
    niced = {name: lower_priority(p.pid, background_nice) for name, p in procs.items()}
    if background_nice:
        print("rv-rig run: recorder and analysis node at " + (
            ", ".join(f"nice {n}" for n in sorted(set(v for v in niced.values() if v is not None))) or
            "their own priority (this host refused a lower one)") + ", the sim node at this process's", file=log)
    # the sim starts its program once the recorder and the analysis are subscribed to every block topic
    procs["sim"] = subprocess.Popen([py, "-m", "rv_sim_node.node", *_params(
        preset=reducer_file, program=program, fidelity=fidelity, pacing=pacing, seed=rig_cfg.seed, namespace=namespace,
        rig_config=rig_config_path, exit_when_done=True,
        wait_for_subscribers=2)], env=env, stdout=out)
    code = 1
    sim_health: dict[str, str] = {}
    stopped: set[str] = set()  # the nodes sent a SIGINT from here
    try:
        _sleep_unless(0.5, interrupted)
        for name in ("recorder", "analysis"):
            if procs[name].poll() is not None and not interrupted:
                raise RuntimeError(f"the {name} exited at start (code {procs[name].returncode}): "
                                   "see its messages above")
        if not interrupted:
            code, sim_health = _watch(procs, namespace, env, segments(prog, info.rated_torque_nm, info.ratio),
                                      log, interrupted)
        if interrupted:
            print(f"rv-rig run: interrupted ({signal.Signals(interrupted[0]).name}): stopping the nodes; the bag "
                  f"keeps what was recorded", file=log)
            # a terminal's Ctrl-C reached the nodes too: a second SIGINT while one exits could kill it outright (a
            # SIGTERM is this process's alone)
            _stop(procs, procs, stopped, grace_s=INTERRUPT_GRACE_S if interrupted[0] == signal.SIGINT else 0.0)
    except RuntimeError as exc:
        print(f"rv-rig run: {exc}", file=log)
        _stop(procs, procs, stopped)
        code = 1
    finally:
        _stop(procs, ("analysis", "recorder"), stopped)  # the sim ends by itself at its program's end (exit_when_done)
        for p in procs.values():
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if interrupted:
        code = procs["sim"].returncode if procs["sim"].returncode is not None else code
    rc = _summary(bag, summary_file, code, json_out,
                  {name: procs[name].returncode for name in ("analysis", "recorder")}, sim_health,
                  interrupted=signal.Signals(interrupted[0]).name if interrupted else None,
                  whole_run=(namespace, info))
    return 128 + interrupted[0] if interrupted else rc


def _stop(procs: dict[str, subprocess.Popen], names: Iterable[str], stopped: set[str], grace_s: float = 0.0
          ) -> None:
    """SIGINT each of the named processes still running grace_s from now, unless `stopped` says it has had one from
    here already (a second SIGINT while a node exits can kill it with SIGINT's default action); adds them to it."""
    names = list(names)
    end = time.monotonic() + grace_s
    while time.monotonic() < end and any(procs[n].poll() is None for n in names):
        time.sleep(0.05)
    for n in names:
        if procs[n].poll() is None and n not in stopped:
            procs[n].send_signal(signal.SIGINT)
            stopped.add(n)


def _sleep_unless(seconds: float, interrupted: list[int]) -> None:
    """time.sleep(seconds), cut short once `interrupted` holds a signal."""
    end = time.monotonic() + seconds
    while not interrupted and time.monotonic() < end:
        time.sleep(min(0.05, max(0.0, end - time.monotonic())))


def _watch(procs: dict[str, subprocess.Popen], namespace: str, env: dict[str, str], segs: list, log: TextIO,
           interrupted: list[int]) -> tuple[int | None, dict[str, str]]:
    """Print a live table from <ns>/figures until the sim node exits (rclpy in this process too, same domain), or
    until `interrupted` holds a signal (rclpy's own handlers are not installed); each row names the program step its
    window ends in (segs: the program's segments). Returns the sim's exit code (None if it still runs) and its last
    /diagnostics values (overruns, lag, a period's work: its own account of its schedule)."""
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.signals import SignalHandlerOptions

    from rv_msgs_py.codec import diagnostics_to_figures
    from rv_msgs_py.contract import TOPICS, qos_figures, topic
    from rv_sim_node.rig.program import step_at

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("rv_rig_run")
    state: dict = {"fig": {}, "sim": {}}

    def on_fig(msg: DiagnosticArray) -> None:
        state["fig"] = diagnostics_to_figures(msg)

    starts: dict[int, float] = {}  # the program steps' starts (s of sim time) by index, as the sim reports them

    def on_diag(msg: DiagnosticArray) -> None:
        state["sim"] = _sim_status(msg) or state["sim"]
        try:
            starts[int(state["sim"]["program_step_index"])] = float(state["sim"]["program_step_start_s"])
        except (KeyError, ValueError):  # a sim without them, or before its program
            pass

    node.create_subscription(DiagnosticArray, topic(namespace, TOPICS["figures"]), on_fig, qos_figures())
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos_figures())
    header = f"{'sim t [s]':>10} {'step':28s} {'K mean':>9} {'K p-p':>8} {'TE p-p':>9} {'acc RMS':>9} {'ISO':>3} " \
             f"{'effic.':>7} {'case':>6} {'rise':>6} {'overruns':>8}"
    print(header, file=log)
    print(f"{'':10} {'':28s} {'Nm/amin':>9} {'Nm/amin':>8} {'arcsec':>9} {'g':>9} {'':>3} {'':>7} {'C':>6} "
          f"{'K/min':>6}", file=log)
    last = 0.0
    origin: list[float] = []

    def t_origin(d: dict[str, str]) -> float:
        try:
            t0 = float(d.get("t_start_s", "nan"))
        except ValueError:
            return 0.0
        if not origin and t0 == t0:
            origin.append(t0)
        return origin[0] if origin else 0.0
    ended: list[float] = []
    try:
        # until the sim ends, and 2 s more for the analysis's last figures
        while not interrupted:
            if procs["sim"].poll() is not None:
                if not ended:
                    ended.append(time.monotonic())
                elif time.monotonic() - ended[0] > 2.0:
                    break
            rclpy.spin_once(node, timeout_sec=0.05)
            window_end = state["fig"].get("stiffness", {}).get("t_end_s") if state["fig"] else None
            if time.monotonic() - last >= 0.25 and window_end is not None and window_end != state.get("shown"):
                state["shown"] = window_end  # one row per new analysis window
                last = time.monotonic()
                f, s = state["fig"], state["sim"]
                st = f.get("stiffness", {})
                te = f.get("te", {})
                vib = f.get("vibration", {})
                eff = f.get("efficiency", {})
                thermal = f.get("thermal", {})

                def num(d: dict[str, str], k: str) -> float:
                    try:
                        return float(d.get(k, "nan"))
                    except ValueError:
                        return float("nan")
                t_prog = num(st, 't_end_s') - t_origin(st)  # the window's end, s from the program's start
                # a difference of two ROS-time stamps (1.8e9 s, each rounded to 0.24 us): within a microsecond
                step = step_at(segs, t_prog, tol_s=1e-6, starts=starts) if t_prog == t_prog else None
                print(f"{t_prog:10.3f} {_step_text(step, s):28.28s} "
                      f"{_cell(num(st, 'mean_nm_per_arcmin'), 9, 2)} "
                      f"{_cell(num(st, 'peak_to_peak_nm_per_arcmin'), 8, 3)} "
                      f"{_cell(num(te, 'peak_to_peak_arcsec'), 9, 3)} {_cell(num(vib, 'rms_g'), 9, 4)} "
                      f"{vib.get('iso_zone', '').strip(chr(39)):>3} {_cell(num(eff, 'efficiency'), 7, 4)} "
                      # the case now (the thermal window's fitted end) and how fast it warms, where that is known
                      f"{_cell(num(thermal, 'case_temperature_end_c'), 6, 2)} "
                      f"{_cell(num(thermal, 'rise_rate_end_k_per_min'), 6, 3)} {s.get('overruns', ''):>8}", file=log)
        return procs["sim"].poll(), state["sim"]
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _sim_status(arr: object) -> dict[str, str]:
    """The values of the rv_sim_node status in a DiagnosticArray (rclpy's or a rosbags one: the same attributes),
    {} if it has none."""
    for st in arr.status:
        if st.name == "rv_sim_node":
            return {kv.key: kv.value for kv in st.values}
    return {}


def _last_sim_status(reader: object) -> dict[str, str]:
    """The values of the last rv_sim_node status on /diagnostics in an open rosbags Reader ({} if none)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    last: dict[str, str] = {}
    conns = [c for c in reader.connections if c.topic == "/diagnostics"]
    if not conns:  # rosbags reads every connection when given none
        return last
    for conn, _t, raw in reader.messages(connections=conns):
        last = _sim_status(store.deserialize_cdr(raw, conn.msgtype)) or last
    return last


SIM_SCHEDULE_KEYS = ("overruns", "max_lag_s", "period_work_p50_s", "period_work_p99_s", "period_work_max_s")


def _sim_schedule(values: dict[str, str]) -> dict[str, float] | None:
    """The sim's schedule figures from its /diagnostics values (overruns, s), or None where it sent none."""
    try:
        out: dict[str, float] = {k: float(values[k]) for k in SIM_SCHEDULE_KEYS}
    except (KeyError, ValueError):
        return None
    out["overruns"] = int(out["overruns"])
    return out


def _step_text(step: object | None, sim: dict[str, str]) -> str:
    """A live row's step (a program Step or None): its description; a settling step while the sim's /diagnostics
    say how its judgement stands: the thermometer's fitted slope over the limit, K/h."""
    if step is None:
        return ""
    if getattr(step, "kind", "") == "hold_until_settled" and "settling_rate_k_per_h" in sim:
        try:
            rate, limit = float(sim["settling_rate_k_per_h"]), float(sim["settling_limit_k_per_h"])
            window_s = float(sim["settling_window_s"])
        except (KeyError, ValueError):
            return step.describe()
        if not math.isfinite(rate):
            return f"settling: first {window_s:g} s window"
        return f"settling {rate:.0f} / {limit:g} K/h" if abs(rate) >= 100.0 else f"settling {rate:.3g} / {limit:g} K/h"
    return step.describe()


def _cell(value: float, width: int, decimals: int) -> str:
    """A live figure in its column, or "-" while the analysis has none yet (e.g. TE before its window is long
    enough): not "nan", which reads as a fault."""
    return f"{value:{width}.{decimals}f}" if math.isfinite(value) else f"{'-':>{width}}"


def _settling_text(thermal: dict) -> str:
    """Where the thermal figures' fit puts the case's steady temperature, or "" without one."""
    t_inf, tau = thermal.get("steady_temperature_c"), thermal.get("time_constant_s")
    if t_inf is None or tau is None or not (math.isfinite(t_inf) and math.isfinite(tau)):
        return ""
    return f" (settling toward {t_inf:.2f} C, time constant {tau:.0f} s)"


def _figure_text(figures: dict, family: str, key: str, label: str, value_text: str) -> str:
    """One figure of the analysis node's summary as "label value" (value_text formats the value), or "label n/a"
    with why it is not there: the family is missing (no such stream), or its figure is null (an invalid window: a
    hysteresis cycle below the dynamic stiffness's load floor, a run with no steady load for its TE)."""
    r = figures.get(family)
    if r is None:
        return f"{label} n/a (no {family} figures)"
    v = r.get(key)
    if v is None or not math.isfinite(v):
        return f"{label} n/a ({r.get('reason') or 'no valid samples'})"
    return f"{label} {value_text.format(v)}"


def _whole_run(bag: Path, namespace: str, info: ReducerInfo) -> tuple[dict | None, str]:
    """The batch figures over the whole bag, as `rv-rig analyze` gives them (analyze's to_dict), or None and why
    not: a bag over WHOLE_RUN_MAX_BYTES, or one that holds no block streams to analyse."""
    from rv_analysis.bagreader import BagError, blocks_from_bag
    from rv_analysis.figures import analyze

    size = sum(f.stat().st_size for f in bag.glob("*.mcap"))
    if size > WHOLE_RUN_MAX_BYTES:
        return None, (f"{size / 2 ** 20:.0f} MiB of samples, more than the {WHOLE_RUN_MAX_BYTES / 2 ** 20:.0f} MiB "
                      f"analysed here: `rv-rig analyze {bag}`")
    try:
        return analyze(blocks_from_bag(bag, namespace), info).to_dict(), ""
    except (BagError, ValueError) as exc:
        return None, f"not analysed ({exc})"


def _whole_run_text(figures: dict) -> str:
    """The valid ones of WHOLE_RUN_FIGURES, "label value unit" each, in compare's order."""
    from rv_analysis.compare import METRICS

    said = []
    for family, key, label, unit in METRICS:
        r = figures.get(family) or {}
        v = r.get(key)
        if (family, key) in WHOLE_RUN_FIGURES and r.get("valid") and isinstance(v, (int, float)) \
                and math.isfinite(v):
            said.append(f"{label} {v:.5g}" + (f" {unit}" if unit else ""))
    return ", ".join(said) or "no valid figures"


def _summary(bag: Path, summary_file: Path, code: int | None, json_out: bool, exit_codes: dict[str, int | None],
             sim_health: dict[str, str] | None = None, interrupted: str | None = None,
             whole_run: tuple[str, ReducerInfo] | None = None) -> int:
    """Print the bag's topics, the sim's account of its schedule (sim_health: its last /diagnostics values), the
    analysis's counts and last figures and, given whole_run = (namespace, reducer info), the figures over the whole
    bag (_whole_run); 0 only if the sim, the analysis and the recorder all ended cleanly, the bag reads back and no
    sample was lost. interrupted: the signal's name that cut the run short, if one did."""
    counts = {}
    recorded_health: dict[str, str] = {}
    try:
        from rosbags.rosbag2 import Reader

        with Reader(bag) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            recorded_health = _last_sim_status(reader)
    except Exception as exc:  # noqa: BLE001 - reported, not raised: the summary still prints
        counts = {"error": str(exc)}
    analysis = {}
    if summary_file.exists():
        analysis = json.loads(summary_file.read_text())
    lost = sum(c["missing"] for c in (analysis.get("counts") or {}).values())
    failures = [f"the {name} exited with code {rc}" for name, rc in exit_codes.items() if rc != 0]
    if code != 0:
        failures.insert(0, f"the sim exited with code {code}")
    if interrupted:
        failures.insert(0, f"interrupted ({interrupted}) before the program's end")
    if "error" in counts:
        failures.append(f"the bag does not read back: {counts['error']}")
    if not analysis:
        failures.append("the analysis wrote no summary")
    if lost:
        failures.append(f"{lost} sample(s) lost")
    # the sim's last status as the bag recorded it (the recorder subscribed before the sim started), else as this
    # process saw it: a late-matched subscriber can miss a short program's only, final /diagnostics
    sim = _sim_schedule(recorded_health) or _sim_schedule(sim_health or {})
    whole, whole_note = (None, "")
    if whole_run is not None and "error" not in counts:
        whole, whole_note = _whole_run(bag, *whole_run)
    summary = {"bag": str(bag), "sim_exit_code": code, "interrupted": interrupted, "exit_codes": exit_codes,
               "bag_message_counts": counts,
               "sim_schedule": sim, "analysis_counts": analysis.get("counts"), "final_figures": analysis.get("figures"),
               "whole_run_figures": whole, "whole_run_note": whole_note, "failures": failures}
    if json_out:
        from rv_analysis.results import dumps_strict

        print(dumps_strict(summary, indent=2))
    else:
        print(f"\nbag: {bag}")
        for t, n in sorted(counts.items()) if "error" not in counts else ():
            print(f"  {t}: {n} messages")
        if sim:
            print(f"  sim: {sim['overruns']} overruns, max lag {sim['max_lag_s'] * 1e3:.1f} ms, a period's work p50 "
                  f"{sim['period_work_p50_s'] * 1e3:.3f} ms, p99 {sim['period_work_p99_s'] * 1e3:.3f} ms, max "
                  f"{sim['period_work_max_s'] * 1e3:.3f} ms")
        for s, c in (analysis.get("counts") or {}).items():
            print(f"  analysis received {s}: {c['samples']} samples in {c['messages']} blocks, {c['missing']} lost, "
                  f"{c['gaps']} gap(s)")
        fig = analysis.get("figures") or {}
        if fig:
            print("  last window: " + ", ".join((
                _figure_text(fig, "stiffness", "mean_nm_per_arcmin", "dynamic stiffness", "{:.2f} Nm/arcmin"),
                _figure_text(fig, "te", "peak_to_peak_arcsec", "TE p-p", "{:.3f} arcsec"),
                _figure_text(fig, "vibration", "rms_g", "vibration", "{:.4f} g")
                + (f" (ISO zone {fig['vibration']['iso_zone']})" if (fig.get("vibration") or {}).get("iso_zone")
                   else ""),
                _figure_text(fig, "efficiency", "efficiency", "efficiency", "{:.4f}"),
                _figure_text(fig, "thermal", "case_temperature_end_c", "case", "{:.2f} C")
                + _settling_text(fig.get("thermal") or {}))))
        if whole is not None or whole_note:
            print("  whole run (the bag, as `rv-rig analyze` reads it): "
                  + (_whole_run_text(whole) if whole is not None else whole_note))
    for f in failures:
        print(f"rv-rig run: {f}", file=sys.stderr)
    return 0 if not failures else 1
