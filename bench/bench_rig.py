"""Rig speed benchmark (all sensors at default rates), printing its figures.

    python bench/bench_rig.py [--json]
"""

import json
import sys

from rv_rig.bench import bench_rig, format_rig

if __name__ == "__main__":
    result = bench_rig()
    print(json.dumps(result, indent=2) if "--json" in sys.argv else format_rig(result))
