"""The rig's heat balance (rig.thermal, Rig._warm): the lumped case's law against its ODE, the housing's thermal
fields and their errors, the heat it takes against the power the reducer loses at its flanges, the oil that thins as
the case warms (the bearings' lubricant moment follows), the thermometer's stream, its display message and the
efficiency's case temperature."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.integrate
import yaml

from rv_analysis.figures import ReducerInfo, analyze
from rv_msgs_py.units import celsius_to_kelvin
from rv_sim_node.params import ParameterError, load_reducer, preset_path
from rv_sim_node.params.reducer import reducer_from_dict, walther_viscosity_m2_s
from rv_sim_node.rig.config import RigConfig, SensorsConfig, ThermometerConfig, load_rig_config
from rv_sim_node.rig.program import load_program
from rv_sim_node.rig.rig import Rig
from rv_sim_node.rig.thermal import CaseThermal

from paramcheck import refusal

VG100 = (100e-6, 11.1e-6)  # an ISO VG 100 mineral oil at 40 C and 100 C, m2/s


def test_the_case_law_is_the_exact_solution_of_its_ode_whatever_the_steps():
    case = CaseThermal(capacity_j_k=4000.0, resistance_k_w=0.6, ambient_k=293.15)
    assert case.time_constant_s == pytest.approx(2400.0)
    assert case.steady_temperature_k(25.0) == pytest.approx(293.15 + 15.0)
    # one time constant from the room under 25 W: 1 - 1/e of the 15 K rise
    assert case.temperature_after_k(293.15, 25.0, 2400.0) - 293.15 == pytest.approx(15.0 * (1.0 - math.exp(-1.0)))
    sol = scipy.integrate.solve_ivp(lambda t, y: [(25.0 - (y[0] - 293.15) / 0.6) / 4000.0], (0.0, 3000.0), [300.0],
                                    rtol=1e-12, atol=1e-12)
    assert case.temperature_after_k(300.0, 25.0, 3000.0) == pytest.approx(sol.y[0, -1], abs=1e-9)
    # cut into 1000 steps of 3 s: the same (the law is exact over each step, so the cut does not matter)
    t = 300.0
    for _ in range(1000):
        t = case.temperature_after_k(t, 25.0, 3.0)
    assert t == pytest.approx(sol.y[0, -1], abs=1e-9)
    # without heat it cools to the room; a step of any length stays between the start and the steady temperature
    assert case.temperature_after_k(330.0, 0.0, 1e7) == pytest.approx(293.15)
    assert 293.15 < case.temperature_after_k(330.0, 0.0, 3000.0) < 330.0


def test_the_lubricant_s_node_is_the_exact_solution_of_its_two_odes_whatever_the_steps():
    """With a lubricant's node (C_l 300 J/K, R_l 0.05 K/W to the case): the exact update against solve_ivp of
    C_l T_l' = P - (T_l - T) / R_l, C T' = (T_l - T) / R_l - (T - T_room) / R, in one step and in 1000; the steady
    state (the case at P R above the room, the oil P R_l above the case); a tight lubricant-to-case path gives one
    node of the summed capacity; one node is the case law's, bit for bit, at both temperatures."""
    two = CaseThermal(4000.0, 0.6, 293.15, lubricant_capacity_j_k=300.0, lubricant_resistance_k_w=0.05)
    assert two.two_nodes and not CaseThermal(4000.0, 0.6, 293.15).two_nodes

    def rhs(t, y):
        flow = (y[0] - y[1]) / 0.05
        return [(25.0 - flow) / 300.0, (flow - (y[1] - 293.15) / 0.6) / 4000.0]

    sol = scipy.integrate.solve_ivp(rhs, (0.0, 3000.0), [300.0, 295.0], method="LSODA", rtol=1e-12, atol=1e-12)
    assert two.temperatures_after_k(300.0, 295.0, 25.0, 3000.0) == pytest.approx(tuple(sol.y[:, -1]), abs=1e-8)
    state = (300.0, 295.0)
    for _ in range(1000):
        state = two.temperatures_after_k(*state, 25.0, 3.0)
    assert state == pytest.approx(tuple(sol.y[:, -1]), abs=1e-8)
    # the oil leads the case while it warms, and both settle: the case P R above the room, the oil P R_l above that
    early = two.temperatures_after_k(293.15, 293.15, 25.0, 60.0)
    assert early[0] - 293.15 > 3.0 * (early[1] - 293.15) > 0.0
    lub, case = two.temperatures_after_k(293.15, 293.15, 25.0, 1e6)
    assert case == pytest.approx(293.15 + 15.0, abs=1e-9) and lub == pytest.approx(293.15 + 15.0 + 1.25, abs=1e-9)
    assert two.steady_lubricant_temperature_k(25.0) == pytest.approx(lub, abs=1e-9)
    # the slow mode's time constant: a little above the summed capacity's R C (the oil's path adds its R_l)
    assert 4300.0 * 0.6 < two.time_constant_s < 4300.0 * 0.65
    tight = CaseThermal(4000.0, 0.6, 293.15, lubricant_capacity_j_k=300.0, lubricant_resistance_k_w=1e-5)
    lumped = CaseThermal(4300.0, 0.6, 293.15)
    for dt in (10.0, 600.0, 3000.0):
        lub, case = tight.temperatures_after_k(300.0, 300.0, 25.0, dt)
        assert case == pytest.approx(lumped.temperature_after_k(300.0, 25.0, dt), abs=1e-3)
        assert lub - case == pytest.approx(25.0 * 1e-5, rel=0.05)
    one = CaseThermal(4000.0, 0.6, 293.15)
    assert one.temperatures_after_k(300.0, 300.0, 25.0, 30.0) == (one.temperature_after_k(300.0, 25.0, 30.0),) * 2
    with pytest.raises(ValueError, match="both"):
        CaseThermal(4000.0, 0.6, 293.15, lubricant_capacity_j_k=300.0)


def _preset_data(name: str) -> dict:
    """A preset's file as data, without its heat balance (rv40e_class has one): the case held."""
    data = yaml.safe_load(preset_path(name).read_text(encoding="utf-8"))
    for key in ("thermal_capacity_j_per_k", "thermal_resistance_k_w"):
        data["housing"].pop(key, None)
    return data


def _held(red):
    return dataclasses.replace(red, housing=dataclasses.replace(red.housing, thermal_capacity_j_per_k=None,
                                                                thermal_resistance_k_w=None))


@pytest.mark.parametrize("housing, field, words", [
    ({"thermal_capacity_j_per_k": 4000}, "housing.thermal_resistance_k_w", "required with"),
    ({"thermal_resistance_k_w": 0.6}, "housing.thermal_capacity_j_per_k", "required with"),
    ({"thermal_capacity_j_per_k": -5, "thermal_resistance_k_w": 0.6}, "housing.thermal_capacity_j_per_k",
     "allowed [1.0,"),
    ({"thermal_capacity_j_per_k": 4000, "thermal_resistance_k_w": 0.0}, "housing.thermal_resistance_k_w",
     "allowed [0.001,"),
    ({"thermal_capacity_j_per_k": 4000, "thermal_resistance_k_w": 0.6, "lubricant_thermal_capacity_j_per_k": 300},
     "housing.lubricant_to_case_resistance_k_w", "required with"),
    ({"thermal_capacity_j_per_k": 4000, "thermal_resistance_k_w": 0.6, "lubricant_to_case_resistance_k_w": 0.05},
     "housing.lubricant_thermal_capacity_j_per_k", "required with"),
    ({"lubricant_thermal_capacity_j_per_k": 300, "lubricant_to_case_resistance_k_w": 0.05},
     "housing.lubricant_thermal_capacity_j_per_k", "needs the heat balance"),
    ({"thermal_capacity_j_per_k": 4000, "thermal_resistance_k_w": 0.6, "lubricant_thermal_capacity_j_per_k": 300,
      "lubricant_to_case_resistance_k_w": -1}, "housing.lubricant_to_case_resistance_k_w", "allowed [1e-05,"),
])
def test_bad_thermal_fields_name_the_field(housing, field, words):
    data = _preset_data("rv40e_class")
    data["housing"].update(housing)
    text = refusal(data)
    assert field in text and words in text, text


def test_a_case_temperature_without_an_oil_starts_the_heat_balance_and_means_nothing_without_it():
    data = _preset_data("rv40e_class")
    data["friction"]["case_temperature_c"] = 35
    text = refusal(data)
    assert "friction.case_temperature_k" in text and "has no effect" in text, text
    data["housing"].update({"thermal_capacity_j_per_k": 4000, "thermal_resistance_k_w": 0.6})
    red = reducer_from_dict(data, "test.yaml")
    assert red.housing.heat_balance and red.friction.case_temperature_k == pytest.approx(308.15)
    assert Rig(red).case_temperature_k == pytest.approx(308.15)


def test_the_rig_config_reads_the_room_in_celsius_and_checks_its_range(tmp_path):
    red = load_reducer("rv40e_class")
    path = tmp_path / "rig.yaml"
    path.write_text("ambient_temperature_c: 30\nsensors:\n  case_thermometer:\n    resolution_kelvin: 0.1\n")
    cfg = load_rig_config(path, red)
    assert cfg.ambient_temperature_k == pytest.approx(303.15) and cfg.sensors.case_thermometer.resolution_kelvin == 0.1
    path.write_text("ambient_temperature_c: 90\n")
    with pytest.raises(ParameterError) as err:
        load_rig_config(path, red)
    assert "ambient_temperature" in str(err.value) and "60" in str(err.value), str(err.value)


def _with_case(red, capacity_j_k: float, resistance_k_w: float = 0.6):
    return dataclasses.replace(red, housing=dataclasses.replace(
        red.housing, thermal_capacity_j_per_k=capacity_j_k, thermal_resistance_k_w=resistance_k_w))


def test_the_heat_the_case_takes_is_the_power_the_reducer_loses_and_warms_it_by_heat_over_capacity():
    """rv40e_class (bearing friction) at 1215 rpm and rated load, its case nearly adiabatic over a second (R = 100
    K/W): the heat the case takes, C dT/dt, is the power the reducer loses between its flanges (energy is conserved:
    at steady running it stores nothing), as the analysis measures it from the rig's torque flanges and encoders."""
    red = _with_case(load_reducer("rv40e_class"), capacity_j_k=200.0, resistance_k_w=100.0)
    rig = Rig(red)
    rig.command(input_speed_rpm=1215.0, load_torque_nm=412.0)
    rig.advance(0.3)  # run up and settle (the heat balance updates at 0.1, 0.2 and 0.3 s)
    t0_k, t0_s = rig.case_temperature_k, rig.t
    run = rig.collect(duration_s=t0_s + 0.5)
    eff = analyze(run.streams, ReducerInfo(81.0, 412.0)).efficiency
    loss_w = eff.input_power_w - eff.output_power_w
    assert eff.valid and 0.94 < eff.efficiency < 0.98  # the preset's 0.964
    heat_w = 200.0 * (rig.case_temperature_k - t0_k) / (rig.t - t0_s)
    assert heat_w == pytest.approx(loss_w, rel=0.005)  # measured: 24.409 W against 24.417
    assert rig.heat_w == pytest.approx(loss_w, rel=0.01)  # the last update's, over 0.1 s
    # the thermometer reads it: 10 Hz, 0.01 K steps, the case's rise (noise 0.01 K rms)
    temp = run.streams["temperature"]
    assert temp.period_s == pytest.approx(0.1) and temp.channels == ("case_temperature_k",)
    assert np.allclose(temp.data, np.round(temp.data / 0.01) * 0.01, rtol=0, atol=1e-9)
    assert temp.data[-1, 0] - temp.data[0, 0] == pytest.approx(heat_w * 0.4 / 200.0, abs=0.05)


def test_a_frictionless_reducer_stays_at_the_room_and_a_held_case_does_not_move():
    for red, cfg in ((_with_case(load_reducer("seed002_rv"), 10.0), RigConfig(ambient_temperature_k=303.15)),
                     (_held(load_reducer("rv40e_class")), None)):
        rig = Rig(red, load_program("seed002_run"), config=cfg)
        run = rig.collect()
        room = 303.15 if cfg is not None else celsius_to_kelvin(20.0)
        assert rig.case_temperature_k == room  # no heat; or no balance: held
        assert np.all(np.abs(run.streams["temperature"].data - room) < 0.06)  # noise 0.01 K rms


def _oiled_rv40e(temperature_c: float, capacity_j_k: float | None):
    """rv40e_class with Palmgren's moment in its crank bearings (f0 6, dm 34 mm, an ISO VG 100 oil: the shipped
    study rv40e_case_temperature's assumptions) and no other friction, its case at temperature_c to start."""
    data = _preset_data("rv40e_class")
    data["friction"] = {"crank_bearings": {"viscous_factor_f0": 6, "pitch_diameter_mm": 34},
                        "lubricant_viscosity_40c_mm2_s": 100, "lubricant_viscosity_100c_mm2_s": 11.1,
                        "case_temperature_c": temperature_c}
    if capacity_j_k is not None:
        data["housing"].update({"thermal_capacity_j_per_k": capacity_j_k, "thermal_resistance_k_w": 100.0})
    return reducer_from_dict(data, "test.yaml")


def test_the_oil_thins_as_the_case_warms_and_the_running_torque_falls_with_it():
    """At no load the drive's torque is the lubricant's moment, M0 ~ nu^(2/3): a small case (5 J/K) warmed by it
    from 0 C runs freer as it warms, and the bearings' moment in the run's tables is the viscosity's at the case's
    temperature; with the case held, the torque stays."""
    torques = {}
    for name, capacity in (("balance", 5.0), ("held", None)):
        rig = Rig(_oiled_rv40e(0.0, capacity))
        rig.command(input_speed_rpm=1215.0, load_torque_nm=0.0)
        run = rig.collect(duration_s=2.0)
        tq = run.streams["torque"]
        t = tq.t0_s + tq.period_s * np.arange(tq.n)
        early, late = (tq.data[(t > a) & (t <= b), 0].mean() for a, b in ((0.3, 0.6), (1.7, 2.0)))
        torques[name] = (early, late, rig)
    early, late, rig = torques["balance"]
    warmed_k = rig.case_temperature_k - celsius_to_kelvin(0.0)
    assert warmed_k > 1.0  # a few W into 5 J/K for 2 s
    nu_end = walther_viscosity_m2_s(rig.case_temperature_k, *VG100)
    nu_start = walther_viscosity_m2_s(celsius_to_kelvin(0.0), *VG100)
    assert late < early * (nu_end / nu_start) ** (2.0 / 3.0) * 1.5 and late < 0.97 * early
    coeff, w_min = rig.reducer.friction.crank_bearings.viscous_moment_law(
        walther_viscosity_m2_s(rig._viscosity_k, *VG100))
    rows = [n for n, b in enumerate(rig.model.bearings) if b.friction_group == "crank_bearings"]
    brg_f = rig.stepper.tables.brg_f
    assert np.allclose(brg_f[rows, 9], coeff) and np.allclose(brg_f[rows, 10], w_min)
    assert abs(rig._viscosity_k - rig.case_temperature_k) < 0.011
    # the model's own tables are untouched (a second run of the model starts from its file's temperature)
    assert not np.allclose(rig.model.tables.brg_f[rows, 9], coeff)
    held_early, held_late, held = torques["held"]
    assert held.case_temperature_k == celsius_to_kelvin(0.0) and held_late == pytest.approx(held_early, rel=0.02)


def test_with_a_lubricant_s_node_the_oil_runs_hotter_than_the_case_and_the_bearings_follow_the_oil():
    """rv40e_class with Palmgren's moment from 0 C at no load, 1215 rpm, a 5 J/K case (R 100 K/W) and a lubricant's
    node of 0.5 J/K at 2 K/W from it (time constant ~1 s): after 3 s the oil is about P R_l above the case, the
    bearings' moment is the viscosity's at the oil's temperature, the thermometer reads the case, and the simulate
    summary and the sim's figures name both. Without the node the two temperatures are one."""
    data = yaml.safe_load(preset_path("rv40e_class").read_text(encoding="utf-8"))
    oiled = _oiled_rv40e(0.0, 5.0)
    two = dataclasses.replace(oiled, housing=dataclasses.replace(
        oiled.housing, lubricant_thermal_capacity_j_per_k=0.5, lubricant_to_case_resistance_k_w=2.0))
    assert data["housing"].get("lubricant_thermal_capacity_j_per_k") is None  # the preset keeps one node
    rig = Rig(two)
    assert rig.thermal is not None and rig.thermal.two_nodes
    rig.command(input_speed_rpm=1215.0, load_torque_nm=0.0)
    run = rig.collect(duration_s=3.0)
    rise_k = rig.lubricant_temperature_k - rig.case_temperature_k
    assert rig.heat_w > 1.0 and rise_k == pytest.approx(rig.heat_w * 2.0, rel=0.1)
    assert abs(rig._viscosity_k - rig.lubricant_temperature_k) < 0.011  # the oil's temperature sets the moment
    coeff, _ = rig.reducer.friction.crank_bearings.viscous_moment_law(walther_viscosity_m2_s(rig._viscosity_k, *VG100))
    rows = [n for n, b in enumerate(rig.model.bearings) if b.friction_group == "crank_bearings"]
    assert np.allclose(rig.stepper.tables.brg_f[rows, 9], coeff)
    temp = run.streams["temperature"]
    assert abs(temp.data[-1, 0] - rig.case_temperature_k) < 0.06  # the case's thermometer (0.01 K noise)
    assert run.stats["lubricant_temperature_k"] == rig.lubricant_temperature_k
    # the case warms from the oil's flow alone: its energy C dT plus what the oil holds is the heat put in
    stored_j = 5.0 * (rig.case_temperature_k - celsius_to_kelvin(0.0)) + 0.5 * (rig.lubricant_temperature_k
                                                                                 - celsius_to_kelvin(0.0))
    assert 0.5 * rig.heat_w * 3.0 < stored_j < 2.0 * rig.heat_w * 3.0
    one = Rig(oiled)
    one.command(input_speed_rpm=1215.0, load_torque_nm=0.0)
    one.advance(0.5)
    assert one.lubricant_temperature_k == one.case_temperature_k > celsius_to_kelvin(0.0)


def test_the_efficiency_reports_the_case_temperature_and_data_without_a_thermometer_reports_none():
    red = _with_case(load_reducer("rv40e_class"), capacity_j_k=20.0)
    cfg = RigConfig(ambient_temperature_k=celsius_to_kelvin(25.0))
    run = Rig(red, load_program("seed002_run"), config=cfg).collect()
    rep = analyze(run.streams, ReducerInfo(81.0, 412.0))
    eff = rep.efficiency
    assert eff.valid and eff.units["case_temperature_c"] == "C"
    temp = run.streams["temperature"]
    t = temp.t0_s + temp.period_s * np.arange(temp.n)
    in_span = (t >= eff.t_start_s - 0.05) & (t <= eff.t_end_s + 0.05)
    assert eff.case_temperature_c == pytest.approx(temp.data[in_span, 0].mean() - 273.15, abs=1e-9)
    assert 25.0 < eff.case_temperature_c < 26.0
    # the thermal figures: over the whole window (from the start, at the room's 25 C), below the steady running's
    th = rep.thermal
    assert th.valid and 25.0 < th.case_temperature_mean_c < eff.case_temperature_c
    assert th.case_temperature_mean_c == pytest.approx(temp.data[:, 0].mean() - 273.15, abs=1e-9)
    without = analyze({k: v for k, v in run.streams.items() if k != "temperature"}, ReducerInfo(81.0, 412.0))
    assert math.isnan(without.efficiency.case_temperature_c) and without.efficiency.efficiency == eff.efficiency
    assert without.thermal is None


def test_the_display_message_carries_degrees_celsius():
    pytest.importorskip("rclpy")
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Temperature

    from rv_msgs_py.codec import DisplayMessages

    msg = deserialize_message(DisplayMessages().temperature(12.25, 313.4), Temperature)
    assert msg.temperature == pytest.approx(40.25) and msg.variance == 0.0
    assert msg.header.frame_id == "rv_case_thermometer"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 250000000)


def test_rv40e_class_ships_its_assumed_case():
    red = load_reducer("rv40e_class")
    hs = red.housing
    assert hs.heat_balance and hs.thermal_capacity_j_per_k * hs.thermal_resistance_k_w == pytest.approx(2520.0)


def test_the_thermometer_samples_at_its_rate_in_single_sample_blocks():
    cfg = SensorsConfig(case_thermometer=ThermometerConfig(rate_hz=2.0))
    rig = Rig(load_reducer("seed002_rv"), config=RigConfig(sensors=cfg))
    rig.command(input_speed_rpm=100.0)
    blocks = [b for group in rig.blocks(0.1, duration_s=1.0) for b in group if b.stream == "temperature"]
    # at 0, 0.5 and 1 s (a sensor's sample k at k / rate), each in the 0.1 s block it falls in
    assert [b.t0_s for b in blocks] == [0.0, 0.5, 1.0] and all(b.n == 1 and b.period_s == 0.5 for b in blocks)


def test_a_window_with_one_thermometer_reading_from_a_bag_goes_without_it():
    """Through the wire a block of one sample carries no period (codec): a window with one reading cannot give the
    stream one, and the figures go without it instead of failing; two readings give it from their stamps."""
    from rv_msgs_py.blocks import SampleBlock

    red = _with_case(load_reducer("rv40e_class"), capacity_j_k=20.0)
    run = Rig(red, load_program("seed002_run")).collect()
    temp = run.streams["temperature"]
    lone = [SampleBlock("temperature", temp.t0_s + k * temp.period_s, math.nan, temp.seq0 + k, temp.channels,
                        temp.units, temp.data[k:k + 1]) for k in range(temp.n)]
    info = ReducerInfo(81.0, 412.0)
    one = analyze({**run.streams, "temperature": lone[-1:]}, info)
    assert "temperature" not in one.streams and math.isnan(one.efficiency.case_temperature_c)
    # joined (a comparison's plots take whole streams): the period from their stamps
    from rv_msgs_py.blocks import concatenate

    joined = concatenate(lone)
    assert joined.period_s == pytest.approx(temp.period_s, rel=1e-12) and np.array_equal(joined.data, temp.data)
    assert math.isnan(concatenate(lone[:1]).period_s)
    wire = analyze({**run.streams, "temperature": lone}, info)
    assert wire.streams["temperature"].samples == temp.n
    assert wire.efficiency.case_temperature_c == pytest.approx(analyze(run.streams, info).efficiency.case_temperature_c,
                                                               abs=1e-12)


def test_simulate_a_program_reports_the_case_it_warmed(tmp_path, capsys):
    import json

    from rv_msgs_py.blocks import load_blocks_npz
    from rv_rig.cli import main

    # 0.3 s: readings at 0, 0.1, 0.2 and 0.3 s
    argv = ["simulate", "rv40e_class", "--program", "seed002_run", "--duration", "0.3", "--quiet", "--json",
            "--out", str(tmp_path / "run.npz")]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["streams"]["temperature"] == {"samples": 4, "rate_hz": 10.0, "channels": ["case_temperature_k"]}
    assert summary["friction_heat_w"] > 0.0 and 20.0 < summary["case_temperature_end_c"] < 20.01
    streams, _ = load_blocks_npz(str(tmp_path / "run.npz"))
    assert streams["temperature"].units == ("K",)
    assert "lubricant_temperature_end_c" not in summary  # one node
    # with a lubricant's node (set for the run): both temperatures, the oil ahead of the case
    argv[-1] = str(tmp_path / "run2.npz")
    argv += ["--set", "housing.lubricant_thermal_capacity_j_per_k=0.5", "--set",
             "housing.lubricant_to_case_resistance_k_w=2"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["lubricant_temperature_end_c"] > summary["case_temperature_end_c"] + 1.0, summary


def _warming_samples(tau_s: float, span_s: float, rise_k: float = 15.0, rate_hz: float = 10.0, seed: int = 3):
    """A case warming from 20 C by rise_k toward its steady temperature, read at rate_hz by the rig's thermometer
    (noise 0.01 K rms, 0.01 K steps)."""
    t = np.arange(0.0, span_s, 1.0 / rate_hz)
    true_k = celsius_to_kelvin(20.0) + rise_k * (1.0 - np.exp(-t / tau_s))
    noisy = true_k + np.random.default_rng(seed).normal(0.0, 0.01, len(t))
    return t, np.round(noisy / 0.01) * 0.01


def test_thermal_figures_fit_the_warming_law_and_predict_the_steady_temperature():
    from rv_analysis.thermal import thermal_figures

    # three time constants: the law's steady temperature and time constant, to the noise
    t, y = _warming_samples(600.0, 1800.0)
    r = thermal_figures(t, y)
    assert r.valid and r.reason == ""
    assert r.steady_temperature_c == pytest.approx(35.0, abs=0.05)
    assert r.time_constant_s == pytest.approx(600.0, rel=0.01)
    assert r.time_constant_relative_error < 0.01 and r.units["steady_temperature_c"] == "C"
    # how fast it warms at the end: the law's 15 K / 600 s e^-3 = 0.0747 K/min, not the line's mean slope
    assert r.rise_rate_end_k_per_min == pytest.approx(15.0 / 600.0 * math.exp(-3.0) * 60.0, rel=0.05)
    assert r.rise_rate_k_per_min > 3.0 * r.rise_rate_end_k_per_min
    # half a time constant: still the bend of the curve, and so its end
    t, y = _warming_samples(600.0, 300.0)
    r = thermal_figures(t, y)
    assert r.steady_temperature_c == pytest.approx(35.0, abs=1.0) and r.time_constant_s == pytest.approx(600.0, rel=0.1)
    # a minute of an hour's curve: a straight line, its rate (15 K / 3600 s at the start: 0.25 K/min), no steady
    # temperature, and why
    t, y = _warming_samples(3600.0, 60.0)
    r = thermal_figures(t, y)
    assert r.rise_rate_k_per_min == pytest.approx(0.25 * math.exp(-30.0 / 3600.0), rel=0.05)
    assert math.isnan(r.steady_temperature_c) and math.isnan(r.time_constant_s) and "bend" in r.reason
    assert r.valid and r.rise_k == pytest.approx(r.rise_rate_k_per_min, rel=0.02)  # over one minute
    # a case held at the room: no rise
    r = thermal_figures(t, np.full(len(t), celsius_to_kelvin(20.0)))
    assert r.rise_k == pytest.approx(0.0, abs=1e-9) and r.case_temperature_mean_c == pytest.approx(20.0)
    assert math.isnan(r.steady_temperature_c)
    # read by the thermometer (0.01 K noise, 0.01 K steps): the line's slope within its standard error, which is the
    # readings' scatter over the spread of their times, sqrt(s^2 / Sxx) (a minute at 10 Hz: 0.0028 K/min)
    held = _warming_samples(3600.0, 60.0, rise_k=0.0)[1]
    r = thermal_figures(t, held)
    expected_k_per_s = math.sqrt(0.01 ** 2 + 0.01 ** 2 / 12.0) / math.sqrt(np.sum((t - t.mean()) ** 2))
    assert r.rise_rate_error_k_per_min == pytest.approx(expected_k_per_s * 60.0, rel=0.1)
    assert abs(r.rise_rate_k_per_min) < 3.0 * r.rise_rate_error_k_per_min
    assert r.units["rise_rate_error_k_per_min"] == "K/min"
    # the rate at the end: the line's, determined over the minute; the README main job's 0.8 s, nine readings,
    # leave it undetermined by ~1 K/min: none (the live table's "-")
    from rv_analysis.thermal import END_RATE_MAX_ERROR_K_PER_MIN

    assert r.rise_rate_end_k_per_min == r.rise_rate_k_per_min
    short = thermal_figures(t[:9], held[:9])
    assert short.rise_rate_error_k_per_min > 10 * END_RATE_MAX_ERROR_K_PER_MIN
    assert math.isnan(short.rise_rate_end_k_per_min)
    # too few samples, or NaN ones
    assert not thermal_figures(t[:2], y[:2]).valid
    y_nan = y.copy()
    y_nan[::2] = np.nan
    assert thermal_figures(t, y_nan).valid and not thermal_figures(t, np.full(len(t), np.nan)).valid


def test_a_run_stopped_before_the_case_settles_predicts_its_steady_temperature(tmp_path):
    """rv40e_class at 1215 rpm and rated load with a small case (20 J/K, 0.6 K/W: a time constant of 12 s), run for
    15 s: the thermal figures' fit of the thermometer's readings gives the case's own law, T_inf = T_room + P R and
    tau = R C, with P the heat the case took."""
    red = _with_case(load_reducer("rv40e_class"), capacity_j_k=20.0, resistance_k_w=0.6)
    rig = Rig(red)
    rig.command(input_speed_rpm=1215.0, load_torque_nm=412.0)
    run = rig.collect(duration_s=15.0)
    temp = run.streams["temperature"]
    th = analyze({"temperature": temp}, ReducerInfo(81.0, 412.0), t_range=(0.5, 15.0)).thermal
    assert th.valid and th.steady_temperature_c == pytest.approx(20.0 + rig.heat_w * 0.6, abs=0.15)
    assert th.time_constant_s == pytest.approx(12.0, rel=0.03)
    assert th.case_temperature_end_c == pytest.approx(rig.case_temperature_k - 273.15, abs=0.05)
    # the readings and the fitted law ride along for plots (not in the JSON without arrays)
    assert len(th.time_s) == len(th.temperature_c) == len(th.fitted_c) == 146
    assert np.max(np.abs(th.fitted_c - th.temperature_c)) < 0.05 and "fitted_c" not in th.to_dict()
    from rv_analysis.plots import write_plots

    rep = analyze({"temperature": temp}, ReducerInfo(81.0, 412.0))
    assert [p.name for p in write_plots(rep, tmp_path)] == ["case_temperature.png"]
    assert (tmp_path / "case_temperature.png").stat().st_size > 10000


def _lone_blocks(t: np.ndarray, y: np.ndarray, skip: int | None = None):
    """The readings as the wire carries them: one sample per block, no period; skip: one reading lost."""
    from rv_msgs_py.blocks import SampleBlock

    return [SampleBlock("temperature", float(t[k]), math.nan, k, ("case_temperature_k",), ("K",), y[k:k + 1, None])
            for k in range(len(t)) if k != skip]


def test_the_live_thermal_figures_take_their_own_longer_window_and_equal_the_batch_ones_over_it():
    """The analysis node's thermal window (thermal_window_s) over 10 min of a warming case read at 10 Hz, one reading
    per block, beside a 1 s window for the rest: the figures are the batch ones over the window's readings, its
    fit gives the case's law, and the stream's 6000 blocks are held as a few joined ones."""
    from rv_analysis.streaming import THERMAL_JOIN_BLOCKS, StreamingFigures
    from rv_analysis.thermal import thermal_figures

    t, y = _warming_samples(300.0, 600.0)
    live = StreamingFigures(ReducerInfo(81.0, 412.0), window_s=1.0, thermal_window_s=450.0)
    for b in _lone_blocks(t, y):
        live.update(b)
    assert len(live.buffers["temperature"]) <= 2 * THERMAL_JOIN_BLOCKS + 1
    th = live.result().thermal
    sel = t >= t[-1] - 450.0 - 1e-9
    batch = thermal_figures(t[sel], y[sel])
    assert th.t_start_s == pytest.approx(t[-1] - 450.0, abs=0.1) and th.t_end_s == pytest.approx(t[-1])
    # (a joined block's times are t0 + k period, the period its stamps' median step: the readings' own stamps to
    # float rounding, which moves the fit's time constant by 1.4e-9 of itself)
    for key in ("case_temperature_mean_c", "rise_rate_k_per_min", "steady_temperature_c", "time_constant_s"):
        assert getattr(th, key) == pytest.approx(getattr(batch, key), rel=1e-7), key
    assert th.steady_temperature_c == pytest.approx(35.0, abs=0.1) and th.time_constant_s == pytest.approx(
        300.0, rel=0.03)
    # without its own window the thermal figures take the 1 s one: ten readings, a line, no fit
    short = StreamingFigures(ReducerInfo(81.0, 412.0), window_s=1.0)
    for b in _lone_blocks(t, y)[-20:]:
        short.update(b)
    assert math.isnan(short.result().thermal.steady_temperature_c)
    with pytest.raises(ValueError, match="thermal_window_s = 0.5: must not be below window_s = 1"):
        StreamingFigures(ReducerInfo(81.0, 412.0), window_s=1.0, thermal_window_s=0.5)


def test_joining_the_thermometer_s_blocks_keeps_a_lost_reading_a_gap():
    from rv_analysis.streaming import StreamingFigures

    t, y = _warming_samples(300.0, 60.0)
    live = StreamingFigures(ReducerInfo(81.0, 412.0), window_s=1.0, thermal_window_s=60.0)
    for b in _lone_blocks(t, y, skip=100):
        live.update(b)
    blocks = list(live.buffers["temperature"])
    assert sum(b.n for b in blocks) == len(t) - 1 and max(b.n for b in blocks) > 1
    # the joined blocks stop at the lost reading, and the one after it starts a block
    assert any(b.seq0 + b.n == 100 and b.n > 1 for b in blocks) and any(b.seq0 == 101 and b.n > 1 for b in blocks)
    rep = live.result()
    assert rep.streams["temperature"].missing == 1 and len(rep.streams["temperature"].gaps) == 1


def test_the_slow_logging_rig_config_and_the_temperature_rise_program_run_together():
    """The shipped long-run pair (its 30 min are measured in docs/model.md, not here): the config loads under the
    sensors' rules and gives its rates, and the program's first 3 s run on it, the case warming."""
    red = load_reducer("rv40e_class")
    cfg = load_rig_config("examples/rig_config_slow_logging.yaml", red)
    prog = load_program("temperature_rise")
    assert sum(s.duration_s for s in Rig(red, prog).segments) == pytest.approx(1802.0)
    rig = Rig(red, prog, config=cfg)
    run = rig.collect(duration_s=3.0)
    rates = {k: b.rate_hz for k, b in run.streams.items()}
    assert rates == pytest.approx({"encoders": 1000.0, "torque": 1000.0, "accel": 2000.0, "temperature": 1.0})
    assert run.streams["temperature"].n == 4 and rig.case_temperature_k > celsius_to_kelvin(20.0)
