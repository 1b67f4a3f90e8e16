"""Where a step of the dynamics kernel goes, on seed002_rv at `rv-rig bench core`'s operating point (1215 rpm, rated
load), one core, for each fidelity: the stepping loop's time per step beside the time per step each speed target
allows, and the parts of a step measured one by one. The baseline measured in the same run: the same force
evaluation called once from Python, as the solve_ivp reference's right-hand side calls it; and, with --baseline REF,
every figure for a git revision as well, the two trees measured by turns in alternating processes.

    python bench/bench_step_parts.py [--repeats N] [--baseline REF [--rounds N]] [--json]

The parts:
- one force evaluation: the compiled element forces (`kernel.internal_forces` in a compiled loop, as
  `kernel.forces_at` calls them) at the states a run recorded, with the tables of every element class but one
  emptied; a class's cost is that time less the time with every table emptied (the set-up of an evaluation: zeroing
  the forces, the cos/sin of the angle DOFs by libm). The stepping loop runs the same code inlined and turns the
  cos/sin of the previous iterate instead of calling libm, so its evaluations cost somewhat less;
- the algebra of one Newton correction: the product S^-1 r (with U^T S^-1 r, Vphi^T S^-1 r), the Woodbury system
  built and solved as the stepping loop does (unrolled for the presets' sizes), and x0 - W z;
- the re-linearizations, amortized per step: every spin update (bending-torsional: the cranks' columns
  re-differenced, S^-1 updated, the rank directions and Woodbury terms again) and every full refresh (all columns,
  a new inverse, the Woodbury terms);
- the rest of a step: the step less its force evaluations (iterations/step x the classes' sum), the corrections'
  algebra and the re-linearizations: the turned cos/sin, the step's own loops, the set-ups.
Every figure is the best of --repeats rounds, each of which runs every measurement once (the host is a shared VM
whose speed comes and goes: the figures of a round share its stretch of the host's load). With --baseline, each
side's figures are the best over --rounds processes of each side, alternating; the baseline's kernel compiles first
into a temporary NUMBA_CACHE_DIR (2-3 min). Parts a revision's kernel does not have are reported as n/a.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import json
import math
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from numba import njit

from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
from rv_sim_node.dynamics import kernel as K
from rv_sim_node.dynamics.assembly import ELEMENT_CLASS_TABLES
from rv_sim_node.dynamics.integrator import Stepper
from rv_sim_node.dynamics.kernel import force_work, internal_forces
from rv_sim_node.params import load_reducer

INPUT_RPM = 1215.0
FIDELITIES = ("torsional", "bending_torsional")
TARGETS_X = {"torsional": 100.0, "bending_torsional": 30.0}  # issue 2's targets, sim-seconds per wall-second
STEP_RUN_S = {"torsional": 1.0, "bending_torsional": 0.3}  # sim time of each timed run
N_STATES = 20000  # force evaluations per timed call
PY_CALLS = 2000  # force evaluations per timed loop of Python calls
N_CORRECTIONS = 20000  # corrections' algebra per timed call
N_REFRESH = 200  # re-linearizations per timed call
# the parts reported: the element classes (assembly.ELEMENT_CLASS_TABLES), by what they are in an RV reducer on its rig
PARTS = {"shafts and couplings": "springs", "bearings": "bearings", "first-stage meshes": "meshes",
         "second-stage contacts": "rings"}
# kernel functions the algebra's measurement needs (a revision without them reports it as n/a)
ALGEBRA_API = ("rank_row_partners", "_woodbury_solve_pivoted", "_woodbury", "_set_transposed_product",
               "_add_transposed_product", "_iteration_matrix_into", "_spin_update", "_solve_in_place")


def _force_work(n: int, tables) -> tuple[np.ndarray, ...]:
    """kernel.force_work for the whole model's tables, in the revision measured: its signature took the number of
    rank rows before rank_rows_written (round 17)."""
    if hasattr(K, "rank_rows_written"):
        return force_work(n, tables)
    return force_work(n, tables.n_rank, tables.ring_cs)


def _step_work(q: np.ndarray, nf: int, tables, n_spin: int):
    """The stepping loop's work arrays, kernel.step_work's (which takes the rings' table since round 28, for the
    pins' friction); for a revision before it (round 17), the same shapes as its newmark_chunk allocated them (the
    Woodbury product's length padded to whole vectors of 8)."""
    if hasattr(K, "step_work"):
        if "ring_f" in inspect.signature(K.step_work.py_func).parameters:
            return K.step_work(q, np.zeros(q.shape[0]), nf, tables.mesh_i, tables.ring_i, tables.ring_f,
                               tables.ring_cs, n_spin)
        return K.step_work(q, np.zeros(q.shape[0]), nf, tables.mesh_i, tables.ring_i, tables.ring_cs, n_spin)
    n, nr = q.shape[0], tables.n_rank
    nph = tables.mesh_i.shape[0] + tables.ring_i.shape[0]
    n_all = 8 * ((nf + nr + nph + 7) // 8)
    z = np.zeros
    partner, _ = K.rank_row_partners(tables.mesh_i, tables.ring_i)
    trig, kcur, pin_w = _force_work(n, tables)
    return SimpleNamespace(
        w_t=z((nr, nf)), p_t=z((nr, nr)), ut=z((nr, n)), ut_ft=z((nf, nr)), vphi=z((nph, n)), vphi_ft=z((nf, nph)),
        q_t=z((nr, nph)), m_all_t=z((nf, n_all)), v0=z(n), trig=trig, kcur=kcur, pin_w=pin_w, allv=z(n_all),
        gz=z((nr, nr + 1)), partner=partner, s_mat=z((nf, nf)), fp=z(n), fm=z(n), qq=z(n), vv=z(n), kc=z((nr, 5)),
        spin_a_t=z((n_spin, nf)), spin_bu=z((2 * n_spin, nf)), spin_vtb=z((2 * n_spin, nf)),
        spin_g=z((2 * n_spin, 2 * n_spin)))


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
    """The compiled element forces at every row's state, as kernel.forces_at evaluates them, but into one output row
    (forces_at writes one per state: 20000 rows, whose memory traffic would be timed with the elements)."""
    for k in range(q_rows.shape[0]):
        internal_forces(q_rows[k], v_rows[k], mean_only, out, trig, kcur, pin_w, spr_i, spr_f, pt_t, pt_n, pt_dof,
                        pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)


# a constant as its plain type (kernel._plain; before round 40 kernel._plain_bool, for flags)
PLAIN = getattr(K, "_plain", None) or getattr(K, "_plain_bool", None)
if PLAIN is not None and all(hasattr(K, name) for name in ALGEBRA_API):
    @njit
    def _corrections(reps, allv, m_all_t, r, gz, kcur, p_t, q_t, partner, c1, c2, nf, nph, w_t):
        """`reps` Newton corrections' algebra as kernel._newmark_steps does it: S^-1 r and its projections in one
        product, the Woodbury system (unrolled for the presets' sizes, as there) and x0 - W z."""
        nr = kcur.shape[0]
        for _ in range(reps):
            K._set_transposed_product(allv, m_all_t, r)
            if nr == 8:
                solved = K._woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, 8, nph)
            elif nr == 4:
                solved = K._woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, 4, nph)
            elif nr == 10:
                solved = K._woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, 10, nph)
            elif nr == 5:
                solved = K._woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, 5, nph)
            else:
                solved = K._woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nr, nph)
            if not solved:
                K._woodbury_solve_pivoted(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nph)
            K._add_transposed_product(allv, w_t, gz[:, nr], -1.0)
            r[0] += 1e-30 * allv[0]  # each round depends on the last, as a step's corrections do

    @njit
    def _relinearizations(reps, q, v, h, free, cols, mass, fd_step, s_mat, fp, fm, qq, vv, trig, kc, pw, spr_i, spr_f,
                          pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, ref_brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins,
                          ring_cs, ring_tab, angle_dofs, spin, spin_base, s_inv_base, s_inv, spin_a_t, spin_bu,
                          spin_vtb, spin_g, w_t, p_t, ut, ut_ft, vphi, vphi_ft, q_t, m_all_t, v0, full):
        """`reps` re-linearizations as the stepping loop makes them: the columns `cols` of S (forward differences,
        without the meshes and the rings, the bearings' clearances closed), then a new inverse (full) or the spin
        update, then the Woodbury terms."""
        no_mesh_i, no_mesh_f, no_ring_i, no_ring_f = mesh_i[:0], mesh_f[:0], ring_i[:0], ring_f[:0]
        nf = free.shape[0]
        forward = PLAIN(False)
        for _ in range(reps):
            K._iteration_matrix_into(q, v, h, free, cols, mass, fd_step, forward, s_mat, fp, fm, qq, vv, trig, kc,
                                     pw, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, ref_brg_f, no_mesh_i,
                                     no_mesh_f, no_ring_i, no_ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
            if full:
                for r_ in range(nf):
                    for c_ in range(nf):
                        s_inv[r_, c_] = 1.0 if r_ == c_ else 0.0
                K._solve_in_place(s_mat, s_inv)
            else:
                K._spin_update(spin, s_mat, spin_base, s_inv_base, s_inv, spin_a_t, spin_bu, spin_vtb, spin_g)
            K._woodbury(q, free, s_inv, w_t, p_t, ut, ut_ft, vphi, vphi_ft, q_t, m_all_t, v0, trig, spr_i, spr_f,
                        pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs,
                        ring_tab, angle_dofs)
else:
    _corrections = _relinearizations = None


def _algebra_variants(model, stepper: Stepper, q: np.ndarray, v: np.ndarray) -> dict:
    """Callables for the corrections' algebra and the re-linearizations at state (q, v), on the stepper's S."""
    t = model.tables
    n, nf = model.n, stepper.free.shape[0]
    nph = t.mesh_i.shape[0] + t.ring_i.shape[0]
    # the stepping loop's own work arrays (newmark_chunk's), so that their shapes and padding are the loop's
    w = _step_work(q, nf, t, stepper.spin.shape[0])
    trig, kcur, pin_w = w.trig, w.kcur, w.pin_w
    s_inv = stepper.s_inv.copy()
    K._woodbury(q, stepper.free, s_inv, w.w_t, w.p_t, w.ut, w.ut_ft, w.vphi, w.vphi_ft, w.q_t, w.m_all_t, w.v0, trig,
                *t.as_tuple())
    internal_forces(q, v, False, np.empty(n), trig, kcur, pin_w, *t.as_tuple())  # the rank rows' current kcur
    h = stepper.h
    c1, c2 = 0.25 * h * h, 0.5 * h
    r = np.random.default_rng(0).standard_normal(nf) * 1e-3
    variants = {"corrections": lambda: _corrections(N_CORRECTIONS, w.allv, w.m_all_t, r, w.gz, kcur, w.p_t, w.q_t,
                                                    w.partner, c1, c2, nf, nph, w.w_t)}
    work = (w.s_mat, w.fp, w.fm, w.qq, w.vv, trig, w.kc, pin_w)
    spin_work = (stepper.spin, stepper.spin_base.copy(), stepper.s_inv_base.copy(), s_inv, w.spin_a_t, w.spin_bu,
                 w.spin_vtb, w.spin_g)
    ref = stepper.ref_tables
    tabs = (t.spr_i, t.spr_f, t.pt_t, t.pt_n, t.pt_dof, t.pt_rf, t.brg_i, t.brg_f, ref.brg_f, t.mesh_i, t.mesh_f,
            t.ring_i, t.ring_f, t.ring_pins, t.ring_cs, t.ring_tab, t.angle_dofs)
    wb = (w.w_t, w.p_t, w.ut, w.ut_ft, w.vphi, w.vphi_ft, w.q_t, w.m_all_t, w.v0)

    def relinearize(cols: np.ndarray, full: bool):
        args = (q, v, h, stepper.free, cols, model.mass, stepper.fd_step, *work, *tabs, *spin_work, *wb, full)
        _relinearizations(1, *args)  # compiles, outside the timing
        return lambda: _relinearizations(N_REFRESH, *args)

    if stepper.spin_every > 0:
        variants["spin update"] = relinearize(stepper.spin, False)
    variants["full refresh"] = relinearize(np.arange(nf), True)
    variants["corrections"]()  # compiles, outside the timing
    return variants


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
    work = _force_work(model.n, tables)
    q0, v0 = np.ascontiguousarray(warm.q[-1]), np.ascontiguousarray(warm.v[-1])
    tabs = tables.as_tuple()

    def evaluations(args: tuple):
        _evaluate_rows(q_rows[:2], v_rows[:2], False, out, *work, *args)  # compiles, outside the timing
        return lambda: _evaluate_rows(q_rows, v_rows, False, out, *work, *args)

    def python_calls() -> None:
        for _ in range(PY_CALLS):
            internal_forces(q0, v0, False, out, *work, *tabs)

    variants = {"step": lambda: runs.append(sim.run_steady(case, chunk_s=1.0)), "all": evaluations(tabs),
                "set-up": evaluations(tables.only(()).as_tuple())}
    counts = {part: int(getattr(tables, ELEMENT_CLASS_TABLES[cls][0]).shape[0]) for part, cls in PARTS.items()}
    variants.update({part: evaluations(tables.only((cls,)).as_tuple()) for part, cls in PARTS.items() if counts[part]})
    variants["python"] = python_calls
    stepper = Stepper(model, warm.plan.h_s, q0, v0, [model.drive] + model.held)
    if _corrections is not None:
        variants.update(_algebra_variants(model, stepper, q0, v0))
    best_s = _best_of_rounds(variants, repeats)
    per_eval_us = {name: best_s[name] / N_STATES * 1e6 for name in ("all", "set-up", *PARTS) if name in best_s}
    parts = {part: {"count": counts[part], "us": per_eval_us[part] - per_eval_us["set-up"] if counts[part] else 0.0}
             for part in PARTS}
    parts_sum_us = sum(p["us"] for p in parts.values())
    best = min(runs, key=lambda r: r.stats["wall_s"])
    h_us = best.plan.h_s * 1e6
    step_us = best.stats["wall_s"] / best.stats["steps"] * 1e6
    iterations = best.stats["iterations"] / best.stats["steps"]
    res = {
        "fidelity": fidelity, "h_us": h_us, "dofs": model.n, "rank_rows": tables.n_rank,
        "iterations_per_step": iterations, "step_us": step_us, "sim_s_per_wall_s": h_us / step_us,
        "target_sim_s_per_wall_s": TARGETS_X[fidelity], "step_budget_us": h_us / TARGETS_X[fidelity],
        "force_evaluation_us": per_eval_us["all"], "evaluation_setup_us": per_eval_us["set-up"], "parts_us": parts,
        "parts_sum_us": parts_sum_us, "python_call_evaluation_us": best_s["python"] / PY_CALLS * 1e6,
        "correction_algebra_us": math.nan, "spin_update_us": math.nan, "spin_every_steps": stepper.spin_every,
        "full_refresh_us": math.nan, "refresh_every_steps": stepper.refresh_every,
        "relinearizations_per_step_us": math.nan, "repeats": repeats, "states": N_STATES}
    rest = step_us - iterations * parts_sum_us
    if "corrections" in best_s:
        res["correction_algebra_us"] = best_s["corrections"] / N_CORRECTIONS * 1e6
        res["full_refresh_us"] = best_s["full refresh"] / N_REFRESH * 1e6
        per_step = res["full_refresh_us"] / stepper.refresh_every
        if "spin update" in best_s:
            res["spin_update_us"] = best_s["spin update"] / N_REFRESH * 1e6
            per_step += res["spin_update_us"] / stepper.spin_every
        res["relinearizations_per_step_us"] = per_step
        rest -= iterations * res["correction_algebra_us"] + per_step
    res["rest_of_step_us"] = rest
    return res


def format_result(r: dict) -> str:
    step = r["step_us"]
    it = r["iterations_per_step"]
    share = lambda us: f"{us / step * 100.0:5.1f} %"  # noqa: E731
    lines = [f"{r['fidelity']} ({r['dofs']} DOFs, {r['rank_rows']} rank rows, h = {r['h_us']:.1f} us, {it:.3f} "
             f"iterations/step): a step {step:.3f} us ({r['sim_s_per_wall_s']:.1f} x real time); "
             f"{r['target_sim_s_per_wall_s']:g} x allows {r['step_budget_us']:.3f} us",
             f"  one force evaluation (compiled loop, {r['states']} recorded states) {r['force_evaluation_us']:.3f} us;"
             f" its set-up (zeroing, libm cos/sin) {r['evaluation_setup_us']:.3f} us, then, x {it:.2f} per step:"]
    for part, p in r["parts_us"].items():
        lines.append(f"    {part:<24} ({p['count']:>2}) {p['us']:7.3f} us  {share(it * p['us'])} of a step")
    lines.append(f"    {'sum':<29} {r['parts_sum_us']:7.3f} us  {share(it * r['parts_sum_us'])}")
    if not math.isnan(r["correction_algebra_us"]):
        lines.append(f"  a Newton correction's algebra (S^-1 r, the Woodbury system, x0 - W z) "
                     f"{r['correction_algebra_us']:.3f} us, x {it:.2f}: {share(it * r['correction_algebra_us'])}")
        spin = ("" if math.isnan(r["spin_update_us"]) else
                f"a spin update {r['spin_update_us']:.2f} us every {r['spin_every_steps']} steps, ")
        lines.append(f"  re-linearizations: {spin}a full refresh {r['full_refresh_us']:.2f} us every "
                     f"{r['refresh_every_steps']} steps: {r['relinearizations_per_step_us']:.3f} us per step, "
                     f"{share(r['relinearizations_per_step_us'])}")
    else:
        lines.append("  a Newton correction's algebra, re-linearizations: n/a (this revision's kernel lacks functions "
                     "they need)")
    lines.append(f"  the rest (turned cos/sin, the step's loops, set-ups) {r['rest_of_step_us']:.3f} us, "
                 f"{share(r['rest_of_step_us'])}")
    py_us = r["python_call_evaluation_us"]
    lines.append(f"  baseline: the same evaluation called from Python (solve_ivp's right-hand side) {py_us:.2f} us, "
                 f"{py_us / r['force_evaluation_us']:.1f} x the compiled loop's")
    return "\n".join(lines)


def _child(source: Path, env: dict, repeats: int) -> list[dict]:
    """This script's measurement in a process importing the package at `source`."""
    from baseline_tree import run_json
    return run_json(Path(__file__).resolve(), ["--repeats", str(repeats), "--json"], source, env)["results"]


def _best_of(results: list[list[dict]]) -> list[dict]:
    """Per fidelity, the best (least) of each time over the processes' results (a step's other figures with it)."""
    best = []
    for per_fid in zip(*results):
        b = dict(min(per_fid, key=lambda r: r["step_us"]))
        for key in ("force_evaluation_us", "evaluation_setup_us", "python_call_evaluation_us",
                    "correction_algebra_us", "spin_update_us", "full_refresh_us"):
            vals = [r[key] for r in per_fid if not math.isnan(r[key])]
            b[key] = min(vals) if vals else math.nan
        b["parts_us"] = {part: {"count": per_fid[0]["parts_us"][part]["count"],
                                "us": min(r["parts_us"][part]["us"] for r in per_fid)} for part in PARTS}
        best.append(b)
    return best


def compare(ref: str, rounds: int, repeats: int) -> dict:
    from baseline_tree import alternate
    sides = alternate(Path(__file__).resolve(), ref, rounds, ["--repeats", "1", "--json"],
                      ["--repeats", str(repeats), "--json"])
    return {label: _best_of([run["results"] for run in runs]) for label, runs in sides.items()}


def _cell(us: float) -> str:
    return f"{'n/a' if math.isnan(us) else f'{us:.3f}':>12}"


def format_comparison(best: dict) -> str:
    (now_label, now), (then_label, then) = best.items()
    rows = [("a step", "step_us"), ("one force evaluation", "force_evaluation_us"),
            ("a correction's algebra", "correction_algebra_us"), ("a spin update", "spin_update_us"),
            ("a full refresh", "full_refresh_us")]
    ref = then_label.removeprefix("baseline ")
    lines = [f"{'us':<24}" + "".join(f"{f:>24}" for f in FIDELITIES),
             f"{'':<24}" + "".join(f"{'this tree':>12}{ref[:11]:>12}" for _ in FIDELITIES)]
    for name, key in rows:
        cells = "".join(f"{_cell(a[key])}{_cell(b[key])}" for a, b in zip(now, then))
        lines.append(f"{name:<24}{cells}")
    for a, b in zip(now, then):
        lines.append(f"{a['fidelity']}: {a['sim_s_per_wall_s']:.1f} x real time against {b['sim_s_per_wall_s']:.1f} x "
                     f"({b['step_us'] / a['step_us']:.2f} x; target {a['target_sim_s_per_wall_s']:g} x)")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=9, help="rounds in a process; each figure is the best (default 9)")
    ap.add_argument("--baseline", metavar="REF", help="a git revision to measure beside the working tree, by turns")
    ap.add_argument("--rounds", type=int, default=3, help="with --baseline: processes per side (default 3)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a report")
    args = ap.parse_args()
    for name in ("repeats", "rounds"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} {getattr(args, name)}: must be at least 1")
    if args.baseline:
        best = compare(args.baseline, args.rounds, args.repeats)
        if args.json:
            print(json.dumps(best, indent=2))
            return
        print(f"bench_step_parts: seed002_rv at {INPUT_RPM:g} rpm, rated load, one core; the best of {args.rounds} "
              f"processes per side, alternating, of {args.repeats} rounds each")
        for label, results in best.items():
            print(f"== {label}")
            print("\n".join(format_result(r) for r in results))
        print(format_comparison(best))
        return
    with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():
        results = [measure(fid, args.repeats) for fid in FIDELITIES]
    if args.json:
        print(json.dumps({"preset": "seed002_rv", "input_rpm": INPUT_RPM, "results": results}, indent=2))
        return
    print(f"bench_step_parts: seed002_rv at {INPUT_RPM:g} rpm, rated load, one core (best of {args.repeats})")
    for r in results:
        print(format_result(r))


if __name__ == "__main__":
    main()
