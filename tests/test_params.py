"""Each kind of invalid parameter file gives its own clear error naming the field, the value and the reason."""

import copy
import re
import math

import pytest
import yaml

from rv_sim_node.params import ParameterError, load_reducer, preset_path
from rv_sim_node.params.reducer import reducer_from_dict


@pytest.fixture
def base():
    return yaml.safe_load(preset_path("seed002_rv").read_text())


def problems(data):
    with pytest.raises(ParameterError) as exc:
        reducer_from_dict(data, "test.yaml")
    return exc.value.problems, str(exc.value)


def test_presets_load():
    for name in ("seed002_rv", "seed000_prvt", "rv320e", "rv40e_class"):
        red = load_reducer(name)
        assert red.source and red.assumed


def test_unit_suffix_converted(base):
    red = reducer_from_dict(base)
    assert red.second_stage.eccentricity_m == pytest.approx(1.3e-3)
    assert red.first_stage.pressure_angle_rad == pytest.approx(0.3490658504)


def test_compound_unit_suffixes_read_as_their_units(base):
    """A stiffness in N/um or N/mm and a torsional one in N.m/arcmin: the longer SI suffix (_n_m, _nm_rad) is
    matched before the length's or the angle's it ends with (_m, _rad), which would read N/um as um."""
    si = reducer_from_dict(base)
    data = copy.deepcopy(base)
    cranks, first = data["cranks"], data["first_stage"]
    cranks["crank_bearing_stiffness_n_um"] = float(cranks.pop("crank_bearing_stiffness_n_m")) / 1e6
    first["single_tooth_stiffness_n_mm"] = float(first.pop("single_tooth_stiffness_n_m")) / 1e3
    cranks["torsional_stiffness_nm_arcmin"] = 2.5e5 * math.pi / 10800.0  # 2.5e5 N.m/rad
    red = reducer_from_dict(data)
    assert red.cranks.crank_bearing_stiffness_n_m == pytest.approx(si.cranks.crank_bearing_stiffness_n_m, rel=1e-12)
    assert red.first_stage.single_tooth_stiffness_n_m == pytest.approx(si.first_stage.single_tooth_stiffness_n_m,
                                                                       rel=1e-12)
    assert red.cranks.torsional_stiffness_nm_rad == pytest.approx(2.5e5, rel=1e-12)
    # per degree and per arcsec too, through the stiffness's own suffix: the angle's _rad (a shorter suffix) once
    # took ..._nm_deg as degrees, reading 1000 N.m/deg as 17.5 N.m/rad
    for edge, per_rad in (("nm_deg", 180.0 / math.pi), ("nm_arcsec", 648000.0 / math.pi)):
        data = copy.deepcopy(base)
        data["cranks"][f"torsional_stiffness_{edge}"] = 1000.0
        assert reducer_from_dict(data).cranks.torsional_stiffness_nm_rad == pytest.approx(1000.0 * per_rad,
                                                                                          rel=1e-12)


def test_a_heat_capacity_per_degree_celsius_is_per_kelvin_with_no_offset():
    """J/C is J/K: a degree Celsius is a kelvin's step. The temperature's edge unit (_k read as _c, offset by 273.15 K)
    once matched the "_k" that "_per_k" ends with, so that thermal_capacity_j_per_c: 4200 was read as 4473.15 J/K; a
    temperature in C still takes its offset, from the file and from --set alike."""
    from rv_rig.sweep.study import apply_settings

    data = yaml.safe_load(preset_path("rv40e_class").read_text(encoding="utf-8"))
    housing = data["housing"]
    housing["thermal_capacity_j_per_c"] = housing.pop("thermal_capacity_j_per_k")
    housing["lubricant_thermal_capacity_j_per_c"] = 1000.0
    housing["lubricant_to_case_resistance_k_w"] = 0.1
    red = reducer_from_dict(data)
    assert red.housing.thermal_capacity_j_per_k == 4200.0
    assert red.housing.lubricant_thermal_capacity_j_per_k == 1000.0
    data["friction"]["case_temperature_c"] = 30.0
    assert reducer_from_dict(data).friction.case_temperature_k == pytest.approx(303.15)
    red = apply_settings(load_reducer("rv40e_class"), ["housing.thermal_capacity_j_per_c=5000"])
    assert red.housing.thermal_capacity_j_per_k == 5000.0


def test_tooth_difference_must_be_one(base):
    base["second_stage"]["z_pin"] = 41
    probs, text = problems(base)
    assert any(p.field == "second_stage.z_pin" and "must be 1" in p.reason for p in probs)
    assert "41" in text


def test_negative_stiffness(base):
    base["cranks"]["crank_bearing_stiffness_n_m"] = -5.0
    probs, text = problems(base)
    assert [p.field for p in probs] == ["cranks.crank_bearing_stiffness_n_m"]
    assert "out of range" in probs[0].reason and "-5" in text


def test_ratio_disagrees(base):
    base["rated"]["ratio"] = 120
    probs, _ = problems(base)
    assert probs[0].field == "rated.ratio" and "81" in probs[0].reason


def test_unknown_and_missing_fields_reported_together(base):
    d = copy.deepcopy(base)
    d["first_stage"]["z_sunn"] = 16
    del d["first_stage"]["z_sun"]
    d["housing"]["mass_kg"] = "heavy"
    probs, _ = problems(d)
    fields = {p.field for p in probs}
    assert {"first_stage.z_sunn", "first_stage.z_sun", "housing.mass_kg"} <= fields


def test_bad_stage_type_and_planets(base):
    base["second_stage"]["type"] = "harmonic"
    base["first_stage"]["n_planets"] = 4
    probs, _ = problems(base)
    fields = {p.field for p in probs}
    assert "second_stage.type" in fields and "first_stage.n_planets" in fields


def test_malformed_yaml(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("first_stage: [1, 2\n")
    with pytest.raises(ParameterError) as exc:
        load_reducer(f)
    assert "not valid YAML" in str(exc.value) and "line" in str(exc.value)


def test_top_level_not_mapping(tmp_path):
    f = tmp_path / "list.yaml"
    f.write_text("- 1\n- 2\n")
    with pytest.raises(ParameterError, match="top level must be a mapping"):
        load_reducer(f)


def _file_loaders():
    from rv_rig.sweep.study import load_study
    from rv_sim_node.rig.config import load_rig_config
    from rv_sim_node.rig.program import load_program

    red = load_reducer("seed002_rv")
    return {"reducer": load_reducer, "rig config": lambda f: load_rig_config(f, red), "test program": load_program,
            "study": load_study}


@pytest.mark.parametrize("kind", ["reducer", "rig config", "test program", "study"])
@pytest.mark.parametrize("content, value, reason", [
    (b"\xff\xfe\x00k: 1\n", "byte 0", "not UTF-8 text (invalid start byte): a {kind} file is YAML"),
    (b"a: [1,\n", "line 2, column 1", "not valid YAML: expected the node content"),
    (b"- 1\n- 2\n", "a list", "top level must be a mapping of fields"),
    (b"", "the file is empty", "top level must be a mapping of fields"),
    (None, "{path}", "cannot read {kind}: No such file or directory"),
])
def test_every_parameter_file_kind_names_a_file_it_cannot_take_and_why(tmp_path, kind, content, value, reason):
    """Reducer, rig configuration, test program and study files fail alike, with the file, where and why, before any
    field is looked at: a binary (or UTF-16) file, broken YAML, a top level that is no mapping, an empty file (a rig
    config takes it: every field its default), a missing file."""
    f = tmp_path / "p.yaml"
    if content is not None:
        f.write_bytes(content)
    if kind == "rig config" and content == b"":
        _file_loaders()[kind](f)
        return
    with pytest.raises(ParameterError) as exc:
        _file_loaders()[kind](f)
    assert exc.value.source == str(f) and len(exc.value.problems) == 1, str(exc.value)
    (problem,) = exc.value.problems
    assert (problem.field, problem.value) == ("<file>", value.format(path=f)), str(exc.value)
    if content is None and kind == "study":  # a study's name may also be a shipped one's
        reason = "no such study file or shipped study"
    assert problem.reason.startswith(reason.format(kind=kind)), str(exc.value)


def test_unknown_preset():
    with pytest.raises(ParameterError, match="unknown preset"):
        load_reducer("rv9000")


def test_nan_rejected(base):
    base["carrier"]["mass_kg"] = float("nan")
    probs, _ = problems(base)
    assert probs[0].field == "carrier.mass_kg" and "finite" in probs[0].reason


def test_shortening_coefficient(base):
    base["second_stage"]["eccentricity_mm"] = 1.7  # K1 = 1.7 * 40 / 64 > 1
    probs, _ = problems(base)
    assert any("shortening coefficient" in p.reason for p in probs)


def _flat_keys(data: dict, path: str = "") -> list[str]:
    out = []
    for k, v in data.items():
        p = f"{path}.{k}" if path else k
        out += _flat_keys(v, p) if isinstance(v, dict) else [p]
    return out


def test_the_reducer_fields_reference_is_what_the_loader_takes(capsys):
    """`rv-rig presets --fields` lists the reducer file's fields (the reference for writing one): every key of every
    preset file is one of them (by its SI name or a customary unit's), and each one it calls required is one whose
    absence the loader names as missing."""
    import json

    from rv_rig.cli import main
    from rv_sim_node.params import list_presets
    from rv_sim_node.params.reducer import Reducer
    from rv_sim_node.params.schema import field_docs

    docs = field_docs(Reducer)
    names = {d.path for d in docs} | {d.path.rsplit(".", 1)[0] + "." + n if "." in d.path else n
                                      for d in docs for n in d.customary_names}
    for preset in list_presets():
        data = yaml.safe_load(preset_path(preset).read_text(encoding="utf-8"))
        assert set(_flat_keys(data)) <= names, (preset, set(_flat_keys(data)) - names)
    base = yaml.safe_load(preset_path("seed002_rv").read_text(encoding="utf-8"))
    required = [d for d in docs if d.required and d.variant in ("", "type: cycloid") and d.path != "second_stage.type"]
    assert {"rated.torque_nm", "cranks.crank_bearing_stiffness_n_m", "second_stage.z_pin"} <= {d.path for d in required}
    for d in required:
        data = copy.deepcopy(base)
        section, _, key = d.path.rpartition(".")
        holder = data[section] if section else data
        for k in (key, *d.customary_names):
            holder.pop(k, None)
        with pytest.raises(ParameterError, match=f"- {re.escape(d.path)} = None: required field is missing"):
            reducer_from_dict(data)
    # the ranges are the loader's: just outside one fails naming it
    ecc = next(d for d in docs if d.path == "second_stage.eccentricity_m" and d.variant == "type: cycloid")
    assert ecc.unit == "m" and ecc.range == "[0.0001, 0.02]" and "eccentricity_mm" in ecc.customary_names
    assert next(d for d in docs if d.path == "housing.thermal_capacity_j_per_k").unit == "J/K"
    assert main(["presets", "--fields"]) == 0
    text = capsys.readouterr().out
    assert "second_stage (type: cycloid)" in text and "second_stage (type: small_tooth_difference_involute)" in text
    assert "  eccentricity_m " in text and "(0.0, inf)" in text and "inf]" not in text
    assert main(["presets", "--fields", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["fields"]
    assert [r["path"] for r in rows] == [d.path for d in docs] and rows[0]["required"] is True


def test_the_rig_config_fields_reference_is_what_the_loader_takes(capsys, tmp_path):
    """`rv-rig presets --fields rig`: every key of the example rig configs is one of its fields, each in its unit
    (Hz, g, mV/g, K), and a torque flange's section, given, needs the two it calls required."""
    import json

    from rv_rig.cli import main
    from rv_sim_node.params.schema import field_docs
    from rv_sim_node.rig.config import RigConfig, load_rig_config

    docs = field_docs(RigConfig)
    names = {d.path for d in docs} | {d.path.rsplit(".", 1)[0] + "." + n if "." in d.path else n
                                      for d in docs for n in d.customary_names}
    for example in ("examples/rig_config.yaml", "examples/rig_config_slow_logging.yaml"):
        keys = set(_flat_keys(yaml.safe_load(open(example, encoding="utf-8"))))
        assert keys and keys <= names, (example, keys - names)
    unit = {d.path: d.unit for d in docs}
    assert unit["sensors.accelerometer.rate_hz"] == "Hz" and unit["sensors.accelerometer.range_g"] == "g"
    assert unit["sensors.accelerometer.sensitivity_mv_per_g"] == "mV/g" and unit["ambient_temperature_k"] == "K"
    required = {d.path for d in docs if d.required}
    assert required == {f"sensors.{s}.{f}" for s in ("input_torque", "output_torque") for f in ("range_nm",
                                                                                               "noise_rms_nm")}
    red = load_reducer("seed002_rv")
    partial = tmp_path / "rig.yaml"
    partial.write_text(yaml.safe_dump({"sensors": {"input_torque": {"bandwidth_hz": 500.0}}}), encoding="utf-8")
    with pytest.raises(ParameterError) as err:
        load_rig_config(partial, red)
    assert "sensors.input_torque.range_nm = None: required field is missing" in str(err.value)
    assert main(["presets", "--fields", "rig", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["file"] == "rig" and [r["path"] for r in out["fields"]] == [d.path for d in docs]
