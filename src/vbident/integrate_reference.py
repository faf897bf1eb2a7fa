"""Readable plain-numpy reference of the integrators of :mod:`vbident.integrate`.

:func:`newmark_reference` and :func:`rk4_reference` take exactly the arguments of
:func:`vbident.integrate.newmark_kernel` and :func:`vbident.integrate.rk4_kernel` and fill the
same output arrays in place, so either can be swapped in for the compiled kernel. They are
written from the equations of the :mod:`vbident.integrate` docstring, not translated from the
kernels: vectorised over the batch with numpy, a Python loop over time steps only, no numba.
They are slow (the time loop is interpreted) and exist to check the kernels and to be read.

Notation (all batched: a leading axis b over the B batch members)

    xi, xi_d, xi_dd   modal displacements, velocities, accelerations   (B, m)
    u, u_d, u_dd      vehicle DOFs, their velocities, accelerations    (B, nv)
    F                 contact (tyre) forces, compressive positive      (B, nc)
    N, N_x            bridge shape Phi(x_j, y_j) at each wheel and its x-derivative (B, nc, m)
    V, r, r_t         wheel speed, road elevation and its rate dr/dx V under each wheel (B, nc)
    A                 contact rows a_j (B, nc, nv);  k, c: tyre spring and damper (B, nc)

and the coupled equations (paper Eq. numbers):

    xi_dd + 2 zeta omega xi_d + omega^2 xi = - N^T F                    (Eq. 8, 21, 23)
    M u_dd + C u_d + K u                   = g + p a_x + A^T F          (Eq. 3, 22)
    F = -k Delta - c Delta_t,  F := 0 where that is negative (lift-off)  (Eq. 18)
    Delta   = A u - N xi - r
    Delta_t = A u_d - N xi_d - V N_x xi - r_t                            (Eq. 16)

``p a_x`` is the inertial pitch load of a vehicle with longitudinal acceleration ``a_x``
(arguments ``pl`` and ``axd``). Geometry arrays are indexed ``[gidx[b], k]``: the kinematic
case of member b at the k-th time of the integrator's grid.
"""

from __future__ import annotations

import numpy as np

from vbident.integrate import BETA, GAMMA


def _record(o, xi, xi_dd, u, u_dd, F, Ps, is_acc, resp, forces, ustore, astore, record_states):
    """Write output sample o: sensor readings Ps xi (displacement-type sensors, strains
    included) or Ps xi_dd (accelerometers), contact forces and, if asked, the vehicle states."""
    resp[:, :, o] = np.where(is_acc[None, :], xi_dd @ Ps.T, xi @ Ps.T)
    forces[:, :, o] = F
    if record_states:
        ustore[:, :, o] = u
        astore[:, :, o] = u_dd


# ============================================================================ Newmark
def _solve_on_active_set(H, F0, active):
    """Solve H[a, a] F[a] = F0[a] on each member's active set a, F = 0 elsewhere.

    Batched with masks: the rows and columns of released wheels are replaced by those of the
    identity and their right-hand side by 0, which decouples them (F_j = 0 exactly) from the
    active block, whose solution is unchanged."""
    both = active[:, :, None] & active[:, None, :]
    H_a = np.where(both, H, np.eye(H.shape[1]))
    rhs = np.where(active, F0, 0.0)
    return np.linalg.solve(H_a, rhs[:, :, None])[:, :, 0]


def _contact_forces(H, F0):
    """The contact forces of one Newmark step: H F = F0 with lift-off (Eq. 18, F >= 0).

    Active set, per batch member: start with every wheel in contact; wheels whose force comes
    out tensile are released (F_j = 0) and the system re-solved; once no force is tensile,
    a released wheel is put back if its tyre law, evaluated with the other wheels' forces,

        F_j^trial = F0_j - sum_{l != j} H_jl F_l          (that is Eq. 18 with F_j = 0),

    would push (F_j^trial > 0); repeat until nothing changes (at most 2 nc + 2 passes, then any
    force still tensile is set to 0). A member that has converged keeps its active set, so
    later passes leave it unchanged while others are still iterating."""
    B, nc, _ = H.shape
    H_off = H * (1.0 - np.eye(nc))                  # H with its diagonal removed
    active = np.ones((B, nc), dtype=bool)
    for _pass in range(2 * nc + 2):
        F = _solve_on_active_set(H, F0, active)
        tensile = active & (F < 0.0)
        releasing = tensile.any(axis=1)             # these members re-solve before any landing
        trial = F0 - np.einsum("bjl,bl->bj", H_off, F)
        landing = ~active & (trial > 0.0) & ~releasing[:, None]
        if not (tensile.any() or landing.any()):
            break
        active = (active & ~tensile) | landing
    return np.where(F < 0.0, 0.0, F)


def newmark_reference(bridge, geometry, vehicles, state0, sensors, control, outputs):
    """Newmark average acceleration (beta = 1/4, gamma = 1/2) on the coupled system, each step
    condensed onto the contact forces; same arguments and outputs as
    :func:`vbident.integrate.newmark_kernel` (``Sinv = (M + gamma dt C + beta dt^2 K)^-1``,
    ``Z = A Sinv A^T``). Fills resp (B, S, T), forces (B, nc, T) and, if ``record_states``,
    ustore / astore (B, nv, T) in place; returns None.

    Newmark's rule for any coordinate q over one step dt:

        q_{n+1}   = q~   + beta dt^2 q_dd_{n+1},   q~   = q_n + dt q_d_n + (1/2 - beta) dt^2 q_dd_n
        q_d_{n+1} = q_d~ + gamma dt q_dd_{n+1},    q_d~ = q_d_n + (1 - gamma) dt q_dd_n

    Put into the equations of motion at t_{n+1}, the accelerations are affine in the unknown
    contact forces F:

        bridge   xi_dd = xi_dd_0 - D N^T F,   D = diag 1 / (1 + 2 zeta omega gamma dt + omega^2 beta dt^2)
                 xi_dd_0 = -D (2 zeta omega xi_d~ + omega^2 xi~)
        vehicle  u_dd = u_dd_0 + Sinv A^T F,   u_dd_0 = Sinv (g + p a_x - C u_d~ - K u~)

    and so are the tyre deformations (Eq. 16). With the starred "force-free" states
    q* = q~ + beta dt^2 q_dd_0, q_d* = q_d~ + gamma dt q_dd_0:

        Delta   = Delta*   + beta dt^2 E F,                   E = Z + N D N^T
        Delta_t = Delta_t* + (gamma dt E + V beta dt^2 Y) F,  Y = N_x D N^T

    so the tyre law F = -k Delta - c Delta_t (Eq. 18) becomes the nc x nc system

        H F = F0,   H = I + k beta dt^2 E + c (gamma dt E + V beta dt^2 Y),   F0 = -k Delta* - c Delta_t*

    (k, c, V multiply rows), solved with lift-off by :func:`_contact_forces`.
    """
    omega, zeta = bridge
    Nc, dNc, Vc, rc, rdc, gidx, axd = geometry
    Sinv, C, K, g, pl, A, kt, ct, Z = vehicles
    xi0, xid0, xidd0, u0, v0, a0, F0init = state0
    Ps, is_acc = sensors
    dt, out_every, n_int, record_states = control
    resp, forces, ustore, astore = outputs
    b2 = BETA * dt * dt                             # beta dt^2
    g1 = GAMMA * dt                                 # gamma dt
    two_zeta_omega = 2.0 * zeta * omega
    omega2 = omega * omega
    D = 1.0 / (1.0 + two_zeta_omega * g1 + omega2 * b2)          # (m,) modal Newmark divisor
    eye_c = np.eye(kt.shape[1])

    xi, xi_d, xi_dd = xi0.copy(), xid0.copy(), xidd0.copy()
    u, u_d, u_dd = u0.copy(), v0.copy(), a0.copy()
    _record(0, xi, xi_dd, u, u_dd, F0init, Ps, is_acc, resp, forces, ustore, astore, record_states)

    for n in range(n_int):
        k = n + 1                                   # grid index of t_{n+1}
        N, N_x = Nc[gidx, k], dNc[gidx, k]          # (B, nc, m)
        V, r, r_t = Vc[gidx, k], rc[gidx, k], rdc[gidx, k]
        a_x = axd[gidx, k]                          # (B, nv) longitudinal acceleration per DOF

        # ---- Newmark predictors (the part of q_{n+1} known from step n)
        xi_p = xi + dt * xi_d + (0.5 - BETA) * dt * dt * xi_dd
        xi_d_p = xi_d + (1.0 - GAMMA) * dt * xi_dd
        u_p = u + dt * u_d + (0.5 - BETA) * dt * dt * u_dd
        u_d_p = u_d + (1.0 - GAMMA) * dt * u_dd

        # ---- force-free accelerations and states (F = 0 in Eq. 8/21 and Eq. 3/22)
        xi_dd_0 = -D * (two_zeta_omega * xi_d_p + omega2 * xi_p)
        xi_s, xi_d_s = xi_p + b2 * xi_dd_0, xi_d_p + g1 * xi_dd_0
        load = g + pl * a_x - np.einsum("bvw,bw->bv", C, u_d_p) - np.einsum("bvw,bw->bv", K, u_p)
        u_dd_0 = np.einsum("bvw,bw->bv", Sinv, load)
        u_s, u_d_s = u_p + b2 * u_dd_0, u_d_p + g1 * u_dd_0

        # ---- tyre deformation and its rate in the force-free state (Eq. 16), its force (Eq. 18)
        Delta_s = (np.einsum("bjv,bv->bj", A, u_s) - np.einsum("bjm,bm->bj", N, xi_s) - r)
        Delta_t_s = (np.einsum("bjv,bv->bj", A, u_d_s) - np.einsum("bjm,bm->bj", N, xi_d_s)
                     - V * np.einsum("bjm,bm->bj", N_x, xi_s) - r_t)
        F0 = -kt * Delta_s - ct * Delta_t_s

        # ---- condensation: how the forces feed back on the deformations, H F = F0
        E = Z + np.einsum("bjm,m,blm->bjl", N, D, N)
        Y = np.einsum("bjm,m,blm->bjl", N_x, D, N)
        H = (eye_c + kt[:, :, None] * b2 * E
             + ct[:, :, None] * (g1 * E + V[:, :, None] * b2 * Y))
        F = _contact_forces(H, F0)

        # ---- accelerations at t_{n+1}, then Newmark's update of displacements and velocities
        xi_dd = xi_dd_0 - D * np.einsum("bjm,bj->bm", N, F)
        u_dd = u_dd_0 + np.einsum("bvw,bw->bv", Sinv, np.einsum("bjv,bj->bv", A, F))
        xi, xi_d = xi_p + b2 * xi_dd, xi_d_p + g1 * xi_dd
        u, u_d = u_p + b2 * u_dd, u_d_p + g1 * u_dd

        if k % out_every == 0:
            _record(k // out_every, xi, xi_dd, u, u_dd, F, Ps, is_acc,
                    resp, forces, ustore, astore, record_states)


# ============================================================================ RK4
def _rk4_rhs(k, state, omega, zeta, Nc, dNc, Vc, rc, rdc, gidx, Minv, C, K, g, pl, axd, A, kt, ct):
    """Right-hand side of the first-order system y' = f(t, y), y = (xi, xi_d, u, u_d), at grid
    index k; also returns the contact forces, clamped at zero (Eq. 18)."""
    xi, xi_d, u, u_d = state
    N, N_x = Nc[gidx, k], dNc[gidx, k]
    V, r, r_t = Vc[gidx, k], rc[gidx, k], rdc[gidx, k]
    Delta = np.einsum("bjv,bv->bj", A, u) - np.einsum("bjm,bm->bj", N, xi) - r               # Eq. 16
    Delta_t = (np.einsum("bjv,bv->bj", A, u_d) - np.einsum("bjm,bm->bj", N, xi_d)
               - V * np.einsum("bjm,bm->bj", N_x, xi) - r_t)
    F = -kt * Delta - ct * Delta_t                                                             # Eq. 18
    F = np.where(F > 0.0, F, 0.0)                                                              # lift-off
    xi_dd = -np.einsum("bjm,bj->bm", N, F) - 2.0 * zeta * omega * xi_d - omega**2 * xi         # Eq. 8, 21
    load = (g + pl * axd[gidx, k] + np.einsum("bjv,bj->bv", A, F)
            - np.einsum("bvw,bw->bv", C, u_d) - np.einsum("bvw,bw->bv", K, u))
    u_dd = np.einsum("bvw,bw->bv", Minv, load)                                                  # Eq. 3, 22
    return (xi_d, xi_dd, u_d, u_dd), F


def rk4_reference(bridge, geometry, vehicles, state0, sensors, control, outputs):
    """Classical fourth-order Runge-Kutta with step h; same arguments and outputs as
    :func:`vbident.integrate.rk4_kernel` (``Minv = M^-1``; geometry sampled every h/2: index
    2n at t_n, 2n + 1 at t_n + h/2). Fills the outputs in place; returns None.

        k1 = f(t_n, y_n)                 k2 = f(t_n + h/2, y_n + h/2 k1)
        k3 = f(t_n + h/2, y_n + h/2 k2)  k4 = f(t_n + h, y_n + h k3)
        y_{n+1} = y_n + h/6 (k1 + 2 k2 + 2 k3 + k4)

    Output samples (every ``out_every`` steps) take the accelerations and forces of f(t_n, y_n).
    """
    omega, zeta = bridge
    Nc, dNc, Vc, rc, rdc, gidx, axd = geometry
    Minv, C, K, g, pl, A, kt, ct = vehicles
    xi0, xid0, u0, v0 = state0
    Ps, is_acc = sensors
    h, out_every, n_int, record_states = control
    resp, forces, ustore, astore = outputs
    args = (omega, zeta, Nc, dNc, Vc, rc, rdc, gidx, Minv, C, K, g, pl, axd, A, kt, ct)

    def f(k, y):
        return _rk4_rhs(k, y, *args)

    def step(y, s, dy):                             # y + s dy, component by component
        return tuple(q + s * dq for q, dq in zip(y, dy))

    y = (xi0.copy(), xid0.copy(), u0.copy(), v0.copy())
    for n in range(n_int + 1):
        if n % out_every == 0:
            (_, xi_dd, _, u_dd), F = f(2 * n, y)
            _record(n // out_every, y[0], xi_dd, y[2], u_dd, F, Ps, is_acc,
                    resp, forces, ustore, astore, record_states)
        if n == n_int:
            break
        k1, _ = f(2 * n, y)
        k2, _ = f(2 * n + 1, step(y, 0.5 * h, k1))
        k3, _ = f(2 * n + 1, step(y, 0.5 * h, k2))
        k4, _ = f(2 * n + 2, step(y, h, k3))
        y = tuple(q + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
                  for q, d1, d2, d3, d4 in zip(y, k1, k2, k3, k4))


# ============================================================================ exact (first-order hold)
def exact_reference(bridge, geometry, vehicles, state0, sensors, control, products, nv_fixed, nc_fixed,
                    outputs):
    """Exact modal and vehicle propagation under first-order-hold forces; same arguments and
    outputs as :func:`vbident.integrate.exact_kernel` (whose shortcuts ``PW = Phi W + G0 A^T``,
    ``Gg = (G0 + G1) g``, ``accelerating`` and the precomputed contact products ``pre, E1, E2,
    E3`` this reference does not use: it sums them itself; nor ``nv_fixed, nc_fixed``, the
    kernel's compile-time sizes). Fills the outputs
    in place.

    Over a step the modal force p = -N^T F and the vehicle load f = g + p_x a_x + A^T F are
    taken linear in time between t_n and t_{n+1}. Each mode's state then advances exactly
    (coefficients ``cb`` of :func:`vbident.integrate.modal_foh_coefficients`), and so does the
    vehicles' state z = (u, u_d) (``Phi, G0, G1`` of :func:`vbident.integrate.vehicle_foh_matrices`):

        q_{n+1}   = a11 q_n + a12 q_d_n + b0 p_n + b1 p_{n+1}
        q_d_{n+1} = a21 q_n + a22 q_d_n + d0 p_n + d1 p_{n+1}
        z_{n+1}   = Phi z_n + G0 f_n + G1 f_{n+1}

    plus, in the step where a wheel enters or leaves the bridge, the correction of
    :func:`vbident.integrate.kink_corrections` (``ev_step, ev_kx, ev_kv``) on the force-free
    modal state, where q is the modal state less its quasi-static part, xi = q + e p (e = 1 / omega^2 on the
    modes treated as quasi-static, else 0; for those, xi_d = q_d + e (p_{n+1} - p_n) / h).
    Everything at t_{n+1} is affine in F = F_{n+1}:

        xi   = xi*   + B1 p,        xi*   = a11 q + a12 q_d + b0 p_n,            B1 = b1 + e
        xi_d = xi_d* + D1 p,        xi_d* = a21 q + a22 q_d + (d0 - e / h) p_n,  D1 = d1 + e / h
        z    = z* + W F,            z*    = Phi z_n + G0 f_n + G1 (g + p_x a_x(t_{n+1})),  W = G1 A^T

    so the tyre law (Eq. 16, 18) becomes H F = F0 with

        H  = I + k (Zu + N B1 N^T) + c (Zv + N D1 N^T + V N_x B1 N^T),  Zu, Zv = A W_u, A W_v
        F0 = -k Delta* - c Delta_t*

    solved with lift-off by :func:`_contact_forces` as in the Newmark step. Accelerations at the
    output times from the equations of motion: xi_dd = p - 2 zeta omega xi_d - omega^2 xi
    (on quasi-static modes the free part's, -2 zeta omega q_d - omega^2 q).
    """
    omega, zeta, cb = bridge
    Nc, dNc, Vc, rc, rdc, gidx, ev_step, ev_kx, ev_kv, axd = geometry
    Phi, G0, G1, W, PW, Gg, Zu, Zv, Minv, C, K, g, pl, A, kt, ct = vehicles[:16]
    xi0, xid0, u0, v0, F0init = state0
    Ps, is_acc = sensors
    out_every, n_int, accelerating, record_states = control
    resp, forces, ustore, astore = outputs
    a11, a12, a21, a22, b0, b1, d0, d1, e, B1, D1, e_h = cb
    nv = g.shape[1]
    eye_c = np.eye(kt.shape[1])
    q, q_d = xi0.copy(), xid0.copy()
    z = np.concatenate([u0, v0], axis=1)
    F = F0init.copy()
    p = -np.einsum("bjm,bj->bm", Nc[gidx, 0], F)

    def record(o, k):
        xi = q + e * p
        xi_dd = (1.0 - e * omega**2) * p - 2.0 * zeta * omega * q_d - omega**2 * q
        load = (g + pl * axd[gidx, k] + np.einsum("bjv,bj->bv", A, F)
                - np.einsum("bvw,bw->bv", C, z[:, nv:]) - np.einsum("bvw,bw->bv", K, z[:, :nv]))
        u_dd = np.einsum("bvw,bw->bv", Minv, load)
        _record(o, xi, xi_dd, z[:, :nv], u_dd, F, Ps, is_acc, resp, forces, ustore, astore, record_states)

    record(0, 0)
    for n in range(n_int):
        k = n + 1
        N, N_x = Nc[gidx, k], dNc[gidx, k]
        V, r, r_t = Vc[gidx, k], rc[gidx, k], rdc[gidx, k]
        xi_s = a11 * q + a12 * q_d + b0 * p
        xi_d_s = a21 * q + a22 * q_d + (d0 - e_h) * p
        # a wheel entering (w = 0) or leaving (w = 1) the bridge inside this step
        hit = ev_step[gidx] == n                                 # (B, nc, 2)
        xi_s = xi_s + np.einsum("bjw,bjwm,bj->bm", hit, ev_kx[gidx], F)
        xi_d_s = xi_d_s + np.einsum("bjw,bjwm,bj->bm", hit, ev_kv[gidx], F)
        f_n = g + pl * axd[gidx, n] + np.einsum("bjv,bj->bv", A, F)
        f_1 = g + pl * axd[gidx, k]
        z_s = (np.einsum("bij,bj->bi", Phi, z) + np.einsum("biv,bv->bi", G0, f_n)
               + np.einsum("biv,bv->bi", G1, f_1))
        Delta_s = np.einsum("bjv,bv->bj", A, z_s[:, :nv]) - np.einsum("bjm,bm->bj", N, xi_s) - r
        Delta_t_s = (np.einsum("bjv,bv->bj", A, z_s[:, nv:]) - np.einsum("bjm,bm->bj", N, xi_d_s)
                     - V * np.einsum("bjm,bm->bj", N_x, xi_s) - r_t)
        F0 = -kt * Delta_s - ct * Delta_t_s
        H = (eye_c + kt[:, :, None] * (Zu + np.einsum("bjm,m,blm->bjl", N, B1, N))
             + ct[:, :, None] * (Zv + np.einsum("bjm,m,blm->bjl", N, D1, N)
                                 + V[:, :, None] * np.einsum("bjm,m,blm->bjl", N_x, B1, N)))
        F = _contact_forces(H, F0)
        p_old, p = p, -np.einsum("bjm,bj->bm", N, F)
        q = xi_s + b1 * p
        q_d = xi_d_s + e_h * p_old + d1 * p
        z = z_s + np.einsum("bij,bj->bi", W, F)
        if k % out_every == 0:
            record(k // out_every, k)
