"""The `rv-rig` command line, run in-process through `rv_rig.cli.main(argv)`: every subcommand answers `--help`, the
reports carry the figures the issue asks for, and bad input ends in one clear line and an exit status, never a
traceback. The rclpy-using subcommands (run, play) are exercised by the ROS integration tests."""

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from rv_rig.cli import build_parser, main


def _subcommands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sorted(sub.choices)


def test_every_argument_of_every_subcommand_says_what_it_is():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    missing = [f"{name} {a.dest}" for name, sp in sub.choices.items() for a in sp._actions
               if a.dest != "help" and not (a.help or "").strip()]
    assert missing == []


def _json(capsys) -> dict:
    return json.loads(capsys.readouterr().out)


def test_the_issue_s_subcommands_are_all_there():
    assert {"presets", "kinematics", "modes", "simulate", "bench", "validate"} <= set(_subcommands())


@pytest.mark.parametrize("command", _subcommands())
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: rv-rig " + command)
    assert "--json" in out


def test_version_is_the_installed_distribution_s(capsys):
    import importlib.metadata

    from rv_sim_node import __version__
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"rv-rig {__version__}"
    assert importlib.metadata.version("rv-rig") == __version__  # pyproject takes its version from rv_sim_node


def test_presets_json_lists_the_four_presets_with_their_sources(capsys):
    assert main(["presets", "--json"]) == 0
    presets = {p["name"]: p for p in _json(capsys)["presets"]}
    assert set(presets) == {"seed000_prvt", "seed002_rv", "rv320e", "rv40e_class"}
    for p in presets.values():
        assert p["source"].strip() and isinstance(p["assumed"], list)
    assert presets["seed002_rv"]["ratio"] == 81.0
    assert presets["seed002_rv"]["rated_torque_nm"] == 412.0


def test_kinematics_json_is_seed002_table_4_exactly(capsys):
    assert main(["kinematics", "seed002_rv", "--input-rpm", "1215", "--json"]) == 0
    d = _json(capsys)
    assert d["ratio"] == 81.0
    assert d["frequencies_hz"] == {"input_shaft_hz": 20.25, "output_hz": 0.25, "crank_rotation_hz": 10.0,
                                   "first_stage_mesh_hz": 320.0, "second_stage_mesh_hz": 390.0,
                                   "pin_pass_hz": 400.0}
    assert d["orders"]["pin_pass_hz"] == 1600.0


def test_kinematics_text_report_names_the_ratio(capsys):
    assert main(["kinematics", "seed002_rv"]) == 0
    out = capsys.readouterr().out
    assert "81" in out and "400" in out


def test_modes_json_ascending_positive_with_energy_shares(capsys):
    assert main(["modes", "seed002_rv", "--json", "--count", "3"]) == 0
    d = _json(capsys)
    f = [m["frequency_hz"] for m in d["modes"]]
    assert len(f) == 3 and f == sorted(f) and f[0] > 0
    for m in d["modes"]:
        assert sum(m["kinetic_share"].values()) == pytest.approx(1.0, abs=1e-9)
        assert sum(m["strain_share"].values()) == pytest.approx(1.0, abs=1e-9)


def test_set_changes_a_reducer_field_for_one_run_in_its_key_s_unit(capsys, tmp_path):
    """--set section.key=value (a study's parameter names): statics on rv40e_class with its crank bearings half as
    stiff is the statics of that reducer built in code; a friction group set on the command line makes its heat in
    simulate; each bad setting is named, and a setting that breaks a cross-field rule fails as a file would."""
    import dataclasses

    from rv_sim_node.params import load_reducer
    from rv_sim_node.statics import static_figures

    red = load_reducer("rv40e_class")
    k_n_um = red.cranks.crank_bearing_stiffness_n_m / 2e6
    assert main(["statics", "rv40e_class", "--set", f"cranks.crank_bearing_stiffness_n_um={k_n_um!r}", "--json"]) == 0
    d = _json(capsys)
    soft = dataclasses.replace(red, cranks=dataclasses.replace(red.cranks, crank_bearing_stiffness_n_m=k_n_um * 1e6))
    ref = static_figures(soft)
    assert d["torsional_rigidity_nm_per_arcmin"] == pytest.approx(ref.torsional_rigidity_nm_per_arcmin, rel=1e-12)
    assert d["torsional_rigidity_nm_per_arcmin"] < static_figures(red).torsional_rigidity_nm_per_arcmin
    assert main(["simulate", "seed002_rv", "--duration", "0.02", "--quiet", "--out", str(tmp_path / "r.npz"),
                 "--set", "friction.crank_bearings.coefficient=0.003",
                 "--set", "friction.crank_bearings.bore_diameter_mm=26", "--json"]) == 0
    assert _json(capsys)["friction_power_by_group_mean_w"]["crank_bearings"] > 0.0
    with np.load(tmp_path / "r.npz") as run:  # the file records what was set
        assert run["settings"].tolist() == ["friction.crank_bearings.coefficient=0.003",
                                            "friction.crank_bearings.bore_diameter_mm=26"]
    assert main(["modes", "seed002_rv", "--set", "cranks.crank_bearing_stiffness_n_um=-5", "--set", "bogus.x=1",
                 "--set", "operating_point.input_rpm=3", "--set", "errors.e_rep_um=abc", "--set", "nokey"]) == 2
    err = capsys.readouterr().err
    assert "5 problem(s)" in err and "allowed (0.0, 100000.0] in the key's unit" in err
    assert "unknown section 'bogus'" in err and "--input-rpm and --load-nm" in err and "must be a number" in err
    assert "must be section.key=value" in err
    assert main(["statics", "seed002_rv", "--set", "friction.crank_bearings.coefficient=0.003"]) == 2
    assert "friction.crank_bearings.bore_diameter_m" in capsys.readouterr().err


def test_statics_gives_the_catalogue_figures_and_the_curve_through_the_lost_motion_band(capsys):
    from rv_sim_node.params import load_reducer
    from rv_sim_node.statics import static_figures

    assert main(["statics", "rv40e_class", "--points", "9", "--json"]) == 0
    d = _json(capsys)
    ref = static_figures(load_reducer("rv40e_class"))
    assert d["torsional_rigidity_nm_per_arcmin"] == ref.torsional_rigidity_nm_per_arcmin
    assert d["lost_motion_arcmin"] == ref.lost_motion_arcmin and d["twist_at_rated_arcmin"] == ref.twist_at_rated_arcmin
    # the calibrated preset sits in its catalogue class (100-130 N.m/arcmin, 0.3-0.6 arcmin)
    assert 100 < d["torsional_rigidity_nm_per_arcmin"] < 130 and 0.3 < d["lost_motion_arcmin"] < 0.6
    t = np.array(d["curve"]["torque_nm"])
    w = np.array(d["curve"]["twist_arcmin"])
    k = np.array(d["curve"]["tangent_stiffness_nm_per_arcmin"])
    assert len(t) == 11 and {-0.03 * 412.0, 0.03 * 412.0} <= set(t.tolist()) and t[0] == -412.0 and t[-1] == 412.0
    assert np.all(np.diff(w) > 0)  # twist rises with torque
    assert np.allclose(w, -w[::-1], atol=1e-6)  # the same both ways (symmetric preset, no friction)
    i3 = int(np.flatnonzero(t == 0.03 * 412.0)[0])
    assert w[i3] - w[len(t) - 1 - i3] == pytest.approx(d["lost_motion_arcmin"], rel=1e-6)
    # softer inside the band (the pins take up their clearance), the rigidity's slope near rated
    assert k[len(t) // 2] < k[-1] and k[-1] == pytest.approx(d["torsional_rigidity_nm_per_arcmin"], rel=0.02)
    assert main(["statics", "seed002_rv"]) == 0
    out = capsys.readouterr().out
    assert "torsional rigidity 224.89 N.m/arcmin" in out and "lost motion" in out and "412.0" in out
    assert "the meshes at their mean stiffness" in out
    # at an output position: the input locked at 81 x it, each mesh at its phase there (seed000_prvt: 17 % stiffer
    # at 0 deg than its mean)
    assert main(["statics", "seed000_prvt", "--points", "5", "--output-position-deg", "0", "--json"]) == 0
    d = _json(capsys)
    at_zero = static_figures(load_reducer("seed000_prvt"), input_angle_rad=0.0)
    assert d["output_position_deg"] == 0.0
    assert d["torsional_rigidity_nm_per_arcmin"] == at_zero.torsional_rigidity_nm_per_arcmin
    assert main(["statics", "seed000_prvt", "--output-position-deg", "inf"]) == 2
    assert "--output-position-deg = inf: must be a finite angle" in capsys.readouterr().err


@pytest.mark.parametrize("position_deg", [-360.0, -180.0, 180.0, 360.0])
def test_statics_solves_at_every_output_position_it_allows(position_deg, capsys):
    """Far from the zero angle (the input locked at 81 x 360 deg = 509 rad) the internal forces' roundoff alone
    exceeded the static solve's absolute 1e-8 tolerance: 'did not converge: residual 2.4e-08' at 360 deg, within
    the allowed [-360, 360]. seed002_rv's RV meshes: the same rigidity at every position (within 0.1 %)."""
    assert main(["statics", "seed002_rv", "--points", "5", "--output-position-deg", f"{position_deg:g}", "--json"]
                ) == 0
    d = _json(capsys)
    assert d["output_position_deg"] == position_deg
    assert d["torsional_rigidity_nm_per_arcmin"] == pytest.approx(225.0, rel=2e-3)


def test_simulate_constant_case_writes_the_time_series(tmp_path, capsys):
    out = tmp_path / "run.npz"
    rc = main(["simulate", "seed002_rv", "--duration", "0.01", "--output-rate", "10000", "--out", str(out), "--json"])
    assert rc == 0
    captured = capsys.readouterr()
    # progress on stderr: what a cold kernel cache costs and where it lives, then the simulated time
    assert "preparing the model" in captured.err and os.environ["NUMBA_CACHE_DIR"] in captured.err
    assert "0.010 / 0.01 s" in captured.err
    summary = json.loads(captured.out)
    assert summary["samples"] == 100 and summary["unconverged_steps"] == 0
    # the step and what it resolves: the torsional band; the meshes' harmonics at 1215 rpm (5 x 320 Hz) lie inside
    assert summary["step_s"] == pytest.approx(50e-6) and summary["resolved_hz"] == pytest.approx(2000.0)
    assert summary["stiffness_harmonics_hz"] == pytest.approx(1600.0)
    peaks = summary["peak_element_forces"]
    assert set(peaks) == {"bearing", "mesh", "ring"} and peaks["ring"]["unit"] == "N.m"
    assert peaks["mesh"]["element"].startswith("sun_planet") and peaks["mesh"]["force"] > 0
    with np.load(out) as z:
        assert len(z["t_s"]) == 100
        assert np.all(np.isfinite(z["te_rad"]))
        names = list(z["element_names"])
        assert z["element_force"].shape == (100, len(names)) and "output_coupling" in names
        # the output flange's element force is the torque series written beside it
        assert np.allclose(z["element_force"][:, names.index("output_coupling")], z["torque_out_nm"], rtol=1e-12)
    # rated load on seed002_rv's static rigidity twists the output by a fraction of an arcmin to a few arcmin
    assert 0.01 < summary["mean_twist_arcmin"] < 10.0


def test_the_preparing_heartbeat_reports_while_it_runs_and_never_after():
    """A cold kernel compile takes minutes: PreparingHeartbeat says every every_s that it still goes, with the time so
    far, and not once after the preparation ended; one shorter than every_s says nothing."""
    import time

    from rv_sim_node.dynamics.integrator import PreparingHeartbeat, still_preparing_note

    beats: list[float] = []
    with PreparingHeartbeat(beats.append, every_s=0.05):
        time.sleep(0.33)
    n = len(beats)
    time.sleep(0.2)
    assert 4 <= n == len(beats) <= 7, beats
    assert all(b > a for a, b in zip(beats, beats[1:])) and beats[0] == pytest.approx(0.05, abs=0.04)
    quiet: list[float] = []
    with PreparingHeartbeat(quiet.append, every_s=10.0):
        time.sleep(0.05)
    assert quiet == []
    import threading

    with PreparingHeartbeat(None, every_s=0.01):  # a quiet run: nothing to report, so no thread to run
        assert "preparing-heartbeat" not in [t.name for t in threading.enumerate()]
    assert still_preparing_note(61.4) == ("still preparing the model after 61 s (the first run after an install "
                                          "compiles the dynamics kernel)")


@pytest.mark.parametrize("program", [None, "seed002_run"])
def test_simulate_says_while_it_prepares_the_model_and_stops_saying_it_once_it_runs(tmp_path, capsys, monkeypatch,
                                                                                     program):
    """The heartbeat's lines come before the progress lines and none after them (a heartbeat of 1 ms here: the
    warm preparation takes tens of ms)."""
    from rv_sim_node.dynamics import integrator

    monkeypatch.setattr(integrator, "PREPARING_HEARTBEAT_S", 0.001)
    argv = ["simulate", "seed002_rv", "--duration", "0.02", "--out", str(tmp_path / "r.npz")]
    assert main(argv + (["--program", program] if program else [])) == 0
    err = capsys.readouterr().err
    assert "rv-rig simulate: still preparing the model after 0 s" in err, err
    assert "simulated" in err and "still preparing" not in err[err.index("simulated"):], err


def test_simulate_at_rest_reports_no_dynamic_stiffness_rather_than_nan(tmp_path, capsys):
    # no speed, no load: twist and torque are both 0, and K = T / twist (seed 000 eq. 8) is undefined
    argv = ["simulate", "seed002_rv", "--input-rpm", "0", "--load-nm", "0", "--duration", "0.005", "--quiet", "--out",
            str(tmp_path / "rest.npz")]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "Mean of empty slice" on the way was the symptom
        assert main(argv + ["--json"]) == 0
        summary = _json(capsys)
        assert main(argv) == 0
    assert summary["mean_twist_arcmin"] == 0.0 and summary["output_torque_mean_nm"] == 0.0
    assert summary["dynamic_stiffness_mean_nm_per_arcmin"] is None
    assert summary["dynamic_stiffness_pp_nm_per_arcmin"] is None
    assert summary["te_peak_to_peak_arcsec"] is None  # at rest TE is the constant twist
    out = capsys.readouterr().out
    assert "dynamic_stiffness_mean_nm_per_arcmin: n/a (|output torque| below 41.2 N.m" in out
    assert "te_peak_to_peak_arcsec: n/a (the input turns less than a quarter revolution" in out
    # turning at no load: a TE, but no K (T / twist of roundoff read -14.6 N.m/arcmin here); loaded at rest: K
    idle = argv[:3] + ["1215", "--load-nm", "0", "--duration", "0.02"] + argv[8:]
    assert main(idle + ["--json"]) == 0
    summary = _json(capsys)
    assert summary["dynamic_stiffness_mean_nm_per_arcmin"] is None and summary["te_peak_to_peak_arcsec"] >= 0.0
    held = argv[:5] + ["100"] + argv[6:]
    assert main(held + ["--json"]) == 0
    assert _json(capsys)["dynamic_stiffness_mean_nm_per_arcmin"] == pytest.approx(225.0, rel=0.01)


def test_simulate_constant_case_as_parquet_carries_the_npz_s_series_with_units(tmp_path, capsys):
    import pyarrow.parquet as pq

    argv = ["simulate", "seed002_rv", "--duration", "0.005", "--quiet", "--out"]
    assert main(argv + [str(tmp_path / "run.npz")]) == 0
    capsys.readouterr()
    assert main(argv + [str(tmp_path / "run.parquet"), "--json"]) == 0
    assert _json(capsys)["out"] == str(tmp_path / "run.parquet")
    assert not (tmp_path / "run.parquet.npz").exists()
    table = pq.read_table(tmp_path / "run.parquet")
    run = json.loads(table.schema.metadata[b"rv_rig"])
    assert run["preset"] == "seed002_rv" and run["ratio"] == 81.0 and run["load_nm"] == 412.0
    col = {name: table.column(name).to_numpy() for name in table.schema.names}
    unit = {f.name: f.metadata[b"unit"].decode() for f in table.schema}
    with np.load(tmp_path / "run.npz") as z:
        assert table.num_rows == len(z["t_s"]) == 50
        for name in ("t_s", "te_rad", "twist_rad", "torque_out_nm", "dynamic_stiffness_nm_per_rad"):
            assert np.array_equal(col[name], z[name]), name
        dofs, elements = list(z["dof_names"]), list(z["element_names"])
        for key in "qvaf":
            for i, dof in enumerate(dofs):
                assert np.array_equal(col[f"{key}[{dof}]"], z[key][:, i]), (key, dof)
        j = elements.index("crank1_disc1")
        assert np.array_equal(col["force[crank1_disc1]"], z["element_force"][:, j])
    assert unit["te_rad"] == "rad" and unit["torque_out_nm"] == "N.m" and unit["a[sun.theta]"] == "rad/s^2"
    assert unit["force[crank1_disc1]"] == "N" and unit["deformation[sun_planet1]"] == "m"
    # a spring's extra figure is always 0: not written
    assert "extra[output_coupling]" not in col and "extra[sun_planet1]" in col


def test_simulate_program_as_parquet_tables_reads_back_as_its_npz(tmp_path, capsys):
    import pyarrow.parquet as pq

    from rv_msgs_py.blocks import load_blocks_npz

    argv = ["simulate", "seed002_rv", "--program", "seed002_run", "--duration", "0.05", "--quiet", "--out"]
    assert main(argv + [str(tmp_path / "run.npz")]) == 0
    capsys.readouterr()
    assert main(argv + [str(tmp_path / "tables"), "--json"]) == 0
    summary = _json(capsys)
    files = sorted((tmp_path / "tables").iterdir())
    assert [f.name for f in files] == ["accel.parquet", "encoders.parquet", "temperature.parquet", "torque.parquet"]
    assert summary["files"] == [str(f) for f in files]
    ref, ref_meta = load_blocks_npz(str(tmp_path / "run.npz"))
    for f in files:
        table = pq.read_table(f)
        layout = json.loads(table.schema.metadata[b"rv_rig"])
        b = ref[layout["stream"]]
        assert layout["run"] == json.loads(json.dumps(ref_meta)) and layout["run"]["preset"] == "seed002_rv"
        assert table.schema.names == ["t_s", "seq", *b.channels] and table.num_rows == b.n > 0
        assert np.array_equal(table.column("t_s").to_numpy(), b.times_s())
        assert np.array_equal(table.column("seq").to_numpy(), b.seq())
        for k, (c, u) in enumerate(zip(b.channels, b.units)):
            assert np.array_equal(table.column(c).to_numpy(), b.data[:, k]), c
            assert table.schema.field(c).metadata[b"unit"].decode() == u
    # analyze reads the directory as it reads the .npz: the same report
    assert main(["analyze", str(tmp_path / "tables"), "--json"]) == 0
    from_tables = _json(capsys)
    assert main(["analyze", str(tmp_path / "run.npz"), "--json"]) == 0
    assert from_tables == _json(capsys)
    # a second run into the directory replaces its tables; a directory holding anything else is refused up front
    (tmp_path / "tables" / "old_stream.parquet").write_bytes((tmp_path / "tables" / "accel.parquet").read_bytes())
    assert main(argv + [str(tmp_path / "tables")]) == 0
    assert sorted(f.name for f in (tmp_path / "tables").iterdir()) == [f.name for f in files]
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "readme.txt").write_text("mine")
    capsys.readouterr()
    assert main(argv + [str(tmp_path / "notes")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "readme.txt" in err and sorted((tmp_path / "notes").iterdir()) == [
        tmp_path / "notes" / "readme.txt"]


@pytest.mark.parametrize("program", [None, "seed002_run"])
def test_simulate_refuses_an_out_it_cannot_write_before_it_runs(tmp_path, capsys, program):
    """--out under a file, or where the OS refuses a write: one line naming --out and why, exit code 2, before the
    model is built (it raised after the whole run, from the writer); a missing parent directory is made."""
    (tmp_path / "a_file").write_text("in the way of a directory")
    kind = ["--program", program] if program else []
    base = ["simulate", "seed002_rv", *kind, "--duration", "0.005", "--quiet", "--out"]
    name = "tables" if program else "run.npz"
    for out in (tmp_path / "a_file" / name, tmp_path / "a_file" / "sub" / name):
        assert main(base + [str(out)]) == 2
        err = capsys.readouterr().err
        assert f"--out = '{out}': " in err and "not a directory" in err.lower() and err.count("\n") == 2, err
    in_a_file = str(tmp_path / "a_file" / "x.npz")
    assert main(["simulate", "seed002_rv", "--duration", "0.005", "--quiet", "--out", in_a_file]) == 2
    assert f"{tmp_path / 'a_file'} is a file, not a directory" in capsys.readouterr().err
    assert main(base + [str(tmp_path / "new" / "dir" / name)]) == 0
    assert (tmp_path / "new" / "dir" / name).exists()


@pytest.mark.parametrize("argv, flag", [(["run", "--bags"], "--bags"),
                                        (["sweep", "rv_rig/studies/seed000_errors.yaml", "--quiet", "--out"], "--out")])
def test_run_and_sweep_refuse_an_output_directory_they_cannot_write_before_they_start(tmp_path, capsys, argv,
                                                                                     flag):
    """The main job's bag directory and a sweep's output: under a file, one line naming the option, exit code 2,
    before any node or case starts (the recorder failed after the sim had run; the sweep raised a traceback)."""
    (tmp_path / "a_file").write_text("in the way of a directory")
    assert main(argv + [str(tmp_path / "a_file")]) == 2
    assert capsys.readouterr().err == f"rv-rig {argv[0]}: {flag}: {tmp_path / 'a_file'} is a file, not a directory\n"
    assert main(argv + [str(tmp_path / "a_file" / "sub")]) == 2
    assert capsys.readouterr().err == f"rv-rig {argv[0]}: {flag}: {tmp_path / 'a_file'} is a file, not a directory\n"
    assert sorted(tmp_path.iterdir()) == [tmp_path / "a_file"]  # nothing made on the way


def test_analyze_names_a_truncated_corrupt_or_foreign_npz_and_reads_no_stream_of_it(tmp_path, capsys):
    """A sensor-stream .npz cut short (a copy that stopped), one with a damaged byte range, a text file named .npz and
    a constant case's .npz (the model's series, no streams): each is one line naming the file and what is wrong
    with it (exit 2), not numpy's pickle advice or a zipfile traceback; compare says the same of its runs."""
    good = tmp_path / "run.npz"
    assert main(["simulate", "seed002_rv", "--program", "seed002_run", "--duration", "0.02", "--quiet", "--out",
                 str(good)]) == 0
    data = good.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    damaged = bytearray(data)
    damaged[len(data) // 2: len(data) // 2 + 200] = bytes(200)
    (tmp_path / "damaged.npz").write_bytes(bytes(damaged))
    (tmp_path / "notes.npz").write_text("not an archive")
    assert main(["simulate", "seed002_rv", "--duration", "0.005", "--quiet", "--out", str(tmp_path / "case.npz")]) == 0
    capsys.readouterr()
    for name, why in (("case", "not an rv-rig sensor-stream file (no 'streams' entry)"),
                      ("cut", "not an npz archive (a zip of .npy arrays): the file is truncated or of another format"),
                      ("notes", "not an npz archive"), ("damaged", "a corrupt npz archive (")):
        path = str(tmp_path / f"{name}.npz")
        assert main(["analyze", path]) == 2
        captured = capsys.readouterr()
        assert captured.err.startswith(f"rv-rig analyze: {path}: {why}") and captured.err.count("\n") == 1, (
            captured.err)
        assert captured.out == ""
    assert main(["compare", str(good), str(tmp_path / "damaged.npz"), "--out", str(tmp_path / "report.md")]) == 2
    assert "damaged.npz: a corrupt npz archive" in capsys.readouterr().err
    assert not (tmp_path / "report.md").exists()


def test_stream_tables_that_are_not_what_their_layout_says_are_clear_errors(tmp_path, capsys):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from rv_analysis.streamtables import StreamTableError, load_stream_tables, save_stream_tables
    from rv_msgs_py.blocks import SampleBlock

    data = np.column_stack([np.linspace(0.0, 1.0, 50), np.linspace(0.0, 1.0 / 81, 50)])
    block = SampleBlock("encoders", 2.0, 1e-4, 7, ("input_angle_rad", "output_angle_rad"), ("rad", "rad"), data)
    save_stream_tables(tmp_path / "ok", {"encoders": block}, {"preset": "seed002_rv"})
    streams, run = load_stream_tables(tmp_path / "ok")
    got = streams["encoders"]
    assert run == {"preset": "seed002_rv"} and np.array_equal(got.data, data)
    assert (got.t0_s, got.period_s, got.seq0, got.units) == (2.0, 1e-4, 7, ("rad", "rad"))
    table = pq.read_table(tmp_path / "ok" / "encoders.parquet")
    cases = {
        "filtered": (table.filter(pa.compute.greater(table.column("seq"), 20)), "contiguous run seq 7"),
        "reordered": (table.take(list(range(49, -1, -1))), "contiguous"),
        "no layout": (table.replace_schema_metadata({}), "no rv-rig stream layout"),
        "bad layout": (table.replace_schema_metadata({"rv_rig": "{\"stream\": 1"}), "malformed"),
        "no period": (table.replace_schema_metadata({"rv_rig": json.dumps({"stream": "encoders", "t0_s": 0.0,
                                                                           "seq0": 0})}), "missing or bad 'period_s'"),
        "model table": (table.replace_schema_metadata({"rv_rig": json.dumps({"preset": "seed002_rv"})}),
                        "not a stream table"),
        "no channels": (table.select(["t_s", "seq"]), "at least one channel"),
    }
    for name, (bad, words) in cases.items():
        d = tmp_path / name.replace(" ", "_")
        d.mkdir()
        pq.write_table(bad, d / "encoders.parquet")
        with pytest.raises(StreamTableError, match=words):
            load_stream_tables(d)
    trunc = tmp_path / "truncated"
    trunc.mkdir()
    whole = (tmp_path / "ok" / "encoders.parquet").read_bytes()
    (trunc / "encoders.parquet").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(StreamTableError, match="not a readable Parquet table"):
        load_stream_tables(trunc)
    # through analyze: one line naming the file, exit code 2
    assert main(["analyze", str(trunc), "--preset", "seed002_rv"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rv-rig analyze:") and "encoders.parquet" in err and "Traceback" not in err


@pytest.mark.parametrize("argv, words", [
    (["kinematics", "no_such_preset"], ["no_such_preset"]),
    (["kinematics", "seed002_rv", "--input-rpm", "nan"], ["--input-rpm", "nan"]),
    (["modes", "seed002_rv", "--count", "0"], ["--count", "0"]),
    # an infinite load made the static solve's tolerance infinite: "modes at inf Nm", exit code 0
    (["modes", "seed002_rv", "--load-nm", "inf"], ["load_nm = inf: must be a finite torque, N.m"]),
    (["modes", "seed002_rv", "--load-nm", "nan"], ["load_nm = nan: must be a finite torque, N.m"]),
    (["simulate", "seed002_rv", "--duration", "0", "--out", "x.npz"], ["duration_s", "0"]),
    (["simulate", "seed002_rv", "--duration", "-1", "--out", "x.npz"], ["duration_s", "-1"]),
    (["simulate", "seed002_rv", "--duration", "1e-6", "--out", "x.npz"], ["duration", "sample"]),
    (["simulate", "seed002_rv", "--output-rate", "0", "--out", "x.npz"], ["output_rate_hz", "0"]),
    (["simulate", "seed002_rv", "--input-rpm", "inf", "--out", "x.npz"], ["input_rpm", "inf"]),
    (["simulate", "seed002_rv", "--resolve-hz", "-5", "--out", "x.npz"], ["resolve_hz", "-5"]),
    (["simulate", "seed002_rv", "--program", "seed002_run", "--duration", "0", "--out", "x.npz"], ["duration", "0"]),
    (["bench", "nothing"], ["nothing"]),
    # np.savez would have written x.csv.npz, and the report named x.csv
    (["simulate", "seed002_rv", "--duration", "0.01", "--out", "x.csv"], ["--out", "x.csv", ".npz or .parquet"]),
    (["simulate", "seed002_rv", "--program", "seed002_run", "--out", "x.parquet"],
     ["--out", "x.parquet", ".npz, or name a directory (no suffix)"]),
    (["simulate", "seed002_rv", "--duration", "0.01", "--out", "x"], ["--out", "x", ".npz or .parquet"]),
    (["statics", "seed002_rv", "--band", "0"], ["--band", "0", "(0, 0.5]"]),
    (["statics", "seed002_rv", "--band", "nan", "--points", "2"], ["--band = nan", "--points = 2", ">= 3"]),
    (["run", "--background-nice", "25"], ["--background-nice", "0-19", "25"]),
    (["run", "--background-nice", "-1"], ["--background-nice", "0-19", "-1"]),
    (["run", "--rig-config", "no_rig.yaml"], ["no_rig.yaml", "cannot read rig config"]),
    (["run", "--namespace", "/a//b"], ["--namespace", "'/a//b' holds an empty token (a doubled or trailing slash)"]),
    (["run", "--namespace", "/"], ["--namespace", "'/' is the root"]),
    # a negative seed reached numpy's generator (a ValueError traceback, after the model's preparation)
    (["simulate", "seed002_rv", "--program", "seed002_run", "--seed", "-4", "--out", "x.npz"],
     ["--seed", "must be an integer in 0..2147483647, got -4"]),
    (["run", "--seed", "3000000000"], ["--seed", "must be an integer in 0..2147483647, got 3000000000"]),
])
def test_bad_input_is_one_clear_error(argv, words, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own rejections
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    assert list(tmp_path.iterdir()) == []  # nothing written (x.npz, x.csv.npz)


def test_the_main_job_lowers_the_background_nodes_priority_as_far_as_allowed():
    import subprocess
    import sys

    from rv_rig.run import MAX_NICE, lower_priority

    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        base = os.getpriority(os.PRIO_PROCESS, child.pid)
        assert lower_priority(child.pid, 0) is None and os.getpriority(os.PRIO_PROCESS, child.pid) == base
        assert lower_priority(child.pid, 3) == min(MAX_NICE, base + 3) == os.getpriority(os.PRIO_PROCESS, child.pid)
        assert lower_priority(child.pid, 100) == MAX_NICE == os.getpriority(os.PRIO_PROCESS, child.pid)
    finally:
        child.kill()
        child.wait()
    assert lower_priority(child.pid, 5) is None  # gone: the run goes on without
    # the CLI's help says the run's default and bound; the CLI itself does not import the run (every command's start)
    from rv_rig.run import BACKGROUND_NICE

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    help_ = next(a.help for a in sub.choices["run"]._actions if a.dest == "background_nice")
    assert f"default {BACKGROUND_NICE};" in help_ and f"0-{MAX_NICE}" in help_
    loaded = subprocess.run([sys.executable, "-c", "import sys, rv_rig.cli; print('rv_rig.run' in sys.modules)"],
                            capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == "False"


def test_the_main_job_s_text_summary_says_why_a_last_figure_is_missing(tmp_path, capsys):
    """A program that ends in a small clamped torque cycle (lost_motion) leaves its last window without a dynamic
    stiffness (below the load floor) or a TE (no steady load); the summary said nothing of it and crashed on the
    null figure. It prints each figure or why it is not there, from the analysis node's summary file. The sample
    bag has no /diagnostics: it still reads back (rosbags reads every connection when given none, and the sim's
    status was looked for in the block messages)."""
    from rv_rig.run import _summary

    figures = {"stiffness": {"valid": False, "mean_nm_per_arcmin": None,
                             "reason": "fewer than 3 valid samples with non-zero twist and |torque| >= 41.2 N.m"},
               "te": {"valid": False, "peak_to_peak_arcsec": None, "reason": "the load is not steady"},
               "vibration": {"valid": True, "rms_g": 0.0035, "iso_zone": "A", "reason": ""}}
    counts = {s: {"samples": 8001, "messages": 80, "missing": 0, "gaps": 0} for s in ("encoders", "torque")}
    summary_file = tmp_path / "analysis.json"
    summary_file.write_text(json.dumps({"counts": counts, "figures": figures}))
    code = _summary(Path("bags/rv40e_hysteresis"), summary_file, 0, False, {"analysis": 0, "recorder": 0})
    out = capsys.readouterr().out
    assert code == 0
    line = next(x for x in out.splitlines() if x.startswith("  last window:"))
    assert "dynamic stiffness n/a (fewer than 3 valid samples" in line and "TE p-p n/a (the load is not steady)" in line
    assert "vibration 0.0035 g (ISO zone A)" in line
    del figures["vibration"]  # no accelerometer stream
    summary_file.write_text(json.dumps({"counts": counts, "figures": figures}))
    _summary(Path("bags/rv40e_hysteresis"), summary_file, 0, False, {"analysis": 0, "recorder": 0})
    assert "vibration n/a (no vibration figures)" in capsys.readouterr().out



def test_the_main_job_s_summary_gives_the_whole_run_s_figures_from_its_bag(tmp_path, capsys, monkeypatch):
    """A 1 s live window holds no hysteresis cycle (4 s each): `rv-rig run --program hysteresis` ended without the
    rigidity and lost motion it is run for. The summary analyses the bag whole, as `rv-rig analyze` does, and gives
    its valid figures (rv40e_class's sample bag: 115.3 N.m/arcmin, 0.45 arcmin, as analyze reads it); a bag over
    WHOLE_RUN_MAX_BYTES is left to `rv-rig analyze`, named."""
    from rv_analysis.bagreader import blocks_from_bag
    from rv_analysis.figures import ReducerInfo, analyze
    from rv_rig import run as run_module

    info = ReducerInfo(81.0, 412.0, (16, 32, 40, 39))
    counts = {s: {"samples": 1, "messages": 1, "missing": 0, "gaps": 0} for s in ("encoders", "torque")}
    summary_file = tmp_path / "analysis.json"
    summary_file.write_text(json.dumps({"counts": counts, "figures": {}}))
    bag = Path("bags/rv40e_hysteresis")
    batch = analyze(blocks_from_bag(bag), info).to_dict()["hysteresis"]
    assert run_module._summary(bag, summary_file, 0, False, {"analysis": 0, "recorder": 0},
                               whole_run=("/rv", info)) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("  whole run"))
    assert line.startswith("  whole run (the bag, as `rv-rig analyze` reads it): dynamic stiffness mean "), line
    assert (f", torsional rigidity {batch['rigidity_nm_per_arcmin']:.5g} N.m/arcmin, lost motion "
            f"{batch['lost_motion_arcmin']:.5g} arcmin, hysteresis loss ") in line, line
    assert 100.0 < batch["rigidity_nm_per_arcmin"] < 130.0 and 0.3 < batch["lost_motion_arcmin"] < 0.6
    assert "TE p-p" not in line  # no steady load in a torque cycle: an invalid figure is left out
    monkeypatch.setattr(run_module, "WHOLE_RUN_MAX_BYTES", 1000)
    run_module._summary(bag, summary_file, 0, True, {"analysis": 0, "recorder": 0}, whole_run=("/rv", info))
    d = json.loads(capsys.readouterr().out)
    assert d["whole_run_figures"] is None
    assert d["whole_run_note"].endswith(f"MiB of samples, more than the 0 MiB analysed here: `rv-rig analyze {bag}`")


@pytest.mark.parametrize("text, value", [("-412", -412.0), ("-0.5", -0.5), ("-1e3", -1000.0), ("-4.12E2", -412.0),
                                         ("-.5e-1", -0.05), ("-5e+9", -5e9)])
def test_negative_values_in_any_float_notation_are_values_not_options(text, value):
    # argparse alone reads "-1e3" as an unknown option ("--load-nm: expected one argument")
    args = build_parser().parse_args(["simulate", "seed002_rv", "--load-nm", text, "--input-rpm", text, "--out", "x"])
    assert args.load_nm == value and args.input_rpm == value


def test_a_negative_infinite_value_reaches_the_finite_check(tmp_path, capsys):
    rc = main(["simulate", "seed002_rv", "--load-nm", "-inf", "--out", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and "load_nm = -inf" in err and "finite" in err


def test_a_load_beyond_the_reducer_is_a_clear_failure(tmp_path, capsys):
    rc = main(["modes", "seed002_rv", "--load-nm", "1e9", "--count", "1"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "Traceback" not in err and "load" in err


def test_a_program_run_on_a_reducer_file_is_analysed_after_the_file_has_moved(tmp_path, capsys):
    """A `simulate --program` file keeps the run's own ratio, rating and teeth: `analyze` reads them, so the run of a
    reducer file is analysed, its TE lines labelled, after that file has moved (it ended in the loader's "cannot read
    reducer"). A --preset given is the user's and is still loaded, its errors its own."""
    import json
    import shutil

    from rv_sim_node.params import preset_path

    design = tmp_path / "my_rv.yaml"
    shutil.copy(preset_path("seed002_rv"), design)
    out = tmp_path / "run.npz"
    assert main(["simulate", str(design), "--program", "seed002_run", "--duration", "0.5", "--quiet",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    design.unlink()
    assert main(["analyze", str(out), "--json"]) == 0
    te = json.loads(capsys.readouterr().out)["te"]
    assert te["valid"] and te["peaks"][0]["label"] == "first_stage_mesh_hz"
    assert main(["analyze", str(out), "--preset", str(design)]) == 2
    assert "cannot read reducer" in capsys.readouterr().err


def test_a_run_on_a_reducer_file_names_its_bag_after_the_file_inside_the_bags_folder():
    """The bag's directory is --bags/<label>_<program>_<time>: a reducer file's path made it that path plus a suffix,
    beside the file and outside --bags."""
    from pathlib import Path

    from rv_rig.run import bag_label

    assert bag_label("seed002_rv") == "seed002_rv"
    assert bag_label("/work/designs/my_rv.yaml") == "my_rv" and bag_label("designs/v2.YML") == "v2"
    assert bag_label("odd name (2).yaml") == "odd_name__2_"
    assert (Path("bags") / f"{bag_label('/abs/my_rv.yaml')}_seed002_run_T").parent == Path("bags")


def test_bench_core_reports_paired_rounds_and_the_accuracy(monkeypatch):
    from rv_rig.bench import bench_core, format_core
    r = bench_core(sim_s_torsional=0.01, sim_s_bending=0.004, sim_s_ivp=0.002, repeats=2, first_step_runs=1)
    assert set(r["fidelities"]) == {"torsional", "bending_torsional"}
    for e in r["fidelities"].values():
        assert len(e["all_runs_sim_s_per_wall_s"]) == len(e["paired_speedups"]) == 2
        assert e["sim_s_per_wall_s"] == max(e["all_runs_sim_s_per_wall_s"]) > 0
        assert e["speedup_over_solve_ivp"] == pytest.approx(
            e["sim_s_per_wall_s"] / max(e["all_solve_ivp_sim_s_per_wall_s"]))
        assert min(e["paired_speedups"]) <= e["median_paired_speedup"] <= max(e["paired_speedups"])
        assert e["max_te_difference_arcsec"] < 0.05
    assert r["process_start_to_first_step_s"] > 0 and r["numba_floor_s"] > 0
    text = format_core(r)
    assert "paired rounds" in text and "torsional" in text and "numba's own floor" in text


def test_programs_lists_the_shipped_programs_and_with_steps_every_step_kind(capsys):
    import json

    from rv_rig.cli import main
    from rv_sim_node.rig.program import STEP_DOCS, STEP_PARAMS, list_programs

    assert main(["programs", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["programs"]
    assert [r["name"] for r in rows] == list_programs() and "temperature_settle" in list_programs()
    assert main(["programs"]) == 0
    lines = capsys.readouterr().out.splitlines()
    # one column of names as wide as the longest, then the description
    width = max(len(n) for n in list_programs())
    assert all(line[width] == " " and line[width + 1] != " " for line in lines), lines
    assert set(STEP_DOCS) == set(STEP_PARAMS)
    assert main(["programs", "--steps", "--json"]) == 0
    kinds = json.loads(capsys.readouterr().out)["step_kinds"]
    assert [k["kind"] for k in kinds] == list(STEP_PARAMS)
    settle = next(k for k in kinds if k["kind"] == "hold_until_settled")
    assert settle["parameters"]["max_s"] == {"type": "float", "required": True}
    assert "case thermometer" in settle["description"] and "least-squares slope" in settle["description"]
    assert main(["programs", "--steps"]) == 0
    text = capsys.readouterr().out
    assert "ramp_speed         {to_rpm, over_s, profile?}" in text and "(p? optional;" in text


def test_an_interrupted_simulate_says_so_and_leaves_no_file_behind(tmp_path):
    """Ctrl-C during `rv-rig simulate`: one line, exit code 130, no traceback, and no output file (a result file is
    written under a temporary name and renamed when whole: rv_msgs_py.files.written_whole)."""
    import signal
    import subprocess
    import sys

    out = tmp_path / "long.npz"
    # with Python's own SIGINT handler, as a terminal's foreground command has it (a process started from a
    # background job, as CI may be, inherits an ignored SIGINT, and Python then keeps it ignored)
    argv = ["rv-rig", "simulate", "seed002_rv", "--duration", "600", "--out", str(out)]
    code = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            f"sys.argv = {argv!r}; runpy.run_module('rv_rig.cli', run_name='__main__')")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        for line in proc.stderr:  # once it steps: the progress line
            if "simulated" in line:
                break
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and err.strip().splitlines()[-1] == "rv-rig simulate: interrupted", err
    assert "Traceback" not in err and list(tmp_path.iterdir()) == []


def test_a_result_file_is_written_whole_or_not_at_all(tmp_path):
    from rv_msgs_py.files import written_whole

    target = tmp_path / "sub" / "r.npz"
    with pytest.raises(RuntimeError):
        with written_whole(target) as temp:
            assert temp.endswith(".npz") and Path(temp).parent == target.parent
            Path(temp).write_bytes(b"half")
            raise RuntimeError("the writer failed")
    assert list(target.parent.iterdir()) == []  # neither the target nor the temporary file
    with written_whole(target) as temp:
        np.savez(temp, x=np.arange(3))
    assert sorted(target.parent.iterdir()) == [target] and np.load(target)["x"].tolist() == [0, 1, 2]
