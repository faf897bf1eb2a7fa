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
        wv[w0:w1] = i
        dv[r0:r1] = i
        r0, w0 = r1, w1
    return StackedVehicles(M, C, K, g, A, k, c, dx, dy, wv, dv)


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


def contact_geometry(bridge, road, times: np.ndarray, speed: np.ndarray, x0: np.ndarray,
                     y: np.ndarray) -> ContactGeometry:
    """Shapes and road at each wheel for each of G kinematic cases.

    ``speed, x0, y`` are (G, nc): the travel speed, initial position and lateral position of
    each wheel's contact point (vehicle values plus wheel offsets).
    """
    G, nc = speed.shape
    T = times.size
    m = bridge.n_modes
    X = x0[:, None, :] + speed[:, None, :] * times[None, :, None]          # (G, T, nc)
    Y = np.broadcast_to(y[:, None, :], X.shape)
    V = np.broadcast_to(speed[:, None, :], X.shape).copy()
    N = bridge.shapes_at(X.ravel(), Y.ravel()).reshape(G, T, nc, m)
    dN = bridge.slopes_at(X.ravel(), Y.ravel()).reshape(G, T, nc, m)
    r = road.elevation(X)
    rdot = road.slope(X) * V
    return ContactGeometry(np.ascontiguousarray(N), np.ascontiguousarray(dN), V,
                           np.ascontiguousarray(r), np.ascontiguousarray(rdot), X)


def static_equilibrium(omega: np.ndarray, veh: StackedVehicles, N0: np.ndarray, r0: np.ndarray):
    """Static equilibrium of bridge and vehicles with every wheel in contact (batched).

    With F_j = -k_j (a_j u - N_j xi - r_j) the equilibrium equations

        omega^2 xi + N^T F = 0,      K_v u - A^T F = g

    become the linear system

        [Omega^2 + N^T k N    -N^T k A       ] [xi]   [ -N^T k r     ]
        [ -A^T k N            K_v + A^T k A  ] [u ] = [ g + A^T k r  ].

    N0 (B, nc, m), r0 (B, nc). Returns xi (B, m), u (B, nv), F (B, nc).
    """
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
    rhs[:, m:] = veh.gravity + np.einsum("bjv,bj->bv", kA, r0)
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
