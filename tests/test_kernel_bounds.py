"""The compiled kernel stays inside its arrays: every compiled path (kernel_bounds_cases.py: the presets, and variants
with Hertz pins, clearances and pin position errors) run with numba's bounds checking on, after a control that an
out-of-range write does raise there. The kernel runs unchecked and without reference counting, so an index past an
array's end reads or writes whatever lies there, silently (it did: work arrays sized from partial tables, a table row
taken from a NaN state). Checked, it raises IndexError. The checked build compiles once into .numba_boundscheck/
(about 2 min; it never shares a cache with the unchecked build), later runs load it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def test_kernel_stays_in_bounds_under_numba_boundscheck():
    env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=str(HERE.parent / ".numba_boundscheck"))
    proc = subprocess.run([sys.executable, str(HERE / "kernel_bounds_cases.py")], env=env, capture_output=True,
                          text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-6000:]
    assert proc.stdout.startswith("bounds checking is on") and proc.stdout.rstrip().endswith("all cases ran")
    assert proc.stdout.count("steady runs") == 14  # 4 presets and 3 variants, 2 fidelities each
