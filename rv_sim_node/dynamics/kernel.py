"""The compiled kernel: element forces and the fixed-step implicit stepping loop (numba, cache=True).

Table layouts (built by assembly.pack):
- spr_i[n] = (i, j); spr_f[n] = (a, b, k, c): delta = a q_i + b q_j.
- points: pt_t[p] = (tx, ty) translation DOFs; pt_n[p] offsets; pt_dof[p, o]; pt_rf[p, o] = (r, phi):
  P = (q_tx, q_ty) + sum_o r u(q_dof + phi), u(a) = (cos a, sin a).
- brg_i[n] = (point A, point B); brg_f[n] = (k, c, radial clearance).
- mesh_i[n] = (sun, planet, carrier, sun point, planet point);
  mesh_f[n] = (r_bs, r_bp, loa, loa_rev, z, phase, k_mean, c, backlash, static_te, error, n_harm, harm...).
- ring_i[n] = (kind, disc_rot, disc point, housing_rot, housing point, unwrap ref);
  ring_f[n] = (phase, e, z_disc, z_ring, R_pin_circle, r_pin, k_scale, clearance, exponent, zeta, sqrt(m_eq),
  r_base, alpha_w, k_mean, c_mesh, backlash, n_harm, d_ref, -, -, harm...); ring_pins[n, i] = radial pin error;
  ring_cs[n, i] = (cos, sin) of pin i's angle in the housing frame.

A DOF index of -1 means "not a DOF of this fidelity" (value 0, force discarded).

Integrator: Newmark average acceleration (trapezoidal rule, beta = 1/4, gamma = 1/2): unconditionally stable, second
order, no numerical damping, and it conserves energy exactly for a linear undamped system. Each step solves the
implicit equations by a fixed-point (modified Newton) iteration with the constant matrix S = M + h/2 C0 + h^2/4 K0
(K0, C0: the tangent at the start of the run), whose inverse is precomputed: no factorization inside the loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def _val(x, i):
    return x[i] if i >= 0 else 0.0


@njit(cache=True, fastmath=False)
def point_state(q, v, p, pt_t, pt_n, pt_dof, pt_rf):
    """Position and velocity of body point p."""
    px = _val(q, pt_t[p, 0])
    py = _val(q, pt_t[p, 1])
    vx = _val(v, pt_t[p, 0])
    vy = _val(v, pt_t[p, 1])
    for o in range(pt_n[p]):
        dof = pt_dof[p, o]
        r = pt_rf[p, o, 0]
        ang = _val(q, dof) + pt_rf[p, o, 1]
        c = math.cos(ang)
        s = math.sin(ang)
        w = _val(v, dof)
        px += r * c
        py += r * s
        vx -= r * s * w
        vy += r * c * w
    return px, py, vx, vy


@njit(cache=True, fastmath=False)
def point_force(out, q, p, fx, fy, pt_t, pt_n, pt_dof, pt_rf):
    """Add the generalized forces of force (fx, fy) acting at body point p."""
    if pt_t[p, 0] >= 0:
        out[pt_t[p, 0]] += fx
    if pt_t[p, 1] >= 0:
        out[pt_t[p, 1]] += fy
    for o in range(pt_n[p]):
        dof = pt_dof[p, o]
        if dof >= 0:
            r = pt_rf[p, o, 0]
            ang = q[dof] + pt_rf[p, o, 1]
            out[dof] += r * (-math.sin(ang) * fx + math.cos(ang) * fy)


@njit(cache=True, fastmath=False)
def _mesh_k(k_mean, harm_row, offset, nh, phi, mean_only):
    k = k_mean
    if not mean_only and nh > 0:
        # cos((n+1) phi) by the Chebyshev recurrence: one cosine call for all harmonics
        c1 = math.cos(phi)
        c_prev = 1.0
        c_cur = c1
        for n in range(nh):
            k += harm_row[offset + n] * c_cur
            c_next = 2.0 * c1 * c_cur - c_prev
            c_prev = c_cur
            c_cur = c_next
    return k


@njit(cache=True, fastmath=False)
def internal_forces(q, v, mean_only, out, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f,
                    ring_i, ring_f, ring_pins, ring_cs):
    """out[:] = generalized internal (elastic + damping + contact) forces at (q, v); returns the potential energy.

    mean_only: mesh stiffness at its mean and no static-TE excitation (for modal analysis and static solutions).
    """
    out[:] = 0.0
    energy = 0.0
    # scalar springs
    for n in range(spr_i.shape[0]):
        i = spr_i[n, 0]
        j = spr_i[n, 1]
        a = spr_f[n, 0]
        b = spr_f[n, 1]
        d = a * q[i] + b * q[j]
        dd = a * v[i] + b * v[j]
        f = spr_f[n, 2] * d + spr_f[n, 3] * dd
        out[i] -= a * f
        out[j] -= b * f
        energy += 0.5 * spr_f[n, 2] * d * d
    # 2-D bearings
    for n in range(brg_i.shape[0]):
        pa = brg_i[n, 0]
        pb = brg_i[n, 1]
        ax, ay, avx, avy = point_state(q, v, pa, pt_t, pt_n, pt_dof, pt_rf)
        bx, by, bvx, bvy = point_state(q, v, pb, pt_t, pt_n, pt_dof, pt_rf)
        dx = ax - bx
        dy = ay - by
        k = brg_f[n, 0]
        c = brg_f[n, 1]
        clr = brg_f[n, 2]
        if clr <= 0.0:
            fx = k * dx + c * (avx - bvx)
            fy = k * dy + c * (avy - bvy)
            energy += 0.5 * k * (dx * dx + dy * dy)
        else:
            dist = math.sqrt(dx * dx + dy * dy)
            if dist <= clr:
                continue
            pen = dist - clr
            ex = dx / dist
            ey = dy / dist
            fx = k * pen * ex + c * (avx - bvx)
            fy = k * pen * ey + c * (avy - bvy)
            energy += 0.5 * k * pen * pen
        point_force(out, q, pa, -fx, -fy, pt_t, pt_n, pt_dof, pt_rf)
        point_force(out, q, pb, fx, fy, pt_t, pt_n, pt_dof, pt_rf)
    # external involute meshes (sun-planet)
    for n in range(mesh_i.shape[0]):
        s = mesh_i[n, 0]
        p = mesh_i[n, 1]
        cc = mesh_i[n, 2]
        rbs = mesh_f[n, 0]
        rbp = mesh_f[n, 1]
        tc = q[cc]
        phi = mesh_f[n, 4] * (q[s] - tc) + mesh_f[n, 5]
        k = _mesh_k(mesh_f[n, 6], mesh_f[n], 12, int(mesh_f[n, 11]), phi, mean_only)
        c = mesh_f[n, 7]
        half_b = 0.5 * mesh_f[n, 8]
        exc = mesh_f[n, 10]
        if not mean_only:
            exc += mesh_f[n, 9] * math.sin(phi)
        dr = rbs * (q[s] - tc) + rbp * (q[p] - tc) - exc
        dr_d = rbs * (v[s] - v[cc]) + rbp * (v[p] - v[cc])
        sx, sy, svx, svy = point_state(q, v, mesh_i[n, 3], pt_t, pt_n, pt_dof, pt_rf)
        plx, ply, plvx, plvy = point_state(q, v, mesh_i[n, 4], pt_t, pt_n, pt_dof, pt_rf)
        nx = math.cos(tc + mesh_f[n, 2])
        ny = math.sin(tc + mesh_f[n, 2])
        mx = math.cos(tc + mesh_f[n, 3])
        my = math.sin(tc + mesh_f[n, 3])
        relx = sx - plx
        rely = sy - ply
        relvx = svx - plvx
        relvy = svy - plvy
        fpos = 0.0
        fneg = 0.0
        dpos = dr + nx * relx + ny * rely - half_b
        if dpos > 0.0:
            fpos = k * dpos + c * (dr_d + nx * relvx + ny * relvy)
            if fpos < 0.0:
                fpos = 0.0
            energy += 0.5 * k * dpos * dpos
        dneg = -dr + mx * relx + my * rely - half_b
        if dneg > 0.0:
            fneg = k * dneg + c * (-dr_d + mx * relvx + my * relvy)
            if fneg < 0.0:
                fneg = 0.0
            energy += 0.5 * k * dneg * dneg
        fr = fpos - fneg
        out[s] -= fr * rbs
        out[p] -= fr * rbp
        out[cc] += fr * (rbs + rbp)
        gx = fpos * nx + fneg * mx
        gy = fpos * ny + fneg * my
        point_force(out, q, mesh_i[n, 3], -gx, -gy, pt_t, pt_n, pt_dof, pt_rf)
        point_force(out, q, mesh_i[n, 4], gx, gy, pt_t, pt_n, pt_dof, pt_rf)
    # discs in the housing ring
    for n in range(ring_i.shape[0]):
        kind = ring_i[n, 0]
        drot = ring_i[n, 1]
        dpt = ring_i[n, 2]
        hrot = ring_i[n, 3]
        hpt = ring_i[n, 4]
        phase = ring_f[n, 0]
        e = ring_f[n, 1]
        zd = ring_f[n, 2]
        zr = ring_f[n, 3]
        dz = zr - zd
        ddx, ddy, dvx, dvy = point_state(q, v, dpt, pt_t, pt_n, pt_dof, pt_rf)
        hx, hy, hvx, hvy = point_state(q, v, hpt, pt_t, pt_n, pt_dof, pt_rf)
        dx = ddx - hx
        dy = ddy - hy
        rvx = dvx - hvx
        rvy = dvy - hvy
        rho = math.sqrt(dx * dx + dy * dy)
        ux = dx / rho
        uy = dy / rho
        ref = _val(q, ring_i[n, 5]) + phase
        wrap = math.atan2(dy, dx) - ref
        wrap -= TWO_PI * math.floor((wrap + math.pi) / TWO_PI)
        psi = ref + wrap
        psi_d = (dx * rvy - dy * rvx) / (rho * rho)
        rho_d = (dx * rvx + dy * rvy) / rho
        th = _val(q, hrot)
        th_d = _val(v, hrot)
        gr = dz / zd
        eps = (q[drot] - th) + gr * (psi - phase - th)
        eps_d = (v[drot] - th_d) + gr * (psi_d - th_d)
        # gradients of eps w.r.t. the disc centre (through psi): gr * u_perp / rho
        gpx = -uy / rho * gr
        gpy = ux / rho * gr
        gx = 0.0
        gy = 0.0
        tq = 0.0  # sum F * d(delta)/d(eps)
        if kind == 0:
            rp = ring_f[n, 4]
            kscale = ring_f[n, 6]
            clr = ring_f[n, 7]
            expo = ring_f[n, 8]
            zeta = ring_f[n, 9]
            sqm = ring_f[n, 10]
            dref = ring_f[n, 17]
            rpitch = e * zr / dz
            px = rpitch * ux
            py = rpitch * uy
            arm = rpitch - rho
            nz = int(zr)
            cth = math.cos(th)
            sth = math.sin(th)
            for i in range(nz):
                cb = cth * ring_cs[n, i, 0] - sth * ring_cs[n, i, 1]
                sb = sth * ring_cs[n, i, 0] + cth * ring_cs[n, i, 1]
                perr = ring_pins[n, i]
                cx = (rp + perr) * cb
                cy = (rp + perr) * sb
                wx = cx - px
                wy = cy - py
                wl = math.sqrt(wx * wx + wy * wy)
                nx = wx / wl
                ny = wy / wl
                lever = arm * (ux * ny - uy * nx)
                un = ux * nx + uy * ny
                dlt = (rho - e) * un + lever * eps - perr * (cb * nx + sb * ny) - clr
                if dlt <= 0.0:
                    continue
                kp = kscale
                if expo == 1.0:
                    fel = kp * dlt
                    energy += 0.5 * kp * dlt * dlt
                else:
                    kk = kp * dref ** (1.0 - expo)
                    fel = kk * dlt ** expo
                    energy += kk * dlt ** (expo + 1.0) / (expo + 1.0)
                f = fel + 2.0 * zeta * math.sqrt(kp) * sqm * (rho_d * un + lever * eps_d)
                if f <= 0.0:
                    continue
                gx += f * (un * ux + lever * gpx)
                gy += f * (un * uy + lever * gpy)
                tq += f * lever
        else:
            rb = ring_f[n, 11]
            sa = math.sin(ring_f[n, 12])
            cmesh = ring_f[n, 14]
            half_b = 0.5 * ring_f[n, 15]
            phi = zd * (psi - phase - q[drot])
            k = _mesh_k(ring_f[n, 13], ring_f[n], 20, int(ring_f[n, 16]), phi, mean_only)
            rad = (rho - e) * sa
            rad_d = rho_d * sa
            dpos = rb * eps + rad - half_b
            if dpos > 0.0:
                f = k * dpos + cmesh * (rb * eps_d + rad_d)
                if f > 0.0:
                    energy += 0.5 * k * dpos * dpos
                    gx += f * (sa * ux + rb * gpx)
                    gy += f * (sa * uy + rb * gpy)
                    tq += f * rb
            dneg = -rb * eps + rad - half_b
            if dneg > 0.0:
                f = k * dneg + cmesh * (-rb * eps_d + rad_d)
                if f > 0.0:
                    energy += 0.5 * k * dneg * dneg
                    gx += f * (sa * ux - rb * gpx)
                    gy += f * (sa * uy - rb * gpy)
                    tq -= f * rb
        out[drot] -= tq
        if hrot >= 0:
            out[hrot] += tq * (1.0 + gr)
        point_force(out, q, dpt, -gx, -gy, pt_t, pt_n, pt_dof, pt_rf)
        point_force(out, q, hpt, gx, gy, pt_t, pt_n, pt_dof, pt_rf)
    return energy


@njit(cache=True, fastmath=False)
def iteration_matrix(q, v, h, free, mass, fd_step, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i,
                     mesh_f, ring_i, ring_f, ring_pins, ring_cs):
    """inv(M + h/2 C + h^2/4 K) on the free DOFs, K and C by central differences of the element forces at (q, v)."""
    n = q.shape[0]
    nf = free.shape[0]
    s_mat = np.zeros((nf, nf))
    fp = np.empty(n)
    fm = np.empty(n)
    qq = q.copy()
    vv = v.copy()
    for c in range(nf):
        j = free[c]
        d = fd_step[j]
        qq[j] = q[j] + d
        internal_forces(qq, v, True, fp, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f,
                        ring_i, ring_f, ring_pins, ring_cs)
        qq[j] = q[j] - d
        internal_forces(qq, v, True, fm, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f,
                        ring_i, ring_f, ring_pins, ring_cs)
        qq[j] = q[j]
        for r in range(nf):
            s_mat[r, c] -= 0.25 * h * h * (fp[free[r]] - fm[free[r]]) / (2.0 * d)
        vv[j] = v[j] + d
        internal_forces(q, vv, True, fp, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f,
                        ring_i, ring_f, ring_pins, ring_cs)
        vv[j] = v[j] - d
        internal_forces(q, vv, True, fm, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f,
                        ring_i, ring_f, ring_pins, ring_cs)
        vv[j] = v[j]
        for r in range(nf):
            s_mat[r, c] -= 0.5 * h * (fp[free[r]] - fm[free[r]]) / (2.0 * d)
        s_mat[c, c] += mass[j]
    return np.linalg.inv(0.5 * (s_mat + s_mat.T))


@njit(cache=True, fastmath=False)
def newmark_chunk(q, v, a, h, n_steps, free, s_inv, mass, held, held_q, held_v, held_a, ext, tol_q, max_iter,
                  refresh_every, fd_step, record_every, rec_q, rec_v, rec_a, rec_f, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f,
                  mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs):
    """Advance (q, v, a) in place by n_steps of size h.

    held: DOFs whose motion is imposed, with held_q/v/a[step, k] at the end of each step; ext[step, :] external
    generalized forces (N or Nm) over the step's end. refresh_every > 0: recompute s_inv every that many steps (and
    the caller's s_inv is updated in place). Every `record_every`-th step end is written to rec_* (rec_f:
    internal forces, whose entries at held DOFs are the reactions). Returns (iterations, worst iteration count,
    steps that hit max_iter).
    """
    n = q.shape[0]
    nf = free.shape[0]
    nh = held.shape[0]
    q1 = np.empty(n)
    v1 = np.empty(n)
    f = np.empty(n)
    r = np.empty(nf)
    a1 = np.empty(n)
    c1 = 0.25 * h * h
    c2 = 0.5 * h
    total_iter = 0
    worst = 0
    unconverged = 0
    rec = 0
    a_old = a.copy()
    for step in range(n_steps):
        if refresh_every > 0 and step % refresh_every == 0 and step > 0:
            # rotating load paths (bending-torsional): re-linearize the iteration matrix
            s_inv[:, :] = iteration_matrix(q, v, h, free, mass, fd_step, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf,
                                           brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs)
        # predictor: linear extrapolation of the acceleration (plain a_n on a chunk's first step)
        for k in range(n):
            a1[k] = 2.0 * a[k] - a_old[k]
            a_old[k] = a[k]
        for k in range(nh):
            d = held[k]
            q1[d] = held_q[step, k]
            v1[d] = held_v[step, k]
            a1[d] = held_a[step, k]
        it = 0
        while True:
            for k in range(nf):
                d = free[k]
                q1[d] = q[d] + h * v[d] + c1 * (a[d] + a1[d])
                v1[d] = v[d] + c2 * (a[d] + a1[d])
            internal_forces(q1, v1, False, f, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i,
                            mesh_f, ring_i, ring_f, ring_pins, ring_cs)
            for k in range(nf):
                d = free[k]
                r[k] = f[d] + ext[step, d] - mass[d] * a1[d]
            worst_dq = 0.0
            for k in range(nf):
                acc = 0.0
                for m in range(nf):
                    acc += s_inv[k, m] * r[m]
                a1[free[k]] += acc
                dq = abs(acc) * c1
                if dq > worst_dq:
                    worst_dq = dq
            it += 1
            if worst_dq <= tol_q:
                break
            if it >= max_iter:
                unconverged += 1
                break
        for k in range(nf):
            d = free[k]
            q1[d] = q[d] + h * v[d] + c1 * (a[d] + a1[d])
            v1[d] = v[d] + c2 * (a[d] + a1[d])
        for k in range(n):
            q[k] = q1[k]
            v[k] = v1[k]
            a[k] = a1[k]
        total_iter += it
        if it > worst:
            worst = it
        if (step + 1) % record_every == 0:
            # f is from the last iteration, i.e. at the converged state to within tol_q
            for k in range(n):
                rec_q[rec, k] = q[k]
                rec_v[rec, k] = v[k]
                rec_a[rec, k] = a[k]
                rec_f[rec, k] = f[k]
            rec += 1
    return total_iter, worst, unconverged
