"""Pipeline benchmark over real DDS (localhost only, a private domain): the highest accelerometer rate the sim node
and the analysis node sustain with zero sample loss, and the block latency from the last sample's stamp to its
arrival at the analysis node (p50, p99). Encoders and torque flanges stay at 10 kHz; 10 s of realtime pacing each.

    python bench/bench_pipeline.py [--seconds 10] [--rates 25600,51200,102400,204800]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from rosproc import run_rig  # noqa: E402

from rv_rig.run import ros_env  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rates", default="25600,51200,102400,204800,409600")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    env = ros_env()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        prog = Path(tmp) / "steady.yaml"
        prog.write_text(f"name: steady\nsteps:\n  - ramp_speed: {{to_rpm: 1215, over_s: 0.1}}\n"
                        f"  - ramp_load: {{to_nm: 412, over_s: 0.1}}\n  - hold: {{duration_s: {args.seconds - 0.2}}}\n")
        for rate in (float(r) for r in args.rates.split(",")):
            d = Path(tmp) / f"r{int(rate)}"
            d.mkdir()
            try:
                res = run_rig(env, d, str(prog), record=False, extra_sim={"accel_rate_hz": rate},
                              timeout=10 * args.seconds + 60)
            except AssertionError as exc:  # the sim could not keep up or failed: record it, go on
                rows.append({"accel_rate_hz": rate, "lost_samples": None, "error": str(exc)[-300:]})
                print(f"accelerometer {rate:8.0f} Hz: failed: {str(exc)[-200:]}", file=sys.stderr, flush=True)
                continue
            lost = sum(c["missing"] for c in res["counts"].values())
            rows.append({"accel_rate_hz": rate, "lost_samples": lost,
                         "accel_samples": res["counts"]["accel"]["samples"],
                         "latency_p50_ms": res["block_latency_s"].get("p50", float("nan")) * 1e3,
                         "latency_p99_ms": res["block_latency_s"].get("p99", float("nan")) * 1e3})
            r = rows[-1]
            print(f"accelerometer {rate:8.0f} Hz x 3: {r['accel_samples']} samples, {lost} lost, block latency p50 "
                  f"{r['latency_p50_ms']:.1f} ms, p99 {r['latency_p99_ms']:.1f} ms", file=sys.stderr, flush=True)
    ok = [r["accel_rate_hz"] for r in rows if r.get("lost_samples") == 0]
    summary = {"rows": rows, "highest_zero_loss_accel_rate_hz": max(ok) if ok else None, "seconds": args.seconds,
               "ros_domain_id": env["ROS_DOMAIN_ID"]}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"highest sustained accelerometer rate with zero loss: {summary['highest_zero_loss_accel_rate_hz']} Hz "
              f"(tried {args.rates}; {args.seconds:g} s each, realtime pacing, encoders/torque at 10 kHz)")


if __name__ == "__main__":
    main()
