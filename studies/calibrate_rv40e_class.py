"""Reproduce the calibration of the rv40e_class preset.

Starts from seed002_rv (same geometry and rating: 412 Nm, ratio 81) and solves for the crank-bearing stiffness, which
no public source gives, so that the static curve with the input locked gives the RV-40E catalogue class torsional
rigidity: 115 Nm/arcmin (band 100-130). Prints the value written into rv_sim_node/presets/rv40e_class.yaml.

Lost motion (target band 0.3-0.6 arcmin at +-3 % rated) is NOT calibrated yet: it needs the pin clearance, and the
static solver does not yet converge reliably inside the clearance (see README, known limitations). Without clearance
the model's lost motion is the elastic part only (about 0.21 arcmin).

    python studies/calibrate_rv40e_class.py
"""

from rv_sim_node.params import load_reducer
from rv_sim_node.statics import calibrate_crank_bearing_stiffness


def main() -> None:
    base = load_reducer("seed002_rv")
    cal = calibrate_crank_bearing_stiffness(base, rigidity_target=115.0)
    print(f"crank_bearing_stiffness_n_m: {cal.crank_bearing_stiffness_n_m:.4e}")
    f = cal.figures
    print(f"-> torsional rigidity {f.torsional_rigidity_nm_per_arcmin:.2f} Nm/arcmin, lost motion "
          f"{f.lost_motion_arcmin:.3f} arcmin, twist at rated {f.twist_at_rated_arcmin:.3f} arcmin")


if __name__ == "__main__":
    main()
