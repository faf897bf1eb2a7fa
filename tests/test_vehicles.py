"""Vehicle models: matrices against hand derivations, static splits, crossings against
closed forms and independent computations, variable speed, roll, lift-off per wheel."""

import re

import numpy as np
import pytest

from tests import reference as ref
from tests.test_beam_physics import soft_force_vehicle
from vbident import BeamBridge, Crossing, Sensor, Vehicle, iso8608_road
from vbident.bridge import fe
from vbident.vehicles import GRAVITY, MODELS

HALF_CAR = dict(body_mass=10000.0, pitch_inertia=20000.0, axle_mass_front=1000.0, axle_mass_rear=1000.0,
                k_susp_front=1e6, k_susp_rear=1e6, c_susp_front=1e4, c_susp_rear=1e4,
                k_tyre_front=1e6, k_tyre_rear=1e6, c_tyre_front=1e4, c_tyre_rear=1e4,
                a_front=2.0, a_rear=2.0)
YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)


def test_quarter_car_frequencies_are_the_two_dof_closed_form():
    ms, mu, ks, kt = 400.0, 50.0, 2e4, 2e5
    v = Vehicle("quarter_car", dict(sprung_mass=ms, unsprung_mass=mu, k_susp=ks, k_tyre=kt), speed=10.0)
    # det([[ks - ms w2, -ks], [-ks, ks + kt - mu w2]]) = 0
    a, b, c = ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt
    w2 = np.sort(np.roots([a, b, c]))
    np.testing.assert_allclose(v.natural_frequencies(), np.sqrt(w2) / (2 * np.pi), rtol=1e-12)
    np.testing.assert_allclose(v.static_wheel_loads(), [(ms + mu) * GRAVITY], rtol=1e-12)


def test_half_car_frequencies_and_matrices():
    v = Vehicle("half_car", HALF_CAR, speed=20.0)
    np.testing.assert_allclose(v.natural_frequencies(), [1.551, 2.137, 7.302, 7.499], atol=1e-3)
    # by hand: symmetric, so bounce and pitch decouple; pitch stiffness k (a_f^2 + a_r^2)
    m = v.matrices()
    K = m.K[0]
    assert K[0, 1] == pytest.approx(0.0, abs=1e-9)                            # symmetric: uncoupled
    assert K[1, 1] == pytest.approx(1e6 * (2.0**2 + 2.0**2))
    assert K[0, 0] == pytest.approx(2e6)
    assert K[1, 2] == pytest.approx(2.0 * 1e6)            # front axle up pitches nose-up (theta < 0)
    np.testing.assert_allclose(v.static_wheel_loads(), [58860.0, 58860.0], rtol=1e-12)


def test_half_car_crossing_matches_the_independent_solution():
    bridge = BeamBridge(25.0, 3.5e10, 1.3901, 18358.0, modes=10, damping_ratio=0.03)
    v = Vehicle("half_car", HALF_CAR, speed=20.0, x0=-10.0)
    for integrator in ("exact", "newmark", "rk4"):
        res = Crossing(bridge, [v], [Sensor("m", "displacement", 12.5)], dt=1e-3, integrator=integrator).simulate()
        assert res.response("m").min() == pytest.approx(-7.96e-4, rel=2e-3)


def test_paper_truck_static_axle_loads():
    t = Vehicle("two_axle_3d", {}, speed=10.0)
    p = MODELS["two_axle_3d"].parameters
    W = (p["body_mass"] + 4 * p["wheel_mass"]) * GRAVITY
    loads = t.static_wheel_loads()
    assert loads.sum() == pytest.approx(W, rel=1e-12) == t.gross_weight()
    assert loads[:2].sum() == pytest.approx(W * 80.0 / 271.2, rel=1e-10)        # Section 5.2's split
    assert loads[2:].sum() == pytest.approx(W * 191.2 / 271.2, rel=1e-10)
    assert p["a_front"] + p["a_rear"] == pytest.approx(6.25)
    assert p["a_front"] == pytest.approx(4.5562, abs=1e-4)
    # and the coupled solver starts from the same split (on the approach, smooth road)
    res = Crossing(BeamBridge(**YY, modes=4), [Vehicle("two_axle_3d", {}, speed=10.0, x0=-20.0)],
                   [Sensor("m", "displacement", 12.5)], dt=1e-3, duration=0.1).simulate()
    np.testing.assert_allclose(res.contact_forces[0, :, 0], loads, rtol=1e-10)


def test_three_axle_truck_static_loads():
    t = Vehicle("three_axle_3d", {}, speed=10.0)
    loads = t.static_wheel_loads()
    axles = loads[0::2] + loads[1::2]
    assert axles.sum() == pytest.approx(t.gross_weight(), rel=1e-12)
    assert axles[0] / axles.sum() == pytest.approx(80.0 / 271.2, rel=1e-9)
    assert axles[1] == pytest.approx(axles[2], rel=2e-3)                       # tandem nearly equal
    assert t.gross_weight() == pytest.approx(Vehicle("two_axle_3d", {}, speed=10.0).gross_weight())
    dx, dy = t.wheel_offsets()
    np.testing.assert_allclose(dx, [0, 0, -5.65, -5.65, -6.85, -6.85], atol=1e-9)
    np.testing.assert_allclose(dy, [0.915, -0.915] * 3)


@pytest.mark.parametrize("shift", [-0.8, 0.6])
def test_cg_shift_moves_the_load_by_the_lever_rule_with_the_wheels_fixed(shift):
    base = Vehicle("two_axle_3d", {}, speed=10.0)
    t = Vehicle("two_axle_3d", {"cg_shift": shift}, speed=10.0)
    p = t.params
    L = p["a_front"] + p["a_rear"]
    front = p["body_mass"] * GRAVITY * (p["a_rear"] - shift) / L + 2 * p["wheel_mass"] * GRAVITY
    loads = t.static_wheel_loads()
    assert loads[:2].sum() == pytest.approx(front, rel=1e-9)
    assert loads.sum() == pytest.approx(base.gross_weight(), rel=1e-12)
    np.testing.assert_array_equal(t.wheel_offsets()[0], base.wheel_offsets()[0])
    # the three-axle truck: the front share moves the same way, the weight does not change
    t3 = [Vehicle("three_axle_3d", {"cg_shift": s}, speed=10.0).static_wheel_loads() for s in (0.0, shift)]
    assert (t3[1][:2].sum() - t3[0][:2].sum()) * shift < 0
    assert t3[1].sum() == pytest.approx(t3[0].sum(), rel=1e-12)


def _beam_influence(L, EI, a):
    a = np.minimum(a, L - a)
    return np.where((a >= 0), a * (3 * L**2 - 4 * a**2) / (48 * EI), 0.0)


@pytest.mark.parametrize("model", ["two_axle_3d", "three_axle_3d", "half_car"])
def test_crawl_speed_beam_is_sum_of_wheel_loads_times_influence_line(model):
    L, E, I, m = 30.0, 3.5e10, 1.3901, 18358.0
    bridge = BeamBridge(L, E, I, m, modes=30, damping_ratio=0.05)
    params = HALF_CAR if model == "half_car" else {}
    v = Vehicle(model, params, speed=0.5, x0=0.0)
    res = Crossing(bridge, [v], [Sensor("m", "displacement", L / 2)], dt=0.02, duration=50.0).simulate()
    dx, _ = v.wheel_offsets()
    loads = v.static_wheel_loads()
    xw = res.time[:, None] * 0.5 + dx[None, :]
    on = (xw >= 0) & (xw <= L)
    static = -np.sum(np.where(on, loads * _beam_influence(L, E * I, np.clip(xw, 0, L)), 0.0), axis=1)
    assert np.max(np.abs(res.response("m") - static)) < 0.01 * np.abs(static).max()


def test_crawl_speed_slab_is_fe_static_under_the_wheel_loads(tmp_path, monkeypatch):
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    model = fe.SlabModel()
    slab = fe.slab_bridge(model).with_damping(0.05)
    t = Vehicle("two_axle_3d", {"half_track": 1.0}, speed=0.5, x0=0.0, y=4.0)    # wheels on node lines
    T = 9.25 / 0.5                                                             # front axle at 9.25 m
    loads = t.static_wheel_loads()
    dx, dy = t.wheel_offsets()
    wheel_xy = [(9.25 + dx[j], 4.0 + dy[j], loads[j]) for j in range(4)]
    x, y, w = fe.slab_static_deflection(model, [wheel_xy])
    nodes = {"S2": (6.0, 2.0), "S5": (6.0, 4.0), "mid": (6.0, 6.0)}
    sensors = [Sensor(n, "displacement", xs, ys) for n, (xs, ys) in nodes.items()]
    res = Crossing(slab, [t], sensors, dt=0.02, duration=T).simulate(record_states=False)
    for n, (xs, ys) in nodes.items():
        k = np.argmin((x - xs) ** 2 + (y - ys) ** 2)
        assert res.response(n)[-1] == pytest.approx(w[0, k], rel=0.01), n


def test_symmetric_truck_on_the_centre_line_does_not_roll(tmp_path, monkeypatch):
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    slab = fe.slab_bridge(fe.SlabModel(modes=20))
    s = [Sensor("S5", "displacement", 6.0, 4.0)]
    roll = {}
    for y in (4.0, 2.0):
        t = Vehicle("two_axle_3d", {}, speed=10.0, x0=-2.0, y=y)
        r = Crossing(slab, [t], s, iso8608_road(64e-6, seed=1), dt=1e-3).simulate()
        roll[y] = np.abs(r.vehicle_displacements[0, 2]).max()
        bounce = np.abs(r.vehicle_displacements[0, 0] - r.vehicle_displacements[0, 0, 0]).max()
    assert roll[4.0] < 1e-9 * bounce                      # no roll on the centre line
    assert roll[2.0] > 1e-4 * bounce                      # an offset truck rolls


def test_moving_force_with_constant_acceleration_against_independent_integration():
    L, E, I, m, P = 25.0, 2.87e9, 2.9, 2303.0, 5e4
    bridge = BeamBridge(L, E, I, m, modes=20)
    for a in (2.0, -3.0):
        car = soft_force_vehicle(P, 15.0)
        car = Vehicle("sdof", car.params, speed=15.0, acceleration=a)
        res = Crossing(bridge, [car], [Sensor("q", "displacement", 8.0)], dt=5e-4, duration=1.2).simulate()
        x = 15.0 * res.time + 0.5 * a * res.time**2
        sel = x <= L
        w_ref = ref.moving_force_accelerating(8.0, res.time[sel], L, E * I, m, P, 0.0, 15.0, a, n_modes=20)
        w = res.response("q")[sel]
        assert np.max(np.abs(w - w_ref)) < 3e-3 * np.abs(w_ref).max(), a


def test_speed_profile_equals_constant_acceleration_and_braking_stops():
    bridge = BeamBridge(**YY, modes=8, damping_ratio=0.02)
    s = [Sensor("q", "displacement", 10.0)]
    a = Vehicle("half_car", HALF_CAR, speed=20.0, x0=-5.0, acceleration=-4.0)
    b = Vehicle("half_car", HALF_CAR, speed=20.0, x0=-5.0,
                speed_profile=(np.array([0.0, 5.0, 10.0]), np.array([20.0, 0.0, 0.0])))
    ra = Crossing(bridge, [a], s, dt=1e-3, duration=6.0).simulate()
    rb = Crossing(bridge, [b], s, dt=1e-3, duration=6.0).simulate()
    np.testing.assert_allclose(ra.responses, rb.responses, rtol=1e-9, atol=1e-15)
    geo = Crossing(bridge, [a], s, dt=1e-3, duration=6.0).geometry()
    stop = -5.0 + 20.0**2 / (2 * 4.0)                                         # 45 m
    assert geo.x[0, -1, 0] == pytest.approx(stop) and geo.V[0, -1, 0] == 0.0
    with pytest.raises(ValueError, match="stops .* before it has left the bridge"):
        Crossing(BeamBridge(**{**YY, "length": 60.0}, modes=4), [a], s, dt=1e-3)


def test_braking_transfers_load_to_the_front_axle():
    """Steady braking at a = -2 m/s^2 adds m_b h |a| / L to the front axle (pitch moment
    -m_b h a, Eq. 18 with V(t))."""
    h = 1.2
    v = Vehicle("half_car", {**HALF_CAR, "cg_height": h, "c_susp_front": 4e4, "c_susp_rear": 4e4},
                speed=30.0, x0=-400.0, acceleration=-2.0)
    res = Crossing(BeamBridge(**YY, modes=2), [v], [Sensor("q", "displacement", 12.5)], dt=2e-3,
                   duration=14.0).simulate()
    F = res.contact_forces[0]
    late = res.time > 10.0
    transfer = 10000.0 * h * 2.0 / 4.0
    assert F[0, late].mean() == pytest.approx(58860.0 + transfer, rel=2e-3)
    assert F[1, late].mean() == pytest.approx(58860.0 - transfer, rel=2e-3)


def test_each_wheel_lifts_off_on_its_own():
    bridge = BeamBridge(**YY, modes=10, damping_ratio=0.02)
    light = {**HALF_CAR, "body_mass": 800.0, "pitch_inertia": 900.0, "axle_mass_front": 60.0,
             "axle_mass_rear": 60.0, "a_front": 1.2, "a_rear": 1.4, "k_tyre_front": 3e5, "k_tyre_rear": 3e5,
             "c_tyre_front": 100.0, "c_tyre_rear": 100.0, "k_susp_front": 3e4, "k_susp_rear": 3e4,
             "c_susp_front": 2e3, "c_susp_rear": 2e3}
    v = Vehicle("half_car", light, speed=35.0, x0=-10.0)
    res = Crossing(bridge, [v], [Sensor("m", "displacement", 12.5)], iso8608_road(4096e-6, seed=3),
                   dt=5e-4).simulate()
    F = res.contact_forces[0]
    assert F.min() >= 0.0
    air = F == 0.0
    assert air[0].any() and air[1].any()
    assert np.any(air[0] & ~air[1]) and np.any(air[1] & ~air[0])          # independently
    for j in range(2):
        assert np.any(air[j, :-1] & (F[j, 1:] > 0))                        # and each lands again
    # an airborne axle has no tyre force: its acceleration is its suspension force / mass - g
    a_f = res.vehicle_accelerations[0, 2]
    u = res.vehicle_displacements[0]
    v_ = np.gradient(u, res.time, axis=1)
    m = v.matrices()
    susp = -(m.K[0, 2] @ u + m.C[0, 2] @ v_)
    sel = air[0] & np.roll(air[0], 1) & np.roll(air[0], -1)
    np.testing.assert_allclose(a_f[sel], susp[sel] / 60.0 - GRAVITY, atol=0.5)


def test_scenario_with_mixed_models_and_wheel_forces(tmp_path):
    from typer.testing import CliRunner

    from vbident.cli import app
    from vbident.scenario import load_scenario
    p = tmp_path / "mix.toml"
    p.write_text("""
[bridge]
kind = "beam"
length = 25.0
youngs_modulus = 3.5e10
second_moment = 1.3901
mass_per_length = 18358.0
modes = 8
[[vehicles]]
model = "two_axle_3d"
body_mass = 20000.0
speed = 15.0
x0 = -2.0
y = 2.0
label = "truck"
[[vehicles]]
model = "sdof"
mass = 3000.0
stiffness = 8e5
speed = 20.0
x0 = -30.0
[[vehicles]]
model = "quarter_car"
sprung_mass = 400.0
unsprung_mass = 50.0
k_susp = 2e4
k_tyre = 2e5
speed = 12.0
acceleration = 1.0
x0 = -1.0
[[sensors]]
name = "mid"
kind = "displacement"
x = 12.5
[simulation]
dt = 0.002
""")
    built = load_scenario(p)
    assert [v.model for v in built.vehicles] == ["two_axle_3d", "sdof", "quarter_car"]
    assert built.vehicles[0].params["body_mass"] == 20000.0
    assert built.vehicles[0].params["wheel_mass"] == 725.4                       # default kept
    out = tmp_path / "o.csv"
    r = CliRunner().invoke(app, ["simulate", str(p), "-o", str(out), "--wheel-forces"])
    assert r.exit_code == 0, r.output
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["time", "mid", "force_truck.fl", "force_truck.fr", "force_truck.rl", "force_truck.rr",
                      "force_v1.contact", "force_v2.tyre"]
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[0, 2:6], built.vehicles[0].static_wheel_loads(), rtol=1e-9)


def test_wheels_must_be_on_the_deck(tmp_path, monkeypatch):
    from vbident import ScenarioError
    from vbident.scenario import load_scenario
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    p = tmp_path / "s.toml"
    p.write_text('[bridge]\nkind="slab"\nmodes=4\nmesh=[8, 4]\n[[vehicles]]\nmodel="two_axle_3d"\nspeed=10.0\n'
                 'y=7.5\n[[sensors]]\nname="a"\nkind="displacement"\nx=6.0\ny=4.0\n[simulation]\ndt=0.001\n')
    with pytest.raises(ScenarioError, match=r"vehicles\[0\].y: 8.415 is off the deck .* for wheel 'fl'"):
        load_scenario(p)


def test_speed_profile_file_in_a_scenario(tmp_path):
    from vbident import ScenarioError
    from vbident.scenario import load_scenario
    (tmp_path / "v.csv").write_text("time,speed\n0,20\n2,12\n4,12\n")
    base = ('[bridge]\nkind="beam"\nlength=25.0\nyoungs_modulus=2.87e9\nsecond_moment=2.9\nmass_per_length=2303.0\n'
            'modes=4\n[[vehicles]]\nmodel="sdof"\nmass=5000.0\nstiffness=1e6\n{kin}\n'
            '[[sensors]]\nname="m"\nkind="displacement"\nx=12.5\n[simulation]\ndt=0.002\n')
    p = tmp_path / "s.toml"
    p.write_text(base.format(kin='speed_profile="v.csv"'))
    built = load_scenario(p)
    assert built.vehicles[0].speed == 20.0
    geo = built.crossing().geometry()
    t_end = built.crossing().time[-1]
    assert geo.V[0, -1, 0] == pytest.approx(np.interp(t_end, [0, 2, 4], [20, 12, 12]))
    assert geo.x[0, -1, 0] == pytest.approx(25.0, abs=20.0 * 0.002)        # leaves the bridge
    p.write_text(base.format(kin='speed=10.0\nspeed_profile="v.csv"'))
    with pytest.raises(ScenarioError, match="exactly one of 'speed'"):
        load_scenario(p)
    (tmp_path / "w.csv").write_text("t,v\n0,1\n1,1\n")
    p.write_text(base.format(kin='speed_profile="w.csv"'))
    with pytest.raises(ScenarioError, match=r"vehicles\[0\].speed_profile: speed profile .*header must be 'time,speed'"):
        load_scenario(p)
    (tmp_path / "x.csv").write_text("time,speed\n0,20\n0.5,20\n")
    p.write_text(base.format(kin='speed_profile="x.csv"'))
    with pytest.raises(ScenarioError, match="speed profile ends"):
        load_scenario(p)


# ---------------------------------------------------------------------------- one home per rule
def test_one_sign_rule_for_a_vehicle_a_scenario_and_a_batch():
    """VehicleModel.sign_rule is the rule: Vehicle, the scenario's validator (problems) and the
    simulator's batch check say the same about the same parameter."""
    from vbident.vehicles import breaks_sign
    m = MODELS["two_axle_3d"]
    assert [m.sign_rule(n) for n in ("body_mass", "c_susp_front", "cg_shift", "speed", "x0", "y", "acceleration")] \
        == ["> 0", ">= 0", None, "> 0", None, None, None]
    assert breaks_sign("> 0", 0.0) and not breaks_sign(">= 0", 0.0) and breaks_sign(">= 0", [1.0, -1e-9])
    assert breaks_sign("> 0", np.nan) and not breaks_sign(None, -5.0)
    assert m.problems({"body_mass": 0.0}) == ["body_mass: must be > 0, got 0.0"]
    assert m.problems({"c_susp_front": -1.0}) == ["c_susp_front: must be >= 0, got -1.0"]
    assert m.problems({"cg_shift": -1.0}) == []
    with pytest.raises(ValueError, match="c_susp_front: must be >= 0, got -1.0"):
        Vehicle("two_axle_3d", {"c_susp_front": -1.0}, speed=10.0)
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="speed must be > 0"):
            Vehicle("sdof", {"mass": 1.0, "stiffness": 1.0}, speed=bad)
    cr = Crossing(BeamBridge(**YY, modes=2), [Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6}, speed=20.0)],
                  [Sensor("m", "displacement", 12.5)], dt=0.01)
    with pytest.raises(ValueError, match="vehicle 0 parameter 'mass' must be > 0"):
        cr.simulate([[0.0]], names=[(0, "mass")])
    with pytest.raises(ValueError, match="vehicle 0 parameter 'damping' must be >= 0"):
        cr.simulate([[-1.0]], names=[(0, "damping")])
    with pytest.raises(ValueError, match="vehicle 0 parameter 'speed' must be > 0"):
        cr.simulate([[0.0]], names=[(0, "speed")])
    assert np.isfinite(cr.simulate([[-3.0]], names=[(0, "x0")]).responses).all()     # x0: any value


def test_one_speed_profile_rule_with_the_messages_of_each_reader(tmp_path):
    from vbident.errors import DataFileError
    from vbident.scenario import read_speed_profile
    from vbident.vehicles import speed_profile_problem
    assert speed_profile_problem([0.0, 1.0], [1.0, 2.0]) is None
    assert speed_profile_problem([0.0], [1.0])[0] == "pairs"
    assert speed_profile_problem([0.0, np.nan], [1.0, 1.0])[0] == "finite"
    assert speed_profile_problem([0.0, 0.0], [1.0, 1.0])[0] == "increasing"
    assert speed_profile_problem([0.0, 1.0], [1.0, -2.0]) == ("speed", -2.0)
    assert speed_profile_problem([0.5, 1.0], [1.0, 2.0]) == ("start", 0.5)
    sdof = {"mass": 1.0, "stiffness": 1.0}
    num = r"(np\.float64\()?{}\)?"                 # a NumPy scalar's repr, with or without its type
    for (t, v), msg in [(([0.0], [1.0]), r"speed_profile needs at least 2 \(time, speed\) pairs"),
                        (([0.0, np.inf], [1.0, 1.0]), "speed_profile: time and speed must be finite"),
                        (([0.0, 0.0], [1.0, 1.0]), "speed_profile: time must be strictly increasing"),
                        (([0.0, 1.0], [1.0, -2.0]), "speed_profile: speed must be >= 0, got " + num.format("-2\\.0")),
                        (([0.5, 1.0], [1.0, 2.0]), "speed_profile must start at t <= 0, starts at " + num.format("0\\.5"))]:
        with pytest.raises(ValueError) as exc:
            Vehicle("sdof", sdof, speed=1.0, speed_profile=(np.array(t), np.array(v)))
        assert re.fullmatch(msg, str(exc.value)), str(exc.value)
    (tmp_path / "neg.csv").write_text("time,speed\n0,1\n1,-2\n")
    (tmp_path / "late.csv").write_text("time,speed\n0.5,1\n1,2\n")
    with pytest.raises(DataFileError, match="neg.csv': column 'speed' must be >= 0, got " + num.format("-2\\.0") + "$"):
        read_speed_profile(tmp_path / "neg.csv")
    with pytest.raises(DataFileError, match="late.csv': must start at time <= 0, starts at " + num.format("0\\.5") + "$"):
        read_speed_profile(tmp_path / "late.csv")


def test_the_time_to_leave_is_one_rule_for_the_duration_and_the_checks():
    from vbident.interaction import Motion
    from vbident.simulate import time_to_leave
    truck = Vehicle("three_axle_3d", {}, speed=12.0, x0=-3.0, acceleration=0.5)
    bridge = BeamBridge(**YY, modes=2)
    rear = truck.wheel_offsets()[0].min()
    t = time_to_leave(truck, bridge.x_end)
    assert Motion(-3.0, 12.0, 0.5).at(np.array([t]))[0][0] + rear == pytest.approx(bridge.x_end, abs=1e-9)
    assert Crossing(bridge, [truck], [Sensor("m", "displacement", 12.5)], dt=0.01).duration == t
    assert time_to_leave(Vehicle("sdof", {"mass": 1.0, "stiffness": 1.0}, speed=1.0, acceleration=-1.0), 25.0) == np.inf


# ---------------------------------------------------------------------------- axles and masses
@pytest.mark.parametrize("model, params, axles", [
    ("sdof", {"mass": 1.0, "stiffness": 1.0}, [0.0]),
    ("quarter_car", dict(sprung_mass=1.0, unsprung_mass=1.0, k_susp=1.0, k_tyre=1.0), [0.0]),
    ("half_car", HALF_CAR, [0.0, -4.0]),
    ("two_axle_3d", {}, [0.0, -6.25]),
    ("three_axle_3d", {}, [0.0, -5.65, -6.85]),
    ("rigid_truck", {}, [0.0, -1.9, -5.9, -7.25]),
    ("tractor_semitrailer", {}, [0.0, -4.6, -5.9, -15.35, -16.65]),   # pin 5.0 m, trailer axles 10.35 m behind it
])
def test_every_model_knows_its_axles(model, params, axles):
    from vbident.monitor.bwim import vehicle_axles
    v = Vehicle(model, params, speed=10.0)
    np.testing.assert_allclose(v.axles(), axles, atol=1e-9)
    assert v.axle_count == len(axles) == len(v.definition.axles(v.params))
    np.testing.assert_allclose(v.axle_spacings(), -np.diff(axles), atol=1e-9)
    of = v.definition.wheel_axles(v.params)
    assert of.shape == (len(v.definition.wheels),) and set(of) == set(range(len(axles)))
    np.testing.assert_allclose(v.wheel_offsets()[0], np.asarray(axles)[of], atol=1e-9)
    loads = v.static_axle_loads()
    assert loads.sum() == pytest.approx(v.gross_weight(), rel=1e-9)
    spacings, loads_b = vehicle_axles(v)                     # the B-WIM helper is the same thing
    np.testing.assert_array_equal(spacings, v.axle_spacings())
    np.testing.assert_array_equal(loads_b, loads)
    m = v.definition
    assert m.masses and set(m.masses) <= set(m.parameters)
    scaled = {**v.params, **{k: 1.5 * v.params[k] for k in m.masses}}      # the masses make the weight
    assert m.gross_weight(scaled) == pytest.approx(1.5 * v.gross_weight(), rel=1e-12)


def test_the_three_axle_geometry_is_solved_on_first_use_not_at_import():
    import subprocess
    import sys
    code = ("import vbident.vehicles as v\n"
            "assert v._tandem_geometry.cache_info().currsize == 0, 'solved at import'\n"
            "names = v.MODEL_NAMES; assert 'three_axle_3d' in v.MODELS and 'three_axle_3d' in names\n"
            "assert v._tandem_geometry.cache_info().currsize == 0, 'solved by a membership test'\n"
            "p = v.MODELS['three_axle_3d'].parameters\n"
            "assert v._tandem_geometry.cache_info().currsize == 1\n"
            "print(repr(p['a_front']), repr(p['a_rear']))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    a_front, a_rear = (float(x) for x in out.stdout.split())
    assert a_front + a_rear == pytest.approx(6.25, abs=1e-12)
    loads = Vehicle("three_axle_3d", {}, speed=1.0).static_wheel_loads()
    assert loads[:2].sum() / loads.sum() == pytest.approx(80.0 / 271.2, abs=1e-10)    # Section 5.2's split
    assert MODELS["three_axle_3d"] is MODELS["three_axle_3d"]                       # built once
    assert list(MODELS)[:5] == ["sdof", "quarter_car", "half_car", "two_axle_3d", "three_axle_3d"]
