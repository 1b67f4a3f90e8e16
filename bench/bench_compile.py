"""Cold-compile benchmark of the dynamics kernel: what the first run after an install (or after any edit of
kernel.py) waits for, stage by stage, and which compiled functions take the time; then the same stages on the warm
cache it left. With --baseline REF the same is measured in the same run, right after, for a git revision checked
out into a temporary worktree.

    python bench/bench_compile.py [--baseline REF] [--json]

Each side runs in its own process with a fresh, empty NUMBA_CACHE_DIR (a cold compile takes minutes).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from baseline_tree import REPO, baseline_tree


# Runs in the measured process: the stages a user meets (both fidelities of seed002_rv to their first step, a run's
# forces and element outputs, a rig's sensors), timed from the process start, and numba's compile events per
# function (a function's time includes the functions it compiles for its first call).
STAGES_SCRIPT = r"""
import collections, json, time
t0 = time.perf_counter()
from numba.core import event
per_function = collections.defaultdict(float)
started = {}
class Compiles(event.Listener):
    def on_start(self, e):
        started[id(e.data.get("dispatcher")), str(e.data.get("args"))] = time.perf_counter()
    def on_end(self, e):
        d = e.data.get("dispatcher")
        t = started.pop((id(d), str(e.data.get("args"))), time.perf_counter())
        per_function[getattr(getattr(d, "py_func", None), "__name__", str(d))] += time.perf_counter() - t
event.register("numba:compile", Compiles())
from rv_sim_node.params import load_reducer
from rv_sim_node.dynamics import build_model, Simulator, SteadyCase
from rv_sim_node.rig import Rig
stages = {"import": time.perf_counter() - t0}
red = load_reducer("seed002_rv")
for fid in ("torsional", "bending_torsional"):
    run = Simulator(build_model(red, fid)).run_steady(SteadyCase(1215.0, 412.0, 1e-3))
    stages[f"{fid} first step"] = time.perf_counter() - t0
    run.f
    run.elements
    stages[f"{fid} forces and element outputs"] = time.perf_counter() - t0
Rig(red).warm_up()
stages["rig warm-up"] = time.perf_counter() - t0
top = sorted(per_function.items(), key=lambda kv: -kv[1])[:8]
print("RESULT " + json.dumps({"stages_s": stages, "top_functions_s": top}))
"""


def measure(source: Path, cache_dir: Path) -> dict:
    """Runs STAGES_SCRIPT with the package at `source` on the NUMBA_CACHE_DIR `cache_dir`; its result dict."""
    env = os.environ | {"NUMBA_CACHE_DIR": str(cache_dir), "PYTHONPATH": str(source)}
    out = subprocess.run([sys.executable, "-c", STAGES_SCRIPT], env=env, cwd=tempfile.gettempdir(),
                         capture_output=True, text=True, timeout=3600)
    line = next((x for x in out.stdout.splitlines() if x.startswith("RESULT ")), None)
    if out.returncode != 0 or line is None:
        raise RuntimeError(f"the compile run at {source} failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(line[len("RESULT "):])


def bench_side(source: Path, label: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="rv-rig-numba-") as cache:
        print(f"{label}: cold compile (minutes) ...", file=sys.stderr, flush=True)
        cold = measure(source, Path(cache))
        print(f"{label}: warm start ...", file=sys.stderr, flush=True)
        warm = measure(source, Path(cache))
    return {"source": str(source), "cold": cold, "warm": warm}


def format_side(label: str, side: dict) -> str:
    lines = [f"{label} ({side['source']})", f"  {'stage (from process start)':<42}{'cold s':>10}{'warm s':>10}"]
    for stage, cold_s in side["cold"]["stages_s"].items():
        lines.append(f"  {stage:<42}{cold_s:>10.1f}{side['warm']['stages_s'][stage]:>10.2f}")
    lines.append("  slowest compiles (s, callees' included): " + ", ".join(
        f"{name} {s:.0f}" for name, s in side["cold"]["top_functions_s"]))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", metavar="REF", help="a git revision to measure beside the working tree")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args()
    # the baseline is checked out first, so that a revision git does not know ends the bench before any compile
    with baseline_tree(args.baseline, "bench_compile") if args.baseline else contextlib.nullcontext() as base:
        sides = {"this tree": bench_side(REPO, "this tree")}
        if base is not None:
            sides[f"baseline {args.baseline}"] = bench_side(base, f"baseline {args.baseline}")
    if args.json:
        print(json.dumps(sides, indent=2))
        return
    print("\n".join(format_side(label, side) for label, side in sides.items()))
    if args.baseline:
        now, then = (s["cold"]["stages_s"]["rig warm-up"] for s in sides.values())
        print(f"cold compile to a warm rig: {now:.0f} s against the baseline's {then:.0f} s ({then / now:.2f}x)")


if __name__ == "__main__":
    main()
