"""Planar multi-axle vehicles: ``rigid_truck`` (one body, any number of axles) and
``tractor_semitrailer`` (two bodies and a pin). Static axle loads against hand calculations
(statically determinate layouts) and against an independent penalty-pin assembly (the
indeterminate ones), frequencies, the half car as a limiting case, crawl-speed responses,
per-axle identification names, the monitor's template choice, and bad input."""

import numpy as np
import pytest
import scipy.linalg as sl

from tests.test_vehicles import HALF_CAR, _beam_influence
from vbident import BeamBridge, Crossing, Sensor, Vehicle
from vbident.errors import ScenarioError
from vbident.monitor.bwim import vehicle_axles
from vbident.scenario import load_scenario
from vbident.vehicles import GRAVITY

G = GRAVITY


def series(ks, kt):
    return ks * kt / (ks + kt)


def test_two_axle_rigid_truck_is_the_half_car():
    """The half car is the rigid truck with two axles: same matrices, frequencies, loads and
    crossing."""
    h = HALF_CAR
    rigid = dict(body_mass=h["body_mass"], pitch_inertia=h["pitch_inertia"], cg_height=1.0,
                 axle_offsets=[-h["a_front"], h["a_rear"]], axle_masses=[h["axle_mass_front"], h["axle_mass_rear"]],
                 k_susp=[h["k_susp_front"], h["k_susp_rear"]], c_susp=[h["c_susp_front"], h["c_susp_rear"]],
                 k_tyre=[h["k_tyre_front"], h["k_tyre_rear"]], c_tyre=[h["c_tyre_front"], h["c_tyre_rear"]])
    a, b = Vehicle("rigid_truck", rigid, speed=20.0, x0=-10.0), Vehicle("half_car", h, speed=20.0, x0=-10.0)
    for f in ("M", "C", "K", "gravity", "contact", "k_tyre", "c_tyre", "dx", "pitch_load"):
        np.testing.assert_array_equal(getattr(a.matrices(), f), getattr(b.matrices(), f))
    np.testing.assert_allclose(a.natural_frequencies(), [1.551, 2.136, 7.302, 7.499], atol=5e-4)
    bridge = BeamBridge(25.0, 3.5e10, 1.3901, 18358.0, modes=10, damping_ratio=0.03)
    s = [Sensor("m", "displacement", 12.5), Sensor("a", "acceleration", 12.5)]
    ra, rb = (Crossing(bridge, [v], s, dt=1e-3).simulate() for v in (a, b))
    np.testing.assert_allclose(ra.responses, rb.responses, rtol=0, atol=1e-12 * np.abs(rb.responses).max())
    assert ra.response("m").min() == pytest.approx(-7.9635e-4, rel=1e-4)        # docs/vehicles.md half car


def test_rigid_truck_static_loads_by_hand():
    """Three axles (statically indeterminate): the body on the three series springs, solved by
    hand from the two equilibrium equations in (sink, pitch); each axle's own weight sinks its
    tyre by m_a g / k_t before the body's load."""
    o = np.array([-2.5, 2.0, 3.3])
    ks, kt = np.array([4e5, 1e6, 1.2e6]), np.array([1.75e6, 3.5e6, 3.0e6])
    mb, ma = 18000.0, np.array([700.0, 1000.0, 900.0])
    v = Vehicle("rigid_truck", dict(body_mass=mb, pitch_inertia=9e4, axle_offsets=list(o), axle_masses=list(ma),
                                    k_susp=list(ks), k_tyre=list(kt)), speed=10.0)
    k = series(ks, kt)
    c = ma * G / kt
    # sum k_i (d + o_i phi - c_i) = m_b g,  sum k_i (d + o_i phi - c_i) o_i = 0
    d, phi = np.linalg.solve([[k.sum(), (k * o).sum()], [(k * o).sum(), (k * o * o).sum()]],
                             [mb * G + (k * c).sum(), (k * c * o).sum()])
    hand = k * (d + o * phi - c) + ma * G
    np.testing.assert_allclose(v.static_wheel_loads(), hand, rtol=1e-12)
    assert v.gross_weight() == pytest.approx((mb + ma.sum()) * G, rel=1e-14)
    np.testing.assert_allclose(v.wheel_offsets()[0], [0.0, -4.5, -5.8], atol=1e-14)   # axle 1 is the reference


def test_tractor_semitrailer_static_loads_by_hand_when_determinate():
    """Two tractor axles and one trailer axle: the trailer rests on its axle and the pin, the
    tractor on its two axles -- statically determinate, so the loads follow from moments alone,
    whatever the springs."""
    p = dict(tractor_mass=6000.0, tractor_pitch_inertia=15000.0, trailer_mass=20000.0, trailer_pitch_inertia=3e5,
             tractor_to_pin=3.0, trailer_to_pin=5.0, axle_offsets_tractor=[-1.5, 3.5], axle_offsets_trailer=[4.0],
             axle_masses=[700.0, 1100.0, 800.0], k_susp=[4e5, 1e6, 1.3e6], k_tyre=[1.75e6, 3.5e6, 3.5e6])
    v = Vehicle("tractor_semitrailer", p, speed=10.0)
    W1, W2 = 6000.0 * G, 20000.0 * G
    pin = W2 * 4.0 / (5.0 + 4.0)                        # moments about the trailer axle
    trailer_axle = W2 - pin
    front = (W1 * 3.5 + pin * (3.5 - 3.0)) / (3.5 + 1.5)  # moments about the drive axle
    drive = W1 + pin - front
    hand = np.array([front, drive, trailer_axle]) + np.array([700.0, 1100.0, 800.0]) * G
    np.testing.assert_allclose(v.static_wheel_loads(), hand, rtol=1e-11)
    np.testing.assert_allclose(v.wheel_offsets()[0], [0.0, -5.0, -(1.5 + 3.0 + 5.0 + 4.0)], atol=1e-14)


def _penalty_pin_system(v: Vehicle, k_pin: float):
    """An independent assembly of a tractor-semitrailer in full coordinates (z1, th1, z2, th2,
    axles) with the pin as a stiff spring instead of a constraint: (M, K, gravity, A, kt)."""
    p = v.params
    n1 = sum(1 for k in p if k.startswith("axle_offsets_tractor["))
    n2 = sum(1 for k in p if k.startswith("axle_offsets_trailer["))
    n = n1 + n2
    nd = 4 + n
    M, K, g = np.zeros((nd, nd)), np.zeros((nd, nd)), np.zeros(nd)
    M[0, 0], M[1, 1], M[2, 2], M[3, 3] = p["tractor_mass"], p["tractor_pitch_inertia"], p["trailer_mass"], \
        p["trailer_pitch_inertia"]
    g[0], g[2] = -p["tractor_mass"] * G, -p["trailer_mass"] * G
    A, kt = np.zeros((n, nd)), np.zeros(n)
    for i in range(n):
        body = np.zeros(nd)
        if i < n1:
            body[0], body[1] = 1.0, p[f"axle_offsets_tractor[{i + 1}]"]     # z + o theta (o rearwards)
        else:
            body[2], body[3] = 1.0, p[f"axle_offsets_trailer[{i - n1 + 1}]"]
        b = body.copy()
        b[4 + i] -= 1.0
        K += p[f"k_susp[{i + 1}]"] * np.outer(b, b)
        M[4 + i, 4 + i] = p[f"axle_masses[{i + 1}]"]
        g[4 + i] = -p[f"axle_masses[{i + 1}]"] * G
        A[i, 4 + i] = 1.0
        kt[i] = p[f"k_tyre[{i + 1}]"]
    pin = np.zeros(nd)
    pin[0], pin[1], pin[2], pin[3] = 1.0, p["tractor_to_pin"], -1.0, p["trailer_to_pin"]
    K += k_pin * np.outer(pin, pin)
    return M, K, g, A, kt


def test_five_axle_default_against_a_penalty_pin_assembly():
    """The default 3-S2 (statically indeterminate): static axle loads and every natural
    frequency against the same truck assembled independently with the pin as a stiff spring;
    the pin spring's own (very high) mode is the only extra one."""
    v = Vehicle("tractor_semitrailer", {}, speed=20.0)
    M, K, g, A, kt = _penalty_pin_system(v, 1e13)
    Kt = K + A.T @ np.diag(kt) @ A
    u = np.linalg.solve(Kt, g)
    np.testing.assert_allclose(v.static_wheel_loads(), -kt * (A @ u), rtol=1e-6)
    f_pen = np.sqrt(sl.eigh(Kt, M, eigvals_only=True)) / (2 * np.pi)
    np.testing.assert_allclose(v.natural_frequencies(), f_pen[:-1], rtol=1e-6)
    assert f_pen[-1] > 1e3
    # the documented table (docs/vehicles.md)
    np.testing.assert_allclose(v.static_wheel_loads() / 1e3, [51.71, 81.88, 71.52, 75.53, 75.46], atol=0.01)
    np.testing.assert_allclose(v.natural_frequencies()[:3], [1.516, 1.785, 2.418], atol=1e-3)
    assert v.gross_weight() == pytest.approx(356.1e3, abs=50.0)
    spacings, loads = vehicle_axles(v)
    np.testing.assert_allclose(spacings, [4.6, 1.3, 9.45, 1.3], atol=1e-9)


@pytest.mark.parametrize("model", ["rigid_truck", "tractor_semitrailer"])
def test_crawl_speed_beam_is_sum_of_axle_loads_times_influence_line(model):
    L, E, I, m = 30.0, 3.5e10, 1.3901, 18358.0
    bridge = BeamBridge(L, E, I, m, modes=30, damping_ratio=0.05)
    v = Vehicle(model, {}, speed=0.5, x0=0.0)
    dx, _ = v.wheel_offsets()
    duration = (L - dx.min()) / 0.5
    res = Crossing(bridge, [v], [Sensor("m", "displacement", L / 2)], dt=0.02, duration=duration).simulate()
    loads = v.static_wheel_loads()
    xw = res.time[:, None] * 0.5 + dx[None, :]
    on = (xw >= 0) & (xw <= L)
    static = -np.sum(np.where(on, loads * _beam_influence(L, E * I, np.clip(xw, 0, L)), 0.0), axis=1)
    assert np.max(np.abs(res.response("m") - static)) < 0.01 * np.abs(static).max()


def test_per_axle_parameters_vary_one_axle_in_a_batch():
    bridge = BeamBridge(30.0, 3.5e10, 1.3901, 18358.0, modes=10)
    v = Vehicle("tractor_semitrailer", {}, speed=20.0, x0=-5.0)
    cr = Crossing(bridge, [v], [Sensor("m", "displacement", 15.0)], dt=2e-3)
    k3 = v.params["k_susp[3]"]
    batch = cr.simulate(np.array([[k3], [2 * k3]]), names=[(0, "k_susp[3]")])
    p = dict(v.params)
    p["k_susp[3]"] = 2 * k3
    one = Crossing(bridge, [Vehicle("tractor_semitrailer", p, speed=20.0, x0=-5.0)], cr.sensors, dt=2e-3).simulate()
    np.testing.assert_allclose(batch.responses[1], one.responses[0], rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(batch.responses[1] - batch.responses[0])) > 1e-7


def test_template_by_axle_count_places_every_axle_where_detected():
    from vbident.monitor.run import choose_template
    rigid = Vehicle("rigid_truck", {}, speed=10.0)
    semi = Vehicle("tractor_semitrailer", {}, speed=10.0)
    two = Vehicle("two_axle_3d", {}, speed=10.0)
    detected = (4.2, 1.25, 10.1, 1.35)
    k, p = choose_template([two, rigid, semi], detected, "ev")
    assert k == 2
    got = Vehicle("tractor_semitrailer", p, speed=10.0)
    np.testing.assert_allclose(vehicle_axles(got)[0], detected, atol=1e-12)
    # the tractor's centre of mass and pin scale with its axle group; the trailer's stays at the
    # same fraction from the pin to its axle group
    old, new = semi.params, got.params
    scale = (4.2 + 1.25) / (4.6 + 1.3)
    assert -new["axle_offsets_tractor[1]"] == pytest.approx(-old["axle_offsets_tractor[1]"] * scale)
    k, p = choose_template([two, rigid, semi], (1.8, 4.1, 1.4), "ev")
    assert k == 1
    np.testing.assert_allclose(vehicle_axles(Vehicle("rigid_truck", p, speed=10.0))[0], (1.8, 4.1, 1.4), atol=1e-12)
    frac = lambda q: -q["axle_offsets[1]"] / (q["axle_offsets[4]"] - q["axle_offsets[1]"])  # noqa: E731
    assert frac(p) == pytest.approx(frac(rigid.params), rel=1e-12)


def test_traffic_draws_articulated_trucks_with_their_weight_scaled():
    from vbident.monitor.traffic import draw_truck
    base = Vehicle("tractor_semitrailer", {}, speed=1.0)
    rng = np.random.default_rng(4)
    p = draw_truck("tractor_semitrailer", rng, 0.8, 0.0)
    assert Vehicle("tractor_semitrailer", p, speed=1.0).gross_weight() == pytest.approx(0.8 * base.gross_weight())
    p = draw_truck("tractor_semitrailer", np.random.default_rng(4), 1.1, 0.2)
    v = Vehicle("tractor_semitrailer", p, speed=1.0)
    ratio = vehicle_axles(v)[0] / vehicle_axles(base)[0]
    assert np.all((ratio > 0.8) & (ratio < 1.2)) and np.ptp(ratio) > 0.01
    assert v.gross_weight() == pytest.approx(1.1 * base.gross_weight())


SCEN = """
[bridge]
kind = "beam"
length = 30.0
youngs_modulus = 3.5e10
second_moment = 1.3901
mass_per_length = 18358.0
modes = 8
[[vehicles]]
model = "rigid_truck"
speed = 15.0
x0 = -10.0
body_mass = 20000.0
pitch_inertia = 1e5
axle_offsets = [-2.0, 2.0, 3.3]
axle_masses = [700.0, 1000.0, 1000.0]
k_susp = [4e5, 1e6, 1e6]
k_tyre = [1.75e6, 3.5e6, 3.5e6]
[[sensors]]
name = "mid"
kind = "displacement"
x = 15.0
[simulation]
dt = 0.002
[identify]
sensors = ["mid"]
[[identify.parameters]]
vehicle = 0
name = "k_susp[3]"
lower = 1e5
upper = 1e7
"""


def test_scenario_takes_per_axle_lists_and_indexed_identification(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SCEN)
    built = load_scenario(path)
    v = built.vehicles[0]
    assert v.params["k_susp[3]"] == 1e6 and v.params["c_susp[2]"] == 0.0 and len(v.definition.wheels) == 3
    assert built.spec.identify.parameters[0].name == "k_susp[3]"
    path.write_text(SCEN.replace('model = "rigid_truck"', 'model = "tractor_semitrailer"').split("body_mass")[0]
                    + SCEN.split("k_tyre = [1.75e6, 3.5e6, 3.5e6]\n")[1].replace('"k_susp[3]"', '"k_susp[5]"'))
    assert len(load_scenario(path).vehicles[0].definition.wheels) == 5            # the default 3-S2


@pytest.mark.parametrize("old, new, match", [
    ("k_susp = [4e5, 1e6, 1e6]", "k_susp = [4e5, 1e6]", r"k_susp: 2 values, but the rigid_truck has 3 axles"),
    ("axle_offsets = [-2.0, 2.0, 3.3]", "axle_offsets = [-2.0, 3.3, 2.0]", r"axle_offsets: must increase"),
    ("k_susp = [4e5, 1e6, 1e6]", 'k_susp = [4e5, "a", 1e6]', r"k_susp: must be a list of numbers"),
    ("k_tyre = [1.75e6, 3.5e6, 3.5e6]", "k_tyre = 3.5e6", r"k_tyre: give one value per axle as a list"),
    ("axle_offsets = [-2.0, 2.0, 3.3]", "", r"axle_masses: 3 values, but the default rigid_truck has 4 axles"),
    ("k_susp = [4e5, 1e6, 1e6]", "k_susp = [4e5, -1e6, 1e6]", r"k_susp\[2\]: must be > 0, got -1000000.0"),
    ("k_tyre = [1.75e6, 3.5e6, 3.5e6]", "", r"k_tyre: missing .* one value per axle: 3"),
    ("axle_offsets = [-2.0, 2.0, 3.3]", "axle_offsets = [-2.0]", r"axle_offsets: a rigid_truck needs at least 2 axles"),
    ('name = "k_susp[3]"', 'name = "k_susp[4]"', r"'k_susp\[4\]' is not a parameter of vehicle 0; did you mean 'k_susp\[3\]'"),
    ("body_mass = 20000.0", "body_mas = 20000.0", r"unknown key 'body_mas'; did you mean 'body_mass'"),
])
def test_bad_multi_axle_input_names_the_key(tmp_path, old, new, match):
    assert old in SCEN
    path = tmp_path / "s.toml"
    path.write_text(SCEN.replace(old, new))
    with pytest.raises(ScenarioError, match=match):
        load_scenario(path)


def test_bad_articulation_geometry_is_refused():
    with pytest.raises(ValueError, match="trailer's first axle .* must be behind the tractor's last"):
        Vehicle("tractor_semitrailer", dict(Vehicle("tractor_semitrailer", {}, speed=1.0).params,
                                            trailer_to_pin=0.5, **{"axle_offsets_trailer[1]": -1.0}), speed=1.0)
    with pytest.raises(ValueError, match="at least 2 tractor axles"):
        Vehicle("tractor_semitrailer", dict(tractor_mass=1.0, axle_offsets_tractor=[0.0], axle_offsets_trailer=[1.0]),
                speed=1.0)
