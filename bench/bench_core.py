"""Dynamics-core speed benchmark; prints its figures and the solve_ivp baseline measured in the same run.

    python bench/bench_core.py [--json]

The same as `rv-rig bench core` (rv_rig.bench.bench_core).
"""

from __future__ import annotations

import argparse
import json

from rv_rig.bench import bench_core, format_core


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print JSON instead of a report")
    args = ap.parse_args(argv)
    result = bench_core()
    print(json.dumps(result, indent=2) if args.json else format_core(result))


if __name__ == "__main__":
    main()
