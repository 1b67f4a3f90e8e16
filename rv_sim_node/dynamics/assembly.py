"""Assembly: a Reducer (+ rig mechanics) and a fidelity -> DOFs, mass matrix, element tables for the kernel.

Coordinates are absolute (ground frame): angles in rad, translations in m, so the mass matrix is constant and diagonal
(the cranks' orbit about the output axis is lumped into the carrier's inertia; Coriolis terms of the slowly turning
carrier, 15 rpm rated, are neglected). The equations of motion have the form of seed 000 eq. (7):
M q'' + C q' + K(t, q) q + f_nl = F(t), with C, K, f_nl produced element by element in the kernel.

Fidelities:
- ``torsional`` (seed 001's torsional model, plus the rig): drive rotor, sun/input shaft, per crank its planet end and
  its eccentric end (joined by the crank's GJ/L), per disc its rotation and its orbit angle (the disc centre kept on
  the eccentric circle, orbit inertia m e^2), carrier (output), housing rotation on its torsional mount, load rotor.
- ``bending_torsional`` (seed 000's in-plane DOFs): adds x, y of sun, crank centres, disc centres (replacing the
  orbit angle), carrier and housing, and the housing rotation on its mount.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field

import numpy as np

from rv_sim_node.dynamics.elements import (
    NO_DOF,
    Bearing,
    GearMesh,
    Point,
    Ring,
    Spring,
    damping_from_ratio,
    hertz_line_stiffness_n_m,
    involute_contact_ratio,
    involute_path_of_contact_m,
    mesh_stiffness_series,
)
from rv_sim_node.dynamics.kernel import (BRG_COLS, MAX_OFFSETS, MESH_FRICTION, MESH_HARM, RING_FRICTION, RING_HARM,
                                         n_rank_rows)
from rv_sim_node.kinematics import reduction_ratio, stage_teeth
from rv_sim_node.params.errors import ParameterError
from rv_sim_node.params.reducer import BearingFriction, CycloidStage, Reducer
from rv_sim_node.params.schema import rule_problems

CONTACT_REF_M = 1e-6  # reference deflection of the power-law contact F = k d_ref^(1-e) d^e
# the table columns that hold a clearance or backlash (m): bearing radial clearance, mesh backlash, pin clearance,
# PRVT internal-mesh backlash (layouts in kernel.py)
CLEARANCE_COLUMNS = (("brg_f", 2), ("mesh_f", 8), ("ring_f", 7), ("ring_f", 15))
# the tables each element class owns (the body points, pt_*, and angle_dofs are shared)
ELEMENT_CLASS_TABLES = {"springs": ("spr_i", "spr_f"), "bearings": ("brg_i", "brg_f"), "meshes": ("mesh_i", "mesh_f"),
                        "rings": ("ring_i", "ring_f", "ring_pins", "ring_cs", "ring_tab")}


class Fidelity(str, enum.Enum):
    TORSIONAL = "torsional"
    BENDING_TORSIONAL = "bending_torsional"


@dataclass
class Tables:
    """Flat arrays consumed by the compiled kernel (see kernel.py for the layout)."""

    spr_i: np.ndarray
    spr_f: np.ndarray
    pt_t: np.ndarray
    pt_n: np.ndarray
    pt_dof: np.ndarray
    pt_rf: np.ndarray
    brg_i: np.ndarray
    brg_f: np.ndarray
    mesh_i: np.ndarray
    mesh_f: np.ndarray
    ring_i: np.ndarray
    ring_f: np.ndarray
    ring_pins: np.ndarray
    ring_cs: np.ndarray
    ring_tab: np.ndarray
    angle_dofs: np.ndarray

    @property
    def n_rank(self) -> int:
        """Number of the kernel's rank rows (the meshes, the rings' eps, the rings' rho where their discs translate)."""
        return int(n_rank_rows(self.mesh_i, self.ring_i))

    @property
    def n_dahl_states(self) -> int:
        """The Dahl states a run records per sample: one per bearing where any bearing follows Dahl's friction law
        (kernel._dahl_z), else none."""
        return int(self.brg_i.shape[0]) if np.any(self.brg_f[:, 6] > 0.0) else 0

    def with_dahl_history(self, q: np.ndarray, v: np.ndarray) -> "Tables":
        """Tables of their own for a run from state (q, v): the Dahl bearings' states start there and go on with the
        run's steps (the kernel updates them in place). A bearing whose rings turn against each other starts sliding,
        z = sgn(w) (the state of any turning longer than a few phi_0: a steady case starts running), one at rest
        at z = 0 (no friction moment). Self without Dahl bearings."""
        if not self.n_dahl_states:
            return self
        ring = self.brg_i[:, 2:4]

        def ring_turn(x: np.ndarray) -> np.ndarray:  # ring A less ring B in x, per bearing (kernel._ring_turn)
            at = np.where(ring >= 0, x[np.maximum(ring, 0)], 0.0)
            return at[:, 0] - at[:, 1]

        brg_f = self.brg_f.copy()
        brg_f[:, 7] = np.sign(ring_turn(v))
        brg_f[:, 8] = ring_turn(q)
        return dataclasses.replace(self, brg_f=brg_f)

    def closed(self) -> "Tables":
        """The same tables with every clearance and backlash closed (the contact stiffness always present)."""
        closed = {name: getattr(self, name).copy() for name in ("brg_f", "mesh_f", "ring_f")}
        for name, col in CLEARANCE_COLUMNS:
            closed[name][:, col] = 0.0
        closed["ring_f"][:, 19] = np.where(self.ring_f[:, 7] == 0.0, self.ring_f[:, 19], 0.0)
        return dataclasses.replace(self, **closed)

    def only(self, classes: tuple[str, ...]) -> "Tables":
        """The same tables with the element classes not in `classes` (ELEMENT_CLASS_TABLES keys) emptied. The rank
        rows left keep their places among all of this model's (a ring's rho row, a mesh's reverse-flank row are
        indices into them), so the element forces' work arrays stay sized for the whole model (linearize.forces)."""
        unknown = set(classes) - set(ELEMENT_CLASS_TABLES)
        if unknown:
            raise ValueError(f"unknown element classes {sorted(unknown)} (known: {', '.join(ELEMENT_CLASS_TABLES)})")
        return dataclasses.replace(self, **{name: getattr(self, name)[:0] for cls, names in ELEMENT_CLASS_TABLES.items()
                                            if cls not in classes for name in names})

    @property
    def contacts_smooth(self) -> bool:
        """No contact can open or close along a run: no clearance or backlash anywhere, and every cycloid stage in the
        reduced pin form (each pin loaded by the sign of the disc's twist alone, see kernel.py)."""
        cycloid = self.ring_i[:, 0] == 0
        return bool(not any(np.any(getattr(self, name)[:, col] > 0.0) for name, col in CLEARANCE_COLUMNS)
                    and np.all(self.ring_f[cycloid, 19] > 0.0))

    def as_tuple(self) -> tuple:
        return (self.spr_i, self.spr_f, self.pt_t, self.pt_n, self.pt_dof, self.pt_rf, self.brg_i, self.brg_f,
                self.mesh_i, self.mesh_f, self.ring_i, self.ring_f, self.ring_pins, self.ring_cs, self.ring_tab,
                self.angle_dofs)


@dataclass
class Model:
    """An assembled reducer-on-rig model."""

    reducer: Reducer
    fidelity: Fidelity
    ratio: float
    dof_names: list[str]
    mass: np.ndarray  # diagonal of M, kg or kg m^2
    rigid_velocity: np.ndarray  # q' of rigid rotation per rad/s of input
    springs: list[Spring]
    bearings: list[Bearing]
    meshes: list[GearMesh]
    rings: list[Ring]
    held: list[int]  # DOFs held by the model itself (housing in torsional fidelity)
    q_nominal: np.ndarray  # undeformed configuration at zero input angle
    tables: Tables = field(repr=False, default=None)  # type: ignore[assignment]

    @property
    def n(self) -> int:
        return len(self.dof_names)

    def dof(self, name: str) -> int:
        return self.dof_names.index(name)

    @property
    def drive(self) -> int:
        return self.dof("drive.theta")

    @property
    def sun(self) -> int:
        return self.dof("sun.theta")

    @property
    def carrier(self) -> int:
        return self.dof("carrier.theta")

    @property
    def load(self) -> int:
        return self.dof("load.theta")

    def spring_index(self, name: str) -> int:
        return [s.name for s in self.springs].index(name)

    @property
    def viscosity_follows_temperature(self) -> bool:
        """Whether a bearing's lubricant moment (Palmgren's, f0 > 0) takes the oil's viscosity at the case
        temperature (params.Friction: the 40 C and 100 C viscosities, not one fixed viscosity)."""
        fr = self.reducer.friction
        return (fr.lubricant_viscosity_m2_s is None and fr.lubricant_viscosity_40c_m2_s is not None
                and any(b.friction_m0_coeff > 0.0 for b in self.bearings))

    def set_lubricant_viscosity(self, brg_f: np.ndarray, viscosity_m2_s: float) -> None:
        """Write Palmgren's moment at viscosity_m2_s into a bearing table's columns 9 and 10 (its coefficient and
        w_min: params.BearingFriction.viscous_moment_law) for each bearing whose group has an f0; brg_f: one of
        this model's bearing tables (a Stepper's own). The rig's heat balance calls it as the case warms."""
        fr = self.reducer.friction
        for n, b in enumerate(self.bearings):
            if b.friction_group and b.friction_m0_coeff > 0.0:
                brg_f[n, 9], brg_f[n, 10] = getattr(fr, b.friction_group).viscous_moment_law(viscosity_m2_s)

    def rigid_configuration(self, theta_in_rad: float) -> np.ndarray:
        """Undeformed configuration after a rigid rotation of the input by theta_in at the kinematic ratio."""
        q = self.q_nominal + self.rigid_velocity * theta_in_rad
        if self.fidelity is Fidelity.BENDING_TORSIONAL:
            crank = q[self.dof("crank1.theta")]
            for k in range(self.reducer.second_stage.n_discs):
                ix, iy = self.dof(f"disc{k + 1}.x"), self.dof(f"disc{k + 1}.y")
                r = float(np.hypot(self.q_nominal[ix], self.q_nominal[iy]))
                q[ix], q[iy] = r * np.cos(crank + np.pi * k), r * np.sin(crank + np.pi * k)
        return q

    def rigid_velocity_at(self, q: np.ndarray, omega_in_rad_s: float) -> np.ndarray:
        """q' of rigid rotation at input speed omega through configuration q (disc centres move on their orbit)."""
        v = self.rigid_velocity * omega_in_rad_s
        if self.fidelity is Fidelity.BENDING_TORSIONAL:
            w_crank = v[self.dof("crank1.theta")]
            for k in range(self.reducer.second_stage.n_discs):
                ix, iy = self.dof(f"disc{k + 1}.x"), self.dof(f"disc{k + 1}.y")
                v[ix], v[iy] = -q[iy] * w_crank, q[ix] * w_crank
        return v


class _Dofs:
    def __init__(self) -> None:
        self.names: list[str] = []
        self.mass: list[float] = []

    def add(self, name: str, m: float) -> int:
        self.names.append(name)
        self.mass.append(float(m))
        return len(self.names) - 1


def build_model(reducer: Reducer, fidelity: Fidelity | str = Fidelity.TORSIONAL) -> Model:
    """Assemble the model of `reducer` on its rig at the given fidelity. A reducer built or changed in code (a sweep's
    case) that breaks a file's cross-field rule is refused here as it would be at load, naming the field."""
    problems = rule_problems(reducer)
    if problems:
        raise ParameterError(reducer.name, problems)
    fidelity = Fidelity(fidelity)
    bend = fidelity is Fidelity.BENDING_TORSIONAL
    fs, s2, cr, ca, ho, rig, err = (reducer.first_stage, reducer.second_stage, reducer.cranks, reducer.carrier,
                                    reducer.housing, reducer.rig, reducer.errors)
    teeth = stage_teeth(reducer)
    ratio = reduction_ratio(reducer)
    cyc = isinstance(s2, CycloidStage)
    n_cr = fs.n_planets
    n_disc = s2.n_discs
    ecc = s2.eccentricity_m if cyc else s2.working_centre_distance_m
    rc = cr.crank_circle_radius_m
    alphas = [2.0 * math.pi * j / n_cr for j in range(n_cr)]
    phases = [math.pi * k for k in range(n_disc)]

    d = _Dofs()
    i_drive = d.add("drive.theta", rig.drive_inertia_kg_m2)
    i_sun = d.add("sun.theta", fs.sun_inertia_kg_m2)
    sun_xy = (d.add("sun.x", fs.sun_mass_kg), d.add("sun.y", fs.sun_mass_kg)) if bend else (NO_DOF, NO_DOF)
    i_pl, i_ec, cr_xy = [], [], []
    for j in range(n_cr):
        i_pl.append(d.add(f"planet{j + 1}.theta", fs.planet_inertia_kg_m2 + 0.5 * cr.crank_inertia_kg_m2))
        i_ec.append(d.add(f"crank{j + 1}.theta", 0.5 * cr.crank_inertia_kg_m2))
        if bend:
            m = cr.crank_mass_kg + fs.planet_mass_kg
            cr_xy.append((d.add(f"crank{j + 1}.x", m), d.add(f"crank{j + 1}.y", m)))
        else:
            cr_xy.append((NO_DOF, NO_DOF))
    i_dr, i_psi, d_xy = [], [], []
    for k in range(n_disc):
        i_dr.append(d.add(f"disc{k + 1}.theta", s2.disc_inertia_kg_m2))
        if bend:
            i_psi.append(NO_DOF)
            d_xy.append((d.add(f"disc{k + 1}.x", s2.disc_mass_kg), d.add(f"disc{k + 1}.y", s2.disc_mass_kg)))
        else:
            i_psi.append(d.add(f"disc{k + 1}.psi", s2.disc_mass_kg * ecc ** 2))
            d_xy.append((NO_DOF, NO_DOF))
    orbit = n_cr * (cr.crank_mass_kg + fs.planet_mass_kg) * rc ** 2
    i_car = d.add("carrier.theta", ca.inertia_kg_m2 + orbit)
    car_xy = (d.add("carrier.x", ca.mass_kg), d.add("carrier.y", ca.mass_kg)) if bend else (NO_DOF, NO_DOF)
    i_h = d.add("housing.theta", ho.inertia_kg_m2)
    h_xy = (d.add("housing.x", ho.mass_kg), d.add("housing.y", ho.mass_kg)) if bend else (NO_DOF, NO_DOF)
    i_load = d.add("load.theta", rig.load_inertia_kg_m2)
    mass = np.array(d.mass)

    springs: list[Spring] = []
    bearings: list[Bearing] = []
    meshes: list[GearMesh] = []
    rings: list[Ring] = []

    # rig couplings (the torque flanges sit in them): delta = th_drive - th_sun, th_carrier - th_load
    m_in = 1.0 / (1.0 / mass[i_drive] + 1.0 / mass[i_sun])
    springs.append(Spring("input_coupling", i_drive, i_sun, 1.0, -1.0, rig.input_coupling_stiffness_nm_rad,
                          damping_from_ratio(rig.coupling_damping_ratio, rig.input_coupling_stiffness_nm_rad, m_in)))
    m_out = 1.0 / (1.0 / mass[i_car] + 1.0 / mass[i_load])
    springs.append(Spring("output_coupling", i_car, i_load, 1.0, -1.0, rig.output_coupling_stiffness_nm_rad,
                          damping_from_ratio(rig.coupling_damping_ratio, rig.output_coupling_stiffness_nm_rad, m_out)))
    # crank torsion GJ/L (seed 002): planet end vs eccentric end
    kt = cr.torsional_stiffness
    for j in range(n_cr):
        m_eq = 1.0 / (1.0 / mass[i_pl[j]] + 1.0 / mass[i_ec[j]])
        springs.append(Spring(f"crank{j + 1}_torsion", i_pl[j], i_ec[j], 1.0, -1.0, kt,
                              damping_from_ratio(cr.torsion_damping_ratio, kt, m_eq)))
    # the housing turns on its torsional mount in both fidelities (the reaction torque shakes it; the accelerometer
    # reads it); the mount compliance adds to the twist a bench measures, as on a real rig
    springs.append(Spring("housing_mount_torsion", i_h, i_h, 1.0, 0.0, ho.mount_torsional_stiffness_nm_rad,
                          damping_from_ratio(ho.mount_damping_ratio, ho.mount_torsional_stiffness_nm_rad, mass[i_h])))

    # first stage: sun-planet meshes
    alpha = fs.pressure_angle_rad
    rbs = fs.module_m * fs.z_sun / 2.0 * math.cos(alpha)
    rbp = fs.module_m * fs.z_planet / 2.0 * math.cos(alpha)
    eps1 = fs.contact_ratio if fs.contact_ratio is not None else involute_contact_ratio(
        fs.z_sun, fs.z_planet, fs.module_m, alpha, fs.addendum_coefficient)
    k1, h1 = mesh_stiffness_series(fs.single_tooth_stiffness_n_m, fs.double_tooth_stiffness_n_m, eps1,
                                   fs.mesh_stiffness_harmonics)
    m_mesh = 1.0 / (rbs ** 2 / mass[i_sun] + rbp ** 2 / mass[i_pl[0]])
    c_mesh = damping_from_ratio(fs.mesh_damping_ratio, k1, m_mesh)

    def hole_error_offsets(point: Point, j: int) -> Point:
        """Carrier-hole errors of crank 1 (seed 000 E_rec, E_theta_ec) as offsets rotating with the carrier."""
        if j == 0:
            point.add(i_car, err.e_rec_m, alphas[0])
            point.add(i_car, rc * err.e_theta_ec_rad, alphas[0] + math.pi / 2.0)
        return point

    fr = reducer.friction
    mesh_friction: dict[str, float] = {}
    if fr.mesh_coefficient > 0.0:
        s_a, s_e = involute_path_of_contact_m(fs.z_sun, fs.z_planet, fs.module_m, alpha, fs.addendum_coefficient,
                                              fs.contact_ratio)
        mesh_friction = dict(friction_mu=fr.mesh_coefficient,
                             friction_speed_m_s=fr.mesh_regularization_speed_m_s, path_start_m=s_a,
                             path_end_m=s_e, base_pitch_m=math.pi * fs.module_m * math.cos(alpha), contact_ratio=eps1,
                             sun_arm_m=rbs * math.tan(alpha), planet_arm_m=rbp * math.tan(alpha))
    for j in range(n_cr):
        sun_pt = Point(*sun_xy)
        if bend:
            pl_pt = Point(*cr_xy[j])  # the crank centre is a DOF; hole errors act through its support bearing
        else:
            pl_pt = hole_error_offsets(Point(), j)
        meshes.append(GearMesh(
            name=f"sun_planet{j + 1}", sun=i_sun, planet=i_pl[j], carrier=i_car, r_base_sun_m=rbs,
            r_base_planet_m=rbp, sun_point=sun_pt, planet_point=pl_pt,
            loa_angle_rad=alphas[j] + math.pi / 2.0 - alpha, loa_angle_reverse_rad=alphas[j] - math.pi / 2.0 + alpha,
            z_mesh=float(fs.z_sun), mesh_phase_rad=(fs.z_sun * alphas[j]) % (2.0 * math.pi), k_mean_n_m=k1,
            harmonics=h1, c_ns_m=c_mesh, backlash_m=fs.backlash_m, static_te_m=fs.static_te_amplitude_m,
            **mesh_friction))

    # crank centres (ground frame): nominal hole on the carrier circle + DOF deviation or the hole errors
    def crank_centre(j: int) -> Point:
        p = Point(*cr_xy[j]).add(i_car, rc, alphas[j])
        return p if bend else hole_error_offsets(p, j)

    def with_friction(b: Bearing, name: str, ring_a: int, ring_b: int) -> Bearing:
        """b with the friction moment of its group (params.Friction's field `name`) between the rings turning with
        ring_a and ring_b."""
        group: BearingFriction = getattr(fr, name)
        if group.active:
            b.friction_group = name
            b.ring_a, b.ring_b = ring_a, ring_b
            b.friction_arm_m, b.friction_drag_nm = group.arm_m, group.drag_nm
            b.friction_speed_rad_s = fr.regularization_speed_rad_s
            b.friction_presliding_rad = fr.presliding_angle_rad
            b.friction_m0_coeff, b.friction_m0_min_speed_rad_s = group.viscous_moment_law(
                fr.viscosity_m2_s or 0.0)
        return b

    # crank support bearings (bending only): crank centre deviation vs the (erroneous) carrier hole
    if bend:
        m_eq = 1.0 / (1.0 / mass[cr_xy[0][0]] + 1.0 / mass[car_xy[0]])
        c_sb = damping_from_ratio(cr.support_bearing_damping_ratio, cr.support_bearing_stiffness_n_m, m_eq)
        for j in range(n_cr):
            bearings.append(with_friction(
                Bearing(f"crank{j + 1}_support", Point(*cr_xy[j]), hole_error_offsets(Point(*car_xy), j),
                        cr.support_bearing_stiffness_n_m, c_sb), "support_bearings", i_ec[j], i_car))
        c_mb = damping_from_ratio(ca.main_bearing_damping_ratio, ca.main_bearing_stiffness_n_m, mass[car_xy[0]])
        bearings.append(with_friction(Bearing("carrier_main", Point(*car_xy), Point(*h_xy),
                                              ca.main_bearing_stiffness_n_m, c_mb), "main_bearings", i_car, i_h))
        c_sun = damping_from_ratio(ca.main_bearing_damping_ratio, ca.sun_bearing_stiffness_n_m, mass[sun_xy[0]])
        bearings.append(Bearing("sun_support", Point(*sun_xy), Point(*h_xy), ca.sun_bearing_stiffness_n_m, c_sun))
        c_mt = damping_from_ratio(ho.mount_damping_ratio, ho.mount_stiffness_n_m, mass[h_xy[0]])
        bearings.append(Bearing("housing_mount", Point(*h_xy), Point(), ho.mount_stiffness_n_m, c_mt))

    # crank bearings: eccentric of crank j vs its hole in disc k
    m_cb = (s2.disc_mass_kg if bend else mass[i_psi[0]] / ecc ** 2)
    c_cb = damping_from_ratio(cr.crank_bearing_damping_ratio, cr.crank_bearing_stiffness_n_m, m_cb / n_cr)
    for j in range(n_cr):
        for k in range(n_disc):
            e_j = ecc + err.eccentricity_error_m + (err.e_rep_m if j == 0 else 0.0)
            ecc_pt = crank_centre(j).add(i_ec[j], e_j, phases[k] + (err.e_theta_ep_rad if j == 0 else 0.0))
            hole_phi = alphas[j] + (err.e_theta_eg_rad if (j == 0 and k == 0) else 0.0)
            disc_c = Point(*d_xy[k]) if bend else Point().add(i_psi[k], ecc, phases[k])
            hole_pt = disc_c.add(i_dr[k], rc, hole_phi)
            bearings.append(with_friction(Bearing(f"crank{j + 1}_disc{k + 1}", ecc_pt, hole_pt,
                                                  cr.crank_bearing_stiffness_n_m, c_cb, cr.crank_bearing_clearance_m),
                                          "crank_bearings", i_ec[j], i_dr[k]))

    # second stage: disc against the housing ring
    for k in range(n_disc):
        disc_c = Point(*d_xy[k]) if bend else Point().add(i_psi[k], ecc, phases[k])
        h_c = Point(*h_xy)
        if cyc:
            pins = np.asarray(err.pin_position_errors_m or [0.0] * s2.z_pin, dtype=float)
            kscale = hertz_line_stiffness_n_m(s2.face_width_m, s2.youngs_modulus_pa, s2.poisson_ratio) * \
                s2.pin_stiffness_scale
            lever = ecc * s2.z_cycloid * 0.7  # representative lever arm for the per-pin equivalent mass
            rings.append(Ring(
                name=f"disc{k + 1}_pins", kind=0, disc_rot=i_dr[k], disc_centre=disc_c, housing_rot=i_h,
                housing_centre=h_c, unwrap_ref=i_ec[0], phase_rad=phases[k], eccentricity_m=ecc,
                z_disc=s2.z_cycloid, z_ring=s2.z_pin, pin_circle_radius_m=s2.pin_circle_radius_m,
                pin_radius_m=s2.pin_radius_m, pin_errors_m=pins, pin_k_scale_n_m=kscale,
                pin_clearance_m=s2.pin_clearance_m, exponent=s2.contact_exponent,
                pin_damping_ratio=s2.contact_damping_ratio, pin_mass_eq_kg=s2.disc_inertia_kg_m2 / lever ** 2,
                pin_friction_mu=fr.pin_coefficient, pin_friction_speed_m_s=fr.pin_regularization_speed_m_s))
        else:
            rb4 = s2.module_m * s2.z4 / 2.0 * math.cos(math.radians(20.0))
            k_m, h_m = mesh_stiffness_series(s2.single_tooth_stiffness_n_m, s2.double_tooth_stiffness_n_m,
                                             s2.contact_ratio, s2.mesh_stiffness_harmonics)
            # disc spring in series: the cone angle turns tangential mesh force into axial thrust on the disc spring
            t2 = math.tan(s2.cone_angle_rad) ** 2
            k_eff = 1.0 / (1.0 / k_m + t2 / s2.disc_spring_stiffness_n_m)
            scale = k_eff / k_m
            c_m = damping_from_ratio(s2.mesh_damping_ratio, k_eff, s2.disc_inertia_kg_m2 / rb4 ** 2)
            rings.append(Ring(
                name=f"disc{k + 1}_internal_mesh", kind=1, disc_rot=i_dr[k], disc_centre=disc_c, housing_rot=i_h,
                housing_centre=h_c, unwrap_ref=i_ec[0], phase_rad=phases[k], eccentricity_m=ecc, z_disc=s2.z4,
                z_ring=s2.z5, r_base_m=rb4, pressure_angle_rad=s2.pressure_angle_rad, k_mean_n_m=k_eff,
                harmonics=h_m * scale, c_ns_m=c_m, backlash_m=s2.backlash_m))

    rigid = np.zeros(len(mass))
    rigid[[i_drive, i_sun]] = 1.0
    w_out = 1.0 / ratio
    w_crank = w_out - (teeth.z_sun / teeth.z_planet) * (1.0 - w_out)
    rigid[[i_car, i_load]] = w_out
    for j in range(n_cr):
        rigid[[i_pl[j], i_ec[j]]] = w_crank
    for k in range(n_disc):
        rigid[i_dr[k]] = w_out
        if i_psi[k] != NO_DOF:
            rigid[i_psi[k]] = w_crank

    held: list[int] = []
    q_nominal = np.zeros(len(mass))
    for k in range(n_disc):
        if bend:  # disc centres start on the eccentric circle, at their eccentric's phase
            q_nominal[d_xy[k][0]] = ecc * math.cos(phases[k])
            q_nominal[d_xy[k][1]] = ecc * math.sin(phases[k])
    model = Model(reducer, fidelity, ratio, d.names, mass, rigid, springs, bearings, meshes, rings, held, q_nominal)
    model.tables = pack(model)
    return model


PIN_TABLE_POINTS = 2048


def _pin_normals(ecc: float, z_disc: int, z_ring: int, pin_circle_radius: float, points: int
                 ) -> tuple[np.ndarray, ...]:
    """The pins' unit normals over one pin pitch of orbit angle (seed 001's cycloid geometry, the full pin loop's):
    row j, slot s is the pin at angle alpha = (s - j / points) pitch from the disc centre's direction u, seen from the
    pitch point at r_p' = e z_p/dz on u; returns (alpha, |w|, n_x, n_y, r_p'): w = pin - pitch point and its unit
    normal n = w / |w| in u's frame (n_x = u . n, n_y = u x n), arrays of (points + 1, z_ring), and r_p'."""
    pitch = 2.0 * np.pi / z_ring
    j = np.arange(points + 1)[:, None]
    alpha = (np.arange(z_ring)[None, :] - j / points) * pitch
    rpitch = ecc * z_ring / (z_ring - z_disc)
    wx = pin_circle_radius * np.cos(alpha) - rpitch
    wy = pin_circle_radius * np.sin(alpha)
    wl = np.hypot(wx, wy)
    return alpha, wl, wx / wl, wy / wl, rpitch


def pin_lever_table(ecc: float, z_disc: int, z_ring: int, pin_circle_radius: float,
                    points: int = PIN_TABLE_POINTS) -> np.ndarray:
    """Sum of squared pin lever arms on each loaded side, over one pin pitch of orbit angle (disc on its orbit).

    Lever arm of pin i about the disc centre: l_i = (r_p' - e) (u x n_i), with the pitch point at r_p' = e z_p/dz on
    the line of centres u and n_i the unit normal from the pitch point to pin i (_pin_normals).
    """
    _, _, _, cr, rpitch = _pin_normals(ecc, z_disc, z_ring, pin_circle_radius, points)
    lever = (rpitch - ecc) * cr
    out = np.empty((points + 1, 2))
    out[:, 0] = np.sum(np.where(lever > 0.0, lever ** 2, 0.0), axis=1)
    out[:, 1] = np.sum(np.where(lever < 0.0, lever ** 2, 0.0), axis=1)
    return out


def pin_geometry_table(ecc: float, z_disc: int, z_ring: int, pin_circle_radius: float,
                       points: int = PIN_TABLE_POINTS) -> np.ndarray:
    """The pins' normals over one pin pitch of orbit angle, for equal pins without errors (kernel.py's layout).

    Row j, slot s (_pin_normals): the unit normal n of the pin at angle (s - j / points) pitch from the disc centre's
    direction u, in u's frame, (un, cr) = (u . n, u x n), then the slopes of both per row (d/dj = -(pitch / points)
    d/dalpha), so that the kernel interpolates them by cubic Hermite polynomials (within 5e-15 of the normals at 2048
    rows on seed002_rv, tested). Columns: un for every slot, then cr, d un/dj, d cr/dj.
    """
    alpha, wl, nx, ny, _ = _pin_normals(ecc, z_disc, z_ring, pin_circle_radius, points)
    # dn/dalpha = (dw - n (n . dw)) / |w|, dw = dw/dalpha
    dwx, dwy = -pin_circle_radius * np.sin(alpha), pin_circle_radius * np.cos(alpha)
    along = nx * dwx + ny * dwy
    per_row = -(2.0 * np.pi / z_ring) / points
    return np.concatenate([nx, ny, per_row * (dwx - nx * along) / wl, per_row * (dwy - ny * along) / wl], axis=1)


def _pack_points(points: list[Point]) -> tuple[np.ndarray, ...]:
    n = max(len(points), 1)
    pt_t = np.full((n, 2), NO_DOF, dtype=np.int64)
    pt_n = np.zeros(n, dtype=np.int64)
    pt_dof = np.full((n, MAX_OFFSETS), NO_DOF, dtype=np.int64)
    pt_rf = np.zeros((n, MAX_OFFSETS, 4))
    for p_i, p in enumerate(points):
        if len(p.offsets) > MAX_OFFSETS:
            raise ValueError(f"point with {len(p.offsets)} offsets; at most {MAX_OFFSETS}")
        pt_t[p_i] = (p.tx, p.ty)
        pt_n[p_i] = len(p.offsets)
        for o_i, (dof, r, phi) in enumerate(p.offsets):
            pt_dof[p_i, o_i] = dof
            pt_rf[p_i, o_i] = (r, phi, math.cos(phi), math.sin(phi))
    return pt_t, pt_n, pt_dof, pt_rf


def _orbit_dof(ring: Ring) -> int:
    """The DOF whose angle is the ring's orbit angle, where its disc centre is e u(q[dof] + phase) about a housing
    centre that does not move (torsional fidelity); NO_DOF otherwise (the kernel then finds the orbit angle from the
    two centres' positions)."""
    d, h = ring.disc_centre, ring.housing_centre
    fixed_housing = h.tx == NO_DOF and h.ty == NO_DOF and not h.offsets
    if not fixed_housing or d.tx != NO_DOF or d.ty != NO_DOF or len(d.offsets) != 1:
        return NO_DOF
    dof, r, phi = d.offsets[0]
    if dof == NO_DOF or r != ring.eccentricity_m or phi != ring.phase_rad:
        return NO_DOF
    return dof


def pack(model: Model) -> Tables:
    """Element lists -> flat arrays for the kernel. Layouts are documented in kernel.py."""
    points: list[Point] = []

    def pid(p: Point) -> int:
        points.append(p)
        return len(points) - 1

    ns = max(len(model.springs), 1)
    spr_i = np.zeros((ns, 2), dtype=np.int64)
    spr_f = np.zeros((ns, 4))
    for n, s in enumerate(model.springs):
        spr_i[n] = (s.i, s.j)
        spr_f[n] = (s.a, s.b, s.k, s.c)
    nb = max(len(model.bearings), 1)
    brg_i = np.full((nb, 4), NO_DOF, dtype=np.int64)
    brg_f = np.zeros((nb, BRG_COLS))
    brg_f[:, 4] = 1.0
    for n, b in enumerate(model.bearings):
        brg_i[n] = (pid(b.a), pid(b.b), b.ring_a, b.ring_b)
        # the Dahl state (z, the relative angle it was taken at) has no history in the model's own tables
        brg_f[n] = (b.k_n_m, b.c_ns_m, b.clearance_m, b.friction_arm_m, b.friction_speed_rad_s, b.friction_drag_nm,
                    b.friction_presliding_rad, 0.0, math.nan, b.friction_m0_coeff, b.friction_m0_min_speed_rad_s)
    nh_mesh = max([len(m.harmonics) for m in model.meshes] + [0])
    mesh_i = np.zeros((max(len(model.meshes), 1), 6), dtype=np.int64)
    mesh_f = np.zeros((max(len(model.meshes), 1), MESH_HARM + nh_mesh))
    for n, m in enumerate(model.meshes):
        mesh_i[n] = (m.sun, m.planet, m.carrier, pid(m.sun_point), pid(m.planet_point), -1)  # row 5: below
        mesh_f[n, :12] = (m.r_base_sun_m, m.r_base_planet_m, m.loa_angle_rad, m.loa_angle_reverse_rad, m.z_mesh,
                          m.mesh_phase_rad, m.k_mean_n_m, m.c_ns_m, m.backlash_m, m.static_te_m, m.error_m,
                          len(m.harmonics))
        mesh_f[n, 12:16] = (math.cos(m.loa_angle_rad), math.sin(m.loa_angle_rad), math.cos(m.loa_angle_reverse_rad),
                            math.sin(m.loa_angle_reverse_rad))
        mesh_f[n, MESH_FRICTION:MESH_HARM] = (m.friction_mu, m.friction_speed_m_s, m.path_start_m, m.path_end_m,
                                              m.base_pitch_m, m.contact_ratio, m.sun_arm_m, m.planet_arm_m)
        mesh_f[n, MESH_HARM:MESH_HARM + len(m.harmonics)] = m.harmonics
    nh_ring = max([len(r.harmonics) for r in model.rings] + [0])
    ring_i = np.zeros((max(len(model.rings), 1), 8), dtype=np.int64)
    rho_row = len(model.meshes) + len(model.rings)
    ring_f = np.zeros((max(len(model.rings), 1), RING_HARM + nh_ring))
    zmax = max([r.z_ring for r in model.rings] + [1])
    ring_pins = np.zeros((max(len(model.rings), 1), zmax))
    ring_cs = np.zeros((max(len(model.rings), 1), 2, zmax))

    def disc_translates(r: Ring) -> bool:
        return r.disc_centre.tx != NO_DOF or r.disc_centre.ty != NO_DOF

    def pin_shortcut(r: Ring) -> bool:
        """Equal cycloid pins without errors or friction: the reduced pin form or the geometry table may apply (the
        pins' friction needs each loaded pin's normal force and place, which the full pin loop alone gives)."""
        return r.kind == 0 and not np.any(r.pin_errors_m) and r.pin_friction_mu == 0.0

    geometry = any(disc_translates(r) and pin_shortcut(r) for r in model.rings)
    ring_tab = np.zeros((max(len(model.rings), 1), PIN_TABLE_POINTS + 1, 4 * zmax if geometry else 2))
    for n, r in enumerate(model.rings):
        translates = disc_translates(r)
        ring_i[n] = (r.kind, r.disc_rot, pid(r.disc_centre), r.housing_rot, pid(r.housing_centre), r.unwrap_ref,
                     rho_row if translates else -1, _orbit_dof(r))
        rho_row += 1 if translates else 0
        ring_f[n, :20] = (r.phase_rad, r.eccentricity_m, r.z_disc, r.z_ring, r.pin_circle_radius_m, r.pin_radius_m,
                          r.pin_k_scale_n_m, r.pin_clearance_m, r.exponent, r.pin_damping_ratio,
                          2.0 * r.pin_damping_ratio * math.sqrt(r.pin_k_scale_n_m * r.pin_mass_eq_kg), r.r_base_m,
                          r.pressure_angle_rad, r.k_mean_n_m, r.c_ns_m, r.backlash_m, len(r.harmonics), CONTACT_REF_M,
                          1.0 / r.eccentricity_m, 0.0)
        ring_f[n, 20:22] = (math.cos(r.phase_rad), math.sin(r.phase_rad))
        ring_f[n, RING_FRICTION:RING_HARM] = (r.pin_friction_mu, r.pin_friction_speed_m_s)
        ring_f[n, RING_HARM:RING_HARM + len(r.harmonics)] = r.harmonics
        if r.kind == 0:
            ring_pins[n, :len(r.pin_errors_m)] = r.pin_errors_m
            ang = 2.0 * np.pi * np.arange(r.z_ring) / r.z_ring
            ring_cs[n, 0, :r.z_ring] = np.cos(ang)
            ring_cs[n, 1, :r.z_ring] = np.sin(ang)
            if not translates and r.pin_clearance_m == 0.0 and r.exponent == 1.0 and pin_shortcut(r):
                ring_f[n, 19] = 1.0
                ring_tab[n, :, :2] = pin_lever_table(r.eccentricity_m, r.z_disc, r.z_ring, r.pin_circle_radius_m)
            elif translates and pin_shortcut(r):
                ring_f[n, 22] = 1.0
                ring_tab[n, :, :4 * r.z_ring] = pin_geometry_table(r.eccentricity_m, r.z_disc, r.z_ring,
                                                                   r.pin_circle_radius_m)
    for n, m in enumerate(model.meshes):
        # a mesh whose gears translate (bending-torsional) gets a rank row for its reverse flank, after the rho rows:
        # its two flanks deflect along different directions there (the two lines of action), so one row along the
        # drive flank's would give the iteration a wrong tangent whenever the reverse flank carries (at no load,
        # seed000_prvt's planets then whirled its sun to a non-finite state at the default step)
        if any(p.tx != NO_DOF or p.ty != NO_DOF or p.offsets for p in (m.sun_point, m.planet_point)):
            mesh_i[n, 5] = rho_row
            rho_row += 1
    pt_t, pt_n, pt_dof, pt_rf = _pack_points(points)
    angles = {int(d) for d in pt_dof.ravel() if d >= 0}
    angles |= {m.carrier for m in model.meshes} | {r.housing_rot for r in model.rings if r.housing_rot >= 0}
    angles |= {r.unwrap_ref for r in model.rings if r.unwrap_ref >= 0}  # the orbit angle's reference direction
    angle_dofs = np.array(sorted(angles), dtype=np.int64)
    nspr = len(model.springs)
    return Tables(spr_i[:nspr] if nspr else spr_i[:0], spr_f[:nspr] if nspr else spr_f[:0], pt_t, pt_n, pt_dof,
                  pt_rf, brg_i[:len(model.bearings)], brg_f[:len(model.bearings)], mesh_i[:len(model.meshes)],
                  mesh_f[:len(model.meshes)], ring_i[:len(model.rings)], ring_f[:len(model.rings)],
                  ring_pins[:len(model.rings)], ring_cs[:len(model.rings)], ring_tab[:len(model.rings)], angle_dofs)
