"""Speed benchmark of the dynamics core (`rv-rig bench core`, `python bench/bench_core.py`).

Measures, for seed002_rv at 1215 rpm and rated load: sim-seconds per wall-second of the compiled kernel on one core
for each fidelity; the same equations through scipy solve_ivp (LSODA, tangent Jacobian, rtol 1e-6) in the same run,
and the speedup (each side the best of REPEATS runs); and the time from process start to the first step with a warm
compile cache.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

FIRST_STEP_SCRIPT = (
    "import time; t0=time.perf_counter();"
    "from rv_sim_node.params import load_reducer;"
    "from rv_sim_node.dynamics import build_model, Simulator, SteadyCase;"
    "m=build_model(load_reducer('seed002_rv'));"
    "Simulator(m).run_steady(SteadyCase(1215,412,1e-3));"
    "print(time.perf_counter()-t0)")


REPEATS = 3  # each speed is the best of this many runs: the machine is a shared VM whose neighbours come and go


def bench_core(sim_s_torsional: float = 2.0, sim_s_bending: float = 0.5, sim_s_ivp: float = 0.05,
               repeats: int = REPEATS) -> dict:
    from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
    from rv_sim_node.dynamics.reference import solve_steady_reference
    from rv_sim_node.params import load_reducer

    red = load_reducer("seed002_rv")
    out: dict = {"preset": "seed002_rv", "input_rpm": 1215.0, "load_nm": red.rated.torque_nm, "fidelities": {}}
    for fid, dur in (("torsional", sim_s_torsional), ("bending_torsional", sim_s_bending)):
        model = build_model(red, fid)
        sim = Simulator(model)
        sim.run_steady(SteadyCase(1215.0, red.rated.torque_nm, 2e-3))  # compile / warm the cache
        runs = [sim.run_steady(SteadyCase(1215.0, red.rated.torque_nm, dur)) for _ in range(repeats)]
        res = max(runs, key=lambda r: r.stats["realtime_factor"])
        rtf = res.stats["realtime_factor"]
        entry = {"sim_s": dur, "wall_s": res.stats["wall_s"], "sim_s_per_wall_s": rtf, "h_s": res.plan.h_s,
                 "all_runs_sim_s_per_wall_s": [r.stats["realtime_factor"] for r in runs], "repeats": repeats,
                 "iterations_per_step": res.stats["iterations"] / res.stats["steps"]}
        t_eval = res.t_s[res.t_s <= sim_s_ivp]
        # the baseline gets the same best-of-N as the kernel, so that a neighbour's load on one run favours neither
        refs = [solve_steady_reference(model, SteadyCase(1215.0, red.rated.torque_nm, sim_s_ivp), t_eval, rtol=1e-6)
                for _ in range(repeats)]
        ref = min(refs, key=lambda r: r.wall_s)
        ivp_rtf = t_eval[-1] / ref.wall_s
        entry.update({"solve_ivp_sim_s": float(t_eval[-1]), "solve_ivp_wall_s": ref.wall_s,
                      "all_solve_ivp_sim_s_per_wall_s": [t_eval[-1] / r.wall_s for r in refs],
                      "solve_ivp_sim_s_per_wall_s": ivp_rtf, "speedup_over_solve_ivp": rtf / ivp_rtf,
                      "max_te_difference_arcsec": float(np.max(np.abs(
                          ref.te_rad(model) - res.te_rad[: len(t_eval)])) * 206264.806)})
        out["fidelities"][fid] = entry
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", FIRST_STEP_SCRIPT], check=True, capture_output=True)
        walls.append(time.perf_counter() - t0)
    out["process_start_to_first_step_s"] = min(walls)
    out["targets"] = {"torsional_sim_s_per_wall_s": 100.0, "bending_torsional_sim_s_per_wall_s": 30.0,
                      "speedup_over_solve_ivp": 500.0, "process_start_to_first_step_s": 1.5}
    return out


def bench_rig(sim_s: float = 2.0, repeats: int = REPEATS) -> dict:
    """The whole rig (drive and load controllers, every sensor at its default rate: encoders and torque 10 kHz,
    accelerometer 25.6 kHz x 3) on seed002_rv, torsional fidelity, one core: seed002_run's conditions held, advanced
    in 10 ms blocks as the node does; the best of `repeats` stretches of sim_s."""
    from rv_sim_node.params import load_reducer
    from rv_sim_node.rig import Rig

    red = load_reducer("seed002_rv")
    rig = Rig(red)
    rig.command(input_speed_rpm=1215.0, load_torque_nm=red.rated.torque_nm)
    rig.advance(0.05)  # warm-up (compile, controller settling)
    runs = []
    for _ in range(repeats):
        t0, wall0 = rig.t, time.perf_counter()
        samples = 0
        while rig.t < t0 + sim_s - 1e-9:
            samples += sum(b.n * len(b.channels) for b in rig.advance(0.01))
        wall = time.perf_counter() - wall0
        runs.append((rig.t - t0, wall, samples))
    sim, wall, samples = max(runs, key=lambda r: r[0] / r[1])
    return {"preset": "seed002_rv", "fidelity": "torsional", "sim_s": sim, "wall_s": wall,
            "sim_s_per_wall_s": sim / wall, "all_runs_sim_s_per_wall_s": [r[0] / r[1] for r in runs],
            "repeats": repeats, "channel_samples_per_s": samples / wall, "h_s": rig.h, "target_sim_s_per_wall_s": 20.0}


def format_rig(r: dict) -> str:
    return (f"rv-rig bench rig: {r['preset']} {r['fidelity']}, all sensors at default rates: "
            f"{r['sim_s_per_wall_s']:.2f} x real time (best of {r['repeats']}: "
            f"{', '.join(f'{x:.1f}' for x in r['all_runs_sim_s_per_wall_s'])}) (h = {r['h_s'] * 1e6:.0f} us, "
            f"{r['channel_samples_per_s'] / 1e6:.2f} M channel-samples/s); "
            f"target >= {r['target_sim_s_per_wall_s']:g} x")


def format_core(r: dict) -> str:
    lines = [f"rv-rig bench core: {r['preset']} at {r['input_rpm']:g} rpm, {r['load_nm']:g} Nm (one core)"]
    for fid, e in r["fidelities"].items():
        lines.append(f"  {fid:18s} kernel {e['sim_s_per_wall_s']:7.2f} x real time (best of {e['repeats']}; "
                     f"h = {e['h_s'] * 1e6:.1f} us, "
                     f"{e['iterations_per_step']:.2f} iterations/step); solve_ivp LSODA rtol 1e-6 "
                     f"{e['solve_ivp_sim_s_per_wall_s']:.3f} x (best of {e['repeats']}); "
                     f"speedup {e['speedup_over_solve_ivp']:.1f} x; "
                     f"TE difference {e['max_te_difference_arcsec']:.4f} arcsec")
    lines.append(f"  process start to first step (warm cache): {r['process_start_to_first_step_s']:.2f} s")
    t = r["targets"]
    lines.append(f"  targets: torsional >= {t['torsional_sim_s_per_wall_s']:g} x, bending-torsional >= "
                 f"{t['bending_torsional_sim_s_per_wall_s']:g} x, speedup >= {t['speedup_over_solve_ivp']:g} x, "
                 f"start <= {t['process_start_to_first_step_s']:g} s")
    return "\n".join(lines)
