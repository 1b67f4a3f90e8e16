"""Modal analysis at mean mesh stiffness: generalized symmetric eigenproblem K phi = w^2 M phi (scipy.linalg.eigh),
with each component's share of modal kinetic energy and each element group's share of modal strain energy
(the quantities seed 001 Tables 2-3 report)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from rv_sim_node.dynamics.assembly import Model, Tables, pack
from rv_sim_node.dynamics.linearize import static_equilibrium, tangent
from rv_sim_node.params.errors import ParameterError, Problem


@dataclass
class Mode:
    """One mode: frequency, mass-normalized shape, energy shares (each sums to 1)."""

    frequency_hz: float
    shape: dict[str, float]  # normalized to the largest |component| = 1
    kinetic_share: dict[str, float]  # by body
    strain_share: dict[str, float]  # by element group


@dataclass
class ModalResult:
    model_name: str
    fidelity: str
    load_nm: float
    rigid_modes: int
    modes: list[Mode]
    stiffness_asymmetry: float = 0.0  # max |K - K^T| / max |K| before symmetrizing

    def frequencies_hz(self) -> list[float]:
        return [m.frequency_hz for m in self.modes]


def _body(name: str) -> str:
    return name.split(".")[0]


def _group(name: str) -> str:
    for prefix, group in (("sun_planet", "first-stage meshes"), ("crank", "crank bearings"),
                          ("disc", "second-stage contact"), ("input_coupling", "input coupling"),
                          ("output_coupling", "output coupling"), ("housing", "housing mount"),
                          ("carrier_main", "main bearings"), ("sun_support", "main bearings")):
        if name.startswith(prefix):
            if prefix == "crank" and name.endswith("_torsion"):
                return "crank torsion"
            if prefix == "crank" and name.endswith("_support"):
                return "crank support bearings"
            return group
    return name


def _group_tables(model: Model, group: str) -> Tables:
    """The tables of the elements of one group (e.g. 'crank bearings') alone, for its share of the strain energy."""
    sub = copy.copy(model)
    sub.springs = [e for e in model.springs if _group(e.name) == group]
    sub.bearings = [e for e in model.bearings if _group(e.name) == group]
    sub.meshes = [e for e in model.meshes if _group(e.name) == group]
    sub.rings = [e for e in model.rings if _group(e.name) == group]
    return pack(sub)


def loaded_state(model: Model, load_nm: float) -> np.ndarray:
    """Static equilibrium with the input (drive) held and `load_nm` braking the output (mean mesh stiffness)."""
    ext = np.zeros(model.n)
    ext[model.load] = -load_nm
    return static_equilibrium(model, ext, held=[model.drive] + model.held, q_start=model.q_nominal)


def modal_analysis(model: Model, load_nm: float | None = None, held: list[int] | None = None) -> ModalResult:
    """Modes of the model linearized at the static state under `load_nm` (default: rated torque).

    held: DOFs fixed for the eigenproblem (default: those the model itself holds, i.e. the rig's rotors are free and
    the free-free system has one rigid-body mode at 0 Hz, which is counted and left out).
    """
    load = model.reducer.rated.torque_nm if load_nm is None else load_nm
    if not math.isfinite(load):  # an infinite load made the static solve's tolerance infinite: "modes at inf Nm"
        raise ParameterError("modal analysis", [Problem("load_nm", load, "must be a finite torque, N.m")])
    q0 = loaded_state(model, load)
    k_full, _ = tangent(model, q0, mean_only=True)
    held = model.held if held is None else held
    free = np.array([i for i in range(model.n) if i not in held])
    kff = k_full[np.ix_(free, free)]
    asym = float(np.max(np.abs(kff - kff.T)) / np.max(np.abs(kff)))
    kff = 0.5 * (kff + kff.T)
    mff = np.diag(model.mass[free])
    w2, vecs = scipy.linalg.eigh(kff, mff)
    groups = sorted({_group(e.name) for e in model.springs + model.bearings + model.meshes + model.rings})
    k_groups = {}
    for g in groups:
        kg, _ = tangent(model, q0, mean_only=True, tables=_group_tables(model, g))
        k_groups[g] = 0.5 * (kg[np.ix_(free, free)] + kg[np.ix_(free, free)].T)
    scale = max(abs(w2).max(), 1.0)
    modes: list[Mode] = []
    rigid = 0
    names = [model.dof_names[i] for i in free]
    for idx in range(len(w2)):
        if w2[idx] < 1e-8 * scale:
            rigid += 1
            continue
        phi = vecs[:, idx]
        kin = model.mass[free] * phi ** 2
        kin_by_body: dict[str, float] = {}
        for name, e in zip(names, kin):
            kin_by_body[_body(name)] = kin_by_body.get(_body(name), 0.0) + e
        total_k = float(kin.sum())
        strain = {g: float(phi @ k_groups[g] @ phi) for g in groups}
        total_s = sum(strain.values()) or 1.0
        big = phi[np.argmax(np.abs(phi))]
        modes.append(Mode(
            frequency_hz=math.sqrt(w2[idx]) / (2.0 * math.pi),
            shape={n: float(x / big) for n, x in zip(names, phi)},
            kinetic_share={b: v / total_k for b, v in kin_by_body.items()},
            strain_share={g: s / total_s for g, s in strain.items()}))
    return ModalResult(model.reducer.name, model.fidelity.value, load, rigid, modes, asym)
