"""Calibration of the bridge's modal model from crossings of a known vehicle (``vbident
calibrate``; docs/calibration.md).

The engineer's initial bridge model (any kind; a beam is sampled to its modal form) is updated
so that simulated crossings of the known calibration vehicle(s) match the measured runs. The
updated modal model is written as the ``.npz`` that ``[bridge] kind = "modal"`` reads.

Update items (``[calibrate] update``), each a factor on the initial model, searched in log space:

* ``stiffness`` -- one factor kappa on every modal stiffness: f_n -> f_n sqrt(kappa);
* ``frequencies`` -- a factor per mode on the first ``update_modes`` frequencies (instead of
  ``stiffness``: the two together are redundant and refused);
* ``mass`` -- one factor mu on the mass: f_n -> f_n / sqrt(mu), mass-normalised shapes and strain
  shapes -> / sqrt(mu);
* ``damping`` -- one damping ratio for every mode; ``damping_per_mode`` -- a ratio per mode for
  the first ``update_modes`` (the others keep the model's);
* ``gain`` -- a calibration factor per sensor (the measured channel = gain x the response).

Objective: the normalised residuals of identify (each run's channel divided by its measured
norm), all runs at once, plus a Gaussian prior on the log factors (relative std ``prior_std``,
default 0.3) toward the initial model -- empirical Bayes: the data's noise variance s^2 is first
estimated by an unregularised fit, then the prior rows (x - x0) s / prior_std are added and the
fit repeated. Damping ratios carry no prior (the initial value is usually a guess). Solver:
scipy's least_squares (trust-region reflective, bounded), forward differences.

Uncertainty: Cov = s^2 (J^T J)^-1 with the prior rows in J; an item whose std is more than half
its prior std is reported as *not determined by the runs* (the prior, not the data, holds it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from vbident.bridge.modal import ModalBridge
from vbident.simulate import Crossing

UPDATE_ITEMS = ("stiffness", "frequencies", "mass", "damping", "damping_per_mode", "gain")
FACTOR_BOUNDS = {"stiffness": (0.25, 4.0), "frequencies": (0.5, 2.0), "mass": (0.25, 4.0), "gain": (0.5, 2.0)}
DAMPING_BOUNDS = (1e-4, 0.3)
NOT_DETERMINED = 0.5
"""An item whose posterior std exceeds this share of its prior std is 'not determined'."""


@dataclass(frozen=True)
class Run:
    """One calibration run: measured (S, T) on the run crossing's time base."""

    name: str
    crossing: Crossing
    measured: np.ndarray


@dataclass(frozen=True)
class Unknown:
    item: str
    index: int | None            # mode (0-based) or sensor index, None for single items
    label: str
    x0: float                    # initial value of the search variable (log factor or log ratio)
    lower: float
    upper: float
    prior: bool


def as_modal(bridge) -> ModalBridge:
    return bridge if isinstance(bridge, ModalBridge) else bridge.to_modal()


class Calibration:
    """The calibration problem: unknowns, residuals, the updated bridge of a parameter vector."""

    def __init__(self, bridge, runs: list[Run], sensors: list[str], update: list[str], update_modes: int | None = None,
                 prior_std: float = 0.3):
        bad = [u for u in update if u not in UPDATE_ITEMS]
        if bad:
            raise ValueError(f"update: {bad[0]!r} is not supported (allowed: {', '.join(UPDATE_ITEMS)})")
        if not update:
            raise ValueError("update: give at least one item (allowed: " + ", ".join(UPDATE_ITEMS) + ")")
        if len(set(update)) != len(update):
            raise ValueError(f"update: an item is listed twice in {update!r}")
        if "stiffness" in update and "frequencies" in update:
            raise ValueError("update: 'stiffness' and 'frequencies' together are redundant (one factor on all "
                             "modes vs one per mode): choose one")
        if "damping" in update and "damping_per_mode" in update:
            raise ValueError("update: 'damping' and 'damping_per_mode' together are redundant: choose one")
        if not (np.isfinite(prior_std) and prior_std > 0):
            raise ValueError(f"prior_std: {prior_std!r} must be > 0")
        self.base = as_modal(bridge)
        m = self.base.n_modes
        k = min(5, m) if update_modes is None else int(update_modes)
        if not 1 <= k <= m:
            raise ValueError(f"update_modes: {update_modes!r} must be between 1 and the model's {m} modes")
        self.update_modes = k
        self.runs = runs
        self.sensors = list(sensors)
        self.update = list(update)
        self.prior_std = float(prior_std)
        z0 = self.base.damping_ratios
        unknowns: list[Unknown] = []
        for item in update:
            if item in ("stiffness", "mass"):
                lo, hi = FACTOR_BOUNDS[item]
                unknowns.append(Unknown(item, None, item, 0.0, np.log(lo), np.log(hi), True))
            elif item == "frequencies":
                lo, hi = FACTOR_BOUNDS[item]
                unknowns += [Unknown(item, n, f"frequency {n + 1}", 0.0, np.log(lo), np.log(hi), True) for n in range(k)]
            elif item == "gain":
                lo, hi = FACTOR_BOUNDS[item]
                unknowns += [Unknown(item, s, f"gain {name}", 0.0, np.log(lo), np.log(hi), True)
                             for s, name in enumerate(self.sensors)]
            elif item == "damping":
                start = float(np.mean(z0)) if np.mean(z0) > 0 else 0.01
                unknowns.append(Unknown(item, None, "damping ratio", np.log(np.clip(start, *DAMPING_BOUNDS)),
                                        *np.log(DAMPING_BOUNDS), False))
            else:
                unknowns += [Unknown(item, n, f"damping ratio {n + 1}",
                                     np.log(np.clip(z0[n] if z0[n] > 0 else 0.01, *DAMPING_BOUNDS)),
                                     *np.log(DAMPING_BOUNDS), False) for n in range(k)]
        self.unknowns = unknowns
        self.scales = [np.linalg.norm(r.measured, axis=1) for r in runs]
        self.evaluations = 0

    @property
    def x0(self) -> np.ndarray:
        return np.array([u.x0 for u in self.unknowns])

    def bridge_of(self, x: np.ndarray) -> ModalBridge:
        b = self.base
        f = b.frequencies_hz.copy()
        z = b.damping_ratios.copy()
        shape_scale = 1.0
        for u, v in zip(self.unknowns, x):
            if u.item == "stiffness":
                f *= np.exp(0.5 * v)
            elif u.item == "frequencies":
                f[u.index] *= np.exp(v)
            elif u.item == "mass":
                f *= np.exp(-0.5 * v)
                shape_scale = np.exp(-0.5 * v)
            elif u.item == "damping":
                z[:] = np.exp(v)
            elif u.item == "damping_per_mode":
                z[u.index] = np.exp(v)
        order = np.argsort(f, kind="stable")         # a per-mode update may reorder the modes
        strain = None if b.strain_shapes is None else b.strain_shapes[:, order] * shape_scale
        return ModalBridge(f[order], z[order], b.x, b.y, b.shapes[:, order] * shape_scale, strain, b.quads,
                           b.bottom_fibre)

    def gains(self, x: np.ndarray) -> np.ndarray:
        g = np.ones(len(self.sensors))
        for u, v in zip(self.unknowns, x):
            if u.item == "gain":
                g[u.index] = np.exp(v)
        return g

    def simulate(self, x: np.ndarray) -> list[np.ndarray]:
        """Simulated (S, T) of every run with the bridge and gains of x."""
        bridge = self.bridge_of(x)
        g = self.gains(x)
        out = []
        for run in self.runs:
            c = run.crossing
            cr = Crossing(bridge, c.vehicles, c.sensors, c.road, dt=c.dt, duration=c.duration,
                          integrator=c.integrator, substeps=c.substeps,
                          quasi_static_above=c.quasi_static_above)
            self.evaluations += 1
            names = [s.name for s in cr.sensors]
            sel = [names.index(s) for s in self.sensors]
            out.append(g[:, None] * cr.simulate(record_states=False).responses[0][sel])
        return out

    def run_residuals(self, x: np.ndarray) -> list[np.ndarray]:
        """Normalised residuals (S, T) of every run (identify's: each channel by its measured norm)."""
        return [(s - run.measured) / sc[:, None] for s, run, sc in zip(self.simulate(x), self.runs, self.scales)]

    def data_residuals(self, x: np.ndarray) -> np.ndarray:
        r = np.concatenate([r.ravel() for r in self.run_residuals(x)])
        return np.where(np.isfinite(r), r, 1e3)

    def objective_per_run(self, x: np.ndarray) -> list[float]:
        return [float(np.sum(r * r)) for r in self.run_residuals(x)]


@dataclass(frozen=True)
class CalibrationResult:
    calibration: Calibration
    x: np.ndarray
    std: np.ndarray                  # of the search variables (log factors / log ratios)
    noise_std: float
    objective: float
    objective_per_run: list[float]
    objective_initial_per_run: list[float]
    evaluations: int
    elapsed_s: float

    @property
    def bridge(self) -> ModalBridge:
        return self.calibration.bridge_of(self.x)

    def items(self) -> list[dict]:
        cal = self.calibration
        rows = []
        for u, v, s in zip(cal.unknowns, self.x, self.std):
            if u.item in ("damping", "damping_per_mode"):
                start, value = float(np.exp(u.x0)), float(np.exp(v))
                determined = bool(s < 0.5)                      # ratio known to better than +-50 %
                kind = "ratio"
            else:
                start, value = 1.0, float(np.exp(v))
                determined = bool(s < NOT_DETERMINED * cal.prior_std)
                kind = "factor"
            rows.append({"item": u.item, "label": u.label, "index": u.index, "kind": kind, "from": start,
                         "to": value, "std": float(value * s), "relative_std": float(s),
                         "determined": determined})
        return rows

    def to_dict(self) -> dict:
        cal = self.calibration
        b0, b1 = cal.base, self.bridge
        return {
            "update": cal.update, "update_modes": cal.update_modes, "prior_std": cal.prior_std,
            "items": self.items(),
            "frequencies_hz": {"from": b0.frequencies_hz.tolist(), "to": b1.frequencies_hz.tolist()},
            "damping_ratios": {"from": b0.damping_ratios.tolist(), "to": b1.damping_ratios.tolist()},
            "sensors": cal.sensors,
            "runs": [{"name": r.name, "objective_initial": a, "objective": b}
                     for r, a, b in zip(cal.runs, self.objective_initial_per_run, self.objective_per_run)],
            "objective": self.objective, "noise_std": self.noise_std,
            "evaluations": self.evaluations, "elapsed_s": self.elapsed_s,
            "regularisation": "Gaussian prior on the log factors toward the initial model, relative std prior_std; "
                              "noise variance from an unregularised first pass (empirical Bayes); no prior on damping",
        }


def calibrate(cal: Calibration, max_iterations: int = 100) -> CalibrationResult:
    """Fit the calibration problem (two passes: unregularised for s^2, then with the prior)."""
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    x0 = cal.x0
    lo = np.array([u.lower for u in cal.unknowns])
    hi = np.array([u.upper for u in cal.unknowns])
    prior = np.array([u.prior for u in cal.unknowns])
    initial = cal.objective_per_run(x0)
    kw = dict(bounds=(lo, hi), method="trf", x_scale=1.0, diff_step=1e-6, xtol=1e-12, ftol=1e-12, gtol=1e-12,
              max_nfev=max_iterations)
    first = least_squares(cal.data_residuals, x0, **kw)
    r = cal.data_residuals(first.x)
    n, p = r.size, x0.size
    s = float(np.sqrt(max(r @ r / max(n - p, 1), 1e-30)))

    def fun(x):
        pr = (x - x0)[prior] * s / cal.prior_std
        return np.concatenate([cal.data_residuals(x), pr])

    sol = least_squares(fun, first.x, **kw)
    J = sol.jac
    try:
        cov = s * s * np.linalg.inv(J.T @ J)
        std = np.sqrt(np.abs(np.diag(cov)))
    except np.linalg.LinAlgError:
        std = np.full(p, np.inf)
    per_run = cal.objective_per_run(sol.x)
    return CalibrationResult(cal, sol.x, std, s, float(sum(per_run)), per_run, initial, cal.evaluations,
                             time.perf_counter() - t0)
