"""The compiled kernel: element forces and the fixed-step implicit stepping loop (numba, cache=True).

Table layouts (built by assembly.pack):
- spr_i[n] = (i, j); spr_f[n] = (a, b, k, c): delta = a q_i + b q_j.
- points: pt_t[p] = (tx, ty) translation DOFs; pt_n[p] offsets; pt_dof[p, o];
  pt_rf[p, o] = (r, phi, cos phi, sin phi): P = (q_tx, q_ty) + sum_o r u(q_dof + phi), u(a) = (cos a, sin a).
- brg_i[n] = (point A, point B, ring A's angle DOF, ring B's); brg_f[n] = (k, c, radial clearance, friction arm
  mu d / 2, friction regularization speed, friction drag, presliding angle phi_0 (0: the tanh law; < 0: the Dahl
  state held), Dahl state z, the rings' relative angle where z was taken (NaN: no history yet)): see
  _bearing_friction. The last two are the only state a table carries: a Stepper's own copy, updated at each
  accepted step (_dahl_accept).
- mesh_i[n] = (sun, planet, carrier, sun point, planet point, reverse-flank rank row or -1);
  mesh_f[n] = (r_bs, r_bp, loa, loa_rev, z, phase, k_mean, c, backlash, static_te, error, n_harm,
  cos loa, sin loa, cos loa_rev, sin loa_rev, flank friction (mu, v_s, s_A, s_E, p_b, eps, r_bs tan alpha,
  r_bp tan alpha: _mesh_friction), harm...).
- ring_i[n] = (kind, disc_rot, disc point, housing_rot, housing point, unwrap ref, rho rank row or -1, orbit DOF
  or -1: the DOF whose angle is the orbit's where the disc point is e u(q[dof] + phase) about a fixed housing centre);
  ring_f[n] = (phase, e, z_disc, z_ring, R_pin_circle, r_pin, k_scale, clearance, exponent, zeta,
  c_pin = 2 zeta sqrt(k_scale m_eq),
  r_base, alpha_w, k_mean, c_mesh, backlash, n_harm, d_ref, 1 / e, reduced form (below), cos phase, sin phase,
  pin geometry table (below), pin friction (mu, v_s: _pin_friction; mu > 0 only on the full pin loop), harm...);
  ring_pins[n, i] = radial pin error; ring_cs[n, :, i] = (cos, sin) of pin i's angle in the housing frame;
  ring_f[n, 19] = 1 when the exact reduced pin form applies, with ring_tab[n, :, side] = sum of l_i^2 over the pins
  loaded by eps >= 0 (side 0) or eps < 0 (side 1), sampled over one pin pitch of orbit angle;
  ring_f[n, 22] = 1 when the pin geometry table applies instead (a translating disc, equal pins without errors), with
  ring_tab[n, j, :4 z_ring] = (un, cr, d un/dj, d cr/dj) of the pin in each slot s at row j: the normal n from the
  pitch point to the pin at angle (s - j / rows) pitch from the disc centre's direction u, in u's frame
  (un = u . n, cr = u x n), and its slopes per row, for cubic Hermite interpolation along the row.
- angle_dofs: the DOFs whose cos/sin the elements need (computed once per force evaluation into trig[dof]).

A DOF index of -1 means "not a DOF of this fidelity" (value 0, force discarded).

The "rank elements" are the meshes (sun-planet; their stiffness varies along the mesh cycle, seed 001's series) and
the rings (cycloid pins, whose loaded set varies with the orbit angle, or the PRVT internal mesh). Their rank rows:
one per mesh (its drive flank's deformation direction), one per ring (the disc's twist eps), one more per ring whose
disc centre translates (bending-torsional: rho, the centre's distance from the housing centre, row ring_i[n, 6]), and
one more per mesh whose gears translate (bending-torsional: its reverse flank's direction, row mesh_i[n, 5]; in
torsion the two flanks' directions are opposite, one row for both). The kernel
reports each row's current stiffness and damping in kcur[row, 0:2] (0 out of contact) and, for a ring's two rows,
their coupling in kcur[row, 2:4] (the pins' or flanks' 2 x 2 block on eps and rho).

Integrator: Newmark average acceleration (trapezoidal rule, beta = 1/4, gamma = 1/2): unconditionally stable, second
order, no numerical damping, and energy-conserving for a linear undamped system. The implicit equations of each step
are solved by a modified Newton iteration with S = M + h/2 C0 + h^2/4 K0 (the tangent without the rank elements,
inverse precomputed), corrected exactly for the current stiffness and damping of every rank element by a
Sherman-Morrison-Woodbury update of rank = number of rank rows (U: their directions). A row's force also changes
along its element's phase (a mesh's stiffness along its cycle, seed 001's series; the PRVT internal mesh's; the
reduced pin form's lever arms along the pin pitch): kcur[row, 4] is that derivative and phase_vectors the phase's
gradient, a term U (dF/dphi) Vphi^T that enters the same update without adding rows (V^T W gains the rows
Q = Vphi^T W).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, types
from numba.core import config as numba_config
from numba.extending import intrinsic

# The only floating-point liberty the kernel takes: contraction of a * b + c into one fused multiply-add (rounded
# once, so never less accurate). No reassociation, and NaN and inf keep their IEEE meaning (Stepper.advance's
# divergence check relies on them). seed002_rv: torsional 0.55 -> 0.52-0.53 us/step, bending-torsional 1.59 -> 1.47.
FASTMATH = {"contract"}
# One exception, _pin_moments: its sums over a disc's pins may also be reassociated, so that the compiler vectorizes
# them (partial sums, added at the end). They change by roundoff, and are the same in every run; NaN and inf keep
# their meaning there too. 40 pins in ~60 ns (the square-root loop's two passes: ~130 ns).
PIN_SUM_FASTMATH = {"contract", "reassoc"}
# The helpers are compiled as functions of their own and inlined into their callers by LLVM (numba's forceinline:
# LLVM's alwaysinline, honoured where numba links the callee into its caller's module), for speed: called, the
# steps take 2.4x their time. Before round 40 numba inlined them itself, in its IR (inline="always"), which gave the
# same machine code's speed (seed002_rv, best of 3 processes each by turns: 0.499 against 0.524 us a torsional step,
# 1.520 against 1.481 us bending-torsional) but made the stepping loop's cold compile 2.4x as long (156 s against
# 66 s): numba copied and re-typed each inlined callee's IR at each call site. The bounds-checked build
# (NUMBA_BOUNDSCHECK=1: tests/test_kernel_bounds.py), which checks the same code's indexing and whose speed does not
# matter, leaves them as calls, which LLVM compiles faster still.
FORCE_INLINE = not numba_config.BOUNDSCHECK
TWO_PI = 2.0 * math.pi
INV_TWO_PI = 1.0 / TWO_PI


@intrinsic
def _plain(typingctx, value):
    """value, typed as its plain type: a constant True/False as a bool, a constant int as an int64. numba types a
    constant as a Literal (Literal[bool], Literal[int]) and compiles a callee that is not inlined once more for each
    literal it is called with; a literal also made the compile itself slow (forces_at_trig with mean_only a literal
    True: 202 s, with a plain bool: 39 s; step_work with n_spin a literal 0 compiled a second version). Where the
    callee is inlined, LLVM still folds the constant."""
    def codegen(context, builder, signature, args):
        return args[0]
    plain = types.unliteral(value)
    return plain(plain), codegen


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _val(x, i):
    return x[i] if i >= 0 else 0.0


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def fill_trig(q, trig, angle_dofs):
    for k in range(angle_dofs.shape[0]):
        d = angle_dofs[k]
        trig[d, 0] = math.cos(q[d])
        trig[d, 1] = math.sin(q[d])


# rad: below it, the cos/sin of an angle DOF's step are Taylor series to degrees 6 and 7 (truncation below 3e-21;
# the angle DOFs move by a few milliradians per step at rated speeds)
TRIG_SERIES_MAX = 0.01
# rad: the same for a mesh phase's step, to degrees 14 and 15 (truncation below 2e-22): a mesh phase moves by ~0.1
# rad per step (seed002_rv: 320 Hz mesh frequency, h = 50 us), so this covers three times the rated speed. The longer
# series for the angle DOFs' small steps cost 3 % of a torsional step
PHASE_SERIES_MAX = 0.3
MAX_OFFSETS = 4  # offsets per body point (pt_dof's columns); point_state_arms unrolls this many
TRIG_ANCHOR_EVERY = 1024  # steps between exact (libm) cos/sin of the stepping loop's base angles and mesh phases


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _turned(c0, s0, dl):
    """(cos, sin) of a + dl from (c0, s0) = (cos a, sin a), |dl| < TRIG_SERIES_MAX."""
    d2 = dl * dl
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
    sd = dl * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))))
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _turned_far(c0, s0, dl):
    """(cos, sin) of a + dl from (c0, s0) = (cos a, sin a), |dl| < PHASE_SERIES_MAX."""
    d2 = dl * dl
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0 - d2 * (1.0 / 40320.0 - d2 * (
        1.0 / 3628800.0 - d2 * (1.0 / 479001600.0 - d2 * (1.0 / 87178291200.0)))))))
    sd = dl * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0 - d2 * (1.0 / 362880.0 - d2 * (
        1.0 / 39916800.0 - d2 * (1.0 / 6227020800.0 - d2 * (1.0 / 1307674368000.0))))))))
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def fill_trig_near(q, trig, base_q, base_trig, angle_dofs):
    """trig[d] = (cos, sin) of q[d] for the angle DOFs, by turning the known (cos, sin) of a nearby base angle
    (base_trig[d] at base_q[d]) through the difference (_turned); libm beyond TRIG_SERIES_MAX. trig may be
    base_trig itself (each DOF's base is read before it is written)."""
    for k in range(angle_dofs.shape[0]):
        d = angle_dofs[k]
        dl = q[d] - base_q[d]
        if abs(dl) < TRIG_SERIES_MAX:
            trig[d, 0], trig[d, 1] = _turned(base_trig[d, 0], base_trig[d, 1], dl)
        else:
            trig[d, 0] = math.cos(q[d])
            trig[d, 1] = math.sin(q[d])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _mesh_phase(q, n, mesh_i, mesh_f):
    """Mesh n's phase (rad): z_mesh (theta_sun - theta_carrier) + phase."""
    return mesh_f[n, 4] * (q[mesh_i[n, 0]] - q[mesh_i[n, 2]]) + mesh_f[n, 5]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def fill_mesh_cs(q, mesh_cs, mesh_base, mesh_i, mesh_f, exact):
    """mesh_cs[n] = (cos, sin, phase) of mesh n's phase at q: turned from mesh_base[n], the same of a nearby state
    (_turned_far), or by libm where exact or beyond PHASE_SERIES_MAX."""
    for n in range(mesh_i.shape[0]):
        phi = _mesh_phase(q, n, mesh_i, mesh_f)
        dl = phi - mesh_base[n, 2]
        if not exact and abs(dl) < PHASE_SERIES_MAX:
            mesh_cs[n, 0], mesh_cs[n, 1] = _turned_far(mesh_base[n, 0], mesh_base[n, 1], dl)
        else:
            mesh_cs[n, 0] = math.cos(phi)
            mesh_cs[n, 1] = math.sin(phi)
        mesh_cs[n, 2] = phi


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _set_trig_base(q, trig, mesh_cs, base_q, base_trig, mesh_base, angle_dofs):
    """The stepping loop's trig base at q: base_q and base_trig of the angle DOFs, mesh_base of the meshes' phases,
    from the cos/sin filled at q (trig, mesh_cs)."""
    for k in range(angle_dofs.shape[0]):
        d = angle_dofs[k]
        base_q[d] = q[d]
        base_trig[d, 0] = trig[d, 0]
        base_trig[d, 1] = trig[d, 1]
    for n in range(mesh_cs.shape[0]):
        for c in range(3):
            mesh_base[n, c] = mesh_cs[n, c]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _set_exact_trig_base(q, trig, mesh_cs, base_q, base_trig, mesh_base, angle_dofs, mesh_i, mesh_f):
    """_set_trig_base at q with libm's cos/sin there (filled into the work arrays trig and mesh_cs)."""
    fill_trig(q, trig, angle_dofs)
    fill_mesh_cs(q, mesh_cs, mesh_base, mesh_i, mesh_f, True)
    _set_trig_base(q, trig, mesh_cs, base_q, base_trig, mesh_base, angle_dofs)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def point_state(q, v, trig, p, pt_t, pt_n, pt_dof, pt_rf):
    """Position and velocity of body point p."""
    px = _val(q, pt_t[p, 0])
    py = _val(q, pt_t[p, 1])
    vx = _val(v, pt_t[p, 0])
    vy = _val(v, pt_t[p, 1])
    for o in range(pt_n[p]):
        dof = pt_dof[p, o]
        r = pt_rf[p, o, 0]
        cf = pt_rf[p, o, 2]
        sf = pt_rf[p, o, 3]
        if dof >= 0:
            c = trig[dof, 0] * cf - trig[dof, 1] * sf
            s = trig[dof, 1] * cf + trig[dof, 0] * sf
            w = v[dof]
        else:
            c = cf
            s = sf
            w = 0.0
        px += r * c
        py += r * s
        vx -= r * s * w
        vy += r * c * w
    return px, py, vx, vy


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def point_force(out, trig, p, fx, fy, pt_t, pt_n, pt_dof, pt_rf):
    """Add the generalized forces of force (fx, fy) acting at body point p (the transposed point Jacobian)."""
    if pt_t[p, 0] >= 0:
        out[pt_t[p, 0]] += fx
    if pt_t[p, 1] >= 0:
        out[pt_t[p, 1]] += fy
    for o in range(pt_n[p]):
        dof = pt_dof[p, o]
        if dof >= 0:
            r = pt_rf[p, o, 0]
            cf = pt_rf[p, o, 2]
            sf = pt_rf[p, o, 3]
            c = trig[dof, 0] * cf - trig[dof, 1] * sf
            s = trig[dof, 1] * cf + trig[dof, 0] * sf
            out[dof] += r * (-s * fx + c * fy)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _offset_arm(v, trig, p, o, pt_n, pt_dof, pt_rf):
    """Offset o of body point p: its arm (r cos, r sin) at the current angles and its DOF's speed (0 for a fixed
    offset; (0, 0, 0) past the point's offsets)."""
    if o >= pt_n[p]:
        return 0.0, 0.0, 0.0
    dof = pt_dof[p, o]
    r = pt_rf[p, o, 0]
    cf = pt_rf[p, o, 2]
    sf = pt_rf[p, o, 3]
    if dof < 0:
        return r * cf, r * sf, 0.0
    return (r * (trig[dof, 0] * cf - trig[dof, 1] * sf), r * (trig[dof, 1] * cf + trig[dof, 0] * sf), v[dof])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def point_state_arms(q, v, trig, p, pt_t, pt_n, pt_dof, pt_rf):
    """point_state, and the arms of the point's MAX_OFFSETS (4) offsets as one tuple (ax0, ay0, ..., ax3, ay3),
    so that point_force_arms applies a force at the point without turning them again (a fifth of a bearing's
    time)."""
    px = _val(q, pt_t[p, 0])
    py = _val(q, pt_t[p, 1])
    vx = _val(v, pt_t[p, 0])
    vy = _val(v, pt_t[p, 1])
    x0, y0, w0 = _offset_arm(v, trig, p, 0, pt_n, pt_dof, pt_rf)
    x1, y1, w1 = _offset_arm(v, trig, p, 1, pt_n, pt_dof, pt_rf)
    x2, y2, w2 = _offset_arm(v, trig, p, 2, pt_n, pt_dof, pt_rf)
    x3, y3, w3 = _offset_arm(v, trig, p, 3, pt_n, pt_dof, pt_rf)
    px += x0 + x1 + x2 + x3
    py += y0 + y1 + y2 + y3
    vx -= y0 * w0 + y1 * w1 + y2 * w2 + y3 * w3
    vy += x0 * w0 + x1 * w1 + x2 * w2 + x3 * w3
    return px, py, vx, vy, (x0, y0, x1, y1, x2, y2, x3, y3)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _arm_force(out, p, o, pt_n, pt_dof, ax, ay, fx, fy):
    if o < pt_n[p]:
        dof = pt_dof[p, o]
        if dof >= 0:
            out[dof] += ax * fy - ay * fx


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def point_force_arms(out, p, fx, fy, pt_t, pt_n, pt_dof, arms):
    """point_force with the point's arms from point_state_arms."""
    if pt_t[p, 0] >= 0:
        out[pt_t[p, 0]] += fx
    if pt_t[p, 1] >= 0:
        out[pt_t[p, 1]] += fy
    _arm_force(out, p, 0, pt_n, pt_dof, arms[0], arms[1], fx, fy)
    _arm_force(out, p, 1, pt_n, pt_dof, arms[2], arms[3], fx, fy)
    _arm_force(out, p, 2, pt_n, pt_dof, arms[4], arms[5], fx, fy)
    _arm_force(out, p, 3, pt_n, pt_dof, arms[6], arms[7], fx, fy)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _mesh_k(k_mean, row, offset, nh, c1, s1, mean_only):
    """Mesh stiffness k(phi) = k_mean + sum a_n cos(n phi) (seed 001's series) and its derivative dk/dphi, from
    c1, s1 = cos(phi), sin(phi)."""
    k = k_mean
    dk = 0.0
    if not mean_only and nh > 0:
        # cos((n+1) phi) by the Chebyshev recurrence, and sin((n+1) phi) = sin(phi) U_n(cos phi) by the second kind's
        c_prev = 1.0
        c_cur = c1
        u_prev = 0.0
        u_cur = 1.0
        dsum = 0.0
        for n in range(nh):
            k += row[offset + n] * c_cur
            dsum += (n + 1) * row[offset + n] * u_cur
            c_next = 2.0 * c1 * c_cur - c_prev
            c_prev = c_cur
            c_cur = c_next
            u_next = 2.0 * c1 * u_cur - u_prev
            u_prev = u_cur
            u_cur = u_next
        dk = -s1 * dsum
    return k, dk


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _pitch_row(ring_tab, rel_angle, z_ring):
    """The row i of a table over one pin pitch (ring_tab's rows) below orbit angle rel_angle (rad), the fraction fr
    of the way to row i + 1, and the number of row intervals nt."""
    nt = ring_tab.shape[1] - 1
    x = rel_angle * (z_ring * INV_TWO_PI)  # in pin pitches (multiplications: two divisions here cost ~7 % of a step)
    x -= math.floor(x)
    xi = x * nt
    if not xi >= 0.0:
        # NaN (a state gone non-finite, which the chunk's end reports): any row, so that the index into the table
        # stays within it (int(NaN) is undefined; bounds-checked, it read outside the table)
        xi = 0.0
    i = int(xi)
    if i >= nt:
        i = nt - 1
    return i, xi - i, nt


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _pin_table(ring_tab, n, rel_angle, z_ring, side):
    """Linear interpolation of ring_tab[n, :, side] over one pin pitch at orbit angle rel_angle (rad), and its
    slope."""
    i, fr, nt = _pitch_row(ring_tab, rel_angle, z_ring)
    lo = ring_tab[n, i, side]
    hi = ring_tab[n, i + 1, side]
    # the value and its slope along the orbit angle (per rad)
    return lo * (1.0 - fr) + hi * fr, (hi - lo) * nt * z_ring * INV_TWO_PI


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _pin_slot_weights(ring_tab, rel_angle, z_ring):
    """Row j of the pin geometry table below rel_angle (rad: the orbit angle relative to the pins, within its pin
    pitch) and the cubic Hermite weights of rows j and j + 1 (values h00, slopes h10; h01, h11)."""
    j, w, _ = _pitch_row(ring_tab, rel_angle, z_ring)
    w1 = 1.0 - w
    return j, (1.0 + 2.0 * w) * w1 * w1, w * w1 * w1, w * w * (3.0 - 2.0 * w), -w * w * w1


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _pin_normal(ring_tab, n, j, i, nz, h00, h10, h01, h11):
    """(un, cr) of slot i from ring n's pin geometry table, rows j and j + 1 (Hermite weights h..)."""
    un = (h00 * ring_tab[n, j, i] + h10 * ring_tab[n, j, 2 * nz + i]
          + h01 * ring_tab[n, j + 1, i] + h11 * ring_tab[n, j + 1, 2 * nz + i])
    cr = (h00 * ring_tab[n, j, nz + i] + h10 * ring_tab[n, j, 3 * nz + i]
          + h01 * ring_tab[n, j + 1, nz + i] + h11 * ring_tab[n, j + 1, 3 * nz + i])
    return un, cr


@njit(cache=True, fastmath=PIN_SUM_FASTMATH, error_model="numpy", _nrt=False)
def _pin_moments(ring_tab, n, j, h00, h10, h01, h11, nz, rr, b1, d2x, d2y):
    """Second moments of the pin normals (un, cr) = (u . n_i, u x n_i) over the loaded pins of ring n, its geometry
    table's rows j, j + 1 weighted by h..: (sum un^2, sum un cr, sum cr^2) over the pins whose deflection
    rr un + b1 cr and force d2x un + d2y cr are both positive, and sum of the squared deflection over the pins whose
    deflection is (the energy's). A loop without branches that the compiler vectorizes, sums included
    (PIN_SUM_FASTMATH)."""
    s_uu = 0.0
    s_uc = 0.0
    s_cc = 0.0
    s_e = 0.0
    for i in range(nz):
        un, cr = _pin_normal(ring_tab, n, j, i, nz, h00, h10, h01, h11)
        dlt = rr * un + b1 * cr
        f = d2x * un + d2y * cr
        m1 = 1.0 if dlt > 0.0 else 0.0
        m = 1.0 if (dlt > 0.0) & (f > 0.0) else 0.0
        s_uu += m * un * un
        s_uc += m * un * cr
        s_cc += m * cr * cr
        s_e += m1 * dlt * dlt
    return s_uu, s_uc, s_cc, s_e


MESH_FRICTION = 16  # mesh_f[n, 16:24]: flank friction (mu, v_s, s_A, s_E, p_b, eps, arm_sun, arm_planet)
MESH_HARM = 24
D_SMOOTH = 2e-8  # m, contact onset smoothing where a clearance closes (1 nm let the contact-set iteration cycle)
D_MESH = 2e-8  # m, half-width of the band over which a flank of a mesh without backlash takes up its load
BRG_COLS = 11  # brg_f: k, c, clearance, friction arm, w_s, drag, phi_0, Dahl z and its angle, M0's coeff and w_min
RING_FRICTION = 23  # ring_f[n, 23:25]: cycloid-pin friction (mu, v_s): _pin_friction
RING_HARM = 25
PIN_W_ROWS = 4  # pin_w's rows: a pin's deflection, lever arm, u . n and distance from the pitch point (force_work)
ETA_FLOOR = 1e-6  # least eta carried into a step's first Newton correction (Hairer & Wanner use the unit roundoff)
# Growth of the carried eta per step. RADAU5 carries eta ** 0.8, which lets a small eta reach 1e-3 within a few
# steps, so that nearly every other step re-measures it (1.59 iterations/step on seed002_rv when its contraction was
# 5e-5). Here h is fixed and the iteration matrix changes slowly, so the measured theta stays put. With the exact
# rank and phase terms and the periodic refresh, theta is ~3e-7 on seed002_rv (torsional), and a growth of 1.25
# re-measures it every ~30 steps: 1.03 iterations/step (x2: 1.08; x1.5: 1.05; x1.15: 1.02), rv40e_class 1.16 (1.33)
# torsional and 1.23 (1.47) bending-torsional; TE within 2e-8 arcsec (torsional) and 1.1e-3 arcsec
# (bending-torsional; x2: 4.7e-4, x1.15: 3.4e-3) of a run at tolerance 1e-13. Not growing it at all lets stale
# estimates accept steps whose error then builds up (measured theta rose 500-fold).
ETA_GROWTH = 1.25
PIVOT_MIN = 0.5  # least pivot of the Woodbury system's unpivoted elimination (its pivots are >= 1: _woodbury_solve)
K_JUMP = 0.1  # relative change of a disc's pin stiffness between steps that counts as a contact change


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _ring_pose(q, v, trig, n, ring_i, ring_f, pt_t, pt_n, pt_dof, pt_rf):
    """Disc pose relative to the ring: (ux, uy, rho, rho_d, gr, eps, eps_d, gpx, gpy, psi, psi_d)."""
    drot = ring_i[n, 1]
    hrot = ring_i[n, 3]
    phase = ring_f[n, 0]
    zd = ring_f[n, 2]
    dz = ring_f[n, 3] - zd
    orbit = ring_i[n, 7]
    if orbit >= 0:
        # the disc centre on its orbit (torsional fidelity): at e u(q[orbit] + phase) from the fixed housing centre,
        # so that its distance is e and its orbit angle that DOF's, without a square root or an arctangent (the
        # general path below gives the same to roundoff; tested)
        ux = trig[orbit, 0] * ring_f[n, 20] - trig[orbit, 1] * ring_f[n, 21]
        uy = trig[orbit, 1] * ring_f[n, 20] + trig[orbit, 0] * ring_f[n, 21]
        return _disc_twist(q, v, ux, uy, ring_f[n, 1], 0.0, ring_f[n, 18], q[orbit] + phase, v[orbit], drot, hrot,
                           phase, zd, dz)
    ddx, ddy, dvx, dvy = point_state(q, v, trig, ring_i[n, 2], pt_t, pt_n, pt_dof, pt_rf)
    hx, hy, hvx, hvy = point_state(q, v, trig, ring_i[n, 4], pt_t, pt_n, pt_dof, pt_rf)
    dx = ddx - hx
    dy = ddy - hy
    rvx = dvx - hvx
    rvy = dvy - hvy
    rho = math.sqrt(dx * dx + dy * dy)
    inv_rho = 1.0 / rho  # one division for the six quotients below
    ux = dx * inv_rho
    uy = dy * inv_rho
    # orbit angle psi = atan2(dy, dx), unwrapped next to ref (the crank angle the disc follows): the angle of (dx, dy)
    # from the direction of ref, which stays small, so that its arctangent is a short series where |t| < 0.02,
    # instead of an atan2 per disc and force evaluation
    ref_dof = ring_i[n, 5]
    ref = _val(q, ref_dof) + phase
    if ref_dof >= 0:
        cr = trig[ref_dof, 0] * ring_f[n, 20] - trig[ref_dof, 1] * ring_f[n, 21]
        sr = trig[ref_dof, 1] * ring_f[n, 20] + trig[ref_dof, 0] * ring_f[n, 21]
    else:
        cr = ring_f[n, 20]
        sr = ring_f[n, 21]
    along = dx * cr + dy * sr
    across = dy * cr - dx * sr
    if along > 0.0 and abs(across) < 0.02 * along:
        # the disc lags its crank by its eccentric bearings' deflection over e (~7.5e-3 rad at rated load on
        # seed002_rv): the series reaches 0.02 rad, its truncation t^13 / 13 < 1e-23 rad there
        t = across / along
        t2 = t * t
        wrap = t * (1.0 - t2 * (1.0 / 3.0 - t2 * (0.2 - t2 * (1.0 / 7.0 - t2 * (1.0 / 9.0 - t2 / 11.0)))))
    else:
        wrap = math.atan2(across, along)
    psi = ref + wrap
    psi_d = (dx * rvy - dy * rvx) * (inv_rho * inv_rho)
    rho_d = (dx * rvx + dy * rvy) * inv_rho
    return _disc_twist(q, v, ux, uy, rho, rho_d, inv_rho, psi, psi_d, drot, hrot, phase, zd, dz)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _disc_twist(q, v, ux, uy, rho, rho_d, inv_rho, psi, psi_d, drot, hrot, phase, zd, dz):
    """_ring_pose's result from the disc centre's direction (ux, uy) from the housing centre, its distance rho
    (inv_rho = 1 / rho) and orbit angle psi, and their rates: adds the twist eps of the disc against the ring and
    eps's gradient along the disc centre's position (gpx, gpy), and passes psi_d on."""
    th = _val(q, hrot)
    th_d = _val(v, hrot)
    gr = dz / zd
    eps = (q[drot] - th) + gr * (psi - phase - th)
    eps_d = (v[drot] - th_d) + gr * (psi_d - th_d)
    gpx = -uy * inv_rho * gr
    gpy = ux * inv_rho * gr
    return ux, uy, rho, rho_d, gr, eps, eps_d, gpx, gpy, psi, psi_d


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _add_transposed_product(out, a_t, x, sign):
    """out[:m] += sign * A x, m = a_t.shape[1], given A's transpose a_t (len(x) x m), as a sum of a_t's rows: a loop
    the compiler vectorizes, adding up each out[j] in the same order as a row-times-vector loop would (sign = +-1
    makes it exact: a + (-b) is a - b). Four rows per pass, so that each out[j] goes through memory once per four
    additions instead of each (the store-to-load latency of that chain bounds the product: 11 x 24, 48 -> 34 ns;
    23 x 40, 131 -> 101 ns)."""
    m = a_t.shape[1]
    n4 = a_t.shape[0] - a_t.shape[0] % 4
    for i in range(0, n4, 4):
        x0 = sign * x[i]
        x1 = sign * x[i + 1]
        x2 = sign * x[i + 2]
        x3 = sign * x[i + 3]
        for j in range(m):
            out[j] = out[j] + a_t[i, j] * x0 + a_t[i + 1, j] * x1 + a_t[i + 2, j] * x2 + a_t[i + 3, j] * x3
    for i in range(n4, a_t.shape[0]):
        xi = sign * x[i]
        for j in range(m):
            out[j] += a_t[i, j] * xi


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _set_transposed_product(out, a_t, x):
    """out = A x, given A's transpose a_t (len(x) x len(out)); see _add_transposed_product."""
    for j in range(out.shape[0]):
        out[j] = 0.0
    _add_transposed_product(out, a_t, x, 1.0)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _set_sparse_product(out, a_t, x):
    """out = A x as _set_transposed_product, for a sparse x (a rank or phase direction: a few DOFs each): a row of
    a_t at a time, skipping x's zeros."""
    for j in range(out.shape[0]):
        out[j] = 0.0
    for i in range(a_t.shape[0]):
        xi = x[i]
        if xi != 0.0:
            for j in range(out.shape[0]):
                out[j] += a_t[i, j] * xi


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _newmark_qv(q, v, a, a1, h, c1, c2):
    """Newmark average acceleration: the end of a step's (q, v) from its start's (q, v, a) and its end acceleration
    a1 (c1 = h^2/4, c2 = h/2)."""
    return q + h * v + c1 * (a + a1), v + c2 * (a + a1)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _newmark_state(q, v, a, a1, h, c1, c2, held, held_q, held_v, step, q1, v1):
    """q1, v1 at the end of the step from the end acceleration a1 (Newmark average acceleration), every DOF, then
    the held ones set back to their imposed motion (a loop over all DOFs compiles to plain vector code, one over the
    free ones to gathers and index checks)."""
    for d in range(q.shape[0]):
        q1[d], v1[d] = _newmark_qv(q[d], v[d], a[d], a1[d], h, c1, c2)
    for k in range(held.shape[0]):
        q1[held[k]] = held_q[step, k]
        v1[held[k]] = held_v[step, k]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _newmark_accept(q, v, a, a1, h, c1, c2, held, held_q, held_v, step):
    """The step's end: q, v, a set in place to _newmark_state's q1, v1 and a1 (one pass instead of that and a
    copy)."""
    for d in range(q.shape[0]):
        q[d], v[d] = _newmark_qv(q[d], v[d], a[d], a1[d], h, c1, c2)
        a[d] = a1[d]
    for k in range(held.shape[0]):
        q[held[k]] = held_q[step, k]
        v[held[k]] = held_v[step, k]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _flank_onset(d):
    """A flank of a mesh without backlash: (s, s', E) at deflection d (m), its force k s, tangent k s' and potential
    k E. s = 0 below -D_MESH and d above +D_MESH; between, with x = d / D_MESH, s = D (x/2 + 3x^2/4 - x^4/4): C1 at
    both ends, s(d) - s(-d) = d (the pair is linear in torsion) and s(0) = 0 (no force at no deflection), which
    leaves s slightly negative for -D < d < 0 (down to -0.087 D: the pair's smoothing, not a preload). E = the
    integral of s from -D."""
    if d <= -D_MESH:
        return 0.0, 0.0, 0.0
    if d >= D_MESH:
        return d, 1.0, 0.5 * d * d - 0.1 * D_MESH * D_MESH
    x = d / D_MESH
    x2 = x * x
    return (D_MESH * x * (0.5 + 0.75 * x - 0.25 * x2 * x), 0.5 + 1.5 * x - x2 * x,
            D_MESH * D_MESH * (0.25 * x2 + 0.25 * x2 * x - 0.05 * x2 * x2 * x - 0.05))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _set_ring_rank(kcur, row, rho_row, k_ee, c_ee, k_er, c_er, k_rr, c_rr, ph_e, ph_r):
    """A ring's rank rows: its eps row (row), and where its disc centre translates, its rho row, with the coupling
    of the two (k_er, c_er) in columns 2 and 3 of both, and each row's force derivative along the ring's phase
    (ph_e, ph_r) in column 4."""
    kcur[row, 0] = k_ee
    kcur[row, 1] = c_ee
    kcur[row, 4] = ph_e
    if rho_row >= 0:
        kcur[row, 2] = k_er
        kcur[row, 3] = c_er
        kcur[rho_row, 0] = k_rr
        kcur[rho_row, 1] = c_rr
        kcur[rho_row, 2] = k_er
        kcur[rho_row, 3] = c_er
        kcur[rho_row, 4] = ph_r
    else:
        kcur[row, 2] = 0.0
        kcur[row, 3] = 0.0


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def n_rank_rows(mesh_i, ring_i):
    """The kernel's rank rows: one per mesh, one per ring (its eps direction), one more per ring whose disc centre
    translates (its rho direction, ring_i[n, 6]), one more per mesh whose gears translate (its reverse flank's
    direction, mesh_i[n, 5])."""
    nr = mesh_i.shape[0] + ring_i.shape[0]
    for n in range(ring_i.shape[0]):
        if ring_i[n, 6] >= 0:
            nr += 1
    for n in range(mesh_i.shape[0]):
        if mesh_i[n, 5] >= 0:
            nr += 1
    return nr


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def rank_rows_written(mesh_i, ring_i):
    """How many rows of kcur the element forces of these tables write: one past the highest rank row they index.
    The model's whole tables write n_rank_rows of them. Tables with an element class emptied (or a subset of its
    elements) still index a ring's rho row and a mesh's reverse-flank row among the model's rows, and the compiled
    forces write them unchecked: the work arrays must be sized from this, not from the count."""
    nr = mesh_i.shape[0] + ring_i.shape[0]
    for n in range(ring_i.shape[0]):
        nr = max(nr, ring_i[n, 6] + 1)
    for n in range(mesh_i.shape[0]):
        nr = max(nr, mesh_i[n, 5] + 1)
    return nr


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _ring_turn(x, brg_i, n):
    """Bearing n's ring A less ring B in x (q: their relative angle; v: their relative speed), 0 for a ring that
    does not turn (angle DOF -1)."""
    return _val(x, brg_i[n, 2]) - _val(x, brg_i[n, 3])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _dahl_z(phi, brg_f, n):
    """Bearing n's Dahl friction state at relative angle phi of its rings: z = (z_0 + d) / (1 + |d|), d their
    relative turning since the accepted step where z_0 was taken, over the presliding angle phi_0. That is the
    backward Euler step of Dahl's law dz/dphi = (1 - z sgn(dphi)) / phi_0 (P. R. Dahl, 1968, from ball bearings'
    friction): rate-independent, |z| <= 1, z -> sgn(dphi) once the rings have turned a few phi_0 (Coulomb's
    moment), and at rest z holds, so the bearing keeps the moment it had when it stopped (stiction) and a reversal
    first takes up phi_0 of presliding. 0 without history (brg_f[n, 8] NaN: the static and modal solutions, which
    carry no friction)."""
    ref = brg_f[n, 8]
    if math.isnan(ref):
        return 0.0
    d = (phi - ref) / brg_f[n, 6]
    return (brg_f[n, 7] + d) / (1.0 + abs(d))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _dahl_accept(q, brg_i, brg_f):
    """Carry every Dahl bearing's state (brg_f[n, 7:9]) to the accepted state q: z there and the relative angle it
    was taken at (the start of the history where there was none)."""
    for n in range(brg_i.shape[0]):
        if brg_f[n, 6] > 0.0:
            phi = _ring_turn(q, brg_i, n)
            brg_f[n, 7] = _dahl_z(phi, brg_f, n)
            brg_f[n, 8] = phi


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _bearing_friction(out, q, v, brg_i, brg_f, n, force):
    """Bearing n's friction moment M = (drag + arm |F|) s (+ the lubricant's, below) against its rings' relative
    turning (their angle DOFs brg_i[n, 2:4], -1 for a ring that does not turn): -M on ring A, +M on ring B. s =
    tanh(w / w_s) of their relative speed w (brg_f[n, 6] = 0), which does no work at rest and takes no part in the
    potential energy; or Dahl's state z (_dahl_z, presliding angle brg_f[n, 6] > 0), which holds at rest; or
    (brg_f[n, 6] < 0) the state brg_f[n, 7] held, whatever the turning. Plus, where brg_f[n, 9] > 0, the lubricant's
    moment M0 tanh(w / w_s), M0 = brg_f[n, 9] max(|w|, brg_f[n, 10])^(2/3) (Palmgren's, params.BearingFriction.
    viscous_moment_law): a viscous drag, so under either law it follows the speed and does nothing at rest (Dahl's
    state is the rolling contacts' solid friction, not the lubricant's)."""
    w = _ring_turn(v, brg_i, n)
    s_w = 0.0
    if brg_f[n, 6] > 0.0:
        s = _dahl_z(_ring_turn(q, brg_i, n), brg_f, n)
    elif brg_f[n, 6] < 0.0:
        s = brg_f[n, 7]  # a Dahl state held (the iteration matrix's tables: Stepper.ref_tables)
    else:
        s = math.tanh(w / brg_f[n, 4])
        s_w = s
    m = (brg_f[n, 5] + brg_f[n, 3] * force) * s
    if brg_f[n, 9] > 0.0:
        if brg_f[n, 6] != 0.0:
            s_w = math.tanh(w / brg_f[n, 4])
        m += brg_f[n, 9] * max(abs(w), brg_f[n, 10]) ** (2.0 / 3.0) * s_w
    ra = brg_i[n, 2]
    rb = brg_i[n, 3]
    if ra >= 0:
        out[ra] -= m
    if rb >= 0:
        out[rb] += m


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _mesh_friction(out, q, v, mesh_i, mesh_f, n, fpos, fneg):
    """Mesh n's flank friction. The pairs in contact are a mesh period apart along the path of contact: the drive
    flank's at s = s_A + (u + k) p_b <= s_E, u the reference pair's place in its period (the two-pair zone centred on
    mesh phase 0, as the stiffness series has it), the reverse flank's mirrored, s = s_E - (u + k) p_b. Each pair
    carries its flank's force shared equally, and slides at v = w_s r_s + w_p r_p, the gears' speeds relative to
    the carrier on their arms to the contact, r_s = r_bs tan alpha + s, r_p = r_bp tan alpha - s (v = 0 at the pitch
    point, s = 0). Its friction mu F tanh(v / v_s) does the virtual work -mu F tanh(v / v_s) dv: generalized forces
    -f r_s on the sun, -f r_p on the planet, f (r_s + r_p) on the carrier; it turns f v into heat. The push of the
    friction on the gears' centres is left out."""
    s = mesh_i[n, 0]
    p = mesh_i[n, 1]
    cc = mesh_i[n, 2]
    c0 = MESH_FRICTION
    mu = mesh_f[n, c0]
    inv_vs = 1.0 / mesh_f[n, c0 + 1]
    s_a = mesh_f[n, c0 + 2]
    s_e = mesh_f[n, c0 + 3]
    pb = mesh_f[n, c0 + 4]
    eps = mesh_f[n, c0 + 5]
    arm_s = mesh_f[n, c0 + 6]
    arm_p = mesh_f[n, c0 + 7]
    x = _mesh_phase(q, n, mesh_i, mesh_f) * INV_TWO_PI + 0.5 * (eps - math.floor(eps))
    u = x - math.floor(x)
    pairs = 0
    while u + pairs <= eps:
        pairs += 1
    w1 = v[s] - v[cc]
    w2 = v[p] - v[cc]
    qs = 0.0
    qp = 0.0
    for flank in range(2):
        f = fpos if flank == 0 else fneg
        if f <= 0.0:
            continue
        f *= mu / pairs
        for k in range(pairs):
            pos = s_a + (u + k) * pb if flank == 0 else s_e - (u + k) * pb
            r_s = arm_s + pos
            r_p = arm_p - pos
            ff = f * math.tanh((w1 * r_s + w2 * r_p) * inv_vs)
            qs -= ff * r_s
            qp -= ff * r_p
    out[s] += qs
    out[p] += qp
    out[cc] -= qs + qp


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _pin_friction(v, ring_i, ring_f, n, un, cr, wl, rpitch, arm, rho, rho_d, psi_d):
    """The sliding of one loaded pin of ring n: (tanh(v_t / v_s), (Q - C) . n, (Q - H) . n); the friction force
    on the disc along t = z x n at the contact Q is ff = -mu F tanh(v_t / v_s) (the opposite on the ring), n the unit
    normal
    from the pitch point to the pin centre (un = u . n, cr = u x n in the frame of the disc centre's direction u from
    the housing centre H), wl the pitch point's distance from the pin centre, arm = r_pitch - rho. Q lies on the
    normal, r_pin short of the pin centre, so (Q - C) . n = arm un + wl - r_pin about the disc centre C and
    (Q - H) . n = r_pitch un + wl - r_pin, which are the force's moment arms; the disc slides past the pin at
    v_t = t . (v_C - v_H) + w_disc (Q - C) . n - w_housing (Q - H) . n, t . u = -cr, t . u_perp = un, and
    ff = -mu F tanh(v_t / v_s) does the virtual work ff dv_t (heat -ff v_t >= 0). On ideal orbit kinematics v_t
    = (w_disc - w_housing)(wl - r_pin): the disc turns about the pitch point. A pin that rolls on the disc and slides
    in its groove of the same radius makes the same heat at the same coefficient, so mu covers either."""
    lam = wl - ring_f[n, 5]
    qc_n = arm * un + lam
    qh_n = rpitch * un + lam
    th_d = _val(v, ring_i[n, 3])
    vt = -rho_d * cr + rho * psi_d * un + v[ring_i[n, 1]] * qc_n - th_d * qh_n
    return math.tanh(vt / ring_f[n, RING_FRICTION + 1]), qc_n, qh_n


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _add_sliding(acc_u, acc_c, acc_d, acc_h, w, cr, un, qc_n, qh_n):
    """(acc_u, acc_c, acc_d, acc_h) + w times one pin's direction of sliding in _apply_pin_friction's terms: along
    u (t . u = -cr) and across it (t . u_perp = un) at the disc centre, its moment arms about the disc centre
    ((Q - C) . n) and, negated, about the housing centre ((Q - H) . n): _pin_friction."""
    return acc_u - w * cr, acc_c + w * un, acc_d + w * qc_n, acc_h - w * qh_n


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _apply_pin_friction(out, trig, n, ring_i, e, ux, uy, fr_u, fr_c, fr_md, fr_mh, pt_t, pt_n, pt_dof, pt_rf):
    """Ring n's pins' friction (_pin_friction, summed) as generalized forces: fr_u, fr_c its force on the disc centre
    along u and along u_perp = z x u (the opposite on the housing centre), fr_md its moment on the disc about its
    centre, fr_mh the ring's on the housing about the housing centre."""
    out[ring_i[n, 1]] += fr_md
    if ring_i[n, 3] >= 0:
        out[ring_i[n, 3]] += fr_mh
    orbit = ring_i[n, 7]
    if orbit >= 0:
        out[orbit] += e * fr_c  # the disc centre at e u(q[orbit] + phase) moves along u_perp
    else:
        fx = fr_u * ux - fr_c * uy
        fy = fr_u * uy + fr_c * ux
        point_force(out, trig, ring_i[n, 2], fx, fy, pt_t, pt_n, pt_dof, pt_rf)
        point_force(out, trig, ring_i[n, 4], -fx, -fy, pt_t, pt_n, pt_dof, pt_rf)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _set_friction_row(fric_g, row, trig, n, ring_i, e, ux, uy, g_u, g_c, g_d, g_h, pt_t, pt_n, pt_dof, pt_rf):
    """fric_g[row] = ring n's pins' sum of w J, J each pin's direction of sliding (its friction's generalized
    direction), w its friction's change per unit of the row's deflection: the left vector of the friction's
    tangent on that rank row (see _newmark_steps), in _apply_pin_friction's terms."""
    for k in range(fric_g.shape[1]):
        fric_g[row, k] = 0.0
    _apply_pin_friction(fric_g[row], trig, n, ring_i, e, ux, uy, g_u, g_c, g_d, g_h, pt_t, pt_n, pt_dof, pt_rf)


def _element_forces(q, v, mean_only, out, trig, mesh_cs, kcur, pin_w, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf,
                    brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs, elem,
                    fric_g):
    """out[:] = generalized internal (elastic + damping + contact) forces at (q, v), trig[angle_dofs] holding the
    cos/sin of q there, and mesh_cs[n, :2] those of mesh n's phase (the stepping loop's, fill_mesh_cs), or no rows:
    libm here; returns the potential energy.

    kcur[m, 0:2]: current stiffness and damping of rank row m (sun-planet meshes, then the rings along eps, then
    along rho), 0 out of contact; kcur[m, 2:4]: the coupling of a ring's eps and rho rows; kcur[m, 4]: the row's
    force derivative along its element's phase (see the module doc).
    mean_only: mesh stiffness at its mean and no static-TE excitation (modal analysis, static solutions, S).
    trig (n, 2), kcur (rank rows, 5), pin_w (PIN_W_ROWS, pins): work arrays (force_work).
    elem: no rows (the stepping loop, the iteration matrix), or one row per element, springs, bearings, meshes,
    rings in the tables' order, which gets (deformation, force, extra) as outputs.ELEMENT_OUTPUTS describes.
    fric_g: no rows, or two per rank row (the stepping loop's, with friction at the pins), where the rows of the
    rings with friction get their friction's tangent's left vectors (_set_friction_row): its change with the row's
    deflection in row m, with the deflection's rate in row nr + m.
    """
    out[:] = 0.0
    energy = 0.0
    rec = elem.shape[0] > 0
    fg = fric_g.shape[0] > 0
    e_brg = spr_i.shape[0]
    e_mesh = e_brg + brg_i.shape[0]
    e_ring = e_mesh + mesh_i.shape[0]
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
        if rec:
            elem[n, 0] = d
            elem[n, 1] = f
            elem[n, 2] = 0.0
    for n in range(brg_i.shape[0]):
        pa = brg_i[n, 0]
        pb = brg_i[n, 1]
        ax, ay, avx, avy, arms_a = point_state_arms(q, v, trig, pa, pt_t, pt_n, pt_dof, pt_rf)
        bx, by, bvx, bvy, arms_b = point_state_arms(q, v, trig, pb, pt_t, pt_n, pt_dof, pt_rf)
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
                if rec:
                    elem[e_brg + n, 0] = 0.0
                    elem[e_brg + n, 1] = 0.0
                    elem[e_brg + n, 2] = 0.0
                if brg_f[n, 5] > 0.0 or brg_f[n, 9] > 0.0:
                    _bearing_friction(out, q, v, brg_i, brg_f, n, 0.0)
                continue
            pen = dist - clr
            fx = k * pen * dx / dist + c * (avx - bvx)
            fy = k * pen * dy / dist + c * (avy - bvy)
            energy += 0.5 * k * pen * pen
        if rec:
            elem[e_brg + n, 0] = math.sqrt(dx * dx + dy * dy) - (clr if clr > 0.0 else 0.0)
            elem[e_brg + n, 1] = math.sqrt(fx * fx + fy * fy)
            elem[e_brg + n, 2] = math.atan2(fy, fx)
        point_force_arms(out, pa, -fx, -fy, pt_t, pt_n, pt_dof, arms_a)
        point_force_arms(out, pb, fx, fy, pt_t, pt_n, pt_dof, arms_b)
        if brg_f[n, 3] > 0.0 or brg_f[n, 5] > 0.0 or brg_f[n, 9] > 0.0:
            _bearing_friction(out, q, v, brg_i, brg_f, n, math.sqrt(fx * fx + fy * fy))
    nm = mesh_i.shape[0]
    for n in range(nm):
        s = mesh_i[n, 0]
        p = mesh_i[n, 1]
        cc = mesh_i[n, 2]
        rbs = mesh_f[n, 0]
        rbp = mesh_f[n, 1]
        tc = q[cc]
        nh = int(mesh_f[n, 11])
        cph = 1.0
        sph = 0.0
        if not mean_only and (nh > 0 or mesh_f[n, 9] != 0.0):
            if mesh_cs.shape[0] > 0:
                cph = mesh_cs[n, 0]
                sph = mesh_cs[n, 1]
            else:
                phi = _mesh_phase(q, n, mesh_i, mesh_f)
                cph = math.cos(phi)
                sph = math.sin(phi)
        k, dk = _mesh_k(mesh_f[n, 6], mesh_f[n], MESH_HARM, nh, cph, sph, mean_only)
        c = mesh_f[n, 7]
        half_b = 0.5 * mesh_f[n, 8]
        exc = mesh_f[n, 10]
        dexc = 0.0  # d(exc)/dphi
        if not mean_only and mesh_f[n, 9] != 0.0:
            exc += mesh_f[n, 9] * sph
            dexc = mesh_f[n, 9] * cph
        dr = rbs * (q[s] - tc) + rbp * (q[p] - tc) - exc
        dr_d = rbs * (v[s] - v[cc]) + rbp * (v[p] - v[cc])
        sx, sy, svx, svy = point_state(q, v, trig, mesh_i[n, 3], pt_t, pt_n, pt_dof, pt_rf)
        plx, ply, plvx, plvy = point_state(q, v, trig, mesh_i[n, 4], pt_t, pt_n, pt_dof, pt_rf)
        ct = trig[cc, 0]
        st = trig[cc, 1]
        nx = ct * mesh_f[n, 12] - st * mesh_f[n, 13]
        ny = st * mesh_f[n, 12] + ct * mesh_f[n, 13]
        mx = ct * mesh_f[n, 14] - st * mesh_f[n, 15]
        my = st * mesh_f[n, 14] + ct * mesh_f[n, 15]
        relx = sx - plx
        rely = sy - ply
        relvx = svx - plvx
        relvy = svy - plvy
        fpos = 0.0
        fneg = 0.0
        # each flank's tangent stiffness, damping and force derivative along the mesh phase (0 out of contact)
        kp = 0.0
        cp = 0.0
        php = 0.0
        kn = 0.0
        cn = 0.0
        phn = 0.0
        dpos = dr + nx * relx + ny * rely - half_b
        dneg = -dr + mx * relx + my * rely - half_b
        if half_b == 0.0:
            # no backlash: both flanks touch at zero deflection. Each flank's elastic force is k s(d), s rising C1
            # from 0 at d = -D_MESH to d at d = +D_MESH (_flank_onset), with s(d) - s(-d) = d and s(0) = 0: in torsion
            # the mesh is linear (k dr, its stiffness k at every deflection) and unloaded at no deflection; its
            # damping acts on both flanks' line-of-action velocities at all times, c/2 each (c on the twist, as one
            # loaded flank's). A mesh whose gears translate thus has a smooth stiffness about no load too. With a
            # flank's plain kink at d = 0 and a contact dashpot cut off where its damping would pull (the law with
            # backlash, below), the flank in contact switched every step or two at no load, the iteration's
            # tangent with it, and seed000_prvt in bending-torsional fidelity whirled its sun and planets (their
            # ~17 kHz mode, above the step's band) to a non-finite state within 10-30 ms at the default step
            cp = 0.5 * c
            cn = 0.5 * c
            sd, td, ed = _flank_onset(dpos)
            sn, tn, en = _flank_onset(dneg)
            fpos = cp * (dr_d + nx * relvx + ny * relvy)
            fneg = cn * (-dr_d + mx * relvx + my * relvy)
            fpos += k * sd
            fneg += k * sn
            kp = k * td
            kn = k * tn
            php = dk * sd - k * td * dexc
            phn = dk * sn + k * tn * dexc
            energy += k * (ed + en + 0.1 * D_MESH * D_MESH)  # zero at no deflection; k dr^2 / 2 in torsion
        else:
            # with backlash a flank carries load while its deflection and its force (elastic + damping) are
            # positive; its tangent is that of the force law, so it is zero where the damping would pull and the
            # force is cut off
            if dpos > 0.0:
                fpos = k * dpos + c * (dr_d + nx * relvx + ny * relvy)
                if fpos > 0.0:
                    kp = k
                    cp = c
                    php = dk * dpos - k * dexc
                else:
                    fpos = 0.0
                energy += 0.5 * k * dpos * dpos
            if dneg > 0.0:
                fneg = k * dneg + c * (-dr_d + mx * relvx + my * relvy)
                if fneg > 0.0:
                    kn = k
                    cn = c
                    phn = dk * dneg + k * dexc
                else:
                    fneg = 0.0
                energy += 0.5 * k * dneg * dneg
        # the rank rows: the reverse flank on its own row where the gears translate (its direction is not -grad of
        # the drive flank's deflection there), else both flanks on the drive flank's row (phase derivatives of the
        # net force fpos - fneg along it)
        rev = mesh_i[n, 5]
        if rev >= 0:
            kcur[n, 0] = kp
            kcur[n, 1] = cp
            kcur[n, 4] = php
            kcur[rev, 0] = kn
            kcur[rev, 1] = cn
            kcur[rev, 4] = phn
        else:
            kcur[n, 0] = kp + kn
            kcur[n, 1] = cp + cn
            kcur[n, 4] = php - phn
        fr = fpos - fneg
        if rec:
            elem[e_mesh + n, 0] = dpos
            elem[e_mesh + n, 1] = fr
            # the flank in contact: its deflection positive (no backlash), its force positive (with backlash)
            if half_b == 0.0:
                elem[e_mesh + n, 2] = 1.0 if dpos > 0.0 else (-1.0 if dneg > 0.0 else 0.0)
            else:
                elem[e_mesh + n, 2] = 1.0 if fpos > 0.0 else (-1.0 if fneg > 0.0 else 0.0)
        out[s] -= fr * rbs
        out[p] -= fr * rbp
        out[cc] += fr * (rbs + rbp)
        if mesh_f[n, MESH_FRICTION] > 0.0:
            _mesh_friction(out, q, v, mesh_i, mesh_f, n, fpos, fneg)
        gx = fpos * nx + fneg * mx
        gy = fpos * ny + fneg * my
        point_force(out, trig, mesh_i[n, 3], -gx, -gy, pt_t, pt_n, pt_dof, pt_rf)
        point_force(out, trig, mesh_i[n, 4], gx, gy, pt_t, pt_n, pt_dof, pt_rf)
    for n in range(ring_i.shape[0]):
        kind = ring_i[n, 0]
        drot = ring_i[n, 1]
        hrot = ring_i[n, 3]
        e = ring_f[n, 1]
        zd = ring_f[n, 2]
        zr = ring_f[n, 3]
        ux, uy, rho, rho_d, gr, eps, eps_d, gpx, gpy, psi, psi_d = _ring_pose(q, v, trig, n, ring_i, ring_f, pt_t,
                                                                              pt_n, pt_dof, pt_rf)
        gx = 0.0
        gy = 0.0
        tq = 0.0
        if kind == 0 and ring_f[n, 19] > 0.0:
            # exact reduced form (torsional fidelity, linear pins, no clearance, no pin errors): every loaded pin
            # deflects by l_i eps, so the pin torque is (k eps + c eps') * sum(l_i^2) over the loaded side, a
            # function of the orbit angle within one pin pitch only, tabulated at assembly (ring_tab)
            kp = ring_f[n, 6]
            cpin = ring_f[n, 10]
            l2, dl2 = _pin_table(ring_tab, n, psi - _val(q, hrot), zr, 0 if eps >= 0.0 else 1)
            kcur[nm + n, 0] = 0.0
            kcur[nm + n, 1] = 0.0
            kcur[nm + n, 2] = 0.0
            kcur[nm + n, 3] = 0.0
            kcur[nm + n, 4] = 0.0
            s_ = kp * eps + cpin * eps_d
            if (eps >= 0.0 and s_ > 0.0) or (eps < 0.0 and s_ < 0.0):
                tq = s_ * l2
                gx = tq * gpx
                gy = tq * gpy
                kcur[nm + n, 0] = kp * l2
                kcur[nm + n, 1] = cpin * l2
                kcur[nm + n, 4] = s_ * dl2  # d(pin torque)/d(orbit angle): pins' lever arms along the pitch
            energy += 0.5 * kp * eps * eps * l2
        elif kind == 0:
            rp = ring_f[n, 4]
            kp = ring_f[n, 6]
            clr = ring_f[n, 7]
            expo = ring_f[n, 8]
            cpin = ring_f[n, 10]
            dref = ring_f[n, 17]
            # the pins' tangent stiffness and damping in the plane of (eps, rho): every pin deflects along
            # un grad(rho) + lever grad(eps), so their sum is a 2 x 2 block (ee, er, rr) on those two directions
            ksum = 0.0
            csum = 0.0
            k_er = 0.0
            c_er = 0.0
            k_rr = 0.0
            c_rr = 0.0
            rpitch = e * zr / (zr - zd)
            arm = rpitch - rho
            nz = int(zr)
            loop = True  # the loaded pins' forces by the scalar pass below
            if ring_f[n, 22] > 0.0:
                # equal pins without errors: their normals from the table over one pin pitch (pin_geometry_table),
                # no square root or division per pin
                j, h00, h10, h01, h11 = _pin_slot_weights(ring_tab, psi - _val(q, hrot), zr)
                if expo == 1.0 and clr <= 0.0:
                    # linear pins without clearance: a pin's deflection and force are linear in its normal, so the
                    # sums over the loaded pins are the normals' second moments there (_pin_moments)
                    loop = False
                    rr = rho - e
                    b1 = arm * eps
                    d2x = kp * rr + cpin * rho_d
                    d2y = kp * b1 + cpin * arm * eps_d
                    s_uu, s_uc, s_cc, s_e = _pin_moments(ring_tab, n, j, h00, h10, h01, h11, nz, rr, b1, d2x, d2y)
                    ksum = kp * arm * arm * s_cc
                    csum = cpin * arm * arm * s_cc
                    k_er = kp * arm * s_uc
                    c_er = cpin * arm * s_uc
                    k_rr = kp * s_uu
                    c_rr = cpin * s_uu
                    f_un = d2x * s_uu + d2y * s_uc  # sum of f un over the loaded pins
                    tq = arm * (d2x * s_uc + d2y * s_cc)  # sum of f lever
                    gx = f_un * ux + tq * gpx
                    gy = f_un * uy + tq * gpy
                    energy += 0.5 * kp * s_e
                else:
                    for i in range(nz):
                        un, cr = _pin_normal(ring_tab, n, j, i, nz, h00, h10, h01, h11)
                        lever = arm * cr
                        pin_w[0, i] = (rho - e) * un + lever * eps - clr
                        pin_w[1, i] = lever
                        pin_w[2, i] = un
            else:
                # every pin's deflection, lever arm and radial share, in a loop without branches that the compiler
                # vectorizes (its square roots and divisions run several pins to an instruction); the forces of the
                # loaded pins follow in a second, scalar pass, in the same order
                px = rpitch * ux
                py = rpitch * uy
                if hrot >= 0:
                    cth = trig[hrot, 0]
                    sth = trig[hrot, 1]
                else:
                    cth = 1.0
                    sth = 0.0
                for i in range(nz):
                    cb = cth * ring_cs[n, 0, i] - sth * ring_cs[n, 1, i]
                    sb = sth * ring_cs[n, 0, i] + cth * ring_cs[n, 1, i]
                    perr = ring_pins[n, i]
                    wx = (rp + perr) * cb - px
                    wy = (rp + perr) * sb - py
                    wl = math.sqrt(wx * wx + wy * wy)
                    inv_wl = 1.0 / wl
                    nx = wx * inv_wl
                    ny = wy * inv_wl
                    lever = arm * (ux * ny - uy * nx)
                    un = ux * nx + uy * ny
                    pin_w[0, i] = (rho - e) * un + lever * eps - perr * (cb * nx + sb * ny) - clr
                    pin_w[1, i] = lever
                    pin_w[2, i] = un
                    pin_w[3, i] = wl
            mu = ring_f[n, RING_FRICTION]  # > 0 only on the full pin loop (assembly.pack)
            fr_u = 0.0  # the pins' friction: its force on the disc centre along u and across it, its moments
            fr_c = 0.0
            fr_md = 0.0
            fr_mh = 0.0
            # the same for its tangent's left vectors (fric_g): stiffness and damping parts on the eps and rho rows
            ke_u, ke_c, ke_d, ke_h, ce_u, ce_c, ce_d, ce_h = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            kr_u, kr_c, kr_d, kr_h, cr_u, cr_c, cr_d, cr_h = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            for i in range(nz if loop else 0):
                dlt = pin_w[0, i]
                if dlt <= 0.0:
                    continue
                lever = pin_w[1, i]
                un = pin_w[2, i]
                if expo == 1.0 and clr > 0.0 and dlt < D_SMOOTH:
                    # C1 onset over D_SMOOTH (20 nm) where a clearance closes, so that the implicit iteration does not
                    # chatter on the kink; the force-deflection curve is shifted by D_SMOOTH/2 beyond it
                    kt = kp * dlt / D_SMOOTH
                    fel = 0.5 * kp * dlt * dlt / D_SMOOTH
                    energy += kp * dlt ** 3 / (6.0 * D_SMOOTH)
                elif expo == 1.0:
                    kt = kp
                    fel = kp * (dlt - 0.5 * D_SMOOTH) if clr > 0.0 else kp * dlt
                    energy += 0.5 * kp * dlt * dlt
                    if clr > 0.0:
                        energy += -0.5 * kp * D_SMOOTH * dlt + kp * D_SMOOTH * D_SMOOTH / 6.0
                else:
                    kk = kp * dref ** (1.0 - expo)
                    kt = expo * kk * dlt ** (expo - 1.0)
                    fel = kk * dlt ** expo
                    energy += kk * dlt ** (expo + 1.0) / (expo + 1.0)
                f = fel + cpin * (rho_d * un + lever * eps_d)
                if f <= 0.0:
                    continue
                ksum += kt * lever * lever
                k_er += kt * un * lever
                k_rr += kt * un * un
                csum += cpin * lever * lever
                c_er += cpin * un * lever
                c_rr += cpin * un * un
                gx += f * (un * ux + lever * gpx)
                gy += f * (un * uy + lever * gpy)
                tq += f * lever
                if mu > 0.0:
                    cr = lever / arm
                    sl, qc_n, qh_n = _pin_friction(v, ring_i, ring_f, n, un, cr, pin_w[3, i], rpitch, arm, rho,
                                                   rho_d, psi_d)
                    fr_u, fr_c, fr_md, fr_mh = _add_sliding(fr_u, fr_c, fr_md, fr_mh, -mu * f * sl, cr, un, qc_n,
                                                            qh_n)
                    if fg:
                        # the friction's change with the pin's deflection along grad(eps) (lever) and grad(rho)
                        # (un), and with its rate: mu s kt and mu s c_pin times each, along the same generalized
                        # direction as its force
                        wk = mu * sl * kt
                        wc = mu * sl * cpin
                        ke_u, ke_c, ke_d, ke_h = _add_sliding(ke_u, ke_c, ke_d, ke_h, wk * lever, cr, un, qc_n, qh_n)
                        ce_u, ce_c, ce_d, ce_h = _add_sliding(ce_u, ce_c, ce_d, ce_h, wc * lever, cr, un, qc_n, qh_n)
                        kr_u, kr_c, kr_d, kr_h = _add_sliding(kr_u, kr_c, kr_d, kr_h, wk * un, cr, un, qc_n, qh_n)
                        cr_u, cr_c, cr_d, cr_h = _add_sliding(cr_u, cr_c, cr_d, cr_h, wc * un, cr, un, qc_n, qh_n)
            _set_ring_rank(kcur, nm + n, ring_i[n, 6], ksum, csum, k_er, c_er, k_rr, c_rr, 0.0, 0.0)
            if mu > 0.0:
                _apply_pin_friction(out, trig, n, ring_i, e, ux, uy, fr_u, fr_c, fr_md, fr_mh, pt_t, pt_n, pt_dof,
                                    pt_rf)
                if fg:
                    nk = fric_g.shape[0] // 2  # the damping parts' rows follow the stiffness parts'
                    _set_friction_row(fric_g, nm + n, trig, n, ring_i, e, ux, uy, ke_u, ke_c, ke_d, ke_h, pt_t, pt_n,
                                      pt_dof, pt_rf)
                    _set_friction_row(fric_g, nk + nm + n, trig, n, ring_i, e, ux, uy, ce_u, ce_c, ce_d, ce_h, pt_t,
                                      pt_n, pt_dof, pt_rf)
                    rr_ = ring_i[n, 6]
                    if rr_ >= 0:
                        _set_friction_row(fric_g, rr_, trig, n, ring_i, e, ux, uy, kr_u, kr_c, kr_d, kr_h, pt_t, pt_n,
                                          pt_dof, pt_rf)
                        _set_friction_row(fric_g, nk + rr_, trig, n, ring_i, e, ux, uy, cr_u, cr_c, cr_d, cr_h, pt_t,
                                          pt_n, pt_dof, pt_rf)
        else:
            rb = ring_f[n, 11]
            sa = math.sin(ring_f[n, 12])
            cmesh = ring_f[n, 14]
            half_b = 0.5 * ring_f[n, 15]
            phi = zd * (psi - ring_f[n, 0] - q[drot])
            nh = int(ring_f[n, 16])
            cph = 1.0
            sph = 0.0
            if not mean_only and nh > 0:
                cph = math.cos(phi)
                sph = math.sin(phi)
            k, dk = _mesh_k(ring_f[n, 13], ring_f[n], RING_HARM, nh, cph, sph, mean_only)
            rad = (rho - e) * sa
            rad_d = rho_d * sa
            # each flank in contact deflects along +-rb grad(eps) + sa grad(rho): k_pos and k_neg make the 2 x 2
            # block rb^2 (k+ + k-), rb sa (k+ - k-), sa^2 (k+ + k-)
            k_pos = 0.0
            k_neg = 0.0
            c_pos = 0.0
            c_neg = 0.0
            d_pos = 0.0  # the flanks' deflections in contact, for d(force)/dphi = dk/dphi * deflection
            d_neg = 0.0
            dpos = rb * eps + rad - half_b
            if dpos > 0.0:
                f = k * dpos + cmesh * (rb * eps_d + rad_d)
                if f > 0.0:
                    k_pos = k
                    c_pos = cmesh
                    d_pos = dpos
                    energy += 0.5 * k * dpos * dpos
                    gx += f * (sa * ux + rb * gpx)
                    gy += f * (sa * uy + rb * gpy)
                    tq += f * rb
            dneg = -rb * eps + rad - half_b
            if dneg > 0.0:
                f = k * dneg + cmesh * (-rb * eps_d + rad_d)
                if f > 0.0:
                    k_neg = k
                    c_neg = cmesh
                    d_neg = dneg
                    energy += 0.5 * k * dneg * dneg
                    gx += f * (sa * ux - rb * gpx)
                    gy += f * (sa * uy - rb * gpy)
                    tq -= f * rb
            _set_ring_rank(kcur, nm + n, ring_i[n, 6], rb * rb * (k_pos + k_neg), rb * rb * (c_pos + c_neg),
                           rb * sa * (k_pos - k_neg), rb * sa * (c_pos - c_neg), sa * sa * (k_pos + k_neg),
                           sa * sa * (c_pos + c_neg), dk * rb * (d_pos - d_neg), dk * sa * (d_pos + d_neg))
        if rec:
            elem[e_ring + n, 0] = eps
            elem[e_ring + n, 1] = tq
            elem[e_ring + n, 2] = math.sqrt(gx * gx + gy * gy)
        out[drot] -= tq
        if hrot >= 0:
            out[hrot] += tq * (1.0 + gr)
        orbit = ring_i[n, 7]
        if orbit >= 0:
            out[orbit] += e * (uy * gx - ux * gy)  # point_force of (-gx, -gy) at e u(q[orbit] + phase)
        else:
            point_force(out, trig, ring_i[n, 2], -gx, -gy, pt_t, pt_n, pt_dof, pt_rf)
            point_force(out, trig, ring_i[n, 4], gx, gy, pt_t, pt_n, pt_dof, pt_rf)
    return energy


# The element forces are compiled twice: inlined into the stepping loop (its one call site there, which fills trig
# itself: a call passing ~20 array arguments costs about 0.1 us per torsional step), and as one function that every
# other caller calls (each copy that numba's IR inlining made cost ~40 s of compile time; a cold compile of the kernel
# took 6 min with four; LLVM's inlining of the forceinline copy is cheaper, but one call site needs no more).
_element_forces_inline = njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False,
                              forceinline=FORCE_INLINE)(_element_forces)
_element_forces_called = njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)(_element_forces)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def forces_at_trig(q, v, mean_only, out, trig, kcur, pin_w, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f,
                   mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """internal_forces with trig[angle_dofs] already holding the cos/sin of q there (the iteration matrix's
    difference columns, each of which moves one DOF)."""
    return _element_forces_called(q, v, mean_only, out, trig, trig[:0], kcur, pin_w, spr_i, spr_f, pt_t, pt_n,
                                  pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs,
                                  ring_tab, angle_dofs, kcur[:0], kcur[:0])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def internal_forces(q, v, mean_only, out, trig, kcur, pin_w, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f,
                    mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """out[:] = generalized internal (elastic + damping + contact) forces at (q, v); returns the potential energy.
    trig (n, 2), kcur (rank rows, 5), pin_w (PIN_W_ROWS, pins): work arrays (force_work); see _element_forces."""
    fill_trig(q, trig, angle_dofs)
    return forces_at_trig(q, v, mean_only, out, trig, kcur, pin_w, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i,
                          brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _set_trig_of(q, trig, j, angle_dofs):
    """trig[j] = (cos, sin) of q[j] if j is an angle DOF."""
    for k in range(angle_dofs.shape[0]):
        if angle_dofs[k] == j:
            trig[j, 0] = math.cos(q[j])
            trig[j, 1] = math.sin(q[j])


def force_work(n_dof: int, tables) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The work arrays internal_forces takes for a model of n_dof DOFs with `tables` (assembly.Tables, whole or with
    element classes left out): trig (n_dof, 2), kcur (every rank row the tables write, rank_rows_written; at least
    one row) and pin_w (PIN_W_ROWS, the most pins of a ring)."""
    n_rows = int(rank_rows_written(tables.mesh_i, tables.ring_i))
    return np.zeros((n_dof, 2)), np.zeros((max(n_rows, 1), 5)), np.zeros((PIN_W_ROWS, tables.ring_cs.shape[2]))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _set_dahl_state(q, z_rows, k, brg_i, brg_f):
    """brg_f's Dahl states as recorded at state k (z_rows[k, n], taken at q): the moment of that state, with no
    turning since. Nothing without records (z_rows without rows)."""
    if z_rows.shape[0] == 0:
        return
    for n in range(brg_i.shape[0]):
        if brg_f[n, 6] > 0.0:
            brg_f[n, 7] = z_rows[k, n]
            brg_f[n, 8] = _ring_turn(q, brg_i, n)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def forces_at(q_rows, v_rows, z_rows, out_rows, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i,
              mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """out_rows[k] = internal forces at (q_rows[k], v_rows[k]) for every recorded state k (entries at held DOFs are
    the reactions); z_rows[k]: the bearings' Dahl states there (the run's record), or no rows (none)."""
    n = q_rows.shape[1]
    trig = np.zeros((n, 2))
    kcur = np.zeros((rank_rows_written(mesh_i, ring_i), 5))
    pin_w = np.zeros((PIN_W_ROWS, ring_cs.shape[2]))
    full = _plain(False)
    brg_f = brg_f.copy()
    for k in range(q_rows.shape[0]):
        _set_dahl_state(q_rows[k], z_rows, k, brg_i, brg_f)
        internal_forces(q_rows[k], v_rows[k], full, out_rows[k], trig, kcur, pin_w, spr_i, spr_f, pt_t, pt_n,
                        pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab,
                        angle_dofs)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def element_outputs_at(q_rows, v_rows, z_rows, elem_rows, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f,
                       mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """elem_rows[k, e] = (deformation, force, extra) of element e (springs, bearings, meshes, rings) at the recorded
    state (q_rows[k], v_rows[k]) and Dahl states z_rows[k] (or no rows): the force law of the stepping loop,
    evaluated once more per state."""
    n = q_rows.shape[1]
    trig = np.zeros((n, 2))
    kcur = np.zeros((rank_rows_written(mesh_i, ring_i), 5))
    pin_w = np.zeros((PIN_W_ROWS, ring_cs.shape[2]))
    out = np.zeros(n)
    full = _plain(False)
    brg_f = brg_f.copy()
    for k in range(q_rows.shape[0]):
        _set_dahl_state(q_rows[k], z_rows, k, brg_i, brg_f)
        fill_trig(q_rows[k], trig, angle_dofs)
        _element_forces_called(q_rows[k], v_rows[k], full, out, trig, trig[:0], kcur, pin_w, spr_i, spr_f, pt_t,
                               pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs,
                               ring_tab, angle_dofs, elem_rows[k], kcur[:0])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def rank_vectors(q, v0, trig, ut, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i,
                 ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """ut[m, :] = the direction of rank row m w.r.t. q: a mesh's (loaded-flank) deformation gradient; a ring's
    grad(eps) and, where its disc centre translates, grad(rho) (row ring_i[n, 6]), the plane every pin's (or
    internal-mesh flank's) deflection lies in. v0: a zero vector (work array)."""
    fill_trig(q, trig, angle_dofs)
    ut[:, :] = 0.0
    nm = mesh_i.shape[0]
    for n in range(nm):
        s = mesh_i[n, 0]
        cc = mesh_i[n, 2]
        ut[n, s] += mesh_f[n, 0]
        ut[n, mesh_i[n, 1]] += mesh_f[n, 1]
        ut[n, cc] -= mesh_f[n, 0] + mesh_f[n, 1]
        ct = trig[cc, 0]
        st = trig[cc, 1]
        nx = ct * mesh_f[n, 12] - st * mesh_f[n, 13]
        ny = st * mesh_f[n, 12] + ct * mesh_f[n, 13]
        point_force(ut[n], trig, mesh_i[n, 3], nx, ny, pt_t, pt_n, pt_dof, pt_rf)
        point_force(ut[n], trig, mesh_i[n, 4], -nx, -ny, pt_t, pt_n, pt_dof, pt_rf)
        rev = mesh_i[n, 5]
        if rev >= 0:
            # the reverse flank: -(the torsional part) and the reverse line of action
            ut[rev, s] -= mesh_f[n, 0]
            ut[rev, mesh_i[n, 1]] -= mesh_f[n, 1]
            ut[rev, cc] += mesh_f[n, 0] + mesh_f[n, 1]
            mx = ct * mesh_f[n, 14] - st * mesh_f[n, 15]
            my = st * mesh_f[n, 14] + ct * mesh_f[n, 15]
            point_force(ut[rev], trig, mesh_i[n, 3], mx, my, pt_t, pt_n, pt_dof, pt_rf)
            point_force(ut[rev], trig, mesh_i[n, 4], -mx, -my, pt_t, pt_n, pt_dof, pt_rf)
    for n in range(ring_i.shape[0]):
        ux, uy, rho, rho_d, gr, eps, eps_d, gpx, gpy, psi, psi_d = _ring_pose(q, v0, trig, n, ring_i, ring_f, pt_t,
                                                                              pt_n, pt_dof, pt_rf)
        row = nm + n
        ut[row, ring_i[n, 1]] += 1.0
        if ring_i[n, 3] >= 0:
            ut[row, ring_i[n, 3]] -= 1.0 + gr
        point_force(ut[row], trig, ring_i[n, 2], gpx, gpy, pt_t, pt_n, pt_dof, pt_rf)
        point_force(ut[row], trig, ring_i[n, 4], -gpx, -gpy, pt_t, pt_n, pt_dof, pt_rf)
        rr = ring_i[n, 6]
        if rr >= 0:
            point_force(ut[rr], trig, ring_i[n, 2], ux, uy, pt_t, pt_n, pt_dof, pt_rf)
            point_force(ut[rr], trig, ring_i[n, 4], -ux, -uy, pt_t, pt_n, pt_dof, pt_rf)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def phase_vectors(q, v0, trig, vphi, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i,
                  ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """vphi[p, :] = gradient w.r.t. q of the phase along which element p's stiffness varies: a mesh's mesh phase
    (seed 001's series), a PRVT ring's internal-mesh phase, a cycloid ring's orbit angle relative to the pins (the
    reduced pin form's lever-arm table); zero for a cycloid ring on its full pin loop. Each rank row's force
    derivative along it is kcur[row, 4]. v0: a zero vector (work array)."""
    fill_trig(q, trig, angle_dofs)
    vphi[:, :] = 0.0
    nm = mesh_i.shape[0]
    for n in range(nm):
        vphi[n, mesh_i[n, 0]] += mesh_f[n, 4]
        vphi[n, mesh_i[n, 2]] -= mesh_f[n, 4]
    for n in range(ring_i.shape[0]):
        kind = ring_i[n, 0]
        if kind == 0 and ring_f[n, 19] == 0.0:
            continue
        ux, uy, rho, rho_d, gr, eps, eps_d, gpx, gpy, psi, psi_d = _ring_pose(q, v0, trig, n, ring_i, ring_f, pt_t,
                                                                              pt_n, pt_dof, pt_rf)
        row = nm + n
        scale = ring_f[n, 2] if kind == 1 else 1.0  # PRVT: phi = z_disc (psi - phase - theta_disc)
        point_force(vphi[row], trig, ring_i[n, 2], -scale * uy / rho, scale * ux / rho, pt_t, pt_n, pt_dof, pt_rf)
        point_force(vphi[row], trig, ring_i[n, 4], scale * uy / rho, -scale * ux / rho, pt_t, pt_n, pt_dof, pt_rf)
        if kind == 1:
            vphi[row, ring_i[n, 1]] -= scale
        elif ring_i[n, 3] >= 0:
            vphi[row, ring_i[n, 3]] -= 1.0  # the reduced form's table is over psi - theta_housing


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _iteration_matrix_into(q, v, h, free, cols, mass, fd_step, central, s_mat, fp, fm, qq, vv, trig, kc, pw, spr_i,
                           spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins,
                           ring_cs, ring_tab, angle_dofs):
    """s_mat = M + h/2 C + h^2/4 K on the free DOFs at (q, v) with mean mesh stiffness, its columns c in cols
    (positions in free; the others are left as they are) (fp, fm, qq, vv, trig, kc, pw: work arrays). Column j is
    minus the derivative of the element forces along the Newmark direction of a change of a_j (dq = h^2/4 da,
    dv = h/2 da): by one central difference (central: two force evaluations per column where K and C apart would
    take four), or by one forward difference from the forces at (q, v) (one per column: the in-loop refresh and spin
    update, whose matrix is a few degrees of crank rotation stale by the next anyway; a relative error of about the
    FD step, 1e-9, against the 1e-3-1e-2 contraction rates the staleness gives).
    The cos/sin of the angle DOFs are taken once at q; a column updates only its own DOF's (libm for all of them per
    evaluation was a fifth of a bending-torsional refresh)."""
    nf = free.shape[0]
    for k in range(q.shape[0]):
        qq[k] = q[k]
        vv[k] = v[k]
    fill_trig(q, trig, angle_dofs)
    mean = _plain(True)
    if not central:
        forces_at_trig(q, v, mean, fm, trig, kc, pw, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i,
                       mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
    for c in cols:
        j = free[c]
        d = fd_step[j]
        dv = 2.0 * d / h  # the velocity change that goes with dq = d in one step
        qq[j] = q[j] + d
        vv[j] = v[j] + dv
        _set_trig_of(qq, trig, j, angle_dofs)
        forces_at_trig(qq, vv, mean, fp, trig, kc, pw, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i,
                       mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
        span = d
        if central:
            qq[j] = q[j] - d
            vv[j] = v[j] - dv
            _set_trig_of(qq, trig, j, angle_dofs)
            forces_at_trig(qq, vv, mean, fm, trig, kc, pw, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f,
                           mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
            span = 2.0 * d
        qq[j] = q[j]
        vv[j] = v[j]
        _set_trig_of(qq, trig, j, angle_dofs)
        for r in range(nf):
            s_mat[r, c] = -0.25 * h * h * (fp[free[r]] - fm[free[r]]) / span
        s_mat[c, c] += mass[j]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def iteration_matrix(q, v, h, free, mass, fd_step, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i,
                     mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """S = M + h/2 C + h^2/4 K on the free DOFs (see _iteration_matrix_into), and its inverse."""
    n = q.shape[0]
    nf = free.shape[0]
    s_mat = np.zeros((nf, nf))
    central = _plain(True)
    _iteration_matrix_into(q, v, h, free, np.arange(nf), mass, fd_step, central, s_mat, np.empty(n), np.empty(n),
                           np.empty(n), np.empty(n), np.zeros((n, 2)), np.zeros((rank_rows_written(mesh_i, ring_i), 5)),
                           np.zeros((PIN_W_ROWS, ring_cs.shape[2])), spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i,
                           brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
    return s_mat, np.linalg.inv(s_mat)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _add_friction_tangent(q, v, h, free, s_mat, fric_g, fr_rows, ut, f_work, trig, kc, pw, v0, spr_i, spr_f, pt_t,
                          pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs,
                          ring_tab, angle_dofs):
    """s_mat += the pins' friction's tangent at (q, v) on the free DOFs: sum over the friction rows m (fr_rows) of
    G_m U_m^T, G_m = h^2/4 fric_g[m] + h/2 fric_g[nr + m] (the friction's change with row m's deflection and its
    rate, along the pins' directions of sliding; _element_forces) and U_m the row's direction (rank_vectors). The
    rings stay out of S but for this: their friction follows their pin forces along directions that are not rank
    directions, so the Woodbury update cannot hold it, and without it a torsional run took 2.9-3.1 iterations per
    step instead of 1.0-1.3 (docs/model.md). It changes little along a pin pitch (1-3 % for seed002_rv's pins), so
    the matrix's refreshes keep it close enough. Not symmetric: S's inverse and the Woodbury update do not assume
    it, and the spin updates' crank rows and columns hold none of it. (f_work, trig, kc, pw, v0: work arrays;
    fric_g: two rows per rank row.)"""
    if fr_rows.shape[0] == 0:
        return
    fill_trig(q, trig, angle_dofs)
    full = _plain(False)
    _element_forces_called(q, v, full, f_work, trig, trig[:0], kc, pw, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf,
                           brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs,
                           kc[:0], fric_g)
    rank_vectors(q, v0, trig, ut, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i,
                 ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
    c1 = 0.25 * h * h
    c2 = 0.5 * h
    nk = fric_g.shape[0] // 2
    nf = free.shape[0]
    for m in fr_rows:
        for r in range(nf):
            g = c1 * fric_g[m, free[r]] + c2 * fric_g[nk + m, free[r]]
            if g != 0.0:
                for c in range(nf):
                    s_mat[r, c] += g * ut[m, free[c]]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def friction_tangent_into(q, v, h, free, s_mat, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i,
                          mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """_add_friction_tangent with its own work arrays: s_mat (the iteration matrix on the free DOFs, e.g.
    iteration_matrix's) += the pins' friction's tangent at (q, v). Nothing without friction at the pins."""
    n = q.shape[0]
    work = step_work(q, np.zeros(n), free.shape[0], mesh_i, ring_i, ring_f, ring_cs, _plain(0))  # no spin rows
    _add_friction_tangent(q, v, h, free, s_mat, work.fric_g, work.fr_rows, work.ut, np.empty(n), np.zeros((n, 2)),
                          np.zeros((rank_rows_written(mesh_i, ring_i), 5)), work.pin_w, np.zeros(n), spr_i, spr_f,
                          pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs,
                          ring_tab, angle_dofs)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _spin_update(spin, s_mat, spin_base, s_inv_base, s_inv, a_t, bu, vtb, g):
    """s_inv = the inverse of S0 (the last full refresh's matrix, s_inv_base its inverse, spin_base its columns at
    the spin DOFs, transposed) with its columns at the spin DOFs (positions `spin` in free: the cranks) replaced by
    s_mat's there and its rows there by their transposes (S is symmetric but for the damping forces' dependence on
    the geometry, ~1e-4 of it, and for bearing friction, whose moment on a crank follows the bearing's force: that
    row's change waits for the next full refresh): S0 + U V^T with U = [A, E], V = [E, A0], A the columns'
    changes, A0 the same with their entries at the spin DOFs zeroed, E the unit columns there; by Woodbury from
    S0^-1 (rank 2 per crank) instead of a new inverse (a_t: m x nf, bu, vtb: 2m x nf, g: 2m x 2m work arrays; a_t
    is left holding A0)."""
    nf = s_inv.shape[0]
    m = spin.shape[0]
    for j in range(m):
        for r in range(nf):
            a_t[j, r] = s_mat[r, spin[j]] - spin_base[j, r]
    # bu = (S0^-1 U)^T: S0^-1 a_j, then S0^-1's columns at the spin DOFs
    for j in range(m):
        for r in range(nf):
            bu[j, r] = 0.0
            bu[m + j, r] = s_inv_base[r, spin[j]]
        for c in range(nf):  # a sum of S0^-1's columns, over the entries of a_j (a few DOFs) that are not zero
            acj = a_t[j, c]
            if acj != 0.0:
                for r in range(nf):
                    bu[j, r] += s_inv_base[r, c] * acj
    # from here on a_t holds A0: A with its entries at the spin DOFs zeroed
    for j in range(m):
        for i in range(m):
            a_t[j, spin[i]] = 0.0
    # vtb = V^T S0^-1: S0^-1's rows at the spin DOFs, then A0^T S0^-1 (a sum of S0^-1's rows)
    for j in range(m):
        for c in range(nf):
            vtb[j, c] = s_inv_base[spin[j], c]
            vtb[m + j, c] = 0.0
        for r in range(nf):
            arj = a_t[j, r]
            if arj != 0.0:
                for c in range(nf):
                    vtb[m + j, c] += arj * s_inv_base[r, c]
    # g = I + V^T S0^-1 U, from the columns of S0^-1 U (bu's rows): V's columns are e_spin[i] and a0_i
    for i in range(2 * m):
        for k in range(2 * m):
            if i < m:
                acc = bu[k, spin[i]]
            else:
                acc = 0.0
                for r in range(nf):
                    acc += a_t[i - m, r] * bu[k, r]
            g[i, k] = acc + (1.0 if i == k else 0.0)
    _solve_in_place(g, vtb)  # vtb = (I + V^T S0^-1 U)^-1 V^T S0^-1
    for r in range(nf):
        for c in range(nf):
            s_inv[r, c] = s_inv_base[r, c]
        for k in range(2 * m):
            bkr = bu[k, r]
            for c in range(nf):
                s_inv[r, c] -= bkr * vtb[k, c]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _woodbury(q, free, s_inv, w_t, p_t, ut, ut_ft, vphi, vphi_ft, q_t, m_all_t, v0, trig, spr_i, spr_f, pt_t,
              pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab,
              angle_dofs):
    """Rank directions (ut) at q, their free entries transposed (ut_ft: nf x rank), W^T = (S^-1 U)^T (w_t:
    rank x nf) and P^T = (U^T W)^T (p_t); the phase directions (vphi, vphi_ft transposed) and Q^T = (Vphi^T W)^T
    (q_t: rank x phases) (v0 zeros, trig: work arrays); and m_all_t (nf x n_all), the transpose of the stack of S^-1,
    U^T S^-1 and Vphi^T S^-1 (zero-padded), which gives the stepping loop S^-1 r, U^T S^-1 r and Vphi^T S^-1 r as
    one vector product along the free DOFs.
    Every product is a sum of contiguous rows (_set_transposed_product, _set_sparse_product for the sparse
    directions, skipping their zeros), which the compiler vectorizes: as dot products, each a serial chain of nf
    additions, this took 5.4 us on seed002_rv bending-torsional; now 2.3 us."""
    nf = free.shape[0]
    nr = ut.shape[0]
    nph = vphi.shape[0]
    rank_vectors(q, v0, trig, ut, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i,
                 ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
    phase_vectors(q, v0, trig, vphi, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i,
                  ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
    for c in range(nf):
        for m in range(nr):
            ut_ft[c, m] = ut[m, free[c]]
        for p in range(nph):
            vphi_ft[c, p] = vphi[p, free[c]]
    for k in range(nf):
        for j in range(nf):
            m_all_t[k, j] = s_inv[j, k]
        for j in range(nf, m_all_t.shape[1]):
            m_all_t[k, j] = 0.0
    # U^T S^-1 and Vphi^T S^-1, a row at a time through w_t[0] (sums of S^-1's rows), into m_all_t's columns
    for m in range(nr + nph):
        if m < nr:
            _set_sparse_product(w_t[0], s_inv, ut_ft[:, m])
        else:
            _set_sparse_product(w_t[0], s_inv, vphi_ft[:, m - nr])
        for k in range(nf):
            m_all_t[k, nf + m] = w_t[0, k]
    # W^T = U^T S^-T: sums of the rows of S^-T (m_all_t's first nf columns)
    for m in range(nr):
        _set_sparse_product(w_t[m], m_all_t[:, :nf], ut_ft[:, m])
    # P^T = W^T U and Q^T = W^T Vphi, a row (one of W's columns) at a time
    for b in range(nr):
        _set_transposed_product(p_t[b], ut_ft, w_t[b])
        _set_transposed_product(q_t[b], vphi_ft, w_t[b])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _pivot_row(a, col, m):
    """The row (col or below, of the first m) whose entry in column col is largest in magnitude (partial
    pivoting)."""
    piv = col
    for r in range(col + 1, m):
        if abs(a[r, col]) > abs(a[piv, col]):
            piv = r
    return piv


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _swap_rows(a, i, j, c0, c1):
    """Swap rows i and j of a in columns c0 to c1 - 1."""
    for c in range(c0, c1):
        t = a[i, c]
        a[i, c] = a[j, c]
        a[j, c] = t


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _solve_augmented(g, m):
    """Solve the m x m system whose right-hand side is column m of g (m x (m + 1)), in place, by Gaussian
    elimination with partial pivoting; the solution is left in that column. One array, so that the compiled loops
    over a few rows carry no aliasing checks between the matrix and the right-hand side (the Woodbury system of
    each Newton correction: 4 to 10 rows). Inlined where m is a constant, the loops are unrolled (_woodbury_solve)."""
    for col in range(m):
        piv = _pivot_row(g, col, m)
        if piv != col:
            _swap_rows(g, col, piv, col, m + 1)
        inv_p = 1.0 / g[col, col]
        g[col, col] = inv_p  # kept for the back substitution: no division in its serial chain
        for r in range(col + 1, m):
            f = g[r, col] * inv_p
            for c in range(col + 1, m + 1):
                g[r, c] -= f * g[col, c]
    for r in range(m - 1, -1, -1):
        acc = g[r, m]
        for j in range(r + 1, m):
            acc -= g[r, j] * g[j, m]
        g[r, m] = acc * g[r, r]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _solve_in_place(a, b):
    """Solve a x = b for the columns of b (m x k) in place: Gaussian elimination with partial pivoting, a few tens
    of rows at most; a is overwritten, x is returned in b (b = the identity gives the inverse)."""
    m = a.shape[0]
    k = b.shape[1]
    for col in range(m):
        piv = _pivot_row(a, col, m)
        if piv != col:
            _swap_rows(a, col, piv, 0, m)
            _swap_rows(b, col, piv, 0, k)
        for r in range(col + 1, m):
            f = a[r, col] / a[col, col]
            for c in range(col, m):
                a[r, c] -= f * a[col, c]
            for c in range(k):
                b[r, c] -= f * b[col, c]
    # back substitution a row of b at a time (contiguous, so the loops over its columns vectorize; each entry is
    # reduced over j in the same order as a column-at-a-time loop would)
    for r in range(m - 1, -1, -1):
        for j in range(r + 1, m):
            arj = a[r, j]
            for c in range(k):
                b[r, c] -= arj * b[j, c]
        d_rr = a[r, r]
        for c in range(k):
            b[r, c] = b[r, c] / d_rr


# The stepping loop's work arrays, allocated by newmark_chunk and handed to _newmark_steps by name, as one argument
# (38 positional arrays before, which had to be listed in the same order in both places; this is bit-identical and
# as fast).
StepWork = namedtuple("StepWork", ["q1", "v1", "f", "r", "allv", "a1", "trig", "kcur", "ut", "w_t", "p_t", "gz",
                                   "a_old", "v0", "fp", "fm", "qq", "vv", "s_mat", "kc", "kprev", "pin_w", "m_all_t",
                                   "partner", "ut_ft", "vphi", "vphi_ft", "q_t", "pin_rows", "base_q", "base_trig",
                                   "mesh_cs", "mesh_base", "all_cols", "spin_a_t", "spin_bu", "spin_vtb", "spin_g",
                                   "fric_g", "fr_rows"])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _woodbury_system(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nr, nph):
    """The Woodbury system I + D P (with the phase terms) into gz[:, :nr] and its right-hand side D U^T x0 into
    gz[:, nr], from allv = (x0, U^T x0, Vphi^T x0) and the rank rows' current stiffness and damping (kcur)."""
    # Woodbury: (S0 + U D U^T)^-1 r = x0 - W (I + D P)^-1 D U^T x0, D = h^2/4 K + h/2 C of the rank
    # rows: diagonal, but for the 2 x 2 (eps, rho) block of a disc whose centre translates (partner rows).
    # Each element's stiffness and damping act along the same directions, so the update is exact for both.
    for mi in range(nr):
        dm = c1 * kcur[mi, 0] + c2 * kcur[mi, 1]
        zi = dm * allv[nf + mi]
        pm = partner[mi]
        dx = 0.0
        if pm >= 0:
            dx = c1 * kcur[mi, 2] + c2 * kcur[mi, 3]
            zi += dx * allv[nf + pm]
        else:
            pm = mi
        # the row's force changing along its element's phase (a mesh's stiffness along its cycle, the pins'
        # lever arms along the pitch): a term U_mi d V_phase^T, whose phase direction is not a rank row
        dph = c1 * kcur[mi, 4]
        ph = mi if mi < nph else partner[mi]
        zi += dph * allv[nf + nr + ph]
        for mj in range(nr):
            gz[mi, mj] = dm * p_t[mj, mi] + dx * p_t[mj, pm] + dph * q_t[mj, ph]
        gz[mi, nr] = zi
        gz[mi, mi] += 1.0


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _solve_augmented_unpivoted(g, m):
    """_solve_augmented without pivoting: True if every pivot was at least PIVOT_MIN in magnitude (and finite), else
    False, g then holding no solution. Branch-free (a small pivot is only noted), so that the unrolled elimination
    pipelines (the pivot searches and row swaps took half of a Newton correction's Woodbury solve). Its loops repeat
    _solve_augmented's on purpose: shared through two more inlined helpers, they made a correction's algebra 0.04 us
    slower in both fidelities (bench_step_parts --baseline, the outputs bit-identical)."""
    small = False
    for col in range(m):
        p = g[col, col]
        small |= not abs(p) >= PIVOT_MIN  # also a NaN
        inv_p = 1.0 / p
        g[col, col] = inv_p
        for r in range(col + 1, m):
            f = g[r, col] * inv_p
            for c in range(col + 1, m + 1):
                g[r, c] -= f * g[col, c]
    for r in range(m - 1, -1, -1):
        acc = g[r, m]
        for j in range(r + 1, m):
            acc -= g[r, j] * g[j, m]
        g[r, m] = acc * g[r, r]
    return not small


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _woodbury_solve_pivoted(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nph):
    """The Woodbury system built again and solved with partial pivoting: the fallback of _woodbury_solve (called,
    not inlined: it is never the hot path; its size is gz's rows, not an argument, so that the stepping loop's
    constant sizes do not compile a version of it each)."""
    nr = gz.shape[0]
    _woodbury_system(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nr, nph)
    _solve_augmented(gz, nr)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", forceinline=FORCE_INLINE)
def _woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nr, nph):
    """z = (I + D P)^-1 D U^T x0 (with the phase terms) into gz[:, nr], from allv = (x0, U^T x0, Vphi^T x0) and the
    rank rows' current stiffness and damping (kcur). Inlined with nr a constant (the number of rank rows: 4 to 10 for
    the presets), the compiler unrolls its loops. Measured when it was introduced (round 10, when bending-torsional
    fidelity had 6 rows; 8-10 since round 14): a 6-row system built and solved in ~92 instead of ~161 ns (alone);
    seed002_rv's steps ~8 % faster torsional (4 rows), ~4 % bending-torsional (6 rows), outputs bit-identical.

    Eliminated without pivoting (round 16): with D positive semi-definite (each row's c1 k + c2 c >= 0, a disc's
    2 x 2 block a sum of the pins' outer products) and P = U^T S^-1 U symmetric positive definite, I + D P is similar
    to I + D^1/2 P D^1/2, whose pivots are all at least 1; the phase terms perturb that little. Measured at every
    5th recorded state of all presets in both fidelities (1215 rpm rated, 100 rpm 3 %, 1215 rpm no load, 15 rpm
    reversed): the least pivot 1.000, conditions up to 115. Returns False where a pivot was under PIVOT_MIN (or not
    finite): the caller then solves again with pivoting (_woodbury_solve_pivoted; a call made from here instead, the
    solve took 0.25 instead of 0.15-0.19 us, 8 rows). The correction is the simplified Newton's, whose converged
    state the residual alone sets."""
    _woodbury_system(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nr, nph)
    return _solve_augmented_unpivoted(gz, nr)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def rank_row_partners(mesh_i, ring_i):
    """Per rank row: its partner row (a ring's eps row <-> its rho row; a mesh's reverse-flank row -> the mesh's
    row n, whose phase it shares, with no 2 x 2 coupling: kcur[row, 2:4] stays 0; -1: none), and whether it carries a
    cycloid stage's pins (1: their loaded set jumps, K_JUMP)."""
    nr = n_rank_rows(mesh_i, ring_i)
    partner = np.full(nr, -1, dtype=np.int64)
    for k in range(mesh_i.shape[0]):
        if mesh_i[k, 5] >= 0:
            partner[mesh_i[k, 5]] = k
    pin_rows = np.zeros(nr, dtype=np.int64)
    for k in range(ring_i.shape[0]):
        if ring_i[k, 6] >= 0:
            partner[mesh_i.shape[0] + k] = ring_i[k, 6]
            partner[ring_i[k, 6]] = mesh_i.shape[0] + k
        if ring_i[k, 0] == 0:
            pin_rows[mesh_i.shape[0] + k] = 1
            if ring_i[k, 6] >= 0:
                pin_rows[ring_i[k, 6]] = 1
    return partner, pin_rows


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def step_work(q, a, nf, mesh_i, ring_i, ring_f, ring_cs, n_spin):
    """The stepping loop's work arrays (StepWork) for a model at (q, a) with nf free DOFs, these meshes and rings
    and n_spin spin DOFs: newmark_chunk's, and the benchmark's of its parts (bench/bench_step_parts.py). fr_rows:
    the rank rows of the rings whose pins have friction (their eps rows, then their rho rows), fric_g their
    friction's tangent's left vectors (two rows per rank row, none without friction: _add_friction_tangent)."""
    n = q.shape[0]
    nr = n_rank_rows(mesh_i, ring_i)
    nph = mesh_i.shape[0] + ring_i.shape[0]  # phase directions: one per mesh and ring
    partner, pin_rows = rank_row_partners(mesh_i, ring_i)
    # S^-1 r, U^T S^-1 r and Vphi^T S^-1 r in one product (m_all_t), its length padded to whole vectors of 8
    n_all = 8 * ((nf + nr + nph + 7) // 8)
    nfr = 0
    for k in range(ring_i.shape[0]):
        if ring_f[k, RING_FRICTION] > 0.0:
            nfr += 2 if ring_i[k, 6] >= 0 else 1
    fr_rows = np.zeros(nfr, dtype=np.int64)
    g = 0
    for k in range(ring_i.shape[0]):
        if ring_f[k, RING_FRICTION] > 0.0:
            fr_rows[g] = mesh_i.shape[0] + k
            g += 1
    for k in range(ring_i.shape[0]):
        if ring_f[k, RING_FRICTION] > 0.0 and ring_i[k, 6] >= 0:
            fr_rows[g] = ring_i[k, 6]
            g += 1
    g_rows = 2 * nr if nfr > 0 else 0  # fric_g's: two per rank row (stiffness, damping) with friction, else none
    return StepWork(
        q1=np.empty(n),
        v1=np.empty(n),
        f=np.empty(n),
        r=np.empty(nf),
        allv=np.zeros(n_all),
        a1=np.empty(n),
        trig=np.zeros((n, 2)),
        kcur=np.zeros((nr, 5)),
        ut=np.zeros((nr, n)),
        w_t=np.zeros((nr, nf)),
        p_t=np.zeros((nr, nr)),
        gz=np.zeros((nr, nr + 1)),
        a_old=a.copy(),
        v0=np.zeros(n),
        fp=np.empty(n),
        fm=np.empty(n),
        qq=np.empty(n),
        vv=np.empty(n),
        s_mat=np.zeros((nf, nf)),
        kc=np.zeros((nr, 5)),
        kprev=np.zeros(nr),
        pin_w=np.zeros((PIN_W_ROWS, ring_cs.shape[2])),
        m_all_t=np.zeros((nf, n_all)),
        partner=partner,
        ut_ft=np.zeros((nf, nr)),
        vphi=np.zeros((nph, n)),
        vphi_ft=np.zeros((nf, nph)),
        q_t=np.zeros((nr, nph)),
        pin_rows=pin_rows,
        base_q=q.copy(),
        base_trig=np.zeros((n, 2)),
        mesh_cs=np.zeros((mesh_i.shape[0], 3)),
        mesh_base=np.zeros((mesh_i.shape[0], 3)),
        all_cols=np.arange(nf),
        spin_a_t=np.zeros((n_spin, nf)),
        spin_bu=np.zeros((2 * n_spin, nf)),
        spin_vtb=np.zeros((2 * n_spin, nf)),
        spin_g=np.zeros((2 * n_spin, 2 * n_spin)),
        fric_g=np.zeros((g_rows, n)),
        fr_rows=fr_rows,
    )


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def newmark_chunk(q, v, a, h, n_steps, free, s_inv, mass, held, held_q, held_v, held_a, ext, tol_q, max_iter,
                  refresh_every, refresh_state, spin, spin_every, s_inv_base, spin_base, fd_step, ctrl, ctrl_sp,
                  record_every, rec_q, rec_v, rec_a, rec_u, ref_brg_f, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i,
                  brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs):
    """Advance (q, v, a) in place by n_steps of size h.

    held: DOFs whose motion is imposed, with held_q/v/a[step, k] at the end of each step; ext[step, :] external
    generalized forces (N or Nm) at the step's end, or one row: constant over the chunk (as ctrl_sp may be).
    refresh_every > 0: re-linearize S every that many steps (s_inv is updated in place), with the bearings'
    clearances closed (ref_brg_f, where the Dahl bearings hold their states, copied in first); s_inv_base keeps
    that inverse and spin_base (len(spin) x nf) the matrix's columns at the spin DOFs (the cranks, positions `spin`
    in free). spin_every > 0: in between, every that many steps, only those columns (and by symmetry the rows) are
    re-linearized, and s_inv follows by a rank-2-per-crank update of s_inv_base (_spin_update): the cranks'
    eccentrics are what turns fast. refresh_state[0] and [1] count the steps since the last of each across calls,
    so that chunks shorter than the intervals (a node's control periods) refresh too.
    Every `record_every`-th step end is written to rec_q/v/a and rec_u (the drive's motor torque and the load's brake
    torque, then, in any columns beyond those two, every bearing's Dahl state); the internal forces of recorded
    states come from `forces_at` on demand.
    Returns (iterations, worst iteration count, steps that hit max_iter).

    Each step's iteration stops by the test of Hairer & Wanner (Solving ODEs II, sec. IV.8, the simplified Newton
    of RADAU5): the error left after a correction dq is about eta |dq|, eta = theta / (1 - theta) with theta the
    observed contraction rate (on a step's first correction, the previous step's eta doubled, ETA_GROWTH, or 1 when a
    contact changed: K_JUMP). Since the meshes' and the rings' stiffness and damping are exact in the Woodbury
    update, theta is small and most steps stop after one correction.

    The rig's digital controllers run at the step rate on the state at the start of each step (one-step delay, as a
    sampled drive): ctrl = (drive mode 0 none / 1 speed PI / 2 position P + speed PI, drive DOF, kp [Nm s/rad],
    ki [Nm/rad], kp_pos [1/s], torque limit [Nm], integrator state [Nm, in/out], load mode 0 commanded / 1 brake,
    load DOF, brake torque [Nm], brake smoothing speed [rad/s]); ctrl_sp[step] = (position, speed) setpoints.

    S and the Woodbury terms: the meshes and the rings are never in S; their whole current stiffness and damping
    enter through the rank update (but for the pins' friction's tangent, which S holds: _add_friction_tangent). A
    mesh acts along its deformation gradient (rank one). Every pin of a cycloid stage, and each flank of a PRVT
    internal mesh, deflects along a combination of the disc's grad(eps) and grad(rho) (rho: the distance of the disc
    centre from the housing centre): a 2 x 2 block per disc on those two directions,
    whatever the contact state (gap, one flank, the other, any set of pins), which is one rank row in torsional
    fidelity, where the disc centre stays on its orbit (grad(rho) = 0). The update leaves out only the turning of
    the pins' normals over a step (geometric stiffness, ~1e-4 of the pins'). In bending-torsional fidelity the
    directions turn with the cranks: they are recomputed with S at every refresh and spin update.
    """
    # the work arrays live here; the stepping loop and everything it calls run without reference counting
    # (_nrt=False): numba's atomic incref/decref of ~20 array arguments per force evaluation cost more than the
    # elements themselves (a torsional force evaluation: 1.4 us with them, 0.6 us without)
    work = step_work(q, a, free.shape[0], mesh_i, ring_i, ring_f, ring_cs, spin.shape[0])
    return _newmark_steps(q, v, a, h, n_steps, free, s_inv, mass, held, held_q, held_v, held_a, ext, tol_q, max_iter,
                          refresh_every, refresh_state, spin, spin_every, s_inv_base, spin_base, fd_step, ctrl, ctrl_sp,
                          record_every, rec_q, rec_v, rec_a, rec_u, ref_brg_f, work, spr_i, spr_f, pt_t, pt_n, pt_dof,
                          pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs,
                          mesh_i[:0], mesh_f[:0], ring_i[:0], ring_f[:0])


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _newmark_steps(q, v, a, h, n_steps, free, s_inv, mass, held, held_q, held_v, held_a, ext, tol_q, max_iter,
                   refresh_every, refresh_state, spin, spin_every, s_inv_base, spin_base, fd_step, ctrl, ctrl_sp,
                   record_every, rec_q, rec_v, rec_a, rec_u, ref_brg_f, work, spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf,
                   brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs, no_mesh_i,
                   no_mesh_f, no_ring_i, no_ring_f):
    """The stepping loop of newmark_chunk, on its work arrays (work: StepWork; allv = m_all_t^T r: S^-1 r, then
    U^T S^-1 r, then Vphi^T S^-1 r; gz: the Woodbury system with its right-hand side as the last column)."""
    q1 = work.q1
    v1 = work.v1
    f = work.f
    r = work.r
    allv = work.allv
    a1 = work.a1
    trig = work.trig
    kcur = work.kcur
    ut = work.ut
    w_t = work.w_t
    p_t = work.p_t
    gz = work.gz
    a_old = work.a_old
    v0 = work.v0
    fp = work.fp
    fm = work.fm
    qq = work.qq
    vv = work.vv
    s_mat = work.s_mat
    kc = work.kc
    kprev = work.kprev
    pin_w = work.pin_w
    m_all_t = work.m_all_t
    partner = work.partner
    ut_ft = work.ut_ft
    vphi = work.vphi
    vphi_ft = work.vphi_ft
    q_t = work.q_t
    pin_rows = work.pin_rows
    base_q = work.base_q
    base_trig = work.base_trig
    mesh_cs = work.mesh_cs
    mesh_base = work.mesh_base
    all_cols = work.all_cols
    spin_a_t = work.spin_a_t
    spin_bu = work.spin_bu
    spin_vtb = work.spin_vtb
    spin_g = work.spin_g
    fric_g = work.fric_g
    fr_rows = work.fr_rows
    n = q.shape[0]
    nf = free.shape[0]
    nh = held.shape[0]
    nr = kcur.shape[0]
    c1 = 0.25 * h * h
    c2 = 0.5 * h
    nph = vphi.shape[0]
    _woodbury(q, free, s_inv, w_t, p_t, ut, ut_ft, vphi, vphi_ft, q_t, m_all_t, v0, trig, spr_i, spr_f, pt_t, pt_n,
              pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
    total_iter = 0
    worst = 0
    unconverged = 0
    dahl = False  # any bearing with Dahl's friction law, whose state goes on with each accepted step
    for k in range(brg_i.shape[0]):
        if brg_f[k, 6] > 0.0:
            dahl = True
    n_z = rec_u.shape[1] - 2  # recorded Dahl states (rec_u[:, 2:]: every bearing's z), none without
    rec = 0
    drive_mode = int(ctrl[0])
    ddof = int(ctrl[1])
    load_mode = int(ctrl[7])
    ldof = int(ctrl[8])
    u_drive = 0.0
    u_load = 0.0
    k_drive = -1  # the drive's and the load's rows among the free DOFs (-1: held, or no such DOF)
    k_load = -1
    for k in range(nf):
        if free[k] == ddof:
            k_drive = k
        if free[k] == ldof:
            k_load = k
    eta = 1.0
    prev_dq = 0.0
    to_record = record_every  # steps to the next recorded one (a countdown instead of a modulo per step)
    # the cos/sin of the angle DOFs near each step's start (base_trig at base_q: exact at the chunk's start, then the
    # previous step's last iterate): each force evaluation turns them through the few milliradians an iterate has
    # moved (fill_trig_near), instead of 16 libm calls, a quarter of a torsional step; re-anchored exactly every
    # TRIG_ANCHOR_EVERY steps (the turns' roundoff grows by ~1e-16 per step in between). The meshes' phases the same
    # way (mesh_base: cos, sin, phase), instead of a cosine and a sine per mesh and evaluation (a tenth of a step)
    _set_exact_trig_base(q, trig, mesh_cs, base_q, base_trig, mesh_base, angle_dofs, mesh_i, mesh_f)
    for step in range(n_steps):
        if drive_mode > 0:
            sp_row = step if ctrl_sp.shape[0] > 1 else 0
            w_ref = ctrl_sp[sp_row, 1]
            if drive_mode == 2:
                w_ref += ctrl[4] * (ctrl_sp[sp_row, 0] - q[ddof])
            err = w_ref - v[ddof]
            integ = ctrl[6] + ctrl[3] * err * h
            u_drive = ctrl[2] * err + integ
            tmax = ctrl[5]
            if u_drive > tmax:
                u_drive = tmax
            elif u_drive < -tmax:
                u_drive = -tmax
            else:
                ctrl[6] = integ  # anti-windup: integrate only while not saturated
        if load_mode == 1:
            u_load = -ctrl[9] * math.tanh(v[ldof] / ctrl[10])
        full = refresh_every > 0 and refresh_state[0] >= refresh_every
        if full or (spin_every > 0 and refresh_state[1] >= spin_every):
            # rotating load paths: re-linearize the iteration matrix (all of it, or the cranks' columns and rows)
            # and the rank directions
            refresh_state[1] = 0
            cols = spin
            if full:
                refresh_state[0] = 0
                cols = all_cols
            forward = _plain(False)
            if dahl:  # the Dahl bearings' states where it linearizes (brg_f's, taken at the accepted state q)
                for k in range(brg_i.shape[0]):
                    ref_brg_f[k, 7] = brg_f[k, 7]
            _iteration_matrix_into(q, v, h, free, cols, mass, fd_step, forward, s_mat, fp, fm, qq, vv, trig, kc, pin_w,
                                   spr_i, spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, ref_brg_f, no_mesh_i, no_mesh_f,
                                   no_ring_i, no_ring_f, ring_pins, ring_cs, ring_tab, angle_dofs)
            if full:
                _add_friction_tangent(q, v, h, free, s_mat, fric_g, fr_rows, ut, fp, trig, kc, pin_w, v0, spr_i,
                                      spr_f, pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f,
                                      ring_pins, ring_cs, ring_tab, angle_dofs)
                for j_ in range(spin.shape[0]):
                    for r_ in range(nf):
                        spin_base[j_, r_] = s_mat[r_, spin[j_]]
                for r_ in range(nf):
                    for c_ in range(nf):
                        s_inv[r_, c_] = 1.0 if r_ == c_ else 0.0
                _solve_in_place(s_mat, s_inv)
                for r_ in range(nf):
                    for c_ in range(nf):
                        s_inv_base[r_, c_] = s_inv[r_, c_]
            else:
                _spin_update(spin, s_mat, spin_base, s_inv_base, s_inv, spin_a_t, spin_bu, spin_vtb, spin_g)
            _woodbury(q, free, s_inv, w_t, p_t, ut, ut_ft, vphi, vphi_ft, q_t, m_all_t, v0, trig, spr_i, spr_f,
                      pt_t, pt_n, pt_dof, pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs,
                      ring_tab, angle_dofs)
        refresh_state[0] += 1
        refresh_state[1] += 1
        ext_row = step if ext.shape[0] > 1 else 0
        # predictor: linear extrapolation of the acceleration (plain a_n on a chunk's first step)
        for k in range(n):
            a1[k] = 2.0 * a[k] - a_old[k]
            a_old[k] = a[k]
        for k in range(nh):
            a1[held[k]] = held_a[step, k]
        it = 0
        theta_it = 0.0
        relax = 1.0
        while True:
            _newmark_state(q, v, a, a1, h, c1, c2, held, held_q, held_v, step, q1, v1)
            fill_trig_near(q1, trig, base_q, base_trig, angle_dofs)
            fill_mesh_cs(q1, mesh_cs, mesh_base, mesh_i, mesh_f, False)
            _element_forces_inline(q1, v1, False, f, trig, mesh_cs, kcur, pin_w, spr_i, spr_f, pt_t, pt_n, pt_dof,
                                   pt_rf, brg_i, brg_f, mesh_i, mesh_f, ring_i, ring_f, ring_pins, ring_cs, ring_tab,
                                   angle_dofs, kcur[:0], kcur[:0])
            if it == 0:
                # a contact made or lost since the last step (a mesh or a disc's pins taking up or losing load,
                # pins entering or leaving a disc's loaded set) makes the carried eta stale: re-measure the
                # contraction on this step. A mesh's (or PRVT internal mesh's) stiffness also moves along its
                # cycle, smoothly, by up to tens of percent per step at speed: only its contact or loss counts.
                for mi in range(nr):
                    k_new = kcur[mi, 0]
                    k_old = kprev[mi]
                    if (k_new == 0.0) != (k_old == 0.0):
                        eta = 1.0
                    elif pin_rows[mi] and abs(k_new - k_old) > K_JUMP * max(abs(k_new), abs(k_old)):
                        eta = 1.0
                    kprev[mi] = k_new
            for k in range(nf):
                d = free[k]
                r[k] = f[d] + ext[ext_row, d] - mass[d] * a1[d]
            if k_drive >= 0:
                r[k_drive] += u_drive
            if k_load >= 0:
                r[k_load] += u_load
            # x0 = S^-1 r, y = U^T x0 and yphi = Vphi^T x0 in one product: allv = (x0, y, yphi)
            _set_transposed_product(allv, m_all_t, r)
            # the Woodbury system and its solution z (gz[:, nr]), unrolled for the presets' numbers of rank rows
            if nr == 8:
                solved = _woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, 8, nph)
            elif nr == 4:
                solved = _woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, 4, nph)
            elif nr == 10:
                solved = _woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, 10, nph)
            elif nr == 5:
                solved = _woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, 5, nph)
            else:
                solved = _woodbury_solve(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nr, nph)
            if not solved:  # a pivot under PIVOT_MIN: with pivoting (never seen in the presets' runs)
                _woodbury_solve_pivoted(gz, kcur, allv, p_t, q_t, partner, c1, c2, nf, nph)
            # a contact set that flips between iterates (a disc crossing its pin clearance at a torque reversal)
            # makes a cycle that full corrections never leave: halve the corrections each time the iteration
            # stops contracting (down to 1/16), and double them again while it contracts well. Judged by the
            # contraction a full correction would have had: corrections scaled by relax leave 1 - relax of the error
            # even where Newton converges, so the observed rate alone would never let relax grow back (it stayed
            # at 1/16 with theta ~ 0.94 until the iteration limit: seed000_prvt's internal meshes)
            if it >= 2:
                theta_full = (theta_it - (1.0 - relax)) / relax
                if theta_full >= 0.5:
                    relax = max(0.0625, 0.5 * relax)
                elif theta_full < 0.25:
                    relax = min(1.0, 2.0 * relax)
            _add_transposed_product(allv, w_t, gz[:, nr], -1.0)  # x0 -= W z
            worst_dq = 0.0
            for k in range(nf):
                acc = allv[k] * relax
                a1[free[k]] += acc
                dq = abs(acc) * c1
                if dq > worst_dq:
                    worst_dq = dq
            it += 1
            # stopping test of Hairer & Wanner (simplified Newton, RADAU5): the error left after this correction is
            # about eta |dq|, eta = theta / (1 - theta), theta the observed contraction rate; on a step's first
            # correction eta is the previous step's times ETA_GROWTH (RADAU5: ** 0.8), at least ETA_FLOOR. Never
            # stricter than |dq| <= tol.
            if it > 1 and prev_dq > 0.0:
                theta_it = worst_dq / prev_dq
                eta = theta_it / (1.0 - theta_it) if theta_it < 0.5 else 1.0
            elif it == 1:
                eta = min(1.0, max(eta, ETA_FLOOR) * ETA_GROWTH)
            prev_dq = worst_dq
            if eta * worst_dq <= tol_q or worst_dq <= tol_q:
                break
            if it >= max_iter:
                unconverged += 1
                break
        # the next step's trig base: the last iterate and the cos/sin its force evaluation used (it differs from
        # the accepted state by the last correction, ~tol_q), or the accepted state itself, exact, every
        # TRIG_ANCHOR_EVERY steps
        anchor = (step + 1) % TRIG_ANCHOR_EVERY == 0
        if not anchor:
            _set_trig_base(q1, trig, mesh_cs, base_q, base_trig, mesh_base, angle_dofs)
        _newmark_accept(q, v, a, a1, h, c1, c2, held, held_q, held_v, step)
        if dahl:
            _dahl_accept(q, brg_i, brg_f)
        if anchor:
            _set_exact_trig_base(q, trig, mesh_cs, base_q, base_trig, mesh_base, angle_dofs, mesh_i, mesh_f)
        total_iter += it
        if it > worst:
            worst = it
        to_record -= 1
        if to_record == 0:
            to_record = record_every
            for k in range(n):
                rec_q[rec, k] = q[k]
                rec_v[rec, k] = v[k]
                rec_a[rec, k] = a[k]
            rec_u[rec, 0] = u_drive
            rec_u[rec, 1] = u_load
            for k in range(n_z):
                rec_u[rec, 2 + k] = brg_f[k, 7]
            rec += 1
    return total_iter, worst, unconverged
