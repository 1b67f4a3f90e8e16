"""Realtime pacing drift: the sim node runs a long constant-speed program (default 600 s) in realtime pacing and
reports, when done, its lag behind the wall clock (final and worst) and its overruns.

    python bench/bench_realtime_drift.py [--seconds 600]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from rv_rig.run import _params, ros_env


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=600.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        prog = Path(tmp) / "steady.yaml"
        prog.write_text(f"name: steady\nsteps:\n  - ramp_speed: {{to_rpm: 1215, over_s: 0.1}}\n"
                        f"  - ramp_load: {{to_nm: 412, over_s: 0.1}}\n  - hold: {{duration_s: {args.seconds - 0.2}}}\n")
        out = subprocess.run([sys.executable, "-m", "rv_sim_node.node",
                              *_params(program=str(prog), exit_when_done=True)],
                             env=ros_env(), capture_output=True, text=True, timeout=args.seconds * 2 + 120)
    line = next((x for x in (out.stdout + out.stderr).splitlines() if "done at" in x), "")
    print(line)
    m = re.search(r"(\d+) overruns, drift ([-\d.]+) ms \(median lag ([-\d.]+) ms.*final lag ([-\d.]+) ms, "
                  r"max lag ([-\d.]+) ms", line)
    if m:
        print(f"realtime pacing over {args.seconds:g} s: drift {float(m.group(2)):.3f} ms (median schedule lag of the "
              f"last 5000 control periods minus the first 5000; target under 1 ms after 10 min); median lag "
              f"{float(m.group(3)):.3f} ms, final {float(m.group(4)):.3f} ms, worst {float(m.group(5)):.3f} ms; "
              f"{m.group(1)} control periods computed more than a block late")
    else:
        print(f"no summary line from the sim node (exit {out.returncode}):\n{(out.stdout + out.stderr)[-2000:]}")


if __name__ == "__main__":
    main()
