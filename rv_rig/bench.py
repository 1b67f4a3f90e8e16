"""Speed benchmark of the dynamics core (`rv-rig bench core`, `python bench/bench_core.py`).

Measures, for seed002_rv at 1215 rpm and rated load: sim-seconds per wall-second of the compiled kernel on one core
for each fidelity; the same equations through scipy solve_ivp (LSODA, tangent Jacobian, rtol 1e-6) in the same run,
and the speedup (each side the best of REPEATS runs); and the time from process start to the first step with a warm
compile cache, beside, by turns, numba's own floor: the same for a one-line cached function.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from rv_sim_node.rig import Rig

FIRST_STEP_SCRIPT = (
    "import time; t0=time.perf_counter();"
    "from rv_sim_node.params import load_reducer;"
    "from rv_sim_node.dynamics import build_model, Simulator, SteadyCase;"
    "m=build_model(load_reducer('seed002_rv'));"
    "Simulator(m).run_steady(SteadyCase(1215,412,1e-3));"
    "print(time.perf_counter()-t0)")

# The baseline of the start: what numba itself costs before any of our code runs, measured by turns with the first
# step. A one-line compiled function, cached, first called in a new process: the interpreter's start, numba's (and
# numpy's) import and numba's first dispatch (its typing and target registries), which every cached kernel pays.
NUMBA_FLOOR_MODULE = "from numba import njit\n\n\n@njit(cache=True)\ndef one_more(x):\n    return x + 1.0\n"
NUMBA_FLOOR_SCRIPT = "import numba_floor_probe; numba_floor_probe.one_more(1.0)"

REPEATS = 5  # each speed is the best of this many runs: the machine is a shared VM whose neighbours come and go


def bench_core(sim_s_torsional: float = 2.0, sim_s_bending: float = 0.5, sim_s_ivp: float = 0.05,
               repeats: int = REPEATS, first_step_runs: int = 3) -> dict:
    """The kernel and the solve_ivp baseline run in alternation, `repeats` rounds of one run each, so that both
    sides sample the same stretches of the host's load: the speedup is the best kernel run over the best baseline
    run, and each round's ratio (kernel over the baseline run next to it) is reported too, with their median."""
    from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
    from rv_sim_node.dynamics.reference import solve_steady_reference
    from rv_sim_node.params import load_reducer

    red = load_reducer("seed002_rv")
    load_nm = red.rated.torque_nm
    out: dict = {"preset": "seed002_rv", "input_rpm": 1215.0, "load_nm": load_nm, "fidelities": {}}
    for fid, dur in (("torsional", sim_s_torsional), ("bending_torsional", sim_s_bending)):
        model = build_model(red, fid)
        sim = Simulator(model)
        warm = sim.run_steady(SteadyCase(1215.0, load_nm, max(2e-3, sim_s_ivp)))  # compile / warm the cache
        t_eval = warm.t_s[warm.t_s <= sim_s_ivp]
        ivp_case = SteadyCase(1215.0, load_nm, sim_s_ivp)
        runs, refs = [], []
        for _ in range(repeats):
            runs.append(sim.run_steady(SteadyCase(1215.0, load_nm, dur)))
            refs.append(solve_steady_reference(model, ivp_case, t_eval, rtol=1e-6))
        rtfs = [r.stats["realtime_factor"] for r in runs]
        ivp_rtfs = [t_eval[-1] / r.wall_s for r in refs]
        res = runs[int(np.argmax(rtfs))]
        ref = refs[int(np.argmax(ivp_rtfs))]
        paired = [k / b for k, b in zip(rtfs, ivp_rtfs)]
        out["fidelities"][fid] = {
            "sim_s": dur, "wall_s": res.stats["wall_s"], "sim_s_per_wall_s": max(rtfs), "h_s": res.plan.h_s,
            "all_runs_sim_s_per_wall_s": rtfs, "repeats": repeats,
            "iterations_per_step": res.stats["iterations"] / res.stats["steps"],
            "solve_ivp_sim_s": float(t_eval[-1]), "solve_ivp_wall_s": ref.wall_s,
            "all_solve_ivp_sim_s_per_wall_s": ivp_rtfs, "solve_ivp_sim_s_per_wall_s": max(ivp_rtfs),
            "speedup_over_solve_ivp": max(rtfs) / max(ivp_rtfs), "paired_speedups": paired,
            "median_paired_speedup": float(np.median(paired)),
            "max_te_difference_arcsec": float(np.max(np.abs(
                ref.te_rad(model) - res.te_rad[: len(t_eval)])) * 206264.806)}
    walls, floors = _start_walls(first_step_runs)
    out["process_start_to_first_step_s"] = min(walls)
    out["numba_floor_s"] = min(floors)
    out["targets"] = {"torsional_sim_s_per_wall_s": 100.0, "bending_torsional_sim_s_per_wall_s": 30.0,
                      "speedup_over_solve_ivp": 500.0, "process_start_to_first_step_s": 1.5}
    return out


def _start_walls(runs: int) -> tuple[list[float], list[float]]:
    """Wall times (s) of `runs` new processes to the kernel's first step (warm cache), and by turns of as many to
    numba's floor (NUMBA_FLOOR_SCRIPT, its cache warmed first in a temporary directory of its own)."""
    def wall(argv: list[str], env: dict[str, str] | None = None, cwd: str | None = None) -> float:
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True, env=env, cwd=cwd)
        return time.perf_counter() - t0

    walls, floors = [], []
    with tempfile.TemporaryDirectory(prefix="rv-rig-numba-floor-") as tmp:
        with open(os.path.join(tmp, "numba_floor_probe.py"), "w", encoding="utf-8") as f:
            f.write(NUMBA_FLOOR_MODULE)
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "cache"), PYTHONPATH=tmp)
        floor = [sys.executable, "-c", NUMBA_FLOOR_SCRIPT]
        wall(floor, env, tmp)  # compiles the probe into its cache
        for _ in range(runs):
            walls.append(wall([sys.executable, "-c", FIRST_STEP_SCRIPT]))
            floors.append(wall(floor, env, tmp))
    return walls, floors


def _rig_run(rig: Rig, period_s: float, sim_s: float) -> tuple[float, float, int]:
    """(sim s, wall s, channel samples) of a stretch of sim_s, the rig advanced period_s at a time."""
    t0, wall0 = rig.t, time.perf_counter()
    samples = 0
    while rig.t < t0 + sim_s - 1e-9:
        samples += sum(b.n * len(b.channels) for b in rig.advance(period_s))
    return rig.t - t0, time.perf_counter() - wall0, samples


def bench_rig(sim_s: float = 2.0, repeats: int = REPEATS, control_period_s: float = 0.001) -> dict:
    """The whole rig (drive and load controllers, every sensor at its default rate: encoders and torque 10 kHz,
    accelerometer 25.6 kHz x 3) on seed002_rv, torsional fidelity, one core: seed002_run's conditions held, advanced
    in 10 ms blocks (the top-level figures), and in the same run, by turns, in the sim node's control periods
    (control_period_s, its default 1 ms: `control_period`), where each call's fixed cost (the kernel call, the
    sensors' set-up, the blocks) counts ten times as often; the best of `repeats` stretches of sim_s each."""
    from rv_sim_node.params import load_reducer
    from rv_sim_node.rig import Rig

    red = load_reducer("seed002_rv")
    rig = Rig(red)
    rig.command(input_speed_rpm=1215.0, load_torque_nm=red.rated.torque_nm)
    rig.advance(0.05)  # warm-up (compile, controller settling)
    blocks, periods = [], []
    for _ in range(repeats):  # by turns, so that both see the same stretches of the host's load
        blocks.append(_rig_run(rig, 0.01, sim_s))
        periods.append(_rig_run(rig, control_period_s, sim_s / 4.0))
    sim, wall, samples = max(blocks, key=lambda r: r[0] / r[1])
    p_sim, p_wall, _ = max(periods, key=lambda r: r[0] / r[1])
    heat = _bench_heat_balance(sim_s / 4.0, repeats, control_period_s)
    return {"preset": "seed002_rv", "fidelity": "torsional", "sim_s": sim, "wall_s": wall,
            "sim_s_per_wall_s": sim / wall, "all_runs_sim_s_per_wall_s": [r[0] / r[1] for r in blocks],
            "repeats": repeats, "channel_samples_per_s": samples / wall, "h_s": rig.h, "target_sim_s_per_wall_s": 20.0,
            "control_period": {"period_s": control_period_s, "sim_s_per_wall_s": p_sim / p_wall,
                               "wall_s_per_period": p_wall / p_sim * control_period_s,
                               "all_runs_sim_s_per_wall_s": [r[0] / r[1] for r in periods]},
            "heat_balance": heat}


def _bench_heat_balance(sim_s: float, repeats: int, control_period_s: float) -> dict:
    """The cost of the rig's heat balance (rig.thermal: the friction's heat at every HEAT_STRIDE-th step, two force
    evaluations each): rv40e_class (bearing friction, its case's capacity and resistance) at 1215 rpm and rated load
    in the sim node's control periods, against the same reducer with its case held, by turns; the best of `repeats`
    each."""
    import dataclasses

    from rv_sim_node.params import load_reducer
    from rv_sim_node.rig import Rig

    red = load_reducer("rv40e_class")
    held = dataclasses.replace(red, housing=dataclasses.replace(red.housing, thermal_capacity_j_per_k=None,
                                                                thermal_resistance_k_w=None))
    rigs = {"balance": Rig(red), "held": Rig(held)}
    runs: dict[str, list[float]] = {k: [] for k in rigs}
    for rig in rigs.values():
        rig.command(input_speed_rpm=1215.0, load_torque_nm=red.rated.torque_nm)
        rig.advance(0.2)  # warm-up (compile, run-up)
    for _ in range(repeats):
        for name, rig in rigs.items():
            sim, wall, _ = _rig_run(rig, control_period_s, sim_s)
            runs[name].append(sim / wall)
    best = {k: max(v) for k, v in runs.items()}
    return {"preset": "rv40e_class", "period_s": control_period_s, "balance_sim_s_per_wall_s": best["balance"],
            "held_sim_s_per_wall_s": best["held"], "cost_fraction": best["held"] / best["balance"] - 1.0,
            "friction_heat_w": rigs["balance"].heat_w, "all_runs": runs}


def format_rig(r: dict) -> str:
    c = r["control_period"]
    return (f"rv-rig bench rig: {r['preset']} {r['fidelity']}, all sensors at default rates: "
            f"{r['sim_s_per_wall_s']:.2f} x real time in 10 ms blocks (best of {r['repeats']}: "
            f"{', '.join(f'{x:.1f}' for x in r['all_runs_sim_s_per_wall_s'])}) (h = {r['h_s'] * 1e6:.0f} us, "
            f"{r['channel_samples_per_s'] / 1e6:.2f} M channel-samples/s); target >= "
            f"{r['target_sim_s_per_wall_s']:g} x\n"
            f"  in {c['period_s'] * 1e3:g} ms control periods (the sim node's default), by turns: "
            f"{c['sim_s_per_wall_s']:.2f} x real time, {c['wall_s_per_period'] * 1e6:.0f} us per period (best of "
            f"{len(c['all_runs_sim_s_per_wall_s'])}: {', '.join(f'{x:.1f}' for x in c['all_runs_sim_s_per_wall_s'])})"
            + (f"\n  heat balance ({h['preset']}, {h['friction_heat_w']:.1f} W of friction heat), "
               f"{h['period_s'] * 1e3:g} ms periods, by turns: {h['balance_sim_s_per_wall_s']:.2f} x real time "
               f"against {h['held_sim_s_per_wall_s']:.2f} x with the case held (it costs "
               f"{h['cost_fraction']:+.1%})" if (h := r.get("heat_balance")) else ""))


def format_core(r: dict) -> str:
    lines = [f"rv-rig bench core: {r['preset']} at {r['input_rpm']:g} rpm, {r['load_nm']:g} Nm (one core)"]
    for fid, e in r["fidelities"].items():
        lines.append(f"  {fid:18s} kernel {e['sim_s_per_wall_s']:7.2f} x real time (best of {e['repeats']}; "
                     f"h = {e['h_s'] * 1e6:.1f} us, "
                     f"{e['iterations_per_step']:.2f} iterations/step); solve_ivp LSODA rtol 1e-6 "
                     f"{e['solve_ivp_sim_s_per_wall_s']:.3f} x (best of {e['repeats']}); "
                     f"speedup {e['speedup_over_solve_ivp']:.1f} x (paired rounds: median "
                     f"{e['median_paired_speedup']:.0f} x, {min(e['paired_speedups']):.0f}-"
                     f"{max(e['paired_speedups']):.0f}); "
                     f"TE difference {e['max_te_difference_arcsec']:.4f} arcsec")
    lines.append(f"  process start to first step (warm cache): {r['process_start_to_first_step_s']:.2f} s; by turns, "
                 f"numba's own floor (a new process, numba's import, a cached one-line function's first call): "
                 f"{r['numba_floor_s']:.2f} s")
    t = r["targets"]
    lines.append(f"  targets: torsional >= {t['torsional_sim_s_per_wall_s']:g} x, bending-torsional >= "
                 f"{t['bending_torsional_sim_s_per_wall_s']:g} x, speedup >= {t['speedup_over_solve_ivp']:g} x, "
                 f"start <= {t['process_start_to_first_step_s']:g} s")
    return "\n".join(lines)
