"""Identification of vehicle parameters from bridge responses (paper Section 3).

>>> result = identify(crossing, parameters, ["S5_d"], measured)        # doctest: +SKIP
>>> result.table()                                                      # doctest: +SKIP

Steps: a global search (the paper's multi-stage GA, or differential evolution) over the bounded
parameters in normalised (log where the bounds span decades) coordinates, then a least-squares
polish on the residual vector, then the uncertainty from the residual Jacobian at the optimum:

    Cov(theta) = s^2 (J^T J)^-1,   s^2 = ||r||^2 / (n - p),

with J the Jacobian of the normalised residuals w.r.t. the physical parameters theta and n the
number of residuals (in a low-passed band, ``Settings.lowpass``, the band's share n 2 f_c / f_s).
This is the Gauss-Newton covariance for independent residuals of equal
variance -- true for the paper's noise model (Section 4.8: white noise proportional to each
channel's RMS, so equal in the normalised residuals when all channels have the same level). A
parameter whose relative standard deviation exceeds ``POORLY_IDENTIFIED`` (10 %) is flagged:
the data cannot pin it down (the paper's observation on damping, Section 4.8, Figs. 5-7).

Every parameter gets ``interval95``: value +- 1.96 std, or, with ``posterior``, the 2.5 and
97.5 percentiles of the sampled posterior (posterior.py; :func:`attach_posterior`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from vbident.identify.optimize import (OPTIMIZERS, Settings, Trace, continuation_search, global_search, jacobian,
                                      polish, polish_ladder)
from vbident.identify.posterior import Posterior, PosteriorSettings, corner_plot, sample_posterior
from vbident.identify.problem import IdentificationProblem, Parameter
from vbident.threads import with_single_threaded_blas

POORLY_IDENTIFIED = 0.10
"""Relative standard deviation above which a parameter is flagged as poorly identified."""

__all__ = ["identify", "IdentificationResult", "IdentificationProblem", "Parameter", "Settings",
           "PosteriorSettings", "Posterior", "attach_posterior", "corner_plot", "OPTIMIZERS", "POORLY_IDENTIFIED"]


@dataclass(frozen=True)
class IdentifiedParameter:
    vehicle: int
    name: str
    value: float
    std: float
    lower: float
    upper: float
    initial: float | None
    true: float | None
    log_space: bool
    interval95: tuple[float, float] = (np.nan, np.nan)   # 2.5 and 97.5 % (posterior) or value +- 1.96 std
    posterior_mean: float | None = None
    posterior_median: float | None = None
    posterior_std: float | None = None

    @property
    def relative_std(self) -> float:
        return self.std / abs(self.value) if self.value else np.inf

    @property
    def error_pct(self) -> float | None:
        """Identification error of Eq. 28, |P_iden - P_true| / |P_true| x 100 %."""
        if self.true is None or self.true == 0:
            return None
        return abs(self.value - self.true) / abs(self.true) * 100.0

    @property
    def poorly_identified(self) -> bool:
        return not self.relative_std <= POORLY_IDENTIFIED


@dataclass(frozen=True)
class IdentificationResult:
    """Identified parameters with standard deviations, correlation, objective and settings."""

    parameters: tuple[IdentifiedParameter, ...]
    correlation: np.ndarray
    objective: float
    eq27: dict[str, float]
    evaluations: int
    elapsed_s: float
    settings: Settings
    sensors: tuple[str, ...]
    gross_weight: tuple[dict, ...]
    history: Trace = field(repr=False)
    starts: tuple[float, ...] = ()          # best objective of each start (``Settings.restarts``)
    posterior: Posterior | None = field(default=None, repr=False)
    fit_state: dict | None = field(default=None, repr=False, compare=False)   # for attach_posterior

    @property
    def interval95_from(self) -> str:
        """'posterior' (sampled percentiles) or 'jacobian' (value +- 1.96 std, linearised)."""
        return "posterior" if self.posterior is not None else "jacobian"

    def value(self, vehicle: int, name: str) -> float:
        for p in self.parameters:
            if p.vehicle == vehicle and p.name == name:
                return p.value
        raise KeyError((vehicle, name))

    def to_dict(self) -> dict:
        """The result file's JSON layout (docs/identification.md, "Result (JSON)")."""
        params = []
        for p in self.parameters:
            d = {"vehicle": p.vehicle, "name": p.name, "value": p.value, "lower": p.lower, "upper": p.upper,
                 "std": p.std, "relative_std": p.relative_std, "poorly_identified": p.poorly_identified,
                 "log_space": p.log_space, "interval95": list(p.interval95)}
            if p.posterior_mean is not None:
                d.update(posterior_mean=p.posterior_mean, posterior_median=p.posterior_median,
                         posterior_std=p.posterior_std)
            if p.initial is not None:
                d["initial"] = p.initial
            if p.true is not None:
                d["true"] = p.true
                d["error_pct"] = p.error_pct
            params.append(d)
        return {
            "parameters": params,
            "interval95_from": self.interval95_from,
            "correlation": self.correlation.tolist(),
            "objective": self.objective,
            "objective_eq27": self.eq27,
            "sensors": list(self.sensors),
            "evaluations": self.evaluations,
            "elapsed_s": self.elapsed_s,
            "optimizer": {"name": self.settings.optimizer, **{k: v for k, v in asdict(self.settings).items()
                                                              if k != "optimizer"}},
            "gross_vehicle_weight": list(self.gross_weight),
            "starts": list(self.starts),
            **({"posterior": self.posterior.diagnostics()} if self.posterior is not None else {}),
            "history": {"best_objective": self.history.best, "evaluations": self.history.evaluations,
                        "phase": self.history.phase},
        }


def _uncertainty(problem: IdentificationProblem, z: np.ndarray):
    """Standard deviations and correlation of the physical parameters at z."""
    r, Jz = jacobian(problem, z)
    dv = np.array([p.dvalue_dz(z[i]) for i, p in enumerate(problem.parameters)])
    J = Jz / dv[None, :]                                     # d r / d theta
    n, p = J.shape
    s2 = float(r @ r) / max(problem.effective_residuals - p, 1)
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.inf)
    std = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    return std, np.nan_to_num(corr, nan=0.0), cov


def _gross_weights(problem: IdentificationProblem, values: np.ndarray, cov: np.ndarray,
                   posterior: Posterior | None = None) -> tuple[dict, ...]:
    """Gross vehicle weight per vehicle (N) with its standard deviation by linear propagation
    and its 95 % interval (from the posterior samples when there are any, else +- 1.96 std)."""
    crossing = problem.crossing
    out = []
    for i, v in enumerate(crossing.vehicles):
        def weight(vals):
            params = dict(v.params)
            for k, (vi, name) in enumerate(problem.names):
                if vi == i and name in params:
                    params[name] = vals[k]
            return v.definition.gross_weight(params)
        w0 = weight(values)
        grad = np.zeros(values.size)
        for k, (vi, name) in enumerate(problem.names):
            if vi == i and name in v.params:
                h = 1e-6 * max(abs(values[k]), 1e-12)
                e = values.copy()
                e[k] += h
                grad[k] = (weight(e) - w0) / h
        var = float(grad @ cov @ grad) if np.all(np.isfinite(cov)) else np.inf
        std = float(np.sqrt(max(var, 0.0)))
        entry = {"vehicle": i, "label": v.label or f"v{i}", "value_N": w0, "std_N": std,
                 "interval95_N": [w0 - 1.96 * std, w0 + 1.96 * std]}
        if posterior is not None:
            S = posterior.samples
            S = S[np.linspace(0, S.shape[0] - 1, min(S.shape[0], 4000)).astype(int)]
            w = np.array([weight(row) for row in S])
            entry["interval95_N"] = [float(x) for x in np.percentile(w, [2.5, 97.5])]
            entry["posterior_mean_N"] = float(w.mean())
            entry["posterior_std_N"] = float(w.std(ddof=1))
        mine = [k for k, (vi, _) in enumerate(problem.names) if vi == i]
        if all(problem.parameters[k].true is not None for k in mine):
            w_true = weight(np.array([p.true if p.true is not None else values[k]
                                      for k, p in enumerate(problem.parameters)]))
            entry["true_N"] = w_true
            entry["error_pct"] = abs(w0 - w_true) / w_true * 100.0
        out.append(entry)
    return tuple(out)


@with_single_threaded_blas
def identify(crossing, parameters: Sequence[Parameter], sensors: Sequence[str], measured: np.ndarray,
             settings: Settings | None = None,
             progress: Callable[[float], None] | None = None,
             posterior: PosteriorSettings | bool | None = None) -> IdentificationResult:
    """Identify vehicle parameters from measured bridge responses (paper Section 3, Eq. 27).

    The crossing's nominal vehicles supply every parameter that is not identified.

    Parameters
    ----------
    crossing : Crossing
        The forward model (bridge, vehicles, road, sensors, time base).
    parameters : sequence of Parameter
        The identified parameters: vehicle index, name, bounds, optional initial value.
    sensors : sequence of str
        Names of the crossing's sensors that were measured, in the rows' order of ``measured``.
    measured : ndarray, shape (S, T)
        The measured responses of ``sensors`` on ``crossing.time`` (SI units; see
        :func:`vbident.measured.read_measured_csv` to read and resample a file).
    settings : Settings, optional
        Optimiser, population, stages, polish, restarts, stopping rules; default ``Settings()``.
    progress : callable, optional
        ``progress(best_objective)``, called after every generation.
    posterior : bool or PosteriorSettings, optional
        Sample the posterior after the fit (posterior.py); the 95 % intervals then come from it.

    Returns
    -------
    IdentificationResult
        The identified values with standard deviations, correlation and 95 % intervals, the
        objective, the gross weight of each vehicle, the search history and the settings.
    """
    settings = settings or Settings()
    t0 = time.perf_counter()
    problem = IdentificationProblem(crossing, list(parameters), list(sensors), measured)
    problem.band = settings.lowpass
    trace = Trace()
    # the initial population is centred on the initial values (default: the middle of the
    # (log-)range), as the paper starts from one third of the true values
    z0 = np.array([p.to_z(p.initial) if p.initial is not None else 0.5 for p in problem.parameters])
    target = settings.target
    if settings.noise_target > 0:                        # stop at the records' own noise
        target = max(target, settings.noise_target * problem.noise_objective())
    run = replace(settings, target=target)               # the global search stops at it; the
    # polish converges (or stops at the user's own ``target``): a polish stopped at the noise
    # target leaves several standard deviations of parameter error (tests/test_identify.py)
    starts: list[float] = []
    optima: list[tuple[np.ndarray, float]] = []
    z, f = None, np.inf
    for r in range(int(settings.restarts)):
        k = r - 1 if settings.local_start else r          # the global starts' seeds as without it
        start = replace(run, seed=settings.seed + 7919 * max(k, 0))
        if r == 0 and settings.local_start:              # the initial values polished, no search
            zr, fr = _local_start(problem, replace(start, target=settings.target), z0, trace)
        elif settings.continuation:
            zr, fr = continuation_search(problem, start, z0, trace, progress)
        else:
            zr, fr = global_search(problem, start, z0, trace, progress)
        if settings.polish and not settings.continuation and not (r == 0 and settings.local_start) \
                and fr > target:
            zp, fp = polish(problem, settings, zr, trace)
            if fp <= fr:
                zr, fr = zp, fp
        starts.append(float(fr))
        optima.append((np.asarray(zr, dtype=float), float(fr)))
        if fr < f:
            z, f = zr, fr
        if f <= target:                                  # the fit is as good as asked for
            break
        # the best basin found twice ends the starts, unless a target says the optimum lies far
        # below it: then it is a local minimum that two starts fell into (the paper's truck,
        # seed 3, docs/identification.md)
        agree = sum(1 for x in starts if x - f <= settings.restart_tolerance * max(f, 1e-300))
        if agree >= 2 and (target <= 0 or f <= AGREEMENT_NEAR_TARGET * target):
            break
    values = problem.values_of(z)[0]
    std, corr, cov = _uncertainty(problem, z)
    eq27 = problem.eq27(values[None, :])
    identified = tuple(IdentifiedParameter(p.vehicle, p.name, float(values[i]), float(std[i]), p.lower, p.upper,
                                           p.initial, p.true, bool(p.log),
                                           interval95=(float(values[i] - 1.96 * std[i]),
                                                       float(values[i] + 1.96 * std[i])))
                       for i, p in enumerate(problem.parameters))
    result = IdentificationResult(
        parameters=identified, correlation=corr, objective=float(f),
        eq27={s: float(e) for s, e in zip(sensors, eq27)}, evaluations=problem.evaluations,
        elapsed_s=time.perf_counter() - t0, settings=settings, sensors=tuple(sensors),
        gross_weight=_gross_weights(problem, values, cov), history=trace, starts=tuple(starts),
        fit_state={"problem": problem, "z": z, "cov": cov, "optima": optima})
    if posterior:
        ps = posterior if isinstance(posterior, PosteriorSettings) else PosteriorSettings(seed=settings.seed)
        result = attach_posterior(result, ps)
    return result


AGREEMENT_NEAR_TARGET = 2.0
"""With a target (``Settings.target`` or ``noise_target``), two starts agreeing on the best
objective end the restarts only when it is within this factor of the target: a fit at the
records' noise level that the estimate puts just above the target is confirmed by two starts
(the monitor's events), a basin far above it is a local minimum found twice."""


def _local_start(problem: IdentificationProblem, settings: Settings, z0: np.ndarray, trace: Trace):
    """``Settings.local_start``: the polish of the initial values (through every band of a
    continuation ladder), without a global search."""
    if not settings.continuation:
        return polish(problem, settings, z0, trace)
    return polish_ladder(problem, settings, z0, trace)


@with_single_threaded_blas
def attach_posterior(result: IdentificationResult, settings: PosteriorSettings | None = None) -> IdentificationResult:
    """The result with the posterior sampled around its optimum (posterior.py): interval95,
    posterior mean, median and std of every parameter and of the gross weights, and the
    sampler's diagnostics. Needs a result of :func:`identify` in this process."""
    state = result.fit_state
    if state is None:
        raise ValueError("attach_posterior needs the result of identify() in this process (its fit state)")
    t0 = time.perf_counter()
    problem, z, cov = state["problem"], state["z"], state["cov"]
    settings = settings or PosteriorSettings(seed=result.settings.seed)
    dv = np.array([p.dvalue_dz(z[i]) for i, p in enumerate(problem.parameters)])
    cov_z = cov / np.outer(dv, dv) if np.all(np.isfinite(cov)) else np.full_like(cov, np.inf)
    post = sample_posterior(problem, z, cov_z, settings, others=state["optima"])
    params = tuple(replace(p, interval95=(float(post.interval95[i, 0]), float(post.interval95[i, 1])),
                           posterior_mean=float(post.mean[i]), posterior_median=float(post.median[i]),
                           posterior_std=float(post.std[i]))
                   for i, p in enumerate(result.parameters))
    values = np.array([p.value for p in result.parameters])
    return replace(result, parameters=params, posterior=post,
                   gross_weight=_gross_weights(problem, values, cov, post),
                   evaluations=problem.evaluations, elapsed_s=result.elapsed_s + time.perf_counter() - t0)
