"""Per-element outputs of a model at given states: each spring's, bearing's, mesh's and ring's deformation and force
(and one extra figure per kind), from the kernel's own force law (kernel.element_outputs_at)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rv_sim_node.dynamics.assembly import Model, Tables
from rv_sim_node.dynamics.kernel import MESH_FRICTION, RING_FRICTION, element_outputs_at, forces_at
from rv_sim_node.params.reducer import Friction

ANGLE_SUFFIXES = (".theta", ".psi")
# What the kernel's _element_forces writes per element when asked: (what, unit) of deformation, force and extra.
# A spring's units ("rad|m", "N.m|N") follow its coordinates: angles or translations.
ELEMENT_OUTPUTS: dict[str, tuple[tuple[str, str], tuple[str, str], tuple[str, str]]] = {
    "spring": (("deformation a q_i + b q_j", "rad|m"), ("force k d + c d'", "N.m|N"), ("0", "")),
    "bearing": (("deflection |P_A - P_B| beyond the clearance", "m"), ("force magnitude", "N"),
                ("direction of the force on B in the plane's x-y axes", "rad")),
    "mesh": (("drive-flank deflection along the line of action; negative: open by that much", "m"),
             ("mesh force; positive on the drive flank, negative on the back flank", "N"),
             ("flank in contact: 1 drive, -1 back, 0 none", "")),
    "ring": (("disc twist eps against its ring", "rad"), ("torque of the ring on the disc", "N.m"),
             ("resultant force of the ring on the disc", "N")),
}


@dataclass(frozen=True)
class ElementOutputs:
    """deformation, force, extra: arrays (samples, elements), elements in `names` order (springs, bearings, meshes,
    rings); `describe(name)` gives what the three columns are for that element, units included."""

    names: list[str]
    kinds: list[str]
    deformation: np.ndarray
    force: np.ndarray
    extra: np.ndarray
    rotational_springs: frozenset[str]

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no element {name!r} (elements: {', '.join(self.names)})") from None

    def units(self, name: str) -> tuple[str, str, str]:
        """The units of the element's deformation, force and extra figure ("" where it has none)."""
        rot = name in self.rotational_springs
        return tuple(u.split("|")[0 if rot else 1] if "|" in u else u  # type: ignore[return-value]
                     for _, u in ELEMENT_OUTPUTS[self.kinds[self.index(name)]])

    def describe(self, name: str) -> tuple[str, str, str]:
        """What the element's deformation, force and extra figure are, each with its unit in brackets."""
        what = (w for w, _ in ELEMENT_OUTPUTS[self.kinds[self.index(name)]])
        return tuple(f"{w} ({u})" if u else w for w, u in zip(what, self.units(name)))  # type: ignore[return-value]

    def of_kind(self, kind: str) -> list[str]:
        return [n for n, k in zip(self.names, self.kinds) if k == kind]


def dahl_rows(model: Model, dahl_z: np.ndarray | None, samples: int | None = None) -> np.ndarray:
    """The kernel's z_rows for states of a run: its recorded Dahl friction states (samples, bearings), or no rows
    (a model without Dahl bearings, or states that were not stepped to: no friction moment from them)."""
    nb = model.tables.brg_i.shape[0]
    if dahl_z is None:
        return np.zeros((0, nb))
    z = np.ascontiguousarray(np.atleast_2d(dahl_z), dtype=float)
    if z.shape[1] != nb or (samples is not None and z.shape[0] != samples):
        raise ValueError(f"Dahl states of shape {z.shape}: expected ({samples if samples is not None else 'samples'}, "
                         f"{nb}), one per bearing")
    return z


def element_outputs(model: Model, q_rows: np.ndarray, v_rows: np.ndarray,
                    dahl_z: np.ndarray | None = None) -> ElementOutputs:
    """Every element's (deformation, force, extra) at the states (q_rows[k], v_rows[k]), shape (samples, n), with
    the Dahl friction states dahl_z[k] there (RunResult.dahl_z; None: none)."""
    q = np.ascontiguousarray(np.atleast_2d(q_rows), dtype=float)
    v = np.ascontiguousarray(np.atleast_2d(v_rows), dtype=float)
    if q.shape != v.shape or q.shape[1] != model.n:
        raise ValueError(f"states of shape {q.shape} and {v.shape}: expected (samples, {model.n}) both")
    z = dahl_rows(model, dahl_z, q.shape[0])
    groups = (("spring", model.springs), ("bearing", model.bearings), ("mesh", model.meshes), ("ring", model.rings))
    names = [e.name for _, els in groups for e in els]
    kinds = [kind for kind, els in groups for _ in els]
    out = np.zeros((q.shape[0], len(names), 3))
    element_outputs_at(q, v, z, out, *model.tables.as_tuple())
    rot = frozenset(s.name for s in model.springs if model.dof_names[s.i].endswith(ANGLE_SUFFIXES))
    return ElementOutputs(names, kinds, out[:, :, 0], out[:, :, 1], out[:, :, 2], rot)


def friction_groups(model: Model) -> list[str]:
    """The params.Friction groups that have friction in this model, in Friction.GROUPS order."""
    present = {b.friction_group for b in model.bearings if b.friction_group}
    if any(m.friction_mu > 0.0 for m in model.meshes):
        present.add("first_stage_meshes")
    if any(r.pin_friction_mu > 0.0 for r in model.rings):
        present.add("cycloid_pins")
    return [g for g in Friction.GROUPS if g in present]


def _tables_without_friction(model: Model, groups: list[str]) -> Tables:
    """The model's tables with the friction of the given groups taken out (kernel._bearing_friction, _mesh_friction,
    _pin_friction; the pins stay on the full pin loop)."""
    t = model.tables
    mesh_f, ring_f, brg_f = t.mesh_f.copy(), t.ring_f.copy(), t.brg_f.copy()
    if "first_stage_meshes" in groups:
        mesh_f[:, MESH_FRICTION] = 0.0
    if "cycloid_pins" in groups:
        ring_f[:, RING_FRICTION] = 0.0
    rows = [n for n, b in enumerate(model.bearings) if b.friction_group in groups]
    brg_f[rows, 3] = 0.0  # the arm mu d / 2
    brg_f[rows, 5] = 0.0  # the drag
    brg_f[rows, 9] = 0.0  # the lubricant's moment
    return dataclasses.replace(t, mesh_f=mesh_f, ring_f=ring_f, brg_f=brg_f)


def _friction_power_w(q: np.ndarray, v: np.ndarray, z: np.ndarray, with_friction: tuple,
                      without_friction: tuple) -> np.ndarray:
    """The heat the friction makes at each state (q[k], v[k]) with the Dahl states z (dahl_rows), W: minus the power of
    the generalized forces under the tables with_friction less those under without_friction (Tables.as_tuple()s
    that differ only in the friction taken out)."""
    f_with, f_without = np.zeros_like(v), np.zeros_like(v)
    forces_at(q, v, z, f_with, *with_friction)
    forces_at(q, v, z, f_without, *without_friction)
    return -np.sum((f_with - f_without) * v, axis=1)


def friction_power_by_group_w(model: Model, q_rows: np.ndarray, v_rows: np.ndarray,
                              dahl_z: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The heat each friction group makes at each state (q_rows[k], v_rows[k]), W, by params.Friction group
    ("crank_bearings", "support_bearings", "main_bearings", "first_stage_meshes", "cycloid_pins"), from the kernel's
    own law: minus the power of the generalized forces with all the friction less those with that group's taken out.
    No entry for a group without friction. dahl_z: the Dahl states there (RunResult.dahl_z). Under the tanh law the
    heat is >= 0; under Dahl's it is the power the friction takes, which in presliding is partly stored and given
    back. The groups' sum is friction_power_w's total (to rounding: a test holds them together)."""
    q = np.ascontiguousarray(np.atleast_2d(q_rows), dtype=float)
    v = np.ascontiguousarray(np.atleast_2d(v_rows), dtype=float)
    z = dahl_rows(model, dahl_z, q.shape[0])
    every = model.tables.as_tuple()
    return {g: _friction_power_w(q, v, z, every, _tables_without_friction(model, [g]).as_tuple())
            for g in friction_groups(model)}


class FrictionHeat:
    """The heat all the friction makes at states of a run under its own tables (a Stepper's: their viscosity and
    Dahl states as the run has them), W: the power of the generalized forces with the friction less those without,
    in two force evaluations per state. The rig's heat balance takes it; friction_power_w is it for a run's record,
    friction_power_by_group_w splits it by group."""

    def __init__(self, model: Model):
        self.model = model
        self.groups = friction_groups(model)
        # the tables without any friction: the same for every run of the model (what a run changes in its own, the
        # Dahl states and the lubricant moment, is friction)
        self._frictionless = _tables_without_friction(model, self.groups).as_tuple()
        self._dahl = bool(model.tables.n_dahl_states)  # Dahl bearings: a property of the model, not of a run

    def __call__(self, tables: Tables, q_rows: np.ndarray, v_rows: np.ndarray) -> np.ndarray:
        """The heat at each state (q_rows[k], v_rows[k]) under `tables`, W, with the Dahl states the tables hold now
        (the run's last step) at every one: the heat of a stretch of steps ending there."""
        samples = np.atleast_2d(q_rows).shape[0]
        z = np.tile(tables.brg_f[:, 7], (samples, 1)) if self._dahl else None
        return self.at(tables, q_rows, v_rows, dahl_rows(self.model, z, samples))

    def at(self, tables: Tables, q_rows: np.ndarray, v_rows: np.ndarray, z_rows: np.ndarray) -> np.ndarray:
        """The heat at each state under `tables`, W, with the kernel's Dahl rows z_rows (dahl_rows)."""
        q = np.ascontiguousarray(np.atleast_2d(q_rows), dtype=float)
        v = np.ascontiguousarray(np.atleast_2d(v_rows), dtype=float)
        if not self.groups:
            return np.zeros(q.shape[0])
        return _friction_power_w(q, v, z_rows, tables.as_tuple(), self._frictionless)


def friction_power_w(model: Model, q_rows: np.ndarray, v_rows: np.ndarray,
                     dahl_z: np.ndarray | None = None) -> np.ndarray:
    """The heat all the friction makes at each state of a run's record, W (zeros without friction), with the Dahl
    states dahl_z there (RunResult.dahl_z; None: none recorded): FrictionHeat under the model's tables, so the
    rig's heat and a record's are one formula."""
    return FrictionHeat(model).at(model.tables, q_rows, v_rows,
                                  dahl_rows(model, dahl_z, np.atleast_2d(q_rows).shape[0]))
