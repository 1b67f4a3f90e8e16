"""Rig speed benchmark (all sensors at default rates), printing its figures: seed002_rv in 10 ms blocks and, by turns,
in the sim node's 1 ms control periods, and the heat balance's cost (rv_rig.bench.bench_rig). With --baseline REF,
the same measurement for a git revision as well: the two trees by turns in alternating processes (--rounds per
side), each side's best; the baseline's kernel compiles first into a temporary NUMBA_CACHE_DIR (3-5 min).

    python bench/bench_rig.py [--repeats N] [--sim-s S] [--baseline REF [--rounds N]] [--json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def compare(ref: str, rounds: int, args: list[str]) -> dict[str, list[dict]]:
    """Each side's runs of this script's measurement (`args`), alternating, after one short warm-up run each."""
    from baseline_tree import alternate
    return alternate(Path(__file__).resolve(), ref, rounds, ["--json", "--repeats", "1", "--sim-s", "0.2"],
                     ["--json", *args])


def format_comparison(sides: dict[str, list[dict]]) -> str:
    """Per side, the best 10 ms block run and the best control period over its processes, and the ratios."""
    best = {}
    for label, runs in sides.items():
        best[label] = (max(r["sim_s_per_wall_s"] for r in runs),
                       min(r["control_period"]["wall_s_per_period"] for r in runs))
    (now_label, (now_blk, now_per)), (then_label, (then_blk, then_per)) = best.items()
    period_ms = next(iter(sides.values()))[0]["control_period"]["period_s"] * 1e3
    lines = [f"bench_rig: seed002_rv torsional, all sensors; the best of {len(sides[now_label])} processes per side, "
             "alternating"]
    for label, (blk, per) in best.items():
        lines.append(f"  {label:<24} {blk:6.2f} x real time in 10 ms blocks; {per * 1e6:6.1f} us per {period_ms:g} ms "
                     f"control period ({period_ms * 1e-3 / per:.2f} x real time)")
    lines.append(f"  this tree against {then_label.removeprefix('baseline ')}: {now_blk / then_blk:.3f} x in blocks, "
                 f"{then_per / now_per:.3f} x in control periods")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=None, help="stretches per figure, each the best (default: the "
                                                              "bench's own)")
    ap.add_argument("--sim-s", type=float, default=2.0, help="sim seconds per stretch in blocks (control periods: a "
                                                             "quarter of it; default 2)")
    ap.add_argument("--baseline", metavar="REF", help="a git revision to measure beside the working tree, by turns")
    ap.add_argument("--rounds", type=int, default=3, help="with --baseline: processes per side (default 3)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a report")
    args = ap.parse_args()
    if args.repeats is not None and args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: must be at least 1")
    if args.rounds < 1:
        ap.error(f"--rounds {args.rounds}: must be at least 1")
    if not args.sim_s > 0.0:
        ap.error(f"--sim-s {args.sim_s}: must be positive")
    passed = ["--sim-s", repr(args.sim_s)] + (["--repeats", str(args.repeats)] if args.repeats else [])
    if args.baseline:
        sides = compare(args.baseline, args.rounds, passed)
        print(json.dumps(sides, indent=2) if args.json else format_comparison(sides))
        return
    from rv_rig.bench import bench_rig, format_rig
    result = bench_rig(sim_s=args.sim_s, **({"repeats": args.repeats} if args.repeats else {}))
    print(json.dumps(result, indent=2) if args.json else format_rig(result))


if __name__ == "__main__":
    main()
