"""The reducer description: typed dataclasses, validation rules and the shipped presets.

A preset is a YAML file in ``rv_sim_node/presets/`` named after the paper or catalogue it comes from; it cites its
source and lists every value it had to assume (``assumed``). Units: SI in the field names, edge units allowed by
suffix (see ``schema``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import ClassVar, Literal

from rv_msgs_py.units import celsius_to_kelvin
from rv_sim_node.params.errors import ParameterError, Problem
from rv_sim_node.params.schema import build, spec
from rv_sim_node.params.yamlfile import read_yaml_file, require_mapping

POS = {"lo": 0.0, "lo_open": True}


@dataclass(frozen=True, kw_only=True)
class Rated:
    """Catalogue ratings."""

    torque_nm: float = spec(lo=0.0, lo_open=True, doc="rated output torque")
    output_speed_rad_s: float = spec(lo=0.0, lo_open=True, doc="rated output speed")
    ratio: float | None = spec(None, lo=1.0, doc="stated reduction ratio; must equal the ratio of the teeth")


@dataclass(frozen=True, kw_only=True)
class FirstStage:
    """Involute planetary first stage: sun (input) and 2-3 planets, each on a crankshaft."""

    z_sun: int = spec(lo=6, hi=200)
    z_planet: int = spec(lo=6, hi=400)
    n_planets: int = spec(lo=2, hi=3, doc="planets = crankshafts, 2 or 3")
    module_m: float = spec(lo=1e-4, hi=0.02)
    pressure_angle_rad: float = spec(lo=0.1, hi=0.8)
    face_width_m: float = spec(lo=1e-3, hi=0.2)
    addendum_coefficient: float = spec(1.0, lo=0.5, hi=1.5)
    contact_ratio: float | None = spec(None, lo=1.0, hi=2.0, hi_open=True,
                                       doc="transverse contact ratio; computed from the geometry when omitted")
    single_tooth_stiffness_n_m: float = spec(lo=0.0, lo_open=True, hi=1e11)
    double_tooth_stiffness_n_m: float = spec(lo=0.0, lo_open=True, hi=1e11)
    mesh_stiffness_harmonics: int = spec(5, lo=0, hi=50, doc="Fourier harmonics of k(t) (seed 001); 0 = mean only")
    mesh_damping_ratio: float = spec(0.03, lo=0.0, hi=1.0)
    backlash_m: float = spec(0.0, lo=0.0, hi=1e-3, doc="circumferential backlash on the base circle, total")
    static_te_amplitude_m: float = spec(0.0, lo=0.0, hi=1e-4, doc="static TE excitation amplitude at mesh frequency")
    sun_mass_kg: float = spec(lo=0.0, lo_open=True)
    sun_inertia_kg_m2: float = spec(lo=0.0, lo_open=True, doc="sun + input shaft")
    planet_mass_kg: float = spec(lo=0.0, lo_open=True)
    planet_inertia_kg_m2: float = spec(lo=0.0, lo_open=True)

    def check(self, path: str, problems: list[Problem]) -> None:
        if self.double_tooth_stiffness_n_m < self.single_tooth_stiffness_n_m:
            problems.append(Problem(f"{path}.double_tooth_stiffness_n_m", self.double_tooth_stiffness_n_m,
                                    "double-tooth stiffness must not be below the single-tooth stiffness"))


@dataclass(frozen=True, kw_only=True)
class CycloidStage:
    """Cycloid-pin second stage of an RV reducer."""

    TYPE_TAG = "cycloid"
    type: Literal["cycloid"] = "cycloid"
    z_cycloid: int = spec(lo=10, hi=200)
    z_pin: int = spec(lo=11, hi=201)
    eccentricity_m: float = spec(lo=1e-4, hi=0.02)
    pin_radius_m: float = spec(lo=2e-4, hi=0.05)
    pin_circle_radius_m: float = spec(lo=5e-3, hi=1.0)
    n_discs: int = spec(2, lo=1, hi=2)
    face_width_m: float = spec(lo=1e-3, hi=0.2, doc="disc thickness")
    youngs_modulus_pa: float = spec(2.06e11, lo=1e9, hi=1e12)
    poisson_ratio: float = spec(0.3, lo=0.0, hi=0.5, hi_open=True)
    pin_clearance_m: float = spec(0.0, lo=0.0, hi=1e-4, doc="profile modification / clearance per pin, along normal")
    pin_stiffness_scale: float = spec(1.0, lo=0.0, lo_open=True, hi=100.0,
                                      doc="factor on the Hertz per-pin stiffness (a calibration knob)")
    contact_exponent: float = spec(1.0, lo=1.0, hi=2.0, doc="F = k d^e + c d' (seed 002); 1 = linear")
    contact_damping_ratio: float = spec(0.03, lo=0.0, hi=1.0)
    disc_mass_kg: float = spec(lo=0.0, lo_open=True)
    disc_inertia_kg_m2: float = spec(lo=0.0, lo_open=True)

    @property
    def shortening_coefficient(self) -> float:
        """K1 = e * z_pin / R_p (seed 002 Table 1 gives 0.8125)."""
        return self.eccentricity_m * self.z_pin / self.pin_circle_radius_m

    def check(self, path: str, problems: list[Problem]) -> None:
        if self.z_pin - self.z_cycloid != 1:
            problems.append(Problem(f"{path}.z_pin", self.z_pin,
                                    f"z_pin - z_cycloid must be 1 for a cycloid stage (z_cycloid = {self.z_cycloid})"))
        k1 = self.shortening_coefficient
        if not 0.2 <= k1 < 1.0:
            problems.append(Problem(f"{path}.eccentricity_m", self.eccentricity_m,
                                    f"shortening coefficient e*z_pin/R_p = {k1:.3f} must be in [0.2, 1) "
                                    "(>= 1 gives a looped, undercut profile)"))
        if self.pin_radius_m >= math.pi * self.pin_circle_radius_m / self.z_pin:
            problems.append(Problem(f"{path}.pin_radius_m", self.pin_radius_m,
                                    "pins overlap: pin radius must be below half the pin pitch"))


@dataclass(frozen=True, kw_only=True)
class InvoluteSmallToothStage:
    """PRVT second stage (seed 000): beveloid (variable tooth thickness) gear z4 inside internal gear z5."""

    TYPE_TAG = "small_tooth_difference_involute"
    type: Literal["small_tooth_difference_involute"] = "small_tooth_difference_involute"
    z4: int = spec(lo=10, hi=400, doc="external beveloid gear on the cranks")
    z5: int = spec(lo=11, hi=401, doc="internal gear in the housing")
    module_m: float = spec(lo=1e-4, hi=0.02)
    pressure_angle_rad: float = spec(lo=0.1, hi=1.2, doc="working (engagement) pressure angle")
    cone_angle_rad: float = spec(0.0, lo=0.0, hi=0.3)
    face_width_m: float = spec(lo=1e-3, hi=0.2)
    contact_ratio: float = spec(lo=1.0, hi=8.0, doc="pairs in contact on average (multi-tooth contact allowed)")
    single_tooth_stiffness_n_m: float = spec(lo=0.0, lo_open=True, hi=1e11)
    double_tooth_stiffness_n_m: float = spec(lo=0.0, lo_open=True, hi=1e11)
    mesh_stiffness_harmonics: int = spec(5, lo=0, hi=50)
    mesh_damping_ratio: float = spec(0.03, lo=0.0, hi=1.0)
    disc_spring_stiffness_n_m: float = spec(lo=0.0, lo_open=True, doc="axial disc spring, seed 000: 4.5e6 N/m")
    backlash_m: float = spec(0.0, lo=0.0, hi=1e-3)
    eccentricity_m: float | None = spec(None, lo=1e-4, hi=0.02,
                                        doc="crank eccentricity = working centre distance; computed when omitted")
    disc_mass_kg: float = spec(lo=0.0, lo_open=True)
    disc_inertia_kg_m2: float = spec(lo=0.0, lo_open=True)
    n_discs: int = spec(2, lo=1, hi=2)

    @property
    def working_centre_distance_m(self) -> float:
        """a_w = m (z5 - z4)/2 * cos(20 deg) / cos(alpha_w) for a standard 20 deg rack."""
        if self.eccentricity_m is not None:
            return self.eccentricity_m
        return self.module_m * (self.z5 - self.z4) / 2.0 * math.cos(math.radians(20.0)) / math.cos(
            self.pressure_angle_rad)

    def check(self, path: str, problems: list[Problem]) -> None:
        if not 1 <= self.z5 - self.z4 <= 4:
            problems.append(Problem(f"{path}.z5", self.z5,
                                    f"z5 - z4 must be 1..4 for a small-tooth-difference stage (z4 = {self.z4})"))
        if self.double_tooth_stiffness_n_m < self.single_tooth_stiffness_n_m:
            problems.append(Problem(f"{path}.double_tooth_stiffness_n_m", self.double_tooth_stiffness_n_m,
                                    "double-tooth stiffness must not be below the single-tooth stiffness"))


@dataclass(frozen=True, kw_only=True)
class Cranks:
    """Crankshafts: their bearings in the carrier (support) and in the discs (crank bearings), and their torsion."""

    crank_circle_radius_m: float = spec(lo=1e-3, hi=1.0, doc="distribution circle of the cranks in the carrier")
    torsional_stiffness_nm_rad: float | None = spec(None, lo=0.0, lo_open=True,
                                                    doc="GJ/L; computed from the shaft when omitted (seed 002)")
    shear_modulus_pa: float = spec(8.4e10, lo=1e9, hi=5e11)
    shaft_diameter_m: float = spec(0.02, lo=1e-3, hi=0.3)
    shaft_length_m: float = spec(0.03, lo=1e-3, hi=1.0, doc="planet gear to eccentric")
    crank_bearing_stiffness_n_m: float = spec(lo=0.0, lo_open=True, hi=1e11, doc="radial, eccentric to disc")
    crank_bearing_clearance_m: float = spec(0.0, lo=0.0, hi=1e-4, doc="radial clearance")
    crank_bearing_damping_ratio: float = spec(0.03, lo=0.0, hi=1.0)
    support_bearing_stiffness_n_m: float = spec(lo=0.0, lo_open=True, hi=1e11, doc="radial, crank to carrier")
    support_bearing_damping_ratio: float = spec(0.03, lo=0.0, hi=1.0)
    torsion_damping_ratio: float = spec(0.02, lo=0.0, hi=1.0)
    crank_mass_kg: float = spec(lo=0.0, lo_open=True)
    crank_inertia_kg_m2: float = spec(lo=0.0, lo_open=True, doc="eccentric part, without the planet")

    @property
    def torsional_stiffness(self) -> float:
        """GJ/L with J = pi d^4 / 32 (seed 002), unless given."""
        if self.torsional_stiffness_nm_rad is not None:
            return self.torsional_stiffness_nm_rad
        j = math.pi * self.shaft_diameter_m ** 4 / 32.0
        return self.shear_modulus_pa * j / self.shaft_length_m


@dataclass(frozen=True, kw_only=True)
class Carrier:
    """Output carrier (support plates), with its main bearings in the housing."""

    mass_kg: float = spec(lo=0.0, lo_open=True)
    inertia_kg_m2: float = spec(lo=0.0, lo_open=True, doc="without the cranks' orbit, which is added")
    main_bearing_stiffness_n_m: float = spec(lo=0.0, lo_open=True, hi=1e11)
    main_bearing_damping_ratio: float = spec(0.03, lo=0.0, hi=1.0)
    sun_bearing_stiffness_n_m: float = spec(1e8, lo=0.0, lo_open=True, hi=1e11, doc="input shaft support, radial")


@dataclass(frozen=True, kw_only=True)
class Housing:
    """Reducer housing (pin ring / internal gear) on the rig's mount."""

    mass_kg: float = spec(lo=0.0, lo_open=True)
    inertia_kg_m2: float = spec(lo=0.0, lo_open=True)
    mount_stiffness_n_m: float = spec(5e8, lo=0.0, lo_open=True, hi=1e12)
    mount_torsional_stiffness_nm_rad: float = spec(5e7, lo=0.0, lo_open=True, hi=1e12)
    mount_damping_ratio: float = spec(0.05, lo=0.0, hi=1.0)
    accelerometer_radius_m: float = spec(0.1, lo=0.0, hi=2.0, doc="mounting point radius from the axis")
    thermal_capacity_j_per_k: float | None = spec(
        None, lo=1.0, hi=1e7, doc="heat capacity of the reducer with its lubricant (the rig's heat balance, "
                                  "rig.thermal): its parts' masses times their specific heats (steel ~460 J/(kg K)); "
                                  "with a lubricant's node, the case's alone; none: the case temperature is held")
    thermal_resistance_k_w: float | None = spec(
        None, lo=1e-3, hi=100.0, doc="thermal resistance from the case to the room, 1 / (h A) (K/W); given with "
                                     "thermal_capacity_j_per_k")
    lubricant_thermal_capacity_j_per_k: float | None = spec(
        None, lo=0.1, hi=1e6, doc="heat capacity of the lubricant's node (the oil and the bearings and gears it "
                                  "wets, where the friction's heat is made; ~1.9 kJ/(kg K) for a mineral oil), "
                                  "J/K; with lubricant_to_case_resistance_k_w the heat balance has two nodes and "
                                  "thermal_capacity_j_per_k is the case's alone; none: one node")
    lubricant_to_case_resistance_k_w: float | None = spec(
        None, lo=1e-5, hi=100.0, doc="thermal resistance from the lubricant's node to the case (K/W): the oil runs "
                                     "P times it warmer than the case at steady heat P; given with "
                                     "lubricant_thermal_capacity_j_per_k")

    @property
    def heat_balance(self) -> bool:
        """Whether the rig runs the case's heat balance (both thermal fields given)."""
        return self.thermal_capacity_j_per_k is not None and self.thermal_resistance_k_w is not None

    def check(self, path: str, problems: list[Problem]) -> None:
        case = (("thermal_capacity_j_per_k", self.thermal_capacity_j_per_k),
                ("thermal_resistance_k_w", self.thermal_resistance_k_w))
        lubricant = (("lubricant_thermal_capacity_j_per_k", self.lubricant_thermal_capacity_j_per_k),
                     ("lubricant_to_case_resistance_k_w", self.lubricant_to_case_resistance_k_w))
        for pair, what in ((case, "the heat balance takes both (C dT/dt = P - (T - T_room) / R)"),
                           (lubricant, "the lubricant's node takes both (C_l dT_l/dt = P - (T_l - T) / R_l)")):
            for (name, value), (other, other_value) in (pair, pair[::-1]):
                if value is None and other_value is not None:
                    problems.append(Problem(f"{path}.{name}", None,
                                            f"required with {path}.{other} = {other_value:g}: {what}"))
        if not self.heat_balance:
            for name, value in lubricant:
                if value is not None:
                    problems.append(Problem(f"{path}.{name}", value,
                                            f"needs the heat balance ({path}.thermal_capacity_j_per_k and "
                                            f"{path}.thermal_resistance_k_w): the lubricant's node is one of its two"))


@dataclass(frozen=True, kw_only=True)
class RigMechanics:
    """The rig's rotating parts around the reducer: drive rotor, load rotor and the couplings (torque flanges)."""

    drive_inertia_kg_m2: float = spec(2e-4, lo=0.0, lo_open=True)
    load_inertia_kg_m2: float = spec(0.5, lo=0.0, lo_open=True)
    input_coupling_stiffness_nm_rad: float = spec(2e4, lo=0.0, lo_open=True)
    output_coupling_stiffness_nm_rad: float = spec(1e6, lo=0.0, lo_open=True)
    coupling_damping_ratio: float = spec(0.05, lo=0.0, hi=1.0)


@dataclass(frozen=True, kw_only=True)
class BearingFriction:
    """One bearing group's friction moment, M = (drag_nm + coefficient * |F| * bore_diameter_m / 2) s(w / w_s):
    the rolling-bearing makers' constant-coefficient estimate (JTEKT/Koyo's "frictional coefficient (reference)",
    M = mu P d / 2, with mu by bearing type, e.g. 0.0020-0.0030 for needle roller and cage assemblies) plus an
    optional load-independent drag (seals, lubricant), acting against the rings' relative turning w; and, with
    viscous_factor_f0, the lubricant's speed-dependent moment M0(w) tanh(w / w_s) beside it (viscous_moment_law)."""

    coefficient: float = spec(0.0, lo=0.0, hi=0.05, doc="mu of M = mu F d / 2; rolling bearings 0.0008-0.0035")
    bore_diameter_m: float | None = spec(None, lo=1e-3, hi=2.0, doc="d of M = mu F d / 2; needed when mu > 0")
    drag_nm: float = spec(0.0, lo=0.0, hi=100.0, doc="load-independent friction moment per bearing")
    viscous_factor_f0: float = spec(0.0, lo=0.0, hi=30.0,
                                    doc="Palmgren's f0 of the lubricant's moment M0 = 1e-7 f0 (nu n)^(2/3) dm^3 "
                                        "[N.mm; mm2/s, rpm, mm], by bearing type and lubrication (needle roller "
                                        "bearings about 2-12); needs pitch_diameter_m and "
                                        "friction.lubricant_viscosity_m2_s")
    pitch_diameter_m: float | None = spec(None, lo=1e-3, hi=2.0, doc="dm of M0: the rolling elements' pitch "
                                                                    "circle; needed when f0 > 0")

    @property
    def active(self) -> bool:
        return self.coefficient > 0.0 or self.drag_nm > 0.0 or self.viscous_factor_f0 > 0.0

    @property
    def arm_m(self) -> float:
        """mu d / 2: the friction moment per newton of bearing force."""
        return self.coefficient * (self.bore_diameter_m or 0.0) / 2.0

    def viscous_moment_law(self, viscosity_m2_s: float) -> tuple[float, float]:
        """Palmgren's load-independent moment (A. Palmgren, Ball and Roller Bearing Engineering, 3rd ed., 1959; T. A.
        Harris and M. N. Kotzalas, Rolling Bearing Analysis, 5th ed., 2006, ch. 'Friction in rolling bearings'):
        M0 = 1e-7 f0 (nu n)^(2/3) dm^3 N.mm for nu n >= 2000 (nu in mm2/s, n in rpm, dm in mm), and 160e-7 f0 dm^3
        below (the same formula at nu n = 2000, to 0.8 %), the viscous drag of the lubricant the rolling elements
        work through. In SI: M0 = coeff * max(|w|, w_min)^(2/3) N.m, w the rings' relative speed in rad/s; returns
        (coeff, w_min). (0, 0) without f0."""
        if self.viscous_factor_f0 <= 0.0 or self.pitch_diameter_m is None:
            return 0.0, 0.0
        nu_rpm_per_rad_s = viscosity_m2_s * 1e6 * 30.0 / math.pi  # nu [mm2/s] times n [rpm] per rad/s of w
        coeff = 1e-10 * self.viscous_factor_f0 * (self.pitch_diameter_m * 1e3) ** 3 * nu_rpm_per_rad_s ** (2.0 / 3.0)
        return coeff, 2000.0 / nu_rpm_per_rad_s

    def check(self, path: str, problems: list[Problem]) -> None:
        if self.coefficient > 0.0 and self.bore_diameter_m is None:
            problems.append(Problem(f"{path}.bore_diameter_m", None,
                                    f"required with {path}.coefficient = {self.coefficient:g} (M = mu F d / 2)"))
        if self.viscous_factor_f0 > 0.0 and self.pitch_diameter_m is None:
            problems.append(Problem(f"{path}.pitch_diameter_m", None,
                                    f"required with {path}.viscous_factor_f0 = {self.viscous_factor_f0:g} "
                                    f"(M0 = 1e-7 f0 (nu n)^(2/3) dm^3)"))


@dataclass(frozen=True, kw_only=True)
class Friction:
    """Friction in the bearings, on the first stage's tooth flanks and at the cycloid pins (none by default: none of
    the seeds models friction). A flank pair in contact at a distance s from the pitch point along the line of action
    slides at s (w_sun + w_planet) (relative to the carrier), and its friction mu F tanh(v / v_s) acts across the line
    of action on the two gears' arms to the contact. A loaded cycloid pin slides past its disc at about
    (w_disc - w_housing) times the contact's distance from the pitch point (the disc turns about it), and its friction
    mu F tanh(v / v_s) acts along the profile's tangent at the contact. The bearing moment's sign follows, by default,
    s(x) = tanh(x) of the rings' relative speed over regularization_speed_rad_s: Coulomb's law, made smooth so
    that the implicit step can follow it through a reversal (below that speed it acts as a viscous torque, so a
    reducer at rest carries no friction moment: no stiction, and no friction width in a quasi-static loop).
    With presliding_angle_rad > 0 it follows Dahl's law instead (P. R. Dahl, "A solid friction model", Aerospace
    Corp. TOR-0158(3107-18)-1, 1968, from ball bearings' friction): s = z, dz/dphi = (1 - z sgn(dphi)) / phi_0 over
    the rings' relative turning phi. It is rate-independent: the moment reaches Coulomb's after a few phi_0 of
    turning at any speed, holds at rest (stiction), and a reversal first takes up presliding, which gives a
    quasi-static hysteresis loop its friction width. The static and modal solutions carry no friction either way."""

    crank_bearings: BearingFriction = spec(BearingFriction(), doc="eccentric to disc (needle roller and cage)")
    support_bearings: BearingFriction = spec(BearingFriction(),
                                             doc="crank to carrier (bending-torsional fidelity only)")
    main_bearings: BearingFriction = spec(BearingFriction(),
                                          doc="carrier to housing (bending-torsional fidelity only)")
    regularization_speed_rad_s: float = spec(1.0, lo=1e-3, hi=100.0,
                                             doc="relative speed at which the moment reaches tanh(1) = 76 %")
    presliding_angle_rad: float = spec(0.0, lo=0.0, hi=0.05,
                                       doc="Dahl's phi_0: the relative turning over which the bearings' moment "
                                           "builds up to 63 % of Coulomb's; 0: the tanh law")
    mesh_coefficient: float = spec(0.0, lo=0.0, hi=0.3, doc="Coulomb coefficient of the sun-planet tooth flanks' "
                                                             "sliding (lubricated steel 0.03-0.1)")
    mesh_regularization_speed_m_s: float = spec(0.02, lo=1e-4, hi=1.0,
                                                doc="sliding speed at which the flank friction reaches tanh(1)")
    pin_coefficient: float = spec(0.0, lo=0.0, hi=0.3, doc="Coulomb coefficient at the cycloid-pin contacts (a cycloid "
                                                            "stage only): the pins' sliding on the discs or in their "
                                                            "housing grooves")
    pin_regularization_speed_m_s: float = spec(0.005, lo=1e-4, hi=1.0,
                                               doc="sliding speed at which the pins' friction reaches tanh(1)")
    lubricant_viscosity_m2_s: float | None = spec(None, lo=1e-6, hi=1e-2,
                                                  doc="kinematic viscosity of the bearings' oil (a grease's base "
                                                      "oil) at the running temperature, for the bearing groups' "
                                                      "viscous_factor_f0: 1e-6 m2/s = 1 mm2/s (cSt)")
    lubricant_viscosity_40c_m2_s: float | None = spec(None, lo=2e-6, hi=1e-2,
                                                      doc="the oil's kinematic viscosity at 40 C (its ISO VG grade): "
                                                          "with the 100 C one and case_temperature_k, the viscosity "
                                                          "at that temperature by Walther's equation, in place of "
                                                          "lubricant_viscosity_m2_s")
    lubricant_viscosity_100c_m2_s: float | None = spec(None, lo=2e-6, hi=1e-2,
                                                       doc="the oil's kinematic viscosity at 100 C (below the 40 C "
                                                           "one)")
    case_temperature_k: float | None = spec(None, lo=celsius_to_kelvin(-40.0), hi=celsius_to_kelvin(150.0),
                                            doc="the housing's and its lubricant's temperature (a rig's case "
                                                "temperature, -40 to 150 C), where the viscosity follows it: held "
                                                "through the run, or the run's start with the rig's heat balance "
                                                "(housing.thermal_capacity_j_per_k)")
    BEARING_GROUPS: ClassVar[tuple[str, ...]] = ("crank_bearings", "support_bearings", "main_bearings")
    GROUPS: ClassVar[tuple[str, ...]] = BEARING_GROUPS + ("first_stage_meshes", "cycloid_pins")

    @property
    def active(self) -> bool:
        return (self.crank_bearings.active or self.support_bearings.active or self.main_bearings.active
                or self.mesh_coefficient > 0.0 or self.pin_coefficient > 0.0)

    @property
    def viscosity_m2_s(self) -> float | None:
        """The lubricant's kinematic viscosity in the run, m2/s: lubricant_viscosity_m2_s where given, else the
        40 C and 100 C viscosities' at case_temperature_k (walther_viscosity_m2_s), else None."""
        if self.lubricant_viscosity_m2_s is not None:
            return self.lubricant_viscosity_m2_s
        if None in (self.lubricant_viscosity_40c_m2_s, self.lubricant_viscosity_100c_m2_s, self.case_temperature_k):
            return None
        return walther_viscosity_m2_s(self.case_temperature_k, self.lubricant_viscosity_40c_m2_s,
                                      self.lubricant_viscosity_100c_m2_s)

    def check(self, path: str, problems: list[Problem]) -> None:
        nu40, nu100 = self.lubricant_viscosity_40c_m2_s, self.lubricant_viscosity_100c_m2_s
        pair = f"{path}.lubricant_viscosity_40c_m2_s and _100c_m2_s"
        if (nu40 is None) != (nu100 is None):
            name, given = ("100c", nu40) if nu100 is None else ("40c", nu100)
            problems.append(Problem(f"{path}.lubricant_viscosity_{name}_m2_s", None,
                                    f"required with the other temperature's viscosity ({given:g} m2/s): Walther's "
                                    f"equation takes the viscosities at 40 C and 100 C"))
        elif nu40 is not None and nu100 is not None:
            if nu100 >= nu40:
                problems.append(Problem(f"{path}.lubricant_viscosity_100c_m2_s", nu100,
                                        f"must be below the 40 C viscosity ({nu40:g} m2/s): an oil thins as it warms"))
            if self.lubricant_viscosity_m2_s is not None:
                problems.append(Problem(f"{path}.lubricant_viscosity_m2_s", self.lubricant_viscosity_m2_s,
                                        f"give either it (the viscosity in the run) or {pair} (the viscosity "
                                        f"at case_temperature_k), not both"))
            if self.case_temperature_k is None:
                problems.append(Problem(f"{path}.case_temperature_k", None,
                                        f"required with {pair}: the temperature whose viscosity the run takes"))
            elif nu100 < nu40 and (nu := self.viscosity_m2_s) is not None and nu > MAX_VISCOSITY_M2_S:
                problems.append(Problem(f"{path}.case_temperature_k", self.case_temperature_k,
                                        f"the oil's viscosity there would be {nu * 1e6:.3g} mm2/s, above "
                                        f"{MAX_VISCOSITY_M2_S * 1e6:g}: too thick to flow, about its pour point"))
        if self.lubricant_viscosity_m2_s is None and (nu40 is None or nu100 is None):
            for name in self.BEARING_GROUPS:
                f0 = getattr(self, name).viscous_factor_f0
                if f0 > 0.0:
                    problems.append(Problem(f"{path}.lubricant_viscosity_m2_s", None,
                                            f"required with {path}.{name}.viscous_factor_f0 = {f0:g} "
                                            f"(M0 = 1e-7 f0 (nu n)^(2/3) dm^3), or {pair} with "
                                            f"case_temperature_k"))
                    break


WALTHER_OFFSET_MM2_S = 0.7  # ASTM D341's constant for viscosities of 2 mm2/s and more
MAX_VISCOSITY_M2_S = 0.1  # 100,000 mm2/s: an oil this thick no longer flows (about its pour point)


def walther_viscosity_m2_s(temperature_k: float, viscosity_40c_m2_s: float, viscosity_100c_m2_s: float) -> float:
    """An oil's kinematic viscosity at temperature_k (K), m2/s, from its viscosities at 40 C and 100 C, by Walther's
    equation as ASTM D341 gives it: log10(log10(nu + 0.7)) = A - B log10(T), nu in mm2/s, T in K, the straight line
    through the two points on the standard's chart, used between and beyond them. The constant 0.7 holds for
    viscosities of 2 mm2/s and more (the fields' lower bound); the straight line, for mineral and most synthetic
    oils."""
    t40, t100 = celsius_to_kelvin(40.0), celsius_to_kelvin(100.0)
    y40 = math.log10(math.log10(viscosity_40c_m2_s * 1e6 + WALTHER_OFFSET_MM2_S))
    y100 = math.log10(math.log10(viscosity_100c_m2_s * 1e6 + WALTHER_OFFSET_MM2_S))
    b = (y40 - y100) / (math.log10(t100) - math.log10(t40))
    y = y40 - b * (math.log10(temperature_k) - math.log10(t40))
    return (10.0 ** (10.0 ** y) - WALTHER_OFFSET_MM2_S) * 1e-6


@dataclass(frozen=True, kw_only=True)
class MachiningErrors:
    """Machining errors (seed 000 section 4 names), applied to crank No. 1 and disc No. 1; SI units."""

    e_rep_m: float = spec(0.0, lo=-1e-3, hi=1e-3, doc="eccentric (crank distribution circle) radius error, crank 1")
    e_rec_m: float = spec(0.0, lo=-1e-3, hi=1e-3, doc="radius error of crank 1's bearing hole in the carrier")
    e_theta_ec_rad: float = spec(0.0, lo=-0.01, hi=0.01, doc="angle error of crank 1's bearing hole in the carrier")
    e_theta_eg_rad: float = spec(0.0, lo=-0.01, hi=0.01, doc="angle error of crank 1's bearing hole in disc 1")
    e_theta_ep_rad: float = spec(0.0, lo=-0.01, hi=0.01, doc="crank angle (eccentric phase) error, crank 1")
    eccentricity_error_m: float = spec(0.0, lo=-1e-3, hi=1e-3, doc="common eccentricity error of all cranks")
    pin_position_errors_m: list[float] = spec([], doc="radial position error per pin (empty = none)")


@dataclass(frozen=True, kw_only=True)
class Reducer:
    """A whole reducer description, as one preset file."""

    name: str
    source: str
    rated: Rated
    first_stage: FirstStage
    second_stage: CycloidStage | InvoluteSmallToothStage
    cranks: Cranks
    carrier: Carrier
    housing: Housing
    rig: RigMechanics = spec(RigMechanics())
    errors: MachiningErrors = spec(MachiningErrors())
    friction: Friction = spec(Friction())
    assumed: list[str] = spec([])
    notes: str = ""
    description: str = ""

    def check(self, path: str, problems: list[Problem]) -> None:
        from rv_sim_node.kinematics import reduction_ratio

        ratio = reduction_ratio(self)
        if self.rated.ratio is not None and abs(self.rated.ratio - ratio) > 1e-9 * ratio:
            problems.append(Problem("rated.ratio", self.rated.ratio,
                                    f"disagrees with the teeth: 1 + (z_planet/z_sun) * z_pin/(z_pin - z_cycloid) "
                                    f"= {ratio:.6g}"))
        fr = self.friction
        if (fr.case_temperature_k is not None and fr.lubricant_viscosity_40c_m2_s is None
                and fr.lubricant_viscosity_100c_m2_s is None and not self.housing.heat_balance):
            problems.append(Problem("friction.case_temperature_k", fr.case_temperature_k,
                                    "has no effect without friction.lubricant_viscosity_40c_m2_s and _100c_m2_s (the "
                                    "viscosity at 40 C and 100 C) or the rig's heat balance (housing."
                                    "thermal_capacity_j_per_k, whose run it starts)"))
        pins = self.second_stage.z_pin if isinstance(self.second_stage, CycloidStage) else self.second_stage.z5
        if self.friction.pin_coefficient > 0.0 and not isinstance(self.second_stage, CycloidStage):
            problems.append(Problem("friction.pin_coefficient", self.friction.pin_coefficient,
                                    "applies to a cycloid second stage only (this one is "
                                    f"{self.second_stage.type}); must be 0"))
        if self.errors.pin_position_errors_m and len(self.errors.pin_position_errors_m) != pins:
            problems.append(Problem("errors.pin_position_errors_m", len(self.errors.pin_position_errors_m),
                                    f"must list one error per pin ({pins}) or be empty"))


PRESET_PACKAGE = "rv_sim_node.presets"


def list_presets() -> list[str]:
    """Names of the presets shipped with the code."""
    return sorted(p.name[:-5] for p in resources.files(PRESET_PACKAGE).iterdir() if p.name.endswith(".yaml"))


def preset_path(name: str) -> Path:
    """Path of a shipped preset by name."""
    path = Path(str(resources.files(PRESET_PACKAGE).joinpath(f"{name}.yaml")))
    if not path.is_file():
        raise ParameterError(name, [Problem("preset", name, f"unknown preset; shipped: {', '.join(list_presets())}")])
    return path


def reducer_from_dict(data: object, source: str = "<dict>") -> Reducer:
    """Validate a parsed mapping into a Reducer, raising ParameterError with every problem found."""
    data = require_mapping(data, source)
    problems: list[Problem] = []
    reducer = build(Reducer, data, "", problems)
    if problems:
        raise ParameterError(source, problems)
    return reducer


def load_reducer(name_or_path: str | Path) -> Reducer:
    """Load a reducer from a shipped preset name or a YAML file path."""
    path = Path(name_or_path)
    if not (path.suffix in (".yaml", ".yml") or path.exists()):
        path = preset_path(str(name_or_path))
    return reducer_from_dict(read_yaml_file(path, "reducer"), str(path))
