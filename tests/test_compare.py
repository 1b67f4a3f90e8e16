"""Real rig data from CSV or Parquet (a mapping YAML) and the comparison of a simulated run with it."""

import math
import subprocess
import sys

import numpy as np
import pytest

from rv_analysis.csvsource import MappingError, load_mapping, read_csv, read_parquet
from rv_msgs_py.blocks import save_blocks_npz
from rv_sim_node.params import load_reducer
from rv_sim_node.rig import Rig, load_program


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    run = Rig(load_reducer("seed002_rv"), load_program("seed002_run")).collect()
    npz = d / "sim.npz"
    save_blocks_npz(str(npz), run.streams, {"preset": "seed002_rv", "ratio": 81.0, "rated_torque_nm": 412.0})
    return d, run


def _rig_csv(path, run, every=2):
    """The example mapping's layout: 5 kHz, ms, output angle in deg, input speed in rpm, TE in arcsec, oil temp."""
    enc, tq = run.streams["encoders"], run.streams["torque"]
    t = enc.times_s()[::every]
    th_in, th_out = enc.data[::every, 0], enc.data[::every, 1]
    n_in = np.gradient(th_in, t) * 60 / (2 * math.pi)
    te = (th_out - th_in / 81.0) * 206264.80624709636
    lines = ["t_ms;phi_out_deg;n_in_rpm;T_out_Nm;T_oil_C;TE_arcsec"]
    for k in range(len(t)):
        vals = [t[k] * 1e3, math.degrees(th_out[k]), n_in[k], tq.data[::every, 1][k], 41.2, te[k]]
        lines.append(";".join(f"{v:.10f}".replace(".", ",") for v in vals))
    path.write_text("\n".join(lines) + "\n")


def test_csv_import_with_the_example_mapping(sim_run):
    d, run = sim_run
    _rig_csv(d / "rig.csv", run)
    blocks = read_csv(d / "rig.csv", load_mapping("examples/rig_csv_mapping.yaml"))
    enc = blocks["encoders"]
    assert enc.rate_hz == pytest.approx(5000.0)
    assert np.allclose(enc.data[:, 1], run.streams["encoders"].data[::2, 1], atol=1e-9)
    assert np.allclose(enc.data[:, 0], run.streams["encoders"].data[::2, 0], atol=1e-6)  # (phi_out - TE) * i
    assert "accel" not in blocks
    # the oil thermometer's column in degrees Celsius, in K inside: the temperature stream at the file's rate
    temp = blocks["temperature"]
    assert temp.channels == ("case_temperature_k",) and temp.rate_hz == pytest.approx(5000.0)
    assert np.allclose(temp.data, 41.2 + 273.15, rtol=0, atol=1e-9)


def test_compare_sim_with_rig_csv_reports_metrics_and_what_is_missing(sim_run, tmp_path):
    d, run = sim_run
    _rig_csv(d / "rig.csv", run)
    out = tmp_path / "report"
    p = subprocess.run([sys.executable, "-m", "rv_rig.cli", "compare", str(d / "sim.npz"), str(d / "rig.csv"),
                        "--mapping", "examples/rig_csv_mapping.yaml", "--preset", "seed002_rv", "--window-a", "0.2",
                        "0.8", "--window-b", "0.2", "0.8", "--out", str(out), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    import json

    res = json.loads(p.stdout)
    te = next(r for r in res["metrics"] if r["metric"] == "TE peak-to-peak")
    assert te["relative"] == pytest.approx(0.0, abs=0.05)
    # the case thermometers: the sim's room (20 C) against the rig's oil (41.2 C), a difference but no ratio
    case = next(r for r in res["metrics"] if r["metric"] == "case temperature")
    assert case["A"] == pytest.approx(20.0, abs=0.01) and case["B"] == pytest.approx(41.2, abs=1e-9)
    assert case["difference"] == pytest.approx(21.2, abs=0.01) and case["relative"] is None
    assert any("vibration" in m or "acceleration" in m for m in res["not_compared"])
    report = (out / "report.md").read_text()
    assert "| TE peak-to-peak |" in report and (out / "te_one_revolution.png").exists()


def test_a_relative_difference_is_given_only_where_it_says_more_than_that_a_is_near_zero():
    from rv_analysis.compare import MAX_RELATIVE, relative_difference

    assert relative_difference(224.75, 227.0) == pytest.approx(2.25 / 224.75)
    assert relative_difference(-2.0, 1.0) == pytest.approx(1.5)  # signed: against |A|
    assert relative_difference(1.0, 1.0 + MAX_RELATIVE) == pytest.approx(MAX_RELATIVE)
    for a, b in ((-1.4867e-05, 1.7506), (-2.3157e-12, 0.3), (0.0, 1.0), (float("nan"), 1.0), (1.0, float("inf"))):
        assert math.isnan(relative_difference(a, b)), (a, b)


def _csv_as_parquet(csv_path, parquet_path, **changes):
    """The CSV's table as a DAQ's Parquet export would hold it: the same column names, float64 (changes: a column
    replaced by another array, e.g. of another type)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    lines = csv_path.read_text().splitlines()
    names = lines[0].split(";")
    rows = np.array([[float(c.replace(",", ".")) for c in line.split(";")] for line in lines[1:]])
    cols = {n: changes.get(n, rows[:, k]) for k, n in enumerate(names)}
    pq.write_table(pa.table(cols), parquet_path)


def test_a_rig_s_parquet_export_reads_as_its_csv(sim_run, tmp_path, capsys):
    import pyarrow as pa

    from rv_rig.cli import main

    d, run = sim_run
    _rig_csv(d / "rig.csv", run)
    _csv_as_parquet(d / "rig.csv", tmp_path / "rig.parquet")
    mapping = load_mapping("examples/rig_csv_mapping.yaml")
    from_csv, from_parquet = read_csv(d / "rig.csv", mapping), read_parquet(tmp_path / "rig.parquet", mapping)
    assert sorted(from_csv) == sorted(from_parquet) == ["encoders", "temperature", "torque"]
    for k, b in from_csv.items():
        q = from_parquet[k]
        assert (q.t0_s, q.period_s, q.channels, q.units) == (b.t0_s, b.period_s, b.channels, b.units)
        assert np.array_equal(q.data, b.data), k
    # columns by index too (t_ms is column 0)
    by_index = dict(mapping, time={"column": 0, "unit": "ms"})
    assert read_parquet(tmp_path / "rig.parquet", by_index)["encoders"].t0_s == from_csv["encoders"].t0_s
    # analyze: the same report from either file
    argv = ["--mapping", "examples/rig_csv_mapping.yaml", "--json"]
    assert main(["analyze", str(d / "rig.csv"), *argv]) == 0
    csv_report = capsys.readouterr().out
    assert main(["analyze", str(tmp_path / "rig.parquet"), *argv]) == 0
    assert capsys.readouterr().out == csv_report
    # bad exports: a missing or non-numeric column, an index past the end, no rows, not Parquet, no mapping
    n = len(from_csv["encoders"].data)
    _csv_as_parquet(d / "rig.csv", tmp_path / "text.parquet", T_out_Nm=pa.array(["411,8"] * n))
    with pytest.raises(MappingError, match="'T_out_Nm' is string, not numbers"):
        read_parquet(tmp_path / "text.parquet", mapping)
    with pytest.raises(MappingError, match="no column 'phi_out'"):
        read_parquet(tmp_path / "rig.parquet", dict(mapping, channels={"output_angle": {"column": "phi_out"}}))
    for read, f in ((read_parquet, tmp_path / "rig.parquet"), (read_csv, d / "rig.csv")):  # both: a clear error
        with pytest.raises(MappingError, match="no column 9 \\(it has 6\\)"):
            read(f, dict(mapping, time={"column": 9, "unit": "ms"}))
    import pyarrow.parquet as pq

    pq.write_table(pq.read_table(tmp_path / "rig.parquet").slice(0, 0), tmp_path / "empty.parquet")
    with pytest.raises(MappingError, match="no data rows"):
        read_parquet(tmp_path / "empty.parquet", mapping)
    (tmp_path / "junk.parquet").write_bytes(b"PAR1" + b"\0" * 64)
    with pytest.raises(MappingError, match="not a readable Parquet file"):
        read_parquet(tmp_path / "junk.parquet", mapping)
    assert main(["analyze", str(tmp_path / "rig.parquet")]) == 2
    err = capsys.readouterr().err
    assert "needs --mapping" in err and "constant case" in err and "Traceback" not in err


@pytest.mark.parametrize("text, fragment", [
    ("t_ms;phi_out_deg\n0,0;1,0\n0,2;1,0\n", "no column"),
    ("t_ms;phi_out_deg;n_in_rpm;T_out_Nm;T_oil_C;TE_arcsec\n0,0;x;1;1;1;1\n", "not numbers"),
    ("t_ms;phi_out_deg;n_in_rpm;T_out_Nm;T_oil_C;TE_arcsec\n0,0;1;1;1;1;1\n0,0;1;1;1;1;1\n", "not strictly"),
])
def test_bad_csv_gives_clear_errors(tmp_path, text, fragment):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(MappingError, match=fragment):
        read_csv(f, load_mapping("examples/rig_csv_mapping.yaml"))


def test_bad_mapping(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("channels: {output_angle: {column: a, unit: furlong}}\n")
    with pytest.raises(MappingError, match="allowed rad, deg"):
        load_mapping(f)


@pytest.mark.parametrize("content, message", [
    (b"channels: {output_angle: [a, deg}\n", "line 1, column 33: not valid YAML: expected ',' or ']', but got '}'"),
    (b"channels:\n  te: {column: \xb5TE}\n", "byte 25: not UTF-8 text (invalid start byte): a mapping file is YAML"),
    (None, "cannot read mapping: No such file or directory"),
])
def test_a_mapping_file_that_cannot_be_read_is_one_line_naming_where(tmp_path, content, message):
    """A mapping that is not YAML, not UTF-8 or not there: one line naming the file and where in it, as the
    parameter files' (pyyaml's own message took six lines, with the file's text)."""
    f = tmp_path / "m.yaml"
    if content is not None:
        f.write_bytes(content)
    with pytest.raises(MappingError) as err:
        load_mapping(f)
    assert str(err.value) == f"{f}: {message}"


@pytest.mark.parametrize("fmt, quantum_s", [("{:.3f}", 1e-6), ("{:.6e}", 1e-7), ("{:.6f}", 1e-9)])
def test_a_csv_s_times_printed_to_a_quantum_read_as_equally_spaced(tmp_path, fmt, quantum_s):
    """A DAQ export at 25.6 kHz with its time in ms printed to 3 decimals steps by 0.039 and 0.040 ms: the median
    step (0.039 ms) was taken as the period, 2.5 % off, and the file refused as not equally spaced. The period is
    now the span's, each step within the printed quantum of it; a missing row is still refused."""
    rate = 25600.0
    t_ms = np.arange(2560) / rate * 1e3
    acc = np.sin(2 * np.pi * 640.0 * t_ms / 1e3)
    rows = ["t_ms,acc"] + [f"{fmt.format(t)},{a:.6f}" for t, a in zip(t_ms, acc)]
    mapping = tmp_path / "m.yaml"
    mapping.write_text("time: {column: t_ms, unit: ms}\nchannels: {housing_accel: {column: acc, unit: g}}\n")
    f = tmp_path / "acc.csv"
    f.write_text("\n".join(rows) + "\n")
    block = read_csv(f, load_mapping(mapping))["accel"]
    assert block.period_s == pytest.approx(1 / rate, rel=quantum_s * rate / len(t_ms) + 1e-9)
    assert block.n == 2560
    del rows[1000]  # a lost sample: a step of two periods
    f.write_text("\n".join(rows) + "\n")
    with pytest.raises(MappingError, match="not equally spaced"):
        read_csv(f, load_mapping(mapping))
    # printed coarser than a sample (0.1 ms at 25.6 kHz): say so
    coarse = ["t_ms,acc"] + [f"{t:.1f},{a:.6f}" for t, a in zip(t_ms, acc)]
    f.write_text("\n".join(coarse) + "\n")
    with pytest.raises(MappingError, match="printed to 0.0001 s, a sample's step or coarser: give sample_rate_hz"):
        read_csv(f, load_mapping(mapping))


def test_a_parquet_export_s_float32_times_read_as_equally_spaced(tmp_path):
    """A DAQ that stores its time as float32: 10 s at 25.6 kHz is stored in steps of 0.95 us, 2.4 % of a period,
    and the file was refused as not equally spaced. The tolerance is now the stored spacing."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rate = 25600.0
    t = (np.arange(256000) / rate).astype(np.float32)
    pq.write_table(pa.table({"t": t, "acc": np.sin(2 * np.pi * 640.0 * t.astype(float))}), tmp_path / "f32.parquet")
    mapping = tmp_path / "m.yaml"
    mapping.write_text("time: {column: t, unit: s}\nchannels: {housing_accel: {column: acc, unit: g}}\n")
    block = read_parquet(tmp_path / "f32.parquet", load_mapping(mapping))["accel"]
    assert block.n == 256000 and block.period_s == pytest.approx(1 / rate, rel=1e-8)
    pq.write_table(pa.table({"t": np.delete(t, 5000), "acc": np.zeros(len(t) - 1)}), tmp_path / "gap.parquet")
    with pytest.raises(MappingError, match="not equally spaced"):
        read_parquet(tmp_path / "gap.parquet", load_mapping(mapping))


def test_the_te_overlay_plots_the_stretch_the_te_figure_was_taken_on(sim_run):
    """The compare report's TE plot drew the whole run, whose load ramp's elastic twist (100 arcsec) swamped the TE
    (0.42 arcsec p-p): it now draws the TE figure's own steady-load tail, unwrapped."""
    from rv_analysis.compare import _te_over_one_rev
    from rv_analysis.figures import ReducerInfo, analyze
    from rv_msgs_py.definitions import transmission_error_rad
    from rv_msgs_py.units import RAD_PER_ARCSEC

    _, run = sim_run
    rep = analyze(run.streams, ReducerInfo(81.0, 412.0))
    assert rep.te.valid and rep.te.t_start_s > 0.1
    th_in, th_out = _te_over_one_rev(run.streams, rep.te)
    te = transmission_error_rad(th_in, th_out, 81.0) / RAD_PER_ARCSEC
    assert np.ptp(te) == pytest.approx(rep.te.peak_to_peak_arcsec, rel=1e-9)
    whole_in, whole_out = _te_over_one_rev(run.streams, None)
    assert np.ptp(transmission_error_rad(whole_in, whole_out, 81.0) / RAD_PER_ARCSEC) > 50.0
