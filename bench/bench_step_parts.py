"""Where a step of the dynamics kernel goes: the stepping loop's time per step beside the cost of one evaluation of
the element forces, part by part (shafts and couplings, bearings, first-stage meshes, second-stage contacts), on
seed002_rv at `rv-rig bench core`'s operating point (1215 rpm, rated load), for each fidelity, with the time per
step that each speed target allows. The baseline, measured in the same run: the same force evaluation called once
from Python, as the solve_ivp reference's right-hand side calls it.

    python bench/bench_step_parts.py [--repeats N] [--json]

How the parts are measured: the compiled element forces (`kernel.internal_forces`, called in a compiled loop as
`kernel.forces_at` calls it) are evaluated at the states a run recorded, with the tables of every element class but one emptied; a part's cost is that
time less the time with every table emptied (the set-up of an evaluation: zeroing the forces, the cos/sin of the
angle DOFs by libm). The stepping loop evaluates the same code inlined and turns the cos/sin of the previous
iterate instead of calling libm, so its evaluations cost somewhat less than these. What a step spends beyond its
force evaluations (the step less iterations/step x the parts' sum) is the Newton algebra (the Woodbury system and
products), the turned cos/sin, the step's own loops, and the amortized refreshes and spin updates of the iteration
matrix. Every figure is the best of --repeats rounds, each of which runs every measurement once (the host is a
shared VM whose speed comes and goes: the figures of a round share its stretch of the host's load).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
from numba import njit

from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
from rv_sim_node.dynamics.kernel import force_work, internal_forces
from rv_sim_node.params import load_reducer

INPUT_RPM = 1215.0
TARGETS_X = {"torsional": 100.0, "bending_torsional": 30.0}  # issue 2's targets, sim-seconds per wall-second
STEP_RUN_S = {"torsional": 1.0, "bending_torsional": 0.3}  # sim time of each timed run
N_STATES = 20000  # force evaluations per timed forces_at call
PY_CALLS = 2000  # force evaluations per timed loop of Python calls
# the element classes, by the tables each one owns (emptied to leave it out)
PARTS = {"shafts and couplings": ("spr_i", "spr_f"), "bearings": ("brg_i", "brg_f"),
         "first-stage meshes": ("mesh_i", "mesh_f"),
         "second-stage contacts": ("ring_i", "ring_f", "ring_pins", "ring_cs", "ring_tab")}


def _best_of_rounds(variants: dict, repeats: int) -> dict:
    """The shortest wall time (s) of each variant (name: callable), over `repeats` rounds in each of which every
    variant runs once: all of them sample the same stretches of the host's load."""
    best = {name: float("inf") for name in variants}
    for _ in range(repeats):
        for name, fn in variants.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


@njit
def _evaluate_rows(q_rows, v_rows, mean_only, out, trig, kcur, pin_w, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i,
                   brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """The compiled element forces at every row's state, as kernel.forces_at evaluates them, but into work arrays
    sized for the whole model: the rank rows of an element class keep their places when the tables of another are
    emptied (a ring's rho row and a mesh's reverse-flank row are indices into all of them)."""
    for k in range(q_rows.shape[0]):
        internal_forces(q_rows[k], v_rows[k], mean_only, out, trig, kcur, pin_w, spr_i, spr_f, pt_t, pt_n, pt_dof,
                        pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)


def _emptied(tables, keep: str | None):
    """The tables with every element class but `keep` (a PARTS key, or None: all of them) emptied."""
    drop = {}
    for part, names in PARTS.items():
        if part != keep:
            drop.update({name: getattr(tables, name)[:0] for name in names})
    return dataclasses.replace(tables, **drop)


def measure(fidelity: str, repeats: int) -> dict:
    red = load_reducer("seed002_rv")
    model = build_model(red, fidelity)
    sim = Simulator(model)
    load_nm = red.rated.torque_nm
    warm = sim.run_steady(SteadyCase(INPUT_RPM, load_nm, 0.05))  # compiles or loads the kernel; states to evaluate
    case = SteadyCase(INPUT_RPM, load_nm, STEP_RUN_S[fidelity])
    runs = []

    reps = -(-N_STATES // len(warm.t_s))
    q_rows = np.ascontiguousarray(np.tile(warm.q, (reps, 1))[:N_STATES])
    v_rows = np.ascontiguousarray(np.tile(warm.v, (reps, 1))[:N_STATES])
    tables = model.tables
    out = np.empty(model.n)
    work = force_work(model.n, tables.n_rank, tables.ring_cs)
    q0, v0 = np.ascontiguousarray(warm.q[-1]), np.ascontiguousarray(warm.v[-1])
    tabs = tables.as_tuple()

    def evaluations(args: tuple):
        _evaluate_rows(q_rows[:2], v_rows[:2], False, out, *work, *args)  # compiles, outside the timing
        return lambda: _evaluate_rows(q_rows, v_rows, False, out, *work, *args)

    def python_calls() -> None:
        for _ in range(PY_CALLS):
            internal_forces(q0, v0, False, out, *work, *tabs)

    variants = {"step": lambda: runs.append(sim.run_steady(case, chunk_s=1.0)), "all": evaluations(tabs),
                "set-up": evaluations(_emptied(tables, None).as_tuple())}
    counts = {part: int(getattr(tables, names[0]).shape[0]) for part, names in PARTS.items()}
    variants.update({part: evaluations(_emptied(tables, part).as_tuple()) for part in PARTS if counts[part]})
    variants["python"] = python_calls
    best_s = _best_of_rounds(variants, repeats)
    per_eval_us = {name: t / N_STATES * 1e6 for name, t in best_s.items()}
    parts = {part: {"count": counts[part], "us": per_eval_us[part] - per_eval_us["set-up"] if counts[part] else 0.0}
             for part in PARTS}
    parts_sum_us = sum(p["us"] for p in parts.values())
    best = min(runs, key=lambda r: r.stats["wall_s"])
    h_s = best.plan.h_s
    step_us = best.stats["wall_s"] / best.stats["steps"] * 1e6
    iterations = best.stats["iterations"] / best.stats["steps"]
    target = TARGETS_X[fidelity]
    return {
        "fidelity": fidelity, "h_us": h_s * 1e6, "dofs": model.n, "iterations_per_step": iterations,
        "step_us": step_us, "sim_s_per_wall_s": h_s * 1e6 / step_us,
        "target_sim_s_per_wall_s": target, "step_budget_us": h_s * 1e6 / target,
        "force_evaluation_us": per_eval_us["all"], "evaluation_setup_us": per_eval_us["set-up"], "parts_us": parts,
        "parts_sum_us": parts_sum_us, "rest_of_step_us": step_us - iterations * parts_sum_us,
        "python_call_evaluation_us": best_s["python"] / PY_CALLS * 1e6, "repeats": repeats, "states": N_STATES,
    }


def format_result(r: dict) -> str:
    lines = [f"{r['fidelity']} ({r['dofs']} DOFs, h = {r['h_us']:.1f} us, {r['iterations_per_step']:.3f} "
             f"iterations/step): a step {r['step_us']:.3f} us ({r['sim_s_per_wall_s']:.1f} x real time); "
             f"{r['target_sim_s_per_wall_s']:g} x allows {r['step_budget_us']:.3f} us",
             f"  one force evaluation, compiled loop over {r['states']} recorded states: {r['force_evaluation_us']:.3f}"
             f" us; its set-up (zeroing, libm cos/sin) {r['evaluation_setup_us']:.3f} us, then:"]
    step = r["step_us"]
    for part, p in r["parts_us"].items():
        share = r["iterations_per_step"] * p["us"] / step * 100.0
        lines.append(f"    {part:<24} ({p['count']:>2}) {p['us']:7.3f} us   {share:5.1f} % of a step at "
                     f"{r['iterations_per_step']:.2f} evaluations")
    lines.append(f"    {'sum of the parts':<29} {r['parts_sum_us']:7.3f} us   "
                 f"{r['iterations_per_step'] * r['parts_sum_us'] / step * 100.0:5.1f} %")
    rest = r["rest_of_step_us"]
    lines.append(f"  the rest of a step (Newton algebra, turned cos/sin, loops, refreshes): {rest:.3f} us "
                 f"({rest / step * 100.0:.1f} %)")
    py_us = r["python_call_evaluation_us"]
    lines.append(f"  baseline, the same evaluation called from Python (solve_ivp's right-hand side): {py_us:.2f} us, "
                 f"{py_us / r['force_evaluation_us']:.1f} x the compiled loop's")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=9, help="rounds; each figure is the best (default 9)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a report")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: must be at least 1")
    results = [measure(fid, args.repeats) for fid in ("torsional", "bending_torsional")]
    if args.json:
        print(json.dumps({"preset": "seed002_rv", "input_rpm": INPUT_RPM, "results": results}, indent=2))
        return
    print(f"bench_step_parts: seed002_rv at {INPUT_RPM:g} rpm, rated load, one core (best of {args.repeats})")
    for r in results:
        print(format_result(r))


if __name__ == "__main__":
    main()
