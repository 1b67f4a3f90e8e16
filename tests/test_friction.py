"""Bearing friction (params.Friction, kernel._bearing_friction): its law against the element forces, the power it
turns into heat against the rig's power balance, its direction, its load-independent drag, and its parameters."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml

from rv_analysis.efficiency import efficiency_figures
from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
from rv_sim_node.dynamics.elements import NO_DOF
from rv_sim_node.dynamics.linearize import forces
from rv_sim_node.dynamics.outputs import FrictionHeat, element_outputs, friction_power_by_group_w, friction_power_w
from rv_sim_node.params import load_reducer, preset_path
from rv_sim_node.params.reducer import BearingFriction, Friction, reducer_from_dict

from paramcheck import refusal



def _without_friction(name: str):
    return dataclasses.replace(load_reducer(name), friction=Friction())


def _steady(reducer, fidelity: str, rpm: float, load_nm: float, duration_s: float = 0.3, by_group: bool = False):
    model = build_model(reducer, fidelity)
    res = Simulator(model).run_steady(SteadyCase(input_rpm=rpm, load_nm=load_nm, duration_s=duration_s))
    sel = res.t_s > 0.5 * duration_s  # past the start's transient
    eff = efficiency_figures(res.t_s[sel], res.theta_in_rad[sel], res.theta_out_rad[sel], res.torque_in_nm[sel],
                             res.torque_out_nm[sel])
    heat = (friction_power_by_group_w if by_group else friction_power_w)(model, res.q[sel], res.v[sel])
    return model, res, eff, heat


def _bearing_moment_nm(b, force_n: float, v: np.ndarray) -> float:
    """The law the kernel evaluates (kernel._bearing_friction), written out here: the moment on ring A,
    -(drag + M0(w) + mu d/2 |F|) tanh(w / w_s), w = q'[ring A] - q'[ring B], M0 Palmgren's lubricant moment."""
    w = (v[b.ring_a] if b.ring_a != NO_DOF else 0.0) - (v[b.ring_b] if b.ring_b != NO_DOF else 0.0)
    m0 = b.friction_m0_coeff * max(abs(w), b.friction_m0_min_speed_rad_s) ** (2.0 / 3.0)
    return -(b.friction_drag_nm + m0 + b.friction_arm_m * force_n) * math.tanh(w / b.friction_speed_rad_s)


def test_friction_moments_are_the_law_on_the_bearing_forces_and_vanish_at_rest():
    """The kernel's generalized forces with friction differ from those without by exactly each bearing's moment
    (drag + mu d/2 |F|) tanh(w / w_s) on its two rings' DOFs, and by nothing at rest (statics and modes unchanged)."""
    red = load_reducer("rv40e_class")
    red = dataclasses.replace(red, friction=dataclasses.replace(
        red.friction, crank_bearings=dataclasses.replace(red.friction.crank_bearings, drag_nm=0.02,
                                                         viscous_factor_f0=6.0, pitch_diameter_m=0.034),
        lubricant_viscosity_m2_s=1e-4))
    for fidelity in ("torsional", "bending_torsional"):
        with_f = build_model(red, fidelity)
        without = build_model(dataclasses.replace(red, friction=Friction()), fidelity)
        q0, v0, _ = Simulator(with_f).steady_initial_state(SteadyCase(1215.0, 412.0, 1e-3))
        rng = np.random.default_rng(3)
        q = q0 + 1e-7 * rng.standard_normal(with_f.n)  # bearings loaded in every direction
        f_at_rest, _ = forces(with_f, q, np.zeros(with_f.n))
        assert np.array_equal(f_at_rest, forces(without, q, np.zeros(with_f.n))[0])
        v = v0 + 0.5 * rng.standard_normal(with_f.n)  # relative speeds around w_s: tanh's curved part too
        expected = forces(without, q, v)[0]
        el = element_outputs(with_f, q[None], v[None])
        rubbing = [b for b in with_f.bearings if b.friction_arm_m > 0.0]
        assert len(rubbing) == {"torsional": 4, "bending_torsional": 7}[fidelity]  # 2 cranks x 2 discs (+3)
        for b in rubbing:
            m = _bearing_moment_nm(b, float(el.force[0, el.index(b.name)]), v)
            expected[b.ring_a] += m
            if b.ring_b != NO_DOF:
                expected[b.ring_b] -= m
        got = forces(with_f, q, v)[0]
        assert np.allclose(got, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))
        assert not np.allclose(got, forces(without, q, v)[0])


def test_friction_heat_is_the_rigs_power_balance_and_sets_the_efficiency():
    """rv40e_class at 1215 rpm and rated load: the input power minus the output power (the efficiency estimator, from
    the flange torques and the encoder angles) is the heat its bearings' friction makes (friction_power_w, from the
    recorded states), and the efficiency is that of its assumed bearings; without friction it is 1 to 1e-4. Both
    fidelities (bending-torsional adds the crank support and main bearings)."""
    groups = {"torsional": ["crank_bearings"],
              "bending_torsional": ["crank_bearings", "support_bearings", "main_bearings"]}
    for fidelity, bounds in (("torsional", (0.95, 0.975)), ("bending_torsional", (0.93, 0.96))):
        model, res, eff, by_group = _steady(load_reducer("rv40e_class"), fidelity, 1215.0, 412.0, by_group=True)
        assert list(by_group) == groups[fidelity]
        heat = sum(by_group.values())
        # the groups' sum is the total's two force evaluations (friction_power_w, the rig's FrictionHeat), to rounding
        total = friction_power_w(model, res.q[res.t_s > 0.15], res.v[res.t_s > 0.15])
        assert np.allclose(heat, total, rtol=1e-9, atol=1e-9 * np.max(np.abs(total)))
        assert np.array_equal(res.friction_power_w[res.t_s > 0.15], total)
        assert float(np.mean(by_group["crank_bearings"])) > 0.5 * float(np.mean(heat))  # the crank bearings lead
        loss = eff.input_power_w - eff.output_power_w
        assert loss == pytest.approx(float(np.mean(heat)), rel=0.01), fidelity
        assert bounds[0] < eff.efficiency < bounds[1], (fidelity, eff.efficiency)
        assert not eff.back_driven
        assert res.stats["unconverged_steps"] == 0
        assert res.stats["iterations"] / res.stats["steps"] < 1.5
    _, _, lossless, heat0 = _steady(_without_friction("rv40e_class"), "torsional", 1215.0, 412.0)
    assert abs(lossless.efficiency - 1.0) < 1e-4 and not np.any(heat0)


def test_friction_is_the_same_both_ways_and_back_driving_is_reported():
    """Turning the input the other way with the same braking load makes the load drive the reducer: the estimator
    says so, and the back-driving efficiency (input power over output power) is the forward one (friction is
    proportional to the bearing loads, the same both ways)."""
    red = load_reducer("rv40e_class")
    _, _, forward, _ = _steady(red, "torsional", 1215.0, 412.0)
    _, _, back, heat = _steady(red, "torsional", -1215.0, 412.0)
    assert back.back_driven and back.valid and "back-driven" in back.reason
    assert back.input_power_w < 0.0 and back.output_power_w < 0.0 and np.all(heat >= 0.0)
    assert back.efficiency == pytest.approx(forward.efficiency, abs=0.003)
    assert back.efficiency < 1.0


def test_drag_gives_the_no_load_running_torque():
    """seed002_rv with a load-independent drag of 0.02 N.m per crank bearing and no load: the input torque is the
    drag's power over the input speed, 2 cranks x 2 discs x 0.02 N.m x |w_crank - w_disc| / w_in."""
    red = load_reducer("seed002_rv")
    drag = 0.02
    red = dataclasses.replace(red, friction=Friction(crank_bearings=BearingFriction(drag_nm=drag)))
    model, res, eff, heat = _steady(red, "torsional", 1215.0, 0.0, duration_s=0.2)
    w = model.rigid_velocity
    rel = abs(w[model.dof("crank1.theta")] - w[model.dof("disc1.theta")])  # per rad/s of input
    expected = 4 * drag * rel * math.tanh(rel * 1215.0 * math.pi / 30.0)  # N.m at the input
    sel = res.t_s > 0.1
    assert float(np.mean(res.torque_in_nm[sel])) == pytest.approx(expected, rel=0.01)
    assert float(np.mean(heat)) == pytest.approx(expected * 1215.0 * math.pi / 30.0, rel=0.01)


def _palmgren_nmm(f0: float, nu_mm2_s: float, n_rpm: float, dm_mm: float) -> float:
    """Palmgren's M0 in N.mm as the bearing makers' catalogues write it, in their units."""
    if nu_mm2_s * n_rpm >= 2000.0:
        return 1e-7 * f0 * (nu_mm2_s * n_rpm) ** (2.0 / 3.0) * dm_mm ** 3
    return 160e-7 * f0 * dm_mm ** 3


def test_lubricant_moment_is_palmgrens_formula_in_si():
    group = BearingFriction(viscous_factor_f0=5.0, pitch_diameter_m=0.034)
    coeff, w_min = group.viscous_moment_law(1e-4)  # 100 mm2/s
    assert w_min == pytest.approx(20.0 * math.pi / 30.0)  # nu n = 2000 at 20 rpm
    for n_rpm in (20.0, 600.0, 3000.0):
        w = n_rpm * math.pi / 30.0
        assert coeff * max(w, w_min) ** (2.0 / 3.0) == pytest.approx(1e-3 * _palmgren_nmm(5.0, 100.0, n_rpm, 34.0),
                                                                       rel=1e-12)
    # below nu n = 2000 the constant, to the catalogues' rounding (2000^(2/3) = 158.7 against their 160)
    assert coeff * w_min ** (2.0 / 3.0) == pytest.approx(1e-3 * _palmgren_nmm(5.0, 100.0, 5.0, 34.0), rel=0.01)
    assert BearingFriction().viscous_moment_law(1e-4) == (0.0, 0.0)
    assert BearingFriction(viscous_factor_f0=5.0, pitch_diameter_m=0.034).active


def _lubricated(red, f0: float = 6.0, dm_m: float = 0.034, nu_m2_s: float = 1e-4):
    """red with Palmgren's lubricant moment on its crank bearings (f0, dm and nu are assumptions of the test)."""
    fr = red.friction
    return dataclasses.replace(red, friction=dataclasses.replace(
        fr, crank_bearings=dataclasses.replace(fr.crank_bearings, viscous_factor_f0=f0, pitch_diameter_m=dm_m),
        lubricant_viscosity_m2_s=nu_m2_s))


def test_lubricant_moment_is_the_kernels_and_sets_a_no_load_torque_rising_with_speed():
    """seed002_rv with only the lubricant's moment on its crank bearings: the kernel's generalized forces carry
    Palmgren's M0(w) tanh(w / w_s) on each bearing's rings, below and above nu n = 2000 and nothing at rest; at no
    load the input torque is the heat over the input speed, and it rises with the speed as n^(2/3) (the shape of
    a catalogue's no-load running torque), the heat as n^(5/3)."""
    red = _lubricated(_without_friction("seed002_rv"))
    model = build_model(red, "torsional")
    without = build_model(_without_friction("seed002_rv"), "torsional")
    q0, v0, _ = Simulator(model).steady_initial_state(SteadyCase(1215.0, 0.0, 1e-3))
    rubbing = [b for b in model.bearings if b.friction_m0_coeff > 0.0]
    assert len(rubbing) == 4 and not any(b.friction_arm_m for b in model.bearings)
    assert np.array_equal(forces(model, q0, np.zeros(model.n))[0], forces(without, q0, np.zeros(model.n))[0])
    for scale in (0.005, 0.3, 1.0):  # crank bearings at 0.3, 19 and 64 rad/s: the constant and the power law
        v = scale * v0
        expected = forces(without, q0, v)[0]
        for b in rubbing:
            w = v[b.ring_a] - (v[b.ring_b] if b.ring_b != NO_DOF else 0.0)
            n_rpm = abs(w) * 30.0 / math.pi
            m = -1e-3 * _palmgren_nmm(6.0, 100.0, n_rpm, 34.0) * math.tanh(w / b.friction_speed_rad_s)
            expected[b.ring_a] += m
            if b.ring_b != NO_DOF:
                expected[b.ring_b] -= m
        got = forces(model, q0, v)[0]
        rel = 0.01 if scale < 0.01 else 1e-9  # below nu n = 2000: the catalogues' 160 against 2000^(2/3)
        assert np.allclose(got, expected, rtol=rel, atol=rel * np.max(np.abs(got - forces(without, q0, v)[0])))
    torque, heat = [], []
    for rpm in (810.0, 1620.0):
        _, res, eff, h = _steady(red, "torsional", rpm, 0.0, duration_s=0.2)
        sel = res.t_s > 0.1
        torque.append(float(np.mean(res.torque_in_nm[sel])))
        heat.append(float(np.mean(h)))
        assert torque[-1] * rpm * math.pi / 30.0 == pytest.approx(heat[-1], rel=0.01)
    assert torque[1] / torque[0] == pytest.approx(2.0 ** (2.0 / 3.0), rel=0.01)
    assert heat[1] / heat[0] == pytest.approx(2.0 ** (5.0 / 3.0), rel=0.01)


def test_a_no_load_run_of_a_reducer_file_reports_the_no_load_running_torque(tmp_path, capsys):
    """The chain a user runs: a reducer file with the lubricant's moment, `rv-rig simulate` at no load, `rv-rig
    analyze` of its file: the analysis reports no efficiency and the input torque as the no-load running torque,
    the one the kernel's heat gives (heat over the input speed)."""
    from rv_rig.cli import main

    data = _preset_data("seed002_rv")
    data["friction"] = {"crank_bearings": {"viscous_factor_f0": 6, "pitch_diameter_mm": 34},
                        "lubricant_viscosity_mm2_s": 100}
    path = tmp_path / "lubricated.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "run.npz"
    assert main(["simulate", str(path), "--program", "no_load_torque", "--quiet", "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    torque = {}
    for rpm, (t0, t1) in ((500.0, (0.3, 0.7)), (1000.0, (1.0, 1.4)), (2000.0, (1.8, 2.2))):
        assert main(["analyze", str(out), "--t-start", str(t0), "--t-end", str(t1), "--json"]) == 0
        eff = json.loads(capsys.readouterr().out)["efficiency"]
        assert not eff["valid"] and eff["efficiency"] is None and "no-load running torque" in eff["reason"]
        assert eff["input_speed_rpm"] == pytest.approx(rpm, rel=1e-3)
        torque[rpm] = eff["no_load_running_torque_nm"]
    model = build_model(reducer_from_dict(data, str(path)))
    for rpm, t_nm in torque.items():  # the heat of the crank bearings' moment over the input speed
        q0, v0, _ = Simulator(model).steady_initial_state(SteadyCase(rpm, 0.0, 1e-3))
        heat = float(friction_power_w(model, q0[None], v0[None])[0])
        assert t_nm == pytest.approx(heat / (rpm * math.pi / 30.0), rel=0.02), (rpm, t_nm)
    assert torque[2000.0] / torque[1000.0] == pytest.approx(2.0 ** (2.0 / 3.0), rel=0.02)
    # compare puts it in its metrics table (here one hold against another of the same run)
    assert main(["compare", str(out), str(out), "--window-a", "1.0", "1.4", "--window-b", "1.8", "2.2", "--out",
                 str(tmp_path / "cmp"), "--json"]) == 0
    row = next(r for r in json.loads(capsys.readouterr().out)["metrics"] if r["metric"] == "no-load running torque")
    assert row["A"] == pytest.approx(torque[1000.0]) and row["B"] == pytest.approx(torque[2000.0])
    assert row["unit"] == "N.m"


def test_lubricant_moment_stays_viscous_under_dahls_law():
    """With Dahl's law the rolling friction holds its moment at rest (stiction), but the lubricant's moment is a
    viscous drag: at a Dahl state with the rings at rest it adds nothing, and turning it adds M0(w) tanh(w / w_s),
    whatever the state."""
    from rv_sim_node.dynamics.kernel import forces_at

    dahl = _with_presliding("rv40e_class", 1e-3)
    both = _lubricated(dahl)
    m_dahl, m_both = build_model(dahl, "torsional"), build_model(both, "torsional")
    q0, v0, _ = Simulator(m_both).steady_initial_state(SteadyCase(1215.0, 412.0, 1e-3))
    z = np.linspace(-0.9, 0.9, m_both.tables.brg_i.shape[0])[None]  # a state per bearing, as after presliding
    q, zero = q0[None], np.zeros((1, m_both.n))

    def f(model, v):
        out = np.zeros((1, model.n))
        forces_at(q, np.ascontiguousarray(v), z, out, *model.tables.as_tuple())
        return out[0]

    assert np.array_equal(f(m_both, zero), f(m_dahl, zero))
    assert np.any(f(m_dahl, zero) != f(build_model(_without_friction("rv40e_class"), "torsional"), zero))  # z holds
    expected = f(m_dahl, v0[None])
    for b in m_both.bearings:
        if b.friction_m0_coeff > 0.0:
            w = v0[b.ring_a] - (v0[b.ring_b] if b.ring_b != NO_DOF else 0.0)
            m0 = b.friction_m0_coeff * max(abs(w), b.friction_m0_min_speed_rad_s) ** (2.0 / 3.0)
            expected[b.ring_a] -= m0 * math.tanh(w / b.friction_speed_rad_s)
            if b.ring_b != NO_DOF:
                expected[b.ring_b] += m0 * math.tanh(w / b.friction_speed_rad_s)
    got = f(m_both, v0[None])
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(got)))


def test_lubricant_moment_makes_the_efficiency_fall_at_light_load():
    """rv40e_class with the lubricant's moment on its crank bearings: the efficiency falls at 10 % of rated load
    (a load-independent loss over a tenth of the power), where without it it is the same as at rated load; the
    rig's power balance is the heat."""
    red = _lubricated(load_reducer("rv40e_class"))
    effs = {}
    for pct in (10.0, 100.0):
        _, _, eff, heat = _steady(red, "torsional", 1215.0, pct / 100.0 * 412.0, duration_s=0.25)
        assert eff.input_power_w - eff.output_power_w == pytest.approx(float(np.mean(heat)), rel=0.01)
        effs[pct] = eff.efficiency
    assert effs[10.0] < effs[100.0] - 0.05, effs
    _, _, plain10, _ = _steady(load_reducer("rv40e_class"), "torsional", 1215.0, 41.2, duration_s=0.25)
    _, _, plain100, _ = _steady(load_reducer("rv40e_class"), "torsional", 1215.0, 412.0, duration_s=0.25)
    assert plain10.efficiency == pytest.approx(plain100.efficiency, abs=0.003)
    assert effs[100.0] < plain100.efficiency


@pytest.mark.parametrize("presliding_angle_rad", [0.0, 1e-3])
def test_friction_through_a_start_from_rest_and_a_reversal_converges(presliding_angle_rad):
    """rv40e_class in bending-torsional fidelity through its hysteresis program (the input clamped, the output
    loaded both ways: the rings' relative speeds pass through zero, where the friction's tangent is steepest, and
    Dahl's state goes through presliding): every step converges."""
    from rv_sim_node.rig import Rig, load_program

    red = _with_presliding("rv40e_class", presliding_angle_rad)
    rig = Rig(red, load_program("hysteresis"), fidelity="bending_torsional")
    rig.advance(0.3)
    assert rig.stepper.stats["unconverged_steps"] == 0
    assert rig.stepper.stats["worst_iterations"] <= 6
    if presliding_angle_rad:
        z = rig.stepper.tables.brg_f[:, 7]
        assert np.all(np.abs(z) <= 1.0) and np.any((np.abs(z) > 0.0) & (np.abs(z) < 0.99))  # in presliding


def _preset_data(name: str) -> dict:
    return yaml.safe_load(preset_path(name).read_text(encoding="utf-8"))


@pytest.mark.parametrize("friction, field, says", [
    ({"crank_bearings": {"coefficient": 0.0025}}, "friction.crank_bearings.bore_diameter_m", "required with"),
    ({"crank_bearings": {"coefficient": -0.001, "bore_diameter_mm": 26}}, "friction.crank_bearings.coefficient",
     "out of range"),
    ({"main_bearings": {"coefficient": 0.2, "bore_diameter_mm": 150}}, "friction.main_bearings.coefficient",
     "out of range"),
    ({"regularization_speed_rad_s": 0.0}, "friction.regularization_speed_rad_s", "out of range"),
    ({"crank_bearing": {"coefficient": 0.002}}, "friction.crank_bearing", "unknown field"),
    ({"support_bearings": {"drag_nm": "much"}}, "friction.support_bearings.drag_nm", "must be a number"),
    ({"crank_bearings": {"viscous_factor_f0": 5}, "lubricant_viscosity_mm2_s": 100},
     "friction.crank_bearings.pitch_diameter_m", "required with"),
    ({"crank_bearings": {"viscous_factor_f0": 5, "pitch_diameter_mm": 34}}, "friction.lubricant_viscosity_m2_s",
     "required with friction.crank_bearings.viscous_factor_f0"),
    ({"lubricant_viscosity_mm2_s": 0.1}, "friction.lubricant_viscosity_mm2_s", "out of range"),
    ({"main_bearings": {"viscous_factor_f0": -1, "pitch_diameter_mm": 150}},
     "friction.main_bearings.viscous_factor_f0", "out of range"),
    # the lubricant's viscosity at the case temperature (test_lubricant_temperature.py)
    ({"lubricant_viscosity_40c_mm2_s": 100, "lubricant_viscosity_100c_mm2_s": 11.1, "case_temperature_c": -40},
     "friction.case_temperature_k = 233.15", "the oil's viscosity there would be 5.45e+05 mm2/s, above 100000"),
    ({"lubricant_viscosity_40c_mm2_s": 100, "case_temperature_c": 20}, "friction.lubricant_viscosity_100c_m2_s",
     "required with the other temperature's viscosity"),
    ({"lubricant_viscosity_100c_mm2_s": 11, "case_temperature_c": 20}, "friction.lubricant_viscosity_40c_m2_s",
     "required with the other temperature's viscosity"),
    ({"lubricant_viscosity_40c_mm2_s": 10, "lubricant_viscosity_100c_mm2_s": 11.1, "case_temperature_c": 20},
     "friction.lubricant_viscosity_100c_m2_s = 1.11e-05", "must be below the 40 C viscosity"),
    ({"lubricant_viscosity_40c_mm2_s": 100, "lubricant_viscosity_100c_mm2_s": 11.1, "case_temperature_c": 20,
      "lubricant_viscosity_mm2_s": 50}, "friction.lubricant_viscosity_m2_s", "not both"),
    ({"lubricant_viscosity_40c_mm2_s": 100, "lubricant_viscosity_100c_mm2_s": 11.1}, "friction.case_temperature_k",
     "required with friction.lubricant_viscosity_40c_m2_s and _100c_m2_s"),
    ({"case_temperature_c": 20}, "friction.case_temperature_k", "has no effect without"),
    ({"lubricant_viscosity_40c_mm2_s": 100, "lubricant_viscosity_100c_mm2_s": 11.1, "case_temperature_c": -50},
     "friction.case_temperature_c = -50", "allowed [-40.0, 150.0] in the key's unit ([233.15, 423.15] in SI units)"),
    ({"crank_bearings": {"viscous_factor_f0": 5, "pitch_diameter_mm": 34}, "lubricant_viscosity_40c_mm2_s": 100},
     "friction.lubricant_viscosity_m2_s", "or friction.lubricant_viscosity_40c_m2_s and _100c_m2_s with "
                                          "case_temperature_k"),
    ({"lubricant_viscosity_40c_mm2_s": 1, "lubricant_viscosity_100c_mm2_s": 0.5, "case_temperature_c": 20},
     "friction.lubricant_viscosity_40c_mm2_s = 1", "out of range"),
])
def test_bad_friction_parameters_name_the_field(friction, field, says):
    data = _preset_data("seed002_rv")
    data["friction"] = friction
    text = refusal(data)
    assert field in text and says in text, text


def test_lubricant_viscosity_reads_in_mm2_s():
    data = _preset_data("seed002_rv")
    data["friction"] = {"crank_bearings": {"viscous_factor_f0": 5, "pitch_diameter_mm": 34},
                        "lubricant_viscosity_mm2_s": 100}
    fr = reducer_from_dict(data, "test.yaml").friction
    assert fr.lubricant_viscosity_m2_s == pytest.approx(1e-4) and fr.crank_bearings.pitch_diameter_m == 0.034
    assert fr.active


def test_the_seeds_have_no_friction_and_rv40e_class_lists_its_assumptions():
    for name in ("seed000_prvt", "seed002_rv", "rv320e"):
        assert not load_reducer(name).friction.active
    red = load_reducer("rv40e_class")
    assert red.friction.crank_bearings.arm_m == pytest.approx(0.0025 * 0.026 / 2.0)
    assert any("friction" in a for a in red.assumed)


def _flank_loss_fraction(red) -> float:
    """The first stage's flank friction heat over the power through the meshes, from the geometry alone: each pair
    in contact (a mesh period apart along the path of contact, the flank's force shared equally) slides at
    |s| (w_sun + w_planet), against the mesh's power F r_bs w_sun; averaged over a mesh period."""
    from rv_sim_node.dynamics.elements import involute_contact_ratio, involute_path_of_contact_m

    fs = red.first_stage
    alpha = fs.pressure_angle_rad
    eps = involute_contact_ratio(fs.z_sun, fs.z_planet, fs.module_m, alpha, fs.addendum_coefficient)
    s_a, _ = involute_path_of_contact_m(fs.z_sun, fs.z_planet, fs.module_m, alpha, fs.addendum_coefficient)
    pb = math.pi * fs.module_m * math.cos(alpha)
    rbs = fs.module_m * fs.z_sun / 2.0 * math.cos(alpha)
    total = 0.0
    grid = (np.arange(20000) + 0.5) / 20000
    for u in grid:
        pos = [s_a + (u + k) * pb for k in range(3) if u + k <= eps]
        total += sum(abs(x) for x in pos) / len(pos)
    return red.friction.mesh_coefficient * (1.0 + fs.z_sun / fs.z_planet) * total / len(grid) / rbs


def test_flank_friction_heat_is_the_power_balance_and_the_geometry_s_sliding():
    """seed002_rv with mu = 0.05 on the sun-planet flanks: the rig's power balance equals the flanks' heat (from
    the kernel's generalized forces, outputs.friction_power_by_group_w), and that heat over the input power is the
    loss the path of contact's sliding gives from the geometry alone, about 1 %; the same back-driven. The runs are
    slower (the friction's change with the mesh force is not in the iteration's rank update): stated in the docs."""
    red = load_reducer("seed002_rv")
    red = dataclasses.replace(red, friction=Friction(mesh_coefficient=0.05))
    expected = _flank_loss_fraction(red)
    assert 0.005 < expected < 0.02
    for rpm in (1215.0, -1215.0):
        model, res, eff, by_group = _steady(red, "torsional", rpm, 412.0, by_group=True)
        assert list(by_group) == ["first_stage_meshes"]
        heat = float(np.mean(by_group["first_stage_meshes"]))
        assert abs(eff.input_power_w - eff.output_power_w) == pytest.approx(heat, rel=0.01)
        assert 1.0 - eff.efficiency == pytest.approx(expected, rel=0.03), (rpm, eff.efficiency, expected)
        assert eff.back_driven == (rpm < 0) and res.stats["unconverged_steps"] == 0


def test_flank_friction_does_nothing_at_rest_and_nothing_without_a_coefficient():
    red = load_reducer("seed002_rv")
    with_f = build_model(dataclasses.replace(red, friction=Friction(mesh_coefficient=0.08)))
    without = build_model(red)
    q0, v0, _ = Simulator(with_f).steady_initial_state(SteadyCase(1215.0, 412.0, 1e-3))
    assert np.array_equal(forces(with_f, q0, np.zeros(with_f.n))[0], forces(without, q0, np.zeros(with_f.n))[0])
    f_run = forces(with_f, q0, v0)[0] - forces(without, q0, v0)[0]
    sun, carrier = with_f.dof("sun.theta"), with_f.dof("carrier.theta")
    assert f_run[sun] != 0.0 and abs(np.sum(f_run)) < 1e-12 * np.max(np.abs(f_run))  # internal to the mesh
    assert float(f_run @ v0) < 0.0 and f_run[carrier] != 0.0  # it dissipates


def _with_presliding(name: str, phi0_rad: float):
    red = load_reducer(name)
    return dataclasses.replace(red, friction=dataclasses.replace(red.friction, presliding_angle_rad=phi0_rad))


def test_dahl_state_is_the_backward_euler_step_of_dahls_law_and_sets_the_moment():
    """rv40e_class with Dahl's law (presliding angle 1 mrad), every step recorded: each recorded state z_k follows
    from the one before by z_k = (z_(k-1) + d) / (1 + |d|), d the rings' relative turning over the step over phi_0,
    with |z| <= 1; and the kernel's generalized forces at the recorded states differ from those without friction by
    (mu d/2 |F|) z on the rings' DOFs."""
    phi0 = 1e-3
    red = _with_presliding("rv40e_class", phi0)
    model = build_model(red, "torsional")
    res = Simulator(model).run_steady(SteadyCase(input_rpm=121.5, load_nm=412.0, duration_s=0.02,
                                                 output_rate_hz=20000.0))
    assert res.plan.h_s == pytest.approx(5e-5) and res.dahl_z is not None
    z = res.dahl_z
    assert z.shape == (len(res.t_s), len(model.bearings)) and np.all(np.abs(z) <= 1.0)
    rubbing = [n for n, b in enumerate(model.bearings) if b.friction_arm_m > 0.0]
    assert len(rubbing) == 4
    for n in rubbing:
        b = model.bearings[n]
        rel = res.q[:, b.ring_a] - (res.q[:, b.ring_b] if b.ring_b != NO_DOF else 0.0)
        d = np.diff(rel) / phi0
        expected = (z[:-1, n] + d) / (1.0 + np.abs(d))
        np.testing.assert_allclose(z[1:, n], expected, rtol=1e-12, atol=1e-15)
        assert abs(z[-1, n]) > 0.99  # turning: Coulomb's moment
    without = build_model(dataclasses.replace(red, friction=Friction()), "torsional")
    el = res.elements
    k = len(res.t_s) - 1
    expected_f = forces(without, res.q[k], res.v[k])[0]
    for n in rubbing:
        b = model.bearings[n]
        m = b.friction_arm_m * float(el.force[k, el.index(b.name)]) * z[k, n]
        expected_f[b.ring_a] -= m
        if b.ring_b != NO_DOF:
            expected_f[b.ring_b] += m
    assert np.allclose(res.f[k], expected_f, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected_f)))
    # the static and modal solutions carry no friction: the model's own tables have no Dahl history
    assert np.array_equal(forces(model, res.q[k], res.v[k])[0], forces(without, res.q[k], res.v[k])[0])
    # the rig's heat balance (FrictionHeat: the tables' Dahl states now, at the states of the stretch ending there)
    # is the record's heat at the last state, and the groups' sum
    tables = dataclasses.replace(model.tables, brg_f=model.tables.brg_f.copy())
    tables.brg_f[:, 7] = z[k]
    rig_heat = FrictionHeat(model)(tables, res.q[k], res.v[k])
    assert np.array_equal(rig_heat, res.friction_power_w[k:])
    assert rig_heat[0] == pytest.approx(sum(p[k] for p in res.friction_power_by_group_w.values()), rel=1e-9)
    assert rig_heat[0] > 0.0


def test_dahl_friction_is_coulombs_at_low_speed_where_the_tanh_law_fades():
    """At a hundredth of 1215 rpm the cranks turn in their bearings at ~0.5 rad/s, below the tanh law's w_s = 1
    rad/s: its moment falls short of Coulomb's and the efficiency rises toward 1. Dahl's law is rate-independent:
    its efficiency there is that at full speed. The heat is the power balance under both laws."""
    effs = {}
    for phi0 in (0.0, 1e-3):
        for rpm in (1215.0, 12.15):
            red = _with_presliding("rv40e_class", phi0)
            model, res, eff, _ = _steady(red, "torsional", rpm, 412.0, duration_s=0.3 if rpm > 100 else 1.0)
            sel = res.t_s > 0.5 * res.t_s[-1]
            heat = float(np.mean(res.friction_power_w[sel]))
            assert eff.input_power_w - eff.output_power_w == pytest.approx(heat, rel=0.02)
            effs[phi0, rpm] = eff.efficiency
    assert effs[1e-3, 12.15] == pytest.approx(effs[1e-3, 1215.0], abs=0.005)
    assert effs[0.0, 12.15] > effs[1e-3, 12.15] + 0.01
    assert effs[1e-3, 1215.0] == pytest.approx(effs[0.0, 1215.0], abs=1e-3)


def test_dahl_friction_costs_no_iterations_when_the_matrix_holds_its_state():
    """The iteration matrix carries each Dahl bearing with its state held (the moment's change with the bearing
    force, no presliding stiffness): rv40e_class at 1215 rpm takes no more Newton iterations per step under Dahl's
    law than under the tanh law (1.29 against 1.30; without the friction in the matrix 1.46, with Dahl's law itself
    1.97: docs/model.md)."""
    its = {}
    for phi0 in (0.0, 1e-3):
        model = build_model(_with_presliding("rv40e_class", phi0), "torsional")
        res = Simulator(model).run_steady(SteadyCase(input_rpm=1215.0, load_nm=412.0, duration_s=0.1))
        its[phi0] = res.stats["iterations"] / res.stats["steps"]
        assert res.stats["unconverged_steps"] == 0
    assert its[1e-3] <= its[0.0] * 1.03, its


def test_dahl_parameters_are_checked_and_the_solve_ivp_reference_refuses_them():
    from rv_sim_node.dynamics.reference import solve_steady_reference

    for bad in (-1e-3, 0.1, "stiff"):
        data = _preset_data("rv40e_class")
        data["friction"]["presliding_angle_rad"] = bad
        assert "friction.presliding_angle_rad" in (text := refusal(data)), text
    model = build_model(_with_presliding("rv40e_class", 1e-3), "torsional")
    with pytest.raises(ValueError, match="presliding_angle_rad"):
        solve_steady_reference(model, SteadyCase(1215.0, 412.0, 1e-3), np.array([0.0, 1e-3]))


def test_dahl_states_are_written_with_the_run(tmp_path):
    """A run with Dahl bearings writes their states, to .npz (dahl_z, dahl_bearings) and to Parquet (dahl_z[name],
    one column per Dahl bearing), equal to RunResult.dahl_z there; a run without writes none."""
    import pyarrow.parquet as pq

    model = build_model(_with_presliding("rv40e_class", 1e-3), "torsional")
    res = Simulator(model).run_steady(SteadyCase(input_rpm=1215.0, load_nm=412.0, duration_s=0.005))
    res.to_npz(str(tmp_path / "run.npz"))
    res.to_parquet(str(tmp_path / "run.parquet"))
    names = [b.name for b in model.bearings if b.friction_presliding_rad > 0.0]
    assert names == ["crank1_disc1", "crank1_disc2", "crank2_disc1", "crank2_disc2"]
    table = pq.read_table(tmp_path / "run.parquet")
    with np.load(tmp_path / "run.npz") as z:
        assert list(z["dahl_bearings"]) == names
        for j, name in enumerate(names):
            expected = res.dahl_z[:, model.bearings.index(next(b for b in model.bearings if b.name == name))]
            assert np.array_equal(z["dahl_z"][:, j], expected)
            assert np.array_equal(table.column(f"dahl_z[{name}]").to_numpy(), expected)
    plain = Simulator(build_model(load_reducer("rv40e_class"), "torsional")).run_steady(
        SteadyCase(input_rpm=1215.0, load_nm=412.0, duration_s=0.005))
    assert plain.dahl_z is None
    plain.to_npz(str(tmp_path / "plain.npz"))
    with np.load(tmp_path / "plain.npz") as z:
        assert "dahl_z" not in z.files


def _with_pin_friction(name: str, mu: float, **fields):
    red = load_reducer(name)
    return dataclasses.replace(red, friction=dataclasses.replace(red.friction, pin_coefficient=mu, **fields))


def _pin_arm_ratio(stage, psi_rel_rad: float, side: float) -> float:
    """sum(|l| lam) / sum(l^2) over the pins a disc's twist of sign `side` loads, from the pin geometry alone: l the
    lever of pin i's normal about the disc centre, lam the contact's distance from the pitch point. With linear pins
    and no clearance each loaded pin's force is k l eps, so the pins' friction heat over the disc's pin torque is
    mu |w_disc - w_housing| times this ratio (the disc turns about the pitch point: each contact slides at w lam)."""
    e, zd, zr = stage.eccentricity_m, stage.z_cycloid, stage.z_pin
    rpitch = e * zr / (zr - zd)
    ux, uy = math.cos(psi_rel_rad), math.sin(psi_rel_rad)
    b = 2.0 * math.pi * np.arange(zr) / zr
    wx = stage.pin_circle_radius_m * np.cos(b) - rpitch * ux
    wy = stage.pin_circle_radius_m * np.sin(b) - rpitch * uy
    wl = np.hypot(wx, wy)
    lever = (rpitch - e) * (ux * wy - uy * wx) / wl
    lam = wl - stage.pin_radius_m
    loaded = side * lever > 0.0
    return float(np.sum(np.abs(lever[loaded]) * lam[loaded]) / np.sum(lever[loaded] ** 2))


def test_the_pins_friction_steps_through_the_same_compiled_loop():
    """The pins' friction puts its tangent into the iteration matrix and inverts it in numpy; that inverse keeps the
    layout of iteration_matrix's own (Fortran order), so that kernel.newmark_chunk sees the same argument types with
    and without it: a C-ordered one made numba compile the stepping loop a second time (150 s of a cold suite on
    this host, 2026-12-24)."""
    from rv_sim_node.dynamics.integrator import Stepper

    layouts = []
    for red in (load_reducer("seed002_rv"), _with_pin_friction("seed002_rv", 0.05)):
        model = build_model(red, "torsional")
        q0, v0, _ = Simulator(model).steady_initial_state(SteadyCase(1215.0, 412.0, 1e-3))
        st = Stepper(model, 5e-5, q0, v0, [model.drive] + model.held)
        layouts.append((st.s_inv.flags.f_contiguous, st.s_inv.flags.c_contiguous, st.s_inv.dtype))
    assert layouts[0] == layouts[1] == (True, False, np.dtype(float)), layouts


def test_pin_friction_heat_is_the_power_balance_and_the_pin_geometry_s_sliding():
    """seed002_rv (linear pins, no clearance) with mu = 0.05 at the cycloid pins, 1215 rpm and rated load, both ways:
    the rig's power balance is the pins' heat (outputs.friction_power_by_group_w, from the kernel's generalized
    forces), and at each recorded state that heat is mu |w_disc - w_housing| |T_pins| sum(l lam) / sum(l^2) of each
    disc, the ratio from the pin geometry alone (_pin_arm_ratio), within 2 %. The loss is about 1.4 mu: the ratio
    is ~1.4, the contacts far from the pitch point sliding fastest."""
    red = _with_pin_friction("seed002_rv", 0.05)
    stage = red.second_stage
    for rpm in (1215.0, -1215.0):
        model, res, eff, by_group = _steady(red, "torsional", rpm, 412.0, by_group=True)
        assert list(by_group) == ["cycloid_pins"] and res.stats["unconverged_steps"] == 0
        # the friction's tangent in the iteration matrix (kernel._add_friction_tangent): 2.87 without it
        assert res.stats["iterations"] / res.stats["steps"] < 1.4
        heat = by_group["cycloid_pins"]
        assert np.all(heat > 0.0)
        assert abs(eff.input_power_w - eff.output_power_w) == pytest.approx(float(np.mean(heat)), rel=0.01)
        assert 0.05 < 1.0 - eff.efficiency < 0.09, eff.efficiency
        sel = res.t_s > 0.15
        q, v = res.q[sel], res.v[sel]
        el = element_outputs(model, q, v)
        expected = np.zeros(q.shape[0])
        for n, ring in enumerate(model.rings):
            tq = el.force[:, el.index(ring.name)]
            th_h = q[:, ring.housing_rot] if ring.housing_rot != NO_DOF else 0.0
            w_h = v[:, ring.housing_rot] if ring.housing_rot != NO_DOF else 0.0
            psi_rel = q[:, model.tables.ring_i[n, 7]] + ring.phase_rad - th_h
            ratio = np.array([_pin_arm_ratio(stage, p, s) for p, s in zip(psi_rel, np.sign(tq))])
            expected += 0.05 * np.abs(v[:, ring.disc_rot] - w_h) * np.abs(tq) * ratio
        assert np.mean(heat) == pytest.approx(np.mean(expected), rel=0.02), (rpm, np.mean(heat), np.mean(expected))
        assert np.max(np.abs(heat - expected)) < 0.05 * np.mean(expected)


@pytest.mark.parametrize("fidelity", ["torsional", "bending_torsional"])
def test_pin_friction_dissipates_in_any_motion_and_does_nothing_at_rest(fidelity):
    """At loaded states moved at random speeds, the generalized forces the pins' friction adds do negative work
    (the sliding speed in its tanh is the one its forces' directions follow from); at rest they are zero, so statics
    and modes are those without it. Without a coefficient the pins take their fast paths again (reduced form or
    geometry table)."""
    red = _with_pin_friction("rv40e_class", 0.05)
    with_f = build_model(red, fidelity)
    without = build_model(_with_pin_friction("rv40e_class", 0.0), fidelity)
    assert np.all(with_f.tables.ring_f[:, 19] == 0.0) and np.all(with_f.tables.ring_f[:, 22] == 0.0)
    if fidelity == "bending_torsional":  # equal pins: the geometry table (rv40e_class's pin clearance rules out the
        assert np.all(without.tables.ring_f[:, 22] == 1.0)  # reduced form in torsion)
    without.tables.ring_f[:, 22] = 0.0  # the same pin loop, for exact equality at rest (the table is within 5e-15)
    q0, v0, _ = Simulator(with_f).steady_initial_state(SteadyCase(1215.0, 412.0, 1e-3))
    assert np.array_equal(forces(with_f, q0, np.zeros(with_f.n))[0], forces(without, q0, np.zeros(with_f.n))[0])
    rng = np.random.default_rng(11)
    for _ in range(20):
        v = v0 + 0.2 * rng.standard_normal(with_f.n) * np.maximum(np.abs(v0), 1e-3)
        extra = friction_power_by_group_w(with_f, q0[None], v[None])
        assert extra["cycloid_pins"][0] > 0.0
        assert extra["crank_bearings"][0] > 0.0


def test_pin_friction_parameters_are_checked():
    data = _preset_data("seed000_prvt")
    data["friction"] = {"pin_coefficient": 0.05}
    text = refusal(data)
    assert "friction.pin_coefficient" in text and "cycloid second stage only" in text, text
    for bad, field in (({"pin_coefficient": 0.5}, "friction.pin_coefficient"),
                       ({"pin_regularization_speed_m_s": 0.0}, "friction.pin_regularization_speed_m_s")):
        data = _preset_data("seed002_rv")
        data["friction"] = bad
        text = refusal(data)
        assert field in text and "out of range" in text, text
