"""Frequency continuation and band-limited fits (identify: ``continuation``, ``lowpass``): the
band filter against closed forms, the noise variance in a band, the settings' checks."""

import numpy as np
import pytest

from tests.test_posterior import LinearCrossing
from vbident.identify import Parameter, Settings, identify
from vbident.identify.problem import IdentificationProblem

FS = 1000.0


def two_tone(n=2000):
    t = np.arange(n) / FS
    return t, np.sin(2 * np.pi * 2.0 * t), 0.5 * np.sin(2 * np.pi * 80.0 * t)


def test_band_keeps_what_is_below_the_cutoff_and_removes_what_is_above():
    t, low, high = two_tone()
    X = np.column_stack([low, high])
    cr = LinearCrossing(X)
    params = [Parameter(0, "a", -5.0, 5.0), Parameter(0, "b", -5.0, 5.0)]
    problem = IdentificationProblem(cr, params, ["y"], (low + high)[None])
    problem.band = 10.0
    # away from the ends, the filtered target is the 2 Hz tone (zero phase: no delay)
    inner = slice(200, -200)
    assert np.max(np.abs(problem._target[0, inner] - low[inner])) < 2e-3
    # a simulation with the right 2 Hz part and any 80 Hz part fits in the band...
    r = problem.residuals(np.array([[1.0, 0.0], [1.0, 3.0], [0.5, 0.0]]))
    J = np.sum(r * r, axis=1)
    assert J[0] < 1e-3 and J[1] < 1e-3 and J[2] > 0.2           # (filtfilt end transients: ~1e-4)
    # ...and not in the full band; the normalisation is the filtered channel's norm
    assert problem._scale[0] == pytest.approx(np.linalg.norm(low), rel=1e-2)
    problem.band = None
    J = problem.objective(np.array([[1.0, 0.0], [1.0, 3.0]]))
    # closed form: ||b_err high||^2 / ||low + high||^2 with mean squares 1/2, 1/8
    assert J[0] == pytest.approx(0.125 / 0.625, rel=1e-3) and J[1] == pytest.approx(0.5 / 0.625, rel=1e-3)
    assert problem.effective_residuals == t.size
    problem.band = 10.0
    assert problem.effective_residuals == pytest.approx(t.size * 2 * 10.0 / FS)


def test_cutoff_at_or_above_nyquist_is_refused():
    t, low, high = two_tone()
    problem = IdentificationProblem(LinearCrossing(np.column_stack([low, high])),
                                    [Parameter(0, "a", -5.0, 5.0), Parameter(0, "b", -5.0, 5.0)], ["y"], low[None])
    with pytest.raises(ValueError, match="Nyquist frequency 500 Hz"):
        problem.band = 500.0


def test_std_in_a_band_is_the_full_band_std():
    """White noise on a signal below the cutoff: the band-limited fit's std equals the full-band
    one when the noise variance is estimated with the band's share of the samples
    (n_eff = n 2 f_c / f_s); the naive n would make it sqrt(2 f_c / f_s) = 0.32x too small."""
    t = np.arange(3000) / FS
    X = np.column_stack([np.sin(2 * np.pi * 1.0 * t), 1 - np.cos(2 * np.pi * 0.5 * t)])
    ratios = []
    for seed in range(4):
        y = X @ np.array([2.0, 1.0]) + 0.05 * np.random.default_rng(seed).standard_normal(t.size)
        params = [Parameter(0, "a", -10.0, 10.0), Parameter(0, "b", -10.0, 10.0)]
        s = Settings(population=20, generations=15, stages=1)
        full = identify(LinearCrossing(X), params, ["y"], y[None], s)
        band = identify(LinearCrossing(X), params, ["y"], y[None], Settings(population=20, generations=15, stages=1,
                                                                            lowpass=50.0))
        ratios += [b.std / f.std for b, f in zip(band.parameters, full.parameters)]
        assert band.settings.lowpass == 50.0
    assert 0.8 < np.mean(ratios) < 1.25, ratios


@pytest.mark.parametrize("kw, match", [
    (dict(continuation=(5.0, 4.0)), "ascending"),
    (dict(continuation=(0.0, 4.0)), "positive"),
    (dict(continuation=(4.0, 8.0), lowpass=6.0), "below lowpass"),
    (dict(continuation=(4.0,), polish=False), "polish"),
    (dict(lowpass=-1.0), "lowpass"),
])
def test_bad_continuation_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        Settings(**kw)


def test_continuation_runs_every_band_and_ends_on_the_full_record():
    t, low, high = two_tone()
    X = np.column_stack([low, high])
    y = X @ np.array([1.5, -2.0])
    params = [Parameter(0, "a", -5.0, 5.0, true=1.5), Parameter(0, "b", -5.0, 5.0, true=-2.0)]
    res = identify(LinearCrossing(X), params, ["y"], y[None],
                   Settings(population=16, generations=10, stages=1, continuation=(5.0, 20.0)))
    phases = set(res.history.phase)
    assert {"global", "polish 5 Hz", "polish 20 Hz", "polish"} <= phases
    # the 80 Hz part is invisible in the bands and found on the full record
    assert res.objective < 1e-20 and abs(res.value(0, "b") + 2.0) < 1e-8


@pytest.mark.parametrize("extra, parts", [
    ("continuation = [8.0, 4.0]", ["identify", "continuation", "ascending", "[8.0, 4.0]"]),
    ("continuation = [4.0, 8.0]\nlowpass = 6.0", ["identify", "below lowpass = 6 Hz"]),
    ("lowpass = -3.0", ["identify.lowpass", "-3.0"]),
    ("posterior_steps = 3", ["identify.posterior_steps", "3"]),
])
def test_scenario_keys_are_checked(tmp_path, extra, parts):
    """[identify] continuation, lowpass and posterior_* : a bad value is one message naming
    the key and the value."""
    from importlib import resources

    from vbident.errors import ScenarioError
    from vbident.scenario import load_scenario
    text = (resources.files("vbident") / "examples" / "paper_identify.toml").read_text()
    path = tmp_path / "case.toml"
    path.write_text(text.replace("[identify]\n", f"[identify]\n{extra}\n").replace("modes = 50", "modes = 4"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    for part in parts:
        assert part in str(info.value), str(info.value)


def test_truck_from_deflection_on_finer_data_needs_the_continuation(tmp_path_factory):
    """Table 8's truck from the S5 deflection alone, on data from a finer computation (the
    slab's first 20 modes, 8 substeps per 1 ms step: 4.1e-4 from vbident's own 1 ms run, so
    nothing cancels), identified at 1 ms from the paper's initial values. Without the
    continuation the search stops in a local minimum (J = 1.2e-3, errors up to 520 %); with
    the 4-25 Hz ladder nine parameters come out within 0.1 %. The roll inertia is not in the
    deflection (J moves by ~1e-10 over its whole range)."""
    from vbident import Crossing, Sensor, Vehicle, iso8608_road
    from vbident.bridge import fe
    from vbident.road import roughness_of_class
    from vbident.studies.paper import CONTINUATION, TRUCK_PARAMS

    mp = pytest.MonkeyPatch()
    mp.setenv("VBIDENT_CACHE_DIR", str(tmp_path_factory.mktemp("fe-cache")))
    slab = fe.slab_bridge(fe.SlabModel()).truncated(20)
    mp.undo()
    truck = Vehicle("two_axle_3d", {}, speed=10.0, y=2.0)
    road = iso8608_road(roughness_of_class("good"), seed=1)
    sensors = [Sensor("S5_d", "displacement", 6.0, 4.0)]
    data = Crossing(slab, [truck], sensors, road, dt=1e-3, substeps=8).simulate().responses[0]
    crossing = Crossing(slab, [truck], sensors, road, dt=1e-3)
    own = crossing.simulate().responses[0]
    assert 1e-4 < np.linalg.norm(own - data) / np.linalg.norm(data) < 1e-3
    params = [Parameter(0, n, 0.1 * truck.value(n), 10 * truck.value(n), initial=truck.value(n) / 3,
                        true=truck.value(n)) for n in TRUCK_PARAMS]
    plain = identify(crossing, params, ["S5_d"], data, Settings(seed=1))
    assert plain.objective > 1e-4 and max(p.error_pct for p in plain.parameters) > 50
    res = identify(crossing, params, ["S5_d"], data, Settings(seed=1, continuation=CONTINUATION))
    assert res.objective < 1e-8
    nine = {p.name: p.error_pct for p in res.parameters if p.name != "roll_inertia"}
    assert max(nine.values()) < 0.1, nine
    # the roll inertia: doubling it moves the deflection by less than the discretisation
    # difference the fit has to live with, so the data cannot carry it (identified 97 % off).
    # Its Jacobian std (7 %) does not flag that: the residual is model error, not white noise
    # (docs/identification.md)
    doubled = crossing.simulate(np.array([[2 * truck.value("roll_inertia")]]), names=[(0, "roll_inertia")],
                                record_states=False).responses[0]
    assert np.linalg.norm(doubled - own) / np.linalg.norm(own) < np.linalg.norm(own - data) / np.linalg.norm(data)


def test_infinite_spread_is_a_latin_hypercube_over_the_box():
    from vbident.identify.optimize import _population_around
    centre = np.array([0.2, 0.7, 0.5])
    pop = _population_around(np.random.default_rng(3), centre, np.inf, 40)
    assert pop.shape == (40, 3) and np.array_equal(pop[0], centre)
    assert np.all((pop >= 0) & (pop <= 1))
    # one point per 1/40 stratum in every coordinate (the centre replaced one of them)
    for j in range(3):
        assert len(set(np.floor(pop[1:, j] * 40).astype(int))) == 39
    same = _population_around(np.random.default_rng(3), centre, np.inf, 40)
    assert np.array_equal(pop, same)
