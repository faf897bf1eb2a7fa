"""Optimisers over the normalised parameter space z in [0, 1]^p.

* ``ga`` -- the paper's genetic algorithm (Section 3), through pymoo, with the paper's
  multi-stage strategy: each stage starts from a population around the previous stage's best
  and the stages stop when the objective no longer improves (relative gain below
  ``stage_tolerance``) or reaches ``target``.
* ``de`` -- differential evolution (pymoo DE/rand/1/bin), same stage logic. The default: on
  the paper's cases both reach round-off accuracy after the polish in the same number of
  simulations, DE is slightly faster and, without the polish, closer in M and K
  (benchmarks/bench_identify.py, docs/identification.md).
* ``restarts`` -- the search plus polish repeated from fresh random populations (seeds
  ``seed``, ``seed + 7919``, ...), keeping the best: it stops when a start reaches ``target``
  (or the ``noise_target``), after ``restarts`` starts, or as soon as two starts agree on the
  best objective (relative difference <= ``restart_tolerance``: the best basin was found twice)
  -- with a target, only when that objective is within ``AGREEMENT_NEAR_TARGET`` (2) times it:
  two starts agreeing far above a target found a local minimum twice (the paper's truck from
  acceleration, seed 3, ended so in a wrong basin) and the starts go on. With restarts = 1
  (default) a single start, as the paper.
* ``local_start`` -- the first start is only the polish of the initial values, without a
  global search (for initial values from a good estimate: the monitor's B-WIM seed); the
  further starts (``restarts``) search globally as usual.
* ``noise_target`` -- end the global search and the restarts when the objective reaches this
  multiple of the noise objective estimated from the measured records
  (``IdentificationProblem.noise_objective``: white noise from third differences); a polish
  still converges, but a global search that reaches the target is not polished (a factor above
  1 then leaves up to ~sqrt((factor - 1) n) standard deviations of parameter error for n
  residuals). The estimate needs records sampled
  finely for their content (displacement, strain). 0 (default): off; the effective target is
  the larger of ``target`` and this one. Not with ``continuation``.
* ``continuation`` -- frequency continuation (the multiscale strategy of full-waveform
  inversion): with cutoffs ``(f_1, f_2, ...)`` (Hz, ascending) the global search runs on the
  responses low-passed at f_1, where the objective has few, wide basins (a wheel-hop or
  bridge frequency met a little off does not yet cost anything), and the polish then follows
  the optimum through each wider band and finally the full record. Without it an oscillating
  residual has a narrow basin per resonance: on the paper's truck from deflection the
  wheel-hop basin in k_tyre_front is +-10 % wide in a range of 100x, and the search stops at
  J ~ 1e-3 with errors of 2-900 %; with the ladder 4, 5, 6, 7, 8, 10, 12, 14, 17, 20, 25 Hz
  four of six seeds reach J ~ 1e-27 (docs/identification.md). Each start of ``restarts``
  runs the whole ladder.
* ``lowpass`` -- fit only the band below this cutoff (Hz), in every stage, the uncertainty
  and the posterior included: for a model that cannot represent the bridge's free vibration
  (the paper's two-axle simplification of a tandem truck, docs/reproduction.md, Table 11) the
  quasi-static band still carries the axle loads. The noise variance is then estimated with
  the band's share of the samples, n_eff = n * 2 f_c / f_s (problem.py).
* ``polish`` -- a local least-squares polish after the global search: scipy's
  ``least_squares`` (trust-region reflective, bounds z in [0, 1]) on the residual vector, with
  the Jacobian from one batched simulation of p + 1 forward-difference points per iteration.
  It stops when an accepted step lowers the objective by less than ``polish_tolerance`` times
  the objective (scipy's ``ftol``; default 1e-14, round-off: the flat valleys of Table 7 need
  it), after ``polish_iterations`` evaluations, or at the target.
* ``polish_stall`` -- with a ``target``, the polish also stops when over this many of its
  iterations (default 10; 0: off) the objective fell by less than ``STALL_DECREASE`` (1e-4) of
  itself while it is still above ``STALL_ABOVE_TARGET`` (1e3) times the target and above
  ``STALL_OF_START`` (1 %) of the polish's first objective: it is walking the floor of a basin
  that the target says is not the optimum (the paper's truck from acceleration, seed 3, crawled
  400 iterations along J = 0.05985 so, from 0.0748), and the next start should have the
  simulations. A polish that has already taken its objective down by orders of magnitude is
  in the optimum's basin and goes on (Table 8 from strain, near round-off). Without a target
  (Table 7's flat valley at J ~ 2e-7 needs its 200-250 iterations) it never acts.

Every population is evaluated in one batched simulation (pymoo ``Problem`` with vectorised
``_evaluate``). Each run owns ``numpy.random.default_rng(seed)`` and pymoo's ``seed``: the same
seed gives the same result.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

OPTIMIZERS = ("ga", "de")


@dataclass(frozen=True)
class Settings:
    """Optimiser settings; every one is recorded in the result."""

    optimizer: str = "de"
    population: int = 40
    generations: int = 40
    stages: int = 3
    stage_tolerance: float = 1e-3
    target: float = 0.0
    polish: bool = True
    polish_iterations: int = 400
    polish_tolerance: float = 1e-14
    polish_stall: int = 10
    initial_spread: float = 0.15
    seed: int = 1
    restarts: int = 1
    restart_tolerance: float = 1e-3
    local_start: bool = False
    noise_target: float = 0.0
    continuation: tuple[float, ...] = ()
    lowpass: float | None = None

    def __post_init__(self) -> None:
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer {self.optimizer!r} is not one of {', '.join(OPTIMIZERS)}")
        for name in ("population", "generations", "stages"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.population < 4:
            raise ValueError(f"population must be >= 4, got {self.population}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if int(self.restarts) < 1:
            raise ValueError(f"restarts must be >= 1, got {self.restarts!r}")
        if not self.restart_tolerance >= 0:
            raise ValueError(f"restart_tolerance must be >= 0, got {self.restart_tolerance!r}")
        if not (np.isfinite(self.noise_target) and self.noise_target >= 0):
            raise ValueError(f"noise_target must be >= 0 (a multiple of the records' noise objective), "
                             f"got {self.noise_target!r}")
        if not (0.0 < self.polish_tolerance < 1.0):
            raise ValueError(f"polish_tolerance must be in (0, 1) (the relative decrease of the objective "
                             f"below which the polish stops), got {self.polish_tolerance!r}")
        if isinstance(self.polish_stall, bool) or int(self.polish_stall) != self.polish_stall \
                or self.polish_stall < 0:
            raise ValueError(f"polish_stall must be a whole number of polish iterations >= 0 (0: off), "
                             f"got {self.polish_stall!r}")
        if self.local_start and not self.polish:
            raise ValueError("local_start needs polish = true (the first start is a polish of the initial values)")
        cuts = tuple(float(c) for c in self.continuation)
        if any(not (np.isfinite(c) and c > 0) for c in cuts) or any(b <= a for a, b in zip(cuts, cuts[1:])):
            raise ValueError(f"continuation must be positive cutoff frequencies (Hz) in ascending order, "
                             f"got {list(self.continuation)!r}")
        object.__setattr__(self, "continuation", cuts)
        if self.noise_target and cuts:
            raise ValueError("noise_target is not available with continuation (a band's objective is not "
                             "the full record's)")
        if self.lowpass is not None:
            if not (np.isfinite(self.lowpass) and self.lowpass > 0):
                raise ValueError(f"lowpass must be a positive cutoff frequency (Hz), got {self.lowpass!r}")
            if cuts and cuts[-1] >= self.lowpass:
                raise ValueError(f"continuation cutoffs must be below lowpass = {self.lowpass:g} Hz, "
                                 f"got {list(cuts)!r}")
        if cuts and not self.polish:
            raise ValueError("continuation needs polish = true (the polish carries the optimum from band to band)")


@dataclass
class Trace:
    """Convergence history: best objective after each generation and polish iteration."""

    best: list[float] = field(default_factory=list)
    evaluations: list[int] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)

    def add(self, value: float, evaluations: int, phase: str) -> None:
        self.best.append(float(value))
        self.evaluations.append(int(evaluations))
        self.phase.append(phase)


def _population_around(rng, centre: np.ndarray, spread: float, n: int) -> np.ndarray:
    """n points around centre (normal, std ``spread`` in z, clipped to the box); spread = inf:
    a Latin hypercube over the whole box (scipy.stats.qmc), centre kept as the first point."""
    if not np.isfinite(spread):
        from scipy.stats import qmc
        pop = qmc.LatinHypercube(d=centre.size, seed=rng).random(n)
        pop[0] = centre
        return pop
    pop = centre[None, :] + spread * rng.standard_normal((n, centre.size))
    pop[0] = centre
    return np.clip(pop, 0.0, 1.0)


def global_search(problem, settings: Settings, z0: np.ndarray, trace: Trace,
                  progress: Callable[[float], None] | None = None) -> tuple[np.ndarray, float]:
    """Multi-stage GA or DE from a population around z0; returns (best z, best objective)."""
    from pymoo.algorithms.soo.nonconvex.de import DE
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.callback import Callback
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    class _P(Problem):
        def __init__(self):
            super().__init__(n_var=z0.size, n_obj=1, xl=0.0, xu=1.0)

        def _evaluate(self, X, out, *args, **kwargs):
            out["F"] = problem.objective(problem.values_of(X))

    class _CB(Callback):
        def notify(self, algorithm):
            f = float(algorithm.opt.get("F").min())
            trace.add(f, problem.evaluations, "global")
            if progress is not None:
                progress(f)
            if f <= settings.target:                        # as good as asked for: stop the stage
                algorithm.termination.terminate()
                algorithm.termination.update(algorithm)     # (the callback comes after this generation's update)

    rng = np.random.default_rng(settings.seed)
    best_z, best_f = np.asarray(z0, dtype=float), np.inf
    spread = settings.initial_spread
    for stage in range(settings.stages):
        pop = _population_around(rng, best_z, spread, settings.population)
        if settings.optimizer == "ga":
            algorithm = GA(pop_size=settings.population, sampling=pop, eliminate_duplicates=True)
        else:
            algorithm = DE(pop_size=settings.population, sampling=pop, variant="DE/rand/1/bin", CR=0.7, F=0.6)
        res = minimize(_P(), algorithm, ("n_gen", settings.generations), seed=settings.seed + stage,
                       callback=_CB(), verbose=False)
        f = float(np.atleast_1d(res.F)[0])
        gain = (best_f - f) / best_f if np.isfinite(best_f) and best_f > 0 else np.inf
        if f < best_f:
            best_z, best_f = np.asarray(res.X, dtype=float).ravel(), f
        if best_f <= settings.target or gain < settings.stage_tolerance:
            break
        spread = max(min(spread, 1.0) / 3.0, 1e-3)          # the next stage searches closer to the best
    return best_z, best_f


def continuation_search(problem, settings: Settings, z0: np.ndarray, trace: Trace,
                        progress: Callable[[float], None] | None = None) -> tuple[np.ndarray, float]:
    """Global search on the lowest band of ``settings.continuation``, then a polish on each
    wider band and on the final band (``settings.lowpass``, default the full record), whose
    objective is returned."""
    try:
        problem.band = settings.continuation[0]
        z, _ = global_search(problem, settings, z0, trace, progress)
    finally:
        problem.band = settings.lowpass
    return polish_ladder(problem, settings, z, trace)


def polish_ladder(problem, settings: Settings, z: np.ndarray, trace: Trace) -> tuple[np.ndarray, float]:
    """A polish on each band of ``settings.continuation`` in turn and on the final band
    (``settings.lowpass``, default the full record), each from the last one's optimum; returns
    the final band's optimum and objective (the problem is left on the final band)."""
    bands = list(settings.continuation) + [settings.lowpass]
    f = np.inf
    try:
        for band in bands:
            problem.band = band
            z, f = polish(problem, settings, z, trace, phase=f"polish {band:g} Hz" if band else "polish")
    finally:
        problem.band = settings.lowpass
    return z, f


def jacobian(problem, z: np.ndarray, r0: np.ndarray | None = None, h: float = 1e-6):
    """Forward-difference Jacobian of the residuals w.r.t. z, one batched simulation of the
    p + 1 points (steps backwards at the upper bound). Returns (r(z), J)."""
    steps = np.where(z + h <= 1.0, h, -h)
    pts = np.vstack([z, z + np.diag(steps)])
    R = problem.residuals(problem.values_of(pts))
    bad = ~np.all(np.isfinite(R[1:]), axis=1)
    if np.any(bad) and np.all(np.isfinite(R[0])):
        # a step left the region where the model is valid (a tandem wheel pulled off the road
        # in static equilibrium: NaN responses): difference backwards for those columns
        cols = np.flatnonzero(bad)
        steps[cols] = -steps[cols]
        back = z + np.diag(steps)[cols]
        R[1 + cols] = problem.residuals(problem.values_of(np.clip(back, 0.0, 1.0)))
    with np.errstate(invalid="ignore"):
        J = (R[1:] - R[0]).T / steps
    return R[0], np.where(np.isfinite(J), J, 0.0)


def polish(problem, settings: Settings, z: np.ndarray, trace: Trace,
           phase: str = "polish") -> tuple[np.ndarray, float]:
    """Least-squares polish of z (trust-region reflective within [0, 1])."""
    from scipy.optimize import least_squares

    cache: dict = {}
    best = [np.clip(z, 0.0, 1.0), np.inf]
    bests: list[float] = []                          # the best objective after each iteration

    def fun(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            r, J = jacobian(problem, x)
            cache[key] = (r, J)
            f = float(r @ r)
            trace.add(f, problem.evaluations, phase)
            if f < best[1]:
                best[0], best[1] = np.array(x, dtype=float), f
                if f <= settings.target:
                    raise _StopPolish
            bests.append(best[1])
            if stalled(bests, settings):
                raise _StopPolish
        return cache[key][0]

    def jac(x):
        fun(x)
        return cache[x.tobytes()][1]

    try:
        sol = least_squares(fun, best[0], jac=jac, bounds=(0.0, 1.0), method="trf",
                            x_scale="jac", xtol=1e-12, ftol=settings.polish_tolerance, gtol=1e-14,
                            max_nfev=settings.polish_iterations)
    except _StopPolish:
        return best[0], best[1]
    f = float(2 * sol.cost)
    return sol.x, f


STALL_DECREASE = 1e-4
"""``Settings.polish_stall``: the relative decrease of the objective over the window below
which a polish far above its target has stalled."""
STALL_ABOVE_TARGET = 1e3
"""``Settings.polish_stall`` acts only while the objective is above this multiple of the target."""
STALL_OF_START = 1e-2
"""... and above this share of the polish's first objective (a polish that took it down by more
is in the optimum's basin, however slowly it goes on)."""


def stalled(bests: list[float], settings: Settings) -> bool:
    """Has the polish stalled far above its target? ``bests``: the best objective after each
    iteration so far (``Settings.polish_stall``)."""
    window = int(settings.polish_stall)
    if window <= 0 or settings.target <= 0 or len(bests) <= window:
        return False
    old, now = bests[-1 - window], bests[-1]
    return (now > STALL_ABOVE_TARGET * settings.target and now > STALL_OF_START * bests[0]
            and old - now <= STALL_DECREASE * old)


class _StopPolish(Exception):
    """The polish reached ``Settings.target`` or stalled far above it: stop with the best point."""
