"""Contact kinematics and the set-up of the coupled vehicle-bridge system (Eq. 12-25).

Everything here is computed once per simulation batch, outside the time loop:

* the path of every wheel, ``x_j(t) = x0 + V t + dx_j``, ``y_j = y + dy_j``, and at every time
  of the integrator's grid the bridge shape ``N_j = Phi(x_j, y_j)`` (Eq. 12, 14, 17), its
  x-derivative ``N'_j`` (the ``d[N_b]/dx`` of Eq. 18), the road elevation ``r(x_j)`` and its rate
  ``dr/dx V`` (Eq. 16) -- these depend on the candidate parameters only through the kinematic
  ones (speed, x0, y, wheel offsets), so one geometry serves every batch member that shares them;
* the vehicles of a scenario stacked into one block-diagonal linear system;
* the static equilibrium of bridge and vehicles at t = 0 (vehicles start in static equilibrium
  on the road or the deck, bridge deflected accordingly, all velocities zero);
* the stable step of the explicit RK4 integrator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vbident.vehicles import VehicleMatrices


@dataclass(frozen=True)
class StackedVehicles:
    """All vehicles of a scenario as one block-diagonal system (batched).

    M, C, K (B, nv, nv); gravity (B, nv); A (B, nc, nv) contact rows; k, c (B, nc);
    dx, dy (B, nc) wheel offsets from the reference point of the wheel's vehicle;
    pitch_load (B, nv) load on each DOF per unit longitudinal acceleration of its vehicle;
    wheel_vehicle (nc,) index of the vehicle that owns each wheel; dof_vehicle (nv,) likewise.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    gravity: np.ndarray
    A: np.ndarray
    k: np.ndarray
    c: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    pitch_load: np.ndarray
    wheel_vehicle: np.ndarray
    dof_vehicle: np.ndarray


def stack_vehicles(mats: list[VehicleMatrices]) -> StackedVehicles:
    """Block-diagonal assembly of several vehicles' batched matrices."""
    B = mats[0].M.shape[0]
    nv = sum(m.n_dof for m in mats)
    nc = sum(m.n_wheels for m in mats)
    M = np.zeros((B, nv, nv))
    C = np.zeros((B, nv, nv))
    K = np.zeros((B, nv, nv))
    g = np.zeros((B, nv))
    A = np.zeros((B, nc, nv))
    k = np.zeros((B, nc))
    c = np.zeros((B, nc))
    dx = np.zeros((B, nc))
    dy = np.zeros((B, nc))
    pl = np.zeros((B, nv))
    wv = np.zeros(nc, dtype=np.int64)
    dv = np.zeros(nv, dtype=np.int64)
    r0 = w0 = 0
    for i, m in enumerate(mats):
        r1, w1 = r0 + m.n_dof, w0 + m.n_wheels
        M[:, r0:r1, r0:r1] = m.M
        C[:, r0:r1, r0:r1] = m.C
        K[:, r0:r1, r0:r1] = m.K
        g[:, r0:r1] = m.gravity
        A[:, w0:w1, r0:r1] = m.contact
        k[:, w0:w1] = m.k_tyre
        c[:, w0:w1] = m.c_tyre
        dx[:, w0:w1] = m.dx
        dy[:, w0:w1] = m.dy
        if m.pitch_load is not None:
            pl[:, r0:r1] = m.pitch_load
        wv[w0:w1] = i
        dv[r0:r1] = i
        r0, w0 = r1, w1
    return StackedVehicles(M, C, K, g, A, k, c, dx, dy, pl, wv, dv)


@dataclass(frozen=True)
class ContactGeometry:
    """Bridge shapes and road under every wheel on a time grid, for G distinct kinematics.

    N, dN (G, T, nc, m); V, r, rdot (G, T, nc); x (G, T, nc) wheel positions.
    """

    N: np.ndarray
    dN: np.ndarray
    V: np.ndarray
    r: np.ndarray
    rdot: np.ndarray
    x: np.ndarray


@dataclass(frozen=True)
class Motion:
    """Longitudinal motion of a vehicle's reference point.

    Either constant ``acceleration`` from ``speed`` at t = 0 (negative: braking; a vehicle that
    brakes to a stop stays stopped), or a speed history ``profile`` = (times, speeds) linearly
    interpolated, whose position is its exact integral. Returns position x(t), speed V(t) and
    acceleration a(t) = dV/dt.
    """

    x0: float
    speed: float
    acceleration: float = 0.0
    profile: tuple[np.ndarray, np.ndarray] | None = None

    def at(self, t: np.ndarray):
        t = np.asarray(t, dtype=float)
        if self.profile is not None:
            tp, vp = self.profile
            if t.size and (t.min() < tp[0] - 1e-12 or t.max() > tp[-1] + 1e-12):
                raise ValueError(f"the speed profile covers t = {tp[0]:g} .. {tp[-1]:g} s but the "
                                 f"simulation needs t = {t.min():g} .. {t.max():g} s")
            slope = np.diff(vp) / np.diff(tp)
            X = self.x0 + np.concatenate([[0.0], np.cumsum(0.5 * (vp[1:] + vp[:-1]) * np.diff(tp))])
            k = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, tp.size - 2)
            tau = t - tp[k]
            return X[k] + vp[k] * tau + 0.5 * slope[k] * tau**2, vp[k] + slope[k] * tau, slope[k]
        v0, acc = self.speed, self.acceleration
        t_stop = -v0 / acc if acc < 0 else np.inf
        tt = np.minimum(t, t_stop)
        x = self.x0 + v0 * tt + 0.5 * acc * tt**2
        moving = t < t_stop
        return x, np.where(moving, v0 + acc * tt, 0.0), np.where(moving, acc, 0.0)

    def time_to_reach(self, x: float) -> float:
        """First time the reference point reaches x (inf if it never does)."""
        d = x - self.x0
        if d <= 0:
            return 0.0
        if self.profile is not None:
            tp = self.profile[0]
            fine = np.linspace(tp[0], tp[-1], 20001)
            xs = self.at(fine)[0]
            hit = np.flatnonzero(xs >= x)
            return float(fine[hit[0]]) if hit.size else np.inf
        v0, acc = self.speed, self.acceleration
        if acc == 0:
            return d / v0
        disc = v0**2 + 2 * acc * d
        if disc < 0:
            return np.inf                                # stops before reaching x
        return float((-v0 + np.sqrt(disc)) / acc)


def contact_geometry(bridge, road, X: np.ndarray, V: np.ndarray, y: np.ndarray) -> ContactGeometry:
    """Shapes and road at each wheel for each of G kinematic cases (Eq. 12-18).

    Parameters
    ----------
    bridge : Bridge
        Any bridge model: its ``shapes_at`` and ``slopes_at`` give N and N' under the wheels.
    road : Road
        The road profile: elevation r and slope (r' V is the rate under a moving wheel).
    X, V : ndarray, shape (G, T, nc)
        Position along the bridge (m) and speed (m/s) of each wheel's contact point at each time.
    y : ndarray, shape (G, nc)
        Each wheel's lateral position (m).

    Returns
    -------
    ContactGeometry
        N, dN (G, T, nc, m), V, r, rdot (G, T, nc) and the positions x (G, T, nc).
    """
    G, T, nc = X.shape
    m = bridge.n_modes
    Y = np.broadcast_to(y[:, None, :], X.shape)
    N = bridge.shapes_at(X.ravel(), Y.ravel()).reshape(G, T, nc, m)
    dN = bridge.slopes_at(X.ravel(), Y.ravel()).reshape(G, T, nc, m)
    if X.size:
        road = road.tabulated(float(X.min()), float(X.max()))
    r = road.elevation(X)
    rdot = road.slope(X) * V
    return ContactGeometry(np.ascontiguousarray(N), np.ascontiguousarray(dN), np.ascontiguousarray(V),
                           np.ascontiguousarray(r), np.ascontiguousarray(rdot), X)


def static_equilibrium(omega: np.ndarray, veh: StackedVehicles, N0: np.ndarray, r0: np.ndarray,
                       load0: np.ndarray | None = None):
    """Static equilibrium of bridge and vehicles with every wheel in contact (batched).

    With F_j = -k_j (a_j u - N_j xi - r_j) the equilibrium equations

        omega^2 xi + N^T F = 0,      K_v u - A^T F = g

    become the linear system

        [Omega^2 + N^T k N    -N^T k A       ] [xi]   [ -N^T k r     ]
        [ -A^T k N            K_v + A^T k A  ] [u ] = [ g + A^T k r  ].

    N0 (B, nc, m), r0 (B, nc); ``load0`` (B, nv) an extra vehicle load added to g (the inertial
    pitch load at t = 0). Returns xi (B, m), u (B, nv), F (B, nc).

    With every omega > 0 the bridge is condensed out (xi = -Omega^-2 N^T F): with
    Q = N Omega^-2 N^T and R = (I + k Q)^-1 k the wheels' forces are F = -R (A u - r) and

        (K_v + A^T R A) u = g + A^T R r,

    an nv x nv system per member instead of (m + nv) x (m + nv) -- the same equilibrium.
    """
    B, nc, m = N0.shape
    if np.all(omega > 0):
        gravity = veh.gravity + (0.0 if load0 is None else load0)
        Nw = N0 / omega**2                                          # N Omega^-2 (B, nc, m)
        Q = Nw @ np.swapaxes(N0, 1, 2)
        R = np.linalg.solve(np.eye(nc) + veh.k[:, :, None] * Q, np.broadcast_to(
            np.eye(nc), (B, nc, nc)) * veh.k[:, None, :])
        At = np.swapaxes(veh.A, 1, 2)
        u = np.linalg.solve(veh.K + At @ R @ veh.A, (gravity[:, :, None] + At @ (R @ r0[:, :, None])))[..., 0]
        F = -(R @ (veh.A @ u[:, :, None] - r0[:, :, None]))[..., 0]
        xi = -(np.swapaxes(Nw, 1, 2) @ F[:, :, None])[..., 0]
        return xi, u, F
    return static_equilibrium_full(omega, veh, N0, r0, load0)


def static_equilibrium_full(omega: np.ndarray, veh: StackedVehicles, N0: np.ndarray, r0: np.ndarray,
                            load0: np.ndarray | None = None):
    """:func:`static_equilibrium` by the whole (m + nv) x (m + nv) system (any omega >= 0)."""
    B, nc, m = N0.shape
    nv = veh.M.shape[1]
    kN = veh.k[:, :, None] * N0                                     # (B, nc, m)
    kA = veh.k[:, :, None] * veh.A                                  # (B, nc, nv)
    Kt = np.zeros((B, m + nv, m + nv))
    Kt[:, :m, :m] = np.einsum("bjm,bjn->bmn", N0, kN)
    Kt[:, np.arange(m), np.arange(m)] += omega**2
    Kt[:, :m, m:] = -np.einsum("bjm,bjv->bmv", N0, kA)
    Kt[:, m:, :m] = -np.einsum("bjv,bjm->bvm", veh.A, kN)
    Kt[:, m:, m:] = veh.K + np.einsum("bjv,bjw->bvw", veh.A, kA)
    rhs = np.zeros((B, m + nv))
    rhs[:, :m] = -np.einsum("bjm,bj->bm", kN, r0)
    rhs[:, m:] = veh.gravity + np.einsum("bjv,bj->bv", kA, r0) + (0.0 if load0 is None else load0)
    sol = np.linalg.solve(Kt, rhs[..., None])[..., 0]
    xi, u = sol[:, :m], sol[:, m:]
    F = -veh.k * (np.einsum("bjv,bv->bj", veh.A, u) - np.einsum("bjm,bm->bj", N0, xi) - r0)
    return xi, u, F


def rk4_stable_step(omega, zeta, veh: StackedVehicles, geo: ContactGeometry, safety: float = 2.5) -> float:
    """Largest RK4 step that keeps the coupled system stable, from an upper bound of its
    spectral radius.

    With mass-normalised coordinates the undamped coupled stiffness is the block-diagonal
    ``diag(omega^2, M_v^-1/2 K_v M_v^-1/2)`` plus one rank-one term per wheel,
    ``k_j b_j b_j^T`` with ``b_j = [N_j, -M_v^-1/2 a_j]``; Weyl's inequality bounds its largest
    eigenvalue by the block maximum plus ``sum_j k_j (|N_j|^2 + a_j M_v^-1 a_j^T)``, and likewise
    for damping (plus the convective term ``c_j V |N'_j| |N_j|``). With ``lambda_K`` and
    ``lambda_C`` those bounds, every eigenvalue of the first-order system has modulus at most
    ``rho = lambda_C / 2 + sqrt(lambda_C^2 / 4 + lambda_K)``; RK4 is stable for
    ``h rho < 2.78`` (real axis) and ``< 2.83`` (imaginary axis): we take ``h = safety / rho``.
    """
    Minv = np.linalg.inv(veh.M)
    lam_vk = np.max(np.real(np.linalg.eigvals(Minv @ veh.K)), axis=-1)
    lam_vc = np.max(np.real(np.linalg.eigvals(Minv @ veh.C)), axis=-1)
    aMa = np.einsum("bjv,bvw,bjw->bj", veh.A, Minv, veh.A)          # (B, nc)
    n2 = np.max(np.sum(geo.N**2, axis=-1), axis=1)                    # (G, nc)
    nmax = np.sqrt(n2)
    dnmax = np.max(np.sqrt(np.sum(geo.dN**2, axis=-1)) * geo.V, axis=1)
    n2, nmax, dnmax = n2.max(0), nmax.max(0), dnmax.max(0)            # worst over geometries
    lam_k = (np.maximum(np.max(omega**2), lam_vk) + np.sum(veh.k * (n2 + aMa), axis=1)
             + np.sum(veh.c * dnmax * nmax, axis=1))
    lam_c = np.maximum(np.max(2 * zeta * omega), lam_vc) + np.sum(veh.c * (n2 + aMa), axis=1)
    rho = lam_c / 2 + np.sqrt(lam_c**2 / 4 + lam_k)
    return float(safety / rho.max())
