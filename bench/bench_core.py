"""Dynamics-core speed benchmark; prints its figures and the solve_ivp baseline measured in the same run.

    python bench/bench_core.py [--json]
"""

import json
import sys

from rv_rig.bench import bench_core, format_core

if __name__ == "__main__":
    result = bench_core()
    print(json.dumps(result, indent=2) if "--json" in sys.argv else format_core(result))
