"""Issue 2's accuracy check over a whole second: seed002_rv at 1215 rpm and rated load, the kernel at its default
step against scipy solve_ivp (LSODA, rtol 1e-9) on the same equations; prints the largest TE and twist differences
(arcsec) and both wall times. Too long for the test suite (the tests compare 0.1 s).

    python bench/bench_accuracy.py [--duration S] [--fidelity torsional|bending_torsional] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from rv_msgs_py.units import rad_to_arcsec
from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
from rv_sim_node.dynamics.reference import solve_steady_reference
from rv_sim_node.params import load_reducer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--fidelity", default="torsional")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    red = load_reducer("seed002_rv")
    model = build_model(red, args.fidelity)
    case = SteadyCase(1215.0, red.rated.torque_nm, args.duration)
    sim = Simulator(model)
    res = sim.run_steady(case)
    t0 = time.perf_counter()
    ref = solve_steady_reference(model, case, res.t_s, rtol=1e-9)
    out = {"preset": "seed002_rv", "fidelity": args.fidelity, "duration_s": args.duration, "h_s": res.plan.h_s,
           "max_te_difference_arcsec": float(rad_to_arcsec(np.max(np.abs(ref.te_rad(model) - res.te_rad)))),
           "max_twist_difference_arcsec": float(rad_to_arcsec(np.max(np.abs(ref.twist_rad(model) - res.twist_rad)))),
           "te_peak_to_peak_arcsec": float(rad_to_arcsec(np.ptp(res.te_rad))),
           "kernel_wall_s": res.stats["wall_s"], "solve_ivp_wall_s": time.perf_counter() - t0,
           "target_arcsec": 0.05}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"bench accuracy: {out['preset']} {out['fidelity']}, {out['duration_s']:g} s at 1215 rpm, rated load, "
              f"h = {out['h_s'] * 1e6:.0f} us: max |TE - TE_ref| {out['max_te_difference_arcsec']:.4f} arcsec, max "
              f"|twist - twist_ref| {out['max_twist_difference_arcsec']:.4f} arcsec (TE p-p "
              f"{out['te_peak_to_peak_arcsec']:.2f} arcsec; target 0.05); kernel {out['kernel_wall_s']:.2f} s, "
              f"solve_ivp rtol 1e-9 {out['solve_ivp_wall_s']:.1f} s")


if __name__ == "__main__":
    main()
