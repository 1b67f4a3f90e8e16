import pytest

from rv_sim_node.kinematics import characteristic_frequencies, ratio_from_teeth, reduction_ratio
from rv_sim_node.params import list_presets, load_reducer


def test_seed002_table4_exact(seed002):
    cf = characteristic_frequencies(seed002, 1215.0)
    assert cf.ratio == 81.0
    assert cf.input_shaft_hz == pytest.approx(20.25, abs=1e-12)
    assert cf.output_hz == pytest.approx(0.25, abs=1e-12)
    assert cf.crank_rotation_hz == pytest.approx(10.0, abs=1e-12)
    assert cf.first_stage_mesh_hz == pytest.approx(320.0, abs=1e-9)
    assert cf.second_stage_mesh_hz == pytest.approx(390.0, abs=1e-9)
    assert cf.pin_pass_hz == pytest.approx(400.0, abs=1e-9)


def test_seed002_ratio_is_81_not_120():
    # seed 002 multiplies i1 = 3 by i2 = 40; the carrier is the output of both stages, so the ratio is 81
    assert ratio_from_teeth(16, 32, 40, 39) == 81.0
    assert ratio_from_teeth(16, 32, 40, 39) != 3 * 40


def test_orders_are_the_same_at_every_speed_and_at_rest(capsys):
    """The orders of the output revolution do not depend on the speed: at 0 rpm too (they divided by the output's
    frequency, a ZeroDivisionError traceback from `rv-rig kinematics PRESET --input-rpm 0`)."""
    import json

    from rv_rig.cli import main

    red = load_reducer("seed002_rv")
    at_rest, running = characteristic_frequencies(red, 0.0), characteristic_frequencies(red, -1215.0)
    assert all(v == 0.0 for v in at_rest.frequencies_hz().values())
    for k, v in running.orders().items():
        assert at_rest.orders()[k] == pytest.approx(v, rel=1e-12)
        assert running.frequencies_hz()[k] / running.output_hz == pytest.approx(v, rel=1e-12)
    assert at_rest.orders()["pin_pass_hz"] == pytest.approx(1600.0, rel=1e-12)  # 400 Hz at 0.25 Hz (Table 4)
    assert main(["kinematics", "seed002_rv", "--input-rpm", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frequencies_hz"]["first_stage_mesh_hz"] == 0.0 and out["orders"]["first_stage_mesh_hz"] == 1280.0


@pytest.mark.parametrize("name", list_presets())
def test_every_preset_ratio_and_orders_exact(name):
    red = load_reducer(name)
    i = reduction_ratio(red)
    assert red.rated.ratio is None or red.rated.ratio == pytest.approx(i, rel=1e-12)
    cf = characteristic_frequencies(red, 1000.0)
    orders = cf.orders()
    assert orders["output_hz"] == pytest.approx(1.0, rel=1e-12)
    assert orders["input_shaft_hz"] == pytest.approx(i, rel=1e-12)
    # crank turns (i - 1) z_sun / z_planet times per output revolution, meshes z times per crank turn
    fs = red.first_stage
    assert orders["crank_rotation_hz"] == pytest.approx((i - 1) * fs.z_sun / fs.z_planet, rel=1e-12)
    assert orders["first_stage_mesh_hz"] == pytest.approx((i - 1) * fs.z_sun, rel=1e-12)
