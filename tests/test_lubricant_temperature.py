"""The lubricant's viscosity at the case temperature (params.Friction: lubricant_viscosity_40c/100c_m2_s with
case_temperature_k, Walther's equation): the law, the file's degrees Celsius, the model and the no-load running torque
that follow it, a case changed in code, `rv-rig simulate`'s report and the shipped study over the temperature (the
files' errors: test_friction.py, test_bad_friction_parameters_name_the_field)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from rv_rig.sweep.executors import LocalExecutor
from rv_rig.sweep.run import run_study
from rv_rig.sweep.study import load_study, resolve_param
from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
from rv_sim_node.dynamics.outputs import friction_power_w
from rv_sim_node.params import ParameterError, load_reducer, preset_path
from rv_sim_node.params.reducer import BearingFriction, Friction, reducer_from_dict, walther_viscosity_m2_s

VG100 = (100e-6, 11.1e-6)  # an ISO VG 100 mineral oil at 40 C and 100 C, m2/s (viscosity index about 95)


def _walther_y(nu_m2_s: float) -> float:
    return math.log10(math.log10(nu_m2_s * 1e6 + 0.7))


def test_walther_goes_through_the_two_viscosities_on_a_straight_line_of_the_astm_chart():
    """ASTM D341's chart: log10(log10(nu + 0.7)) against log10(T) is a straight line; the law goes through the
    oil's two given points, and its other points lie on the line through them (fitted here independently)."""
    assert walther_viscosity_m2_s(313.15, *VG100) == pytest.approx(VG100[0], rel=1e-12)
    assert walther_viscosity_m2_s(373.15, *VG100) == pytest.approx(VG100[1], rel=1e-12)
    temps_k = np.array([253.15, 273.15, 293.15, 333.15, 353.15, 393.15])
    nus = np.array([walther_viscosity_m2_s(t, *VG100) for t in temps_k])
    assert np.all(np.diff(nus) < 0.0)  # an oil thins as it warms
    slope, intercept = np.polyfit(np.log10([313.15, 373.15]), [_walther_y(VG100[0]), _walther_y(VG100[1])], 1)
    assert np.allclose([_walther_y(n) for n in nus], slope * np.log10(temps_k) + intercept, rtol=0, atol=1e-12)
    # about 18x thicker at 0 C than at 40 C, 2.5x thinner at 60 C: the range that makes a cold reducer stiff to turn
    assert nus[1] / VG100[0] == pytest.approx(18.24, rel=0.01) and VG100[0] / nus[3] == pytest.approx(2.52, rel=0.01)


def _preset_data(name: str) -> dict:
    return yaml.safe_load(preset_path(name).read_text(encoding="utf-8"))


def _temperature_file(temperature_c: float) -> dict:
    """seed002_rv with only Palmgren's moment in its crank bearings (f0 6, dm 34 mm: assumptions of the test), its
    oil an ISO VG 100 one at the case temperature."""
    data = _preset_data("seed002_rv")
    data["friction"] = {"crank_bearings": {"viscous_factor_f0": 6, "pitch_diameter_mm": 34},
                        "lubricant_viscosity_40c_mm2_s": 100, "lubricant_viscosity_100c_mm2_s": 11.1,
                        "case_temperature_c": temperature_c}
    return data


def test_case_temperature_reads_in_celsius_and_sets_the_viscosity_of_the_bearings_moment():
    red = reducer_from_dict(_temperature_file(20.0), "test.yaml")
    fr = red.friction
    assert fr.case_temperature_k == pytest.approx(293.15, abs=1e-12)
    assert fr.lubricant_viscosity_40c_m2_s == pytest.approx(1e-4) and fr.lubricant_viscosity_m2_s is None
    assert fr.viscosity_m2_s == walther_viscosity_m2_s(293.15, 1e-4, 11.1e-6)
    coeff, w_min = fr.crank_bearings.viscous_moment_law(fr.viscosity_m2_s)
    model = build_model(red)
    rubbing = [b for b in model.bearings if b.friction_m0_coeff > 0.0]
    assert len(rubbing) == 4
    assert all(b.friction_m0_coeff == coeff and b.friction_m0_min_speed_rad_s == w_min for b in rubbing)
    # the range's ends are the file's -40 C and 150 C exactly (an ISO VG 32 oil still flows at -40 C)
    cold = _temperature_file(-40.0)
    cold["friction"].update(lubricant_viscosity_40c_mm2_s=32, lubricant_viscosity_100c_mm2_s=5.4)
    assert reducer_from_dict(cold, "test.yaml").friction.viscosity_m2_s == pytest.approx(
        walther_viscosity_m2_s(233.15, 32e-6, 5.4e-6), rel=1e-12)
    assert reducer_from_dict(_temperature_file(150.0), "test.yaml").friction.case_temperature_k == pytest.approx(423.15)
    # the viscosity given directly, at the same value, builds the same model
    same = dataclasses.replace(red, friction=dataclasses.replace(
        fr, lubricant_viscosity_40c_m2_s=None, lubricant_viscosity_100c_m2_s=None, case_temperature_k=None,
        lubricant_viscosity_m2_s=fr.viscosity_m2_s))
    assert [b.friction_m0_coeff for b in build_model(same).bearings] == [b.friction_m0_coeff for b in model.bearings]


def test_no_load_running_torque_follows_the_viscosity_at_the_case_temperature():
    """At no load the input torque is the lubricant moment's heat over the input speed: it scales as nu^(2/3) with
    the viscosity at the case temperature (the crank bearings turn at nu n well above 2000), so a reducer at 20 C
    takes (nu(20 C) / nu(60 C))^(2/3) = (341.8 / 39.68)^(2/3) = 4.20 times the torque it takes at 60 C."""
    torque = {}
    for temperature_c in (20.0, 60.0):
        red = reducer_from_dict(_temperature_file(temperature_c), "test.yaml")
        model = build_model(red)
        res = Simulator(model).run_steady(SteadyCase(input_rpm=1215.0, load_nm=0.0, duration_s=0.2))
        sel = res.t_s > 0.1
        torque[temperature_c] = float(np.mean(res.torque_in_nm[sel]))
        heat = float(np.mean(friction_power_w(model, res.q[sel], res.v[sel])))
        assert torque[temperature_c] * 1215.0 * math.pi / 30.0 == pytest.approx(heat, rel=0.01)
    nu20, nu60 = (walther_viscosity_m2_s(t + 273.15, *VG100) for t in (20.0, 60.0))
    assert torque[20.0] / torque[60.0] == pytest.approx((nu20 / nu60) ** (2.0 / 3.0), rel=0.01)
    assert torque[20.0] / torque[60.0] == pytest.approx(4.20, rel=0.01)


def test_a_case_changed_in_code_meets_the_lubricants_rules():
    """A reducer changed in code (a sweep's case) that gives the pair of viscosities without a temperature fails
    when its model is built, naming the field, instead of running without the lubricant's moment."""
    red = load_reducer("seed002_rv")
    bad = dataclasses.replace(red, friction=Friction(
        crank_bearings=BearingFriction(viscous_factor_f0=6.0, pitch_diameter_m=0.034),
        lubricant_viscosity_40c_m2_s=1e-4, lubricant_viscosity_100c_m2_s=11.1e-6))
    with pytest.raises(ParameterError, match="friction.case_temperature_k"):
        build_model(bad)


def test_a_study_varies_the_case_temperature_in_celsius(tmp_path):
    """The shipped rv40e_case_temperature study: its temperatures in C are the friction's in K, its table gives them
    back in C, and they are held or varied like any field; cut to two temperatures at no load, the drive's torque
    falls as the oil warms, by the viscosity's ratio to the 2/3."""
    st = load_study("rv40e_case_temperature")
    ref = resolve_param(st.reducer, "friction.case_temperature_c")
    assert ref.field == "case_temperature_k" and ref.to_si(20.0) == pytest.approx(293.15)
    assert ref.from_si(293.15) == pytest.approx(20.0) and ref.factor == 1.0
    assert st.values["friction.case_temperature_c"][0] == pytest.approx(263.15)
    st = dataclasses.replace(st, duration_s=0.15, settle_s=0.05, values={
        **st.values, "friction.case_temperature_c": [ref.to_si(0.0), ref.to_si(40.0)],
        "operating_point.load_percent_rated": [0.0]})
    out = run_study(st, tmp_path / "ct", LocalExecutor(1), progress=False)
    assert out["cases"] == 2 and not out["failed_cases"]
    assert out["held"]["friction.lubricant_viscosity_100c_mm2_s"] == pytest.approx(11.1)
    t = pq.read_table(tmp_path / "ct" / "results.parquet").to_pydict()
    torque = dict(zip(t["friction.case_temperature_c"], t["input_torque_mean_nm"]))
    assert sorted(torque) == pytest.approx([0.0, 40.0])
    t_cold, t_warm = (torque[k] for k in sorted(torque))
    nu0 = walther_viscosity_m2_s(273.15, *VG100)
    assert t_cold / t_warm == pytest.approx((nu0 / VG100[0]) ** (2.0 / 3.0), rel=0.02)
    # at no load the table has no efficiency (its cases were -0.0009 to 0.002: the load's speed ripple over the
    # input power), as the analysis of a run gives none, and the cases are whole: their figure is the torque
    assert all(math.isnan(e) for e in t["efficiency"]) and all(t["ok"])


def test_simulate_reports_the_viscosity_it_took_at_the_case_temperature(tmp_path, capsys):
    from rv_rig.cli import main

    path = tmp_path / "cold.yaml"
    path.write_text(yaml.safe_dump(_temperature_file(-10.0)), encoding="utf-8")
    assert main(["simulate", str(path), "--duration", "0.01", "--load-nm", "0", "--quiet", "--out",
                 str(tmp_path / "r.npz"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["case_temperature_c"] == pytest.approx(-10.0)
    assert summary["lubricant_viscosity_mm2_s"] == pytest.approx(walther_viscosity_m2_s(263.15, *VG100) * 1e6)
    assert summary["lubricant_viscosity_mm2_s"] == pytest.approx(5311.0, rel=1e-3)
    assert main(["simulate", str(path), "--duration", "0.01", "--load-nm", "0", "--quiet", "--out",
                 str(tmp_path / "r.npz")]) == 0
    assert "case_temperature_c: -10" in capsys.readouterr().out
