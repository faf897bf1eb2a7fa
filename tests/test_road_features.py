"""Deterministic road features (ramp, step, bump) and their combination with a base road."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vbident import DataFileError
from vbident.bridge.beam import BeamBridge
from vbident.road import (FeatureRoad, ProfileRoad, RoadFeature, SmoothRoad, iso8608_road,
                          roughness_of_class, with_features)
from vbident.sensors import Sensor
from vbident.simulate import ROAD_PHASE_PER_STEP, Crossing
from vbident.vehicles import GRAVITY, Vehicle

X0, H, L = 2.0, 0.03, 0.8


def central_difference(fn, x, d=1e-6):
    return (fn(x + d) - fn(x - d)) / (2 * d)


# ---------------------------------------------------------------- 1. each feature's shape
@pytest.mark.parametrize("kind, expected", [
    # x:     before, start, quarter, middle, three quarters, end, beyond
    ("bump", [0.0, 0.0, H / 2, H, H / 2, 0.0, 0.0]),
    ("step", [0.0, 0.0, H * (1 - np.cos(np.pi / 4)) / 2, H / 2, H * (1 + np.cos(np.pi / 4)) / 2, H, H]),
    ("ramp", [0.0, 0.0, H / 4, H / 2, 3 * H / 4, H, H]),
])
def test_elevation_at_known_points(kind, expected):
    f = RoadFeature(kind, X0, H, L)
    x = np.array([X0 - 1.0, X0, X0 + L / 4, X0 + L / 2, X0 + 3 * L / 4, X0 + L, X0 + L + 5.0])
    np.testing.assert_allclose(f.elevation(x), expected, rtol=0, atol=1e-15)
    # negative heights mirror the shape (a pothole, a drop)
    np.testing.assert_allclose(RoadFeature(kind, X0, -H, L).elevation(x), -np.array(expected),
                               rtol=0, atol=1e-15)
    assert f.elevation(x).shape == x.shape
    assert f.elevation(np.full((2, 3), X0 + L / 2)).shape == (2, 3)


@pytest.mark.parametrize("kind", ["bump", "step", "ramp"])
def test_slope_is_the_derivative_of_elevation(kind):
    f = RoadFeature(kind, X0, H, L)
    # away from the ends (the ramp has kinks there), on both sides of the feature as well
    x = np.concatenate([np.linspace(X0 - 1, X0 - 0.01, 7), np.linspace(X0 + 0.01, X0 + L - 0.01, 41),
                        np.linspace(X0 + L + 0.01, X0 + L + 1, 7)])
    fd = central_difference(f.elevation, x)
    peak = np.abs(f.slope(x)).max()
    assert peak == pytest.approx({"bump": np.pi * H / L, "step": np.pi * H / (2 * L), "ramp": H / L}[kind],
                                 rel=1e-3)
    np.testing.assert_allclose(f.slope(x), fd, rtol=0, atol=1e-8 * peak)     # measured 1.7e-10


@pytest.mark.parametrize("kind", ["bump", "step", "ramp"])
def test_continuity_at_the_ends(kind):
    f = RoadFeature(kind, X0, H, L)
    e = 1e-9
    for xe in (X0, X0 + L):
        # C0: across 2e-9 m the elevation changes by no more than a slope of pi h / L allows
        # (a jump would be of order h, 1e8 times more)
        assert abs(f.elevation(xe + e) - f.elevation(xe - e)) <= 2 * e * np.pi * H / L
    if kind in ("bump", "step"):               # C1: slope -> 0 at both ends, from both sides
        for xe in (X0, X0 + L):
            assert abs(f.slope(xe - e)) < 1e-7 * H / L
            assert abs(f.slope(xe + e)) < 1e-7 * H / L
    else:                                      # the ramp kinks: slope 0 -> h/L -> 0
        assert f.slope(X0 - e) == 0.0 and f.slope(X0 + e) == pytest.approx(H / L, rel=1e-12)
        assert f.slope(X0 + L - e) == pytest.approx(H / L, rel=1e-12) and f.slope(X0 + L + e) == 0.0


def test_mapping_form_and_bandwidth():
    d = {"kind": "step", "x": -3, "height": 0.01, "length": 0.05}
    f = RoadFeature.from_dict(d)
    assert f == RoadFeature("step", -3.0, 0.01, 0.05) and isinstance(f.x, float)
    assert f.to_dict() == {"kind": "step", "x": -3.0, "height": 0.01, "length": 0.05}
    assert f.x_end == pytest.approx(-2.95)
    assert f.bandwidth == pytest.approx(40.0)
    road = FeatureRoad(SmoothRoad(), [f, {"kind": "bump", "x": 1.0, "height": 0.02, "length": 2.0}])
    assert road.bandwidth == pytest.approx(40.0)              # the shortest feature wins
    assert FeatureRoad(iso8608_road(64e-6, seed=1), [RoadFeature("ramp", 0, 0.01, 5.0)]).bandwidth \
        == pytest.approx(3.998, abs=1e-3)                     # ... unless the base is sharper
    assert "RoadFeature(kind='step', x=-3.0" in repr(road) and repr(road).startswith("FeatureRoad(base=SmoothRoad()")
    base = SmoothRoad()
    assert with_features(base, []) is base and with_features(base, None) is base
    nested = FeatureRoad(road, [RoadFeature("bump", 5.0, 0.01, 1.0)])
    assert nested.base is road.base and len(nested.features) == 3


# ---------------------------------------------------------------- 2. combined with a base road
def test_features_on_an_iso_road_exact_and_tabulated():
    base = iso8608_road(roughness_of_class("C"), seed=3)
    feats = [RoadFeature("ramp", -8.0, -0.015, 4.0), RoadFeature("step", 0.0, 0.015, 0.05),
             RoadFeature("bump", 12.3, 0.02, 0.5), RoadFeature("bump", 13.0, -0.01, 0.3)]
    road = with_features(base, feats)
    # off the 2.5 mm table grid, where the spline is exact
    x = np.sort(np.random.default_rng(0).uniform(-20.0, 40.0, 20000))
    elev = base.elevation(x)
    slope = base.slope(x)
    for f in feats:
        elev = elev + f.elevation(x)
        slope = slope + f.slope(x)
    np.testing.assert_array_equal(road.elevation(x), elev)
    np.testing.assert_array_equal(road.slope(x), slope)
    assert np.abs(road.elevation(x) - base.elevation(x)).max() > 0.015   # the features are there

    tab = road.tabulated(-20.0, 40.0)
    err_r = np.abs(tab.elevation(x) - elev).max()
    err_s = np.abs(tab.slope(x) - slope).max()
    assert err_r < 1e-8                                     # m
    assert err_s < 1e-6 * np.abs(slope).max()
    # the kinks are not splined: just either side of the ramp's end the slope is exact
    xk = np.array([-4.0 - 1e-6, -4.0 + 1e-6])
    np.testing.assert_allclose(tab.slope(xk) - base.tabulated(-20, 40).slope(xk),
                               [-0.015 / 4.0, 0.0], rtol=0, atol=1e-12)


def test_profile_base_keeps_its_range_check():
    xs = np.linspace(-30.0, 30.0, 61)
    base = ProfileRoad(xs, 0.001 * np.sin(xs))
    road = with_features(base, [RoadFeature("bump", 0.0, 0.01, 1.0)])
    x = np.linspace(-30, 30, 601)
    np.testing.assert_array_equal(road.elevation(x), base.elevation(x) + road.features[0].elevation(x))
    with pytest.raises(DataFileError, match="profile covers only"):
        road.elevation([0.0, 31.0])
    with pytest.raises(DataFileError, match="profile covers only"):
        road.tabulated(-40.0, 0.0).slope([-40.0])
    assert road.bandwidth == pytest.approx(2.0)             # max(0.5 / 1 m, 2 / 1 m)


# ---------------------------------------------------------------- 3. through the simulator
M, K, C = 1000.0, 4e5, 2e3


def stiff_short_bridge():
    return BeamBridge(length=10.0, youngs_modulus=2e11, second_moment=1e3, mass_per_length=1000.0,
                      modes=3)


def base_excited_sdof(t, x0, v, r, rdot, breaks):
    """m z'' = -k (z - r(x)) - c (z' - r'(x) V), x = x0 + V t, from rest at z = 0; integrated
    piecewise between ``breaks`` (where the road's curvature jumps). Returns z, z', z''."""
    def f(tt, y):
        x = x0 + v * tt
        return [y[1], (-K * (y[0] - r(x)) - C * (y[1] - rdot(x) * v)) / M]
    Y = np.zeros((2, t.size))
    y = [0.0, 0.0]
    edges = [0.0] + [b for b in breaks if 0 < b < t[-1]] + [t[-1]]
    for ta, tb in zip(edges[:-1], edges[1:]):
        sel = (t >= ta) & (t <= tb)
        sol = solve_ivp(f, (ta, tb), y, method="DOP853", rtol=1e-11, atol=1e-14, t_eval=t[sel])
        Y[:, sel] = sol.y
        y = sol.y[:, -1]
    zdd = np.array([f(tt, yy)[1] for tt, yy in zip(t, Y.T)])
    return Y[0], Y[1], zdd


@pytest.mark.parametrize("h, length, sensor, substeps", [
    (0.02, 1.0, "displacement", 1),
    # a short bump with an acceleration sensor: the bandwidth 2 / L = 20 cycle/m sets the substeps
    (0.005, 0.1, "acceleration", int(np.ceil(2 * np.pi * 20.0 * 10.0 * 1e-3 / ROAD_PHASE_PER_STEP))),
])
def test_sdof_over_a_bump_matches_an_independent_solution(h, length, sensor, substeps):
    v, x0, xb = 10.0, -20.0, -10.0
    road = FeatureRoad(SmoothRoad(), [RoadFeature("bump", xb, h, length)])
    car = Vehicle("sdof", {"mass": M, "stiffness": K, "damping": C}, speed=v, x0=x0)
    # 1.9 s: the wheel stays on the approach (x < 0), so the bridge plays no part
    res = Crossing(stiff_short_bridge(), [car], [Sensor("s", sensor, 5.0)], road, dt=1e-3,
                   duration=1.9).simulate(record_states=True)
    assert res.substeps == substeps
    t = res.time
    u, a, F = res.vehicle_displacements[0, 0], res.vehicle_accelerations[0, 0], res.contact_forces[0, 0]
    assert u[0] == pytest.approx(-M * GRAVITY / K, rel=1e-12)   # static sag, from the unloaded spring

    # the bump written out again here, independently of RoadFeature
    def r(x):
        s = (x - xb) / length
        return np.where((s > 0) & (s < 1), h * (1 - np.cos(2 * np.pi * s)) / 2, 0.0)

    def rdot(x):
        s = (x - xb) / length
        return np.where((s > 0) & (s < 1), h * np.pi / length * np.sin(2 * np.pi * s), 0.0)

    t1 = (xb - x0) / v
    z, zd, zdd = base_excited_sdof(t, x0, v, r, rdot, [t1, t1 + length / v])
    x = x0 + v * t
    f_ref = M * GRAVITY + K * (r(x) - z) + C * (rdot(x) * v - zd)
    err_z = np.abs(u - u[0] - z).max() / np.abs(z).max()
    err_a = np.abs(a - zdd).max() / np.abs(zdd).max()
    err_f = np.abs(F - f_ref).max() / np.abs(f_ref - M * GRAVITY).max()
    assert np.abs(z).max() > 0.05 * h                     # the bump does excite the vehicle
    assert err_z < 1e-3 and err_a < 1e-3 and err_f < 1e-3, (err_z, err_a, err_f)


def test_the_roads_substeps_follow_each_calls_speeds():
    """The fastest wheel's speed that sets the road's substeps is kept per kinematics
    (Crossing._v_max): calls that vary the speed get their own, in any order, and a batch with
    two speeds the faster one's."""
    road = FeatureRoad(SmoothRoad(), [RoadFeature("bump", -10.0, 0.005, 0.1)])     # 20 cycle/m
    car = Vehicle("sdof", {"mass": M, "stiffness": K, "damping": C}, speed=10.0, x0=-20.0)
    cr = Crossing(stiff_short_bridge(), [car], [Sensor("s", "acceleration", 5.0)], road, dt=1e-3,
                  duration=0.05)

    def expected(v):
        return int(np.ceil(2 * np.pi * 20.0 * v * 1e-3 / ROAD_PHASE_PER_STEP))

    assert expected(10.0) < expected(25.0)
    for speeds in ([10.0], [25.0], [10.0], [10.0, 25.0], [25.0, 25.0], [10.0]):
        res = cr.simulate(np.array(speeds)[:, None], names=[(0, "speed")], record_states=False)
        assert res.substeps == expected(max(speeds)), speeds


@pytest.mark.parametrize("kind", ["step", "ramp"])
def test_vehicle_rises_by_the_step_at_crawl_speed(kind):
    h = 0.01
    road = with_features(None, [RoadFeature(kind, -6.0, h, 1.0)])
    car = Vehicle("sdof", {"mass": M, "stiffness": K, "damping": C}, speed=0.5, x0=-7.0)
    # over the feature during t = 2..4 s, then 8 s (zeta omega t = 8) for the ramp's kink to ring
    # down; ends at x = -1 m, still on the approach
    res = Crossing(stiff_short_bridge(), [car], [Sensor("s", "displacement", 5.0)], road, dt=2e-3,
                   duration=12.0).simulate(record_states=True)
    u, F = res.vehicle_displacements[0, 0], res.contact_forces[0, 0]
    assert u[-1] - u[0] == pytest.approx(h, abs=1e-4 * h)          # measured 9e-7 (step), 5e-6 (ramp)
    assert F[-1] == pytest.approx(M * GRAVITY, rel=1e-5)


# ---------------------------------------------------------------- 4. bad input
@pytest.mark.parametrize("args, field", [
    (("kerb", 0.0, 0.01, 1.0), "'kind'.*'kerb'.*allowed: 'ramp', 'step', 'bump'"),
    (("step", 0.0, 0.01, 0.0), "'length' is 0.0; allowed: a number > 0"),
    (("ramp", 0.0, 0.01, -1.0), "'length' is -1.0; allowed: a number > 0"),
    (("bump", 0.0, float("nan"), 1.0), "'height' is nan; allowed: a finite number"),
    (("bump", float("inf"), 0.01, 1.0), "'x' is inf; allowed: a finite number"),
    (("bump", 0.0, "0.01", 1.0), "'height' is '0.01'; allowed: a finite number"),
    (("bump", 0.0, True, 1.0), "'height' is True"),
])
def test_bad_feature_is_rejected_naming_the_field(args, field):
    with pytest.raises(ValueError, match=field):
        RoadFeature(*args)


def test_bad_mapping_names_the_keys():
    with pytest.raises(ValueError, match="road feature 2: missing height, length; unknown heigth"):
        FeatureRoad(None, [{"kind": "bump", "x": 0, "height": 0.01, "length": 1},
                           {"kind": "bump", "x": 0, "heigth": 0.01}])
    with pytest.raises(ValueError, match="length"):
        with_features(SmoothRoad(), [{"kind": "bump", "x": 0, "height": 0.01, "length": 0}])
