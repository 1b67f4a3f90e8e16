"""Physics invariants of the assembled model and the integrator."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from rv_msgs_py.definitions import twist_rad
from rv_sim_node.dynamics import Simulator, SteadyCase, build_model
from rv_sim_node.dynamics.assembly import ELEMENT_CLASS_TABLES, Model, pack
from rv_sim_node.dynamics.elements import Spring, mesh_stiffness_series
from rv_sim_node.dynamics.integrator import (TOL_Q_SMOOTH, TOL_Q_WITH_CLEARANCES, SimulationDiverged, Stepper,
                                             plan_step)
from rv_sim_node.dynamics.linearize import forces, static_equilibrium, tangent
from rv_sim_node.params import ParameterError, list_presets, load_reducer

FIDELITIES = ["torsional", "bending_torsional"]


@pytest.mark.parametrize("name", list_presets())
@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_rigid_rotation_strains_no_element(name, fidelity):
    red = load_reducer(name)
    red = dataclasses.replace(red, errors=dataclasses.replace(red.errors))  # nominal geometry, no errors
    model = build_model(red, fidelity)
    for theta in (0.0, 0.3, 2.0, 17.0):
        q = model.rigid_configuration(theta)
        v = model.rigid_velocity_at(q, 50.0)
        f, energy = forces(model, q, v)
        assert np.max(np.abs(f)) < 1e-6, (theta, dict(zip(model.dof_names, f)))
        assert abs(energy) < 1e-12


def test_mesh_stiffness_series_mean_and_extremes():
    k0, h = mesh_stiffness_series(1e8, 2e8, 1.6, 200)
    assert k0 == pytest.approx(2e8 * 0.6 + 1e8 * 0.4)  # double-pair share eps - 1
    phi = np.linspace(-math.pi, math.pi, 2001)
    k = k0 + sum(h[n] * np.cos((n + 1) * phi) for n in range(len(h)))
    assert np.mean(k[:-1]) == pytest.approx(k0, rel=1e-9)
    assert k[1000] == pytest.approx(2e8, rel=0.02) and k[0] == pytest.approx(1e8, rel=0.02)


def _chain_model(seed002, inertias, stiffnesses):
    """Hand-solvable assembly: ground -k1- J1 -k2- J2 (-k3- J3)."""
    names = [f"b{i}.theta" for i in range(len(inertias))]
    springs = [Spring("ground", 0, 0, 1.0, 0.0, stiffnesses[0])]
    springs += [Spring(f"k{i}", i - 1, i, 1.0, -1.0, stiffnesses[i]) for i in range(1, len(inertias))]
    m = Model(seed002, build_model(seed002).fidelity, 1.0, names, np.array(inertias, float), np.zeros(len(names)),
              springs, [], [], [], [], np.zeros(len(names)))
    m.tables = pack(m)
    return m


def test_eigenfrequencies_two_dof_closed_form(seed002):
    j, k = 2e-3, 5e4
    m = _chain_model(seed002, [j, j], [k, k])
    kk, _ = tangent(m, np.zeros(2))
    w2 = scipy.linalg.eigh(kk, np.diag(m.mass), eigvals_only=True)
    assert w2 == pytest.approx([(3 - math.sqrt(5)) / 2 * k / j, (3 + math.sqrt(5)) / 2 * k / j], rel=1e-7)


def test_eigenfrequencies_three_dof_closed_form(seed002):
    # equal J and k, fixed-free chain: w_n = 2 sqrt(k/J) sin((2n-1) pi / (2(2N+1)))
    j, k = 1e-3, 2e5
    m = _chain_model(seed002, [j, j, j], [k, k, k])
    kk, _ = tangent(m, np.zeros(3))
    w = np.sqrt(scipy.linalg.eigh(kk, np.diag(m.mass), eigvals_only=True))
    expected = [2 * math.sqrt(k / j) * math.sin((2 * n - 1) * math.pi / 14) for n in (1, 2, 3)]
    assert w == pytest.approx(expected, rel=1e-7)


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_static_twist_equals_load_over_assembled_stiffness(seed002, fidelity):
    model = build_model(seed002, fidelity)
    held = [model.drive] + model.held
    free = [i for i in range(model.n) if i not in held]
    load = seed002.rated.torque_nm
    ext = np.zeros(model.n)
    ext[model.load] = -load
    q = static_equilibrium(model, ext, held, q_start=model.q_nominal)
    kk, _ = tangent(model, q)
    dq = np.linalg.solve(kk[np.ix_(free, free)], ext[free])
    q_lin = model.q_nominal.copy()
    q_lin[free] += dq
    tw = twist_rad(q[model.sun], q[model.carrier], model.ratio)
    tw_lin = twist_rad(q_lin[model.sun], q_lin[model.carrier], model.ratio)
    # zero clearances: every contact force is homogeneous of degree one in the deformation, so the secant equals the
    # tangent stiffness up to the geometric nonlinearity (lever arms move with the deformation, ~deformation/lever)
    assert tw == pytest.approx(tw_lin, rel=1e-4)
    assert tw > 0


def _undamped(red):
    fs = dataclasses.replace(red.first_stage, mesh_damping_ratio=0.0, mesh_stiffness_harmonics=0)
    s2 = dataclasses.replace(red.second_stage, contact_damping_ratio=0.0)
    cr = dataclasses.replace(red.cranks, crank_bearing_damping_ratio=0.0, support_bearing_damping_ratio=0.0,
                             torsion_damping_ratio=0.0)
    rig = dataclasses.replace(red.rig, coupling_damping_ratio=0.0)
    ca = dataclasses.replace(red.carrier, main_bearing_damping_ratio=0.0)
    ho = dataclasses.replace(red.housing, mount_damping_ratio=0.0)
    return dataclasses.replace(red, first_stage=fs, second_stage=s2, cranks=cr, rig=rig, carrier=ca, housing=ho)


def test_energy_conserved_without_damping(seed002):
    """Zero damping, constant mesh stiffness, a constant (conservative) load: 1e5 steps keep the energy."""
    model = build_model(_undamped(seed002))
    held = [model.drive] + model.held
    ext = np.zeros(model.n)
    ext[model.load] = -seed002.rated.torque_nm
    q0 = static_equilibrium(model, ext, held, q_start=model.q_nominal)
    q0[model.load] -= 2e-5  # pluck the output: 10 % more twist, pins stay engaged
    v0 = np.zeros(model.n)
    h = 2e-5
    st = Stepper(model, h, q0, v0, held, tol_q=1e-15, max_iter=60)
    st.set_initial_acceleration(ext)

    def energy(q, v):
        return 0.5 * np.sum(model.mass * v * v) + forces(model, q, v)[1] - ext @ q

    e0 = energy(st.q, st.v)
    still = (lambda t: (np.tile(q0[st.held], (len(t), 1)), np.zeros((len(t), len(st.held))),
                        np.zeros((len(t), len(st.held)))))
    ext_fn = lambda t: np.tile(ext, (len(t), 1))  # noqa: E731
    es = []
    for _ in range(10):
        st.advance(10000, still, ext_fn, record_every=10000)
        es.append(energy(st.q, st.v))
    strain = forces(model, q0, v0)[1]
    assert st.step_count == 100000
    assert np.max(np.abs(np.array(es) - e0)) / strain < 1e-6


def test_deterministic_bit_identical(seed002):
    model = build_model(seed002)
    a = Simulator(model).run_steady(SteadyCase(1215, 412, 0.01))
    b = Simulator(model).run_steady(SteadyCase(1215, 412, 0.01))
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v)


def test_kernel_passes_no_literal_flags_and_inlines_the_element_forces_once():
    """Compile-time rules of kernel.py, read from its source: a constant True/False (or int) passed to a compiled
    function that is not inlined makes numba compile a Literal[bool] (Literal[int]) version of it (the iteration
    matrix's call to forces_at_trig with a literal True took 202 s of a 447 s cold compile), so constants go through
    _plain; and the element forces are inlined at one call site, the stepping loop's (each
    inlined copy costs compile time: ~40 s when numba inlined them in its IR). The helpers are inlined (numba's
    forceinline: LLVM's), the functions the set-up calls are not."""
    import ast
    import inspect

    from rv_sim_node.dynamics import kernel
    compiled = {name: obj for name, obj in vars(kernel).items() if hasattr(obj, "targetoptions")}
    called = {name for name, obj in compiled.items() if not obj.targetoptions.get("forceinline")}
    assert {"forces_at_trig", "internal_forces", "_iteration_matrix_into", "_element_forces_called"} <= called
    assert {"_element_forces_inline", "point_state", "_mesh_k", "_woodbury_solve"} <= set(compiled) - called
    assert all(obj.targetoptions.get("inline", "never") == "never" for obj in compiled.values())
    tree = ast.parse(inspect.getsource(kernel))
    literal_calls, inlined_at = [], []
    for fn in (n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)):
        for call in (n for n in ast.walk(fn) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)):
            args = list(call.args) + [k.value for k in call.keywords]
            if call.func.id in called and any(isinstance(a, ast.Constant) and isinstance(a.value, int) for a in args):
                literal_calls.append(f"{fn.name} -> {call.func.id} (line {call.lineno})")
            if call.func.id == "_element_forces_inline":
                inlined_at.append(fn.name)
    assert literal_calls == []
    assert inlined_at == ["_newmark_steps"]


def test_every_run_steps_through_one_compiled_version_of_the_stepping_loop():
    """Both fidelities, the pins' friction (its own iteration-matrix inverse), a rig's program: every path that steps
    calls newmark_chunk with the same argument types, so numba compiles (and caches) one version of it. Another
    would be a second compile of the largest function on a cold cache (the loop is ~40 s of its ~65 s)."""
    import dataclasses

    from rv_sim_node.dynamics import kernel
    from rv_sim_node.params.reducer import Friction
    from rv_sim_node.rig import Rig, load_program

    red = load_reducer("seed002_rv")
    with_pin_friction = dataclasses.replace(red, friction=Friction(pin_coefficient=0.05))
    for r, fid in ((red, "torsional"), (red, "bending_torsional"), (with_pin_friction, "torsional")):
        run = Simulator(build_model(r, fid)).run_steady(SteadyCase(1215.0, 412.0, 1e-3))
        assert np.all(np.isfinite(run.q))
    Rig(load_reducer("rv40e_class"), load_program("hysteresis")).advance(2e-3)
    assert len(kernel.newmark_chunk.signatures) == 1, kernel.newmark_chunk.signatures


@pytest.mark.parametrize("name", ["seed002_rv", "seed000_prvt"])
@pytest.mark.parametrize("fidelity", ["torsional", "bending_torsional"])
def test_internal_forces_are_the_sum_of_the_element_classes(name, fidelity):
    """Each element class alone (the others' tables emptied), at a loaded running state: their generalized forces and
    potential energies add up to the assembly's. Emptied tables still index their rank rows among all of the model's
    (a ring's rho row, a mesh's reverse-flank row), so the forces' work arrays are sized by what the tables index
    (kernel.rank_rows_written), in `forces` and in the recorded states' `forces_at` alike."""
    from rv_sim_node.dynamics.kernel import force_work, forces_at, rank_rows_written

    red = load_reducer(name)
    model = build_model(red, fidelity)
    run = Simulator(model).run_steady(SteadyCase(1215.0, red.rated.torque_nm, 0.005))
    q, v = run.q[-1].copy(), run.v[-1].copy()
    f_all, e_all = forces(model, q, v)
    assert rank_rows_written(model.tables.mesh_i, model.tables.ring_i) == model.tables.n_rank
    f_sum, e_sum = np.zeros(model.n), 0.0
    for keep in ELEMENT_CLASS_TABLES:
        tabs = model.tables.only((keep,))
        nm = len(tabs.mesh_i)  # the kernel's rows: the meshes', their reverse flanks', the rings' eps and rho rows
        rows = [*range(nm), *tabs.mesh_i[:, 5], *(nm + k for k in range(len(tabs.ring_i))), *tabs.ring_i[:, 6]]
        assert max(rows, default=-1) + 1 == max(rank_rows_written(tabs.mesh_i, tabs.ring_i), 0), keep
        assert max(rows, default=-1) < force_work(model.n, tabs)[1].shape[0], keep  # written unchecked
        f, e = forces(model, q, v, tables=tabs)
        assert np.any(f != 0.0), keep
        f_rows = np.zeros((2, model.n))
        forces_at(np.stack([q, q]), np.stack([v, v]), np.zeros((0, tabs.brg_i.shape[0])), f_rows, *tabs.as_tuple())
        np.testing.assert_array_equal(f_rows, np.stack([f, f]))
        f_sum += f
        e_sum += e
    np.testing.assert_allclose(f_sum, f_all, rtol=0, atol=1e-9 * np.max(np.abs(f_all)))
    assert e_sum == pytest.approx(e_all, rel=1e-12)


def test_woodbury_solve_without_pivoting_and_its_pivoted_fallback():
    """The Newton correction's Woodbury system in the kernel's layout (a mesh row; a disc's eps and rho rows coupled
    by a 2 x 2 block): the unpivoted elimination and the pivoted fallback both give x0 - W z = (S + U D U^T)^-1 r,
    and the unpivoted one reports a pivot under PIVOT_MIN (or NaN) instead of dividing by it."""
    from rv_sim_node.dynamics.kernel import (PIVOT_MIN, _solve_augmented, _solve_augmented_unpivoted, _woodbury_solve,
                                             _woodbury_solve_pivoted)

    rng = np.random.default_rng(7)
    nf, nr, nph = 6, 3, 2
    a = rng.standard_normal((nf, nf))
    s_mat = a @ a.T + nf * np.eye(nf)  # M + h/2 C + h^2/4 K without the rank rows: symmetric positive definite
    u = rng.standard_normal((nf, nr))
    h = 2e-5
    c1, c2 = 0.25 * h * h, 0.5 * h
    kcur = np.zeros((nr, 5))
    kcur[0, :2] = 4e9, 2e3  # the mesh row
    kcur[1, :4] = 3e9, 1e3, 1e9, 4e2  # the disc's eps row and its coupling to rho
    kcur[2, :4] = 2e9, 5e2, 1e9, 4e2
    partner = np.array([-1, 2, 1])
    d = np.diag(c1 * kcur[:, 0] + c2 * kcur[:, 1])
    d[1, 2] = d[2, 1] = c1 * kcur[1, 2] + c2 * kcur[1, 3]
    r = rng.standard_normal(nf)
    s_inv = np.linalg.inv(s_mat)
    x0 = s_inv @ r
    w = s_inv @ u
    p_t = np.ascontiguousarray((u.T @ w).T)
    q_t = np.zeros((nr, nph))
    allv = np.concatenate([x0, u.T @ x0, np.zeros(nph)])
    expected = np.linalg.solve(s_mat + u @ d @ u.T, r)
    for solve in ("unpivoted", "pivoted"):
        gz = np.zeros((nr, nr + 1))
        if solve == "unpivoted":
            assert _woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nr, nph)
            assert np.all(1.0 / np.diag(gz) >= 1.0 - 1e-12)  # its pivots (kept inverted) are at least 1
        else:
            _woodbury_solve_pivoted(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nph)
        np.testing.assert_allclose(x0 - w @ gz[:, nr], expected, rtol=1e-10, atol=1e-14)
    g = np.array([[0.5 * PIVOT_MIN, 2.0, 1.0], [3.0, 1.0, 2.0]])  # its first pivot is too small: a row swap
    exact = np.linalg.solve(g[:, :2], g[:, 2])
    assert not _solve_augmented_unpivoted(g.copy(), 2)
    assert not _solve_augmented_unpivoted(np.array([[np.nan, 0.0, 1.0], [0.0, 1.0, 1.0]]), 2)
    _solve_augmented(g, 2)
    np.testing.assert_allclose(g[:, 2], exact, rtol=1e-14)


def test_non_finite_state_stops_the_run_with_a_clear_error(seed002):
    """A NaN load drives the state non-finite inside the kernel (IEEE arithmetic, no exception there): the chunk's
    end check raises SimulationDiverged naming the time span and the DOFs."""
    model = build_model(seed002)
    q0, v0, ext0 = Simulator(model).steady_initial_state(SteadyCase(1215.0, 412.0, 1e-3))
    held = [model.drive] + model.held
    st = Stepper(model, 5e-5, q0, v0, held)
    still = (lambda t: (np.tile(q0[st.held], (len(t), 1)), np.zeros((len(t), len(st.held))),
                        np.zeros((len(t), len(st.held)))))
    st.advance(20, still, lambda t: np.tile(ext0, (len(t), 1)))
    assert np.all(np.isfinite(st.q))
    bad = ext0.copy()
    bad[model.load] = np.nan
    with pytest.raises(SimulationDiverged, match=r"non-finite between t = 0\.001000 s and 0\.002000 s.*load"):
        st.advance(20, still, lambda t: np.tile(bad, (len(t), 1)))


def test_flank_onset_of_a_mesh_without_backlash_is_c1_linear_in_torsion_and_unloaded_at_zero():
    """A flank of a mesh without backlash takes up its load over +-D_MESH: no force below -D, k d above +D, C1 at both
    ends; the pair is linear in torsion (s(d) - s(-d) = d) and carries nothing at no deflection (s(0) = 0); its
    tangent is the slope of its force and its force the slope of its energy."""
    from rv_sim_node.dynamics.kernel import D_MESH, _flank_onset

    d_all = np.linspace(-2.0, 2.0, 81) * D_MESH
    for d in d_all:
        assert _flank_onset(d)[0] - _flank_onset(-d)[0] == pytest.approx(d, abs=1e-15 * D_MESH)
        assert _flank_onset(d)[2] + _flank_onset(-d)[2] + 0.1 * D_MESH ** 2 == pytest.approx(
            0.5 * d * d, abs=1e-15 * D_MESH ** 2)  # the pair's energy k d^2 / 2, as the kernel sums it
        eps = 1e-6 * D_MESH
        lo, hi = _flank_onset(d - eps), _flank_onset(d + eps)
        assert _flank_onset(d)[1] == pytest.approx((hi[0] - lo[0]) / (2 * eps), abs=1e-6)
        assert _flank_onset(d)[0] == pytest.approx((hi[2] - lo[2]) / (2 * eps), abs=1e-6 * D_MESH)
    assert _flank_onset(0.0)[0] == 0.0 and _flank_onset(0.0)[1] == 0.5
    assert _flank_onset(-D_MESH) == (0.0, 0.0, 0.0) and _flank_onset(3 * D_MESH)[:2] == (3 * D_MESH, 1.0)
    for end in (-D_MESH, D_MESH):  # C1: value and slope meet from both sides
        inner, outer = _flank_onset(end * (1 - 1e-9)), _flank_onset(end * (1 + 1e-9))
        assert inner[0] == pytest.approx(outer[0], abs=1e-8 * D_MESH)
        assert inner[1] == pytest.approx(outer[1], abs=1e-7)
    # the smoothing's dip below zero deflection (not a preload): its least force at d = (1 - sqrt 3) / 2 D, -0.087 D
    d_min = 0.5 * (1.0 - math.sqrt(3.0)) * D_MESH
    assert _flank_onset(d_min)[1] == pytest.approx(0.0, abs=1e-12)
    assert _flank_onset(d_min)[0] == pytest.approx(-0.0870 * D_MESH, rel=1e-3)
    assert min(_flank_onset(d)[0] for d in d_all) >= _flank_onset(d_min)[0]


SUN_QUIET_M = 1e-12  # the sun's translation at no and low load: 1e-17-1e-15 m measured; the whirl passed 1e-4 m


@pytest.mark.parametrize("input_rpm, load_nm", [(100.0, 0.0), (1215.0, 0.0), (100.0, 15.0), (1215.0, 3.0)])
def test_low_load_bending_torsional_run_stays_quiet(input_rpm, load_nm):
    """seed000_prvt in bending-torsional fidelity at no and low load: its first-stage meshes (no backlash) sit at or
    near zero deflection, any flank may carry. The sun, floating on its three meshes, stays where it is, and the
    steps converge in few corrections. Before the reverse flanks had their own rank rows and the zero-backlash meshes
    their damping on both flanks, the iteration's tangent was wrong whenever a reverse flank carried or the contact
    dashpot's cut-off switched, and the planets' ~17 kHz mode (above the step's band) whirled the sun to a non-finite
    state within 10-30 ms at the default step (every one of these cases)."""
    model = build_model(load_reducer("seed000_prvt"), "bending_torsional")
    run = Simulator(model).run_steady(SteadyCase(input_rpm, load_nm, 0.05))
    sun = [model.dof("sun.x"), model.dof("sun.y")]
    assert np.all(np.isfinite(run.q))
    assert np.max(np.abs(run.q[:, sun])) < SUN_QUIET_M
    assert run.stats["unconverged_steps"] == 0
    assert run.stats["iterations"] / run.stats["steps"] < 1.5


@pytest.mark.parametrize("kwargs, field", [
    ({"duration_s": 0.0}, "duration_s"), ({"duration_s": -1.0}, "duration_s"), ({"duration_s": math.nan}, "duration_s"),
    ({"output_rate_hz": 0.0}, "output_rate_hz"), ({"output_rate_hz": 2e6}, "output_rate_hz"),
    ({"input_rpm": math.inf}, "input_rpm"), ({"load_nm": math.nan}, "load_nm"),
])
def test_steady_case_refuses_bad_values_naming_the_field(kwargs, field):
    values = {"input_rpm": 1215.0, "load_nm": 412.0, "duration_s": 0.1} | kwargs
    with pytest.raises(ParameterError) as exc:
        SteadyCase(**values)
    assert len(exc.value.problems) == 1 and exc.value.problems[0].field == field
    assert SteadyCase(-1215.0, -412.0, 0.1).input_rpm == -1215.0  # either direction is a valid case


@pytest.mark.parametrize("kwargs", [{"resolve_hz": -5.0}, {"resolve_hz": math.nan}, {"points_per_period": 1.0},
                                    {"h_s": 0.0}, {"tol_q": -1e-9}, {"refresh_deg": 0.0}, {"spin_refresh_deg": -1.0}])
def test_simulator_and_step_plan_refuse_bad_settings(seed002, kwargs):
    model = build_model(seed002)
    (name, value), = kwargs.items()
    with pytest.raises(ParameterError, match=rf"(?s)simulator settings.*{name}"):
        Simulator(model, **kwargs)
    if name in ("resolve_hz", "points_per_period"):
        with pytest.raises(ParameterError, match=rf"(?s)step plan.*{name}"):
            plan_step(model, 1e-4, **kwargs)
    with pytest.raises(ParameterError, match="output_period_s"):
        plan_step(model, 0.0)


@pytest.mark.parametrize("preset", ["seed000_prvt", "seed002_rv", "rv320e", "rv40e_class"])
@pytest.mark.parametrize("fidelity", ["torsional", "bending_torsional"])
def test_stiffness_harmonics_are_the_kinematic_mesh_frequencies(preset, fidelity):
    """The highest stiffness harmonic the step plan resolves, from the assembled tables and the rigid-body speeds,
    is the series' harmonic count times the mesh frequency the tooth counts give (kinematics): the first stage's for
    the RVs, the PRVT internal mesh's where that is higher; either direction, proportional to the speed."""
    from rv_sim_node.dynamics.integrator import stiffness_harmonics_hz
    from rv_sim_node.kinematics import characteristic_frequencies

    red = load_reducer(preset)
    model = build_model(red, fidelity)
    nh = model.tables.mesh_f[:, 11]
    assert np.all(nh == 5)
    for rpm in (1215.0, -300.0, 3000.0):
        cf = characteristic_frequencies(red, abs(rpm))
        expected = 5 * cf.first_stage_mesh_hz
        if red.second_stage.type == "small_tooth_difference_involute":
            assert np.all(model.tables.ring_f[:, 16] == 5)
            expected = max(expected, 5 * cf.second_stage_mesh_hz)
        assert stiffness_harmonics_hz(model, rpm) == pytest.approx(expected, rel=1e-12)
    # no series: nothing varies; a static TE alone excites the mesh frequency itself
    model.tables.mesh_f[:, 11] = 0
    model.tables.ring_f[:, 16] = 0
    model.tables.mesh_f[:, 9] = 0.0
    assert stiffness_harmonics_hz(model, 1215.0) == 0.0
    model.tables.mesh_f[:, 9] = 1e-6
    assert stiffness_harmonics_hz(model, 1215.0) == pytest.approx(characteristic_frequencies(red, 1215.0)
                                                                  .first_stage_mesh_hz, rel=1e-12)


def test_default_step_resolves_the_stiffness_harmonics_of_the_run():
    """The default band is raised to the run's highest stiffness harmonic: seed000_prvt's internal mesh at 1215 rpm
    (5 x 780 Hz, beside its 3.82 kHz mode) gets h = 25 us instead of the torsional band's 50 us, and its TE then
    follows a 4 times finer step's within 10 % of its peak-to-peak (measured 6 %; at 50 us 23 %, with 1.85 Newton
    iterations per step for the poorly predicted harmonics). The RVs' harmonics at rated speed lie inside the band
    (their step stays); above 1519 rpm seed002_rv's do not. An explicit resolve_hz is kept as given."""
    red = load_reducer("seed000_prvt")
    model = build_model(red, "torsional")
    plan = plan_step(model, 1e-4, input_rpm=1215.0)
    assert plan.resolved_hz == pytest.approx(3900.0) and plan.h_s == pytest.approx(25e-6)
    assert plan_step(model, 1e-4).h_s == pytest.approx(50e-6)  # speed not known: the band alone
    assert plan_step(model, 1e-4, resolve_hz=2000.0, input_rpm=1215.0).h_s == pytest.approx(50e-6)
    rv = build_model(load_reducer("seed002_rv"), "torsional")
    assert plan_step(rv, 1e-4, input_rpm=1215.0).h_s == pytest.approx(50e-6)
    assert plan_step(rv, 1e-4, input_rpm=-3000.0).resolved_hz == pytest.approx(5 * 320.0 * 3000.0 / 1215.0)
    with pytest.raises(ParameterError, match="input_rpm"):
        plan_step(rv, 1e-4, input_rpm=math.nan)
    case = SteadyCase(1215.0, red.rated.torque_nm, 0.2)
    run = Simulator(model).run_steady(case)
    assert run.plan.h_s == pytest.approx(25e-6)
    assert run.stats["iterations"] / run.stats["steps"] < 1.2
    fine = Simulator(model, h_s=run.plan.h_s / 4).run_steady(case)
    late = run.t_s > 0.1
    te, te_fine = run.te_rad[late], fine.te_rad[late]
    assert np.max(np.abs(te - te_fine)) < 0.1 * np.ptp(te_fine)


def test_a_run_shorter_than_one_output_sample_is_refused(seed002):
    sim = Simulator(build_model(seed002))
    with pytest.raises(ParameterError, match="shorter than one output sample period"):
        sim.run_steady(SteadyCase(1215.0, 412.0, 5e-5, output_rate_hz=10000.0))
    assert len(sim.run_steady(SteadyCase(1215.0, 412.0, 1e-4, output_rate_hz=10000.0)).t_s) == 1


def test_constant_external_force_as_one_row(seed002):
    """A constant load may be passed as one row for the whole chunk (no per-step copy): the same states, bit for
    bit, as one row per step; any other shape is refused with the shape expected."""
    model = build_model(seed002)
    q0, v0, ext0 = Simulator(model).steady_initial_state(SteadyCase(1215.0, 412.0, 1e-3))
    held = [model.drive] + model.held
    runs = []
    for ext_fn in (lambda t: np.tile(ext0, (len(t), 1)), lambda t: ext0[None, :]):
        st = Stepper(model, 5e-5, q0, v0, held)
        still = (lambda t: (np.tile(q0[st.held], (len(t), 1)), np.zeros((len(t), len(st.held))),
                            np.zeros((len(t), len(st.held)))))
        runs.append(st.advance(40, still, ext_fn))
        assert not np.array_equal(st.q, q0)
    for a, b in zip(*runs):
        assert np.array_equal(a, b)
    with pytest.raises(ValueError, match=r"external forces: shape \(2, \d+\), expected \(40 or 1, \d+\)"):
        st.advance(40, still, lambda t: np.tile(ext0, (2, 1)))


def test_clearance_model_converges_in_bending_torsional_fidelity():
    """rv40e_class (pin clearance) in bending-torsional fidelity at rated load: the loaded pin set changes all along
    the run, and the 2 x 2 rank blocks follow it, so no step reaches the iteration limit (it was 292 of 5000 steps
    with the discs' contacts linearized closed in the iteration matrix, at 12.5 iterations per step)."""
    red = load_reducer("rv40e_class")
    res = Simulator(build_model(red, "bending_torsional")).run_steady(SteadyCase(1215, red.rated.torque_nm, 0.05))
    assert res.stats["unconverged_steps"] == 0
    assert res.stats["iterations"] / res.stats["steps"] < 2.0
    assert np.mean(res.torque_out_nm[len(res.t_s) // 2:]) == pytest.approx(red.rated.torque_nm, rel=2e-2)


def test_steady_run_torque_balance_and_stiffness(seed002):
    res = Simulator(build_model(seed002)).run_steady(SteadyCase(1215, 412, 0.05))
    assert res.stats["unconverged_steps"] == 0
    assert np.mean(res.torque_out_nm) == pytest.approx(412, rel=1e-3)
    assert np.mean(res.torque_in_nm) == pytest.approx(412 / 81, rel=2e-3)  # lossless model: T_in = T_out / i
    assert np.mean(res.housing_torque_nm) == pytest.approx(412 - 412 / 81, rel=2e-3)
    k = res.dynamic_stiffness_nm_per_rad
    assert np.allclose(k, res.torque_out_nm / res.twist_rad)


def test_newton_tolerance_follows_the_contacts(seed002):
    """A model whose contacts cannot open or close takes the looser tolerance; a clearance anywhere, the tight one;
    the looser one leaves the smooth model's TE where the tight one puts it."""
    model = build_model(seed002)
    assert model.tables.contacts_smooth
    assert not build_model(load_reducer("rv40e_class")).tables.contacts_smooth
    for changed in (dataclasses.replace(seed002, second_stage=dataclasses.replace(seed002.second_stage,
                                                                                 pin_clearance_m=1e-6)),
                    dataclasses.replace(seed002, cranks=dataclasses.replace(seed002.cranks,
                                                                           crank_bearing_clearance_m=1e-6))):
        assert not build_model(changed).tables.contacts_smooth
    case = SteadyCase(1215, 412, 0.02)
    loose = Simulator(model).run_steady(case)
    tight = Simulator(model, tol_q=TOL_Q_WITH_CLEARANCES).run_steady(case)
    assert loose.stats["tol_q"] == TOL_Q_SMOOTH and tight.stats["tol_q"] == TOL_Q_WITH_CLEARANCES
    assert loose.stats["iterations"] < tight.stats["iterations"]
    assert np.max(np.abs(loose.te_rad - tight.te_rad)) * 206264.806 < 1e-3


def test_kernel_matches_solve_ivp(seed002):
    from rv_sim_node.dynamics.reference import solve_steady_reference

    model = build_model(seed002)
    case = SteadyCase(1215, 412, 0.05)
    res = Simulator(model).run_steady(case)
    ref = solve_steady_reference(model, case, res.t_s, rtol=1e-9)
    te_diff_arcsec = np.max(np.abs(ref.te_rad(model) - res.te_rad)) * 206264.806
    tw_diff_arcsec = np.max(np.abs(ref.twist_rad(model) - res.twist_rad)) * 206264.806
    assert te_diff_arcsec < 0.05 and tw_diff_arcsec < 0.05


def test_modes_positive_sorted_and_energy_shares(seed002):
    from rv_sim_node.dynamics.modal import modal_analysis

    res = modal_analysis(build_model(seed002))
    f = res.frequencies_hz()
    assert res.rigid_modes == 1 and all(x > 0 for x in f) and f == sorted(f)
    for m in res.modes:
        assert sum(m.kinetic_share.values()) == pytest.approx(1.0)
        assert sum(m.strain_share.values()) == pytest.approx(1.0)


@pytest.mark.parametrize("preset", ["rv320e", "seed000_prvt"])
def test_holding_the_rig_rotors_interlaces_the_modes(preset):
    """Two constraints (drive and load held) raise each eigenvalue no further than the free system's next-but-one
    (Cauchy interlacing for the constrained generalized eigenproblem): free_k <= held_k <= free_(k+2), the free list
    counting its rigid-body mode at 0 Hz."""
    from rv_sim_node.dynamics.modal import modal_analysis

    model = build_model(load_reducer(preset))
    res = modal_analysis(model)
    free = [0.0] * res.rigid_modes + res.frequencies_hz()
    held = modal_analysis(model, held=[model.drive, model.load] + list(model.held))
    assert held.rigid_modes == 0 and len(held.frequencies_hz()) == len(free) - 2
    for k, g in enumerate(held.frequencies_hz()):
        assert free[k] * (1 - 1e-9) <= g <= free[k + 2] * (1 + 1e-9)


def test_element_outputs_follow_the_force_law_and_balance_the_sun(seed002):
    """Per-element outputs come from the kernel's force law: a spring's are its own law exactly, and the sun's
    generalized force is the input flange torque less the three meshes' forces on their base radius, at every
    recorded state. Over a steady run the nominal reducer's three planets share the input torque equally."""
    model = build_model(seed002)
    res = Simulator(model).run_steady(SteadyCase(1215.0, 412.0, 0.05))
    el = res.elements
    assert el.names[:len(model.springs)] == [sp.name for sp in model.springs]
    assert el.of_kind("mesh") == [m.name for m in model.meshes] and len(el.of_kind("ring")) == 2
    for sp in model.springs:
        i = el.index(sp.name)
        assert np.allclose(el.force[:, i], sp.force(res.q, res.v), rtol=1e-12, atol=1e-9)
        assert np.allclose(el.deformation[:, i], sp.a * res.q[:, sp.i] + sp.b * res.q[:, sp.j], rtol=1e-12,
                           atol=1e-15)
    mesh_f = np.column_stack([el.force[:, el.index(m.name)] for m in model.meshes])
    rbs = np.array([m.r_base_sun_m for m in model.meshes])
    t_in = el.force[:, el.index("input_coupling")]
    assert np.allclose(res.f[:, model.sun], t_in - mesh_f @ rbs, rtol=0.0, atol=1e-9 * np.max(np.abs(t_in)))
    assert np.all(el.extra[:, [el.index(m.name) for m in model.meshes]] == 1.0)  # drive flanks carry the load
    assert el.describe("input_coupling")[1].endswith("(N.m)")
    share = mesh_f[res.t_s > 0.02].mean(axis=0)
    assert np.ptp(share) < 1e-3 * share.mean()
    with pytest.raises(KeyError, match="no element"):
        el.index("flux_capacitor")


def test_rv40e_class_static_figures_in_catalogue_class():
    from rv_sim_node.statics import static_figures

    fig = static_figures(load_reducer("rv40e_class"))
    assert 100.0 <= fig.torsional_rigidity_nm_per_arcmin <= 130.0
    assert 0.3 <= fig.lost_motion_arcmin <= 0.6


def test_rv40e_class_holds_the_values_its_calibration_script_prints():
    """The preset says its crank-bearing stiffness and pin clearance come from studies/calibrate_rv40e_class.py: the
    script, run as the preset's notes say, prints them as the file holds them (the clearance was once 1.77321e-6
    against the script's 1.76321e-6: lost motion 0.451 instead of the 0.450 aimed at), and its targets are met."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, str(root / "studies" / "calibrate_rv40e_class.py")], capture_output=True,
                         text=True, timeout=600, check=True).stdout
    printed = dict(re.findall(r"^(crank_bearing_stiffness_n_m|pin_clearance_m): (\S+)$", out, re.M))
    red = load_reducer("rv40e_class")
    assert set(printed) == {"crank_bearing_stiffness_n_m", "pin_clearance_m"}, out
    # the file's values are the printed ones (5 decimals of the mantissa)
    assert f"{red.cranks.crank_bearing_stiffness_n_m:.5e}" == printed["crank_bearing_stiffness_n_m"]
    assert f"{red.second_stage.pin_clearance_m:.5e}" == printed["pin_clearance_m"]
    assert "torsional rigidity 115.00 Nm/arcmin, lost motion 0.450 arcmin" in out


@pytest.mark.parametrize("preset", list_presets())
def test_bending_torsional_is_never_stiffer_and_differs_by_the_crank_support_bearings(preset):
    """Freeing DOFs cannot stiffen an assembly (Rayleigh): the bending-torsional twist at rated load, input locked, is
    at least the torsional one. For an RV reducer the difference is the cranks' support bearings in the carrier,
    rigid in the torsional model (the cranks turn about fixed centres there): made rigid (1e11 N/m) in
    bending-torsional fidelity, its twist is the torsional one within 1 %."""
    from rv_sim_node.statics import static_twist_rad

    red = load_reducer(preset)
    load = np.array([red.rated.torque_nm])
    tors = static_twist_rad(red, load, "torsional")[0]
    bend = static_twist_rad(red, load, "bending_torsional")[0]
    assert bend > tors > 0.0
    if red.second_stage.type == "cycloid":
        rigid = dataclasses.replace(red, cranks=dataclasses.replace(red.cranks, support_bearing_stiffness_n_m=1e11))
        assert static_twist_rad(rigid, load, "bending_torsional")[0] == pytest.approx(tors, rel=0.01)


def test_table_pin_form_equals_full_pin_loop(seed002):
    """The reduced pin form (torsional, no clearance) gives the forces of the explicit loop over every pin."""
    import copy

    model = build_model(seed002)
    assert np.all(model.tables.ring_f[:, 19] == 1.0)
    full = copy.copy(model)
    full.tables = copy.deepcopy(model.tables)
    full.tables.ring_f[:, 19] = 0.0
    q0, _, _ = Simulator(model).steady_initial_state(SteadyCase(1215, 412, 0.1))
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = model.rigid_configuration(rng.uniform(0, 60)) + (q0 - model.q_nominal) * rng.uniform(-1.5, 1.5)
        v = model.rigid_velocity * 120.0 + rng.normal(0.0, 1e-3, model.n)
        f_tab, e_tab = forces(model, q, v)
        f_loop, e_loop = forces(full, q, v)
        assert np.max(np.abs(f_tab - f_loop)) <= 1e-8 * np.max(np.abs(f_loop))
        assert e_tab == pytest.approx(e_loop, rel=1e-9)


def test_pin_geometry_table_interpolates_the_pin_normals():
    """The table's cubic Hermite interpolation gives each slot's normal (from the pitch point to the pin, in the disc
    centre's frame) at any orbit angle within a pitch to roundoff."""
    from rv_sim_node.dynamics.assembly import PIN_TABLE_POINTS, pin_geometry_table

    ecc, z_disc, z_ring, r_pins = 1.3e-3, 39, 40, 64e-3  # seed002_rv
    tab = pin_geometry_table(ecc, z_disc, z_ring, r_pins)
    assert tab.shape == (PIN_TABLE_POINTS + 1, 4 * z_ring)
    pitch = 2.0 * np.pi / z_ring
    rpitch = ecc * z_ring / (z_ring - z_disc)
    x = np.random.default_rng(3).uniform(0.0, 1.0, 500)  # fraction of a pitch
    xi = x * PIN_TABLE_POINTS
    j = np.minimum(xi.astype(int), PIN_TABLE_POINTS - 1)
    w = (xi - j)[:, None]
    h = ((1 + 2 * w) * (1 - w) ** 2, w * (1 - w) ** 2, w * w * (3 - 2 * w), -w * w * (1 - w))
    z = z_ring
    un = h[0] * tab[j, :z] + h[1] * tab[j, 2 * z:3 * z] + h[2] * tab[j + 1, :z] + h[3] * tab[j + 1, 2 * z:3 * z]
    cr = (h[0] * tab[j, z:2 * z] + h[1] * tab[j, 3 * z:] + h[2] * tab[j + 1, z:2 * z]
          + h[3] * tab[j + 1, 3 * z:])
    alpha = (np.arange(z_ring)[None, :] - x[:, None]) * pitch
    wx, wy = r_pins * np.cos(alpha) - rpitch, r_pins * np.sin(alpha)
    assert np.max(np.abs(un - wx / np.hypot(wx, wy))) < 5e-15
    assert np.max(np.abs(cr - wy / np.hypot(wx, wy))) < 5e-15


def _forces_and_rank_stiffness(model, tables, q, v):
    from rv_sim_node.dynamics.kernel import force_work, internal_forces

    out = np.zeros(model.n)
    work = force_work(model.n, tables)
    energy = internal_forces(q, v, False, out, *work, *tables.as_tuple())
    return out, energy, work[1].copy()


@pytest.mark.parametrize("preset, exponent", [("seed002_rv", None), ("seed002_rv", 1.5), ("rv40e_class", None),
                                              ("rv320e", None)])
def test_pin_geometry_table_equals_full_pin_loop(preset, exponent):
    """A translating disc's pins by their geometry table give the forces, the energy and the rank rows' stiffness
    and damping of the loop that takes every pin's normal from its square root: linear pins by their normals'
    moments (seed002_rv, rv320e), Hertz pins (exponent 1.5) and pins with clearance (rv40e_class) by the loop over
    the tabulated normals."""
    import copy

    red = load_reducer(preset)
    if exponent is not None:
        red = dataclasses.replace(red, second_stage=dataclasses.replace(red.second_stage, contact_exponent=exponent))
    model = build_model(red, "bending_torsional")
    assert np.all(model.tables.ring_f[:, 22] == 1.0) and np.all(model.tables.ring_f[:, 19] == 0.0)
    full = copy.deepcopy(model.tables)
    full.ring_f[:, 22] = 0.0
    q0, _, _ = Simulator(model).steady_initial_state(SteadyCase(1215, red.rated.torque_nm, 0.1))
    rng = np.random.default_rng(11)
    loaded = 0
    for _ in range(20):
        q = model.rigid_configuration(rng.uniform(0, 60)) + (q0 - model.q_nominal) * rng.uniform(-1.5, 1.5)
        v = model.rigid_velocity * 120.0 + rng.normal(0.0, 1e-3, model.n)
        f_tab, e_tab, k_tab = _forces_and_rank_stiffness(model, model.tables, q, v)
        f_loop, e_loop, k_loop = _forces_and_rank_stiffness(model, full, q, v)
        assert np.max(np.abs(f_tab - f_loop)) <= 1e-13 * np.max(np.abs(f_loop))
        assert e_tab == pytest.approx(e_loop, rel=1e-13)
        np.testing.assert_allclose(k_tab, k_loop, rtol=1e-12, atol=1e-12 * np.max(np.abs(k_loop)))
        loaded += int(np.any(k_loop[len(model.meshes):, 0] > 0.0))
    assert loaded >= 10  # the pins carried load in most of the samples


# bound: on |S0 + rank terms - differenced S| / max |S| (torsional exact; bending-torsional measured 1.4-2.5e-4, the
# pins' normals turning); damping_margin: how much worse leaving the rows' damping out is (measured 2e5 torsional,
# 190-1270 bending-torsional). load: in rated torques; at -1 the meshes run on their reverse flanks
@pytest.mark.parametrize("preset, fidelity, load, bound, damping_margin", [
    ("seed002_rv", "torsional", 1.0, 1e-6, 1e3), ("seed002_rv", "torsional", -1.0, 1e-6, 1e3),
    ("seed002_rv", "bending_torsional", 1.0, 5e-4, 100), ("seed002_rv", "bending_torsional", -1.0, 5e-4, 100),
    ("rv40e_class", "bending_torsional", 1.0, 5e-4, 100),
    ("seed000_prvt", "bending_torsional", 1.0, 5e-4, 100), ("seed000_prvt", "bending_torsional", -1.0, 5e-4, 100)])
def test_rank_updates_reproduce_the_full_tangent_stiffness_and_damping(preset, fidelity, load, bound, damping_margin):
    """S0 (no meshes, no rings) plus the rank terms U (h^2/4 K + h/2 C) U^T of every mesh and ring (a disc's 2 x 2
    block on grad(eps) and grad(rho) where its centre translates; a mesh's reverse flank on its own row where the
    gears translate, its line of action being another) equals the iteration matrix differenced over all elements:
    the Woodbury update is exact for the damping too, and in bending-torsional fidelity for the pins' radial
    stiffness, up to the turning of their normals (geometric stiffness). Under a reversed load too: with one row per
    mesh along its drive flank, the tangent was wrong there in bending-torsional fidelity."""
    from rv_sim_node.dynamics.kernel import force_work, internal_forces, iteration_matrix, rank_vectors
    from rv_sim_node.dynamics.linearize import fd_steps

    red = load_reducer(preset)
    model = build_model(red, fidelity)
    q0, v0, _ = Simulator(model).steady_initial_state(SteadyCase(1215.0, load * red.rated.torque_nm, 1e-3))
    h = 5e-5
    free = np.array([i for i in range(model.n) if i not in set([model.drive] + model.held)], dtype=np.int64)
    t = model.tables
    no_rank = dataclasses.replace(t, mesh_i=t.mesh_i[:0], mesh_f=t.mesh_f[:0], ring_i=t.ring_i[:0],
                                  ring_f=t.ring_f[:0])
    fd = fd_steps(model)
    s0 = iteration_matrix(q0, v0, h, free, model.mass, fd, *no_rank.as_tuple())[0]
    full = iteration_matrix(q0, v0, h, free, model.mass, fd, *t.as_tuple())[0]
    nr = t.n_rank
    trig, kc, pin_w = force_work(model.n, t)
    ut = np.zeros((nr, model.n))
    rank_vectors(q0, np.zeros(model.n), trig, ut, *t.as_tuple())
    internal_forces(q0, v0, True, np.zeros(model.n), trig, kc, pin_w, *t.as_tuple())
    nm = len(t.mesh_i)
    rev = t.mesh_i[:, 5]
    n_rho = int(np.count_nonzero(t.ring_i[:, 6] >= 0))
    assert n_rho == (len(t.ring_i) if fidelity == "bending_torsional" else 0)
    assert np.all(rev >= 0) if fidelity == "bending_torsional" else np.all(rev == -1)
    assert nr == nm + len(t.ring_i) + n_rho + int(np.count_nonzero(rev >= 0))
    # each mesh's loaded flank's stiffness is on a row: its drive flank's (row n) or, under the reversed load where the
    # gears translate, its reverse flank's; every ring row is damped
    drive_rows = np.arange(nm)
    if fidelity == "torsional":
        loaded, idle = drive_rows, drive_rows[:0]
    else:
        loaded, idle = (drive_rows, rev) if load > 0 else (rev, drive_rows)
    assert np.all(kc[loaded, :2] > 0) and np.all(kc[idle, 0] == 0.0)
    if fidelity == "bending_torsional":  # no backlash: c/2 on each flank's row, in contact or not
        assert np.all(kc[idle, 1] == 0.5 * t.mesh_f[:, 7]) and np.all(kc[loaded, 1] == 0.5 * t.mesh_f[:, 7])
    else:
        assert np.all(kc[drive_rows, 1] == t.mesh_f[:, 7])
    assert np.all(kc[nm:nm + len(t.ring_i) + n_rho, 1] > 0)

    d_full = np.diag(h * h / 4 * kc[:, 0] + h / 2 * kc[:, 1])
    for n, rr in enumerate(t.ring_i[:, 6]):
        if rr >= 0:
            row = len(t.mesh_i) + n
            d_full[row, rr] = d_full[rr, row] = h * h / 4 * kc[row, 2] + h / 2 * kc[row, 3]
    u = ut[:, free]
    with_damping = s0 + u.T @ d_full @ u
    stiffness_only = s0 + u.T @ np.diag(h * h / 4 * kc[:, 0]) @ u
    scale = np.abs(full).max()
    assert np.max(np.abs(with_damping - full)) < bound * scale
    assert np.max(np.abs(stiffness_only - full)) > damping_margin * np.max(np.abs(with_damping - full))


@pytest.mark.parametrize("preset", ["seed002_rv", "rv320e", "seed000_prvt"])
def test_phase_terms_complete_the_tangent_along_the_mesh_cycle(preset):
    """With the meshes' stiffness series on (not the mean), each rank row's force also changes along its element's
    phase (mesh phase, PRVT internal-mesh phase, orbit angle over the pin pitch): U (K) U^T plus those terms
    U (dF/dphi) Vphi^T reproduce the differenced stiffness of the meshes and rings at a running state; without them
    it is off by the stiffness variation along the cycle."""
    from rv_sim_node.dynamics.kernel import force_work, internal_forces, phase_vectors, rank_vectors
    from rv_sim_node.dynamics.linearize import tangent

    red = load_reducer(preset)
    model = build_model(red, "torsional")
    run = Simulator(model).run_steady(SteadyCase(1215.0, red.rated.torque_nm, 0.01))
    q0, v0 = run.q[-1].copy(), run.v[-1].copy()
    t = model.tables
    no_rank = dataclasses.replace(t, mesh_i=t.mesh_i[:0], mesh_f=t.mesh_f[:0], ring_i=t.ring_i[:0],
                                  ring_f=t.ring_f[:0])
    k_elements = tangent(model, q0, v0, mean_only=False)[0] - tangent(model, q0, v0, mean_only=False,
                                                                       tables=no_rank)[0]
    nr, nph = t.n_rank, len(t.mesh_i) + len(t.ring_i)
    trig, kc, pin_w = force_work(model.n, t)
    ut, vphi = np.zeros((nr, model.n)), np.zeros((nph, model.n))
    rank_vectors(q0, np.zeros(model.n), trig, ut, *t.as_tuple())
    phase_vectors(q0, np.zeros(model.n), trig, vphi, *t.as_tuple())
    internal_forces(q0, v0, False, np.zeros(model.n), trig, kc, pin_w, *t.as_tuple())
    assert nr == nph  # torsional: no rho rows, each row's phase is its own element's
    rank = ut.T @ np.diag(kc[:, 0]) @ ut
    phase = ut.T @ np.diag(kc[:, 4]) @ vphi
    free = [i for i in range(model.n) if i not in set([model.drive] + model.held)]
    ix = np.ix_(free, free)
    scale = np.abs(k_elements[ix]).max()
    with_phase = np.abs((rank + phase)[ix] - k_elements[ix]).max() / scale
    without = np.abs(rank[ix] - k_elements[ix]).max() / scale
    assert with_phase < 2e-8
    assert without > 20 * with_phase


def test_trig_by_small_turns_matches_libm():
    """The stepping loop turns each angle DOF's known cos/sin through its small step instead of calling libm: within
    1e-15 of cos/sin for steps up to the series' limit, at large angles too, and libm itself beyond it."""
    from rv_sim_node.dynamics.kernel import TRIG_SERIES_MAX, fill_trig, fill_trig_near

    rng = np.random.default_rng(7)
    dofs = np.arange(6, dtype=np.int64)
    for base_scale, step in ((1.0, 3e-3), (2000.0, 0.99 * TRIG_SERIES_MAX), (50.0, 3.0 * TRIG_SERIES_MAX)):
        base = rng.uniform(-base_scale, base_scale, 6)
        base_trig = np.zeros((6, 2))
        fill_trig(base, base_trig, dofs)
        q = base + rng.uniform(-step, step, 6)
        near = np.zeros((6, 2))
        fill_trig_near(q, near, base, base_trig, dofs)
        assert np.max(np.abs(near[:, 0] - np.cos(q))) < 1e-15
        assert np.max(np.abs(near[:, 1] - np.sin(q))) < 1e-15


@pytest.mark.parametrize("preset", ["seed002_rv", "rv320e"])
def test_mesh_phase_trig_by_turns_matches_libm(preset):
    """The stepping loop turns each mesh phase's known cos/sin through the phase's step (~0.1 rad per step) instead of
    calling libm: within 2e-15 of cos/sin of the phase up to the series' limit, after a thousand revolutions too,
    and libm itself beyond the limit or where asked for exact values."""
    from rv_sim_node.dynamics.kernel import PHASE_SERIES_MAX, fill_mesh_cs

    t = build_model(load_reducer(preset), "torsional").tables
    nm = t.mesh_i.shape[0]
    sun, carrier, z, phase0 = t.mesh_i[:, 0], t.mesh_i[:, 2], t.mesh_f[:, 4], t.mesh_f[:, 5]
    assert nm > 0
    rng = np.random.default_rng(11)
    for revs, step in ((0.0, 0.05), (1000.0, 0.99 * PHASE_SERIES_MAX), (3.0, 2.0 * PHASE_SERIES_MAX)):
        base_q = rng.uniform(-1.0, 1.0, t.mesh_i.max() + 1) + 2.0 * np.pi * revs
        cs = np.zeros((nm, 3))
        fill_mesh_cs(base_q, cs, np.zeros((nm, 3)), t.mesh_i, t.mesh_f, True)
        base = cs.copy()  # (cos, sin, phase) at base_q, as the stepping loop keeps it
        q = base_q.copy()
        q[sun[0]] += step / z[0]
        phi = z * (q[sun] - q[carrier]) + phase0
        assert np.all(np.abs(phi - base[:, 2]) > 0.9 * min(step, PHASE_SERIES_MAX))
        for exact in (False, True):
            fill_mesh_cs(q, cs, base, t.mesh_i, t.mesh_f, exact)
            assert np.max(np.abs(cs[:, 0] - np.cos(phi))) < 2e-15
            assert np.max(np.abs(cs[:, 1] - np.sin(phi))) < 2e-15
            assert np.array_equal(cs[:, 2], phi)


@pytest.mark.parametrize("preset", ["seed002_rv", "rv40e_class"])
def test_spin_update_is_the_inverse_with_the_cranks_rows_and_columns_replaced(preset):
    """Bending-torsional: S (no meshes, no rings) after the cranks turn 3 degrees differs from S before almost only
    in the cranks' rows and columns; the spin update's S^-1, from the old inverse and the new crank columns, is the
    inverse of the old S with those columns and (by symmetry) rows replaced, and close to the new S^-1. Without
    friction: a bearing's friction moment on a crank follows the bearing's force, a row of S without its column
    (the update leaves it a few degrees stale, as the iteration allows; test_friction checks those runs converge)."""
    from rv_sim_node.dynamics.kernel import _spin_update, iteration_matrix
    from rv_sim_node.dynamics.linearize import fd_steps
    from rv_sim_node.params.reducer import Friction

    red = dataclasses.replace(load_reducer(preset), friction=Friction())
    model = build_model(red, "bending_torsional")
    q0, v0, _ = Simulator(model).steady_initial_state(SteadyCase(1215.0, red.rated.torque_nm, 1e-3))
    crank = model.dof("crank1.theta")
    q1 = q0 + model.rigid_velocity * math.radians(3.0) / model.rigid_velocity[crank]
    h = 2e-5
    free = np.array([i for i in range(model.n) if i not in set([model.drive] + model.held)], dtype=np.int64)
    spin = np.array([list(free).index(model.dof(f"crank{j + 1}.theta")) for j in range(2)], dtype=np.int64)
    t = model.tables.closed()
    no_rank = dataclasses.replace(t, mesh_i=t.mesh_i[:0], mesh_f=t.mesh_f[:0], ring_i=t.ring_i[:0],
                                  ring_f=t.ring_f[:0])
    fd = fd_steps(model)
    s0, s0_inv = iteration_matrix(q0, v0, h, free, model.mass, fd, *no_rank.as_tuple())
    s1, s1_inv = iteration_matrix(q1, v0, h, free, model.mass, fd, *no_rank.as_tuple())
    nf, m = len(free), len(spin)
    s_inv = np.zeros((nf, nf))
    _spin_update(spin, s1.copy(), np.ascontiguousarray(s0[:, spin].T), s0_inv, s_inv, np.zeros((m, nf)),
                 np.zeros((2 * m, nf)), np.zeros((2 * m, nf)), np.zeros((2 * m, 2 * m)))
    replaced = s0.copy()
    replaced[:, spin] = s1[:, spin]
    others = np.setdiff1d(np.arange(nf), spin)
    for j in spin:
        replaced[j, others] = s0[j, others] + (s1[others, j] - s0[others, j])
    expected = np.linalg.inv(replaced)
    scale = np.max(np.abs(expected))
    assert np.max(np.abs(s_inv - expected)) < 1e-10 * scale
    # the premise: what the cranks' turn changes outside their rows and columns is small
    stale = np.max(np.abs(s0_inv - s1_inv))
    assert np.max(np.abs(s_inv - s1_inv)) < 0.05 * stale


def test_bending_torsional_spin_updates_cut_iterations_not_accuracy():
    """seed002_rv bending-torsional over 30 ms: with the default spin updates (every 3 degrees, a full refresh every
    60) the run takes fewer Newton iterations than with all of S refreshed every 6 degrees (the scheme before them),
    and its TE is the same to within the Newton tolerance's effect (~1e-3 arcsec; the step's own error is 1e-2)."""
    red = load_reducer("seed002_rv")
    model = build_model(red, "bending_torsional")
    case = SteadyCase(1215.0, red.rated.torque_nm, 0.03)
    with_spin = Simulator(model).run_steady(case)
    full_only = Simulator(model, refresh_deg=6.0, spin_refresh_deg=0.0).run_steady(case)
    it_with = with_spin.stats["iterations"] / with_spin.stats["steps"]
    it_full = full_only.stats["iterations"] / full_only.stats["steps"]
    assert it_with < it_full - 0.1
    assert with_spin.stats["unconverged_steps"] == 0
    assert np.max(np.abs(with_spin.te_rad - full_only.te_rad)) * 206264.8 < 5e-3


@pytest.mark.parametrize("turn_rad", [0.0, 3e-5, 9e-4, 7.5e-3, 0.019, -0.021, 0.5, -2.5])
def test_orbit_angle_of_a_disc_follows_its_centre(turn_rad):
    """The kernel's orbit angle (a short arctangent series next to the crank angle, atan2 beyond) turns by exactly the
    angle the disc centre is turned by about the housing centre, on both sides of the series' limit."""
    from rv_sim_node.dynamics.kernel import _ring_pose, fill_trig, point_state

    model = build_model(load_reducer("seed002_rv"), "bending_torsional")
    t = model.tables
    q = model.rigid_configuration(0.3)
    v = np.zeros(model.n)
    trig = np.zeros((model.n, 2))
    pts = (t.pt_t, t.pt_n, t.pt_dof, t.pt_rf)

    def psi(qq):
        fill_trig(qq, trig, t.angle_dofs)
        return _ring_pose(qq, v, trig, 0, t.ring_i, t.ring_f, *pts)[9]

    fill_trig(q, trig, t.angle_dofs)
    dx, dy = (np.array(point_state(q, v, trig, t.ring_i[0, 2], *pts)[:2])
              - np.array(point_state(q, v, trig, t.ring_i[0, 4], *pts)[:2]))
    c, s = math.cos(turn_rad), math.sin(turn_rad)
    turned = q.copy()
    turned[model.dof("disc1.x")] += (c - 1.0) * dx - s * dy
    turned[model.dof("disc1.y")] += s * dx + (c - 1.0) * dy
    assert psi(turned) - psi(q) == pytest.approx(turn_rad, abs=1e-13)


@pytest.mark.parametrize("preset", ["seed002_rv", "rv40e_class", "seed000_prvt"])
def test_disc_on_its_orbit_takes_the_orbit_dof(preset):
    """In torsional fidelity a disc centre is e u(q[psi] + phase) about a fixed housing centre: the kernel takes its
    distance and orbit angle from that DOF (ring_i[:, 7]) instead of a square root and an arctangent; the pose and
    the forces equal the general path's to roundoff, over a turn of the crank and with the disc off its crank."""
    from rv_sim_node.dynamics.kernel import _ring_pose, fill_trig, force_work, internal_forces

    model = build_model(load_reducer(preset), "torsional")
    t = model.tables
    assert np.array_equal(t.ring_i[:, 7], [model.dof(f"disc{k + 1}.psi") for k in range(len(t.ring_i))])
    general = dataclasses.replace(t, ring_i=t.ring_i.copy())
    general.ring_i[:, 7] = -1
    rng = np.random.default_rng(3)
    trig = np.zeros((model.n, 2))
    pts = (t.pt_t, t.pt_n, t.pt_dof, t.pt_rf)
    for turn in np.linspace(0.0, 2.0 * np.pi, 7):
        q = model.rigid_configuration(turn) + rng.normal(0.0, 2e-3, model.n)
        v = rng.normal(0.0, 5.0, model.n)
        fill_trig(q, trig, t.angle_dofs)
        for n in range(len(t.ring_i)):
            fast = np.array(_ring_pose(q, v, trig, n, t.ring_i, t.ring_f, *pts))
            slow = np.array(_ring_pose(q, v, trig, n, general.ring_i, general.ring_f, *pts))
            np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12 * np.max(np.abs(slow)))
        f_fast, f_slow = np.zeros(model.n), np.zeros(model.n)
        internal_forces(q, v, False, f_fast, *force_work(model.n, t), *t.as_tuple())
        internal_forces(q, v, False, f_slow, *force_work(model.n, general), *general.as_tuple())
        np.testing.assert_allclose(f_fast, f_slow, rtol=1e-9, atol=1e-9 * np.max(np.abs(f_slow)))


def test_a_steady_run_whose_samples_would_not_fit_in_memory_is_refused_before_it_steps(monkeypatch):
    """A steady run records every output sample in memory: `rv-rig simulate --duration 1e9` grew until the OOM
    killer ended it (and the machine's other processes with it). Refused at once, naming the duration, where its
    samples would take more than half the memory available; a run that fits goes on."""
    from rv_sim_node.dynamics import integrator
    from rv_sim_node.params import ParameterError

    have = integrator.available_memory_bytes()
    assert have is not None and have > 2 ** 20  # Linux: /proc/meminfo's MemAvailable
    model = build_model(load_reducer("seed002_rv"))
    per_sample = integrator.recorded_bytes(model, 1)
    assert per_sample == 8 * (7 * model.n + 3 * (len(model.springs) + len(model.bearings) + len(model.meshes)
                                                  + len(model.rings)) + 8)
    monkeypatch.setattr(integrator, "available_memory_bytes", lambda: 200 * per_sample)  # 100 samples may fit
    sim = Simulator(model)
    with pytest.raises(ParameterError) as err:
        sim.run_steady(SteadyCase(1215.0, 412.0, 0.0101, output_rate_hz=10000.0))  # 101 samples
    p = err.value.problems[0]
    assert p.field == "duration_s" and p.value == 0.0101 and "101 samples at output_rate_hz = 10000" in p.reason
    assert "more than 50% of the" in p.reason
    assert len(sim.run_steady(SteadyCase(1215.0, 412.0, 0.01, output_rate_hz=10000.0)).t_s) == 100
