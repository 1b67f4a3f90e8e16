"""Hardware-in-the-loop latency over real DDS (localhost only, a private domain): an external output-position
controller closes a loop through the sim node at 1 kHz (one command per joint_states message), as in
tests/test_ros_closed_loop.py. Runs the default 1 ms control period and, as the baseline in the same run, a control
period of one block (10 ms: the sim takes commands and sends joint states only between blocks). Prints per run:

- command offset: a command's arrival -> the stamp of the first step that uses it (p50, p99; the sim's own figure);
- joint_states latency: a message's stamp -> its arrival at the controller (p50, p99);
- command-to-effect: the first command of the output step -> the input speed it sets seen in joint_states;
- the sim's overruns and worst schedule lag;
- the wall time of the sim's work in a control period (stepping, sensors, publishing; p50, p99).

    python bench/bench_hil.py [--runs 3] [--seconds 8]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from rosproc import run_position_loop  # noqa: E402

from rv_rig.run import ros_env  # noqa: E402

CASES = {"1 ms control period (default)": 0.001, "10 ms control period (baseline: per block)": 0.01}


def _ms(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f} ms"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3, help="runs per case, alternating")
    ap.add_argument("--seconds", type=float, default=8.0, help="sim time per run, s")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    env = ros_env()
    rows = []
    for run in range(args.runs):
        for name, period_s in CASES.items():
            res = run_position_loop(env, duration_s=args.seconds, control_period_s=period_s)
            off, js = res["command_offset_s"], res["js_latency_s"]
            m = re.search(r"(\d+) overruns.*max lag ([\d.]+) ms", res["sim_output"])
            if off is None or not len(js):
                print(f"{name}, run {run + 1}: no figures (sim exit {res['sim_returncode']}):\n"
                      f"{res['sim_output'][-1500:]}", file=sys.stderr)
                continue
            row = {"case": name, "control_period_s": period_s, "run": run + 1,
                   "commands_applied": res["commands_applied"],
                   "command_offset_p50_ms": off["p50"] * 1e3, "command_offset_p99_ms": off["p99"] * 1e3,
                   "joint_states_latency_p50_ms": float(np.percentile(js, 50)) * 1e3,
                   "joint_states_latency_p99_ms": float(np.percentile(js, 99)) * 1e3,
                   "joint_states_received": int(len(js)),
                   "command_to_effect_ms": (res["command_to_effect_s"] * 1e3
                                            if res["command_to_effect_s"] is not None else None),
                   "overruns": int(m.group(1)) if m else None, "max_lag_ms": float(m.group(2)) if m else None,
                   "period_work_p50_ms": res["period_work_s"]["p50"] * 1e3 if res["period_work_s"] else None,
                   "period_work_p99_ms": res["period_work_s"]["p99"] * 1e3 if res["period_work_s"] else None}
            rows.append(row)
            eff = row["command_to_effect_ms"]
            print(f"{name}, run {run + 1}: {row['commands_applied']} commands, offset p50 "
                  f"{row['command_offset_p50_ms']:.2f} ms p99 {row['command_offset_p99_ms']:.2f} ms; joint_states "
                  f"latency p50 {row['joint_states_latency_p50_ms']:.2f} ms p99 "
                  f"{row['joint_states_latency_p99_ms']:.2f} ms ({row['joint_states_received']} received); "
                  f"command-to-effect (median of its steps) {'n/a' if eff is None else f'{eff:.1f} ms'}; "
                  f"{row['overruns']} overruns, max lag {row['max_lag_ms']} ms; a period's work p50 "
                  f"{_ms(row['period_work_p50_ms'])} p99 {_ms(row['period_work_p99_ms'])}", file=sys.stderr,
                  flush=True)
    if args.json:
        print(json.dumps({"rows": rows, "seconds": args.seconds, "ros_domain_id": env["ROS_DOMAIN_ID"]}, indent=2))
        return
    for name in CASES:
        r = [x for x in rows if x["case"] == name]
        if not r:
            continue
        span = lambda k: f"{min(x[k] for x in r):.2f}-{max(x[k] for x in r):.2f}"  # noqa: E731
        eff = [x["command_to_effect_ms"] for x in r if x["command_to_effect_ms"] is not None]
        eff_text = f"{min(eff):.1f}-{max(eff):.1f} ms" if eff else "n/a"
        print(f"{name}: command offset p50 {span('command_offset_p50_ms')} ms; joint_states latency p50 "
              f"{span('joint_states_latency_p50_ms')} ms; command-to-effect {eff_text}; overruns "
              f"{min(x['overruns'] or 0 for x in r)}-{max(x['overruns'] or 0 for x in r)}; a period's work p50 "
              f"{span('period_work_p50_ms')} ms, p99 {span('period_work_p99_ms')} ms ({len(r)} runs)")


if __name__ == "__main__":
    main()
