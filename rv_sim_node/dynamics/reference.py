"""The same equations through scipy's solve_ivp: the accuracy reference and the speed baseline of the kernel."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.integrate

from rv_msgs_py.definitions import transmission_error_rad, twist_rad
from rv_msgs_py.units import rpm_to_rad_s
from rv_sim_node.dynamics.assembly import Model
from rv_sim_node.dynamics.integrator import Simulator, SteadyCase
from rv_sim_node.dynamics.kernel import force_work, internal_forces
from rv_sim_node.dynamics.linearize import tangent


@dataclass
class ReferenceResult:
    t_s: np.ndarray
    q: np.ndarray  # full coordinates at t_s
    wall_s: float
    nfev: int
    njev: int

    def twist_rad(self, model: Model) -> np.ndarray:
        return twist_rad(self.q[:, model.sun], self.q[:, model.carrier], model.ratio)

    def te_rad(self, model: Model) -> np.ndarray:
        return transmission_error_rad(self.q[:, model.sun], self.q[:, model.carrier], model.ratio)


def solve_steady_reference(model: Model, case: SteadyCase, t_eval: np.ndarray, method: str = "LSODA",
                           rtol: float = 1e-9, atol_scale: float = 1e-3) -> ReferenceResult:
    """Integrate a SteadyCase with solve_ivp from the same initial state as Simulator.run_steady.

    The Jacobian is the tangent of the compiled element forces (central differences of the kernel's forces), passed
    as `jac`, so the stiff solver does not difference the right-hand side itself. atol = atol_scale * rtol in the
    coordinates' units (rad, m). Not for a model with Dahl bearing friction, whose states are not among the ODE's.
    """
    if model.tables.n_dahl_states:
        raise ValueError(f"{model.reducer.name}: the solve_ivp reference has no Dahl friction states (friction."
                         f"presliding_angle_rad > 0); compare with presliding_angle_rad: 0")
    sim = Simulator(model)
    q0, v0, ext = sim.steady_initial_state(case)
    held = sorted(set([model.drive] + model.held))
    free = np.array([i for i in range(model.n) if i not in held])
    nf = len(free)
    omega = rpm_to_rad_s(case.input_rpm)
    held_q0 = q0[held].copy()
    held_v = np.zeros(len(held))
    held_v[held.index(model.drive)] = omega
    tabs = model.tables.as_tuple()
    inv_m = 1.0 / model.mass[free]
    qf = np.empty(model.n)
    vf = np.empty(model.n)
    out = np.empty(model.n)
    work = force_work(model.n, model.tables)

    def fill(t: float, y: np.ndarray) -> None:
        qf[held] = held_q0 + held_v * t
        vf[held] = held_v
        qf[free] = y[:nf]
        vf[free] = y[nf:]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        fill(t, y)
        internal_forces(qf, vf, False, out, *work, *tabs)
        return np.concatenate([y[nf:], (out[free] + ext[free]) * inv_m])

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        fill(t, y)
        k_mat, c_mat = tangent(model, qf, vf, mean_only=False)
        j = np.zeros((2 * nf, 2 * nf))
        j[:nf, nf:] = np.eye(nf)
        j[nf:, :nf] = -k_mat[np.ix_(free, free)] * inv_m[:, None]
        j[nf:, nf:] = -c_mat[np.ix_(free, free)] * inv_m[:, None]
        return j

    y0 = np.concatenate([q0[free], v0[free]])
    wall0 = time.perf_counter()
    sol = scipy.integrate.solve_ivp(rhs, (0.0, float(t_eval[-1])), y0, method=method, t_eval=t_eval, rtol=rtol,
                                    atol=atol_scale * rtol, jac=jac)
    wall = time.perf_counter() - wall0
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    q = np.empty((len(sol.t), model.n))
    q[:, held] = held_q0[None, :] + held_v[None, :] * sol.t[:, None]
    q[:, free] = sol.y[:nf].T
    return ReferenceResult(sol.t, q, wall, int(sol.nfev), int(sol.njev))
