"""Sweep throughput: cases per minute with 1 and 2 workers, local process pool and Dask LocalCluster, on the same
study (seed000_errors, 25 cases), so that the scaling with cores is visible.

    python bench/bench_sweep.py [--study NAME_OR_FILE]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from rv_rig.sweep.executors import DaskExecutor, LocalExecutor
from rv_rig.sweep.run import run_study
from rv_rig.sweep.study import load_study


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default="seed000_errors", help="a shipped study or a study file (default "
                    "seed000_errors)")
    args = ap.parse_args(argv)
    study = load_study(args.study)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, ex in (("local", LocalExecutor(1)), ("local", LocalExecutor(2)), ("dask", DaskExecutor(workers=1)),
                         ("dask", DaskExecutor(workers=2))):
            t0 = time.perf_counter()
            s = run_study(study, Path(tmp) / f"{name}{ex.workers}", ex, progress=False)
            wall = time.perf_counter() - t0
            rows.append((name, ex.workers, s["cases"], wall))
            print(f"{name:5s} {ex.workers} worker(s): {s['cases']} cases in {wall:6.2f} s = "
                  f"{s['cases'] / wall * 60:7.1f} cases/min (including pool/cluster start-up)")
    base = {n: c / w for n, k, c, w in rows if k == 1}
    for n, k, c, w in rows:
        if k == 2:
            print(f"{n}: 2 workers are {c / w / base[n]:.2f}x one worker")


if __name__ == "__main__":
    main()
