"""Tolerance studies: bad files fail before any case runs; Dask and the local pool give identical tables; resume."""

import dataclasses
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from rv_rig.sweep.evaluate import evaluate_case
from rv_rig.sweep.executors import DaskExecutor, LocalExecutor
from rv_rig.sweep.run import run_study
from rv_rig.sweep.study import cases, load_study, parse_study
from rv_msgs_py.units import RAD_PER_ARCMIN
from rv_sim_node.params import ParameterError
from rv_sim_node.statics import static_twist_rad

SMALL = {"name": "small", "preset": "seed002_rv",
         "operating_point": {"input_rpm": 1215, "load_percent_rated": 100, "duration_s": 0.03, "settle_s": 0.01},
         "figures": ["dynamic_stiffness_mean_nm_per_arcmin", "te_pp_arcsec"],
         "grid": {"mode": "full_factorial", "parameters": {"errors.e_theta_eg_deg": [0.0, 0.002],
                                                           "cranks.crank_bearing_stiffness_n_m": [1.5e8, 2.0e8]}}}


@pytest.mark.parametrize("patch, fragment", [
    ({"grid": {"parameters": {"errors.e_spin_mm": [0, 1]}}}, "unknown parameter"),
    ({"grid": {"parameters": {"errors.e_rep_mm": []}}}, "empty grid"),
    ({"grid": None, "monte_carlo": {"samples": 10, "parameters": {"errors.e_rep_mm": {"dist": "normal",
                                                                                      "tolerance": -0.01}}}},
     "must not be negative"),
    ({"grid": None, "monte_carlo": {"samples": 10, "parameters": {"errors.e_rep_mm": {
        "dist": "uniform", "low": 0.0, "high": 0.01, "tolerance": 0.005}}}},
     "errors.e_rep_mm.tolerance = 0.005: unknown key of a uniform distribution (known: dist, high, low)"),
    ({"grid": None, "monte_carlo": {"samples": 10, "parameters": {"errors.e_rep_mm": {
        "distribution": "normal", "tolerance": 0.005}}}},
     "(the key is dist; this one has distribution, tolerance)"),
    ({"grid": {"parameters": {"gearbox.z": [1]}}}, "unknown section"),
    ({"figures": ["happiness"]}, "unknown figure"),
    ({"operating_point": {"input_rpm": -5}}, "must be positive"),
    ({"grid": {"parameters": {"errors.e_rep_mm": [0, 5.0]}}}, "out of range"),
    ({"figures": ["dynamic_stiffness_lowpass_pp_nm_per_arcmin"]}, "need a cut-off"),
    ({"stiffness_lowpass_hz": 5000}, "below the output's Nyquist"),
    ({"stiffness_lowpass_hz": -50}, "must be positive"),
    ({"paper_slopes": {"errors.e_theta_eg_deg": 0}}, "the figure they are slopes of"),
    ({"integrator": {"resolve_hz": -16000}}, "integrator.resolve_hz = -16000"),
    ({"integrator": {"points_per_period": 1}}, "integrator.points_per_period = 1"),
    ({"integrator": {"tol": 1e-9}}, "unknown setting"),
    ({"integrator": 16000}, "must be a mapping"),
    ({"preset": None}, "preset = None: required: a preset name"),  # was read as the directory "."
    ({"preset": "rv9000"}, "preset = 'rv9000': unknown preset; shipped:"),
    ({"grid": {"parameters": {"friction.crank_bearing.coefficient": [0.002]}}},
     "unknown section 'crank_bearing' in friction.crank_bearing (sections there: crank_bearings, support_bearings, "
     "main_bearings)"),
    ({"grid": {"parameters": {"friction.crank_bearings.coefficient": [0.002, 0.5]}}}, "out of range"),
    ({"grid": {"parameters": {"operating_point.input_rpm": [1215, 0]}}},
     "grid.parameters.operating_point.input_rpm[1] = 0.0: out of range"),
    ({"grid": {"parameters": {"operating_point.load_percent_rated": [100, 600]}}},
     "grid.parameters.operating_point.load_percent_rated[1] = 600.0: out of range, allowed [-500.0, 500.0] in the "
     "key's unit ([-2060.0, 2060.0] in SI units)"),
    ({"grid": {"parameters": {"operating_point.speed_rpm": [100]}}},
     "unknown parameter 'speed_rpm' in operating_point (fields: input_rpm, load_nm, load_percent_rated)"),
    ({"grid": {"mode": "full_factorial", "parameters": {"operating_point.load_nm": [0, 100],
                                                        "operating_point.load_percent_rated": [50]}}},
     "the load is varied twice"),
])
def test_bad_study_fails_before_any_case(patch, fragment):
    data = json.loads(json.dumps(SMALL))
    data.update(patch)
    if data.get("grid") is None:
        data.pop("grid")
    with pytest.raises(ParameterError) as exc:
        parse_study(data, "bad.yaml")
    assert fragment in str(exc.value)


def test_a_friction_study_sweeps_a_nested_section_and_gives_the_efficiency():
    """friction.crank_bearings.coefficient over JTEKT/Koyo's range for needle roller and cage assemblies on
    rv40e_class: the efficiency falls with it, linearly (the heat is proportional to mu), and the other crank-bearing
    fields stay the preset's."""
    data = {"name": "mu", "preset": "rv40e_class",
            "operating_point": {"input_rpm": 1215, "load_percent_rated": 100, "duration_s": 0.06, "settle_s": 0.03},
            "figures": ["efficiency"],
            "grid": {"mode": "one_at_a_time", "parameters": {"friction.crank_bearings.coefficient": [0.0, 0.002,
                                                                                                    0.003]}}}
    st = parse_study(data, "mu.yaml")
    rows = [evaluate_case(st, c) for c in cases(st)]
    assert all(r["ok"] and r["unconverged_steps"] == 0 for r in rows), rows
    eff = [r["efficiency"] for r in rows]
    assert eff[0] == pytest.approx(1.0, abs=1e-4)
    assert 0.95 < eff[2] < eff[1] < 0.98
    assert (1.0 - eff[2]) / (1.0 - eff[1]) == pytest.approx(1.5, rel=0.02)


def test_an_operating_point_study_maps_efficiency_and_twist_over_speed_and_load(tmp_path):
    """operating_point.input_rpm and .load_percent_rated as grid parameters (full factorial) on rv40e_class with
    mu = 0.05 at the cycloid pins: each case runs at its own speed and load (the twist follows the load, the same at
    both speeds to 1 %), the pins' and bearings' heat make the efficiency, and the table keeps the units the study
    wrote (rpm, % rated)."""
    from rv_rig.sweep.study import case_operating_point

    data = {"name": "map", "preset": "rv40e_class",
            "operating_point": {"input_rpm": 1215, "load_percent_rated": 100, "duration_s": 0.06, "settle_s": 0.03},
            "figures": ["efficiency", "twist_mean_arcmin"],
            "grid": {"mode": "full_factorial", "parameters": {"operating_point.input_rpm": [607.5, 1215],
                                                              "operating_point.load_percent_rated": [50, 100]}}}
    st = parse_study(data, "map.yaml")
    st = dataclasses.replace(st, reducer=dataclasses.replace(st.reducer, friction=dataclasses.replace(
        st.reducer.friction, pin_coefficient=0.05)))
    cs = cases(st)
    assert [case_operating_point(st, c.values) for c in cs] == [
        pytest.approx((607.5, 206.0)), pytest.approx((607.5, 412.0)), pytest.approx((1215.0, 206.0)),
        pytest.approx((1215.0, 412.0))]
    rows = [evaluate_case(st, c) for c in cs]
    assert all(r["ok"] and r["unconverged_steps"] == 0 for r in rows), rows
    twist = [r["twist_mean_arcmin"] for r in rows]
    assert twist[1] == pytest.approx(twist[3], rel=0.01) and twist[0] == pytest.approx(twist[2], rel=0.01)
    assert 1.5 < twist[1] / twist[0] < 2.5  # the lost motion's offset: not proportional
    assert all(0.88 < r["efficiency"] < 0.95 for r in rows)
    out = run_study(st, tmp_path / "map", LocalExecutor(1), progress=False)
    table = pq.read_table(tmp_path / "map" / "results.parquet").to_pydict()
    assert table["operating_point.input_rpm"] == pytest.approx([607.5, 607.5, 1215.0, 1215.0])
    assert table["operating_point.load_percent_rated"] == pytest.approx([50.0, 100.0, 50.0, 100.0])
    assert table["efficiency"] == pytest.approx([r["efficiency"] for r in rows])
    assert out["cases"] == 4


def test_the_efficiency_map_study_ships_with_speed_load_and_pin_friction():
    st = load_study("rv40e_efficiency_map")
    assert [p.name for p in st.params] == ["operating_point.input_rpm", "operating_point.load_percent_rated",
                                           "friction.pin_coefficient"]
    assert len(cases(st)) == 13 and "efficiency" in st.figures
    assert st.duration_s - st.settle_s >= 60.0 / (121.5 / 2.0)  # a crank revolution at the lowest speed


def test_the_lubricant_losses_study_holds_its_diameters_and_the_map_falls_with_speed_and_at_light_load(tmp_path):
    """The shipped rv40e_lubricant_losses study (f0 with and without, speed x load) cut to its corners, run: optional
    fields (float | None, a bearing group's pitch diameter, the lubricant's viscosity) can be set by a grid, a
    one-value parameter is reported as held (no slope, no rank), and with Palmgren's moment the efficiency falls at
    light load and at speed, where without it it is flat."""
    st = load_study("rv40e_lubricant_losses")
    assert len(cases(st)) == 32 and st.mode == "full_factorial"
    values = {"operating_point.input_rpm": [405.0, 2025.0], "operating_point.load_percent_rated": [10.0, 100.0]}
    st = dataclasses.replace(st, duration_s=0.15, settle_s=0.05, values={
        **st.values, **{n: [p.to_si(v) for v in values[n]] for n in values for p in st.params if p.name == n}})
    out = run_study(st, tmp_path / "lub", LocalExecutor(2), progress=False)
    assert out["cases"] == 8 and not out["failed_cases"]
    assert out["held"] == {"friction.crank_bearings.pitch_diameter_mm": 34.0,
                           "friction.lubricant_viscosity_mm2_s": 100.0}
    assert set(out["slopes"]) == {"friction.crank_bearings.viscous_factor_f0", "operating_point.input_rpm",
                                  "operating_point.load_percent_rated"}
    assert "Held for every case: friction.crank_bearings.pitch_diameter_mm = 34" in (
        tmp_path / "lub" / "summary.md").read_text()
    t = pq.read_table(tmp_path / "lub" / "results.parquet").to_pydict()
    eff = {(f0, rpm, pct): e for f0, rpm, pct, e in zip(t["friction.crank_bearings.viscous_factor_f0"],
                                                       t["operating_point.input_rpm"],
                                                       t["operating_point.load_percent_rated"], t["efficiency"])}
    plain = [eff[(0.0, rpm, pct)] for rpm in (405.0, 2025.0) for pct in (10.0, 100.0)]
    assert max(plain) - min(plain) < 0.002
    assert eff[(6.0, 2025.0, 10.0)] < eff[(6.0, 405.0, 10.0)] < eff[(6.0, 405.0, 100.0)] < eff[(0.0, 405.0, 100.0)]
    assert eff[(6.0, 2025.0, 10.0)] < eff[(6.0, 2025.0, 100.0)] - 0.1


def test_a_case_that_breaks_a_cross_field_rule_fails_with_the_field_named():
    """A study varying a bearing group's f0 on a preset without its pitch diameter: the case's model refuses it,
    naming the field, instead of running without the moment."""
    data = {"name": "bad", "preset": "rv40e_class",
            "operating_point": {"input_rpm": 1215, "load_percent_rated": 100, "duration_s": 0.02, "settle_s": 0.01},
            "figures": ["efficiency"],
            "grid": {"mode": "one_at_a_time", "parameters": {"friction.crank_bearings.viscous_factor_f0": [6.0]}}}
    st = parse_study(data, "bad.yaml")
    row = evaluate_case(st, cases(st)[0])
    assert not row["ok"] and "friction.crank_bearings.pitch_diameter_m" in row["error"], row


def test_a_two_value_grid_gets_the_line_through_its_two_cases():
    """A parameter with two values (a "with and without") had no slope (three were needed) and ranked last: it gets
    the line through its two cases, with no error estimate ("-" in the report)."""
    from rv_rig.sweep.run import summarize, summary_markdown

    data = json.loads(json.dumps(SMALL))
    data["grid"] = {"mode": "one_at_a_time", "parameters": {"errors.e_theta_eg_deg": [0.0, 0.002],
                                                            "cranks.crank_bearing_stiffness_n_m": [1.5e8, 2e8, 2.5e8]}}
    st = parse_study(data, "two.yaml")
    rows = [{"case": c.index, **c.values, "ok": True,
             "dynamic_stiffness_mean_nm_per_arcmin": 200.0 + 1e3 * c.values.get("errors.e_theta_eg_deg", 0.0)
             + 1e-7 * c.values.get("cranks.crank_bearing_stiffness_n_m", 0.0),
             "te_pp_arcsec": 0.4} for c in cases(st)]
    s = summarize(st, cases(st), rows)
    two = s["slopes"]["errors.e_theta_eg_deg"]["dynamic_stiffness_mean_nm_per_arcmin"]
    assert two["slope"] == pytest.approx(1e3 * np.pi / 180.0) and np.isnan(two["slope_stderr"])
    assert two["effect_over_range"] == pytest.approx(1e3 * np.radians(0.002))
    s.update(cases=len(rows), resumed=0, executor="local", wall_s=0.0)
    assert "| errors.e_theta_eg_deg | dynamic_stiffness_mean_nm_per_arcmin | 17.45 | - |" in summary_markdown(st, s)


def test_a_study_without_its_preset_still_names_every_other_problem():
    data = {k: v for k, v in SMALL.items() if k != "preset"}
    data["reducer"] = "seed002_rv"  # a natural slip for "preset"
    with pytest.raises(ParameterError) as exc:
        parse_study(data, "bad.yaml")
    assert [p.field for p in exc.value.problems] == ["reducer", "preset"]


def test_seed000_study_ships_and_has_the_five_sweeps():
    st = load_study("seed000_errors")
    assert [p.name for p in st.params] == ["errors.e_rep_mm", "errors.e_rec_mm", "errors.e_theta_ec_deg",
                                           "errors.e_theta_eg_deg", "errors.e_theta_ep_deg"]
    assert len(cases(st)) == 25
    assert st.values["errors.e_theta_ep_deg"][-1] == pytest.approx(np.radians(0.004))


def test_seed000_study_low_pass_stiffness_sees_the_errors_not_the_vibration():
    """The shipped seed 000 study at its operating point: eq. (8) sample by sample swings by more than the mean K
    (the 2x beveloid mesh line near mode 2); below 50 Hz the nominal K is flat, an E_rep error gives it a
    crank-rotation ripple (the paper's finding), and a carrier-hole angle error lowers its mean by exactly the
    static offset that error puts between input and output (theta / 3 with three cranks)."""
    st = load_study("seed000_errors")

    def case(name, value_si):
        return next(c for c in cases(st) if name in c.values and c.values[name] == pytest.approx(value_si, abs=1e-12))

    nominal, rep, ec = (evaluate_case(st, case(n, v)) for n, v in (
        ("errors.e_rep_mm", 0.0), ("errors.e_rep_mm", 4e-5), ("errors.e_theta_ec_deg", np.radians(0.004))))
    assert nominal["ok"] and rep["ok"] and ec["ok"]
    # the study's own step (its integrator block); its steps at the iteration limit are counted: none in these cases
    # since the meshes without backlash have a smooth flank law (round 13's kernel left a few per case)
    assert st.integrator == {"resolve_hz": 16000.0}
    assert all(r["h_s"] == pytest.approx(6.25e-6) and r["unconverged_steps"] == 0 for r in (nominal, rep, ec))
    k0 = nominal["dynamic_stiffness_lowpass_mean_nm_per_arcmin"]
    assert nominal["dynamic_stiffness_pp_nm_per_arcmin"] > k0
    assert nominal["dynamic_stiffness_lowpass_pp_nm_per_arcmin"] < 1e-3 * k0
    pp = "dynamic_stiffness_lowpass_pp_nm_per_arcmin"
    assert rep[pp] > 10 * nominal[pp]
    red = st.reducer
    theta = np.radians(0.004)
    shifted = dataclasses.replace(red, errors=dataclasses.replace(red.errors, e_theta_ec_rad=theta))
    offset = static_twist_rad(shifted, np.array([st.load_nm]))[0] - static_twist_rad(red, np.array([st.load_nm]))[0]
    assert offset == pytest.approx(theta / red.first_stage.n_planets, rel=0.02)
    twist0 = st.load_nm / k0  # arcmin, the low-pass mean
    predicted = st.load_nm / (twist0 + offset / RAD_PER_ARCMIN)
    assert ec["dynamic_stiffness_lowpass_mean_nm_per_arcmin"] == pytest.approx(predicted, rel=0.005)


def test_monte_carlo_draws_are_seeded():
    data = dict(SMALL, grid=None, monte_carlo={"samples": 5, "seed": 7, "parameters": {
        "errors.e_rep_mm": {"dist": "normal", "mean": 0.0, "tolerance": 0.006},
        "errors.e_theta_ep_deg": {"dist": "uniform", "low": -0.002, "high": 0.002}}})
    data.pop("grid")
    a, b = cases(parse_study(data, "mc.yaml")), cases(parse_study(data, "mc.yaml"))
    assert [c.values for c in a] == [c.values for c in b] and len(a) == 5


# the local pool's workers are not forked from the (threaded) test process: Python 3.12 warns when one would be
@pytest.mark.filterwarnings("error:.*use of fork\\(\\) may lead to deadlocks:DeprecationWarning")
def test_dask_local_cluster_and_local_pool_give_identical_tables(tmp_path):
    assert LocalExecutor(2).start_method in ("forkserver", "spawn")
    st = parse_study(SMALL, "small.yaml")
    run_study(st, tmp_path / "local", LocalExecutor(2), progress=False)
    run_study(st, tmp_path / "dask", DaskExecutor(workers=2), progress=False)
    a = pq.read_table(tmp_path / "local" / "results.parquet").to_pydict()
    b = pq.read_table(tmp_path / "dask" / "results.parquet").to_pydict()
    assert a == b
    assert all(a["ok"]) and len(a["case"]) == 4
    assert (tmp_path / "local" / "results.csv").read_text() == (tmp_path / "dask" / "results.csv").read_text()


def test_resume_computes_only_unfinished_cases(tmp_path):
    st = parse_study(SMALL, "small.yaml")
    full = run_study(st, tmp_path / "a", LocalExecutor(1), progress=False)
    lines = (tmp_path / "a" / "cases.jsonl").read_text().splitlines()
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "cases.jsonl").write_text("\n".join(lines[:2]) + "\n{\"case\": 3, \"trunc")  # interrupted
    again = run_study(st, tmp_path / "b", LocalExecutor(1), progress=False)
    assert again["resumed"] == 2 and again["computed_now"] == 2
    assert pq.read_table(tmp_path / "a" / "results.parquet").to_pydict() == \
        pq.read_table(tmp_path / "b" / "results.parquet").to_pydict()
    assert full["slopes"]["errors.e_theta_eg_deg"]["te_pp_arcsec"]["slope"] > 0


def test_a_study_says_what_it_runs_and_while_no_case_has_finished(tmp_path, capsys, monkeypatch):
    """The progress says at the start how many cases run where, and what a cold kernel cache costs; until the first
    case is in, a line every 30 s (1 ms here) that none has finished; none of those after it."""
    from rv_sim_node.dynamics import integrator

    monkeypatch.setattr(integrator, "PREPARING_HEARTBEAT_S", 0.001)
    st = parse_study(SMALL, "small.yaml")
    run_study(st, tmp_path / "a", LocalExecutor(1), progress=True)
    err = capsys.readouterr().err
    assert err.startswith(f"  {st.name}: 4 case(s) to run on local (0 resumed); the first run after an install"), err
    assert f"  {st.name}: no case finished yet after 0 s (on the first run after an install each worker compiles" in err
    first_progress = err.index("cases (")
    assert "no case finished yet" not in err[first_progress:], err
    run_study(st, tmp_path / "a", LocalExecutor(1), progress=True)  # everything resumed: nothing to run, nothing said
    assert "no case finished yet" not in capsys.readouterr().err


@pytest.mark.filterwarnings("error:.*use of fork\\(\\) may lead to deadlocks:DeprecationWarning")
def test_monte_carlo_study_end_to_end(tmp_path):
    data = dict(SMALL, monte_carlo={"samples": 6, "seed": 3, "parameters": {
        "errors.e_theta_eg_deg": {"dist": "uniform", "low": 0.0, "high": 0.003}}},
        specs={"te_pp_arcsec": {"max": 3.0}})
    data.pop("grid")
    s = run_study(parse_study(data, "mc.yaml"), tmp_path, LocalExecutor(2), progress=False)
    d = s["distributions"]["te_pp_arcsec"]
    assert d["p5"] <= d["p50"] <= d["p95"] and 0.0 <= d["share_meeting_spec"] <= 1.0
    assert d["cases_with_figure"] == 6 and d["share_meeting_spec"] == d["cases_meeting_spec"] / 6
    assert f"<= 3: {d['cases_meeting_spec']} of 6 ({d['share_meeting_spec'] * 100:.1f} %)" in \
        (tmp_path / "summary.md").read_text()
    assert s["ranking"]["te_pp_arcsec"] == ["errors.e_theta_eg_deg"]
    assert any(p.endswith("te_pp_arcsec_histogram.png") for p in s["plots"])
    assert (tmp_path / "summary.md").read_text().count("|") > 10


def test_an_unreachable_dask_scheduler_is_one_clear_error():
    import socket

    from rv_rig.sweep.executors import ExecutorError

    with socket.socket() as s:  # a local port nobody listens on (bound, then freed)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    study = parse_study(json.loads(json.dumps(SMALL)), "small.yaml")
    ex = DaskExecutor(f"tcp://127.0.0.1:{port}", connect_timeout_s=2.0)
    with pytest.raises(ExecutorError, match=f"no Dask scheduler answers at tcp://127.0.0.1:{port}"):
        next(ex.run(study, []))


def test_every_shipped_study_loads_by_name_and_lives_in_one_place():
    """The studies ship as package data (rv_rig/studies), loadable by name; the repository holds no second copy
    (a top-level studies/ held the same four files, which a change to one would have left behind)."""
    from pathlib import Path

    from rv_rig.studies import shipped_studies
    from rv_rig.sweep.study import load_study

    names = shipped_studies()
    assert names == ["rv40e_case_temperature", "rv40e_efficiency_map", "rv40e_lubricant_losses", "seed000_errors"]
    for name in names:
        assert load_study(name).name
    repo = Path(__file__).resolve().parents[1]
    copies = [p for p in repo.rglob("*.yaml") if p.stem in names and ".venv" not in p.parts and "build" not in p.parts]
    assert sorted(p.relative_to(repo).as_posix() for p in copies) == [f"rv_rig/studies/{n}.yaml" for n in names]


def test_a_number_with_an_exponent_is_a_number_in_every_yaml_file(tmp_path):
    """pyyaml (YAML 1.1) reads 1e8 as a string; YAML 1.2, and anyone writing a stiffness, reads a number: a study's
    `[1e8, 2e8]` was refused as "'1e8': must be a finite number". read_yaml, the one reader of every parameter file,
    takes it as the float, and a quoted '1e8' stays the text it says it is."""
    from rv_msgs_py.files import read_yaml

    f = tmp_path / "forms.yaml"
    f.write_text("a: 1e8\nb: 2.5e6\nc: 1e+8\nd: -3E-2\ne: 123\nf: '1e8'\ng: e8\nh: .5e3\n", encoding="utf-8")
    assert read_yaml(f, "test") == {"a": 1e8, "b": 2.5e6, "c": 1e8, "d": -0.03, "e": 123, "f": "1e8", "g": "e8",
                                    "h": 500.0}
    assert isinstance(read_yaml(f, "test")["e"], int)
    study = tmp_path / "study.yaml"
    study.write_text(
        "name: k_crank\ndescription: crank bearings\npreset: seed002_rv\n"
        "operating_point: {input_rpm: 1215, load_percent_rated: 100, duration_s: 0.1, settle_s: 0.05}\n"
        "figures: [twist_mean_arcmin]\n"
        "grid: {mode: one_at_a_time, parameters: {cranks.crank_bearing_stiffness_n_m: [1e8, 2e8]}}\n",
        encoding="utf-8")
    st = load_study(study)
    assert st.values["cranks.crank_bearing_stiffness_n_m"] == [1e8, 2e8]


def test_a_study_s_reducer_file_is_found_beside_the_study(tmp_path, monkeypatch):
    """`preset: my_rv.yaml` in designs/k.yaml is designs/my_rv.yaml, from whatever directory the study is run (it
    was looked for in the working directory only); a path that is not beside it is still taken as given."""
    import shutil

    from rv_sim_node.params import preset_path

    designs = tmp_path / "designs"
    designs.mkdir()
    shutil.copy(preset_path("seed002_rv"), designs / "my_rv.yaml")
    text = ("name: k\ndescription: d\npreset: my_rv.yaml\n"
            "operating_point: {input_rpm: 1215, load_percent_rated: 100, duration_s: 0.1, settle_s: 0.05}\n"
            "figures: [twist_mean_arcmin]\n"
            "grid: {mode: one_at_a_time, parameters: {cranks.crank_bearing_stiffness_n_m: [1.0e+8, 2.0e+8]}}\n")
    (designs / "k.yaml").write_text(text, encoding="utf-8")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    st = load_study(designs / "k.yaml")
    assert st.reducer.first_stage.z_sun == 16
    (designs / "lost.yaml").write_text(text.replace("my_rv.yaml", "nowhere/my_rv.yaml"), encoding="utf-8")
    with pytest.raises(ParameterError, match="nowhere/my_rv.yaml"):
        load_study(designs / "lost.yaml")
