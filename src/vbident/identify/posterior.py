"""Posterior sampling of the identified parameters: an uncertainty that sees every basin.

The Jacobian standard deviation of :func:`vbident.identify.identify` describes the basin the
optimiser ended in, linearised. This module samples the posterior itself, so a curved ridge, a
bound, a skewed marginal or a second basin shows in the intervals.

Model. The normalised residuals r(theta) of the identification problem (problem.py) are taken
as independent Gaussian with one variance s^2, estimated from the residual at the optimum,
s^2 = ||r||^2 / (n_eff - p) (n_eff = n, or n 2 f_c / f_s in a low-passed band) -- the same noise model as the Jacobian covariance, so the two are
comparable and agree where the problem is linear. The prior is uniform on the normalised
coordinates z in [0, 1]^p: uniform within the bounds for linear parameters, log-uniform for the
parameters searched in log space. So

    ln p(z | data) = -||r(z)||^2 / (2 s^2) + const   for z in [0, 1]^p,  -inf outside.

A fit at round-off (noise-free data of the model itself) would give s ~ 1e-14 and a posterior
narrower than the simulator's own round-off; s is floored at ``NOISE_FLOOR`` and the result
says so.

Sampler. emcee's affine-invariant ensemble sampler (Foreman-Mackey et al. 2013) with its
differential-evolution moves (80 % DEMove, 20 % DESnookerMove, which can jump between basins
that walkers occupy). ``vectorize=True``: each half-ensemble proposal is one batched
simulation. The walkers start in a Gaussian ball of twice the Jacobian covariance around the
optimum and, when restarts ended in other basins that are not excluded by the data (objective
within ``BASIN_CHI2`` of the best in units of s^2), around those too.

Diagnostics: the mean acceptance fraction, the integrated autocorrelation time tau of each
parameter (emcee.autocorr.integrated_time), the effective samples N_walkers N_kept / max(tau),
and warnings when the kept chain is shorter than 50 tau (emcee's rule of thumb), when the
acceptance fraction is below 0.1, or when the walkers sit in separate groups (multimodal: a gap
in some parameter between the walkers' means of more than 8 pooled within-walker standard
deviations, with at least 10 % of the walkers on each side).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

NOISE_FLOOR = 1e-9
"""Smallest noise standard deviation (of the normalised residuals) the posterior uses."""
BASIN_CHI2 = 50.0
"""Other restarts' optima within this many s^2 of the best objective seed walkers too."""
CONVERGED_TAUS = 50.0
"""The kept chain should be at least this many autocorrelation times long."""


@dataclass(frozen=True)
class PosteriorSettings:
    """Sampler settings; every one is recorded in the result."""

    steps: int = 1500
    walkers: int | None = None          # default max(4 p, 24), rounded up to even
    burn: int | None = None             # default steps // 3
    seed: int = 1

    def __post_init__(self) -> None:
        if int(self.steps) < 10:
            raise ValueError(f"posterior steps must be >= 10, got {self.steps!r}")
        if self.walkers is not None and int(self.walkers) < 4:
            raise ValueError(f"posterior walkers must be >= 4, got {self.walkers!r}")
        if self.burn is not None and not 0 <= int(self.burn) < int(self.steps):
            raise ValueError(f"posterior burn must be in [0, steps) = [0, {self.steps}), got {self.burn!r}")
        if self.seed < 0:
            raise ValueError(f"posterior seed must be >= 0, got {self.seed!r}")

    def n_walkers(self, p: int) -> int:
        w = int(self.walkers) if self.walkers is not None else max(4 * p, 24)
        w = max(w, 2 * p + 2)
        return w + (w % 2)

    def n_burn(self) -> int:
        return int(self.burn) if self.burn is not None else int(self.steps) // 3


@dataclass(frozen=True)
class Posterior:
    """Posterior samples (physical values) and their summary and diagnostics."""

    names: tuple[tuple[int, str], ...]
    samples: np.ndarray = field(repr=False)      # (N, p), burn-in discarded
    mean: np.ndarray
    median: np.ndarray
    std: np.ndarray
    interval95: np.ndarray                       # (p, 2): 2.5 and 97.5 percentiles
    acceptance_fraction: float
    autocorrelation_time: np.ndarray             # (p,) in steps
    effective_samples: float
    noise_std: float
    noise_floored: bool
    walkers: int
    steps: int
    burn: int
    converged: bool
    multimodal: bool
    warnings: tuple[str, ...]
    evaluations: int
    elapsed_s: float
    settings: PosteriorSettings

    @property
    def effective_samples_per_s(self) -> float:
        return self.effective_samples / self.elapsed_s if self.elapsed_s > 0 else np.inf

    def diagnostics(self) -> dict:
        return {"sampler": "emcee EnsembleSampler (DEMove 0.8, DESnookerMove 0.2)",
                "walkers": self.walkers, "steps": self.steps, "burn": self.burn,
                "acceptance_fraction": self.acceptance_fraction,
                "autocorrelation_time": {f"{v}.{n}": float(t) for (v, n), t in zip(self.names, self.autocorrelation_time)},
                "effective_samples": self.effective_samples,
                "effective_samples_per_s": self.effective_samples_per_s,
                "noise_std": self.noise_std, "noise_floored": self.noise_floored,
                "converged": self.converged, "multimodal": self.multimodal, "warnings": list(self.warnings),
                "evaluations": self.evaluations, "elapsed_s": self.elapsed_s,
                "prior": "uniform in the normalised coordinates within the bounds "
                         "(log-uniform for parameters searched in log space)",
                "noise_model": "independent Gaussian normalised residuals, variance from the residual at the optimum"}


def _ball(rng, centre: np.ndarray, cov: np.ndarray, n: int) -> np.ndarray:
    """n points around centre from N(centre, cov), redrawn until inside the open unit box."""
    p = centre.size
    if not np.all(np.isfinite(cov)):
        cov = np.eye(p) * 1e-6
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    L = V * np.sqrt(np.clip(w, 1e-16, None))
    # a direction with a huge variance (a parameter the data do not carry) is capped to the box
    L = L * np.minimum(1.0, 0.25 / np.maximum(np.linalg.norm(L, axis=0), 1e-300))
    out = np.empty((n, p))
    filled = 0
    for _ in range(200):
        cand = centre + rng.standard_normal((n, p)) @ L.T
        ok = cand[np.all((cand > 0.0) & (cand < 1.0), axis=1)]
        take = min(n - filled, len(ok))
        out[filled:filled + take] = ok[:take]
        filled += take
        if filled == n:
            return out
    out[filled:] = np.clip(centre + rng.standard_normal((n - filled, p)) @ L.T, 1e-9, 1 - 1e-9)
    return out


def _groups(chain: np.ndarray) -> bool:
    """True if the walkers sit in separate groups in some parameter (chain: steps, walkers, p)."""
    means = chain.mean(axis=0)                   # (walkers, p)
    within = np.sqrt(np.mean(chain.var(axis=0), axis=0))       # pooled within-walker std (p,)
    n = means.shape[0]
    for j in range(means.shape[1]):
        m = np.sort(means[:, j])
        gaps = np.diff(m)
        k = int(np.argmax(gaps))
        if min(k + 1, n - k - 1) >= max(1, int(0.1 * n)) and gaps[k] > 8.0 * max(within[j], 1e-300):
            return True
    return False


def sample_posterior(problem, z_best: np.ndarray, cov_z: np.ndarray, settings: PosteriorSettings | None = None,
                     others: list[tuple[np.ndarray, float]] = ()) -> Posterior:
    """Sample the posterior of ``problem`` (an IdentificationProblem) around the optimum
    ``z_best`` with Jacobian covariance ``cov_z`` (in z). ``others``: (z, objective) of other
    starts' optima, which seed walkers when the data do not exclude them."""
    import emcee

    settings = settings or PosteriorSettings()
    t0 = time.perf_counter()
    e0 = problem.evaluations
    p = z_best.size
    r0 = problem.residuals(problem.values_of(z_best[None]))[0]
    f_best = float(r0 @ r0)
    s2_raw = f_best / max(problem.effective_residuals - p, 1)
    floored = s2_raw < NOISE_FLOOR ** 2
    s2 = max(s2_raw, NOISE_FLOOR ** 2)
    if floored:
        cov_z = cov_z * (s2 / max(s2_raw, 1e-300))

    def log_prob(Z):
        Z = np.atleast_2d(Z)
        out = np.full(Z.shape[0], -np.inf)
        inside = np.all((Z >= 0.0) & (Z <= 1.0), axis=1)
        if np.any(inside):
            J = problem.objective(problem.values_of(Z[inside]))
            out[inside] = np.where(np.isfinite(J), -0.5 * J / s2, -np.inf)
        return out

    rng = np.random.default_rng(settings.seed)
    n_w = settings.n_walkers(p)
    centres = [z_best] + [np.asarray(z, float) for z, f in others
                          if (f - f_best) / s2 <= BASIN_CHI2 and np.max(np.abs(np.asarray(z) - z_best)) > 1e-6]
    counts = np.full(len(centres), n_w // len(centres))
    counts[0] += n_w - counts.sum()
    start = np.vstack([_ball(rng, c, 4.0 * cov_z, int(k)) for c, k in zip(centres, counts)])
    moves = [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
    sampler = emcee.EnsembleSampler(n_w, p, log_prob, vectorize=True, moves=moves)
    # emcee's moves draw from the sampler's RandomState: seeded through the initial state
    state = emcee.State(start, random_state=np.random.RandomState(settings.seed).get_state())
    sampler.run_mcmc(state, int(settings.steps), progress=False)
    burn = settings.n_burn()
    chain = sampler.get_chain(discard=burn)                       # (steps - burn, walkers, p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tau = emcee.autocorr.integrated_time(chain, quiet=True) if chain.shape[0] > 1 else np.full(p, np.inf)
    tau = np.where(np.isfinite(tau), tau, np.inf)
    kept = chain.shape[0]
    n_eff = float(kept * n_w / max(np.max(tau), 1.0))
    acc = float(np.mean(sampler.acceptance_fraction))
    flat_z = chain.reshape(-1, p)
    values = problem.values_of(flat_z)
    messages = []
    converged = bool(kept >= CONVERGED_TAUS * np.max(tau))
    if not converged:
        messages.append(f"not converged: the kept chain is {kept} steps, {kept / np.max(tau):.1f} autocorrelation "
                        f"times (max tau {np.max(tau):.0f} steps); at least {CONVERGED_TAUS:g} are needed -- "
                        f"raise the steps")
    if acc < 0.1:
        messages.append(f"low acceptance fraction {acc:.3f}: the walkers barely move")
    multimodal = _groups(chain)
    if multimodal:
        messages.append("multimodal: the walkers sit in separate groups; the intervals span more than one basin")
    if floored:
        messages.append(f"the fit is at round-off (residual std {np.sqrt(s2_raw):.1e}); the posterior uses the "
                        f"noise floor {NOISE_FLOOR:g} and describes the simulator's precision, not a measurement")
    return Posterior(
        names=tuple(problem.names), samples=values, mean=values.mean(axis=0), median=np.median(values, axis=0),
        std=values.std(axis=0, ddof=1), interval95=np.percentile(values, [2.5, 97.5], axis=0).T,
        acceptance_fraction=acc, autocorrelation_time=tau, effective_samples=n_eff,
        noise_std=float(np.sqrt(s2)), noise_floored=bool(floored), walkers=n_w, steps=int(settings.steps),
        burn=burn, converged=converged, multimodal=bool(multimodal), warnings=tuple(messages),
        evaluations=problem.evaluations - e0, elapsed_s=time.perf_counter() - t0, settings=settings)


def corner_plot(path, posterior: Posterior, truths: list | None = None, title: str | None = None) -> None:
    """Write the corner plot of ``posterior`` (pairwise marginals with the 95 % interval) to the
    PNG ``path``, with the ``truths`` (one per parameter, marked when all are known) and a
    ``title``: the save-to-file shorthand of :func:`vbident.plots.plot_corner`, which draws into
    a figure of your own and returns it."""
    from vbident.plots import plot_corner

    plot_corner(posterior, truths, title=title, path=path)
