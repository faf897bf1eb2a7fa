"""The ``exact`` integrator (the default): its one-step coefficients against closed forms and
an independent ODE solution, free vibration with no period error and no numerical damping at
any step, its convergence order on the coupled problem, and the quasi-static split of the
modes far above the sampling rate.

The whole-crossing comparison of every channel against an independent DOP853 solution of the
same equations is in tests/test_reference_solver.py."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from vbident import BeamBridge, Crossing, Sensor, Vehicle, integrate, simulate
from vbident.errors import InputError
from vbident.integrate import expm_batched, modal_foh_coefficients, vehicle_foh_matrices

YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)


def one_step(cb, i, x0, v0, p0, p1):
    a11, a12, a21, a22, b0, b1, d0, d1 = cb[:8, i]
    return a11 * x0 + a12 * v0 + b0 * p0 + b1 * p1, a21 * x0 + a22 * v0 + d0 * p0 + d1 * p1


def test_modal_step_equals_the_closed_form_of_an_undamped_oscillator():
    """x'' + w^2 x = p0 + (p1 - p0) t / h has, at t = h (Nigam & Jennings):
    x = x0 cos wh + v0 sin(wh) / w + p0 (1 - cos wh) / w^2 + (p1 - p0) (1 - sin(wh) / (wh)) / w^2."""
    h = 1e-3
    omega = np.array([1.0, 30.0, 2e3, 2e4, 1e5])                   # omega h from 1e-3 to 100
    cb = modal_foh_coefficients(omega, np.zeros(5), h)
    x0, v0, p0, p1 = 0.3, -2.0, 5.0, -7.0
    for i, w in enumerate(omega):
        c, s = np.cos(w * h), np.sin(w * h)
        x = x0 * c + v0 * s / w + p0 * (1 - c) / w**2 + (p1 - p0) * (1 - s / (w * h)) / w**2
        v = -x0 * w * s + v0 * c + p0 * s / w + (p1 - p0) * (1 - c) / (w**2 * h)
        xn, vn = one_step(cb, i, x0, v0, p0, p1)
        assert xn == pytest.approx(x, rel=1e-11, abs=1e-14 * abs(x0))
        assert vn == pytest.approx(v, rel=1e-11, abs=1e-14 * abs(v0))


@pytest.mark.parametrize("zeta", [0.02, 0.7, 1.0, 1.5, 20.0])
def test_modal_step_of_damped_modes_against_an_ode_solution(zeta):
    """Under-, critically and over-damped (Rayleigh damping makes high modes overdamped)."""
    h = 1e-3
    omega = np.array([20.0, 800.0, 3e3])
    cb = modal_foh_coefficients(omega, np.full(3, zeta), h)
    x0, v0, p0, p1 = 1e-3, 0.2, 40.0, -10.0
    for i, w in enumerate(omega):
        def rhs(t, y):
            return [y[1], p0 + (p1 - p0) * t / h - 2 * zeta * w * y[1] - w * w * y[0]]

        ref = solve_ivp(rhs, (0, h), [x0, v0], method="DOP853", rtol=1e-13, atol=1e-18).y[:, -1]
        xn, vn = one_step(cb, i, x0, v0, p0, p1)
        assert xn == pytest.approx(ref[0], rel=1e-9)
        assert vn == pytest.approx(ref[1], rel=1e-9)


def test_free_vibration_has_no_period_error_and_no_numerical_damping_at_any_step():
    """1000 steps of a mode's free vibration land on cos(omega t) however coarse the step
    (omega h up to 3, i.e. 2 steps a period), and a damped mode decays as exp(-zeta omega t)."""
    h = 1e-3
    omega = np.array([10.0, 300.0, 1500.0, 3000.0])
    for zeta in (0.0, 0.01):
        cb = modal_foh_coefficients(omega, np.full(4, zeta), h)
        x, v = np.ones(4), np.zeros(4)
        for _ in range(1000):
            x, v = cb[0] * x + cb[1] * v, cb[2] * x + cb[3] * v
        t = 1000 * h
        wd = omega * np.sqrt(1 - zeta**2)
        exact = np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta * omega / wd * np.sin(wd * t))
        np.testing.assert_allclose(x, exact, atol=1e-10)


def test_quasi_static_modes_have_no_forced_propagation():
    h = 1e-3
    omega = np.array([100.0, 1e4])
    cb = modal_foh_coefficients(omega, np.zeros(2), h, quasi_static_above=np.pi)
    assert cb[8, 0] == 0.0 and cb[8, 1] == pytest.approx(1e-8)               # e = 1 / omega^2
    assert np.all(cb[[4, 5, 6, 7], 1] == 0.0) and np.all(cb[[4, 5, 6, 7], 0] != 0.0)
    assert cb[9, 1] == pytest.approx(1e-8) and cb[10, 1] == pytest.approx(1e-8 / h)


def test_vehicle_step_against_an_ode_solution():
    """The truck's 7-DOF system under a linearly varying load over one step."""
    truck = Vehicle("two_axle_3d", {"c_tyre_front": 300.0}, speed=10.0).matrices()
    h = 1e-3
    Phi, G0, G1 = vehicle_foh_matrices(truck.M, truck.C, truck.K, h)
    nv = truck.M.shape[1]
    rng = np.random.default_rng(0)
    z0 = np.r_[rng.normal(size=nv) * 1e-3, rng.normal(size=nv) * 0.1]
    f0, f1 = rng.normal(size=nv) * 1e4, rng.normal(size=nv) * 1e4
    Minv = np.linalg.inv(truck.M[0])

    def rhs(t, z):
        f = f0 + (f1 - f0) * t / h
        return np.r_[z[nv:], Minv @ (f - truck.C[0] @ z[nv:] - truck.K[0] @ z[:nv])]

    ref = solve_ivp(rhs, (0, h), z0, method="DOP853", rtol=1e-13, atol=1e-18).y[:, -1]
    ours = Phi[0] @ z0 + G0[0] @ f0 + G1[0] @ f1
    assert np.abs(ours - ref).max() <= 1e-10 * np.abs(ref - z0).max()


@pytest.mark.parametrize("model,h", [("two_axle_3d", 1e-3), ("two_axle_3d", 0.05), ("tractor_semitrailer", 2e-3),
                                     ("sdof", 1e-4)])
def test_vehicle_step_matrices_equal_van_loans_augmented_exponential(model, h):
    """Phi, G0, G1 from the phi-function series equal the blocks of scipy's exponential of the
    whole augmented system exp h [[E, B, 0], [0, 0, I/h], [0, 0, 0]] (Van Loan), also for a step
    long enough to need doublings (0.05 s: ||hE|| ~ 30) and for a free body (the SDOF: K_v = 0)."""
    from vbident.vehicles import resolve_model

    spec, params = resolve_model(model, {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0} if model == "sdof"
                                 else {"c_tyre_front": 300.0} if model == "two_axle_3d" else {})
    full = {n: np.array([float(params.get(n, d))]) for n, d in spec.parameters.items()}
    v = spec.assemble(full)
    Phi, G0, G1 = vehicle_foh_matrices(v.M, v.C, v.K, h)
    nv = v.M.shape[1]
    Minv = np.linalg.inv(v.M[0])
    X = np.zeros((4 * nv, 4 * nv))
    X[:nv, nv:2 * nv] = np.eye(nv)
    X[nv:2 * nv, :nv] = -Minv @ v.K[0]
    X[nv:2 * nv, nv:2 * nv] = -Minv @ v.C[0]
    X[nv:2 * nv, 2 * nv:3 * nv] = Minv
    X[2 * nv:3 * nv, 3 * nv:] = np.eye(nv) / h
    E = expm(h * X)
    for ours, ref in ((Phi[0], E[:2 * nv, :2 * nv]), (G0[0], E[:2 * nv, 2 * nv:3 * nv] - E[:2 * nv, 3 * nv:]),
                      (G1[0], E[:2 * nv, 3 * nv:])):
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-11 * np.abs(ref).max())


def test_batched_exponential_matches_scipy():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(60, 12, 12)) * rng.uniform(1e-3, 30.0, 60)[:, None, None]
    E = expm_batched(X)
    for k in range(60):
        ref = expm(X[k])
        assert np.abs(E[k] - ref).max() <= 1e-12 * np.abs(ref).max()


def _sdof_crossing(modes, **kw):
    bridge = BeamBridge(**YY, modes=modes, bottom_fibre=0.8)
    car = Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 1e3}, speed=27.78)
    sensors = [Sensor("d", "displacement", 9.0), Sensor("a", "acceleration", 9.0), Sensor("e", "strain", 9.0)]
    return Crossing(bridge, [car], sensors, dt=2e-3, **kw)


def test_second_order_convergence_on_the_coupled_problem():
    """Undamped beam, 8 modes: the error against a 64x finer step falls by 4 per halving of
    the step (first-order hold: second order), in every channel; the first step is already
    within 0.5 % at this 2 ms step where Newmark is off by tens of percent in acceleration."""
    fine = _sdof_crossing(8, substeps=64).simulate().responses[0]
    errors = []
    for sub in (1, 2, 4):
        r = _sdof_crossing(8, substeps=sub).simulate().responses[0]
        errors.append(np.linalg.norm(r - fine, axis=1) / np.linalg.norm(fine, axis=1))
    errors = np.array(errors)                                                # (step, channel)
    order = np.log2(errors[:-1] / errors[1:])
    assert np.all((order > 1.8) & (order < 2.3)), order
    newmark = _sdof_crossing(8, integrator="newmark").simulate().responses[0]
    newmark_err = np.linalg.norm(newmark - fine, axis=1) / np.linalg.norm(fine, axis=1)
    assert np.all(errors[0] < 5e-3) and newmark_err[1] > 0.1, (errors[0], newmark_err)


def test_modes_far_above_the_sampling_rate_do_not_alias():
    """50 modes (top 12 kHz at a 2 ms step): with the quasi-static split the acceleration
    agrees with a 32x finer step; without it, the modes near a multiple of the sampling rate
    are driven by the images of the piecewise-linear force and the acceleration is far off."""
    fine = _sdof_crossing(50, substeps=32).simulate().responses[0]
    split = _sdof_crossing(50).simulate().responses[0]
    no_split = _sdof_crossing(50, quasi_static_above=np.inf).simulate().responses[0]
    err = np.linalg.norm(split - fine, axis=1) / np.linalg.norm(fine, axis=1)
    err_no = np.linalg.norm(no_split - fine, axis=1) / np.linalg.norm(fine, axis=1)
    assert np.all(err < 5e-3), err
    assert err_no[1] > 10 * err[1]


def test_the_compile_notice_fires_only_for_a_version_that_compiles(monkeypatch):
    """``version_cached`` (behind the CLI's compile notice) is True for the kernel version a
    simulation has used (in this process, and in numba's on-disk index: its code, its closure's
    constants and this CPU), False for a version of the same code with other constants that was
    never compiled; the simulator calls ``COMPILE_NOTICE`` only in the second case."""
    said, used = [], []
    announce = integrate.announce_compile
    monkeypatch.setattr(integrate, "announce_compile", lambda d, name: (used.append(d), announce(d, name)))
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=20.0)
    Crossing(BeamBridge(**YY, modes=40), [car], [Sensor("d", "displacement", 12.5)], dt=2e-3,
             duration=0.2).simulate()
    assert len(used) == 1
    used = used[0]                                          # the version the run called
    assert integrate.version_cached(used) is True
    probe = used._cache._index_key(None, used.targetctx.codegen())
    assert any(tuple(k[1:]) == probe[1:] for k in used._cache._cache_file._load_index())   # on disk too
    monkeypatch.setattr(integrate, "COMPILE_NOTICE", said.append)
    never = integrate._exact_kernel_with(5, 3)              # the same code, constants no run uses
    assert integrate.version_cached(never) is False
    announce(used, "exact")
    assert said == []
    announce(never, "exact")
    assert said == ["exact"]


@pytest.mark.parametrize("zeta", [0.02, 1.0, 10.0, 1e3, simulate.MAX_DAMPING_RATIO])
def test_modal_step_coefficients_equal_van_loans_exponential_up_to_the_largest_damping(zeta):
    """The exact step's eight coefficients against scipy's exponential of the augmented system
    [x, x', p0, dp] (a load linear over the step), from light damping to MAX_DAMPING_RATIO."""
    om, h = 30.0, 1e-3
    cb = integrate.modal_foh_coefficients(np.array([om]), np.array([zeta]), h, np.inf)
    E = expm(h * np.array([[0, 1, 0, 0], [-om**2, -2 * zeta * om, 1, 0], [0, 0, 0, 1 / h], [0, 0, 0, 0]]))
    ref = [E[0, 0], E[0, 1], E[1, 0], E[1, 1], E[0, 2] - E[0, 3], E[0, 3], E[1, 2] - E[1, 3], E[1, 3]]
    np.testing.assert_allclose(cb[:8, 0], ref, rtol=1e-10, atol=0)


def test_a_damping_ratio_beyond_the_largest_is_refused():
    bridge = BeamBridge(**YY, modes=3, damping_ratio=1e20)
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=20.0)
    with pytest.raises(InputError, match=r"damping ratio of mode 1 is 1e\+20; allowed: 0 to 1e\+06"):
        Crossing(bridge, [car], [Sensor("d", "displacement", 12.5)], dt=1e-3)


def test_a_subset_of_sensors_gives_the_full_runs_rows_and_bad_names_are_named():
    """``simulate(sensors=...)`` computes only the named sensors (an identification's measured
    channels), in the given order, with the rows of the full run: with the quasi-static split
    (a plate deck at a coarse step) and without, SDOF and truck; an unknown name is an error that
    lists the crossing's sensors."""
    bridge = BeamBridge(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0,
                        modes=30, damping_ratio=0.02, bottom_fibre=0.5)
    sensors = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 8.0), Sensor("e", "strain", 12.5)]
    for car, names, values in (
            (Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=25.0),
             [(0, "mass")], [[4000.0], [6000.0], [9000.0], [5000.0]]),
            (Vehicle("two_axle_3d", {}, speed=20.0, y=0.5), [(0, "body_mass")], [[20000.0], [30000.0]])):
        for dt in (1e-3, 1e-2):                       # 1e-2: high modes quasi-static (the split)
            cr = Crossing(bridge, [car], sensors, dt=dt, duration=1.5)
            full = cr.simulate(values, names=names, record_states=False)
            part = cr.simulate(values, names=names, record_states=False, sensors=["e", "a"])
            assert part.sensor_names == ("e", "a")
            for k, row in ((0, 2), (1, 1)):
                scale = np.abs(full.responses[:, row]).max()
                assert scale > 0
                np.testing.assert_allclose(part.responses[:, k], full.responses[:, row], rtol=0, atol=1e-12 * scale)
            np.testing.assert_array_equal(part.contact_forces, full.contact_forces)
    with pytest.raises(InputError, match=r"\['x'\].*d, a, e"):
        cr.simulate(sensors=["a", "x"])


def test_four_wheel_closed_form_solve_equals_elimination_and_refuses_what_it_must():
    """``_all_in_contact4`` (the trucks' contact solve, adj(H) f0 / det H) against numpy's LU
    solve and the kernels' elimination on diagonally dominant and strongly coupled H; False
    for a tensile force, a singular H and a NaN, as the elimination."""
    from vbident.integrate import _all_in_contact, _all_in_contact4

    rng = np.random.default_rng(3)
    F, G = np.empty(4), np.empty(4)
    work, rhs = np.empty((4, 4)), np.empty(4)
    for coupling in (0.05, 0.5, 0.9):
        for _ in range(50):
            Z = rng.normal(size=(4, 4))
            H = np.eye(4) + coupling * Z / np.abs(Z).sum(axis=1, keepdims=True)
            f0 = H @ rng.uniform(1e3, 1e5, 4)             # compressive forces by construction
            assert _all_in_contact4(H, f0, F) and _all_in_contact(H, f0, G, work, rhs)
            ref = np.linalg.solve(H, f0)
            np.testing.assert_allclose(F, ref, rtol=1e-12)
            np.testing.assert_allclose(F, G, rtol=1e-12)
    H = np.eye(4) + 0.2 * rng.normal(size=(4, 4))
    f0 = H @ np.array([1e4, -1e3, 2e4, 3e4])              # wheel 1 would pull
    assert not _all_in_contact4(H, f0, F)
    assert not _all_in_contact4(np.zeros((4, 4)), np.ones(4), F)
    H[2, 3] = np.nan
    assert not _all_in_contact4(H, np.ones(4), F)
