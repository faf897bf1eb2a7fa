"""The coupled solver against closed forms, limiting cases and independent computations on a
simply supported beam."""

import numpy as np
import pytest

from tests import reference as ref
from vbident import BeamBridge, Crossing, Sensor, Vehicle, iso8608_road

YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)
YY_CAR = {"mass": 5750.0, "stiffness": 1.595e6, "damping": 0.0}
V_YY = 100 / 3.6


def soft_force_vehicle(P, speed, x0=0.0, y=0.0, f_hz=0.01):
    """An SDOF vehicle whose spring is so soft (natural frequency f_hz) that its contact force
    stays P whatever the deck does: the moving-force limit."""
    M = P / 9.81
    return Vehicle("sdof", {"mass": M, "stiffness": M * (2 * np.pi * f_hz) ** 2, "damping": 0.0},
                   speed=speed, x0=x0, y=y)


def test_moving_force_matches_fryba_closed_form():
    L, E, I, m, P, v = 20.0, 2.1e11, 0.02, 2000.0, 1e5, 30.0
    bridge = BeamBridge(L, E, I, m, modes=25)
    cr = Crossing(bridge, [soft_force_vehicle(P, v)], [Sensor("mid", "displacement", L / 2)], dt=5e-4)
    res = cr.simulate()
    t = res.time[res.time <= L / v]
    w = res.response("mid")[: t.size]
    exact = ref.fryba_moving_force(L / 2, t, L, E * I, m, P, v, n_modes=200)
    # the closed form itself against the published peak
    assert -exact.min() == pytest.approx(4.530706e-3, rel=2e-5)
    # peak within 0.5 % (required), and the whole history within 0.3 % of the peak (achieved)
    assert -w.min() == pytest.approx(-exact.min(), rel=5e-3)
    assert np.max(np.abs(w - exact)) < 3e-3 * -exact.min()


def test_yang_yau_sprung_mass_benchmark():
    bridge = BeamBridge(**YY, modes=10)
    car = Vehicle("sdof", YY_CAR, speed=V_YY)
    cr = Crossing(bridge, [car], [Sensor("mid", "displacement", 12.5)], dt=1e-3)
    res = cr.simulate()
    peak = -res.response("mid").min()
    # two independent published solutions: 2.4069e-3 (FE, Newmark) and 2.4076e-3 (modal RK)
    assert peak == pytest.approx(2.4073e-3, rel=3e-4)
    acc = np.abs(res.vehicle_accelerations[0, 0]).max()
    assert acc == pytest.approx(0.148, abs=1e-3)
    f = res.contact_forces[0, 0]
    assert f.min() == pytest.approx(55.59e3, rel=1e-3) and f.max() == pytest.approx(57.26e3, rel=1e-3)
    # and our own independent solve_ivp computation, sample by sample (Newmark at 1 ms cannot
    # follow modes 7-10, 1.3-3 kHz x 2 pi rad/s, exactly: 1e-3 of the peak; RK4 does)
    w_ref, u_ref, _ = ref.sprung_mass_on_beam(25.0, 2.87e9 * 2.9, 2303.0, 10, 5750.0, 1.595e6, 0.0,
                                              V_YY, res.time)
    assert np.max(np.abs(res.response("mid") - w_ref)) < 1e-3 * peak
    rk = Crossing(bridge, [car], [Sensor("mid", "displacement", 12.5)], dt=1e-3, integrator="rk4").simulate()
    assert np.max(np.abs(rk.response("mid") - w_ref)) < 3e-5 * peak


def test_vehicle_damping_and_bridge_damping_against_solve_ivp():
    """Vehicle damping enters through the convective term dN/dx V (Eq. 18): checked against the
    independent model with 3 % bridge damping and a damped vehicle."""
    bridge = BeamBridge(**YY, modes=6, damping_ratio=0.03)
    car = Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 2e4}, speed=V_YY)
    res = Crossing(bridge, [car], [Sensor("q", "displacement", 8.0)], dt=5e-4).simulate()
    w_ref, u_ref, F_ref = ref.sprung_mass_on_beam(25.0, 2.87e9 * 2.9, 2303.0, 6, 5750.0, 1.595e6, 2e4,
                                                  V_YY, res.time, zeta=0.03, x_sensor=8.0)
    peak = np.abs(w_ref).max()
    assert np.max(np.abs(res.response("q") - w_ref)) < 3e-4 * peak
    assert np.max(np.abs(res.contact_forces[0, 0] - F_ref)) < 1e-3 * F_ref.max()


@pytest.mark.parametrize("quantity", ["displacement", "strain"])
def test_crawl_speed_gives_static_influence_line(quantity):
    L, E, I, m, c = 25.0, 2.87e9, 2.9, 2303.0, 0.5
    bridge = BeamBridge(L, E, I, m, modes=60, damping_ratio=0.02, bottom_fibre=c)
    car = Vehicle("sdof", YY_CAR, speed=0.5)
    res = Crossing(bridge, [car], [Sensor("mid", quantity, L / 2)], dt=0.01).simulate(record_states=False)
    P = 5750.0 * 9.81
    a = res.time * 0.5
    sel = a <= L
    if quantity == "displacement":
        static = -ref.static_midspan(L, E * I, P, a[sel])
        assert -static.min() == pytest.approx(P * L**3 / (48 * E * I), rel=1e-12)    # P L^3/48EI
    else:  # bottom-fibre strain, tension positive: c M / EI with M = P min(a, L-a) / 2
        static = c * P * np.minimum(a[sel], L - a[sel]) / 2 / (E * I)
    got = res.response("mid")[sel]
    scale = np.abs(static).max()
    assert np.max(np.abs(got - static)) < 1e-2 * scale
    assert np.sign(got[np.argmax(np.abs(got))]) == np.sign(static[np.argmax(np.abs(static))])


def test_stiff_spring_tends_to_moving_mass():
    L, E, I, m = 25.0, 2.87e9, 2.9, 2303.0
    bridge = BeamBridge(L, E, I, m, modes=8)
    t = np.arange(0, L / V_YY, 5e-4)
    w_mm = ref.moving_mass_on_beam(L, E * I, m, 8, 5750.0, V_YY, t)
    errs = []
    for k in (1e8, 1e10):
        car = Vehicle("sdof", {"mass": 5750.0, "stiffness": k, "damping": 0.0}, speed=V_YY)
        res = Crossing(bridge, [car], [Sensor("mid", "displacement", L / 2)], dt=5e-4,
                       duration=t[-1]).simulate()
        errs.append(np.max(np.abs(res.response("mid")[: t.size] - w_mm)) / np.abs(w_mm).max())
    assert errs[1] < 2e-3                     # k -> infinity: the moving-mass solution
    assert errs[1] < errs[0]                  # and the approach is monotone in k


def _midspan_history(integrator, dt, modes=3, substeps=None):
    bridge = BeamBridge(**YY, modes=modes)
    car = Vehicle("sdof", YY_CAR, speed=V_YY)
    cr = Crossing(bridge, [car], [Sensor("mid", "displacement", 12.5)], dt=dt, duration=0.896,
                  integrator=integrator, substeps=substeps)
    res = cr.simulate()
    return res.time, res.response("mid")


@pytest.mark.parametrize("integrator, order, dts", [
    ("exact", 2.0, (2e-3, 1e-3, 5e-4, 2.5e-4)),
    ("newmark", 2.0, (1e-3, 5e-4, 2.5e-4, 1.25e-4)),
    ("rk4", 4.0, (2e-3, 1e-3, 5e-4)),
])
def test_convergence_order_in_time_step(integrator, order, dts):
    """Observed order of the midspan displacement error as dt halves, in the asymptotic range
    (3 modes, omega_max dt <= 1)."""
    t_ref = np.arange(0, 0.896 + 1e-12, dts[0])
    w_ref, _, _ = ref.sprung_mass_on_beam(25.0, 2.87e9 * 2.9, 2303.0, 3, 5750.0, 1.595e6, 0.0, V_YY, t_ref)
    errors = []
    for dt in dts:
        t, w = _midspan_history(integrator, dt, substeps=1)
        stride = int(round(dts[0] / dt))
        errors.append(np.max(np.abs(w[::stride] - w_ref)))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - order) < 0.3), (errors, rates)


def test_stiff_mode_set_is_stable_at_1ms():
    """25 beam modes, the highest near 3 kHz: explicit RK4 at dt = 1 ms blows up, the default
    (exact) integrator at 1 ms and RK4 with its automatic step agree."""
    bridge = BeamBridge(**YY, modes=25)
    assert bridge.frequencies_hz[-1] > 1000.0
    car = Vehicle("sdof", YY_CAR, speed=V_YY)
    sensors = [Sensor("mid", "displacement", 12.5), Sensor("acc", "acceleration", 9.0)]
    nm = Crossing(bridge, [car], sensors, dt=1e-3).simulate()
    rk = Crossing(bridge, [car], sensors, dt=1e-3, integrator="rk4").simulate()
    assert rk.substeps > 1
    peak = np.abs(rk.response("mid")).max()
    assert np.max(np.abs(nm.response("mid") - rk.response("mid"))) < 5e-3 * peak
    with np.errstate(all="ignore"):
        bad = Crossing(bridge, [car], sensors, dt=1e-3, integrator="rk4", substeps=1).simulate()
    assert not np.all(np.abs(bad.response("mid")) < 10 * peak)


@pytest.mark.parametrize("integrator", ["exact", "newmark", "rk4"])
def test_light_vehicle_on_rough_road_lifts_off_and_lands(integrator):
    bridge = BeamBridge(**YY, modes=10, damping_ratio=0.02)
    road = iso8608_road(1024e-6, seed=4)                                    # class D
    light = Vehicle("sdof", {"mass": 300.0, "stiffness": 1.2e6, "damping": 300.0}, speed=30.0, x0=-5.0)
    res = Crossing(bridge, [light], [Sensor("mid", "displacement", 12.5)], road, dt=5e-4,
                   integrator=integrator).simulate()
    F = res.contact_forces[0, 0]
    assert F.min() >= 0.0                                                   # never tensile
    airborne = F == 0.0
    assert airborne.sum() > 10                                              # it leaves the road
    assert np.any(airborne[:-1] & (F[1:] > 0))                              # and lands again
    # static spring force at the start, plus the damper's share of the road's rate dr/dx V
    assert F[0] == pytest.approx(300.0 * 9.81 + 300.0 * road.slope(-5.0) * 30.0, rel=1e-6)
    # while airborne nothing holds the mass up: free fall
    a = res.vehicle_accelerations[0, 0]
    assert np.allclose(a[airborne], -9.81, atol=1e-6 if integrator == "rk4" else 1e-9)


def test_approach_road_and_several_vehicles_superpose_as_moving_forces():
    """Two moving forces, one starting on the approach (x0 < 0), in different lanes: a beam is a
    line, so lanes do not matter, and with forces the responses superpose."""
    L = 25.0
    bridge = BeamBridge(**YY, modes=10, damping_ratio=0.01)
    s = [Sensor("q", "displacement", 6.0)]
    a = soft_force_vehicle(4e4, 20.0, x0=0.0, y=1.0)
    b = soft_force_vehicle(6e4, 15.0, x0=-8.0, y=3.0)
    both = Crossing(bridge, [a, b], s, dt=1e-3, duration=1.8).simulate()
    one = Crossing(bridge, [a], s, dt=1e-3, duration=1.8).simulate()
    two = Crossing(bridge, [b], s, dt=1e-3, duration=1.8).simulate()
    w = both.response("q")
    assert np.max(np.abs(w - one.response("q") - two.response("q"))) < 1e-5 * np.abs(w).max()
    # b rides rigid ground until it reaches x = 0 at t = 8/15 s: no load from it before
    before = two.time < 8.0 / 15.0 - 1e-9
    assert np.all(two.response("q")[before] == 0.0)
    assert both.contact_forces.shape == (1, 2, both.time.size)
    # default duration: until the last wheel has left the bridge
    assert Crossing(bridge, [a, b], s, dt=1e-3).duration == pytest.approx((L + 8.0) / 15.0, abs=1e-3)


def test_batch_equals_single_runs_and_varies_kinematics():
    bridge = BeamBridge(**YY, modes=10, bottom_fibre=0.5)
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=10.0)
    s = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 6.0), Sensor("e", "strain", 12.5)]
    cr = Crossing(bridge, [car], s, dt=1e-3, duration=1.0)
    names = [(0, "mass"), (0, "stiffness"), (0, "damping"), (0, "speed")]
    vals = np.array([[5000.0, 1e6, 500.0, 10.0], [6000.0, 2e6, 100.0, 10.0], [4000.0, 5e5, 900.0, 12.0]])
    batch = cr.simulate(vals, names=names)
    assert batch.responses.shape == (3, 3, 1001)
    for i, row in enumerate(vals):
        single = Crossing(bridge, [Vehicle("sdof", dict(mass=row[0], stiffness=row[1], damping=row[2]),
                                           speed=row[3])], s, dt=1e-3, duration=1.0).simulate()
        # (the batch of two geometries runs per member, a single run in lanes with the quasi-static
        # split: the same result up to round-off, relative to each channel's size)
        scale = np.abs(single.responses[0]).max(axis=1, keepdims=True)
        diff = np.abs(batch.responses[i] - single.responses[0])
        assert np.all(diff <= 1e-12 * (np.abs(single.responses[0]) + scale)), (diff / scale).max()
    nominal = cr.simulate().responses[0]
    assert np.all(np.abs(batch.responses[0] - nominal) <= 1e-12 * (np.abs(nominal) + np.abs(nominal).max(axis=1, keepdims=True)))
    with pytest.raises(ValueError, match="must be > 0"):
        cr.simulate(np.array([[-1.0]]), names=[(0, "mass")])
    with pytest.raises(ValueError, match="unknown parameter"):
        cr.simulate(np.array([[1.0]]), names=[(0, "mas")])
