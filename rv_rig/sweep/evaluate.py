"""One case: the preset with the case's parameter values, a steady operating point (the study's, with the case's
speed or load where the study varies them), the figures. A top-level, picklable function, so that any executor
(process pool, Dask worker) runs the same code on the same inputs."""

from __future__ import annotations

import math

import numpy as np

from rv_analysis.efficiency import efficiency_figures
from rv_analysis.stiffness import dynamic_stiffness
from rv_analysis.te import transmission_error
from rv_rig.sweep.study import Case, Study, apply, case_operating_point
from rv_sim_node.dynamics import Simulator, SteadyCase, build_model


def evaluate_case(study: Study, case: Case) -> dict:
    """{case, parameters..., figures..., ok, error} for one case (the model's own outputs, no sensor noise)."""
    row: dict = {"case": case.index, **case.values}
    refs = {p.name: p for p in study.params}
    try:
        red = apply(study.reducer, [(refs[n], v) for n, v in case.values.items()])
        input_rpm, load_nm = case_operating_point(study, case.values)
        res = Simulator(build_model(red), **study.integrator).run_steady(
            SteadyCase(input_rpm, load_nm, study.duration_s))
        sel = res.t_s >= study.settle_s
        k = dynamic_stiffness(res.torque_out_nm[sel], res.theta_in_rad[sel], res.theta_out_rad[sel], res.model.ratio,
                              res.t_s[sel])
        te = transmission_error(res.t_s[sel], res.theta_in_rad[sel], res.theta_out_rad[sel], res.model.ratio)
        figures = {"dynamic_stiffness_mean_nm_per_arcmin": k.mean_nm_per_arcmin,
                   "dynamic_stiffness_pp_nm_per_arcmin": k.peak_to_peak_nm_per_arcmin,
                   "te_pp_arcsec": te.peak_to_peak_arcsec, "te_rms_arcsec": te.rms_arcsec,
                   "twist_mean_arcmin": k.mean_twist_arcmin}
        no_load = False
        if "efficiency" in study.figures or "input_torque_mean_nm" in study.figures:
            # as the analysis of a run: no efficiency at no load (the output power's ratio to the input's is then
            # the load's speed ripple), whose case gives the no-load running torque instead
            eff = efficiency_figures(res.t_s[sel], res.theta_in_rad[sel], res.theta_out_rad[sel],
                                     res.torque_in_nm[sel], res.torque_out_nm[sel],
                                     rated_torque_nm=red.rated.torque_nm)
            no_load = math.isfinite(eff.no_load_running_torque_nm)
            figures["efficiency"] = eff.efficiency
            figures["input_torque_mean_nm"] = eff.input_torque_mean_nm
        if study.stiffness_lowpass_hz is not None:
            # the whole run feeds the filter, the window after settle_s gives the figures
            k_lp = dynamic_stiffness(res.torque_out_nm, res.theta_in_rad, res.theta_out_rad, res.model.ratio,
                                     res.t_s, lowpass_hz=study.stiffness_lowpass_hz, settle_s=study.settle_s)
            figures["dynamic_stiffness_lowpass_mean_nm_per_arcmin"] = k_lp.mean_nm_per_arcmin
            figures["dynamic_stiffness_lowpass_pp_nm_per_arcmin"] = k_lp.peak_to_peak_nm_per_arcmin
        row.update({f: float(figures[f]) for f in study.figures})
        row["unconverged_steps"] = int(res.stats["unconverged_steps"])
        row["steps"] = int(res.stats["steps"])
        row["h_s"] = float(res.plan.h_s)
        row["ok"] = bool(all(math.isfinite(row[f]) for f in study.figures if not (no_load and f == "efficiency")))
        row["error"] = ""
    except Exception as exc:  # noqa: BLE001 - one failed case is a row, not a failed study
        row.update({f: np.nan for f in study.figures})
        row["ok"] = False
        row["error"] = f"{type(exc).__name__}: {exc}"
    return row
