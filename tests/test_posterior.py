"""Posterior sampling (identify/posterior.py): the sampler against the closed-form posterior of
a linear Gaussian problem, a two-basin problem it must flag, reproducibility, the result's
intervals, and the command line (--posterior, interval95, corner plot)."""

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pytest

from vbident.identify import Parameter, PosteriorSettings, Settings, identify
from vbident.identify.posterior import NOISE_FLOOR, sample_posterior
from vbident.identify.problem import IdentificationProblem


@dataclass
class _Sensor:
    name: str


@dataclass
class _Result:
    responses: np.ndarray


class LinearCrossing:
    """A stand-in crossing whose one response is linear in the parameters, y = X theta: the
    posterior under a flat prior is Gaussian, N(theta_hat, s^2 (X^T X)^-1), in closed form."""

    def __init__(self, X, square=False):
        self.X = X
        self.square = square
        self.time = np.arange(X.shape[0]) * 1e-3
        self.sensors = [_Sensor("y")]
        self.vehicles = []                      # no gross weight to report

    def simulate(self, values, names=None, record_states=False, strict=False, sensors=None):
        v = np.atleast_2d(values)
        if self.square:                         # y = X theta^2: theta and -theta fit alike
            v = v ** 2
        return _Result((v @ self.X.T)[:, None, :])


def linear_problem(seed=0, n=200, noise=0.05):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n)
    X = np.column_stack([np.sin(2 * np.pi * t), np.sin(2 * np.pi * t) + 0.3 * t])   # correlated columns
    theta = np.array([2.0, 1.0])
    y = X @ theta
    y_meas = y + noise * np.linalg.norm(y) / np.sqrt(n) * rng.standard_normal(n)
    cr = LinearCrossing(X)
    params = [Parameter(0, "a", -10.0, 10.0, true=2.0), Parameter(0, "b", -10.0, 10.0, true=1.0)]
    return cr, params, y_meas[None, :], X


def test_linear_gaussian_posterior_matches_the_closed_form():
    cr, params, y, X = linear_problem()
    res = identify(cr, params, ["y"], y, Settings(population=20, generations=20, stages=1),
                   posterior=PosteriorSettings(steps=1500, walkers=32, seed=3))
    # closed form in the normalised residuals r = (X theta - y) / ||y||
    A = X / np.linalg.norm(y)
    theta_hat = np.linalg.lstsq(X, y[0], rcond=None)[0]
    r = A @ theta_hat - y[0] / np.linalg.norm(y)
    s2 = r @ r / (X.shape[0] - 2)
    cov = s2 * np.linalg.inv(A.T @ A)
    sd = np.sqrt(np.diag(cov))
    post = res.posterior
    assert post.converged and not post.multimodal and 0.2 < post.acceptance_fraction < 0.9
    assert np.allclose([p.value for p in res.parameters], theta_hat, rtol=1e-6)
    for i, p in enumerate(res.parameters):
        assert abs(p.posterior_mean - theta_hat[i]) < 0.1 * sd[i]
        assert p.posterior_std == pytest.approx(sd[i], rel=0.08)
        assert p.std == pytest.approx(sd[i], rel=1e-4)                # the Jacobian std is exact here
        lo, hi = theta_hat[i] - 1.96 * sd[i], theta_hat[i] + 1.96 * sd[i]
        assert p.interval95[0] == pytest.approx(lo, abs=0.12 * sd[i])
        assert p.interval95[1] == pytest.approx(hi, abs=0.12 * sd[i])
    # the correlation of the two parameters is the closed form's
    rho = np.corrcoef(post.samples.T)[0, 1]
    assert rho == pytest.approx(cov[0, 1] / (sd[0] * sd[1]), abs=0.03)
    assert post.effective_samples > 1000


def test_same_seed_same_samples_other_seed_other_samples():
    cr, params, y, _ = linear_problem()
    problem = IdentificationProblem(cr, params, ["y"], y)
    z = problem.z_of(np.array([[2.0, 1.0]]))[0]
    cov = np.eye(2) * 1e-6
    a = sample_posterior(problem, z, cov, PosteriorSettings(steps=60, seed=5))
    b = sample_posterior(problem, z, cov, PosteriorSettings(steps=60, seed=5))
    c = sample_posterior(problem, z, cov, PosteriorSettings(steps=60, seed=6))
    assert np.array_equal(a.samples, b.samples)
    assert not np.array_equal(a.samples, c.samples)
    assert not a.converged and any("not converged" in w for w in a.warnings)   # 40 kept steps are too few


def test_two_basins_are_sampled_and_flagged():
    """y = X theta^2: +theta and -theta fit equally. Started from both optima (as restarts that
    found both would), the walkers stay in two groups; the result says so and the interval
    spans both basins, where the Jacobian interval sees one."""
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 150)
    X = np.column_stack([np.sin(2 * np.pi * t), t])
    y = X @ np.array([4.0, 1.0]) + 0.02 * rng.standard_normal(t.size)
    cr = LinearCrossing(X, square=True)
    params = [Parameter(0, "a", -4.0, 4.0), Parameter(0, "b", 0.2, 3.0)]
    problem = IdentificationProblem(cr, params, ["y"], y[None])
    best = np.linalg.lstsq(X, y, rcond=None)[0]
    za = problem.z_of(np.array([[np.sqrt(best[0]), np.sqrt(best[1])]]))[0]
    zb = problem.z_of(np.array([[-np.sqrt(best[0]), np.sqrt(best[1])]]))[0]
    from vbident.identify.optimize import jacobian
    r, Jz = jacobian(problem, za)
    cov = (r @ r / (r.size - 2)) * np.linalg.inv(Jz.T @ Jz)
    f = float(r @ r)
    post = sample_posterior(problem, za, cov, PosteriorSettings(steps=300, walkers=32, seed=2), others=[(zb, f)])
    assert post.multimodal and any("multimodal" in w for w in post.warnings)
    lo, hi = post.interval95[0]
    assert lo < -1.9 and hi > 1.9                     # both basins, a = -2 and a = +2
    # one basin only (no other optimum known): one group
    single = sample_posterior(problem, za, cov, PosteriorSettings(steps=300, walkers=32, seed=2))
    assert not single.multimodal and single.interval95[0, 0] > 1.9


def test_noise_free_fit_uses_the_noise_floor_and_says_so():
    cr, params, _, X = linear_problem()
    y = (X @ np.array([2.0, 1.0]))[None]
    res = identify(cr, params, ["y"], y, Settings(population=20, generations=20, stages=1),
                   posterior=PosteriorSettings(steps=100, walkers=16))
    post = res.posterior
    assert post.noise_floored and post.noise_std == NOISE_FLOOR
    assert any("round-off" in w for w in post.warnings)
    for p in res.parameters:
        assert p.interval95[0] <= p.true <= p.interval95[1] or abs(p.value - p.true) < 1e-6


def test_jacobian_interval_without_posterior_and_result_says_which():
    cr, params, y, _ = linear_problem()
    res = identify(cr, params, ["y"], y, Settings(population=20, generations=20, stages=1))
    d = res.to_dict()
    assert d["interval95_from"] == "jacobian" and "posterior" not in d
    for p, q in zip(res.parameters, d["parameters"]):
        assert q["interval95"] == pytest.approx([p.value - 1.96 * p.std, p.value + 1.96 * p.std])
    res2 = identify(cr, params, ["y"], y, Settings(population=20, generations=20, stages=1),
                    posterior=PosteriorSettings(steps=200, walkers=16))
    d2 = json.loads(json.dumps(res2.to_dict()))
    assert d2["interval95_from"] == "posterior"
    assert {"acceptance_fraction", "autocorrelation_time", "effective_samples", "converged", "multimodal",
            "warnings", "walkers", "steps", "burn"} <= set(d2["posterior"])
    assert {"posterior_mean", "posterior_median", "posterior_std", "interval95"} <= set(d2["parameters"][0])


def test_bad_posterior_settings_are_refused():
    with pytest.raises(ValueError, match="steps"):
        PosteriorSettings(steps=5)
    with pytest.raises(ValueError, match="burn"):
        PosteriorSettings(steps=100, burn=100)
    with pytest.raises(ValueError, match="walkers"):
        PosteriorSettings(walkers=2)


def test_posterior_command_line(tmp_path):
    """`vbident identify --posterior --plot` on the paper's SDOF (deflection, a short record):
    interval95 and the diagnostics in the JSON, the corner plot, and the 95 % interval holds
    the true values."""
    from typer.testing import CliRunner

    from vbident.cli import app
    text = (resources.files("vbident") / "examples" / "paper_identify.toml").read_text()
    text = (text.replace('sensors = ["S5_d", "S5_a", "S5_e"]', 'sensors = ["S5_d"]')
                .replace("modes = 50", "modes = 8")
                .replace("seed = 1\n\n[[identify.parameters]]",
                         "seed = 1\nstages = 1\ngenerations = 15\nposterior_steps = 150\n"
                         "posterior_walkers = 16\n\n[[identify.parameters]]"))
    scen = tmp_path / "case.toml"
    scen.write_text(text)
    meas = tmp_path / "measured.csv"
    run = CliRunner()
    r = run.invoke(app, ["simulate", str(scen), "-o", str(meas), "--noise", "0.05", "--seed", "4"])
    assert r.exit_code == 0, r.output
    out, png = tmp_path / "result.json", tmp_path / "fit.png"
    r = run.invoke(app, ["identify", str(scen), "--measured", str(meas), "-o", str(out), "--plot", str(png),
                         "--posterior"], env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    assert data["interval95_from"] == "posterior"
    assert data["posterior"]["walkers"] == 16 and data["posterior"]["steps"] == 150
    for p in data["parameters"]:
        lo, hi = p["interval95"]
        assert lo < p["posterior_median"] < hi
        if p["name"] in ("mass", "stiffness"):
            assert lo <= p["true"] <= hi
    assert "interval95_N" in data["gross_vehicle_weight"][0]
    assert "posterior" in r.output and "97.5 %" in r.output
    assert (tmp_path / "fit_corner.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # [identify] posterior = true does the same without the flag; --no-posterior turns it off
    scen.write_text(text.replace("posterior_steps = 150", "posterior = true\nposterior_steps = 150"))
    r = run.invoke(app, ["identify", str(scen), "--measured", str(meas), "-o", str(out), "--no-posterior"])
    assert r.exit_code == 0 and json.loads(out.read_text())["interval95_from"] == "jacobian"
    # a bad key value: exit 2 naming it
    scen.write_text(text.replace("posterior_steps = 150", "posterior_steps = 3"))
    r = run.invoke(app, ["identify", str(scen), "--measured", str(meas), "-o", str(out), "--posterior"])
    assert r.exit_code == 2 and "posterior_steps" in r.output and "Traceback" not in r.output
