"""The main job's CPU priorities: `rv-rig run` (seed002_run on seed002_rv, realtime pacing: the sim node, the
analysis node, the recorder and the run's own process on this host's cores) with the recorder and the analysis
node at nice +10 (the default, `--background-nice 10`) and, as the baseline in the same run, at the sim's own
priority (`--background-nice 0`), by turns. Prints per run the sim's account of its schedule from the run's summary
(`sim_schedule`: a control period's work, the wall time of stepping, sensors and publishing, p50, p99, max; overruns
and the worst schedule lag) and whether every sample arrived (the run's exit code), then each side's range.

    python bench/bench_priorities.py [--runs 3] [--nice 10]

DDS discovery stays on loopback, on a private domain (rv_rig.run.ros_env).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

from rv_rig.run import BACKGROUND_NICE, MAX_NICE, ros_env


def one_run(nice: int, bags: str, env: dict[str, str]) -> dict:
    """One `rv-rig run` with the background nodes at +nice: the sim's figures and the exit code."""
    p = subprocess.run([sys.executable, "-m", "rv_rig.cli", "run", "--bags", bags, "--background-nice", str(nice),
                        "--json"], env=env, capture_output=True, text=True, timeout=600)
    try:
        s = json.loads(p.stdout)["sim_schedule"]
    except (ValueError, KeyError):
        s = None
    if s is None:
        raise RuntimeError(f"rv-rig run (nice {nice}) gave no sim schedule (exit code {p.returncode}):\n"
                           f"{p.stderr[-2000:]}")
    return {"nice": nice, "exit_code": p.returncode, "overruns": s["overruns"], "max_lag_ms": s["max_lag_s"] * 1e3,
            "work_p50_ms": s["period_work_p50_s"] * 1e3, "work_p99_ms": s["period_work_p99_s"] * 1e3,
            "work_max_ms": s["period_work_max_s"] * 1e3}


def _range(runs: list[dict], key: str) -> str:
    vals = [r[key] for r in runs]
    return f"{min(vals):g}-{max(vals):g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="runs per side, by turns (default 3)")
    ap.add_argument("--nice", type=int, default=BACKGROUND_NICE, help="the background nodes' niceness on the "
                                                                      "measured side (default: rv-rig run's)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a report")
    args = ap.parse_args()
    if not 1 <= args.nice <= MAX_NICE or args.runs < 1:
        ap.error(f"--nice must be 1-{MAX_NICE} (0 is the baseline) and --runs at least 1")
    env = ros_env()
    sides: dict[int, list[dict]] = {args.nice: [], 0: []}
    with tempfile.TemporaryDirectory(prefix="rv-rig-bench-priorities-") as bags:
        for k in range(args.runs):
            for nice in sides:
                r = one_run(nice, bags, env)
                sides[nice].append(r)
                if not args.json:
                    print(f"run {k + 1}, background nice {nice:2d}: work p50 {r['work_p50_ms']:.3f} ms, p99 "
                          f"{r['work_p99_ms']:.3f} ms, max {r['work_max_ms']:.3f} ms; {r['overruns']} overruns, max "
                          f"lag {r['max_lag_ms']:.1f} ms; exit code {r['exit_code']}", flush=True)
    if args.json:
        print(json.dumps({str(n): runs for n, runs in sides.items()}, indent=2))
        return
    for nice, runs in sides.items():
        label = f"background nice {nice}" + (" (baseline: one priority)" if nice == 0 else " (rv-rig run's default)"
                                             if nice == BACKGROUND_NICE else "")
        print(f"{label}: work p99 {_range(runs, 'work_p99_ms')} ms, max {_range(runs, 'work_max_ms')} ms, p50 "
              f"{_range(runs, 'work_p50_ms')} ms; overruns {_range(runs, 'overruns')}; every sample received in "
              f"{sum(r['exit_code'] == 0 for r in runs)} of {len(runs)} runs")


if __name__ == "__main__":
    main()
