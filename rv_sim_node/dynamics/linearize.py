"""Linearization of the assembled model: tangent stiffness and damping, static equilibrium. Plain numpy."""

from __future__ import annotations

import numpy as np

from rv_sim_node.dynamics.assembly import Model, Tables
from rv_sim_node.dynamics.kernel import force_work, internal_forces


def forces(model: Model, q: np.ndarray, v: np.ndarray, mean_only: bool = False,
           tables: Tables | None = None) -> tuple[np.ndarray, float]:
    """Internal generalized forces and potential energy at (q, v)."""
    out = np.zeros(model.n)
    tables = tables or model.tables
    energy = internal_forces(np.asarray(q, float), np.asarray(v, float), mean_only, out,
                             *force_work(model.n, tables), *tables.as_tuple())
    return out, energy


def fd_steps(model: Model) -> np.ndarray:
    """Finite-difference step per DOF: 1e-9 rad for angles, 1e-11 m for translations."""
    return np.array([1e-9 if name.endswith((".theta", ".psi")) else 1e-11 for name in model.dof_names])


def tangent(model: Model, q: np.ndarray, v: np.ndarray | None = None, mean_only: bool = True,
            tables: Tables | None = None) -> tuple[np.ndarray, np.ndarray]:
    """K = -dF/dq and C = -dF/dv by central differences of the compiled element forces.

    Not symmetrized: the contact laws neglect the second-order geometric terms (the change of the pins' lever arms
    and normals with the orbit angle), which leaves K very slightly non-symmetric. Newton needs the true derivative;
    the eigenproblem symmetrizes (modal.py)."""
    v = np.zeros(model.n) if v is None else np.array(v, float)
    q = np.array(q, float)
    tables = tables or model.tables
    tabs = tables.as_tuple()
    work = force_work(model.n, tables)  # once: this is solve_ivp's Jacobian, called often
    fp = np.empty(model.n)
    fm = np.empty(model.n)
    steps = fd_steps(model)
    k_mat = np.zeros((model.n, model.n))
    c_mat = np.zeros((model.n, model.n))
    for j in range(model.n):
        d = steps[j]
        for x, col in ((q, k_mat), (v, c_mat)):
            x0 = x[j]
            x[j] = x0 + d
            internal_forces(q, v, mean_only, fp, *work, *tabs)
            x[j] = x0 - d
            internal_forces(q, v, mean_only, fm, *work, *tabs)
            x[j] = x0
            col[:, j] = -(fp - fm) / (2.0 * d)
    return k_mat, c_mat


class StaticSolveError(RuntimeError):
    """The static equilibrium did not converge."""


ROUNDOFF_ULPS = 16.0  # static_equilibrium's floor on its tolerance, in units of the internal forces' roundoff


def static_equilibrium(model: Model, ext: np.ndarray, held: list[int], q_start: np.ndarray | None = None,
                       mean_only: bool = True, tol_force: float = 1e-8, max_iter: int = 100) -> np.ndarray:
    """Solve F_int(q) + ext = 0 on the free DOFs, the held DOFs kept at q_start (Levenberg-Marquardt damped Newton).

    tol_force is relative to the largest external load (N or Nm), and never below the roundoff of the internal
    forces themselves at q (ROUNDOFF_ULPS times eps times the largest row of |K| |q|): far from the zero angle their
    rounding alone exceeds an absolute 1e-8 (rv-rig statics at an output position of 180 deg, the input at 254 rad:
    a residual floor of 1.2e-8 N.m, 2.4e-8 at 360 deg, where it was refused as not converged).
    """
    if not np.all(np.isfinite(ext)):  # its tolerance, relative to the load, would be infinite or NaN
        raise StaticSolveError("static equilibrium: a non-finite external load")
    q = np.zeros(model.n) if q_start is None else np.array(q_start, float)
    free = np.array([i for i in range(model.n) if i not in held])
    v = np.zeros(model.n)
    scale = max(np.max(np.abs(ext)), 1.0)

    def residual(qq: np.ndarray) -> np.ndarray:
        f, _ = forces(model, qq, v, mean_only)
        return (f + ext)[free]

    # Newton with the finite-difference tangent and a backtracking line search. Pins entering and leaving contact
    # make the forces piecewise smooth: keep the best iterate, and regularize a singular tangent (a DOF with no
    # stiffness yet, e.g. a disc inside its pin clearance, gets a small fraction of the mean diagonal).
    r = residual(q)
    best_q, best_r = q.copy(), np.max(np.abs(r))
    limit = tol_force * scale
    for it in range(max_iter):
        if best_r <= limit:
            return best_q
        k_mat, _ = tangent(model, q, v, mean_only)
        if it == 0:
            rounding = ROUNDOFF_ULPS * np.finfo(float).eps * np.max((np.abs(k_mat) @ np.abs(q))[free])
            limit = max(limit, float(rounding))
        kff = k_mat[np.ix_(free, free)]
        reg = np.mean(np.abs(np.diag(kff))) * 1e-6
        try:
            dq = np.linalg.solve(kff + reg * np.eye(len(free)), r)
        except np.linalg.LinAlgError:
            raise StaticSolveError("static equilibrium: singular tangent stiffness (a free DOF has no stiffness)"
                                   ) from None
        norm0 = np.linalg.norm(r)
        step = 1.0
        # inside a clearance the load path has a free mode and the full step overshoots by orders of magnitude
        for _ls in range(60):
            q_try = q.copy()
            q_try[free] += step * dq
            r_try = residual(q_try)
            if np.all(np.isfinite(r_try)) and np.linalg.norm(r_try) < norm0:
                break
            step *= 0.5
        if not np.all(np.isfinite(r_try)):
            raise StaticSolveError("static equilibrium diverged (non-finite forces)")
        q, r = q_try, r_try
        err = np.max(np.abs(r))
        if err < best_r:
            best_q, best_r = q.copy(), err
    if best_r > limit:
        # Newton chatters when few contacts carry the load (inside clearances): Powell's hybrid method from the best
        # iterate, with the tangent as its Jacobian, is more robust there.
        import scipy.optimize

        def jac(x: np.ndarray) -> np.ndarray:
            qq = best_q.copy()
            qq[free] = x
            k_mat, _ = tangent(model, qq, v, mean_only)
            return -k_mat[np.ix_(free, free)]

        def fun(x: np.ndarray) -> np.ndarray:
            qq = best_q.copy()
            qq[free] = x
            return residual(qq)

        sol = scipy.optimize.root(fun, best_q[free], jac=jac, method="hybr", options={"xtol": 1e-14})
        r_sol = np.max(np.abs(fun(sol.x)))
        if r_sol < best_r:
            best_q = best_q.copy()
            best_q[free] = sol.x
            best_r = r_sol
    if best_r > limit:
        raise StaticSolveError(f"static equilibrium did not converge: residual {best_r:.3g} (N or Nm)")
    return best_q
