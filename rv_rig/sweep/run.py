"""Run a study: cases on an executor with a progress line, resumable (finished cases are kept in cases.jsonl and
not computed again), then one tidy table (CSV and Parquet), a summary (JSON and Markdown) and plots."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import scipy.stats

from rv_analysis.results import dumps_strict
from rv_rig.sweep.executors import Executor
from rv_rig.sweep.study import Case, Study, cases as make_cases
from rv_sim_node.dynamics.integrator import PreparingHeartbeat, kernel_cache_note


def _fingerprint(study: Study) -> dict:
    return {"name": study.name, "preset": study.preset, "mode": study.mode, "figures": study.figures,
            "operating_point": [study.input_rpm, study.load_nm, study.duration_s, study.settle_s],
            "values": study.values, "distributions": {k: [d.kind, d.a, d.b] for k, d in study.distributions.items()},
            "samples": study.samples, "seed": study.seed}


def run_study(study: Study, out_dir: str | Path, executor: Executor, progress: bool = True) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fp_file = out / "study.json"
    fp = json.loads(json.dumps(_fingerprint(study)))
    if fp_file.exists() and json.loads(fp_file.read_text()) != fp:
        raise ValueError(f"{out} holds results of a different study: use another output directory")
    fp_file.write_text(json.dumps(fp, indent=1))
    all_cases = make_cases(study)
    done: dict[int, dict] = {}
    jl = out / "cases.jsonl"
    if jl.exists():
        for line in jl.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by an interruption
            if row.get("ok"):
                done[int(row["case"])] = row  # failed cases are tried again
    todo = [c for c in all_cases if c.index not in done]
    t0 = time.perf_counter()
    n_new = 0
    if progress and todo:
        print(f"  {study.name}: {len(todo)} case(s) to run on {executor.name} ({len(all_cases) - len(todo)} resumed); "
              f"{kernel_cache_note()}", file=sys.stderr, flush=True)

    def no_case_yet(elapsed_s: float) -> None:
        print(f"  {study.name}: no case finished yet after {elapsed_s:.0f} s (on the first run after an install "
              f"each worker compiles the dynamics kernel first)", file=sys.stderr, flush=True)

    # until the first case is in, a line every 30 s (a cold kernel compile in each worker is minutes of nothing
    # else); without progress output, no thread at all
    first_case = PreparingHeartbeat(no_case_yet if progress else None)
    with jl.open("a", encoding="utf-8") as f, first_case:
        for row in executor.run(study, todo):
            first_case.stop()
            f.write(json.dumps(row, default=float) + "\n")
            f.flush()
            done[int(row["case"])] = row
            n_new += 1
            if progress:
                el = time.perf_counter() - t0
                rate = n_new / el * 60 if el > 0 else 0.0
                eta = (len(todo) - n_new) / (n_new / el) if n_new and el > 0 else float("nan")
                print(f"\r  {study.name}: {len(done)}/{len(all_cases)} cases ({len(all_cases) - len(todo)} resumed), "
                      f"{rate:.1f} cases/min, ETA {eta:.0f} s   ", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    rows = [done[c.index] for c in all_cases]
    table = _write_table(out, study, rows)
    summary = summarize(study, all_cases, rows)
    summary.update({"cases": len(all_cases), "computed_now": n_new, "resumed": len(all_cases) - len(todo),
                    "executor": executor.name, "wall_s": time.perf_counter() - t0, "table": table})
    (out / "summary.json").write_text(dumps_strict(summary, indent=1))  # strict JSON: a figure not there is null
    (out / "summary.md").write_text(summary_markdown(study, summary))
    summary["plots"] = [str(p) for p in write_plots(study, rows, summary, out)]
    return summary


def _write_table(out: Path, study: Study, rows: list[dict]) -> dict:
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    cols = (["case"] + [p.name for p in study.params] + study.figures
            + ["unconverged_steps", "steps", "h_s", "ok", "error"])
    data = {c: [r.get(c, math.nan if c in study.figures or c in [p.name for p in study.params] else None)
                for r in rows] for c in cols}
    # parameters in the units the study wrote them in (e.g. mm, deg), as their column names say
    for p in study.params:
        data[p.name] = [p.from_si(v) if v is not None and v == v else math.nan for v in
                        ([r.get(p.name, math.nan) for r in rows])]
    tbl = pa.table(data)
    pq.write_table(tbl, out / "results.parquet")
    pacsv.write_csv(tbl, out / "results.csv")
    return {"csv": str(out / "results.csv"), "parquet": str(out / "results.parquet"), "rows": len(rows)}


def summarize(study: Study, all_cases: list[Case], rows: list[dict]) -> dict:
    s: dict = {"study": study.name, "mode": study.mode, "figures": study.figures, "failed_cases":
               [r["case"] for r in rows if not r.get("ok")]}
    if study.mode in ("one_at_a_time", "full_factorial"):
        per, held = {}, {}
        for p in study.params:
            x_si = np.array([r.get(p.name, math.nan) for r in rows], float)
            sel = np.isfinite(x_si)
            x = p.from_si(x_si[sel])
            if len(np.unique(x)) == 1:  # one value: a setting the study holds for every case, no sensitivity
                held[p.name] = float(x[0])
                continue
            per[p.name] = {}
            for f in study.figures:
                y = np.array([r[f] for r in rows], float)[sel]
                ok = np.isfinite(y)
                if ok.sum() >= 3 and np.ptp(x[ok]) > 0:
                    lr = scipy.stats.linregress(x[ok], y[ok])
                    per[p.name][f] = {"slope": lr.slope, "slope_stderr": lr.stderr, "intercept": lr.intercept,
                                      "effect_over_range": lr.slope * float(np.ptp(x[ok])), "r2": lr.rvalue ** 2}
                elif ok.sum() == 2 and np.ptp(x[ok]) > 0:
                    # two values (a "with and without"): the line through them, with no error estimate
                    (x0, x1), (y0, y1) = x[ok], y[ok]
                    slope = (y1 - y0) / (x1 - x0)
                    per[p.name][f] = {"slope": slope, "slope_stderr": math.nan, "intercept": y0 - slope * x0,
                                      "effect_over_range": slope * abs(x1 - x0), "r2": math.nan}
                else:
                    per[p.name][f] = {"slope": math.nan, "slope_stderr": math.nan, "effect_over_range": math.nan}
        s["slopes"] = per
        s["held"] = held
        s["ranking"] = {f: sorted(per, key=lambda n: -abs(per[n][f]["effect_over_range"])
                                  if math.isfinite(per[n][f]["effect_over_range"]) else 0.0) for f in study.figures}
    else:
        dist = {}
        for f in study.figures:
            y = np.array([r[f] for r in rows], float)
            y = y[np.isfinite(y)]
            d = {"mean": float(np.mean(y)), "std": float(np.std(y, ddof=1)) if len(y) > 1 else math.nan,
                 **{f"p{q}": float(np.percentile(y, q)) for q in (5, 50, 95)}}
            spec = study.specs.get(f)
            if spec:
                meets = np.ones(len(y), bool)
                if "min" in spec:
                    meets &= y >= spec["min"]
                if "max" in spec:
                    meets &= y <= spec["max"]
                d["share_meeting_spec"] = float(np.mean(meets))
                d["cases_meeting_spec"] = int(np.sum(meets))
                d["cases_with_figure"] = int(len(y))
            dist[f] = d
        s["distributions"] = dist
        # sensitivities: standardized regression coefficients of each figure on the drawn parameters
        X = np.array([[r[p.name] for p in study.params] for r in rows], float)
        Xs = (X - X.mean(0)) / np.where(X.std(0) > 0, X.std(0), 1.0)
        sens = {}
        for f in study.figures:
            y = np.array([r[f] for r in rows], float)
            ok = np.isfinite(y)
            if ok.sum() > len(study.params) + 1 and np.std(y[ok]) > 0:
                coef, *_ = np.linalg.lstsq(np.column_stack([Xs[ok], np.ones(ok.sum())]),
                                           (y[ok] - y[ok].mean()) / np.std(y[ok]), rcond=None)
                sens[f] = {p.name: float(c) for p, c in zip(study.params, coef[:-1])}
        s["sensitivities"] = sens
        s["ranking"] = {f: sorted(v, key=lambda n: -abs(v[n])) for f, v in sens.items()}
    return s


def summary_markdown(study: Study, s: dict) -> str:
    lines = [f"# {study.name}", "", study.description, "", f"{s['cases']} cases ({s['resumed']} resumed), executor "
             f"{s['executor']}, {s['wall_s']:.1f} s", ""]
    if "slopes" in s:
        lines += ["| parameter | figure | slope | +- | effect over the range | paper |", "|---|---|---|---|---|---|"]
        for p, figs in s["slopes"].items():
            for f, v in figs.items():
                paper = study.paper_slopes.get(p, "") if f == study.paper_slopes_figure else ""
                err = f"{v['slope_stderr']:.2g}" if math.isfinite(v["slope_stderr"]) else "-"
                lines.append(f"| {p} | {f} | {v['slope']:.4g} | {err} | {v['effect_over_range']:.4g} | {paper} |")
    if s.get("held"):
        lines += ["", "Held for every case: " + ", ".join(f"{p} = {v:g}" for p, v in s["held"].items())]
    if "distributions" in s:
        lines += ["| figure | mean | std | p5 | p50 | p95 | share meeting spec |", "|---|---|---|---|---|---|---|"]
        for f, d in s["distributions"].items():
            lines.append(f"| {f} | {d['mean']:.4g} | {d['std']:.3g} | {d['p5']:.4g} | {d['p50']:.4g} | "
                         f"{d['p95']:.4g} | {_spec_cell(study.specs.get(f), d)} |")
    lines += ["", "Sensitivity ranking (largest first): " + "; ".join(
        f"{f}: {', '.join(r)}" for f, r in s.get("ranking", {}).items())]
    return "\n".join(lines) + "\n"


def _spec_cell(spec: dict | None, d: dict) -> str:
    """The spec and how many cases meet it: '<= 3: 5 of 6 (83.3 %)'; empty without a spec."""
    if not spec or "share_meeting_spec" not in d:
        return ""
    bounds = " and ".join(f"{op} {spec[k]:g}" for k, op in (("min", ">="), ("max", "<=")) if k in spec)
    return f"{bounds}: {d['cases_meeting_spec']} of {d['cases_with_figure']} ({d['share_meeting_spec'] * 100:.1f} %)"


def write_plots(study: Study, rows: list[dict], s: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    varied = [p for p in study.params if p.name in s.get("slopes", {})]
    if varied:
        for f in study.figures:
            fig, axes = plt.subplots(1, len(varied), figsize=(3.2 * len(varied), 3), squeeze=False)
            for ax, p in zip(axes[0], varied):
                pts = [(p.from_si(r[p.name]), r[f]) for r in rows if p.name in r and r[p.name] == r[p.name]]
                if pts:
                    x, y = zip(*pts)
                    ax.plot(x, y, "o-")
                ax.set(xlabel=p.name, title=f"slope {s['slopes'][p.name][f]['slope']:.3g}")
            axes[0][0].set_ylabel(f)
            fig.tight_layout()
            path = out / f"{f}_vs_parameters.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            paths.append(path)
    for f in study.figures:
        eff = ({n: s["slopes"][n][f]["effect_over_range"] for n in s["slopes"]} if "slopes" in s
               else s.get("sensitivities", {}).get(f, {}))
        if not eff:
            continue
        names = sorted(eff, key=lambda n: abs(eff[n]) if math.isfinite(eff[n]) else 0.0)
        fig, ax = plt.subplots(figsize=(7, 0.5 * len(names) + 1.5))
        ax.barh(names, [eff[n] for n in names])
        ax.set(title=f"tornado: {f}", xlabel="effect over the range" if "slopes" in s else "standardized coefficient")
        fig.tight_layout()
        path = out / f"{f}_tornado.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    if "distributions" in s:
        for f in study.figures:
            y = [r[f] for r in rows if r[f] == r[f]]
            fig, ax = plt.subplots(figsize=(6, 3.5))
            ax.hist(y, bins=max(5, int(np.sqrt(len(y)))))
            ax.set(xlabel=f, ylabel="reducers", title=f"{study.name}: {f}")
            fig.tight_layout()
            path = out / f"{f}_histogram.png"
            fig.savefig(path, dpi=100)
            plt.close(fig)
            paths.append(path)
    return paths
