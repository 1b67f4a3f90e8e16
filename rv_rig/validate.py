"""`rv-rig validate`: the seeds' studies reproduced with the presets, model and paper side by side."""

from __future__ import annotations

import dataclasses

import numpy as np

from rv_msgs_py.units import RAD_PER_ARCMIN, RAD_PER_DEG
from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
from rv_sim_node.dynamics.modal import modal_analysis
from rv_sim_node.kinematics import characteristic_frequencies
from rv_sim_node.params import load_reducer

SEED002_TABLE4_HZ = {"input_shaft_hz": 20.25, "output_hz": 0.25, "crank_rotation_hz": 10.0,
                     "first_stage_mesh_hz": 320.0, "second_stage_mesh_hz": 390.0, "pin_pass_hz": 400.0}
SEED001_TABLE2_HZ = [906, 1771, 4749, 6592, 8234, 8249, 9471, 36946]
# seed 000 section 4: error values, peak-to-peak and mean dynamic stiffness (Nm/arcmin), slope as printed
SEED000_SWEEPS = {
    "e_rep_m": ([0.0, 0.01e-3, 0.02e-3, 0.03e-3, 0.04e-3], [0.39, 0.40, 0.41, 0.42, 0.43],
                [74.32, 74.31, 74.33, 74.30, 74.32], "1000 N/arcmin"),
    "e_rec_m": ([0.0, 0.01e-3, 0.02e-3, 0.03e-3, 0.04e-3], [0.57, 0.60, 0.64, 0.68, 0.71],
                [74.34, 74.35, 74.33, 74.34, 74.33], "3500 N/arcmin"),
    "e_theta_ec_rad": ([v * RAD_PER_DEG for v in (0, 0.001, 0.002, 0.003, 0.004)], [0.46, 0.47, 0.45, 0.48, 0.46],
                       [74.30, 74.32, 74.31, 74.32, 74.30], "0 N/arcmin"),
    "e_theta_eg_rad": ([v * RAD_PER_DEG for v in (0, 0.001, 0.002, 0.003, 0.004)], [0.45, 0.46, 0.45, 0.44, 0.45],
                       [74.30, 74.32, 74.31, 74.32, 74.30], "0 N/arcmin"),
    "e_theta_ep_rad": ([v * RAD_PER_DEG for v in (0, 0.001, 0.002, 0.003, 0.004)], [0.57, 0.56, 0.55, 0.53, 0.51],
                       [74.30, 74.31, 74.30, 74.32, 74.30], "-3500 N/arcmin (printed; -15 (Nm/arcmin)/deg from its "
                       "own numbers)"),
}
SEED000_INPUT_RPM = 1215.0
SEED000_DURATION_S = 0.13
SEED000_SETTLE_S = 0.02


def seed002_table4() -> dict:
    red = load_reducer("seed002_rv")
    cf = characteristic_frequencies(red, 1215.0).frequencies_hz()
    rows = [{"component": k, "model_hz": cf[k], "paper_hz": v, "match": abs(cf[k] - v) < 1e-9}
            for k, v in SEED002_TABLE4_HZ.items()]
    return {"study": "seed 002 Table 4 (seed002_rv at 1215 rpm)", "rows": rows, "all_match": all(r["match"] for r in rows)}


def seed001_table2(fidelity: str = "torsional") -> dict:
    res = modal_analysis(build_model(load_reducer("rv320e"), fidelity))
    f = res.frequencies_hz()
    rows = [{"mode": i + 1, "model_hz": f[i] if i < len(f) else None, "paper_hz": p}
            for i, p in enumerate(SEED001_TABLE2_HZ)]
    return {"study": f"seed 001 Table 2 (rv320e, {fidelity}, at rated load, rig rotors free; "
                     f"{res.rigid_modes} rigid-body mode left out)", "rows": rows,
            "note": "seed 001 gives no teeth, masses or stiffnesses: rv320e assumes them, so the frequencies are "
                    "compared, not fitted; the model also has the rig's drive and load inertias and the crank torsion."}


def _stiffness_figures(reducer) -> tuple[float, float]:
    model = build_model(reducer)
    res = Simulator(model).run_steady(SteadyCase(SEED000_INPUT_RPM, reducer.rated.torque_nm, SEED000_DURATION_S))
    k = res.dynamic_stiffness_nm_per_rad[res.t_s >= SEED000_SETTLE_S] * RAD_PER_ARCMIN
    return float(np.nanmean(k)), float(np.nanmax(k) - np.nanmin(k))


def seed000_sweeps(progress=None) -> dict:
    base = load_reducer("seed000_prvt")
    studies = []
    for name, (values, paper_pp, paper_mean, paper_slope) in SEED000_SWEEPS.items():
        means, pps = [], []
        for v in values:
            red = dataclasses.replace(base, errors=dataclasses.replace(base.errors, **{name: v}))
            m, pp = _stiffness_figures(red)
            means.append(m)
            pps.append(pp)
            if progress:
                progress(f"seed 000 {name} = {v:.3g}: mean {m:.3f}, p-p {pp:.4f} Nm/arcmin")
        unit = 1e-3 if name.endswith("_m") else RAD_PER_DEG  # slope per mm or per degree
        x = np.asarray(values) / unit
        slope_pp = float(np.polyfit(x, pps, 1)[0])
        slope_mean = float(np.polyfit(x, means, 1)[0])
        studies.append({
            "error": name, "values": values, "model_mean_nm_per_arcmin": means, "model_pp_nm_per_arcmin": pps,
            "paper_mean_nm_per_arcmin": paper_mean, "paper_pp_nm_per_arcmin": paper_pp,
            "model_pp_slope": slope_pp, "model_mean_slope": slope_mean,
            "slope_unit": "(Nm/arcmin)/mm" if name.endswith("_m") else "(Nm/arcmin)/deg",
            "paper_pp_slope_printed": paper_slope,
            "paper_pp_slope_from_its_table": float(np.polyfit(x, paper_pp, 1)[0])})
    return {"study": f"seed 000 section 4 (seed000_prvt, torsional, {SEED000_INPUT_RPM:g} rpm, rated "
                     f"{base.rated.torque_nm:g} Nm, {SEED000_DURATION_S - SEED000_SETTLE_S:g} s window)",
            "sweeps": studies,
            "note": "The paper's slopes are printed in N/arcmin, i.e. (Nm/arcmin) per metre of error, 1000 N/arcmin = "
                    "1 (Nm/arcmin)/mm; for the angle errors that unit cannot apply and its -3500 disagrees with its own "
                    "numbers (-15 (Nm/arcmin)/deg). The paper omits the bearing and mesh stiffness values and the "
                    "operating point, so the preset assumes them: compare trends, not absolute values."}


def run_all(progress=None) -> dict:
    return {"seed002_table4": seed002_table4(), "seed001_table2": seed001_table2(),
            "seed000_sweeps": seed000_sweeps(progress)}
