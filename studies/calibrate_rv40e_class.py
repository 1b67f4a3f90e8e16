"""Reproduce the calibration of the rv40e_class preset.

Starts from seed002_rv (same geometry and rating: 412 Nm, ratio 81) and solves for the two values no public source
gives, the crank-bearing stiffness (it dominates the compliance) and the pin clearance (profile modification, which
makes the lost motion), so that the static curve with the input locked gives the RV-40E catalogue class: torsional
rigidity 115 Nm/arcmin (band 100-130) and lost motion 0.45 arcmin at +-3 % rated torque (band 0.3-0.6).
Prints the values written into rv_sim_node/presets/rv40e_class.yaml.

    python studies/calibrate_rv40e_class.py
"""

from rv_sim_node.params import load_reducer
from rv_sim_node.statics import calibrate_stiffness_and_clearance


def main() -> None:
    base = load_reducer("seed002_rv")
    cal = calibrate_stiffness_and_clearance(base, rigidity_target=115.0, lost_motion_target=0.45)
    print(f"crank_bearing_stiffness_n_m: {cal.crank_bearing_stiffness_n_m:.5e}")
    print(f"pin_clearance_m: {cal.pin_clearance_m:.5e}")
    f = cal.figures
    print(f"-> torsional rigidity {f.torsional_rigidity_nm_per_arcmin:.2f} Nm/arcmin, lost motion "
          f"{f.lost_motion_arcmin:.3f} arcmin, twist at rated {f.twist_at_rated_arcmin:.3f} arcmin")


if __name__ == "__main__":
    main()
