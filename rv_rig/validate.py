"""`rv-rig validate`: the seeds' studies reproduced with the presets, model and paper side by side."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rv_msgs_py.definitions import twist_rad
from rv_msgs_py.units import RAD_PER_ARCMIN
from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
from rv_sim_node.dynamics.modal import modal_analysis
from rv_sim_node.kinematics import characteristic_frequencies
from rv_sim_node.params import load_reducer

if TYPE_CHECKING:
    from rv_rig.sweep.study import Study
    from rv_sim_node.rig.program import Program

Progress = Callable[[str], None]  # a line of progress for the user

SEED002_TABLE4_HZ = {"input_shaft_hz": 20.25, "output_hz": 0.25, "crank_rotation_hz": 10.0,
                     "first_stage_mesh_hz": 320.0, "second_stage_mesh_hz": 390.0, "pin_pass_hz": 400.0}
SEED001_TABLE2_HZ = [906, 1771, 4749, 6592, 8234, 8249, 9471, 36946]


@dataclass(frozen=True)
class PaperSweep:
    """One of seed 000 section 4's sweeps as the paper gives it: peak-to-peak and mean dynamic stiffness
    (Nm/arcmin) per error value, the slope as printed, and its finding in words."""

    pp_nm_per_arcmin: tuple[float, ...]
    mean_nm_per_arcmin: tuple[float, ...]
    slope_printed: str
    finding: str


SEED000_SWEEPS = {
    "e_rep_m": PaperSweep((0.39, 0.40, 0.41, 0.42, 0.43), (74.32, 74.31, 74.33, 74.30, 74.32), "1000 N/arcmin",
                          "p-p rises, mean unchanged"),
    "e_rec_m": PaperSweep((0.57, 0.60, 0.64, 0.68, 0.71), (74.34, 74.35, 74.33, 74.34, 74.33), "3500 N/arcmin",
                          "p-p rises, 3.5x E_rep's slope; mean unchanged"),
    "e_theta_ec_rad": PaperSweep((0.46, 0.47, 0.45, 0.48, 0.46), (74.30, 74.32, 74.31, 74.32, 74.30), "0 N/arcmin",
                                 "no significant effect"),
    "e_theta_eg_rad": PaperSweep((0.45, 0.46, 0.45, 0.44, 0.45), (74.30, 74.32, 74.31, 74.32, 74.30), "0 N/arcmin",
                                 "no obvious change"),
    "e_theta_ep_rad": PaperSweep((0.57, 0.56, 0.55, 0.53, 0.51), (74.30, 74.31, 74.30, 74.32, 74.30),
                                 "-3500 N/arcmin",
                                 "p-p falls, mean unchanged"),
}


def seed002_table4() -> dict:
    red = load_reducer("seed002_rv")
    cf = characteristic_frequencies(red, 1215.0).frequencies_hz()
    rows = [{"component": k, "model_hz": cf[k], "paper_hz": v, "match": abs(cf[k] - v) < 1e-9}
            for k, v in SEED002_TABLE4_HZ.items()]
    return {"study": "seed 002 Table 4 (seed002_rv at 1215 rpm)", "rows": rows,
            "all_match": all(r["match"] for r in rows)}


def seed001_table2(fidelity: str = "torsional") -> dict:
    """rv320e's modes beside seed 001 Table 2, with the rig's drive and load rotors free (the rig as built) and
    held (the reducer alone between a fixed input and a fixed output, which removes the rig's own modes)."""
    model = build_model(load_reducer("rv320e"), fidelity)
    free = modal_analysis(model)
    held = modal_analysis(model, held=[model.drive, model.load] + list(model.held))
    f, g = free.frequencies_hz(), held.frequencies_hz()
    rows = [{"mode": i + 1, "model_hz": f[i] if i < len(f) else None,
             "model_rotors_held_hz": g[i] if i < len(g) else None, "paper_hz": p}
            for i, p in enumerate(SEED001_TABLE2_HZ)]
    return {"study": f"seed 001 Table 2 (rv320e, {fidelity}, at rated load; rig rotors free ({free.rigid_modes} "
                     "rigid-body mode left out) and held)", "rows": rows,
            "note": "seed 001 gives no teeth, masses or stiffnesses: rv320e assumes them, so the frequencies are "
                    "compared, not fitted; the model also has the rig's drive and load inertias and the crank torsion "
                    "(with the rotors free, mode 1 is the load inertia on its coupling)."}


def seed000_sweeps(progress: Progress | None = None) -> dict:
    """Seed 000's five sweeps, run as the shipped study rv_rig/studies/seed000_errors.yaml (rv-rig sweep's
    machinery): K of eq. (8) in the full band and below the study's low-pass cut-off, beside the paper's figures."""
    import tempfile

    from rv_rig.sweep.executors import LocalExecutor
    from rv_rig.sweep.run import run_study
    from rv_rig.sweep.study import load_study

    study = load_study("seed000_errors")
    with tempfile.TemporaryDirectory() as tmp:
        summary = run_study(study, tmp, LocalExecutor(), progress=False)
        rows = [json.loads(line) for line in (Path(tmp) / "cases.jsonl").read_text().splitlines()]
    rows.sort(key=lambda r: r["case"])
    bands = {"full": ("dynamic_stiffness_mean_nm_per_arcmin", "dynamic_stiffness_pp_nm_per_arcmin"),
             "lowpass": ("dynamic_stiffness_lowpass_mean_nm_per_arcmin", "dynamic_stiffness_lowpass_pp_nm_per_arcmin")}
    studies = []
    for p in study.params:
        paper = SEED000_SWEEPS[p.field]
        mine = [r for r in rows if p.name in r]
        x = [p.from_si(r[p.name]) for r in mine]
        sl = summary["slopes"][p.name]
        sw = {"error": p.name, "values": x, "paper_pp_nm_per_arcmin": list(paper.pp_nm_per_arcmin),
              "paper_mean_nm_per_arcmin": list(paper.mean_nm_per_arcmin), "paper_pp_slope_printed": paper.slope_printed,
              "paper_pp_slope_from_its_table": float(np.polyfit(x, paper.pp_nm_per_arcmin, 1)[0]),
              "paper_finding": paper.finding,
              "slope_unit": "(Nm/arcmin)/mm" if p.name.endswith("_mm") else "(Nm/arcmin)/deg"}
        for band, (mean_f, pp_f) in bands.items():
            mean0 = mine[0][mean_f]
            sw[band] = {"mean_nm_per_arcmin": [r[mean_f] for r in mine], "pp_nm_per_arcmin": [r[pp_f] for r in mine],
                        "pp_slope": sl[pp_f]["slope"], "pp_slope_stderr": sl[pp_f]["slope_stderr"],
                        "pp_effect_over_range": sl[pp_f]["effect_over_range"],
                        "pp_effect_percent_of_mean": 100.0 * sl[pp_f]["effect_over_range"] / mean0,
                        "mean_slope": sl[mean_f]["slope"], "mean_effect_over_range": sl[mean_f]["effect_over_range"],
                        "mean_effect_percent": 100.0 * sl[mean_f]["effect_over_range"] / mean0}
        sw["unconverged_steps_max"] = max(int(r["unconverged_steps"]) for r in mine)
        sw["steps_per_case"] = max(int(r["steps"]) for r in mine)
        sw["h_s"] = float(mine[0]["h_s"])
        studies.append(sw)
        if progress:
            progress(f"seed 000 {p.name}: p-p slope below {study.stiffness_lowpass_hz:g} Hz "
                     f"{sw['lowpass']['pp_slope']:.4g} {sw['slope_unit']}")
    ripple = _seed000_full_band_ripple(study)
    k_ratio = studies[0]["lowpass"]["mean_nm_per_arcmin"][0] / SEED000_SWEEPS["e_rep_m"].mean_nm_per_arcmin[0]
    return {"study": f"seed 000 section 4 (rv_rig/studies/seed000_errors.yaml: {study.preset}, torsional, "
                     f"{study.input_rpm:g} rpm, {study.load_nm:g} Nm, {study.duration_s - study.settle_s:g} s window, "
                     f"step {studies[0]['h_s'] * 1e6:.3g} us)",
            "lowpass_hz": study.stiffness_lowpass_hz, "sweeps": studies, "full_band_ripple": ripple,
            "note": "The paper's slopes are printed in N/arcmin, i.e. (Nm/arcmin) per metre of error, 1000 N/arcmin "
                    "= 1 (Nm/arcmin)/mm; for the angle errors that unit cannot apply and its -3500 disagrees with its "
                    "own numbers (-15 (Nm/arcmin)/deg). The paper omits the bearing and mesh stiffness values and the "
                    f"operating point, so the preset assumes them (its K below {study.stiffness_lowpass_hz:g} Hz: "
                    f"{k_ratio:.1f}x the paper's): compare trends, not absolute values. The paper's K curves are "
                    "smooth and vary by under 1 %, the stiffness over the "
                    f"crank revolution; the model's K below {study.stiffness_lowpass_hz:g} Hz is that figure. "
                    "A crank-hole angle error moves the output against the input by a constant angle, which eq. (8) "
                    "reads as a change of the mean (E_theta_ec lowers it, E_theta_eg raises it); the paper's means "
                    "do not move. The full-band ripple's line lies 4 % below mode 2, so the response depends on how "
                    "exactly the step reproduces that mode's frequency: the study sets its own step (the file's "
                    "integrator block; README). Steps at the iteration limit are counted."}


def _seed000_full_band_ripple(study: Study) -> dict:
    """Where the full-band K ripple of the nominal PRVT comes from: the output torque's largest spectral line in the
    study's window, named after the characteristic frequencies, and the natural frequency nearest to it."""
    from rv_analysis.spectra import amplitude_spectrum, find_peaks

    model = build_model(study.reducer)
    res = Simulator(model, **study.integrator).run_steady(SteadyCase(study.input_rpm, study.load_nm, study.duration_s))
    sel = res.t_s >= study.settle_s
    fs = 1.0 / float(res.t_s[1] - res.t_s[0])
    cf = characteristic_frequencies(study.reducer, study.input_rpm).frequencies_hz()
    peaks = find_peaks(*amplitude_spectrum(res.torque_out_nm[sel], fs), cf, n=10, f_min=1.0)
    top = max(peaks, key=lambda pk: pk.amplitude)
    modes = modal_analysis(model, study.load_nm).frequencies_hz()
    near = int(np.argmin(np.abs(np.asarray(modes) - top.frequency)))
    tw = twist_rad(res.theta_in_rad[sel], res.theta_out_rad[sel], model.ratio) / RAD_PER_ARCMIN
    return {"line_hz": top.frequency, "label": top.label, "torque_amplitude_nm": top.amplitude,
            "torque_pp_nm": float(np.ptp(res.torque_out_nm[sel])), "twist_mean_arcmin": float(np.mean(tw)),
            "twist_pp_arcmin": float(np.ptp(tw)), "nearest_mode": near + 1, "nearest_mode_hz": float(modes[near])}


# ----- the rig studies (issue: virtual rig) -----
SEED001_TABLE4_UM = {"sun": (4.94, 5.12, 5.45), "planet1": (1.44, 1.52, 1.60), "disc1": (1.60, 1.65, 1.72),
                     "output": (3.27, 3.40, 3.55)}
SEED001_TABLE5_G = {500: 0.12, 800: 0.24, 1000: 0.59, 1200: 1.21, 1500: 1.60}
HOLD_S = 0.4


def _speed_program(speeds_rpm: list[float], load_percent: float = 100.0) -> Program:
    from rv_sim_node.rig.program import parse_program

    steps = [{"ramp_load": {"to_percent_rated": load_percent, "over_s": 0.05}}]
    for s in speeds_rpm:
        steps += [{"ramp_speed": {"to_rpm": s, "over_s": 0.2}}, {"hold": {"duration_s": HOLD_S + 0.1}}]
    return parse_program({"name": "validate_speeds", "steps": steps}, "validate")


def _hold_windows(speeds_rpm: list[float]) -> list[tuple[float, float]]:
    t, out = 0.05, []
    for _ in speeds_rpm:
        t += 0.2
        out.append((t + 0.1, t + 0.1 + HOLD_S))
        t += HOLD_S + 0.1
    return out


def seed001_vibration(fidelity: str = "bending_torsional", progress: Progress | None = None) -> dict:
    """Housing vibration of rv320e at seed 001's speeds, damping 0.03 and 0.06: RMS trend (Table 4's trend) and
    peak acceleration beside Table 5."""
    from rv_analysis.figures import analyze
    from rv_rig.reducer_info import reducer_info
    from rv_sim_node.rig import Rig
    from rv_sim_node.rig.program import apply_variant

    red = load_reducer("rv320e")
    speeds = sorted(SEED001_TABLE5_G)
    prog = _speed_program(speeds)
    rows = []
    for zeta in (0.03, 0.06):
        run = Rig(apply_variant(red, {"damping_ratio": zeta}), prog, fidelity=fidelity).collect()
        for rpm, win in zip(speeds, _hold_windows(speeds)):
            v = analyze({"accel": run.streams["accel"]}, reducer_info(red), t_range=win).vibration
            rows.append({"damping_ratio": zeta, "input_rpm": rpm, "rms_m_s2": v.rms_m_s2, "peak_g": v.peak_g,
                         "velocity_rms_mm_s": v.velocity_rms_mm_s, "paper_peak_g": SEED001_TABLE5_G[rpm]})
            if progress:
                progress(f"seed 001 rv320e zeta {zeta} {rpm} rpm: RMS {v.rms_m_s2:.4g} m/s^2, peak {v.peak_g:.3g} g")
    by = {z: [r for r in rows if r["damping_ratio"] == z] for z in (0.03, 0.06)}
    rising = all(all(a["rms_m_s2"] < b["rms_m_s2"] for a, b in zip(v[:3], v[1:3])) for v in by.values())
    damped = all(h["rms_m_s2"] < lo["rms_m_s2"] for h, lo in zip(by[0.06][:3], by[0.03][:3]))
    return {"study": f"seed 001 Tables 4-5 (rv320e, {fidelity}, rated load, housing accelerometer)", "rows": rows,
            "rms_rises_with_speed_500_800_1000": rising, "higher_damping_lowers_rms": damped,
            "note": "Table 4 reports displacement RMS of internal parts, which no rig sensor sees; the rig compares "
                    "its trend (rises with speed, falls with damping) in the housing acceleration. Table 5 is measured "
                    "peak acceleration on a real RV320E."}


def seed002_te_peaks(progress: Progress | None = None) -> dict:
    """TE spectrum of seed002_run on seed002_rv in steady state (0.2-0.8 s), without and with a machining error,
    peaks beside seed 002 Table 4."""
    import math

    from rv_analysis.figures import analyze
    from rv_rig.reducer_info import reducer_info
    from rv_sim_node.rig import Rig, load_program

    base = load_reducer("seed002_rv")
    cases = {"nominal": base,
             "gear hole angle error 0.002 deg (crank 1, disc 1)": dataclasses.replace(
                 base, errors=dataclasses.replace(base.errors, e_theta_eg_rad=math.radians(0.002)))}
    out = []
    for label, red in cases.items():
        run = Rig(red, load_program("seed002_run")).collect()
        te = analyze(run.streams, reducer_info(red), t_range=(0.2, 0.8)).te
        out.append({"case": label, "te_peak_to_peak_arcsec": te.peak_to_peak_arcsec,
                    "te_window_s": [te.t_start_s, te.t_end_s],
                    "peaks": [{"hz": p.frequency, "arcsec": p.amplitude, "label": p.label} for p in te.peaks]})
        if progress:
            progress(f"seed 002 TE ({label}): p-p {te.peak_to_peak_arcsec:.3f} arcsec")
    return {"study": "seed 002 TE spectrum (seed002_rv, seed002_run, 0.2-0.8 s) beside Table 4", "cases": out,
            "table4_hz": SEED002_TABLE4_HZ,
            "note": "Seed 002 sees crank-rotation harmonics (20, 30, 40 Hz), first-stage mesh harmonics (320, 640, "
                    "960 Hz) and a line near 390 Hz. The nominal model shows the first-stage mesh harmonics; "
                    "crank-rotation lines need a crank-frequency asymmetry, which a machining error gives (second "
                    "case). Lines above ~2 kHz are above the torsional fidelity's resolved band."}


def rv40e_hysteresis(progress: Progress | None = None) -> dict:
    from rv_analysis.figures import analyze
    from rv_rig.reducer_info import reducer_info
    from rv_sim_node.rig import Rig, load_program

    red = load_reducer("rv40e_class")
    run = Rig(red, load_program("hysteresis")).collect()
    h = analyze(run.streams, reducer_info(red)).hysteresis
    if progress:
        progress(f"rv40e_class hysteresis: {h.rigidity_nm_per_arcmin:.2f} Nm/arcmin, LM {h.lost_motion_arcmin:.3f}'")
    return {"study": "rv40e_class through the hysteresis program (simulated sensors)",
            "rigidity_nm_per_arcmin": h.rigidity_nm_per_arcmin, "lost_motion_arcmin": h.lost_motion_arcmin,
            "hysteresis_loss_arcmin": h.hysteresis_loss_arcmin, "catalogue_rigidity_band": [100, 130],
            "catalogue_lost_motion_band": [0.3, 0.6],
            "in_class": 100 <= h.rigidity_nm_per_arcmin <= 130 and 0.3 <= h.lost_motion_arcmin <= 0.6}


def run_all(progress: Progress | None = None) -> dict:
    return {"seed002_table4": seed002_table4(), "seed001_table2": seed001_table2(),
            "seed000_sweeps": seed000_sweeps(progress), "rv40e_hysteresis": rv40e_hysteresis(progress),
            "seed002_te_peaks": seed002_te_peaks(progress), "seed001_vibration": seed001_vibration(progress=progress)}
