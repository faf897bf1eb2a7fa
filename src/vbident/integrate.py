"""Time integration of the coupled vehicle-bridge equations, batched over parameter sets.

The coupled system (paper Eq. 18-25) in modal coordinates ``xi`` (m modes, unit modal mass)
and vehicle DOFs ``u`` (all vehicles stacked):

    xi'' + 2 zeta omega xi' + omega^2 xi = - sum_j N_j^T F_j                    (Eq. 8, 21, 23)
    M_v u'' + C_v u' + K_v u             =   g + sum_j a_j^T F_j                (Eq. 3, 22)
    F_j = -k_j Delta_j - c_j Delta_j',  F_j := 0 if that is negative (lift-off)  (Eq. 18)
    Delta_j  = a_j u - N_j xi - r_j
    Delta_j' = a_j u' - N_j xi' - V_j N'_j xi - r'_j V_j                         (Eq. 16)

``N_j = Phi(x_j(t), y_j)`` (1 x m) is the bridge shape at wheel j (zero off the bridge),
``N'_j`` its x-derivative (the convective term of Eq. 18), ``r_j`` the road elevation under the
wheel and ``r'_j V_j`` its rate. Gathering the terms of F_j gives exactly the paper's time-varying
coupling matrices C_b-b, C_b-v, C_v-b, K_b-vb, K_b-cb, K_b-v, K_v-b, K_v-cb and the road forces
F_b-r, F_b-cr, F_v-r, F_v-cr of Eq. 24-25; the kernels never form them because the coupling is
low rank (one row and column per wheel).

Three integrators, all compiled with numba and parallel over the batch (the default is
``exact``, :func:`exact_kernel`, whose step is documented there and in docs/model.md):

* ``newmark``: Newmark average acceleration (beta = 1/4, gamma = 1/2) on the fully
  coupled system, unconditionally stable for any mode set, second order. Each step is solved
  exactly by condensing onto the contact forces: the modal and vehicle accelerations are affine
  in the unknown forces F (n_c of them), so the implicit step reduces to an n_c x n_c system
  ``H F = F0``. Lift-off is an active set on that small system: wheels whose force comes out
  tensile are released (F = 0) and the system re-solved, and released wheels whose spring would
  push again are put back, until consistent.
* ``rk4``: classical fourth-order Runge-Kutta, as in the paper, with forces clamped at zero in
  the right-hand side. Explicit, so its internal step must resolve the highest frequency of the
  coupled system; :func:`vbident.interaction.rk4_stable_step` chooses it.

All write outputs every ``out_every`` internal steps, so the output sample interval is the
scenario's ``dt`` whatever the internal step.

The Newmark kernel is compiled with the fast-math flags ``reassoc``, ``contract`` and ``arcp``
only (so its dot products over modes vectorise; no assumption that values are finite): about
20 % faster at 50 modes, same result to round-off, and still deterministic.
``vbident.integrate_reference`` holds the same two integrators in plain numpy, the readable
reference the kernels are tested against.
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np
from numba import njit, prange

BETA = 0.25
GAMMA = 0.5


@njit(cache=True, inline="always")
def _solve_small(H, rhs, active, F, work, piv_rhs, idx):
    """Solve H[a, a] F[a] = rhs[a] on the active set a by Gaussian elimination with partial
    pivoting (n_c is a handful); F is zero outside the active set. ``work``, ``piv_rhs`` and
    ``idx`` are scratch arrays (no allocation in the time loop)."""
    n = H.shape[0]
    na = 0
    for j in range(n):
        F[j] = 0.0
        if active[j]:
            idx[na] = j
            na += 1
    if na == 0:
        return
    for r in range(na):
        piv_rhs[r] = rhs[idx[r]]
        for c in range(na):
            work[r, c] = H[idx[r], idx[c]]
    for col in range(na):
        p = col
        best = abs(work[col, col])
        for r in range(col + 1, na):
            if abs(work[r, col]) > best:
                best = abs(work[r, col])
                p = r
        if p != col:
            for c in range(na):
                tmp = work[col, c]
                work[col, c] = work[p, c]
                work[p, c] = tmp
            tmp = piv_rhs[col]
            piv_rhs[col] = piv_rhs[p]
            piv_rhs[p] = tmp
        for r in range(col + 1, na):
            f = work[r, col] / work[col, col]
            for c in range(col, na):
                work[r, c] -= f * work[col, c]
            piv_rhs[r] -= f * piv_rhs[col]
    for r in range(na - 1, -1, -1):
        acc = piv_rhs[r]
        for c in range(r + 1, na):
            acc -= work[r, c] * piv_rhs[c]
        piv_rhs[r] = acc / work[r, r]
    for r in range(na):
        F[idx[r]] = piv_rhs[r]


@njit(cache=True, inline="always")
def _write_outputs(resp, forces, b, o, Ps, is_acc, disp, accel, F):
    """Output sample o of member b: each sensor's shape row times the modal displacements
    (displacement and strain sensors) or accelerations (accelerometers); the contact forces."""
    for s in range(Ps.shape[0]):
        acc = 0.0
        if is_acc[s]:
            for i in range(Ps.shape[1]):
                acc += Ps[s, i] * accel[i]
        else:
            for i in range(Ps.shape[1]):
                acc += Ps[s, i] * disp[i]
        resp[b, s, o] = acc
    for j in range(F.shape[0]):
        forces[b, j, o] = F[j]


@njit(cache=True, inline="always")
def _contact_forces(H, f0, active, F, work, piv, idx):
    """The contact forces of one implicit step, H F = f0 with lift-off (Eq. 18, F >= 0), by an
    active set: every wheel starts in contact; wheels whose force comes out tensile are released
    (F_j = 0) and the rest re-solved; once none is tensile, a released wheel whose tyre law with
    the other wheels' forces would push (f0_j - sum_{l != j} H_jl F_l > 0) is put back; at most
    2 n_c + 2 passes, then any force still tensile is set to 0."""
    nc = F.shape[0]
    for j in range(nc):
        active[j] = True
    for _it in range(2 * nc + 2):
        _solve_small(H, f0, active, F, work, piv, idx)
        changed = False
        for j in range(nc):
            if active[j] and F[j] < 0.0:
                active[j] = False
                changed = True
        if changed:
            continue
        for j in range(nc):
            if not active[j]:
                fj = f0[j]
                for l in range(nc):
                    if l != j:
                        fj -= H[j, l] * F[l]
                if fj > 0.0:
                    active[j] = True
                    changed = True
        if not changed:
            break
    for j in range(nc):
        if F[j] < 0.0:
            F[j] = 0.0


@njit(cache=True)
def _contact_forces_outlined(H, f0, active, F, work, piv, idx):
    """:func:`_contact_forces` as a call of its own, for the exact kernel's rare fallback: the
    Newmark kernel inlines it (its every step), the exact kernel would only pay compile time."""
    _contact_forces(H, f0, active, F, work, piv, idx)


@njit(cache=True, inline="always")
def _all_in_contact(H, f0, F, work, rhs):
    """The contact forces with every wheel on the road, H F = f0 by Gaussian elimination
    without pivoting (H = I + k Z + c Z' is dominated by its diagonal at any physical step);
    True when every force comes out compressive (F >= 0), which is then also the answer of
    :func:`_contact_forces`' active set, else False (F is then to be recomputed by it)."""
    n = H.shape[0]
    for r in range(n):
        rhs[r] = f0[r]
        for c in range(n):
            work[r, c] = H[r, c]
    for col in range(n):
        for r in range(col + 1, n):
            f = work[r, col] / work[col, col]
            for c in range(col + 1, n):
                work[r, c] -= f * work[col, c]
            rhs[r] -= f * rhs[col]
    for r in range(n - 1, -1, -1):
        acc = rhs[r]
        for c in range(r + 1, n):
            acc -= work[r, c] * F[c]
        F[r] = acc / work[r, r]
    for r in range(n):
        if not F[r] >= 0.0:                         # tensile, or NaN from a vanishing pivot
            return False
    return True


@njit(cache=True, inline="always")
def _all_in_contact4(H, f0, F):
    """:func:`_all_in_contact` for four wheels (the two-axle trucks) in closed form: F = adj(H)
    f0 / det(H) from the 2 x 2 minors of H's upper and lower row pairs (Laplace's expansion by
    complementary minors). About 100 independent multiply-adds and one division, where the
    elimination is a chain of four dependent pivots and ten divisions: 11 % less kernel time for
    the truck (docs/performance.md, "eighth session"). H = I + k Z + c Z' is dominated by its
    diagonal, so its determinant is of order one; a vanishing one returns False (the active
    set, with pivoting, then solves). True when every force comes out compressive and finite."""
    a00, a01, a02, a03 = H[0, 0], H[0, 1], H[0, 2], H[0, 3]
    a10, a11, a12, a13 = H[1, 0], H[1, 1], H[1, 2], H[1, 3]
    a20, a21, a22, a23 = H[2, 0], H[2, 1], H[2, 2], H[2, 3]
    a30, a31, a32, a33 = H[3, 0], H[3, 1], H[3, 2], H[3, 3]
    s0 = a00 * a11 - a10 * a01
    s1 = a00 * a12 - a10 * a02
    s2 = a00 * a13 - a10 * a03
    s3 = a01 * a12 - a11 * a02
    s4 = a01 * a13 - a11 * a03
    s5 = a02 * a13 - a12 * a03
    c5 = a22 * a33 - a32 * a23
    c4 = a21 * a33 - a31 * a23
    c3 = a21 * a32 - a31 * a22
    c2 = a20 * a33 - a30 * a23
    c1 = a20 * a32 - a30 * a22
    c0 = a20 * a31 - a30 * a21
    det = s0 * c5 - s1 * c4 + s2 * c3 + s3 * c2 - s4 * c1 + s5 * c0
    if not abs(det) > 1e-300:                        # singular, or NaN
        return False
    f_0, f_1, f_2, f_3 = f0[0], f0[1], f0[2], f0[3]
    r = 1.0 / det
    F[0] = ((a11 * c5 - a12 * c4 + a13 * c3) * f_0 + (-a01 * c5 + a02 * c4 - a03 * c3) * f_1
            + (a31 * s5 - a32 * s4 + a33 * s3) * f_2 + (-a21 * s5 + a22 * s4 - a23 * s3) * f_3) * r
    F[1] = ((-a10 * c5 + a12 * c2 - a13 * c1) * f_0 + (a00 * c5 - a02 * c2 + a03 * c1) * f_1
            + (-a30 * s5 + a32 * s2 - a33 * s1) * f_2 + (a20 * s5 - a22 * s2 + a23 * s1) * f_3) * r
    F[2] = ((a10 * c4 - a11 * c2 + a13 * c0) * f_0 + (-a00 * c4 + a01 * c2 - a03 * c0) * f_1
            + (a30 * s4 - a31 * s2 + a33 * s0) * f_2 + (-a20 * s4 + a21 * s2 - a23 * s0) * f_3) * r
    F[3] = ((-a10 * c3 + a11 * c1 - a12 * c0) * f_0 + (a00 * c3 - a01 * c1 + a02 * c0) * f_1
            + (-a30 * s3 + a31 * s1 - a32 * s0) * f_2 + (a20 * s3 - a21 * s1 + a22 * s0) * f_3) * r
    for j in range(4):
        if not 0.0 <= F[j] < np.inf:                 # tensile, NaN or infinite
            return False
    return True


@njit(cache=True, parallel=True, fastmath={"reassoc", "contract", "arcp"})
def newmark_kernel(bridge, geometry, vehicles, state0, sensors, control, outputs):
    """Newmark average acceleration, condensed on the contact forces (see module docstring).

    The arguments come in groups: bridge = (omega, zeta); geometry = (Nc, dNc, Vc, rc, rdc,
    gidx, axd); vehicles = (Sinv, C, K, g, pl, A, kt, ct, Z); state0 = (xi0, xid0, xidd0, u0,
    v0, a0, F0init); sensors = (Ps, is_acc); control = (dt, out_every, n_int, record_states);
    outputs = (resp, forces, ustore, astore).

    Shapes: omega, zeta (m,); Nc, dNc (G, n_int+1, nc, m); Vc, rc, rdc (G, n_int+1, nc);
    gidx (B,); Sinv, C, K (B, nv, nv) with Sinv = (M + gamma dt C + beta dt^2 K)^-1; g (B, nv);
    pl (B, nv) and axd (G, n_int+1, nv): the time-varying vehicle load pl * axd (inertial pitch
    moment per unit longitudinal acceleration, times that acceleration);
    A (B, nc, nv); kt, ct (B, nc); Z = A Sinv A^T (B, nc, nc); initial state xi0, xid0, xidd0
    (B, m), u0, v0, a0 (B, nv), F0init (B, nc); Ps (S, m) sensor shapes, is_acc (S,) bool.
    Outputs resp (B, S, T), forces (B, nc, T), ustore / astore (B, nv, T) if record_states.
    """
    omega, zeta = bridge
    Nc, dNc, Vc, rc, rdc, gidx, axd = geometry
    Sinv, C, K, g, pl, A, kt, ct, Z = vehicles
    xi0, xid0, xidd0, u0, v0, a0, F0init = state0
    Ps, is_acc = sensors
    dt, out_every, n_int, record_states = control
    resp, forces, ustore, astore = outputs
    B = gidx.shape[0]
    m = omega.shape[0]
    nc = kt.shape[1]
    nv = g.shape[1]
    bdt2 = BETA * dt * dt
    gdt = GAMMA * dt
    s_inv = np.empty(m)
    for i in range(m):
        s_inv[i] = 1.0 / (1.0 + 2.0 * zeta[i] * omega[i] * gdt + omega[i] * omega[i] * bdt2)
    for b in prange(B):
        gi = gidx[b]
        xi = xi0[b].copy()
        xd = xid0[b].copy()
        xa = xidd0[b].copy()
        u = u0[b].copy()
        v = v0[b].copy()
        a = a0[b].copy()
        xp = np.empty(m)
        vp = np.empty(m)
        xa0 = np.empty(m)
        xs = np.empty(m)
        vs = np.empty(m)
        up = np.empty(nv)
        vvp = np.empty(nv)
        rhs_v = np.empty(nv)
        av0 = np.empty(nv)
        us = np.empty(nv)
        vsv = np.empty(nv)
        f0 = np.empty(nc)
        F = np.zeros(nc)
        H = np.empty((nc, nc))
        work = np.empty((nc, nc))
        piv = np.empty(nc)
        active = np.ones(nc, dtype=np.bool_)
        idx = np.empty(nc, dtype=np.int64)
        af = np.empty(nv)
        sums = np.empty(3)
        # ---- record t = 0
        _write_outputs(resp, forces, b, 0, Ps, is_acc, xi, xa, F0init[b])
        if record_states:
            for r in range(nv):
                ustore[b, r, 0] = u[r]
                astore[b, r, 0] = a[r]
        for n in range(n_int):
            k = n + 1
            # ---- bridge predictors and the force-free solution (Eq. 8 with Newmark's beta, gamma):
            #      xi_p = xi + dt xi' + (1/2 - beta) dt^2 xi'',  xi''_0 = -(2 zeta omega xi'_p + omega^2 xi_p) / s
            for i in range(m):
                xp[i] = xi[i] + dt * xd[i] + (0.5 - BETA) * dt * dt * xa[i]
                vp[i] = xd[i] + (1.0 - GAMMA) * dt * xa[i]
                xa0[i] = -(2.0 * zeta[i] * omega[i] * vp[i] + omega[i] * omega[i] * xp[i]) * s_inv[i]
                xs[i] = xp[i] + bdt2 * xa0[i]
                vs[i] = vp[i] + gdt * xa0[i]
            # ---- vehicle predictors and the force-free solution (Eq. 3):
            #      u''_0 = Sinv (g + pl a_x - C u'_p - K u_p),  Sinv = (M + gamma dt C + beta dt^2 K)^-1
            for r in range(nv):
                up[r] = u[r] + dt * v[r] + (0.5 - BETA) * dt * dt * a[r]
                vvp[r] = v[r] + (1.0 - GAMMA) * dt * a[r]
            for r in range(nv):
                acc = g[b, r] + pl[b, r] * axd[gi, k, r]
                for c in range(nv):
                    acc -= C[b, r, c] * vvp[c] + K[b, r, c] * up[c]
                rhs_v[r] = acc
            for r in range(nv):
                acc = 0.0
                for c in range(nv):
                    acc += Sinv[b, r, c] * rhs_v[c]
                av0[r] = acc
                us[r] = up[r] + bdt2 * acc
                vsv[r] = vvp[r] + gdt * acc
            # ---- contact forces (Eq. 16, 18): f0 = -k Delta_0 - c Delta'_0 in the force-free state,
            #      H = I + k beta dt^2 (Z + N D N^T) + c (gamma dt (Z + N D N^T) + V beta dt^2 N' D N^T)
            for j in range(nc):
                au = 0.0
                av = 0.0
                for r in range(nv):
                    au += A[b, j, r] * us[r]
                    av += A[b, j, r] * vsv[r]
                _wheel_sums(Nc, dNc, gi, k, j, xs, vs, True, sums)
                f0[j] = _tyre_law(kt[b, j], ct[b, j], au, av, sums, Vc[gi, k, j], rc[gi, k, j], rdc[gi, k, j])
            for j in range(nc):
                for l in range(nc):
                    w = 0.0
                    y = 0.0
                    for i in range(m):
                        w += Nc[gi, k, j, i] * Nc[gi, k, l, i] * s_inv[i]
                        y += dNc[gi, k, j, i] * Nc[gi, k, l, i] * s_inv[i]
                    e = Z[b, j, l] + w
                    H[j, l] = kt[b, j] * bdt2 * e + ct[b, j] * (gdt * e + Vc[gi, k, j] * bdt2 * y)
                H[j, j] += 1.0
            _contact_forces(H, f0, active, F, work, piv, idx)
            # ---- update the bridge: xi'' = xi''_0 - D N^T F
            for i in range(m):
                p = 0.0
                for j in range(nc):
                    p -= Nc[gi, k, j, i] * F[j]
                xa[i] = xa0[i] + p * s_inv[i]
                xi[i] = xp[i] + bdt2 * xa[i]
                xd[i] = vp[i] + gdt * xa[i]
            # ---- update the vehicles: u'' = u''_0 + Sinv A^T F
            for r in range(nv):
                acc = 0.0
                for j in range(nc):
                    acc += A[b, j, r] * F[j]
                af[r] = acc
            for r in range(nv):
                acc = av0[r]
                for c in range(nv):
                    acc += Sinv[b, r, c] * af[c]
                a[r] = acc
                u[r] = up[r] + bdt2 * acc
                v[r] = vvp[r] + gdt * acc
            if k % out_every == 0:
                o = k // out_every
                _write_outputs(resp, forces, b, o, Ps, is_acc, xi, xa, F)
                if record_states:
                    for r in range(nv):
                        ustore[b, r, o] = u[r]
                        astore[b, r, o] = a[r]


@njit(cache=True, inline="always")
def _rk4_rhs(b, gi, k, omega, zeta, Nc, dNc, Vc, rc, rdc, Minv, C, K, g, pl, axd, A, kt, ct,
             xi, xd, u, v, dxi, dxd, du, dv, F, tmp, sums):
    """Right-hand side of the coupled first-order system at geometry index k."""
    m = omega.shape[0]
    nc = kt.shape[1]
    nv = g.shape[1]
    for j in range(nc):
        au = 0.0
        av = 0.0
        for r in range(nv):
            au += A[b, j, r] * u[r]
            av += A[b, j, r] * v[r]
        _wheel_sums(Nc, dNc, gi, k, j, xi, xd, True, sums)
        f = _tyre_law(kt[b, j], ct[b, j], au, av, sums, Vc[gi, k, j], rc[gi, k, j], rdc[gi, k, j])
        F[j] = f if f > 0.0 else 0.0                # Eq. 18: a wheel off the road carries nothing
    for i in range(m):
        p = 0.0
        for j in range(nc):
            p -= Nc[gi, k, j, i] * F[j]
        dxi[i] = xd[i]
        dxd[i] = p - 2.0 * zeta[i] * omega[i] * xd[i] - omega[i] * omega[i] * xi[i]
    for r in range(nv):
        acc = g[b, r] + pl[b, r] * axd[gi, k, r]
        for j in range(nc):
            acc += A[b, j, r] * F[j]
        for c in range(nv):
            acc -= C[b, r, c] * v[c] + K[b, r, c] * u[c]
        tmp[r] = acc
    for r in range(nv):
        acc = 0.0
        for c in range(nv):
            acc += Minv[b, r, c] * tmp[c]
        du[r] = v[r]
        dv[r] = acc


@njit(cache=True, parallel=True)
def rk4_kernel(bridge, geometry, vehicles, state0, sensors, control, outputs):
    """Classical RK4 with internal step h; geometry arrays are sampled every h/2
    (index 2n at t_n, 2n+1 at t_n + h/2), shape (G, 2 n_int + 1, ...). The arguments come in
    groups as for :func:`newmark_kernel`: bridge = (omega, zeta); geometry = (Nc, dNc, Vc, rc,
    rdc, gidx, axd); vehicles = (Minv, C, K, g, pl, A, kt, ct); state0 = (xi0, xid0, u0, v0);
    sensors = (Ps, is_acc); control = (h, out_every, n_int, record_states); outputs = (resp,
    forces, ustore, astore)."""
    omega, zeta = bridge
    Nc, dNc, Vc, rc, rdc, gidx, axd = geometry
    Minv, C, K, g, pl, A, kt, ct = vehicles
    xi0, xid0, u0, v0 = state0
    Ps, is_acc = sensors
    h, out_every, n_int, record_states = control
    resp, forces, ustore, astore = outputs
    B = gidx.shape[0]
    m = omega.shape[0]
    nc = kt.shape[1]
    nv = g.shape[1]
    for b in prange(B):
        gi = gidx[b]
        xi = xi0[b].copy()
        xd = xid0[b].copy()
        u = u0[b].copy()
        v = v0[b].copy()
        k1 = np.empty((4, m))
        k2 = np.empty((4, m))
        k3 = np.empty((4, m))
        k4 = np.empty((4, m))
        q1 = np.empty((4, nv))
        q2 = np.empty((4, nv))
        q3 = np.empty((4, nv))
        q4 = np.empty((4, nv))
        ti = np.empty((2, m))
        tu = np.empty((2, nv))
        F = np.empty(nc)
        tmp = np.empty(nv)
        sums = np.empty(3)
        for n in range(n_int + 1):
            if n % out_every == 0:
                # outputs at t_n need the accelerations: one right-hand-side evaluation
                _rk4_rhs(b, gi, 2 * n, omega, zeta, Nc, dNc, Vc, rc, rdc, Minv, C, K, g, pl, axd, A, kt, ct,
                         xi, xd, u, v, k1[0], k1[1], q1[0], q1[1], F, tmp, sums)
                o = n // out_every
                _write_outputs(resp, forces, b, o, Ps, is_acc, xi, k1[1], F)
                if record_states:
                    for r in range(nv):
                        ustore[b, r, o] = u[r]
                        astore[b, r, o] = q1[1, r]
            if n == n_int:
                break
            k0 = 2 * n
            _rk4_rhs(b, gi, k0, omega, zeta, Nc, dNc, Vc, rc, rdc, Minv, C, K, g, pl, axd, A, kt, ct,
                     xi, xd, u, v, k1[0], k1[1], q1[0], q1[1], F, tmp, sums)
            for i in range(m):
                ti[0, i] = xi[i] + 0.5 * h * k1[0, i]
                ti[1, i] = xd[i] + 0.5 * h * k1[1, i]
            for r in range(nv):
                tu[0, r] = u[r] + 0.5 * h * q1[0, r]
                tu[1, r] = v[r] + 0.5 * h * q1[1, r]
            _rk4_rhs(b, gi, k0 + 1, omega, zeta, Nc, dNc, Vc, rc, rdc, Minv, C, K, g, pl, axd, A, kt, ct,
                     ti[0], ti[1], tu[0], tu[1], k2[0], k2[1], q2[0], q2[1], F, tmp, sums)
            for i in range(m):
                ti[0, i] = xi[i] + 0.5 * h * k2[0, i]
                ti[1, i] = xd[i] + 0.5 * h * k2[1, i]
            for r in range(nv):
                tu[0, r] = u[r] + 0.5 * h * q2[0, r]
                tu[1, r] = v[r] + 0.5 * h * q2[1, r]
            _rk4_rhs(b, gi, k0 + 1, omega, zeta, Nc, dNc, Vc, rc, rdc, Minv, C, K, g, pl, axd, A, kt, ct,
                     ti[0], ti[1], tu[0], tu[1], k3[0], k3[1], q3[0], q3[1], F, tmp, sums)
            for i in range(m):
                ti[0, i] = xi[i] + h * k3[0, i]
                ti[1, i] = xd[i] + h * k3[1, i]
            for r in range(nv):
                tu[0, r] = u[r] + h * q3[0, r]
                tu[1, r] = v[r] + h * q3[1, r]
            _rk4_rhs(b, gi, k0 + 2, omega, zeta, Nc, dNc, Vc, rc, rdc, Minv, C, K, g, pl, axd, A, kt, ct,
                     ti[0], ti[1], tu[0], tu[1], k4[0], k4[1], q4[0], q4[1], F, tmp, sums)
            for i in range(m):
                xi[i] += h / 6.0 * (k1[0, i] + 2.0 * k2[0, i] + 2.0 * k3[0, i] + k4[0, i])
                xd[i] += h / 6.0 * (k1[1, i] + 2.0 * k2[1, i] + 2.0 * k3[1, i] + k4[1, i])
            for r in range(nv):
                u[r] += h / 6.0 * (q1[0, r] + 2.0 * q2[0, r] + 2.0 * q3[0, r] + q4[0, r])
                v[r] += h / 6.0 * (q1[1, r] + 2.0 * q2[1, r] + 2.0 * q3[1, r] + q4[1, r])


# ============================================================================ exact (first-order hold)
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)


def expm_batched(X: np.ndarray) -> np.ndarray:
    """Matrix exponential of a stack of small matrices (B, n, n): Higham's scaling and squaring
    with the [13/13] Pade approximant, vectorised over the stack (scipy's expm loops over it in
    Python); members are grouped by their number of squarings, from each one's 1-norm."""
    X = np.asarray(X, dtype=float)
    out = np.empty_like(X)
    if X.size == 0:
        return out
    norms = np.abs(X).sum(axis=-2).max(axis=-1)
    squarings = np.where(norms > 0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 5.371920351148152)), 0)
    squarings = np.maximum(squarings, 0).astype(int)
    b = _PADE13
    for s in np.unique(squarings):
        sel = squarings == s
        A = X[sel] / 2.0**s
        eye = np.broadcast_to(np.eye(X.shape[-1]), A.shape)
        A2 = A @ A
        A4 = A2 @ A2
        A6 = A4 @ A2
        U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2
                 + b[1] * eye)
        V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
        E = np.linalg.solve(V - U, V + U)
        for _ in range(s):
            E = E @ E
        out[sel] = E
    return out


def _modal_exponentials(omega, zeta, duration):
    """exp of each mode's augmented system (balanced state (omega xi, xi'), force p / w, force
    increment) over its duration (Van Loan); returns E (m, 4, 4) and the scale w (m,)."""
    w = np.where(omega > 0, omega, 1.0)
    X = np.zeros((omega.size, 4, 4))
    X[:, 0, 1] = omega * duration
    X[:, 1, 0] = -omega * duration
    X[:, 1, 1] = -2.0 * zeta * omega * duration
    X[:, 1, 2] = w * duration
    X[:, 2, 3] = 1.0
    return expm_batched(X), w


NO_RESONANCE_ZETA = 1.0 / np.sqrt(2.0)
"""Damping ratio from which a mode has no resonance peak (its receptance falls monotonically
with frequency): such modes are never split into quasi-static and free parts, because a
hold image cannot make them ring, and the split would drop their lag ``-2 zeta p' / omega^3``,
which is not small when zeta is large (Rayleigh damping's high modes)."""


def modal_foh_coefficients(omega, zeta, h, quasi_static_above=np.inf):
    """Exact one-step coefficients of every modal oscillator under a first-order-hold force.

    For ``xi'' + 2 zeta omega xi' + omega^2 xi = p(t)`` with p linear over [t_n, t_n + h]:

        xi_{n+1}  = a11 xi_n + a12 xi'_n + b0 p_n + b1 p_{n+1}
        xi'_{n+1} = a21 xi_n + a22 xi'_n + d0 p_n + d1 p_{n+1}

    from the matrix exponential of the 4 x 4 augmented system (Van Loan's method:
    state, force, force increment), taken in the balanced variables (omega xi, xi') and
    p / omega, so under-, critically and over-damped modes and any omega h are treated alike.
    No period error and no numerical damping at any frequency or step.

    Modes with ``omega h > quasi_static_above`` (far above the step's sampling rate, where a
    piecewise-linear force has images that alias onto the mode) and ``zeta < 1 / sqrt(2)``
    (``NO_RESONANCE_ZETA``: a mode damped more has no resonance for an image to excite) are
    split instead into their
    quasi-static part and a free vibration, ``xi = p / omega^2 + q``: q is propagated exactly
    with no force (b0 = b1 = d0 = d1 = 0), which keeps the ringing of their initial state and
    drops only the forced dynamic part, of relative size (nu / omega)^2 for a force of
    frequency content nu. With e = 1 / omega^2 on those modes and 0 on the others, the state
    is the free part q = xi - e p and

        xi_{n+1}  = (a11 q_n + a12 q'_n + b0 p_n) + (b1 + e) p_{n+1}
        xi'_{n+1} = (a21 q_n + a22 q'_n + d0 p_n - e p_n / h) + (d1 + e / h) p_{n+1}

    (the quasi-static velocity by the backward difference of p). Returns a (12, m) array
    [a11, a12, a21, a22, b0, b1, d0, d1, e, b1 + e, d1 + e / h, e / h].
    """
    omega = np.asarray(omega, dtype=float)
    zeta = np.broadcast_to(np.asarray(zeta, dtype=float), omega.shape)
    E, w = _modal_exponentials(omega, zeta, np.full(omega.shape, float(h)))
    Ga, Gb = E[:, :2, 2], E[:, :2, 3]               # response to p_n / w and to (p_{n+1} - p_n) / w
    qs = (omega * h > quasi_static_above) & (omega > 0) & (zeta < NO_RESONANCE_ZETA)
    forced = np.where(qs, 0.0, 1.0)
    e = np.where(qs, 1.0 / w**2, 0.0)
    b1, d1 = forced * Gb[:, 0] / w**2, forced * Gb[:, 1] / w
    return np.ascontiguousarray(np.stack([
        E[:, 0, 0], E[:, 0, 1] / w, E[:, 1, 0] * w, E[:, 1, 1],
        forced * (Ga[:, 0] - Gb[:, 0]) / w**2, b1, forced * (Ga[:, 1] - Gb[:, 1]) / w, d1,
        e, b1 + e, d1 + e / h, e / h]))


def vehicle_foh_matrices(M, C, K, h):
    """Exact one-step matrices of the vehicles' own linear system under a first-order-hold load.

    For ``M u'' + C u' + K u = f(t)`` with f linear over the step and z = (u, u'), E =
    [[0, I], [-M^-1 K, -M^-1 C]] and B = [[0], [M^-1]]:

        z_{n+1} = Phi z_n + G0 f_n + G1 f_{n+1},
        Phi = e^{hE},  G0 = h (phi1(hE) - phi2(hE)) B,  G1 = h phi2(hE) B,

    with phi1(X) = sum X^k / (k+1)!, phi2(X) = sum X^k / (k+2)! (the response to a constant
    and to a ramp load; the top block row of Van Loan's augmented exponential
    exp h [[E, B, 0], [0, 0, I/h], [0, 0, 0]], at a quarter of its size). Computed in balanced
    variables, the velocities divided by each member's w = sqrt(||M^-1 K||_1) (its highest
    natural frequency, roughly; 1 / h for a free body), so that X = S hE S^-1 has blocks
    h w I and -(h / w) M^-1 K of one size, about w h (0.05-0.5 for road vehicles at 1 ms), and
    then by a Taylor series of phi2 (Horner) at 2^-s X with ||2^-s X||_1 <= 1/2, as many terms
    as make the first one left out below 2^-56 of the sum (a group's largest norm decides:
    6-12 terms), phi1 = I + X phi2, e^X = I + X phi1, and s doublings, phi2(2X) = (phi1 +
    phi2 (e^X + I)) / 4, phi1(2X) = phi1 (e^X + I) / 2, e^{2X} = (e^X)^2. Batched: M, C, K
    (B, nv, nv); returns Phi (B, 2nv, 2nv), G0, G1 (B, 2nv, nv).
    """
    B, nv, _ = M.shape
    n2 = 2 * nv
    Minv = np.linalg.inv(M)
    MK, MC = Minv @ K, Minv @ C
    stiff = np.abs(MK).sum(axis=-2).max(axis=-1)
    w = np.where(stiff > 0, np.sqrt(np.where(stiff > 0, stiff, 1.0)), 1.0 / h)       # (B,)
    X = np.zeros((B, n2, n2))                      # S (hE) S^-1 with S = diag(I, I / w)
    X[:, :nv, nv:] = (h * w)[:, None, None] * np.eye(nv)
    X[:, nv:, :nv] = -(h / w)[:, None, None] * MK
    X[:, nv:, nv:] = -h * MC
    norms = np.abs(X).sum(axis=-2).max(axis=-1)
    doublings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 0.5))).astype(int)
    scaled = norms / 2.0**doublings                 # <= 1/2
    Ex, P1, P2 = np.empty_like(X), np.empty_like(X), np.empty_like(X)
    for d in np.unique(doublings):
        sel = doublings == d
        Y = X[sel] / 2.0**d
        terms = _taylor_terms(float(scaled[sel].max()))
        p2 = np.zeros_like(Y)
        _add_to_diagonals(p2, 1.0 / math.factorial(terms + 2))
        for k in range(terms - 1, -1, -1):           # p2 <- Y p2 + I / (k+2)!, the identity on the diagonal
            p2 = Y @ p2
            _add_to_diagonals(p2, 1.0 / math.factorial(k + 2))
        p1 = Y @ p2
        _add_to_diagonals(p1, 1.0)
        ex = Y @ p1
        _add_to_diagonals(ex, 1.0)
        for _ in range(d):
            exI = ex.copy()
            _add_to_diagonals(exI, 1.0)
            p2 = 0.25 * (p1 + p2 @ exI)
            p1 = 0.5 * (p1 @ exI)
            ex = ex @ ex
        Ex[sel], P1[sel], P2[sel] = ex, p1, p2
    sv = np.ones((B, n2))
    sv[:, nv:] = 1.0 / w[:, None]
    Phi = Ex * sv[:, None, :] / sv[:, :, None]                  # S^-1 e^X S
    SB = Minv / w[:, None, None]                                # the velocity block of S B
    Ga = h * (P1[:, :, nv:] @ SB) / sv[:, :, None]
    Gb = h * (P2[:, :, nv:] @ SB) / sv[:, :, None]
    return np.ascontiguousarray(Phi), np.ascontiguousarray(Ga - Gb), np.ascontiguousarray(Gb)


MIRROR_DOFS = (0, 1, 2, 4, 3, 6, 5)
"""A two-axle 3D truck's mirror image across its centre line, DOF by DOF (the layout of
``two_axle_3d``: bounce, pitch, roll, wheel masses front-left, front-right, rear-left, rear-right):
DOF i of the image is DOF ``MIRROR_DOFS[i]`` of the original, times ``MIRROR_SIGNS[i]`` (roll
changes sign, the left and right wheels change places); wheel j's image is wheel ``MIRROR_WHEELS[j]``."""
MIRROR_SIGNS = (1.0, 1.0, -1.0, 1.0, 1.0, 1.0, 1.0)
MIRROR_WHEELS = (1, 0, 3, 2)
MIRROR_TOLERANCE = 1e-12
"""Largest difference between a member's matrices and their mirror image, relative to the
largest entry of each, for :func:`mirror_basis` to call it symmetric."""
_SQRT_HALF = math.sqrt(0.5)
MIRROR_BASIS = np.array([
    [1, 0, 0, 0, 0, 0, 0],                          # bounce
    [0, 1, 0, 0, 0, 0, 0],                          # pitch
    [0, 0, 0, _SQRT_HALF, _SQRT_HALF, 0, 0],        # front wheels' mean, times sqrt 2
    [0, 0, 0, 0, 0, _SQRT_HALF, _SQRT_HALF],        # rear wheels' mean, times sqrt 2
    [0, 0, 1, 0, 0, 0, 0],                          # roll
    [0, 0, 0, _SQRT_HALF, -_SQRT_HALF, 0, 0],       # front wheels' half difference, times sqrt 2
    [0, 0, 0, 0, 0, _SQRT_HALF, -_SQRT_HALF]])      # rear wheels' half difference, times sqrt 2
"""The orthogonal change of coordinates u' = T u of :func:`mirror_basis`: the mirror image keeps
the first four coordinates and turns the last three's sign."""


def mirror_basis(M, C, K, g, pl, A, kt, ct):
    """Which members of a batch of one-truck crossings (7 DOFs, 4 wheels; arrays as the exact
    kernel's: M, C, K (B, 7, 7), g, pl (B, 7), A (B, 4, 7), kt, ct (B, 4)) are their own mirror
    image across the centre line (:data:`MIRROR_DOFS`: the paper's truck always is, per-axle
    parameters), and the change of coordinates for each: T (B, 7, 7), :data:`MIRROR_BASIS` for
    those, the identity for the others, and mirror (B,) bool.

    For a symmetric member the mirror map P (a signed permutation, P = P^T = P^-1) commutes with
    M, C and K, so in T's coordinates (bounce, pitch, the axles' wheel sums | roll, the axles'
    wheel differences) the equations of motion fall apart into a symmetric and an antisymmetric
    system, and so does the vehicle's exact propagator Phi: the kernel then multiplies its
    8 x 8 and 6 x 6 blocks and skips the two zero blocks (100 products of 196 per step; the call
    measured 1.2 times faster, docs/performance.md). The contact rows mix (A' = A T^T): each wheel's
    displacement is a sum and a difference. Every vehicle array goes into the kernel in the new
    coordinates (M' = T M T^T, g' = T g, u' = T u, ...), and the vehicle states it records come
    back with u = T^T u'. The check is to :data:`MIRROR_TOLERANCE` of each matrix's largest entry.
    """
    B = M.shape[0]
    P = np.zeros((7, 7))
    P[np.arange(7), MIRROR_DOFS] = MIRROR_SIGNS
    wheels = list(MIRROR_WHEELS)

    def same(X, Y):
        X, Y = X.reshape(B, -1), Y.reshape(B, -1)
        scale = np.maximum(np.abs(X).max(axis=1, initial=0.0), np.finfo(float).tiny)
        return np.abs(X - Y).max(axis=1, initial=0.0) <= MIRROR_TOLERANCE * scale

    mirror = (same(P @ M @ P, M) & same(P @ C @ P, C) & same(P @ K @ P, K) & same(g @ P, g)
              & same(pl @ P, pl) & same(A[:, wheels] @ P, A) & same(kt[:, wheels], kt) & same(ct[:, wheels], ct))
    T = np.where(mirror[:, None, None], MIRROR_BASIS, np.eye(7))
    return T, mirror


def in_mirror_coordinates(sizes, M, C, K, Minv, g, pl, A, u0, kt, ct):
    """The exact kernel's vehicle arrays of a call with these (DOFs, wheels) ``sizes``, each
    member of a (7, 4) call that is its own mirror image in :func:`mirror_basis`' coordinates:
    returns ``mirror`` (B,) bool, T (B, 7, 7) or None when no member is, and (M, C, K, Minv, g,
    pl, A, u0) in those coordinates (M' = T M T^T, g' = T g, A' = A T^T, u0' = T u0; the
    arrays themselves when T is None). The tyres (kt, ct) are per wheel and stay as they are."""
    arrays = (M, C, K, Minv, g, pl, A, u0)
    if tuple(sizes) != (7, 4):
        return np.zeros(M.shape[0], dtype=np.bool_), None, arrays
    T, mirror = mirror_basis(M, C, K, g, pl, A, kt, ct)
    if not mirror.any():
        return mirror, None, arrays
    Tt = T.transpose(0, 2, 1)
    g_, pl_, u0_ = (np.einsum("bwv,bv->bw", T, x) for x in (g, pl, u0))
    return mirror, T, (T @ M @ Tt, T @ C @ Tt, T @ K @ Tt, T @ Minv @ Tt, g_, pl_, A @ Tt, u0_)


def _add_to_diagonals(A: np.ndarray, c: float) -> None:
    """A[b] += c I for every matrix of the stack A (B, n, n), in place."""
    r = np.arange(A.shape[-1])
    A[:, r, r] += c


def _taylor_terms(norm: float) -> int:
    """Terms of phi2's Taylor series (up to X^terms / (terms + 2)!) for ||X||_1 <= norm <= 1/2:
    the fewest with the first term left out, norm^(terms+1) / (terms+3)!, at most 2^-56 of the
    series' leading term 1/2 (12 at 1/2, as the fixed count before; 6 at 0.01)."""
    terms = 1
    while terms < 12 and norm ** (terms + 1) / math.factorial(terms + 3) > 2.0**-57:
        terms += 1
    return terms


def kink_corrections(omega, zeta, h, e, x, V, dN, x_start, x_end):
    """What the first-order hold misses when a wheel enters or leaves the bridge inside a step.

    At the support the wheel's modal force p_i = -N_i(x_j(t)) F_j has a kink: its slope jumps
    by s_i = -V_j dN'_i F_j (dN' the jump of the shape's slope along the path: N'(x_start+) on
    entry, -N'(x_end-) on exit). A kink at t_n + tau inside the step is not a knot of the hold.
    For a mode advanced exactly under the hold (e_i = 0) the difference between the true force
    and the hold is a hat on the step, apex at tau; its response at t_{n+1} is

        dq = V dN' F [(1 - tau / h) R(h) - R(h - tau)],  R(t): the response to a unit ramp,

    For a quasi-static mode (e_i > 0) the kink is an impulse on its free part (velocity jump
    -s / omega^2 at t_n + tau), propagated freely over h - tau:

        dq = V dN' F g(h - tau) / omega^2,  g(t): the free response to a unit initial velocity.

    ``x, V, dN`` (G, T, nc[, m]) are the wheel positions, speeds and shape slopes on the step
    grid. Returns ``step`` (G, nc, 2) int64, the step n of each wheel's entry (0) and exit (1),
    -1 if none, and ``kx, kv`` (G, nc, 2, m), so that at that step the free part gets
    ``q += kx F_j(t_n)``, ``q' += kv F_j(t_n)``.
    """
    G, T, nc = x.shape
    m = omega.size
    step = np.full((G, nc, 2), -1, dtype=np.int64)
    kx = np.zeros((G, nc, 2, m))
    kv = np.zeros((G, nc, 2, m))
    events = []
    for g in range(G):
        for j in range(nc):
            xs = x[g, :, j]
            for which, bound in ((0, x_start), (1, x_end)):
                if which == 0:
                    hit = np.flatnonzero((xs[:-1] < bound) & (xs[1:] >= bound))
                else:
                    hit = np.flatnonzero((xs[:-1] <= bound) & (xs[1:] > bound))
                if not hit.size:
                    continue
                n = int(hit[0])
                tau = h * (bound - xs[n]) / (xs[n + 1] - xs[n])
                jump = dN[g, n + 1, j] if which == 0 else -dN[g, n, j]
                events.append((g, j, which, n, min(max(tau, 0.0), h), V[g, n + 1 if which == 0 else n, j] * jump))
    if not events:
        return step, kx, kv
    tau = np.array([ev[4] for ev in events])
    om = np.tile(omega, tau.size)
    ze = np.tile(np.broadcast_to(zeta, omega.shape), tau.size)
    rest = np.repeat(h - tau, m)
    # coefficients over the remaining time h - tau (and over h) for every event and mode
    c_r = _coefficients_over(om, ze, rest)
    c_h = _coefficients_over(omega, np.broadcast_to(zeta, omega.shape), np.full(m, h))
    R_h_x, R_h_v = h * c_h[5], h * c_h[7]                       # ramp response over h
    R_r_x, R_r_v = rest * c_r[5], rest * c_r[7]                 # ramp response over h - tau
    g_x, g_v = c_r[1], c_r[3]                                   # free response to unit velocity
    w2 = np.where(omega > 0, omega, 1.0) ** 2
    qs = np.tile(e > 0, tau.size)
    frac = np.repeat(1.0 - tau / h, m)
    ex = np.where(qs, g_x / np.tile(w2, tau.size), frac * np.tile(R_h_x, tau.size) - R_r_x)
    ev_ = np.where(qs, g_v / np.tile(w2, tau.size), frac * np.tile(R_h_v, tau.size) - R_r_v)
    ex, ev_ = ex.reshape(tau.size, m), ev_.reshape(tau.size, m)
    for k, (g, j, which, n, _, vjump) in enumerate(events):
        step[g, j, which] = n
        kx[g, j, which] = vjump * ex[k]
        kv[g, j, which] = vjump * ev_[k]
    return step, kx, kv


def _coefficients_over(omega, zeta, duration):
    """:func:`modal_foh_coefficients` rows for a duration per entry (no quasi-static split)."""
    duration = np.asarray(duration, dtype=float)
    E, w = _modal_exponentials(np.asarray(omega, dtype=float), np.asarray(zeta, dtype=float), duration)
    out = np.zeros((8, duration.size))
    out[0], out[1], out[2], out[3] = E[:, 0, 0], E[:, 0, 1] / w, E[:, 1, 0] * w, E[:, 1, 1]
    out[5], out[7] = E[:, 0, 3] / w**2, E[:, 1, 3] / w
    zero = duration <= 0                                     # nothing left: identity, no response
    out[:, zero] = 0.0
    out[0, zero] = out[3, zero] = 1.0
    return out


def contact_products(N, dN, B1, D1, dampers: bool):
    """The modal sums of the exact step's condensation that depend only on the geometry and the
    bridge: ``E1 = N B1 N^T``, ``E2 = N D1 N^T``, ``E3 = N' B1 N^T`` per geometry and step, each
    (G, T, nc, nc) (E2, E3 only with ``dampers``, else (1, 1, 1, 1) zeros)."""
    NB = N * B1
    E1 = np.ascontiguousarray(NB @ np.swapaxes(N, -1, -2))
    if not dampers:
        z = np.zeros((1, 1, 1, 1))
        return E1, z, z
    E2 = np.ascontiguousarray((N * D1) @ np.swapaxes(N, -1, -2))
    E3 = np.ascontiguousarray((dN * B1) @ np.swapaxes(N, -1, -2))
    return E1, E2, E3


PRECOMPUTE_PER_MEMBER = 4
"""The exact kernel takes the condensation's modal sums precomputed (:func:`contact_products`)
when the batch has at least this many members per distinct geometry (the usual identification
batch: every member rides the same kinematics); with fewer the arrays would cost more memory
than the sums save."""


def precomputes(batch: int, geometries: int, nv: int, nc: int) -> bool:
    """Whether a call of the exact kernel takes the contact products precomputed: with at least
    :data:`PRECOMPUTE_PER_MEMBER` members per geometry, and also for a single geometry when the
    crossing's sizes run in lanes (:mod:`vbident.integrate_lanes`, which needs them), so that one
    simulation of an SDOF runs the same compiled kernel as its identification's batches: one
    compile per installation instead of two.

    >>> precomputes(8, 2, 7, 4), precomputes(1, 1, 7, 4), precomputes(1, 1, 1, 1), precomputes(3, 2, 1, 1)
    (True, False, True, False)
    """
    from vbident import integrate_lanes

    return batch >= PRECOMPUTE_PER_MEMBER * geometries or (
        geometries == 1 and integrate_lanes.applies(True, *fixed_sizes(nv, nc)))


FIXED_SIZES = frozenset({(1, 1), (7, 4)})
"""(vehicle DOFs, wheels) of the crossings the exact kernel is compiled for with those sizes as
constants: one SDOF, one two-axle 3D truck (the paper's vehicles, those identification runs most).
With constant sizes the small loops over wheels and vehicle states unroll and vectorise: 1.2-1.3
times faster (docs/performance.md), at the price of a compile (about 20 s, once per install) per
pair. Other sizes run the one general version."""


def fixed_sizes(nv: int, nc: int) -> tuple[int, int]:
    """The ``nv_fixed, nc_fixed`` arguments of :func:`exact_kernel` for a crossing with ``nv``
    vehicle DOFs and ``nc`` wheels in all: the sizes themselves when in :data:`FIXED_SIZES`,
    else (0, 0) (the general version).

    >>> fixed_sizes(1, 1), fixed_sizes(4, 2)
    ((1, 1), (0, 0))
    """
    return (int(nv), int(nc)) if (nv, nc) in FIXED_SIZES else (0, 0)


SERIAL_SIZES = frozenset({(1, 1)})
"""The (vehicle DOFs, wheels) pairs whose exact kernel is a serial numba function run on Python
threads (:func:`vbident.threads.over_members`), not a ``parallel=True`` one: the SDOF. Compiled
without numba's parfor passes it compiles in 12.7 s instead of about 47 s (the first run after an
install; the demo's kernel: its first run took 14.6 instead of 47.9 s), and it ran as fast (200
members, alternating in one process: 15.8-16.1 against 16.9 ms per call on one thread, 25.8
against 28.6 ms on two; docs/performance.md, "tenth session"). The
paper's truck's per-member kernel ran 62-89 against 48 ms serial, so the other sizes stay
parallel, as is the lanes kernel (:mod:`vbident.integrate_lanes`), whose serial version did not
gain from a second thread. Every version is compiled with numba's ``numpy`` error model (a float
division by zero gives inf or nan, no exception), which numba gives a parallel loop's body
anyway, so that the serial and the parallel versions treat it alike."""


class Kernel:
    """One compiled version of a kernel: its numba dispatcher, which advances the batch members
    ``lo`` to ``hi - 1`` (``dispatcher(lo, hi, *args)``), and how a batch of ``n`` runs on the
    threads: a parallel dispatcher is called once over all members (its ``prange`` spreads
    them), a serial one on :func:`vbident.threads.over_members`'s ranges."""

    def __init__(self, dispatcher, parallel: bool):
        self.dispatcher = dispatcher
        self.parallel = parallel

    def __call__(self, n: int, *args) -> None:
        if self.parallel:
            self.dispatcher(0, n, *args)
        else:
            from vbident import threads

            threads.over_members(self.dispatcher, n, args)


def _exact_kernel_with(nv_fixed: int, nc_fixed: int) -> Kernel:
    """The exact kernel compiled with the vehicles' sizes as constants (closure variables are
    constants to numba, and part of its cache key), or read from the arrays where 0; serial for
    :data:`SERIAL_SIZES`, else parallel."""
    parallel = (int(nv_fixed), int(nc_fixed)) not in SERIAL_SIZES

    @njit(cache=True, parallel=parallel, nogil=True, error_model="numpy", fastmath={"reassoc", "contract", "arcp"})
    def kernel(lo, hi, bridge, geometry, vehicles, state0, sensors, control, products, quasi, outputs):
        omega, zeta, cb = bridge
        Nc, dNc, Vc, rc, rdc, gidx, ev_step, ev_kx, ev_kv, axd = geometry
        Phi, G0, G1, W, PW, Gg, Zu, Zv, Minv, C, K, g, pl, A, kt, ct, mirror = vehicles
        xi0, xid0, u0, v0, F0init = state0
        Ps, is_acc = sensors
        out_every, n_int, accelerating, record_states = control
        pre, E1, E2, E3 = products
        split, Yq, TW, TS, Xq, amp0 = quasi
        CW = TW.shape[3]                                # wheel sums per event: 1, or 3 with dampers
        resp, forces, ustore, astore = outputs
        if nv_fixed == 0:                               # the closure's constants, or the arrays' sizes
            nv = g.shape[1]
        else:
            nv = nv_fixed
        if nc_fixed == 0:
            nc = kt.shape[1]
        else:
            nc = nc_fixed
        m = omega.shape[0]
        S = Ps.shape[0]
        n2 = 2 * nv
        a11, a12, a21, a22, b0, b1, d0e, d1, e, eh = _step_rows(cb)
        B1 = cb[9].copy()
        D1 = cb[10].copy()
        Sq, Sqd, Sp = _sensor_state_rows(Ps, is_acc, omega, zeta, e)
        # with one geometry for many members (pre), the sensors' p terms too (_sensor_force_rows)
        if pre:
            Y = _sensor_force_rows(Sp, Nc, Yq, split, out_every, resp.shape[2])
        else:
            Y = np.zeros((1, 1, S, nc))
        for b in prange(lo, hi):
            gi = gidx[b]
            # this member's rows (views: no copy, and the inner loops index fewer dimensions)
            Phib, G0b, G1b, Wb, PWb, Ggb = Phi[b], G0[b], G1[b], W[b], PW[b], Gg[b]
            Zub, Zvb, Minvb, Cb, Kb, gb, plb = Zu[b], Zv[b], Minv[b], C[b], K[b], g[b], pl[b]
            Ab, ktb, ctb = A[b], kt[b], ct[b]
            damped_b = False                            # any tyre damper on this member
            for j in range(nc):
                if ctb[j] != 0.0:
                    damped_b = True
            kinks = np.zeros(n_int + 1, dtype=np.bool_)     # the steps where a wheel enters or leaves
            for j in range(nc):
                for w_ in range(2):
                    if ev_step[gi, j, w_] >= 0:
                        kinks[ev_step[gi, j, w_]] = True
            q = xi0[b].copy()
            qd = xid0[b].copy()
            z = np.empty(n2)
            zs = np.empty(n2)
            for r in range(nv):
                z[r] = u0[b, r]
                z[nv + r] = v0[b, r]
            p = np.empty(m)
            pn = np.empty(m)
            xs = np.empty(m)
            vs = np.empty(m)
            fn = np.empty(nv)
            f1 = np.empty(nv)
            f0 = np.empty(nc)
            F = np.empty(nc)
            H = np.empty((nc, nc))
            work = np.empty((nc, nc))
            piv = np.empty(nc)
            active = np.ones(nc, dtype=np.bool_)
            idx = np.empty(nc, dtype=np.int64)
            tmp = np.empty(nv)
            sums = np.zeros(3)
            amp = np.zeros(5 * nc)                      # split: the free responses' amplitudes
            act = np.empty(5 * nc, dtype=np.int64)      # (F_j at each kink, the initial state's)
            nact = 0                                    # and the events with one, in act[:nact]
            rq = np.zeros(S)                            # their sensor readings and wheel sums
            wq = np.zeros((3, nc))
            if split:
                for ev in range(3 * nc):
                    if amp0[b, ev] != 0.0:
                        amp[2 * nc + ev] = amp0[b, ev]
                        act[nact] = 2 * nc + ev
                        nact += 1
            for j in range(nc):
                F[j] = F0init[b, j]
            # zs holds the vehicles' force-free state z* of the step before, z_n = z*_{n-1} + W F_n;
            # before the first step z*_{-1} = z_0 - W F_0
            for r in range(n2):
                acc = z[r]
                for j in range(nc):
                    acc -= Wb[r, j] * F[j]
                zs[r] = acc
            for i in range(m):                          # p_0 = -N_0^T F_0
                acc = 0.0
                for j in range(nc):
                    acc -= Nc[gi, 0, j, i] * F[j]
                p[i] = acc
            countdown = 0
            o = 0
            for n in range(n_int + 1):
                if countdown == 0:
                    countdown = out_every
                    if split:                           # the quasi-static modes' free vibrations
                        for s in range(S):
                            rq[s] = 0.0
                        for a_ in range(nact):
                            ev = act[a_]
                            am = amp[ev]
                            for s in range(S):
                                rq[s] += am * TS[gi, o, ev, s]
                    for s in range(S):
                        acc = rq[s] if split else 0.0
                        if pre:
                            for j in range(nc):
                                acc -= Y[gi, o, s, j] * F[j]
                            if is_acc[s]:
                                for i in range(m):
                                    acc += Sq[s, i] * q[i] + Sqd[s, i] * qd[i]
                            else:
                                for i in range(m):
                                    acc += Sq[s, i] * q[i]
                        elif is_acc[s]:
                            for i in range(m):
                                acc += Sq[s, i] * q[i] + Sqd[s, i] * qd[i] + Sp[s, i] * p[i]
                        else:
                            for i in range(m):
                                acc += Sq[s, i] * q[i] + Sp[s, i] * p[i]
                        resp[b, s, o] = acc
                    for j in range(nc):
                        forces[b, j, o] = F[j]
                    if record_states:
                        for r in range(n2):                 # z_n = z*_{n-1} + W F_n
                            acc = zs[r]
                            for j in range(nc):
                                acc += Wb[r, j] * F[j]
                            z[r] = acc
                        # Eq. 3, 22: M u'' = g + pl a_x + A^T F - C u' - K u
                        for r in range(nv):
                            acc = gb[r] + plb[r] * axd[gi, n, r]
                            for j in range(nc):
                                acc += Ab[j, r] * F[j]
                            for c in range(nv):
                                acc -= Cb[r, c] * z[nv + c] + Kb[r, c] * z[c]
                            tmp[r] = acc
                        for r in range(nv):
                            acc = 0.0
                            for c in range(nv):
                                acc += Minvb[r, c] * tmp[c]
                            ustore[b, r, o] = z[r]
                            astore[b, r, o] = acc
                    o += 1
                countdown -= 1
                if n == n_int:
                    break
                k = n + 1
                # ---- bridge, force-free part (computed at the end of the previous step, fused with
                # its update): xi* = a11 q + a12 q' + b0 p_n, xi'* = a21 q + a22 q' + (d0 - e / h) p_n,
                # and wheel 0's modal sums N xi*, N xi'*, N' xi* at t_{n+1}
                if n == 0 or kinks[n]:
                    if n == 0:
                        for i in range(m):
                            xs[i] = a11[i] * q[i] + a12[i] * qd[i] + b0[i] * p[i]
                            vs[i] = a21[i] * q[i] + a22[i] * qd[i] + d0e[i] * p[i]
                    # a wheel entering or leaving the bridge inside this step (kink_corrections)
                    for j in range(nc):
                        for w_ in range(2):
                            if ev_step[gi, j, w_] == n:
                                for i in range(m):
                                    xs[i] += ev_kx[gi, j, w_, i] * F[j]
                                    vs[i] += ev_kv[gi, j, w_, i] * F[j]
                                if split and F[j] != 0.0:
                                    amp[2 * j + w_] = F[j]
                                    act[nact] = 2 * j + w_
                                    nact += 1
                    _wheel_sums(Nc, dNc, gi, k, 0, xs, vs, ctb[0] != 0.0, sums)
                # ---- vehicles: z* = Phi z + G0 f_n + G1 (g + pl a_x(t_{n+1})), f_n = g + pl a_x + A^T F_n,
                #      as Phi z + (G0 + G1) g + (G0 A^T) F_n [+ G0 pl a_x(t_n) + G1 pl a_x(t_{n+1})];
                #      with z_n = z*_{n-1} + W F_n: z*_n = (G0 + G1) g + Phi z*_{n-1} + (Phi W + G0 A^T) F_n
                if nv_fixed == 7 and mirror[b]:
                    # a truck that is its own mirror image, in mirror_basis' coordinates: Phi is
                    # block diagonal, the symmetric states (0-3, 7-10) apart from the antisymmetric
                    # (4-6, 11-13): 8 x 8 + 6 x 6 products instead of 14 x 14
                    for half in range(2):
                        for i in range(4):
                            r = 7 * half + i
                            acc = Ggb[r]
                            for c in range(4):
                                acc += Phib[r, c] * zs[c] + Phib[r, 7 + c] * zs[7 + c]
                            for j in range(nc):
                                acc += PWb[r, j] * F[j]
                            z[r] = acc
                        for i in range(3):
                            r = 7 * half + 4 + i
                            acc = Ggb[r]
                            for c in range(3):
                                acc += Phib[r, 4 + c] * zs[4 + c] + Phib[r, 11 + c] * zs[11 + c]
                            for j in range(nc):
                                acc += PWb[r, j] * F[j]
                            z[r] = acc
                else:
                    for r in range(n2):
                        acc = Ggb[r]
                        for c in range(n2):
                            acc += Phib[r, c] * zs[c]
                        for j in range(nc):
                            acc += PWb[r, j] * F[j]
                        z[r] = acc
                zs, z = z, zs
                if accelerating:
                    for r in range(nv):
                        fn[r] = plb[r] * axd[gi, n, r]
                        f1[r] = plb[r] * axd[gi, k, r]
                    for r in range(n2):
                        acc = 0.0
                        for c in range(nv):
                            acc += G0b[r, c] * fn[c] + G1b[r, c] * f1[c]
                        zs[r] += acc
                # ---- Eq. 16, 18 in the force-free state: f0 = -k Delta* - c Delta'*
                if split:                               # the quasi-static modes' part of the sums
                    for c in range(CW):
                        for j in range(nc):
                            wq[c, j] = 0.0
                    for a_ in range(nact):
                        ev = act[a_]
                        am = amp[ev]
                        for c in range(CW):
                            for j in range(nc):
                                wq[c, j] += am * TW[gi, k, ev, c, j]
                for j in range(nc):
                    au = 0.0
                    av = 0.0
                    for r in range(nv):
                        au += Ab[j, r] * zs[r]
                        av += Ab[j, r] * zs[nv + r]
                    if j > 0:
                        _wheel_sums(Nc, dNc, gi, k, j, xs, vs, ctb[j] != 0.0, sums)
                    if split:
                        sums[0] += wq[0, j]
                        if ctb[j] != 0.0:
                            x_ = wq[1, j]
                            for l in range(nc):
                                x_ += Xq[gi, k, j, l] * F[l]
                            sums[1] += x_
                            sums[2] += wq[2, j]
                    f0[j] = _tyre_law(ktb[j], ctb[j], au, av, sums, Vc[gi, k, j], rc[gi, k, j], rdc[gi, k, j])
                # ---- condensation: H = I + k (Zu + N B1 N^T) + c (Zv + N D1 N^T + V N' B1 N^T)
                # (N B1 N^T and N D1 N^T are symmetric: one pass over the modes per pair j <= l;
                # the damper terms only where a tyre has a damper -- the paper's trucks have none)
                if pre and not damped_b:
                    for j in range(nc):
                        kj = ktb[j]
                        for l in range(nc):
                            H[j, l] = kj * (Zub[j, l] + E1[gi, k, j, l])
                        H[j, j] += 1.0
                else:
                    for j in range(nc):
                        for l in range(j, nc):
                            e1 = 0.0
                            e2 = 0.0
                            e3 = 0.0
                            e4 = 0.0
                            if pre:
                                e1 = E1[gi, k, j, l]
                                if ctb[j] != 0.0 or ctb[l] != 0.0:
                                    e2 = E2[gi, k, j, l]
                                    e3 = E3[gi, k, j, l]
                                    e4 = E3[gi, k, l, j]
                            elif ctb[j] != 0.0 or ctb[l] != 0.0:
                                for i in range(m):
                                    nj = Nc[gi, k, j, i]
                                    nl = Nc[gi, k, l, i]
                                    e1 += nj * B1[i] * nl
                                    e2 += nj * D1[i] * nl
                                    e3 += dNc[gi, k, j, i] * B1[i] * nl
                                    e4 += dNc[gi, k, l, i] * B1[i] * nj
                            else:
                                for i in range(m):
                                    e1 += Nc[gi, k, j, i] * B1[i] * Nc[gi, k, l, i]
                            H[j, l] = (ktb[j] * (Zub[j, l] + e1)
                                       + ctb[j] * (Zvb[j, l] + e2 + Vc[gi, k, j] * e3))
                            if l != j:
                                H[l, j] = (ktb[l] * (Zub[l, j] + e1)
                                           + ctb[l] * (Zvb[l, j] + e2 + Vc[gi, k, l] * e4))
                        H[j, j] += 1.0
                if nc == 1 and H[0, 0] > 0.0:            # one wheel: F = max(f0 / H, 0), the active set's answer
                    F[0] = max(f0[0] / H[0, 0], 0.0)
                elif nc == 4:                                # the two-axle trucks: closed form
                    if not _all_in_contact4(H, f0, F):
                        _contact_forces_outlined(H, f0, active, F, work, piv, idx)
                elif not _all_in_contact(H, f0, F, work, piv):
                    _contact_forces_outlined(H, f0, active, F, work, piv, idx)
                # ---- the state at t_{n+1}: p = -N^T F, q = xi* + b1 p, q' = xi'* + e p_n / h + d1 p,
                # fused with the next step's force-free part and wheel 0's sums at t_{n+2}
                # (the other wheels' forces first, wheel by wheel over contiguous mode rows)
                if nc > 1:                                  # (one wheel: no other forces)
                    for i in range(m):
                        pn[i] = 0.0
                for j in range(1, nc):
                    fj = F[j]
                    if fj != 0.0:
                        for i in range(m):
                            pn[i] -= Nc[gi, k, j, i] * fj
                f_ = F[0]
                kn = k + 1 if k < n_int else k
                s0 = 0.0
                s1 = 0.0
                s2 = 0.0
                if ctb[0] != 0.0:
                    for i in range(m):
                        pi = (pn[i] if nc > 1 else 0.0) - Nc[gi, k, 0, i] * f_
                        qi = xs[i] + b1[i] * pi
                        qdi = vs[i] + eh[i] * p[i] + d1[i] * pi
                        q[i] = qi
                        qd[i] = qdi
                        p[i] = pi
                        x_ = a11[i] * qi + a12[i] * qdi + b0[i] * pi
                        v_ = a21[i] * qi + a22[i] * qdi + d0e[i] * pi
                        xs[i] = x_
                        vs[i] = v_
                        nn = Nc[gi, kn, 0, i]
                        s0 += nn * x_
                        s1 += nn * v_
                        s2 += dNc[gi, kn, 0, i] * x_
                else:
                    for i in range(m):
                        pi = (pn[i] if nc > 1 else 0.0) - Nc[gi, k, 0, i] * f_
                        qi = xs[i] + b1[i] * pi
                        qdi = vs[i] + eh[i] * p[i] + d1[i] * pi
                        q[i] = qi
                        qd[i] = qdi
                        p[i] = pi
                        x_ = a11[i] * qi + a12[i] * qdi + b0[i] * pi
                        xs[i] = x_
                        vs[i] = a21[i] * qi + a22[i] * qdi + d0e[i] * pi
                        s0 += Nc[gi, kn, 0, i] * x_
                sums[0] = s0
                sums[1] = s1
                sums[2] = s2

    return Kernel(kernel, parallel)


_EXACT_KERNELS: dict = {}


def exact_kernel(bridge, geometry, vehicles, state0, sensors, control, products, nv_fixed, nc_fixed,
                 outputs):
    """Exact modal and vehicle propagation with first-order-hold contact forces (see
    :func:`modal_foh_coefficients`, :func:`vehicle_foh_matrices` and docs/model.md).

    Over each step the modal forces p = -N^T F and the vehicle loads f = g + pl a_x + A^T F
    are linear in time between their values at t_n (known) and t_{n+1}; both subsystems are then
    propagated exactly, so the state at t_{n+1} is affine in the unknown F_{n+1}:

        xi_{n+1} = xi* + b1 p_{n+1},  xi'_{n+1} = xi'* + d1 p_{n+1},  z_{n+1} = z* + W F_{n+1}

    and the tyre law (Eq. 18) at t_{n+1} is the n_c x n_c system H F = f0 with
    H = I + k (Zu + N b1 N^T) + c (Zv + N d1 N^T + V N' b1 N^T), solved with lift-off.
    Accelerations at the output times come from the equations of motion.

    A wheel entering or leaving the bridge inside a step adds the correction of
    :func:`kink_corrections` (``ev_step`` (G, nc, 2), ``ev_kx, ev_kv`` (G, nc, 2, m)) to the
    force-free state of that step.

    The arguments come in groups (tuples; numba compiles them as well as single arguments):

        bridge   = (omega, zeta, cb)
        geometry = (Nc, dNc, Vc, rc, rdc, gidx, ev_step, ev_kx, ev_kv, axd)
        vehicles = (Phi, G0, G1, W, PW, Gg, Zu, Zv, Minv, C, K, g, pl, A, kt, ct, mirror)
        state0   = (xi0, xid0, u0, v0, F0init)
        sensors  = (Ps, is_acc)
        control  = (out_every, n_int, accelerating, record_states)
        products = (pre, E1, E2, E3[, split])
        nv_fixed, nc_fixed: the vehicles' DOFs and wheels (a version of the kernel is compiled
                   for each pair, with them as constants; see :func:`fixed_sizes`), or 0, 0:
                   read from the arrays (one version for every size)
        outputs  = (resp, forces, ustore, astore)

    Shapes: omega, zeta (m,); cb (12, m) from :func:`modal_foh_coefficients`; Nc, dNc
    (G, n_int+1, nc, m); Vc, rc, rdc (G, n_int+1, nc); gidx (B,); Phi (B, 2nv, 2nv); G0, G1
    (B, 2nv, nv); W = G1 A^T, PW = Phi W + G0 A^T (B, 2nv, nc); Gg = (G0 + G1) g (B, 2nv); Zu, Zv =
    A W[:nv], A W[nv:] (B, nc, nc); Minv, C, K (B, nv, nv); g, pl (B, nv); axd (G, n_int+1, nv)
    and ``accelerating`` (bool: any pl axd nonzero); A (B, nc, nv); kt, ct (B, nc); mirror (B,)
    bool: the member's vehicle arrays are in :func:`mirror_basis`' coordinates, where its ``Phi``
    is block diagonal (the (7, 4) version then skips the zero blocks; the others ignore it); initial
    state xi0, xid0 (B, m), u0, v0 (B, nv), F0init (B, nc); Ps (S, m), is_acc (S,).
    With ``pre`` the modal sums of the condensation, which depend on the geometry and the
    bridge only, come precomputed per geometry and step (:func:`contact_products`): E1 = N B1 N^T,
    E2 = N D1 N^T, E3 = N' B1 N^T, each (G, n_int+1, nc, nc) -- summed once per geometry instead
    of once per batch member; without (many distinct geometries) they are summed here.
    ``split``, from :func:`quasi_static_split` (or None), moves the quasi-static modes out of the
    time loop when ``pre`` and every member's free vibration at t = 0 is in its basis: the
    compiled kernel then gets the modal arrays on the dynamic modes only, and ``quasi`` = (True,
    Yq, TW, TS, Xq, amp0) with the tables; otherwise every mode runs in the loop.
    Outputs resp (B, S, T), forces (B, nc, T), ustore / astore (B, nv, T) if record_states.
    A call with ``pre``, sizes in ``integrate_lanes.LANE_SIZES`` and at most
    ``integrate_lanes.LANE_MODES`` modes in its loop runs :mod:`vbident.integrate_lanes`' version,
    the members in vector lanes (the same arithmetic, to round-off).
    """
    pre, E1, E2, E3, *rest = products
    split = rest[0] if rest else None
    amp0 = _initial_amplitudes(state0, geometry[5], split) if split is not None and pre else None
    if amp0 is not None:
        dyn, Nd, dNd, kxd, kvd, Yq, TW, TS, Xq = split[:9]
        omega, zeta, cb = bridge
        Nc, dNc, Vc, rc, rdc, gidx, ev_step, ev_kx, ev_kv, axd = geometry
        xi0, xid0, u0, v0, F0init = state0
        Ps, is_acc = sensors
        c = np.ascontiguousarray
        bridge = (c(omega[dyn]), c(zeta[dyn]), c(cb[:, dyn]))
        geometry = (Nd, dNd, Vc, rc, rdc, gidx, ev_step, kxd, kvd, axd)
        state0 = (c(xi0[:, dyn]), c(xid0[:, dyn]), u0, v0, F0init)
        sensors = (c(Ps[:, dyn]), is_acc)
        quasi = (True, Yq, TW, TS, Xq, amp0)
    else:
        quasi = _NO_SPLIT
    from vbident import integrate_lanes

    if integrate_lanes.applies(pre, nv_fixed, nc_fixed, bridge[0].size):
        integrate_lanes.run(bridge, geometry, vehicles, state0, sensors, control, (pre, E1, E2, E3), quasi,
                            nv_fixed, nc_fixed, outputs)
        return
    kernel = exact_version(nv_fixed, nc_fixed)
    with compiling(kernel.dispatcher, "exact"):
        kernel(geometry[5].shape[0], bridge, geometry, vehicles, state0, sensors, control, (pre, E1, E2, E3), quasi,
               outputs)


_NO_SPLIT = (False, np.zeros((1, 1, 1, 1)), np.zeros((1, 1, 1, 1, 1)), np.zeros((1, 1, 1, 1)),
             np.zeros((1, 1, 1, 1)), np.zeros((1, 1)))

SPLIT_RESIDUAL = 1e-12
"""Largest relative residual with which a member's initial free vibration on the quasi-static
modes may be written in :func:`quasi_static_split`'s initial basis; above it (a state the basis
cannot hold), the call runs every mode in the loop."""


def _initial_amplitudes(state0, gidx, split):
    """Each member's initial free vibration of the quasi-static modes, (q0, q0') on them, as
    amplitudes of the split's initial basis (B, 3 nc), or None when some member's is not in it
    (then the kernel runs without the split)."""
    dyn, basis, lazy = split[0], split[9], split[10]
    xi0, xid0 = state0[0], state0[1]
    qs = np.ones(xi0.shape[1], dtype=bool)
    qs[dyn] = False
    target = np.concatenate([xi0[:, qs], xid0[:, qs]], axis=1)          # (B, 2 mq)
    if not np.any(target):                          # the vehicles start off the bridge
        return np.zeros((xi0.shape[0], basis.shape[2]))
    # least squares, minimum norm (a wheel off the bridge: its basis columns are zero, amplitude
    # 0) through the basis' pseudo-inverse, made once per geometry; the per-call products are
    # einsum's own loops, not BLAS: a threaded BLAS call here leaves its threads spinning on the
    # cores for a while after it returns, and the kernel's threads then share them (measured:
    # the SDOF benchmark's call took 20 ms on two threads instead of 10)
    if "pinv" not in lazy:
        used = np.abs(basis).max(axis=1) > 0
        lazy["pinv"] = np.linalg.pinv(basis) * used[:, :, None]
    amp = np.einsum("bem,bm->be", lazy["pinv"][gidx], target)
    residual = np.einsum("bme,be->bm", basis[gidx], amp) - target
    scale = np.abs(target).max(axis=1)
    if np.any(np.abs(residual).max(axis=1) > SPLIT_RESIDUAL * np.where(scale > 0, scale, 1.0)):
        return None
    return np.ascontiguousarray(amp)


def quasi_static_split(cb, Nc, dNc, ev_step, ev_kx, ev_kv, Ps, is_acc, zeta, out_every: int,
                       dampers: bool):
    """The exact kernel's work on the quasi-static modes, moved out of its time loop.

    A quasi-static mode (e > 0, :func:`modal_foh_coefficients`) is its static part e p plus a
    free vibration q that no force drives: q starts at zero when the vehicles start off the
    bridge, and only the kinks of a wheel entering or leaving (:func:`kink_corrections`) set it
    going, each by ``kx F_j, kv F_j`` with the wheel's force at that step. So q is a sum over at
    most 2 n_c events of the event's free response, the same for every member with this
    geometry, times a scalar per member. What the kernel needs of those modes is therefore
    precomputed here per geometry, and its loops run over the dynamic modes only:

    - ``TW`` (G, T, 5 nc, C, nc): each wheel's modal sums (N q, N q', N' q) at step k of each
      event's unit free response (C = 3 with ``dampers``, else 1: N q only);
    - ``TS`` (G, n_out, 5 nc, S): each sensor's reading of it at the output times;
    - ``Yq`` (G, n_out, S, nc): the sensors' static part, Sp N_j^T over these modes;
    - ``Xq`` (G, T, nc, nc): N_j(t_k) (e / h) N_l(t_{k-1})^T, the quasi-static velocity's
      (e / h) p_n part of the damper sums, only with ``dampers``.

    Events are numbered 2 j + w (w = 0 entry, 1 exit). A vehicle on the bridge at t = 0 starts
    the free parts too: q0 = e N0^T (F0 - Fs) (the force at t = 0 less the static one) and
    q0' = e (N0'^T V0 F0 + N0^T F0'), so 3 nc more events 2 nc + 3 j + (0, 1, 2) start at step 0
    from the basis (e N0_j, 0), (0, e N0_j), (0, e N0'_j); the kernel's dispatcher writes each
    member's initial state in it (least squares; ``lazy`` keeps the basis' pseudo-inverse once
    made) and runs without the split
    when that leaves a residual (:data:`SPLIT_RESIDUAL`). Returns (dyn, Nd, dNd, kxd, kvd, Yq,
    TW, TS, Xq, basis, lazy) with ``dyn`` the dynamic modes' indices and Nd, dNd, kxd, kvd the
    geometry's arrays on them (contiguous copies), or None when no mode is quasi-static. Exact: the kernel with the
    split agrees with the reference to round-off (tests/test_kernel_reference.py).
    """
    e = cb[8]
    qs = e > 0
    if not np.any(qs):
        return None
    dyn = np.flatnonzero(~qs)
    c = np.ascontiguousarray
    G, T, nc, m = Nc.shape
    # the usual order, dynamic modes first: the tables read the last ones of the full rows in
    # place; else they get copies
    prefix = bool(np.all(dyn == np.arange(dyn.size)))
    lo = dyn.size if prefix else 0
    Nq, dNq = (Nc, dNc) if prefix else (c(Nc[..., qs]), c(dNc[..., qs]))
    Sq, Sqd, Sp = _sensor_state_rows(c(Ps[:, qs]), is_acc, np.sqrt(1.0 / e[qs]),     # omega on these
                                     c(np.broadcast_to(zeta, e.shape)[qs]), c(e[qs]))
    n_out = (T - 1) // out_every + 1
    Yq = c(np.einsum("si,goji->gosj", Sp, Nq[:, ::out_every, :, lo:]))
    C = 3 if dampers else 1
    E = 5 * nc                                          # 2 nc kinks, 3 nc initial states
    mq = int(np.sum(qs))
    start = np.full((G, E), -1, dtype=np.int64)
    X0, V0 = np.zeros((G, E, mq)), np.zeros((G, E, mq))
    for j in range(nc):
        for w in range(2):
            hit = ev_step[:, j, w] >= 0
            start[hit, 2 * j + w] = ev_step[hit, j, w] + 1
            X0[:, 2 * j + w] = ev_kx[:, j, w][..., qs]
            V0[:, 2 * j + w] = ev_kv[:, j, w][..., qs]
        eN, edN = e[qs] * Nq[:, 0, j, lo:], e[qs] * dNq[:, 0, j, lo:]
        X0[:, 2 * nc + 3 * j], V0[:, 2 * nc + 3 * j + 1], V0[:, 2 * nc + 3 * j + 2] = eN, eN, edN
    basis = np.concatenate([X0[:, 2 * nc:], V0[:, 2 * nc:]], axis=2).transpose(0, 2, 1)    # (G, 2 mq, 3 nc)
    start[:, 2 * nc:] = np.where(np.abs(basis).max(axis=1) > 0, 0, -1)   # a wheel off the bridge: none
    TW = np.zeros((G, T, E, C, nc))
    TS = np.zeros((G, n_out, E, Ps.shape[0]))
    _free_response_tables(c(cb[0, qs]), c(cb[1, qs]), c(cb[2, qs]), c(cb[3, qs]), Nq, dNq, lo, start,
                          X0, V0, Sq, Sqd, out_every, dampers, TW, TS)
    if dampers:
        Xq = np.zeros((G, T, nc, nc))
        Xq[:, 1:] = np.einsum("gkji,i,gkli->gkjl", Nq[:, 1:, :, lo:], cb[11, qs], Nq[:, :-1, :, lo:])
    else:
        Xq = np.zeros((1, 1, 1, 1))
    # the kernel gets contiguous copies on the dynamic modes: its time loop walks through these
    # rows for every member, and the full ones (5x longer on the benchmark's beam) fall out of
    # the core's cache: the truck ran 2x slower on two threads reading the full rows in place
    d = slice(0, dyn.size) if prefix else dyn
    return (dyn, c(Nc[..., d]), c(dNc[..., d]), c(ev_kx[..., d]), c(ev_kv[..., d]),
            Yq, TW, TS, Xq, c(basis), {})


@njit(cache=True)
def _free_response_tables(a11, a12, a21, a22, Nq, dNq, lo, start, X0, V0, Sq, Sqd, out_every, dampers,
                          TW, TS):
    """Fill ``TW, TS`` of :func:`quasi_static_split`: each event's free response, (X0, V0) at
    its step ``start`` (-1: none), propagated force-free (a11 .. a22), read by the wheels and
    the sensors; the modes are ``Nq[..., lo:lo + mq]``. Values below 1e-250 are flushed: a decayed vibration would go subnormal, whose
    arithmetic is about 100 times slower."""
    G, T, nc, _ = Nq.shape
    mq = a11.shape[0]
    S = Sq.shape[0]
    x = np.empty(mq)
    v = np.empty(mq)
    for g in range(G):
        for ev in range(start.shape[1]):
            if start[g, ev] < 0:
                continue
            for i in range(mq):
                x[i] = X0[g, ev, i]
                v[i] = V0[g, ev, i]
            for k in range(start[g, ev], T):
                for l in range(nc):
                    s0 = 0.0
                    s1 = 0.0
                    s2 = 0.0
                    for i in range(mq):
                        s0 += Nq[g, k, l, lo + i] * x[i]
                    TW[g, k, ev, 0, l] = s0
                    if dampers:
                        for i in range(mq):
                            s1 += Nq[g, k, l, lo + i] * v[i]
                            s2 += dNq[g, k, l, lo + i] * x[i]
                        TW[g, k, ev, 1, l] = s1
                        TW[g, k, ev, 2, l] = s2
                if k % out_every == 0:
                    o = k // out_every
                    for s in range(S):
                        acc = 0.0
                        for i in range(mq):
                            acc += Sq[s, i] * x[i] + Sqd[s, i] * v[i]
                        TS[g, o, ev, s] = acc
                for i in range(mq):
                    xn = a11[i] * x[i] + a12[i] * v[i]
                    vn = a21[i] * x[i] + a22[i] * v[i]
                    if abs(xn) < 1e-250 and abs(vn) < 1e-250:
                        xn = 0.0
                        vn = 0.0
                    x[i] = xn
                    v[i] = vn


def exact_version(nv_fixed: int, nc_fixed: int):
    """The compiled exact kernel for these sizes (0, 0: the general one), made on first use
    (making it is cheap; numba compiles or loads it from its cache at its first call)."""
    key = (int(nv_fixed), int(nc_fixed))
    if key not in _EXACT_KERNELS:
        _EXACT_KERNELS[key] = _exact_kernel_with(*key)
    return _EXACT_KERNELS[key]


@njit(cache=True, inline="always")
def _sensor_state_rows(Ps, is_acc, omega, zeta, e):
    """The sensors' rows on the modal state (q, q', p), each (S, m): displacement and strain
    sensors read xi = q + e p; accelerometers Eq. 8, 21 at the output time,
    xi'' = pw p - 2 zeta omega q' - omega^2 q with pw = 1 - e omega^2 (0 on the quasi-static modes,
    whose forced part has no acceleration)."""
    S, m = Ps.shape
    Sq = np.empty((S, m))
    Sqd = np.empty((S, m))
    Sp = np.empty((S, m))
    for s in range(S):
        for i in range(m):
            if is_acc[s]:
                Sq[s, i] = -omega[i] * omega[i] * Ps[s, i]
                Sqd[s, i] = -2.0 * zeta[i] * omega[i] * Ps[s, i]
                Sp[s, i] = (1.0 - e[i] * omega[i] * omega[i]) * Ps[s, i]
            else:
                Sq[s, i] = Ps[s, i]
                Sqd[s, i] = 0.0
                Sp[s, i] = e[i] * Ps[s, i]
    return Sq, Sqd, Sp


@njit(cache=True, inline="always")
def _step_rows(cb):
    """The exact step's coefficient rows the kernels' loops read, as contiguous copies:
    a11, a12, a21, a22, b0, b1, d0 - e / h, d1, e, e / h (:func:`modal_foh_coefficients`)."""
    return (cb[0].copy(), cb[1].copy(), cb[2].copy(), cb[3].copy(), cb[4].copy(), cb[5].copy(),
            cb[6] - cb[11], cb[7].copy(), cb[8].copy(), cb[11].copy())


@njit(cache=True)
def _sensor_force_rows(Sp, Nc, Yq, split, out_every, n_out):
    """With one geometry for many members, the sensors' p terms per geometry and output time:
    p = -N^T F, so Sp p = -sum_j F_j Y_j with Y_j = Sp N_j^T (+ the quasi-static modes' part
    Yq when split off), (G, n_out, S, nc), summed once per call instead of per member."""
    G, _, nc, m = Nc.shape
    S = Sp.shape[0]
    Y = np.zeros((G, n_out, S, nc))
    for g_ in range(G):
        for o_ in range(n_out):
            t_ = o_ * out_every
            for s in range(S):
                for j in range(nc):
                    acc = 0.0
                    for i in range(m):
                        acc += Sp[s, i] * Nc[g_, t_, j, i]
                    if split:
                        acc += Yq[g_, o_, s, j]
                    Y[g_, o_, s, j] = acc
    return Y


@njit(cache=True, inline="always")
def _wheel_sums(Nc, dNc, gi, k, j, xs, vs, damped, sums):
    """Wheel j's modal sums from its shape and slope rows at step k of geometry gi:
    sums = (N xi*, N xi'*, N' xi*) (the last two only for a tyre with a damper, else 0).
    Indexed in place, not through row views: a view costs the hot loop a reference count."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    if damped:
        for i in range(xs.shape[0]):
            s0 += Nc[gi, k, j, i] * xs[i]
            s1 += Nc[gi, k, j, i] * vs[i]
            s2 += dNc[gi, k, j, i] * xs[i]
    else:
        for i in range(xs.shape[0]):
            s0 += Nc[gi, k, j, i] * xs[i]
    sums[0] = s0
    sums[1] = s1
    sums[2] = s2


@njit(cache=True, inline="always")
def _tyre_law(k, c, au, av, sums, V, r, rd):
    """A wheel's tyre force from its deflection and rate (Eq. 16, 18), before lift-off:

        Delta  = a u - N xi - r                 (au = a u, sums[0] = N xi)
        Delta' = a u' - N xi' - V N' xi - r' V  (av = a u', sums[1] = N xi', sums[2] = N' xi, rd = r' V)
        F      = -k Delta - c Delta'            (compressive positive)
    """
    return -k * (au - sums[0] - r) - c * (av - sums[1] - V * sums[2] - rd)


COMPILE_NOTICE = None
"""``None``, or a callable ``notice(name)`` that the simulator calls just before numba compiles
one of the kernels in this process (not when it loads it from its on-disk cache): the command
line sets it to print its notice on stderr (:func:`announce_compile`)."""


def version_cached(dispatcher) -> bool:
    """Whether calling this compiled kernel (a numba dispatcher, one version of a kernel: its
    closure's constants are part of the key) will not compile it: it has run in this process,
    or numba's on-disk index holds an entry for its code, its constants and this machine (CPU
    name and features), and the index is fresh for the installed source. The signature is not
    compared (each version is called with one). If numba's internals have changed: True (no
    notice; also for anything that is not a numba dispatcher, such as a test's wrapper)."""
    if isinstance(dispatcher, Kernel):
        dispatcher = dispatcher.dispatcher
    try:
        if dispatcher.overloads:
            return True
        cache = dispatcher._cache
        probe = cache._index_key(None, dispatcher.targetctx.codegen())[1:]
        return any(tuple(key[1:]) == probe for key in cache._cache_file._load_index())
    except Exception:                               # numba internals changed: no notice
        return True


def announce_compile(dispatcher, name: str) -> None:
    """Call :data:`COMPILE_NOTICE` with ``name`` if it is set and ``dispatcher`` is about to
    compile (:func:`version_cached`)."""
    if COMPILE_NOTICE is not None and not version_cached(dispatcher):
        COMPILE_NOTICE(name)


@contextmanager
def compiling(dispatcher, name: str):
    """Around a kernel's call: :func:`announce_compile`, and the call's compile, if it makes
    one, cached as compiled (:func:`vbident.numba_cache.faithful`: without it, the code numba
    caches for a parallel kernel, which every later process loads, is not the code the
    compiling process runs, and it ran up to 1.7 times slower)."""
    from vbident import numba_cache

    announce_compile(dispatcher, name)
    with numba_cache.faithful(dispatcher):
        yield
