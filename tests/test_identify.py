"""Identification (paper Section 3): recovery of known parameters from synthetic data on the
paper's slab bridge, uncertainty consistent with the actual errors, several vehicles, the
full-scale truck, reproducibility, and the command line."""

import json

import numpy as np
import pytest

from vbident import Crossing, Sensor, Vehicle, add_noise, iso8608_road
from vbident.bridge import fe
from vbident.identify import Parameter, Settings, identify

SDOF = {"mass": 5000.0, "stiffness": 1.0e6, "damping": 500.0}
S5 = [Sensor("S5_d", "displacement", 6.0, 4.0), Sensor("S5_a", "acceleration", 6.0, 4.0),
      Sensor("S5_e", "strain", 6.0, 4.0)]


@pytest.fixture(scope="module")
def slab(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("VBIDENT_CACHE_DIR", str(tmp_path_factory.mktemp("fe-cache")))
    yield fe.slab_bridge(fe.SlabModel())          # the paper's: 210 GPa, 50 modes
    mp.undo()


def paper_parameters(vehicle: int, true: dict):
    """Bounds 0.1x-10x of the true values, initial values one third of them (Section 3)."""
    return [Parameter(vehicle, n, 0.1 * v, 10 * v, initial=v / 3, true=v) for n, v in true.items()]


def sdof_crossing(slab, **kw):
    car = Vehicle("sdof", SDOF, speed=kw.pop("speed", 10.0), y=kw.pop("y", 2.0))
    return Crossing(slab, [car], S5, iso8608_road(64e-6, seed=1), dt=1e-3, **kw)


@pytest.mark.parametrize("channel", ["S5_d", "S5_a", "S5_e"])
def test_noise_free_sdof_is_recovered_from_each_response(slab, channel):
    cr = sdof_crossing(slab)
    k = [s.name for s in S5].index(channel)
    measured = cr.simulate().responses[0, [k]]
    res = identify(cr, paper_parameters(0, SDOF), [channel], measured, Settings(seed=1))
    err = {p.name: p.error_pct for p in res.parameters}
    assert err["mass"] < 0.1 and err["stiffness"] < 0.1 and err["damping"] < 5.0, err
    # achieved: round-off level (the data are the model's own): 1e-6 %
    assert max(err.values()) < 1e-4, err
    assert res.gross_weight[0]["error_pct"] < 1e-4


def test_noisy_sdof_within_5_percent_and_std_consistent_with_errors(slab):
    cr = sdof_crossing(slab)
    clean = cr.simulate().responses[0, [0]]                      # S5 displacement, Table 10
    z, errs, rel_std = [], [], []
    for seed in range(6):
        res = identify(cr, paper_parameters(0, SDOF), ["S5_d"], add_noise(clean, 0.05, seed=seed),
                       Settings(seed=1, stages=2))
        for p in res.parameters[:2]:                             # mass and stiffness
            errs.append(p.error_pct)
            z.append((p.value - p.true) / p.std)
        rel_std.append([p.relative_std for p in res.parameters])
    assert max(errs) < 5.0, errs
    # the standard deviations describe the scatter: RMS of the standardised errors near 1
    rms_z = float(np.sqrt(np.mean(np.square(z))))
    assert 0.4 < rms_z < 2.5, (rms_z, z)
    # damping is the least identifiable (Section 4.8): its relative std dwarfs the mass's
    rel_std = np.array(rel_std)
    assert np.all(rel_std[:, 2] > 10 * rel_std[:, 0])


def test_two_and_three_vehicles_are_identified_together(slab):
    sensors = ["S5_d", "S5_a"]
    # Table 6: two vehicles on R1, 4 m apart; Table 7: two side by side on R1 and R4, a third
    # 4 m ahead on R1
    layouts = {
        "two": [dict(x0=0.0, y=1.0), dict(x0=-4.0, y=1.0)],
        "three": [dict(x0=-4.0, y=1.0), dict(x0=-4.0, y=6.0), dict(x0=0.0, y=1.0)],
    }
    for name, layout in layouts.items():
        cars = [Vehicle("sdof", SDOF, speed=10.0, **kw) for kw in layout]
        cr = Crossing(slab, cars, S5, iso8608_road(64e-6, seed=1), dt=1e-3)
        measured = cr.simulate().responses[0, :2]
        params = [p for i in range(len(cars)) for p in paper_parameters(i, SDOF)]
        res = identify(cr, params, sensors, measured, Settings(seed=2, population=60, generations=60))
        err = np.array([p.error_pct for p in res.parameters]).reshape(len(cars), 3)
        assert np.all(err[:, :2] < 0.1) and np.all(err[:, 2] < 5.0), (name, err)


def test_full_scale_truck_ten_parameters(slab):
    """Table 8: the full-scale two-axle truck at 10 m/s, responses at S5 (acceleration)."""
    truck = Vehicle("two_axle_3d", {}, speed=10.0, y=2.0)
    names = ["body_mass", "pitch_inertia", "roll_inertia", "wheel_mass", "k_susp_front", "k_susp_rear",
             "c_susp_front", "c_susp_rear", "k_tyre_front", "k_tyre_rear"]
    cr = Crossing(slab, [truck], S5, iso8608_road(64e-6, seed=1), dt=1e-3)
    measured = cr.simulate().responses[0, [1]]
    # one start of this search can stop in a wrong basin (seed 1: J = 0.06, truck 10-900 % off);
    # noise-free data have J = 0 at the answer, so a start reaching 1e-20 ends the restarts
    res = identify(cr, paper_parameters(0, {n: truck.params[n] for n in names}), ["S5_a"], measured,
                   Settings(optimizer="de", seed=1, population=60, generations=60, stages=3,
                            restarts=3, target=1e-20))
    err = {p.name: p.error_pct for p in res.parameters}
    assert max(err.values()) < 2.0, err                      # paper: up to 1.43 %


def test_same_seed_same_result(slab):
    cr = sdof_crossing(slab)
    measured = add_noise(cr.simulate().responses[0, [0]], 0.02, seed=5)
    a = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, Settings(seed=3, polish=False, stages=1))
    b = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, Settings(seed=3, polish=False, stages=1))
    c = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, Settings(seed=4, polish=False, stages=1))
    assert [p.value for p in a.parameters] == [p.value for p in b.parameters]
    assert a.history.best == b.history.best
    assert [p.value for p in a.parameters] != [p.value for p in c.parameters]


def _scripted_starts(monkeypatch, script):
    """Replace the global search by one that returns start k's (z, objective) = script[k]
    (seeds seed + 7919 k, from the default seed 1); returns the list of seeds it was asked for."""
    import vbident.identify as ident
    by_seed = {1 + 7919 * k: zf for k, zf in enumerate(script)}
    seen = []

    def fake_search(problem, settings, z0, trace, progress=None):
        seen.append(settings.seed)
        z, f = by_seed[settings.seed]
        return np.full(z0.size, z), f

    monkeypatch.setattr(ident, "global_search", fake_search)
    return seen


def test_restarts_keep_the_best_start_and_stop_when_it_is_found_twice(slab, monkeypatch):
    """The restart logic on scripted starts: objectives 0.5, 0.1, 0.3, 0.1 -> the 0.1 start's
    parameters, and no fifth start (the best was found twice)."""
    cr = sdof_crossing(slab)
    measured = cr.simulate().responses[0, [0]]
    seen = _scripted_starts(monkeypatch, [(0.2, 0.5), (0.4, 0.1), (0.6, 0.3), (0.41, 0.1)])
    res = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, Settings(polish=False, restarts=6))
    assert seen == [1, 1 + 7919, 1 + 2 * 7919, 1 + 3 * 7919]
    assert res.starts == (0.5, 0.1, 0.3, 0.1) and res.objective == 0.1
    assert res.parameters[0].value == pytest.approx(paper_parameters(0, SDOF)[0].to_value(0.4))
    assert res.to_dict()["starts"] == [0.5, 0.1, 0.3, 0.1]
    with pytest.raises(ValueError, match="restarts must be >= 1"):
        Settings(restarts=0)


def test_two_starts_agreeing_above_a_target_do_not_end_the_restarts(slab, monkeypatch):
    """With a target, a basin found twice above it is a local minimum found twice: scripted
    objectives 0.5, 0.1, 0.1, 1e-6 with target 1e-5 run four starts and keep the fourth (without
    a target the same script stops at the third, the best found twice)."""
    cr = sdof_crossing(slab)
    measured = cr.simulate().responses[0, [0]]
    seen = _scripted_starts(monkeypatch, [(0.2, 0.5), (0.4, 0.1), (0.41, 0.1), (0.6, 1e-6), (0.7, 0.3)])
    res = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, Settings(polish=False, restarts=6, target=1e-5))
    assert res.starts == (0.5, 0.1, 0.1, 1e-6) and res.objective == 1e-6
    assert res.parameters[0].value == pytest.approx(paper_parameters(0, SDOF)[0].to_value(0.6))
    seen.clear()
    res = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, Settings(polish=False, restarts=6))
    assert res.starts == (0.5, 0.1, 0.1) and len(seen) == 3


def test_restarts_on_a_real_problem_agree_and_are_reproducible(slab):
    cr = sdof_crossing(slab)
    measured = add_noise(cr.simulate().responses[0, [0]], 0.02, seed=5)
    st = Settings(seed=3, stages=1, generations=10, population=12, restarts=4)
    a = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, st)
    b = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, st)
    assert len(a.starts) == 2 and abs(a.starts[1] - a.starts[0]) <= 1e-3 * min(a.starts)   # same basin twice
    assert a.starts == b.starts and [p.value for p in a.parameters] == [p.value for p in b.parameters]
    one = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, Settings(seed=3, stages=1, generations=10,
                                                                            population=12))
    assert a.objective <= one.objective and one.starts == (one.objective,)


def test_noise_objective_estimates_the_records_noise(slab):
    """Third differences of a displacement record sampled at 1 kHz see its white noise: the
    estimate is within 5 % of J = S eta^2 (S channels of noise eta x RMS), and without noise
    below 1 % of what 2 % noise gives."""
    from vbident.identify import IdentificationProblem
    cr = sdof_crossing(slab)
    clean = cr.simulate().responses[0, [0, 2]]                        # displacement and strain
    params = paper_parameters(0, SDOF)
    assert IdentificationProblem(cr, params, ["S5_d", "S5_e"], clean).noise_objective() < 0.01 * 2 * 0.02**2
    for eta in (0.02, 0.05):
        noisy = add_noise(clean, eta, seed=3)
        J = IdentificationProblem(cr, params, ["S5_d", "S5_e"], noisy).noise_objective()
        assert J == pytest.approx(2 * eta**2, rel=0.05)


def test_local_start_polishes_the_initial_values_without_a_global_search(slab, monkeypatch):
    """local_start: the first start is only the polish of the initial values (no global
    search); the global starts after it take the seeds they have without it."""
    import vbident.identify as ident
    cr = sdof_crossing(slab)
    measured = add_noise(cr.simulate().responses[0, [0]], 0.02, seed=5)
    near = [Parameter(0, n, 0.1 * v, 10 * v, initial=1.1 * v, true=v) for n, v in SDOF.items()]
    res = identify(cr, near, ["S5_d"], measured, Settings(seed=1, local_start=True))
    assert set(res.history.phase) == {"polish"} and len(res.starts) == 1
    assert res.evaluations < 200 and max(p.error_pct for p in res.parameters[:2]) < 1.0
    seen = []
    real = ident.global_search

    def spy(problem, settings, z0, trace, progress=None):
        seen.append(settings.seed)
        return real(problem, settings, z0, trace, progress)

    monkeypatch.setattr(ident, "global_search", spy)
    st = Settings(seed=1, local_start=True, restarts=3, stages=1, generations=5, population=8)
    res = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, st)
    assert res.history.phase[0] == "polish" and seen[:1] == [1] and 2 <= len(res.starts) <= 3
    with pytest.raises(ValueError, match="local_start needs polish"):
        Settings(local_start=True, polish=False)


def test_noise_target_stops_the_search_at_the_records_noise(slab):
    """noise_target: the starts stop once the objective reaches that multiple of the records'
    noise objective. Here the global search itself reaches it and is not polished, so the answer
    is close to the full search's, not equal (mass 0.6 %, 6.6 std, off: 10 % above the noise of
    n = 1201 samples leaves room for several standard deviations)."""
    from vbident.identify import IdentificationProblem
    cr = sdof_crossing(slab)
    measured = add_noise(cr.simulate().responses[0, [0]], 0.03, seed=2)
    Jn = IdentificationProblem(cr, paper_parameters(0, SDOF), ["S5_d"], measured).noise_objective()
    st = Settings(seed=1, stages=3, restarts=4)
    full = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, st)
    cut = identify(cr, paper_parameters(0, SDOF), ["S5_d"], measured, Settings(seed=1, stages=3, restarts=4,
                                                                              noise_target=1.1))
    assert full.objective <= 1.1 * Jn                                 # the noise level is reachable
    assert cut.objective <= 1.1 * Jn and len(cut.starts) == 1 and cut.evaluations < full.evaluations / 2
    for a, b in zip(cut.parameters[:2], full.parameters[:2]):         # mass and stiffness
        assert abs(a.value / b.value - 1) < 0.02 and a.error_pct < 2.0
    with pytest.raises(ValueError, match="noise_target must be >= 0"):
        Settings(noise_target=-1.0)
    with pytest.raises(ValueError, match="noise_target is not available with continuation"):
        Settings(noise_target=1.1, continuation=(5.0,))


def test_polish_tolerance_ends_the_round_off_tail_on_noisy_records(slab):
    """polish_tolerance: the polish stops when an accepted step lowers the objective by less than
    that fraction of it. On a noisy record the optimum sits at the noise level, and a tolerance
    of 1e-8 ends the polish with fewer simulations than round-off (1e-14), at the same optimum
    to a small fraction of a standard deviation (sqrt(1e-8 n) ~ 0.3 % of one for n = 1201)."""
    cr = sdof_crossing(slab)
    measured = add_noise(cr.simulate().responses[0, [0]], 0.03, seed=2)
    start = [Parameter(0, n, 0.5 * v, 2 * v, initial=0.8 * v, true=v) for n, v in SDOF.items()]
    runs = {tol: identify(cr, start, ["S5_d"], measured, Settings(seed=1, local_start=True, polish_tolerance=tol))
            for tol in (1e-14, 1e-8)}
    tight, loose = runs[1e-14], runs[1e-8]
    assert loose.settings.polish_tolerance == 1e-8                    # recorded
    assert loose.evaluations < tight.evaluations, (loose.evaluations, tight.evaluations)
    assert loose.objective <= tight.objective * (1 + 1e-6)
    for a, b in zip(loose.parameters, tight.parameters):
        assert abs(a.value - b.value) < 0.05 * b.std, (a.name, a.value, b.value, b.std)
    for bad in (0.0, 1.0, float("nan")):
        with pytest.raises(ValueError, match="polish_tolerance must be in"):
            Settings(polish_tolerance=bad)


class _Valley:
    """A curved valley, r = (100 (z1 - g(z0)), c + d (1 - z0)) with g = 0.5 + 0.3 sin 6 z0,
    whose floor J = (c + d (1 - z0))^2 falls slowly along z0; the polish follows the curve in
    short steps (scipy's trust region)."""

    def __init__(self, c, d):
        self.c, self.d, self.evaluations = c, d, 0

    def values_of(self, z):
        return np.atleast_2d(z)

    def residuals(self, Z):
        self.evaluations += len(Z)
        g = 0.5 + 0.3 * np.sin(6 * Z[:, 0])
        return np.column_stack([100 * (Z[:, 1] - g), self.c + self.d * (1 - Z[:, 0])])


def test_polish_stall_ends_a_crawl_far_above_the_target_and_nothing_else():
    """polish_stall: with a target, a polish whose objective falls by less than 1e-4 of itself
    over ``polish_stall`` iterations while it is still 1e3x above the target and above 1 % of
    where the polish began stops (the paper's truck from acceleration, seed 3, crawled 400
    iterations so along a wrong basin's floor at J = 0.05985, from 0.0748). Without a target,
    with the rule off, with a floor that falls faster, after the polish took the objective down
    by more than 100x, and on a valley that leads to the target, the polish goes on as before."""
    from vbident.identify.optimize import STALL_DECREASE, Trace, polish, stalled

    def run(c, d, z1=0.6, **kw):
        trace = Trace()
        z, f = polish(_Valley(c, d), Settings(**kw), np.array([0.05, z1]), trace)
        return len(trace.best), z, f

    n, z, f = run(0.2, 1e-6, target=1e-20)                 # the floor: -2e-7 relative per iteration
    assert 10 < n <= 20, n                                  # the window and a few steps to reach the floor
    assert z[0] < 0.1 and f == pytest.approx(0.04, rel=1e-4)
    for kw in ({"target": 0.0}, {"target": 1e-20, "polish_stall": 0}):
        assert run(0.2, 1e-6, **kw)[0] == 400               # walks on to polish_iterations
    assert run(0.2, 1e-2, target=1e-20)[0] == 400           # falling faster than the threshold
    assert run(0.2, 1e-6, z1=0.1, target=1e-20)[0] == 400   # from J = 2,400: the floor is < 1 % of the start
    n, z, f = run(0.0, 1.0, target=1e-20)                   # the valley leads to J = 0: reached
    assert f <= 1e-20 and z[0] == pytest.approx(1.0) and n > 30, (n, z, f)
    # the rule itself: the window's decrease, the factor above the target
    assert stalled([1.0] * 11, Settings(target=1e-6)) and not stalled([1.0] * 10, Settings(target=1e-6))
    assert not stalled([200.0] + [1.0] * 10, Settings(target=1e-6))   # 0.5 % of the polish's start
    assert not stalled([1.0] * 11, Settings(target=2e-3))   # within 1e3x the target: the polish goes on
    assert not stalled([1.0] + [1.0 - 2 * STALL_DECREASE] * 10, Settings(target=1e-6))
    assert Settings(polish_stall=3).polish_stall == 3
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="polish_stall must be a whole number"):
            Settings(polish_stall=bad)


def test_log_space_rule_and_transform():
    p = Parameter(0, "mass", 500.0, 50000.0)
    assert p.log                                             # two decades: log space
    assert p.to_value(0.5) == pytest.approx(5000.0)          # the geometric middle
    assert p.to_z(p.to_value(0.3)) == pytest.approx(0.3)
    q = Parameter(0, "speed", 8.0, 12.0)
    assert not q.log and q.to_value(0.5) == pytest.approx(10.0)
    with pytest.raises(ValueError, match="lower < upper"):
        Parameter(0, "mass", 10.0, 1.0)


def _write_identify_scenario(tmp_path, slab_cache):
    from importlib import resources
    text = (resources.files("vbident") / "examples" / "paper_identify.toml").read_text()
    p = tmp_path / "case.toml"
    p.write_text(text.replace('sensors = ["S5_d", "S5_a", "S5_e"]', 'sensors = ["S5_d", "S5_e"]')
                 .replace('seed = 1\n\n[[identify.parameters]]', 'seed = 1\nstages = 2\n\n[[identify.parameters]]'))
    return p


def test_identify_command_end_to_end(slab, tmp_path):
    from typer.testing import CliRunner

    from vbident.cli import app
    scen = _write_identify_scenario(tmp_path, slab)
    meas = tmp_path / "measured.csv"
    run = CliRunner()
    r = run.invoke(app, ["simulate", str(scen), "-o", str(meas), "--noise", "0.01", "--seed", "2"])
    assert r.exit_code == 0, r.output
    out, png = tmp_path / "result.json", tmp_path / "fit.png"
    r = run.invoke(app, ["identify", str(scen), "--measured", str(meas), "-o", str(out), "--plot", str(png)])
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    assert {"parameters", "objective", "evaluations", "elapsed_s", "optimizer", "gross_vehicle_weight"} <= set(data)
    assert data["optimizer"]["name"] == "de" and data["optimizer"]["seed"] == 1
    mass = next(p for p in data["parameters"] if p["name"] == "mass")
    assert {"vehicle", "value", "lower", "upper", "std", "true", "error_pct"} <= set(mass)
    assert mass["error_pct"] < 1.0 and mass["std"] > 0
    assert "error % (Eq. 28)" in r.output and "gross vehicle weight" in r.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a measured file without the channel: exit 2, one message naming the column
    bad = tmp_path / "bad.csv"
    bad.write_text("time,S5_d\n0,0.0\n0.5,-1e-4\n2,0.0\n")
    r = run.invoke(app, ["identify", str(scen), "--measured", str(bad), "-o", str(out)])
    assert r.exit_code == 2 and "S5_e" in r.output and "Traceback" not in r.output


def test_sensitivity_command(slab, tmp_path):
    from typer.testing import CliRunner

    from vbident.cli import app
    scen = _write_identify_scenario(tmp_path, slab)
    r = CliRunner().invoke(app, ["sensitivity", str(scen), "-o", str(tmp_path / "s.png")])
    assert r.exit_code == 0, r.output
    assert "damping" in r.output and (tmp_path / "s.png").stat().st_size > 10000


def test_crossing_kinematics_are_identified_with_the_vehicle():
    """Speed and arrival (x0) identified together with M and K: real crossings seldom come with
    exact values for them."""
    from vbident import BeamBridge
    bridge = BeamBridge(12.0, 2.1e11, 0.018, 5520.0, modes=8, damping_ratio=0.02, bottom_fibre=0.15)
    car = Vehicle("sdof", SDOF, speed=10.0, x0=-0.6)
    s = [Sensor("d", "displacement", 6.0), Sensor("e", "strain", 4.0)]
    cr = Crossing(bridge, [car], s, iso8608_road(64e-6, seed=1), dt=1e-3, duration=1.5)
    measured = cr.simulate().responses[0]
    params = paper_parameters(0, {"mass": 5000.0, "stiffness": 1e6}) + [
        Parameter(0, "speed", 8.0, 12.0, initial=9.0, true=10.0),
        Parameter(0, "x0", -2.0, 1.0, initial=0.0, true=-0.6)]
    res = identify(cr, params, ["d", "e"], measured, Settings(seed=1, population=30, generations=30, stages=2))
    got = {p.name: p for p in res.parameters}
    assert got["mass"].error_pct < 0.1 and got["stiffness"].error_pct < 0.1
    assert got["speed"].value == pytest.approx(10.0, abs=1e-4)
    assert got["x0"].value == pytest.approx(-0.6, abs=1e-4)


def test_jacobian_differences_backwards_where_a_forward_step_is_invalid():
    """Residuals r = (z0^2, 3 z1) that are invalid (inf, as a failed simulation) for z0 > 0.5:
    at z0 = 0.5 the forward step fails, the backward one gives the derivative."""
    from vbident.identify.optimize import jacobian

    class P:
        def values_of(self, z):
            return np.atleast_2d(z)

        def residuals(self, v):
            r = np.stack([v[:, 0] ** 2, 3 * v[:, 1]], axis=1)
            r[v[:, 0] > 0.5] = np.inf
            return r

    r, J = jacobian(P(), np.array([0.5, 0.2]))
    np.testing.assert_allclose(r, [0.25, 0.6])
    np.testing.assert_allclose(J, [[1.0, 0.0], [0.0, 3.0]], atol=1e-5)
