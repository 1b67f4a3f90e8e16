"""Fixed-step stepping of an assembled model, in chunks, with imposed (held) DOFs and external loads.

The step is chosen from the model's highest eigenfrequency: h = 1 / (points_per_period * f), f = min(f_max,
resolve_hz). The scheme (Newmark average acceleration) is unconditionally stable, so modes above `resolve_hz` stay
bounded and undamped by the integrator, only their frequency is warped (period elongation); everything up to
`resolve_hz` is resolved with `points_per_period` steps per period. By default resolve_hz is the fidelity's band,
raised to the highest harmonic the meshes' stiffness series put in at the run's top input speed where that is
higher (stiffness_harmonics_hz). The step is then shortened so that an output sample period is a whole number of
steps.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rv_msgs_py.definitions import dynamic_torsional_stiffness_nm_per_rad, transmission_error_rad, twist_rad
from rv_msgs_py.files import written_whole
from rv_msgs_py.units import rpm_to_rad_s
from rv_sim_node.dynamics.assembly import Model
from rv_sim_node.dynamics.kernel import RING_FRICTION, forces_at, friction_tangent_into, iteration_matrix, newmark_chunk
from rv_sim_node.dynamics.linearize import fd_steps, forces, static_equilibrium
from rv_sim_node.dynamics.modal import modal_analysis
from rv_sim_node.dynamics.outputs import (ANGLE_SUFFIXES, ElementOutputs, dahl_rows, element_outputs,
                                          friction_power_by_group_w, friction_power_w)
from rv_sim_node.params import ParameterError, Problem
from rv_sim_node.params.schema import check_fields, range_problems, spec

# Highest frequency the step resolves, per fidelity: the torsional model carries TE, torque and stiffness content
# (mesh harmonics up to ~2 kHz at rated speeds); the bending-torsional model also drives the housing accelerometer.
DEFAULT_RESOLVE_HZ = {"torsional": 2000.0, "bending_torsional": 5000.0}
DEFAULT_POINTS_PER_PERIOD = 10.0
# How often the iteration matrix (without the meshes and the discs' contacts) and the rank directions are
# re-linearized, in degrees of crank rotation, and at most how long apart. Torsional: the crank bearings' geometry
# drifts slowly out of the matrix taken at the start, but it does (1.21 iterations per step over 1 s of seed002_rv
# without a refresh; 1.03 with one every 60 degrees, whose cost is then ~0.01 us per step).
DEFAULT_REFRESH_DEG = {"torsional": 60.0, "bending_torsional": 60.0}
MAX_REFRESH_PERIOD_S = {"torsional": 0.02, "bending_torsional": 0.02}
# Bending-torsional: the eccentrics turn the crank bearings' load paths in the ground frame, so that S goes stale
# within degrees of crank rotation (seed002_rv: 1.31 iterations per step refreshing all of S every 6 degrees, 1.43
# every 7 (2 ms), 5.7 over the first 30 ms with only the 60-degree refresh above). What turns fast is confined to the
# cranks' rows and columns: every SPIN_REFRESH_DEG, only those are re-linearized and S^-1 follows from the last full
# refresh's by a rank-2-per-crank update (kernel._spin_update: 2 force evaluations of the bearings and springs and ~1
# us of algebra, where the full refresh takes 24 evaluations and a 24 x 24 inverse). Every 3 degrees (42 steps): 1.10
# iterations per step, 1.17 us per step instead of 1.42 (2 degrees: 1.08, 1.22 us; 4: 1.12, 1.17 us; 5: 1.19). At most
# MAX_SPIN_PERIOD_S apart (a rig that starts at rest). None: no spin updates (torsional: 10 degrees cost 15 % and
# saved no iterations).
DEFAULT_SPIN_REFRESH_DEG = {"torsional": None, "bending_torsional": 3.0}
MAX_SPIN_PERIOD_S = 1e-3
# Convergence tolerance of each step's Newton iteration: the estimated error left in any coordinate (rad or m).
# What sets it is the clearance contacts, not the accuracy of smooth running (seed002_rv's TE against solve_ivp is
# the same from 1e-11 to 1e-9): on rv40e_class's 8 s hysteresis program, a step left with a few 1e-10 rad of error
# where a disc crosses its pin clearance kicks the next ones into a contact-set cycle the iteration cannot leave
# (tol 2e-10: 16000-33000 of 160000 steps unconverged, lost motion 0.39 instead of 0.450 arcmin). Up to 1e-10 the
# program gives the same figures to 1e-5 with 2-4 steps unconverged; 5e-11 keeps a margin of 4. A model none of whose
# contacts can open or close (Tables.contacts_smooth) has no such cycle and takes 5e-10, 10 times below where its TE
# starts to move: seed002_rv then needs 1.19 instead of 1.42 iterations per step.
TOL_Q_WITH_CLEARANCES = 5e-11
TOL_Q_SMOOTH = 5e-10


MEMORY_SHARE = 0.5  # the most of the memory available that a steady run's recorded samples may take


def available_memory_bytes() -> int | None:
    """The memory available to a new allocation (Linux: /proc/meminfo's MemAvailable), bytes; None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def recorded_bytes(model: Model, samples: int) -> int:
    """What `samples` recorded states of a steady run take, bytes: q, v, a (twice while the chunks are joined),
    the internal forces, every element's three figures and a few series more (TE, twist, stiffness, time)."""
    elements = len(model.springs) + len(model.bearings) + len(model.meshes) + len(model.rings)
    return 8 * samples * (7 * model.n + 3 * elements + 8)


# The integrator's settings: their ranges (spec metadata, for range_problems; None, where allowed, takes the default)
SETTING_RULES: dict[str, dict] = {
    "resolve_hz": {"lo": 0.0, "lo_open": True, "note": " Hz (or none: the fidelity's default)"},
    "points_per_period": {"lo": 2.0},
    "h_s": {"lo": 0.0, "lo_open": True, "note": " s (or none: from the eigenfrequencies)"},
    "tol_q": {"lo": 0.0, "lo_open": True, "note": " rad or m (or none: the default)"},
    "f_max_hz": {"lo": 0.0, "lo_open": True, "note": " Hz (or none: from the modes)"},
    "refresh_deg": {"lo": 0.0, "lo_open": True, "note": " deg (or none: the default)"},
    "spin_refresh_deg": {"lo": 0.0, "note": " deg (or none: the default; 0: no spin updates)"},
    "output_period_s": {"lo": 0.0, "lo_open": True, "note": " s"},
}


def kernel_cache_note() -> str:
    """For a process about to build its first model: what a cold kernel cache costs, and where the cache lives."""
    where = os.environ.get("NUMBA_CACHE_DIR") or "numba's default cache directory"
    return (f"the first run after an install or an upgrade compiles the dynamics kernel (1-3 min on a 2-core host); "
            f"later runs load it from {where}")


PREPARING_HEARTBEAT_S = 30.0  # how often a long model preparation (a cold kernel compile) says it is still going


class PreparingHeartbeat:
    """While a model is being prepared (the kernel compiled or loaded, the first steps taken), calls report(elapsed_s)
    every `every_s` seconds from a daemon thread, so that a cold compile (minutes) is not minutes of silence; a warm
    preparation (about a second) reports nothing. report None: nothing to report, no thread (a quiet run). A context
    manager; stop() ends it early (idempotent)."""

    def __init__(self, report: Callable[[float], None] | None, every_s: float | None = None) -> None:
        import threading

        self._report = report
        self._every_s = PREPARING_HEARTBEAT_S if every_s is None else every_s
        self._stopped = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._beat, name="preparing-heartbeat", daemon=True)

    def _beat(self) -> None:
        assert self._report is not None  # started only with one
        while not self._stopped.wait(self._every_s):
            self._report(time.monotonic() - self._t0)

    def start(self) -> PreparingHeartbeat:
        self._t0 = time.monotonic()
        if self._report is not None:
            self._thread.start()
        return self

    def stop(self) -> None:
        import threading

        self._stopped.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join()

    def __enter__(self) -> PreparingHeartbeat:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def still_preparing_note(elapsed_s: float) -> str:
    """The heartbeat's line: how long the preparation has taken so far."""
    return (f"still preparing the model after {elapsed_s:.0f} s (the first run after an install compiles the dynamics "
            f"kernel)")


def default_tol_q(model: Model) -> float:
    """The Newton tolerance for `model` (rad or m): TOL_Q_SMOOTH when no contact can open or close, else
    TOL_Q_WITH_CLEARANCES."""
    return TOL_Q_SMOOTH if model.tables.contacts_smooth else TOL_Q_WITH_CLEARANCES


@dataclass(frozen=True)
class StepPlan:
    """How the step was chosen: resolved_hz = min(highest eigenfrequency, the band), the band being resolve_hz as
    given, or the fidelity's raised to stiffness_harmonics_hz (the highest stiffness harmonic at the run's top input
    speed; 0: not known)."""

    h_s: float
    highest_eigenfrequency_hz: float
    resolved_hz: float
    points_per_period: float
    stiffness_harmonics_hz: float = 0.0


def stiffness_harmonics_hz(model: Model, input_rpm: float) -> float:
    """The highest harmonic (Hz) of the stiffness series the model's meshes carry at input speed input_rpm, in
    rigid-body rotation: a first-stage mesh's n harmonics of its mesh frequency (z_sun times the sun's speed
    relative to the carrier; its static TE, if any, at the fundamental), a PRVT internal mesh's of its own (z_disc
    times the crank's speed relative to the disc); 0 if none varies. The cycloid stages' pins carry no series
    (their loaded set is tabulated over the pin pitch). seed000_prvt at 1215 rpm: 5 x 780 Hz = 3.9 kHz, above the
    torsional band (2 kHz), next to its 3.82 kHz mode; the other presets' are 5 x 320-360 Hz, inside it."""
    t = model.tables
    w = model.rigid_velocity * rpm_to_rad_s(input_rpm)  # rad/s of each DOF in rigid rotation
    top = 0.0
    for n in range(t.mesh_i.shape[0]):
        sun, carrier = t.mesh_i[n, 0], t.mesh_i[n, 2]
        rate = abs(t.mesh_f[n, 4] * (w[sun] - w[carrier]))  # the mesh phase's rate, rad/s
        harmonics = max(t.mesh_f[n, 11], 1.0 if t.mesh_f[n, 9] != 0.0 else 0.0)  # a static TE: the fundamental
        top = max(top, harmonics * rate / (2.0 * math.pi))
    for n in range(t.ring_i.shape[0]):
        if t.ring_i[n, 0] == 1:  # PRVT internal mesh: phase z_disc (psi - theta_disc), psi following the crank
            rate = abs(t.ring_f[n, 2] * (w[t.ring_i[n, 5]] - w[t.ring_i[n, 1]]))
            top = max(top, t.ring_f[n, 16] * rate / (2.0 * math.pi))
    return float(top)


def plan_step(model: Model, output_period_s: float, resolve_hz: float | None = None,
              points_per_period: float = DEFAULT_POINTS_PER_PERIOD, f_max_hz: float | None = None,
              input_rpm: float | None = None) -> StepPlan:
    """Choose h from the highest eigenfrequency (at rated load), aligned to the output period. input_rpm: the run's
    top input speed (either way), whose stiffness harmonics the default band is raised to (not with resolve_hz
    given): at the fidelity's band alone, seed000_prvt's torsional TE at 1215 rpm was 23 % of its peak-to-peak off
    a 20 times finer step's, with 1.85 Newton iterations per step (the harmonics are poorly predicted); at its
    3.9 kHz 7 % with 1.06."""
    problems = range_problems({"resolve_hz": resolve_hz, "points_per_period": points_per_period,
                               "f_max_hz": f_max_hz, "output_period_s": output_period_s}, SETTING_RULES)
    if input_rpm is not None and not math.isfinite(input_rpm):
        problems.append(Problem("input_rpm", input_rpm, "must be a finite speed, rpm (or none: not known)"))
    if problems:
        raise ParameterError("step plan", problems)
    if f_max_hz is None:
        f_max_hz = max(modal_analysis(model).frequencies_hz())
    harmonics = stiffness_harmonics_hz(model, input_rpm) if input_rpm is not None else 0.0
    if resolve_hz is None:
        resolve_hz = max(DEFAULT_RESOLVE_HZ[model.fidelity.value], harmonics)
    f_res = min(f_max_hz, resolve_hz)
    h = 1.0 / (points_per_period * f_res)
    n_sub = max(1, math.ceil(output_period_s / h - 1e-9))
    return StepPlan(output_period_s / n_sub, f_max_hz, f_res, points_per_period, harmonics)


@dataclass
class RunResult:
    """Recorded samples of a run: coordinates, velocities and accelerations per sample; the internal forces (`f`,
    whose entries at held DOFs are the reactions) are evaluated at the recorded states when first asked for."""

    model: Model
    t_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    plan: StepPlan
    stats: dict = field(default_factory=dict)
    dahl_z: np.ndarray | None = None  # (samples, bearings): the Dahl friction states (kernel._dahl_z), if any
    _f: np.ndarray | None = field(default=None, repr=False)
    _elements: ElementOutputs | None = field(default=None, repr=False)
    _friction: dict[str, np.ndarray] | None = field(default=None, repr=False)
    _friction_total: np.ndarray | None = field(default=None, repr=False)

    @property
    def f(self) -> np.ndarray:
        """Internal generalized forces (N or Nm) at each recorded state."""
        if self._f is None:
            self._f = np.empty_like(self.q)
            forces_at(np.ascontiguousarray(self.q), np.ascontiguousarray(self.v), dahl_rows(self.model, self.dahl_z),
                      self._f, *self.model.tables.as_tuple())
        return self._f

    @property
    def elements(self) -> ElementOutputs:
        """Every element's deformation, force and extra figure at each recorded state (see outputs.ElementOutputs)."""
        if self._elements is None:
            self._elements = element_outputs(self.model, self.q, self.v, self.dahl_z)
        return self._elements

    def coord(self, name: str) -> np.ndarray:
        return self.q[:, self.model.dof(name)]

    @property
    def theta_in_rad(self) -> np.ndarray:
        """Input shaft (sun) angle."""
        return self.q[:, self.model.sun]

    @property
    def theta_out_rad(self) -> np.ndarray:
        """Output (carrier) angle."""
        return self.q[:, self.model.carrier]

    @property
    def twist_rad(self) -> np.ndarray:
        return twist_rad(self.theta_in_rad, self.theta_out_rad, self.model.ratio)

    @property
    def te_rad(self) -> np.ndarray:
        return transmission_error_rad(self.theta_in_rad, self.theta_out_rad, self.model.ratio)

    def spring_torque_nm(self, name: str) -> np.ndarray:
        return self.model.springs[self.model.spring_index(name)].force(self.q, self.v)

    @property
    def torque_in_nm(self) -> np.ndarray:
        """Torque through the input flange (drive -> input shaft)."""
        return self.spring_torque_nm("input_coupling")

    @property
    def torque_out_nm(self) -> np.ndarray:
        """Torque through the output flange (carrier -> load), positive when the load brakes."""
        return self.spring_torque_nm("output_coupling")

    @property
    def housing_torque_nm(self) -> np.ndarray:
        """Torque the mount applies to hold the housing (= the reducer's reaction, T_out - T_in when lossless)."""
        i_h = self.model.dof("housing.theta")
        if i_h in self.model.held:
            return -self.f[:, i_h]
        return -self.spring_torque_nm("housing_mount_torsion")

    @property
    def dynamic_stiffness_nm_per_rad(self) -> np.ndarray:
        """Seed 000 eq. (8) with the output flange torque."""
        return dynamic_torsional_stiffness_nm_per_rad(self.torque_out_nm, self.theta_in_rad, self.theta_out_rad,
                                                      self.model.ratio)

    @property
    def friction_power_by_group_w(self) -> dict[str, np.ndarray]:
        """The heat each friction group makes at each sample, W (outputs.friction_power_by_group_w; no entry for a
        group without friction)."""
        if self._friction is None:
            self._friction = friction_power_by_group_w(self.model, self.q, self.v, self.dahl_z)
        return self._friction

    @property
    def friction_power_w(self) -> np.ndarray:
        """The heat the friction makes at each sample, W (0 without friction: params.Friction;
        outputs.friction_power_w)."""
        if self._friction_total is None:
            self._friction_total = friction_power_w(self.model, self.q, self.v, self.dahl_z)
        return self._friction_total

    def series(self) -> dict[str, np.ndarray]:
        """The derived per-sample series that both writers carry (SI units, named with them)."""
        return {"theta_in_rad": self.theta_in_rad, "theta_out_rad": self.theta_out_rad, "twist_rad": self.twist_rad,
                "te_rad": self.te_rad, "torque_in_nm": self.torque_in_nm, "torque_out_nm": self.torque_out_nm,
                "housing_torque_nm": self.housing_torque_nm,
                "dynamic_stiffness_nm_per_rad": self.dynamic_stiffness_nm_per_rad,
                "friction_power_w": self.friction_power_w}

    def to_npz(self, path: str, extra: dict | None = None) -> None:
        """Write the time series (SI units) and the channel names to an .npz file (whole or not at all)."""
        with written_whole(path) as temp:
            np.savez_compressed(
                temp, t_s=self.t_s, q=self.q, v=self.v, a=self.a, f=self.f, dof_names=np.array(self.model.dof_names),
                ratio=self.model.ratio, preset=self.model.reducer.name, fidelity=self.model.fidelity.value,
                **self.series(), h_s=self.plan.h_s, element_names=np.array(self.elements.names),
                element_kinds=np.array(self.elements.kinds), element_deformation=self.elements.deformation,
                element_force=self.elements.force, element_extra=self.elements.extra, **self._dahl_arrays(),
                **(extra or {}))

    def _dahl_arrays(self) -> dict[str, np.ndarray]:
        """The Dahl friction states of the run's Dahl bearings (none without): dahl_z (samples, bearings) and their
        names, dahl_bearings."""
        rows = [n for n, b in enumerate(self.model.bearings) if b.friction_presliding_rad > 0.0]
        if self.dahl_z is None or not rows:
            return {}
        return {"dahl_z": self.dahl_z[:, rows], "dahl_bearings": np.array([self.model.bearings[n].name for n in rows])}

    def to_parquet(self, path: str, extra: dict | None = None) -> None:
        """Write the time series to a Parquet file as one table of one row per sample, for pandas or polars:
        t_s, the derived series (`series`), then per DOF q[name], v[name], a[name], f[name] (its internal
        generalized force; the reaction at a held DOF) and per element deformation[name], force[name], extra[name]
        (none for springs, whose extra is always 0), and dahl_z[name] per Dahl bearing (params.Friction). Each
        column's unit (and for elements what it is) is in its field metadata ("unit", "what"); the run (preset,
        fidelity, ratio, h_s, and `extra`) is in the schema metadata under "rv_rig", as JSON."""
        import json

        import pyarrow as pa
        import pyarrow.parquet as pq

        cols: dict[str, tuple[np.ndarray, str, str]] = {"t_s": (self.t_s, "s", "sample time")}
        for name, x in self.series().items():
            cols[name] = (x, _unit_of_series(name), "")
        for i, dof in enumerate(self.model.dof_names):
            angle = dof.endswith(ANGLE_SUFFIXES)
            units = ("rad", "rad/s", "rad/s^2", "N.m") if angle else ("m", "m/s", "m/s^2", "N")
            whats = ("coordinate", "velocity", "acceleration", "internal generalized force (reaction where held)")
            for key, arr, unit, what in zip("qvaf", (self.q, self.v, self.a, self.f), units, whats):
                cols[f"{key}[{dof}]"] = (arr[:, i], unit, what)
        el = self.elements
        for j, name in enumerate(el.names):
            parts = zip(("deformation", "force", "extra"), (el.deformation, el.force, el.extra), el.units(name),
                        el.describe(name))
            for key, arr, unit, what in parts:
                if key == "extra" and el.kinds[j] == "spring":
                    continue
                cols[f"{key}[{name}]"] = (arr[:, j], unit, what)
        dahl = self._dahl_arrays()
        for j, name in enumerate(dahl.get("dahl_bearings", [])):
            cols[f"dahl_z[{name}]"] = (dahl["dahl_z"][:, j], "", "Dahl friction state z, the moment over Coulomb's")
        fields = [pa.field(k, pa.float64(), metadata={"unit": u, "what": w}) for k, (_, u, w) in cols.items()]
        run = {"preset": self.model.reducer.name, "fidelity": self.model.fidelity.value, "ratio": self.model.ratio,
               "h_s": self.plan.h_s, **(extra or {})}
        schema = pa.schema(fields, metadata={"rv_rig": json.dumps(run)})
        table = pa.table([np.ascontiguousarray(x, dtype=float) for x, _, _ in cols.values()], schema=schema)
        with written_whole(path) as temp:
            pq.write_table(table, temp, compression="zstd")


def _unit_of_series(name: str) -> str:
    """The unit a series' name ends in: _rad, _nm, _nm_per_rad, _w."""
    for suffix, unit in (("_nm_per_rad", "N.m/rad"), ("_nm", "N.m"), ("_rad", "rad"), ("_w", "W")):
        if name.endswith(suffix):
            return unit
    raise ValueError(f"series {name!r}: no unit suffix")


HeldFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


class SimulationDiverged(RuntimeError):
    """The state stopped being finite during a chunk (a non-finite input, or a model driven beyond what its contacts
    can carry). The kernel computes with IEEE semantics (a division by zero gives inf, not an exception), so this
    check after every chunk is where such a run stops."""


NO_CONTROL = np.array([0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0])


class Stepper:
    """State (q, v, a, t) of a model advanced in chunks by the compiled kernel.

    held: DOFs whose motion is imposed each step by `held_fn(t_end_of_steps) -> (q, v, a)` arrays of shape
    (n_steps, len(held)); ext_fn(t) -> (n_steps, n) external generalized forces, or (1, n): constant.
    """

    def __init__(self, model: Model, h_s: float, q0: np.ndarray, v0: np.ndarray, held: list[int],
                 tol_q: float | None = None, max_iter: int = 40, refresh_deg: float | None = None,
                 spin_refresh_deg: float | None = None):
        self.model = model
        self.h = float(h_s)
        self.q = np.array(q0, float)
        self.v = np.array(v0, float)
        self.t = 0.0
        self.step_count = 0
        self.held = np.array(sorted(set(held)), dtype=np.int64)
        self.free = np.array([i for i in range(model.n) if i not in set(held)], dtype=np.int64)
        self.tol_q = default_tol_q(model) if tol_q is None else tol_q
        self.max_iter = max_iter
        self.stats = {"iterations": 0, "worst_iterations": 0, "unconverged_steps": 0}
        self.fd_step = fd_steps(model)
        # the iteration matrix's tables: clearances closed, and the Dahl bearings holding the run's states, which the
        # kernel copies in at each refresh, so that its tangent has the moment's change with the bearing force
        # (kernel._bearing_friction: brg_f[n, 6] < 0; see docs/model.md)
        self.ref_tables = model.tables.closed()
        self.ref_tables.brg_f[:, 6] = np.where(model.tables.brg_f[:, 6] > 0.0, -1.0, 0.0)
        # the run's own tables: those of the model, with the Dahl bearings' friction states (if any) starting here
        self.tables = model.tables.with_dahl_history(self.q, self.v)
        self.n_dahl_states = self.tables.n_dahl_states  # recorded per step (fixed by the model: asked once)
        # The meshes and the rings stay out of S: their stiffness and damping enter as exact rank terms (see
        # kernel.newmark_chunk). S and the rank directions are refreshed every refresh_deg of crank rotation (with
        # spin updates every spin_refresh_deg in between: DEFAULT_SPIN_REFRESH_DEG), at the
        # speed at the start (DEFAULT_REFRESH_DEG, MAX_REFRESH_PERIOD_S).
        fid = model.fidelity.value
        deg = DEFAULT_REFRESH_DEG[fid] if refresh_deg is None else refresh_deg
        w_crank = abs(self.v[model.dof("crank1.theta")])

        def steps_per(deg_: float, max_period_s: float) -> int:
            """Steps for the cranks to turn deg_ at w_crank, at most max_period_s (a rig that starts at rest)."""
            period = min(max_period_s, math.radians(deg_) / w_crank) if w_crank > 0 else max_period_s
            return max(1, int(period / self.h))

        self.refresh_every = steps_per(deg, MAX_REFRESH_PERIOD_S[fid])
        spin_deg = DEFAULT_SPIN_REFRESH_DEG[fid] if spin_refresh_deg is None else spin_refresh_deg
        self.spin_every = 0  # steps between spin updates (0: none)
        if spin_deg is not None and spin_deg > 0.0:
            spin_every = steps_per(spin_deg, MAX_SPIN_PERIOD_S)
            self.spin_every = spin_every if spin_every < self.refresh_every else 0
        self.refresh_state = np.zeros(2, dtype=np.int64)  # steps since the last refresh, spin update (across chunks)
        self._set_iteration_matrix()
        f, _ = forces(model, self.q, self.v)
        self.a = np.zeros(model.n)
        self.a[self.free] = f[self.free] / model.mass[self.free]

    def set_lubricant_viscosity(self, viscosity_m2_s: float) -> None:
        """The bearings' lubricant moment from now on at viscosity_m2_s (the rig's heat balance as the case warms:
        Model.set_lubricant_viscosity), in the run's tables and the iteration matrix's (which takes it at its next
        refresh; the moment is a small part of the tangent)."""
        if self.tables is self.model.tables:  # without Dahl bearings the run shares the model's: take its own
            self.tables = dataclasses.replace(self.tables, brg_f=self.tables.brg_f.copy())
        for tables in (self.tables, self.ref_tables):
            self.model.set_lubricant_viscosity(tables.brg_f, viscosity_m2_s)

    def set_initial_acceleration(self, ext: np.ndarray) -> None:
        f, _ = forces(self.model, self.q, self.v)
        self.a[self.free] = (f + ext)[self.free] / self.model.mass[self.free]

    def set_held(self, held: list[int]) -> None:
        """Change which DOFs are imposed (e.g. lock or release the input); rebuilds the iteration matrix."""
        held_set = set(held)
        if held_set == set(self.held.tolist()):
            return
        self.held = np.array(sorted(held_set), dtype=np.int64)
        self.free = np.array([i for i in range(self.model.n) if i not in held_set], dtype=np.int64)
        self._set_iteration_matrix()
        self.refresh_state[:] = 0
        self.a[self.held] = 0.0

    def _set_iteration_matrix(self) -> None:
        """S^-1 without the meshes and the rings (see kernel.newmark_chunk), bearing clearances closed, with the
        base of the spin updates: a copy of it and S's columns at the cranks (`spin`: their positions in free)."""
        t = self.ref_tables
        t.brg_f[:, 7] = self.tables.brg_f[:, 7]  # the Dahl states at the state it linearizes about
        tabs = dataclasses.replace(t, mesh_i=t.mesh_i[:0], mesh_f=t.mesh_f[:0], ring_i=t.ring_i[:0],
                                   ring_f=t.ring_f[:0])
        s_mat, self.s_inv = iteration_matrix(self.q, self.v, self.h, self.free, self.model.mass, self.fd_step,
                                             *tabs.as_tuple())
        if np.any(self.tables.ring_f[:, RING_FRICTION] > 0.0):
            # the pins' friction's tangent, which the rank update cannot hold (kernel._add_friction_tangent)
            friction_tangent_into(self.q, self.v, self.h, self.free, s_mat, *self.tables.as_tuple())
            # in Fortran order, as iteration_matrix's own inverse is: numpy's C-ordered one would be another type to
            # newmark_chunk, which numba then compiles a second time (2.5 min on a cold cache)
            self.s_inv = np.asfortranarray(np.linalg.inv(s_mat))
        free = self.free.tolist()
        cranks = [self.model.dof(n) for n in self.model.dof_names if n.startswith("crank") and n.endswith(".theta")]
        self.spin = np.array([free.index(d) for d in cranks if d in free], dtype=np.int64)
        self.s_inv_base = self.s_inv.copy()
        self.spin_base = np.ascontiguousarray(s_mat[:, self.spin].T)

    def advance(self, n_steps: int, held_fn: HeldFn, ext_fn: Callable[[np.ndarray], np.ndarray],
                record_every: int = 1, ctrl: np.ndarray | None = None, ctrl_sp: np.ndarray | None = None
                ) -> tuple[np.ndarray, ...]:
        """Advance n_steps; returns (t, q, v, a, u, z) of every record_every-th step (u: drive motor torque and
        load brake torque; z: every bearing's Dahl friction state where any bearing has one, else no columns).
        ext_fn(t_end) gives one row of external forces per step, or one row for all (a constant load: no per-step
        copy). ctrl / ctrl_sp: the rig's controllers (see kernel.newmark_chunk); none by
        default."""
        t_end = self.t + self.h * np.arange(1, n_steps + 1)
        hq, hv, ha = held_fn(t_end)
        ext = np.ascontiguousarray(ext_fn(t_end), dtype=float)
        if ext.ndim != 2 or ext.shape[0] not in (1, n_steps) or ext.shape[1] != self.model.n:
            raise ValueError(f"external forces: shape {ext.shape}, expected ({n_steps} or 1, {self.model.n})")
        n_rec = n_steps // record_every
        rec = np.empty((3, n_rec, self.model.n))  # q, v, a: one allocation (a control period's call is short)
        rec_u = np.empty((n_rec, 2 + self.n_dahl_states))
        if ctrl is None:
            ctrl = NO_CONTROL.copy()
        if ctrl_sp is None:
            ctrl_sp = np.zeros((1, 2))
        it, worst, unconv = newmark_chunk(
            self.q, self.v, self.a, self.h, n_steps, self.free, self.s_inv, self.model.mass, self.held,
            np.ascontiguousarray(hq), np.ascontiguousarray(hv), np.ascontiguousarray(ha), ext, self.tol_q,
            self.max_iter, self.refresh_every, self.refresh_state, self.spin, self.spin_every, self.s_inv_base,
            self.spin_base, self.fd_step, ctrl, np.ascontiguousarray(ctrl_sp),
            record_every, rec[0], rec[1], rec[2], rec_u, self.ref_tables.brg_f, *self.tables.as_tuple())
        self.stats["iterations"] += int(it)
        self.stats["worst_iterations"] = max(self.stats["worst_iterations"], int(worst))
        self.stats["unconverged_steps"] += int(unconv)
        t_start = self.t
        self.step_count += n_steps
        self.t = self.step_count * self.h
        # one reduction first (a finite sum has no NaN or inf in it), the exact test only when it is not
        if not math.isfinite(self.q.sum() + self.v.sum()) and not (np.all(np.isfinite(self.q))
                                                                    and np.all(np.isfinite(self.v))):
            bad = [self.model.dof_names[i] for i in np.flatnonzero(~(np.isfinite(self.q) & np.isfinite(self.v)))]
            raise SimulationDiverged(
                f"{self.model.reducer.name} ({self.model.fidelity.value}): the state became non-finite between "
                f"t = {t_start:.6f} s and {self.t:.6f} s (DOFs {', '.join(bad)}); check the inputs (external loads, "
                f"commands) and the parameters")
        return (t_end[record_every - 1::record_every][:n_rec], rec[0], rec[1], rec[2], rec_u[:, :2], rec_u[:, 2:])


@dataclass(frozen=True)
class SteadyCase:
    """A constant-speed, constant-load run: the input turns at input_rpm (imposed), the load brakes with load_nm.
    Checked on construction: a non-finite or out-of-range value raises ParameterError naming the field."""

    input_rpm: float = spec(doc="imposed input speed, rpm (negative: the other way)")
    load_nm: float = spec(doc="braking load at the output, N.m (positive brakes)")
    duration_s: float = spec(lo=0.0, lo_open=True, doc="simulated time, s")
    output_rate_hz: float = spec(10000.0, lo=0.0, hi=1e6, lo_open=True, doc="recorded samples per second")

    def __post_init__(self) -> None:
        check_fields(self, "steady case")


class Simulator:
    """Runs cases on a model: picks the step, finds the initial state, steps in chunks, collects the samples."""

    def __init__(self, model: Model, resolve_hz: float | None = None,
                 points_per_period: float = DEFAULT_POINTS_PER_PERIOD, h_s: float | None = None,
                 tol_q: float | None = None, f_max_hz: float | None = None,
                 refresh_deg: float | None = None, spin_refresh_deg: float | None = None):
        problems = range_problems({"resolve_hz": resolve_hz, "points_per_period": points_per_period, "h_s": h_s,
                                   "tol_q": tol_q, "f_max_hz": f_max_hz, "refresh_deg": refresh_deg,
                                   "spin_refresh_deg": spin_refresh_deg}, SETTING_RULES)
        if problems:
            raise ParameterError("simulator settings", problems)
        self.model = model
        self.resolve_hz = resolve_hz
        self.points_per_period = points_per_period
        self.h_s = h_s
        self.tol_q = tol_q
        self._f_max = f_max_hz
        self.refresh_deg = refresh_deg
        self.spin_refresh_deg = spin_refresh_deg

    def plan(self, output_period_s: float, input_rpm: float | None = None) -> StepPlan:
        """The step for output_period_s (and a run whose top input speed is input_rpm: see plan_step)."""
        if self.h_s is not None:
            n_sub = max(1, round(output_period_s / self.h_s))
            return StepPlan(output_period_s / n_sub, float("nan"), float("nan"), float("nan"))
        if self._f_max is None:
            self._f_max = max(modal_analysis(self.model).frequencies_hz())
        return plan_step(self.model, output_period_s, self.resolve_hz, self.points_per_period, self._f_max,
                         input_rpm=input_rpm)

    def steady_initial_state(self, case: SteadyCase) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Static equilibrium under the load with every body at its kinematic speed (so the run starts steady)."""
        m = self.model
        ext = np.zeros(m.n)
        ext[m.load] = -case.load_nm
        q0 = static_equilibrium(m, ext, held=[m.drive] + m.held, q_start=m.q_nominal, mean_only=False)
        v0 = m.rigid_velocity_at(q0, rpm_to_rad_s(case.input_rpm))
        return q0, v0, ext

    def run_steady(self, case: SteadyCase, chunk_s: float = 0.2,
                   progress: Callable[[float, float], None] | None = None) -> RunResult:
        """Run a SteadyCase; `progress(t_sim, wall_s)` is called after each chunk. Offline runs take long chunks:
        each kernel call costs ~60 us of argument passing and set-up (0.83 us/step in 50 ms chunks, 0.77 in 0.25 s
        on seed002_rv torsional); the rig and the node keep their own block sizes."""
        m = self.model
        plan = self.plan(1.0 / case.output_rate_hz, input_rpm=case.input_rpm)
        q0, v0, ext0 = self.steady_initial_state(case)
        held = [m.drive] + m.held
        stepper = Stepper(m, plan.h_s, q0, v0, held, tol_q=self.tol_q, refresh_deg=self.refresh_deg,
                          spin_refresh_deg=self.spin_refresh_deg)
        stepper.set_initial_acceleration(ext0)
        omega = rpm_to_rad_s(case.input_rpm)
        held_idx = stepper.held
        q_held0 = q0[held_idx].copy()
        v_held = np.zeros(len(held_idx))
        v_held[list(held_idx).index(m.drive)] = omega

        def held_fn(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            hq = q_held0[None, :] + v_held[None, :] * t[:, None]
            return hq, np.broadcast_to(v_held, hq.shape).copy(), np.zeros_like(hq)

        def ext_fn(t: np.ndarray) -> np.ndarray:
            return ext0[None, :]  # constant: one row for the whole chunk

        record_every = max(1, round((1.0 / case.output_rate_hz) / plan.h_s))
        steps_per_chunk = record_every * max(1, round(chunk_s * case.output_rate_hz))
        n_total = round(case.duration_s / plan.h_s)
        if n_total < record_every:
            raise ParameterError("steady case", [Problem("duration_s", case.duration_s, (
                f"shorter than one output sample period ({1.0 / case.output_rate_hz:.6g} s at output_rate_hz = "
                f"{case.output_rate_hz:g})"))])
        samples = n_total // record_every
        need, have = recorded_bytes(m, samples), available_memory_bytes()
        if have is not None and need > MEMORY_SHARE * have:  # refused now, not killed by the OOM killer hours on
            raise ParameterError("steady case", [Problem("duration_s", case.duration_s, (
                f"its {samples} samples at output_rate_hz = {case.output_rate_hz:g} would take "
                f"{need / 2 ** 30:.3g} GiB, more than {MEMORY_SHARE:.0%} of the {have / 2 ** 30:.3g} GiB of memory "
                "available: a shorter run, or a lower output rate"))])
        # the kernel's first call in a process loads it from the cache (~60 ms) or compiles it: made here with no
        # steps (the state stays as it is), so that the stats' wall time and real-time factor are the stepping's
        stepper.advance(0, held_fn, ext_fn, record_every)
        parts = []
        wall0 = time.perf_counter()
        done = 0
        while done < n_total:
            n = min(steps_per_chunk, n_total - done)
            n -= n % record_every
            if n <= 0:
                break
            parts.append(stepper.advance(n, held_fn, ext_fn, record_every))
            done += n
            if progress is not None:
                progress(stepper.t, time.perf_counter() - wall0)
        wall = time.perf_counter() - wall0
        t, q, v, a = (np.concatenate([p[i] for p in parts]) for i in range(4))
        z = np.concatenate([p[5] for p in parts])
        stats = dict(stepper.stats, steps=done, wall_s=wall, realtime_factor=stepper.t / wall if wall > 0 else 0.0,
                     tol_q=stepper.tol_q)
        return RunResult(m, t, q, v, a, plan, stats, dahl_z=z if z.shape[1] else None)
