"""The compiled kernel stays inside its arrays: every compiled path (kernel_bounds_cases.py: the presets, and variants
with Hertz pins, clearances and pin position errors) run with numba's bounds checking on, after a control that an
out-of-range write does raise there. The kernel runs unchecked and without reference counting, so an index past an
array's end reads or writes whatever lies there, silently (it did: work arrays sized from partial tables, a table row
taken from a NaN state). Checked, it raises IndexError. The checked build compiles once into .numba_boundscheck/
(1-2 min: its helpers are compiled as calls, not inlined, kernel.FORCE_INLINE; it never shares a cache with the
unchecked build), later runs load it. The run starts in the background at collection (conftest.py), beside the
rest of the suite; this test waits for it."""

from __future__ import annotations


def test_kernel_stays_in_bounds_under_numba_boundscheck(kernel_bounds_run):
    rc, out, err = kernel_bounds_run
    assert rc == 0, out[-2000:] + err[-6000:]
    assert out.startswith("bounds checking is on") and out.rstrip().endswith("all cases ran")
    assert out.count("steady runs") == 16  # 4 presets and 4 variants, 2 fidelities each
