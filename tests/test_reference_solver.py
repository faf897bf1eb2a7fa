"""vbident's default simulator against an independent reference solver, channel by channel.

The yardstick is tests/reference_vbi.py: the coupled modal equations of docs/model.md solved
with scipy's DOP853 at rtol 1e-10, restarted at every wheel entry/exit and every lift-off and
landing, with its own beam, vehicle matrices and static equilibrium (it imports nothing from
vbident). The reference is validated first, below: against the closed forms of
tests/reference.py (Fryba's moving force, the static influence line at crawl speed), the half
car check of docs/vehicles.md, its own vehicle physics and its own convergence.

Accuracy measure. For a channel (sensor record, wheel force or vehicle DOF) sampled at the
output times t_k = k dt of the simulation,

    normalised RMS error  e = ||sim - ref||_2 / ||ref||_2  (sums over all samples of the record)

vbident with **default settings** -- ``Crossing(bridge, vehicles, sensors, road, dt=0.001)``,
no integrator or substeps given -- must have ``e <= 0.5 %`` on every displacement, strain and
acceleration channel, every contact force and every vehicle DOF displacement, of every case
in tests/vbi_cases.py (the issue's three cases, SDOF undamped and damped, quarter car, half
car, the paper's 3D truck on a plate; 5 to 50 modes; smooth and ISO class B/C roads; a start on
the approach; lift-off; a two-vehicle convoy). The reference's own error is below 1e-4 on these
records (tests below), 50 times smaller than the tolerance.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from tests import reference as closed
from tests import reference_vbi as rv
from tests import vbi_cases as vc

TOLERANCE = 0.005
"""0.5 % normalised RMS error, every channel."""

# ============================================================================ cached solutions
@functools.lru_cache(maxsize=None)
def reference(name: str) -> rv.RefResult:
    return vc.CASES[name].reference()


@functools.lru_cache(maxsize=None)
def simulated(name: str):
    """vbident with default settings (no integrator, no substeps)."""
    return vc.CASES[name].crossing().simulate()


@pytest.fixture(scope="module")
def solutions():
    """(reference, vbident) of a case by name; computed once per session."""
    return lambda name: (reference(name), simulated(name))


def _channels():
    for case in vc.ALL_CASES:
        for s in case.sensors:
            yield pytest.param(case.name, s[0], id=f"{case.name}-{s[0]}")


# ============================================================================ the reference itself
def test_reference_moving_force_is_fryba():
    """Undamped beam under a constant force P moving at v (Fryba), 10 modes: displacement and,
    differentiated twice in time by hand, acceleration

        w''(x, t) = -(2P/mL) sum sin(n pi x/L) / (w_n^2 - W_n^2) [w_n W_n sin(w_n t) - W_n^2 sin(W_n t)]."""
    b = vc.BEAM_20
    L, EI, m = b["length"], b["youngs_modulus"] * b["second_moment"], b["mass_per_length"]
    P, v, modes = 1e5, 30.0, 10
    t = np.arange(int(L / v / 1e-3) + 1) * 1e-3                 # while the force is on the span
    st = [rv.Station(f"{k}{x}", k, x) for x in (10.0, 7.0) for k in ("displacement", "acceleration")]
    res = rv.solve(rv.AnalyticBeam(**b, modes=modes), [], t, None, st, forces=[rv.MovingForce(P, v)])
    n = np.arange(1, modes + 1)
    wn, Wn = (n * np.pi / L) ** 2 * np.sqrt(EI / m), n * np.pi * v / L
    for x in (10.0, 7.0):
        w = closed.fryba_moving_force(x, t, L, EI, m, P, v, n_modes=modes)
        a = -(2 * P / (m * L)) * (np.sin(n * np.pi * x / L) / (wn**2 - Wn**2)
                                  * (wn * Wn * np.sin(np.outer(t, wn)) - Wn**2 * np.sin(np.outer(t, Wn)))).sum(1)
        assert rv.nrms(res.response(f"displacement{x}"), w) < 1e-9
        assert rv.nrms(res.response(f"acceleration{x}"), a) < 1e-5       # measured 1e-7 .. 7e-7
    assert w.min() < -1e-3                                                # a real deflection


def test_reference_crawl_speed_is_the_static_influence_line():
    """An SDOF vehicle (2 t) at 2 m/s over a 20 m beam (f1 = 5.7 Hz, 7 modes, 5 % damping):
    with the load between L/4 and 3L/4 (the entry transient has decayed by e^-4.5 there) the
    midspan deflection is the static influence line P a (3 L^2 - 4 a^2) / (48 EI), P = M g.
    Error budget: 7-mode truncation 3e-4, quasi-static lag 2 zeta (Omega/omega) ~ 9e-4 in
    position (less in value), leftover transient 1e-4: tolerance 2e-3 of the peak. The midspan
    strain is the modal static strain sum (same modes), positive (tension) under a load."""
    b = vc.BEAM_20
    L, EI, m, c = b["length"], b["youngs_modulus"] * b["second_moment"], b["mass_per_length"], b["bottom_fibre"]
    M, K, V, modes = 2000.0, 1e7, 2.0, 7
    beam = rv.AnalyticBeam(**b, modes=modes, damping_ratio=0.05)
    car = rv.sdof(mass=M, stiffness=K, damping=0.2 * np.sqrt(K * M), speed=V)
    t = np.arange(int(L / V / 0.01) + 1) * 0.01
    res = rv.solve(beam, [car], t, None, [rv.Station("d", "displacement", L / 2), rv.Station("e", "strain", L / 2)],
                   max_step=5e-3)
    a = V * t
    window = (a >= L / 4) & (a <= 3 * L / 4)
    static = -closed.static_midspan(L, EI, M * rv.G, a)
    err = np.abs(res.response("d") - static)[window].max() / np.abs(static).max()
    assert err < 2e-3, err
    k = np.arange(1, modes + 1) * np.pi / L
    amp, w2 = np.sqrt(2 / (m * L)), (k**2 * np.sqrt(EI / m)) ** 2
    strain = (amp * np.sin(np.outer(a, k)) * c * amp * k**2 * np.sin(k * L / 2) * M * rv.G / w2).sum(1)
    err_e = np.abs(res.response("e") - strain)[window].max() / strain.max()
    assert err_e < 2e-3, err_e
    assert res.response("e")[window].min() > 0


def test_reference_agrees_with_the_other_sprung_mass_solver():
    """tests/reference.py's straightforward solve_ivp of a sprung mass on the Yang & Yau beam
    (clamped force, no pieces) and the piecewise reference agree to 1e-8."""
    case = vc.CASES["yang_yau"]
    ref = reference("yang_yau")
    b = vc.YANG_YAU
    veh = case.vehicles[0]
    w, u, F = closed.sprung_mass_on_beam(b["length"], b["youngs_modulus"] * b["second_moment"], b["mass_per_length"],
                                         case.bridge[2], veh.params["mass"], veh.params["stiffness"],
                                         veh.params["damping"], veh.speed, ref.time)
    assert rv.nrms(ref.response("mid_d"), w) < 1e-8
    assert rv.nrms(ref.vehicle_displacements[0], u) < 1e-8
    assert rv.nrms(ref.contact_forces[0], F) < 1e-8


def test_reference_half_car_check_of_the_docs():
    """docs/vehicles.md: the half car from 10 m before a 25 m beam (E 3.5e10, I 1.3901,
    18,358 kg/m, 3 % damping) at 20 m/s: midspan peak -7.96e-4 m (3 figures)."""
    beam = rv.AnalyticBeam(25.0, 3.5e10, 1.3901, 18358.0, 5, 0.03)
    t = np.arange(int(39.0 / 20.0 / 1e-3) + 1) * 1e-3
    res = rv.solve(beam, [rv.half_car(**vc.HALF_CAR, speed=20.0, x0=-10.0)], t, None,
                   [rv.Station("m", "displacement", 12.5)])
    assert res.response("m").min() == pytest.approx(-7.96e-4, abs=0.5e-6)


@pytest.mark.parametrize("name", ["yang_yau", "liftoff"])
def test_reference_is_converged(name):
    """rtol 1e-8 (acc_tol 1e-7) and the default rtol 1e-10 (acc_tol 1e-9) agree within 1e-3 on
    every channel: at the looser setting the error is already 50 times below the test
    tolerance, and tightening by 100 reduces DOP853's error by far more (8th order); the
    lift-off case also checks that event location is converged (same events within 1e-6 s)."""
    tight = reference(name)
    loose = vc.CASES[name].reference(rtol=1e-8, acc_tol=1e-7)
    for i, n in enumerate(tight.names):
        assert rv.nrms(loose.responses[i], tight.responses[i]) < 1e-3, n
    for j in range(tight.contact_forces.shape[0]):
        assert rv.nrms(loose.contact_forces[j], tight.contact_forces[j]) < 1e-4
    assert [(j, k) for _, j, k in loose.events] == [(j, k) for _, j, k in tight.events]
    np.testing.assert_allclose([e[0] for e in loose.events], [e[0] for e in tight.events], atol=1e-6)


def test_reference_vehicle_physics():
    """The reference's own vehicle matrices: quarter-car frequencies are the roots of the 2-DOF
    characteristic equation; the half car has the frequencies of docs/vehicles.md; the paper's
    truck has the static axle loads of docs/vehicles.md (80.19 / 191.64 kN); its pitch and
    roll follow the documented signs: ground raised under the front wheels pitches the body
    nose-up (theta < 0), raised under the left wheels rolls it left side up (phi > 0)."""
    def freqs(v):
        Kt = v.K + v.A.T @ np.diag(v.k) @ v.A
        return np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(v.M, Kt)).real)) / (2 * np.pi)

    def static(v, r=None):
        r = np.zeros(v.n_wheels) if r is None else r
        Kt = v.K + v.A.T @ np.diag(v.k) @ v.A
        u = np.linalg.solve(Kt, v.gravity + v.A.T @ (v.k * r))
        return u, -v.k * (v.A @ u - r)

    ms, mu, ks, kt = 400.0, 50.0, 2e4, 2e5
    q = rv.quarter_car(sprung_mass=ms, unsprung_mass=mu, k_susp=ks, k_tyre=kt, speed=10.0)
    w2 = np.sort(np.roots([ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt]))
    np.testing.assert_allclose(freqs(q), np.sqrt(w2) / (2 * np.pi), rtol=1e-10)
    np.testing.assert_allclose(freqs(rv.half_car(**vc.HALF_CAR, speed=10.0)), [1.551, 2.136, 7.302, 7.499], atol=1.5e-3)
    truck = rv.two_axle_3d(**vc.PAPER_TRUCK, speed=10.0)
    u, F = static(truck)
    W = (vc.PAPER_TRUCK["body_mass"] + 4 * vc.PAPER_TRUCK["wheel_mass"]) * rv.G
    assert F.sum() == pytest.approx(W, rel=1e-12)
    assert F[:2].sum() == pytest.approx(80.19e3, abs=10.0) and F[2:].sum() == pytest.approx(191.64e3, abs=10.0)
    u_front, _ = static(truck, np.array([0.01, 0.01, 0.0, 0.0]))
    u_left, _ = static(truck, np.array([0.01, 0.0, 0.01, 0.0]))
    assert u_front[1] - u[1] < -1e-4 and abs(u_front[2] - u[2]) < 1e-12
    assert u_left[2] - u[2] > 1e-4 and abs(u_left[1] - u[1]) < 1e-12
    assert truck.dx.tolist() == [0.0, 0.0, -6.25, -6.25]                  # front axle is the reference


def test_plate_modes_are_mass_normalised_navier_modes():
    """The analytic plate (input of both codes): int rho h Phi_i Phi_j = delta_ij over the deck;
    the Rayleigh quotient int D (w_xx^2 + w_yy^2 + 2 nu w_xx w_yy + 2 (1 - nu) w_xy^2) of each mode,
    with second derivatives by finite differences of ``shapes_at``, is omega^2; ``slopes_at``
    is d/dx and ``strains_at`` (h/2) d2/dx2 of the shapes (tension positive under sagging); the
    frequencies ascend. Gauss-Legendre quadrature, 48 x 48 points (all inside the deck)."""
    p = vc.PLATE
    plate = rv.NavierPlate(**p, modes=12)
    g, gw = np.polynomial.legendre.leggauss(48)
    x, wx = p["length"] / 2 * (g + 1), p["length"] / 2 * gw
    y, wy = p["width"] / 2 * (g + 1), p["width"] / 2 * gw
    X, Y = np.meshgrid(x, y, indexing="ij")
    W = np.outer(wx, wy).ravel()
    rho_h = p["density"] * p["thickness"]
    S = plate.shapes_at(X.ravel(), Y.ravel())
    np.testing.assert_allclose((S * (rho_h * W)[:, None]).T @ S, np.eye(12), atol=1e-10)
    h = 1e-3
    f = lambda dx, dy: plate.shapes_at(X.ravel() + dx, Y.ravel() + dy)
    wxx = (f(h, 0) - 2 * S + f(-h, 0)) / h**2
    wyy = (f(0, h) - 2 * S + f(0, -h)) / h**2
    wxy = (f(h, h) - f(h, -h) - f(-h, h) + f(-h, -h)) / (4 * h * h)
    nu = p["poisson_ratio"]
    D = p["youngs_modulus"] * p["thickness"] ** 3 / (12 * (1 - nu**2))
    energy = D * (wxx**2 + wyy**2 + 2 * nu * wxx * wyy + 2 * (1 - nu) * wxy**2)
    np.testing.assert_allclose(W @ energy, plate.omega**2, rtol=1e-5)
    assert np.all(np.diff(plate.frequencies_hz) >= 0)
    pts = (np.array([1.3, 6.0, 10.1]), np.array([2.0, 4.4, 7.0]))
    sh = lambda dx: plate.shapes_at(pts[0] + dx, pts[1])
    np.testing.assert_allclose(plate.slopes_at(*pts), (sh(h) - sh(-h)) / (2 * h), rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(plate.strains_at(*pts), p["thickness"] / 2 * (sh(h) - 2 * sh(0) + sh(-h)) / h**2,
                               rtol=1e-4, atol=1e-9)


def test_reference_beam_strain_and_slope_are_derivatives_of_the_shape():
    beam = rv.AnalyticBeam(**vc.YANG_YAU, modes=8)
    x, h = np.array([1.0, 7.3, 12.5, 20.0]), 1e-4
    sh = lambda d: beam.shapes_at(x + d)
    np.testing.assert_allclose(beam.slopes_at(x), (sh(h) - sh(-h)) / (2 * h), rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(beam.strains_at(x), 0.5 * (sh(h) - 2 * sh(0) + sh(-h)) / h**2, rtol=1e-4, atol=1e-9)


def test_reference_liftoff_happens_on_the_bridge():
    """The lift-off case really leaves the road on the deck (not only on the approach), and the
    reference's forces are zero exactly while it is airborne."""
    ref = reference("liftoff")
    case = vc.CASES["liftoff"]
    v = case.vehicles[0]
    x_lift = [v.x0 + v.speed * t for t, _, kind in ref.events if kind == "lift-off"]
    assert any(0.0 < x < case.reference_bridge().x_end for x in x_lift), x_lift
    assert ref.airborne.any() and np.all(ref.contact_forces[ref.airborne] == 0.0)
    assert np.all(ref.contact_forces[~ref.airborne] >= 0.0)


# ============================================================================ vbident against it
@pytest.mark.parametrize("name,channel", list(_channels()))
def test_sensor_channel_within_half_a_percent(solutions, name, channel):
    ref, sim = solutions(name)
    e = rv.nrms(sim.response(channel), ref.response(channel))
    assert e <= TOLERANCE, f"{name} {channel}: normalised RMS error {100 * e:.3f} % > {100 * TOLERANCE} %"


@pytest.mark.parametrize("name", list(vc.CASES))
def test_contact_forces_within_half_a_percent(solutions, name):
    ref, sim = solutions(name)
    errors = {lab: rv.nrms(sim.contact_forces[0, j], ref.contact_forces[j]) for j, lab in enumerate(sim.contact_labels)}
    bad = {k: f"{100 * e:.3f} %" for k, e in errors.items() if e > TOLERANCE}
    assert not bad, f"{name}: contact force errors {bad}"


@pytest.mark.parametrize("name", list(vc.CASES))
def test_vehicle_dofs_within_half_a_percent(solutions, name):
    """Same DOFs in the same order with the same signs (pitch nose-down, roll left side up)."""
    ref, sim = solutions(name)
    errors = {lab: rv.nrms(sim.vehicle_displacements[0, j], ref.vehicle_displacements[j])
              for j, lab in enumerate(sim.dof_labels)}
    bad = {k: f"{100 * e:.3f} %" for k, e in errors.items() if e > TOLERANCE}
    assert not bad, f"{name}: vehicle DOF errors {bad}"


def test_liftoff_is_seen_by_vbident_too(solutions):
    """vbident's wheel leaves the road where the reference's does: zero force at every sample
    inside a reference flight (its neighbours airborne too), and no zero force more than one
    sample away from one."""
    ref, sim = solutions("liftoff")
    air = ref.airborne[0]
    inner = air & np.roll(air, 1) & np.roll(air, -1)
    assert inner.sum() >= 5
    F = sim.contact_forces[0, 0]
    assert np.all(F[inner] == 0.0)
    near = air | np.roll(air, 1) | np.roll(air, -1)
    assert not np.any((F == 0.0) & ~near), np.flatnonzero((F == 0.0) & ~near)


# ---------------------------------------------------------------------------- the issue's cases
@pytest.mark.parametrize("name,channel", [
    ("yang_yau", "mid_a"),                   # issue: Newmark 19 %
    ("paper_slab_beam", "x5_a"),             # issue: Newmark 46 %
    ("paper_slab_beam", "x5_d"),             # issue: Newmark 0.07 %
    ("paper_slab_beam", "x5_e"),             # issue: Newmark 0.28 %
    ("half_car_30m", "mid_a"),               # issue: Newmark 8.2 %
])
def test_issue_case(solutions, name, channel):
    ref, sim = solutions(name)
    e = rv.nrms(sim.response(channel), ref.response(channel))
    assert e <= TOLERANCE, f"{name} {channel}: normalised RMS error {100 * e:.3f} %"

