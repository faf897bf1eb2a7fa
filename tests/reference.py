"""Independent reference solutions for the tests, written straightforwardly and separately from
the package's kernels: closed forms, and scipy.integrate.solve_ivp on the modal equations of a
simply supported beam with its own mode shapes (not the package's)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

G = 9.81


def beam_modes(L, EI, m, n_modes):
    n = np.arange(1, n_modes + 1)
    k = n * np.pi / L
    return k, k**2 * np.sqrt(EI / m), np.sqrt(2.0 / (m * L))


def fryba_moving_force(x, t, L, EI, m, P, v, n_modes=200):
    """Deflection (positive up) at x of an undamped simply supported beam under a downward
    constant force P moving at v from x = 0 at t = 0, valid for 0 <= t <= L/v (Fryba)."""
    t = np.asarray(t, dtype=float)
    n = np.arange(1, n_modes + 1)
    w_n = (n * np.pi / L) ** 2 * np.sqrt(EI / m)
    W_n = n * np.pi * v / L
    terms = (np.sin(n * np.pi * x / L)[None, :] / (w_n**2 - W_n**2)[None, :]
             * (np.sin(np.outer(t, W_n)) - (W_n / w_n)[None, :] * np.sin(np.outer(t, w_n))))
    return -(2.0 * P / (m * L)) * terms.sum(axis=1)


def static_midspan(L, EI, P, a):
    """Static midspan deflection (positive down) under P at a, 0 <= a <= L."""
    a = np.minimum(a, L - a)
    return P * a * (3 * L**2 - 4 * a**2) / (48 * EI)


def sprung_mass_on_beam(L, EI, m, n_modes, M, k, c, v, t_eval, zeta=0.0, x_sensor=None, acceleration=False):
    """Sprung mass entering a simply supported beam at t = 0 in static equilibrium on a smooth
    road, solved with solve_ivp (DOP853, tight tolerances). Returns (w at x_sensor, y_v, F),
    and the acceleration at x_sensor after them when ``acceleration``."""
    kk, w, amp = beam_modes(L, EI, m, n_modes)
    x_sensor = L / 2 if x_sensor is None else x_sensor
    phi_s = amp * np.sin(kk * x_sensor)
    u_static = -M * G / k

    def shape(t):
        x = v * t
        if 0 <= x <= L:
            return amp * np.sin(kk * x), amp * kk * np.cos(kk * x)
        return np.zeros(n_modes), np.zeros(n_modes)

    def rhs(t, y):
        q, qd, u, ud = y[:n_modes], y[n_modes:2 * n_modes], y[-2], y[-1]
        N, dN = shape(t)
        F = -k * (u - N @ q) - c * (ud - N @ qd - v * dN @ q)
        F = max(F, 0.0)
        qdd = -2 * zeta * w * qd - w**2 * q - N * F
        udd = -G + F / M
        return np.concatenate([qd, qdd, [ud, udd]])

    y0 = np.zeros(2 * n_modes + 2)
    y0[-2] = u_static
    sol = solve_ivp(rhs, (0, t_eval[-1]), y0, t_eval=t_eval, method="DOP853", rtol=1e-11, atol=1e-14,
                    max_step=1e-3)
    q, u, ud = sol.y[:n_modes], sol.y[-2], sol.y[-1]
    F = np.array([max(-k * (u[i] - shape(t)[0] @ q[:, i]) - c * (ud[i] - shape(t)[0] @ sol.y[n_modes:2 * n_modes, i]
                                                               - v * shape(t)[1] @ q[:, i]), 0.0)
                  for i, t in enumerate(sol.t)])
    if acceleration:
        acc = np.array([phi_s @ rhs(t, sol.y[:, i])[n_modes:2 * n_modes] for i, t in enumerate(sol.t)])
        return phi_s @ q, u, F, acc
    return phi_s @ q, u, F


def moving_mass_on_beam(L, EI, m, n_modes, M, v, t_eval):
    """A mass rigidly in contact with the beam (moving mass), solved with solve_ivp:

        (I + M N^T N) q'' + 2 M v N^T N' q' + (Omega^2 + M v^2 N^T N'') q = -M g N^T
    """
    kk, w, amp = beam_modes(L, EI, m, n_modes)

    def rhs(t, y):
        q, qd = y[:n_modes], y[n_modes:]
        x = v * t
        if 0 <= x <= L:
            N = amp * np.sin(kk * x)
            dN = amp * kk * np.cos(kk * x)
            d2N = -amp * kk**2 * np.sin(kk * x)
        else:
            N = dN = d2N = np.zeros(n_modes)
        Mm = np.eye(n_modes) + M * np.outer(N, N)
        f = -M * G * N - 2 * M * v * N * (dN @ qd) - M * v**2 * N * (d2N @ q) - w**2 * q
        return np.concatenate([qd, np.linalg.solve(Mm, f)])

    sol = solve_ivp(rhs, (0, t_eval[-1]), np.zeros(2 * n_modes), t_eval=t_eval, method="DOP853",
                    rtol=1e-11, atol=1e-14, max_step=1e-3)
    return (amp * np.sin(kk * L / 2)) @ sol.y[:n_modes]


def moving_force_accelerating(x_s, t_eval, L, EI, m, P, x0, v0, a, n_modes=40, zeta=0.0):
    """Deflection at x_s of a simply supported beam under a downward force P whose position is
    x0 + v0 t + a t^2 / 2 (solve_ivp on the modal equations)."""
    kk, w, amp = beam_modes(L, EI, m, n_modes)

    def rhs(t, y):
        q, qd = y[:n_modes], y[n_modes:]
        x = x0 + v0 * t + 0.5 * a * t * t
        N = amp * np.sin(kk * x) if 0 <= x <= L else np.zeros(n_modes)
        return np.concatenate([qd, -2 * zeta * w * qd - w**2 * q - N * P])

    sol = solve_ivp(rhs, (0, t_eval[-1]), np.zeros(2 * n_modes), t_eval=t_eval, method="DOP853",
                    rtol=1e-10, atol=1e-14, max_step=5e-4)
    return (amp * np.sin(kk * x_s)) @ sol.y[:n_modes]
