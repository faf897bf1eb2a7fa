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
default 0.3; for sensor gains ``gain_prior_std``, default 0.05, a lab calibration's tolerance)
toward the initial model -- empirical Bayes: the data's noise variance s^2 is first estimated by
an unregularised fit, then the prior rows (x - x0) s / prior_std are added and the fit repeated
from the initial model. Damping ratios carry no prior (the initial value is usually a guess). Solver:
scipy's least_squares (trust-region reflective, bounded), forward differences.

Uncertainty: Cov = s^2 (J^T J)^-1 with the prior rows in J; an item whose std is more than half
its prior std is reported as *not determined by the runs* (the prior, not the data, holds it).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from vbident.bridge.modal import ModalBridge
from vbident.simulate import Crossing

UPDATE_ITEMS = ("stiffness", "frequencies", "mass", "damping", "damping_per_mode", "gain")
FACTOR_BOUNDS = {"stiffness": (0.25, 4.0), "frequencies": (0.5, 2.0), "mass": (0.25, 4.0), "gain": (0.5, 2.0),
                 "fe": (0.25, 4.0)}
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
    prior_sd: float | None       # std of the Gaussian prior on the search variable, None: no prior


def simulate_runs(bridge, runs: list[Run], sensors: list[str], gains=None, road=None) -> list[np.ndarray]:
    """The (S, T) record of the channels ``sensors`` of every run, simulated on ``bridge`` (and
    on ``road`` instead of each run's own, if given), each channel times its gain."""
    g = np.ones(len(sensors)) if gains is None else np.asarray(gains, dtype=float)
    out = []
    for run in runs:
        c = run.crossing
        cr = Crossing(bridge, c.vehicles, c.sensors, c.road if road is None else road, dt=c.dt,
                      duration=c.duration, integrator=c.integrator,
                      substeps=c.substeps if road is None else None, quasi_static_above=c.quasi_static_above)
        names = [s.name for s in cr.sensors]
        out.append(g[:, None] * cr.simulate(record_states=False).responses[0][[names.index(s) for s in sensors]])
    return out


def fe_parameters(model) -> tuple[str, ...]:
    """The inputs of a finite-element model (vbident.bridge.fe) that ``fe:<field>`` may update:
    its positive float material and section fields (moduli, densities, thicknesses, section
    properties), not the geometry of the mesh, the counts or the damping."""
    skip = {"damping_ratio", "poisson_ratio", "span", "length", "width", "girder_spacing", "overhang"}
    return tuple(f.name for f in dataclasses.fields(model)
                 if f.name not in skip and isinstance(getattr(model, f.name), float) and getattr(model, f.name) > 0)


def as_modal(bridge) -> ModalBridge:
    return bridge if isinstance(bridge, ModalBridge) else bridge.to_modal()


class Calibration:
    """The calibration problem: unknowns, residuals, the updated bridge of a parameter vector."""

    def __init__(self, bridge, runs: list[Run], sensors: list[str], update: list[str], update_modes: int | None = None,
                 prior_std: float = 0.3, gain_prior_std: float = 0.05, road: "RoadBasis | None" = None,
                 road_noise_std: float | None = None, fe_model=None):
        self.fe_model = fe_model
        fe_fields = fe_parameters(fe_model) if fe_model is not None else ()
        bad = [u for u in update if u not in UPDATE_ITEMS and not u.startswith("fe:")]
        if bad:
            raise ValueError(f"update: {bad[0]!r} is not supported (allowed: {', '.join(UPDATE_ITEMS)}, and "
                             "fe:<field> of a slab or girder model)")
        for u in update:
            if u.startswith("fe:") and u[3:] not in fe_fields:
                raise ValueError(f"update: {u!r}: " + (f"not a material or section input of the {type(fe_model).__name__} "
                                 f"(allowed: {', '.join('fe:' + f for f in fe_fields)})" if fe_model is not None else
                                 "fe:<field> items need a finite-element bridge ([bridge] kind = \"slab\" or \"girder\")"))
        if not update:
            raise ValueError("update: give at least one item (allowed: " + ", ".join(UPDATE_ITEMS) + ")")
        if len(set(update)) != len(update):
            raise ValueError(f"update: an item is listed twice in {update!r}")
        if "stiffness" in update and "frequencies" in update:
            raise ValueError("update: 'stiffness' and 'frequencies' together are redundant (one factor on all "
                             "modes vs one per mode): choose one")
        if "damping" in update and "damping_per_mode" in update:
            raise ValueError("update: 'damping' and 'damping_per_mode' together are redundant: choose one")
        for key, val in (("prior_std", prior_std), ("gain_prior_std", gain_prior_std)):
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"{key}: {val!r} must be > 0")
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
        self.gain_prior_std = float(gain_prior_std)
        z0 = self.base.damping_ratios
        unknowns: list[Unknown] = []
        for item in update:
            if item in ("stiffness", "mass"):
                lo, hi = FACTOR_BOUNDS[item]
                unknowns.append(Unknown(item, None, item, 0.0, np.log(lo), np.log(hi), self.prior_std))
            elif item == "frequencies":
                lo, hi = FACTOR_BOUNDS[item]
                unknowns += [Unknown(item, n, f"frequency {n + 1}", 0.0, np.log(lo), np.log(hi), self.prior_std)
                             for n in range(k)]
            elif item == "gain":
                lo, hi = FACTOR_BOUNDS[item]
                unknowns += [Unknown(item, s, f"gain {name}", 0.0, np.log(lo), np.log(hi), self.gain_prior_std)
                             for s, name in enumerate(self.sensors)]
            elif item == "damping":
                start = float(np.mean(z0)) if np.mean(z0) > 0 else 0.01
                unknowns.append(Unknown(item, None, "damping ratio", np.log(np.clip(start, *DAMPING_BOUNDS)),
                                        *np.log(DAMPING_BOUNDS), None))
            elif item.startswith("fe:"):
                lo, hi = FACTOR_BOUNDS["fe"]
                unknowns.append(Unknown("fe", None, item[3:], 0.0, np.log(lo), np.log(hi), self.prior_std))
            else:
                unknowns += [Unknown(item, n, f"damping ratio {n + 1}",
                                     np.log(np.clip(z0[n] if z0[n] > 0 else 0.01, *DAMPING_BOUNDS)),
                                     *np.log(DAMPING_BOUNDS), None) for n in range(k)]
        self.unknowns = unknowns
        self.scales = [np.linalg.norm(r.measured, axis=1) for r in runs]
        self.evaluations = 0
        self._bands: dict = {}                     # cut-off (Hz) -> per run: filter, filtered record, norms
        # the road profiled out (variable projection): at every bridge, the MAP profile on the basis
        self.road = road
        if road is not None:
            if road_noise_std is None or not road_noise_std > 0:
                raise ValueError("a road basis needs the noise std of its estimate (road_noise_std > 0)")
            self._road_s2 = float(road_noise_std) ** 2
            self._A = [[Gk[c] / sc[c] for c in range(len(self.sensors))] for Gk, sc in zip(road.G, self.scales)]
            self._AtA = np.array([[a.T @ a for a in row] for row in self._A])            # (runs, S, N, N)
            self._Atm = np.array([[a.T @ (r.measured[c] / sc[c]) for c, a in enumerate(row)]
                                  for row, r, sc in zip(self._A, runs, self.scales)])    # (runs, S, N)
            self._L = np.linalg.cholesky(road.P).T                                       # P = L^T L
            self._zc = road.center if road.center is not None else np.zeros(road.x.size)
            self.runs = _with_road(runs, road.road(self._zc))

    @property
    def x0(self) -> np.ndarray:
        return np.array([u.x0 for u in self.unknowns])

    def _fe_base(self, x: np.ndarray) -> ModalBridge:
        """The initial model, or -- with fe: items -- the finite-element model rebuilt with those
        inputs times their factors (the last few builds are kept: a finite-difference step in
        another item reuses them)."""
        fe_items = [(u.label, v) for u, v in zip(self.unknowns, x) if u.item == "fe"]
        if not fe_items:
            return self.base
        key = tuple(float(v) for _, v in fe_items)
        cache = self.__dict__.setdefault("_fe_cache", {})
        if key not in cache:
            from vbident.bridge import fe
            model = dataclasses.replace(self.fe_model, **{f: getattr(self.fe_model, f) * float(np.exp(v))
                                                          for f, v in fe_items})
            build = fe.slab_bridge if isinstance(model, fe.SlabModel) else fe.girder_bridge
            if len(cache) >= 8:
                cache.pop(next(iter(cache)))
            cache[key] = build(model, use_cache=False)
        return cache[key]

    def bridge_of(self, x: np.ndarray) -> ModalBridge:
        b = self._fe_base(x)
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
        self.evaluations += len(self.runs)
        return simulate_runs(self.bridge_of(x), self.runs, self.sensors, self.gains(x))

    def _residuals(self, x: np.ndarray, band: float | None = None) -> tuple[list[np.ndarray], np.ndarray | None]:
        """Normalised residuals (S, T) of every run and, with a road basis, the MAP profile for
        this bridge (None without); with ``band`` (Hz, a continuation stage) of the records
        low-passed below it."""
        sims = self.simulate(x)
        z = None
        if self.road is not None:
            # the records are simulated on the current estimate z_c; a change dz of the profile adds
            # G dz (G of the last road basis): dz is the MAP of the linearised problem, so at a fixed
            # point (z = z_c, G at this bridge) this is the joint optimum of bridge and road
            g = self.gains(x)
            on_zc = [s / g[:, None] for s in sims]
            zc = self._zc
            H = self._road_s2 * self.road.P + np.einsum("c,kcij->ij", g**2, self._AtA)
            rhs = np.einsum("c,kci->i", g, self._Atm) - self._road_s2 * (self.road.P @ zc)
            for k, row in enumerate(self._A):
                for c, a in enumerate(row):
                    rhs -= g[c] ** 2 * (a.T @ (on_zc[k][c] / self.scales[k][c]))
            dz = np.linalg.solve(H, rhs)
            z = zc + dz
            sims = [g[:, None] * (f + Gk @ dz) for f, Gk in zip(on_zc, self.road.G)]
        if band is not None:                       # a continuation stage: both sides low-passed
            from scipy.signal import sosfiltfilt
            return [(sosfiltfilt(sos, s, axis=-1) - m) / sc[:, None]
                    for s, (sos, m, sc) in zip(sims, self._band_filters(band))], z
        return [(s - run.measured) / sc[:, None] for s, run, sc in zip(sims, self.runs, self.scales)], z

    def _band_filters(self, band: float):
        """Per run: the 4th-order Butterworth low-pass at ``band`` (Hz), the filtered measured
        record and its per-channel norms (cached per band)."""
        from scipy.signal import butter, sosfiltfilt
        if band not in self._bands:
            out = []
            for run in self.runs:
                fs = 1.0 / run.crossing.dt
                if not 0 < band < fs / 2:
                    raise ValueError(f"continuation: {band!r} Hz is not below run {run.name!r}'s Nyquist "
                                     f"frequency ({fs / 2:g} Hz)")
                sos = butter(4, band, fs=fs, output="sos")
                m = sosfiltfilt(sos, run.measured, axis=-1)
                out.append((sos, m, np.maximum(np.linalg.norm(m, axis=1), 1e-300)))
            self._bands[band] = out
        return self._bands[band]

    def run_residuals(self, x: np.ndarray) -> list[np.ndarray]:
        """Normalised residuals (S, T) of every run (identify's: each channel by its measured norm);
        with a road basis, on the MAP profile for this bridge."""
        return self._residuals(x)[0]

    def data_residuals(self, x: np.ndarray, band: float | None = None) -> np.ndarray:
        runs, z = self._residuals(x, band)
        r = np.concatenate([r.ravel() for r in runs])
        if z is not None:                          # the profile's prior rows, s L z
            r = np.concatenate([r, np.sqrt(self._road_s2) * (self._L @ z)])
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
    continuation: tuple[float, ...] = ()   # the low-passed stages' cut-offs (Hz) before the full band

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
                determined = bool(s < NOT_DETERMINED * u.prior_sd)
                kind = "factor"
            rows.append({"item": u.item, "label": u.label, "index": u.index, "kind": kind, "from": start,
                         "to": value, "std": float(value * s), "relative_std": float(s),
                         "determined": determined})
            if u.item == "fe":                             # the finite-element input itself
                initial = float(getattr(cal.fe_model, u.label))
                rows[-1].update(label=f"fe:{u.label}", input_from=initial, input_to=initial * value)
        return rows

    def to_dict(self) -> dict:
        cal = self.calibration
        b0, b1 = cal.base, self.bridge
        return {
            "update": cal.update, "update_modes": cal.update_modes, "prior_std": cal.prior_std,
            "gain_prior_std": cal.gain_prior_std,
            "items": self.items(),
            "frequencies_hz": {"from": b0.frequencies_hz.tolist(), "to": b1.frequencies_hz.tolist()},
            "damping_ratios": {"from": b0.damping_ratios.tolist(), "to": b1.damping_ratios.tolist()},
            "sensors": cal.sensors,
            "runs": [{"name": r.name, "objective_initial": a, "objective": b}
                     for r, a, b in zip(cal.runs, self.objective_initial_per_run, self.objective_per_run)],
            "objective": self.objective, "noise_std": self.noise_std,
            "evaluations": self.evaluations, "elapsed_s": self.elapsed_s,
            "continuation_hz": list(self.continuation),
            "regularisation": "Gaussian prior on the log factors toward the initial model, relative std prior_std "
                              "(gains: gain_prior_std); "
                              "noise variance from an unregularised first pass (empirical Bayes); no prior on damping",
        }


FREQUENCY_ITEMS = ("stiffness", "frequencies", "mass", "fe")
"""Update items that move the bridge's frequencies (and so can skip a cycle of its free vibration)."""


def default_continuation(cal: Calibration) -> tuple[float, ...]:
    """The continuation ``calibrate`` takes unless told: when an item moves the frequencies
    (``FREQUENCY_ITEMS``), one low-passed stage at half the initial model's fundamental
    frequency (``CONTINUATION_FRACTION``), if that is below every run's Nyquist frequency; none
    otherwise, and none with an estimated road."""
    if cal.road is None and any(u.item in FREQUENCY_ITEMS for u in cal.unknowns):
        cut = CONTINUATION_FRACTION * float(cal.base.frequencies_hz[0])
        if all(cut < 0.5 / r.crossing.dt for r in cal.runs):
            return (cut,)
    return ()


CONTINUATION_FRACTION = 0.5
"""Default continuation cut-off, as a fraction of the initial model's fundamental frequency.
Below it the records are the quasi-static response, smooth in the model's inputs; the full
band's free vibration puts a few per cent of frequency error out of phase with the measurement
(cycle skipping), and the least squares stops in a side minimum. The Table 11 girder study
(docs/calibration.md, three ``fe:`` moduli): without it J 25 -> 19.1 in a side minimum, with it
(2.7 Hz) J -> 0.022 at the noise, the moduli within 1 %. The undamped 30 m beam 2.2x stiffer
than the model (tests/test_calibrate.py): without it the stiffness stops at 2.00, with it 2.20,
in 82 instead of 410 simulations."""


def calibrate(cal: Calibration, max_iterations: int = 100, continuation=None) -> CalibrationResult:
    """Fit the calibration problem: the continuation stages (least squares on the records
    low-passed at each cut-off, ascending; default :func:`default_continuation`), then two
    full-band passes (unregularised for s^2, then with the prior)."""
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    x0 = cal.x0
    lo = np.array([u.lower for u in cal.unknowns])
    hi = np.array([u.upper for u in cal.unknowns])
    prior = np.array([u.prior_sd is not None for u in cal.unknowns])
    sd = np.array([u.prior_sd for u in cal.unknowns if u.prior_sd is not None])
    initial = cal.objective_per_run(x0)
    kw = dict(bounds=(lo, hi), method="trf", x_scale=1.0, diff_step=1e-6, xtol=1e-12, ftol=1e-12, gtol=1e-12,
              max_nfev=max_iterations)
    cuts = tuple(default_continuation(cal) if continuation is None else continuation)
    if any(not (np.isfinite(c) and c > 0) for c in cuts) or list(cuts) != sorted(cuts):
        raise ValueError(f"continuation: cut-offs must be positive and ascending (Hz), got {list(cuts)}")
    if cuts and cal.road is not None:
        raise ValueError("continuation: not with an estimated road (the road's basis is full-band)")
    start = x0
    for cut in cuts:
        start = least_squares(cal.data_residuals, start, args=(float(cut),), **kw).x
    first = least_squares(cal.data_residuals, start, **kw)
    r = cal.data_residuals(first.x)
    n, p = r.size, x0.size
    s = float(np.sqrt(max(r @ r / max(n - p, 1), 1e-30)))

    def fun(x):
        pr = (x - x0)[prior] * s / sd
        return np.concatenate([cal.data_residuals(x), pr])

    # from the unregularised optimum and from the initial model (the first pass may have drifted
    # along a direction only the prior pins): the lower regularised objective wins
    starts = (first.x,) if any(u.item == "fe" for u in cal.unknowns) or cuts else (first.x, x0)  # FE builds are dear
    sol = min((least_squares(fun, start, **kw) for start in starts), key=lambda r: r.cost)
    J = sol.jac
    try:
        cov = s * s * np.linalg.inv(J.T @ J)
        std = np.sqrt(np.abs(np.diag(cov)))
    except np.linalg.LinAlgError:
        std = np.full(p, np.inf)
    per_run = cal.objective_per_run(sol.x)
    return CalibrationResult(cal, sol.x, std, s, float(sum(per_run)), per_run, initial, cal.evaluations,
                             time.perf_counter() - t0, cuts)


# ---------------------------------------------------------------------------- the road
ROAD_SPACING = 0.1
"""Default spacing (m) of the estimated profile's nodes. A class C road under a half car on the
30 m beam, reference-solver data: 0.25 m leaves 12x the noise in the misfit (the profile's
shorter waves still shake the wheels), 0.1 m reaches the noise (tests/test_calibrate.py)."""
ROAD_MARGIN = 30.0
"""The written profile reaches this far (m) before and after the nodes the runs determine, held
level with the first and the last of them, so that longer vehicles and earlier starts than the
calibration truck's stay on it."""
ROAD_PROBE = 1e-3
"""Height (m) of the probe bump each node's response is computed with (small enough that no
wheel leaves the road; the response is linear in the profile)."""


@dataclass(frozen=True)
class RoadEstimate:
    """The profile estimated from calibration runs (:func:`estimate_road`).

    ``x``, ``elevation`` (m): the nodes and the MAP profile (cubic spline between nodes, as
    :class:`~vbident.road.ProfileRoad` reads it); ``std``: each node's posterior std (m; NaN on
    the ROAD_MARGIN before and after the nodes that move the bridge, held level with the first
    and the last of them, 1 m apart);
    ``roughness``: the ISO 8608 Gd(0.1 cycle/m) of the prior (m^3); ``noise_std``: the estimated
    std of the normalised residuals; ``objective_per_run``: sum of squared normalised residuals
    of each run with the estimate (``objective_initial_per_run``: with the runs' own road);
    ``simulations``; ``elapsed_s``.
    """

    x: np.ndarray
    elevation: np.ndarray
    std: np.ndarray
    roughness: float
    noise_std: float
    objective_per_run: list[float]
    objective_initial_per_run: list[float]
    simulations: int
    elapsed_s: float

    def road(self):
        from vbident.road import ProfileRoad
        return ProfileRoad(self.x, self.elevation, source="estimated road profile")

    def to_csv(self, path) -> None:
        with open(path, "w") as f:
            f.write("x,elevation\n")
            for a, b in zip(self.x, self.elevation):
                f.write(f"{float(a)!r},{float(b)!r}\n")

    def to_dict(self) -> dict:
        return {"nodes": int(self.x.size), "x_from": float(self.x[0]), "x_to": float(self.x[-1]),
                "spacing": float(self.x[1] - self.x[0]), "roughness_prior_m3": self.roughness,
                "rms_elevation_m": float(np.sqrt(np.mean(self.elevation**2))),
                "estimated_nodes": int(np.sum(np.isfinite(self.std))),
                "mean_std_m": float(np.nanmean(self.std)), "noise_std": self.noise_std,
                "runs": [{"objective_initial": a, "objective": b}
                         for a, b in zip(self.objective_initial_per_run, self.objective_per_run)],
                "simulations": self.simulations, "elapsed_s": self.elapsed_s,
                "regularisation": "Gaussian prior of ISO 8608 roughness: first differences of the profile "
                                  "N(0, pi Gd n0^2 h), n0 = 0.1 cycle/m (a Wiener profile with Gd(n) = Gd (n/n0)^-2); "
                                  "noise variance re-estimated from the residual (n - trace of the hat matrix)"}


def _reference_x(vehicle, t: np.ndarray) -> np.ndarray:
    """The vehicle's reference point x(t) (its wheels are at x(t) + their offsets)."""
    from vbident.interaction import Motion
    return Motion(vehicle.x0, vehicle.speed, vehicle.acceleration, vehicle.speed_profile).at(t)[0]


def wheel_path_span(runs: list[Run]) -> tuple[float, float, float]:
    """(lo, hi, end) over every run: the smallest x a wheel reaches, the largest x a wheel
    reaches while some wheel is still on the bridge (the road beyond no longer moves the
    bridge), and the largest x a wheel reaches during the record (m)."""
    lo, hi, end = np.inf, -np.inf, -np.inf
    for run in runs:
        c = run.crossing
        t = c.time
        X = np.concatenate([_reference_x(v, t)[:, None] + v.wheel_offsets()[0][None, :] for v in c.vehicles],
                           axis=1)                                                               # (T, wheels)
        on = np.any((X >= c.bridge.x_start) & (X <= c.bridge.x_end), axis=1)
        lo, end = min(lo, X.min()), max(end, X.max())
        hi = max(hi, X[on].max() if np.any(on) else X.min())
    return float(lo), float(hi), float(end)


@dataclass(frozen=True)
class RoadBasis:
    """The records of every run as an affine function of the profile's nodes, on one bridge:
    run k's (S, T) record = ``flat[k] + G[k] @ z`` (both without sensor gains), and the prior
    precision ``P`` of z (:func:`estimate_road`)."""

    x: np.ndarray                    # (N,) the estimated nodes
    head: np.ndarray                 # nodes before them and after them (1 m apart), where the runs do not
    tail: np.ndarray                 # determine the road: held level with the first and the last node
    flat: list[np.ndarray]
    G: list[np.ndarray]              # (S, T, N) per run
    P: np.ndarray                    # (N, N)
    center: np.ndarray | None = None  # the node values of the estimate (estimate_road), or None

    def elevation(self, z) -> tuple[np.ndarray, np.ndarray]:
        """(x, elevation) of the whole profile with node values z."""
        return (np.concatenate([self.head, self.x, self.tail]),
                np.concatenate([np.full(self.head.size, z[0]), z, np.full(self.tail.size, z[-1])]))

    def road(self, z):
        from vbident.road import ProfileRoad
        return ProfileRoad(*self.elevation(z), source="estimated road profile")

    def flat_road(self):
        return self.road(np.zeros(self.x.size))


def road_basis(bridge, runs: list[Run], sensors: list[str], *, roughness: float,
               spacing: float = ROAD_SPACING) -> RoadBasis:
    """:class:`RoadBasis` of the runs on ``bridge``: one simulation per node and run (a probe of
    ROAD_PROBE on that node), nodes every ``spacing`` m over the wheels' path."""
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"road_spacing: {spacing!r} must be > 0 (m)")
    if not (np.isfinite(roughness) and roughness > 0):
        raise ValueError(f"road roughness: {roughness!r} must be > 0 (m^3)")
    lo, hi, end = wheel_path_span(runs)
    x = np.arange(lo - 2 * spacing, hi + 3 * spacing, spacing)
    head = np.arange(x[0] - ROAD_MARGIN, x[0] - 0.5, 1.0)
    tail = np.arange(x[-1] + 1.0, max(end, x[-1]) + ROAD_MARGIN, 1.0)
    empty = RoadBasis(x, head, tail, [], [], np.zeros((0, 0)))
    flat = simulate_runs(bridge, runs, sensors, road=empty.flat_road())
    G = [np.empty(f.shape + (x.size,)) for f in flat]
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = ROAD_PROBE
        for Gk, a, a0 in zip(G, simulate_runs(bridge, runs, sensors, road=empty.road(e)), flat):
            Gk[:, :, j] = (a - a0) / ROAD_PROBE
    D = np.diff(np.eye(x.size), axis=0)
    q = np.pi * roughness * 0.1**2
    P = D.T @ D / (q * spacing) + np.full((x.size, x.size), 1.0 / x.size**2)   # increments + the level
    return RoadBasis(x, head, tail, flat, G, P)


def estimate_road(bridge, runs: list[Run], sensors: list[str], *, roughness: float, spacing: float = ROAD_SPACING,
                  gains=None, iterations: int = 4) -> tuple[RoadEstimate, RoadBasis]:
    """The road profile under the wheels from runs of known vehicles on a known (calibrated)
    bridge: a linear, regularised least-squares problem. Returns the estimate and its basis.

    The coupled response is linear in the profile as long as every wheel stays on the road, so
    with the profile a cubic spline through nodes z_j (every ``spacing`` m over the wheels'
    path, :func:`wheel_path_span`) the simulated record of each run is r_0 + G z, with r_0 the
    record on a flat road and G's columns the records with a probe of ROAD_PROBE on one node
    (:func:`road_basis`, one simulation per node and run). With every channel normalised by its
    measured norm (as in identify and :class:`Calibration`), the estimate is the MAP of

        || W (r_0 + G z - m) ||^2 / s^2  +  sum_j (z_j+1 - z_j)^2 / (q h)  +  z_mean^2 / (1 m)^2

    The prior is the ISO 8608 spectrum Gd(n) = Gd (n/n0)^-2 read as a Wiener process: its
    increments over h have variance q h with q = pi Gd n0^2 (``roughness`` = Gd at n0 = 0.1
    cycle/m, e.g. the class the road is believed to be). The profile's level (and its mean slope)
    barely changes the bridge's response; the last term holds the level. The noise variance
    s^2 is re-estimated ``iterations`` times from the residual, ||r||^2 / (n - trace H).
    """
    t0 = time.perf_counter()
    basis = road_basis(bridge, runs, sensors, roughness=roughness, spacing=spacing)
    x = basis.x
    g = np.ones(len(sensors)) if gains is None else np.asarray(gains, dtype=float)
    scales = [np.linalg.norm(r.measured, axis=1)[:, None] for r in runs]
    b = np.concatenate([((r.measured - g[:, None] * a) / sc).ravel() for r, a, sc in zip(runs, basis.flat, scales)])
    G = np.concatenate([(g[:, None, None] * Gk / sc[:, :, None]).reshape(-1, x.size)
                        for Gk, sc in zip(basis.G, scales)])
    GtG, Gtb = G.T @ G, G.T @ b
    s2 = float(b @ b) / b.size
    for _ in range(max(1, int(iterations))):
        A = GtG / s2 + basis.P
        z = np.linalg.solve(A, Gtb / s2)
        r = b - G @ z
        dof = b.size - float(np.trace(np.linalg.solve(A, GtG / s2)))
        s2 = max(float(r @ r) / max(dof, 1.0), 1e-30)
    A = GtG / s2 + basis.P
    z = np.linalg.solve(A, Gtb / s2)
    std = np.sqrt(np.abs(np.diag(np.linalg.inv(A))))
    initial = [float(np.sum(((run.measured - s) / sc) ** 2)) for run, s, sc in
               zip(runs, simulate_runs(bridge, runs, sensors, g), scales)]
    final = [float(np.sum(((run.measured - g[:, None] * (a + Gk @ z)) / sc) ** 2))
             for run, a, Gk, sc in zip(runs, basis.flat, basis.G, scales)]
    xs, zs = basis.elevation(z)
    std = np.concatenate([np.full(basis.head.size, np.nan), std, np.full(basis.tail.size, np.nan)])
    est = RoadEstimate(xs, zs, std, float(roughness), float(np.sqrt(s2)), final, initial,
                       len(runs) * (x.size + 2), time.perf_counter() - t0)
    return est, dataclasses.replace(basis, center=z)



# ---------------------------------------------------------------------------- influence lines
INFLUENCE_SPACING = 0.25
"""Default spacing (m) of the calibrated influence lines' nodes."""


def influence_lines_from_runs(runs: list[Run], sensors: list[str], kinds: list[str], x_end: float,
                              spacing: float = INFLUENCE_SPACING):
    """The B-WIM influence lines of the displacement and strain channels among ``sensors``,
    measured from the runs (:func:`vbident.monitor.bwim.influence_from_runs`): every axle of the
    runs' known vehicles at its position and static load, one lane per run (its first
    vehicle's y; the others must be in the same lane). None if no channel has a static line."""
    from vbident.monitor.bwim import InfluenceLines, influence_from_runs, vehicle_axles
    static = [k for k, kind in enumerate(kinds) if kind in ("displacement", "strain")]
    if not static:
        return None
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"influence_spacing: {spacing!r} must be > 0 (m)")
    data = []
    for r, run in enumerate(runs):
        vs = run.crossing.vehicles
        lane = vs[0].y
        if any(abs(v.y - lane) > InfluenceLines.LANE_TOLERANCE for v in vs):
            raise ValueError(f"runs[{r}]: the influence lines need every vehicle of a run in one lane "
                             f"(y = {', '.join(f'{v.y:g}' for v in vs)} m)")
        axles = []
        for v in vs:
            x = _reference_x(v, run.crossing.time)
            spacings, loads = vehicle_axles(v)
            d = np.concatenate([[0.0], np.cumsum(spacings)])
            front = float(v.wheel_offsets()[0].max())
            axles += [(x + front - di, load) for di, load in zip(d, loads)]
        data.append((run.measured[static], run.crossing.time, lane, axles))
    n = max(3, int(round(x_end / spacing)) + 1)
    return influence_from_runs(data, [sensors[k] for k in static], np.linspace(0.0, x_end, n))


# ---------------------------------------------------------------------------- the scenario
@dataclass(frozen=True)
class ScenarioCalibration:
    """What ``vbident calibrate`` produces (:func:`calibrate_scenario`)."""

    bridge: CalibrationResult | None
    road: RoadEstimate | None
    influence: object | None            # vbident.monitor.bwim.InfluenceLines
    sensors: list[str]
    rounds: int = 1

    def gains(self) -> dict[str, float]:
        if self.bridge is None:
            return {}
        g = self.bridge.calibration.gains(self.bridge.x)
        return {n: float(v) for n, v in zip(self.sensors, g) if "gain" in self.bridge.calibration.update}


def scenario_runs(built, source: str) -> tuple[list[Run], list[str], list[str]]:
    """The calibration runs of a built scenario with a ``[calibrate]`` table: (runs, channel
    names, their kinds). Refuses (ScenarioError) what a calibration cannot use."""
    import dataclasses
    import warnings

    from vbident.errors import ScenarioError
    from vbident.measured import measured_time_span, read_measured_csv
    from vbident.vehicles import resolve_model

    spec = built.spec.calibrate
    if spec is None:
        raise ScenarioError(f"{source}: calibrate: missing (a [calibrate] table with update and [[calibrate.runs]])")
    for i, v in enumerate(built.spec.vehicles):
        given = dict(v.model_extra or {})
        missing = sorted({k.split("[")[0] for k in resolve_model(v.model, given)[0].parameters}
                         - {k.split("[")[0] for k in given})
        if missing:
            raise ScenarioError(f"{source}: vehicles[{i}]: a calibration vehicle must be known: give every parameter "
                                f"of model {v.model!r}; missing: {', '.join(missing)}")
    names = [s.name for s in built.sensors]
    sensors = spec.sensors if spec.sensors is not None else names
    for k, n in enumerate(sensors):
        if n not in names:
            raise ScenarioError(f"{source}: calibrate.sensors[{k}]: {n!r} is not a sensor (sensors: {', '.join(names)})")
    kinds = [next(s.kind for s in built.sensors if s.name == n) for n in sensors]
    runs = []
    ref_x, ref_y = built.vehicles[0].x0, built.vehicles[0].y
    for k, r in enumerate(spec.runs):
        path = built.base_dir / r.measured
        where = f"{source}: calibrate.runs[{k}].measured"
        if not path.is_file():
            raise ScenarioError(f"{where}: {str(path)!r} does not exist (relative to the scenario's folder)"
                                if not path.exists() else f"{where}: {str(path)!r} is not a file")
        x0 = ref_x if r.x0 is None else r.x0
        y0 = ref_y if r.y is None else r.y
        vehicles = [dataclasses.replace(v, speed=r.speed, x0=x0 + (v.x0 - ref_x), y=y0 + (v.y - ref_y))
                    for v in built.vehicles]
        duration = r.duration if r.duration is not None else measured_time_span(path)[1]
        try:
            cr = Crossing(built.bridge, vehicles, built.sensors, built.road,
                          dt=built.dt, duration=duration, **built.integration())
        except ValueError as exc:
            raise ScenarioError(f"{source}: calibrate.runs[{k}]: {exc}") from None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            data = read_measured_csv(path, sensors, cr.time, kinds=kinds)
        for w in caught:
            warnings.warn(str(w.message), stacklevel=2)
        runs.append(Run(r.measured, cr, data.values))
    return runs, sensors, kinds


def _with_road(runs: list[Run], road) -> list[Run]:
    return [Run(r.name, Crossing(r.crossing.bridge, r.crossing.vehicles, r.crossing.sensors, road, dt=r.crossing.dt,
                                 duration=r.crossing.duration, integrator=r.crossing.integrator,
                                 quasi_static_above=r.crossing.quasi_static_above), r.measured) for r in runs]


def road_prior(built, source: str) -> float:
    """Gd(0.1 cycle/m) (m^3) of the road prior: ``[calibrate] road_class`` or the scenario's
    ISO 8608 ``[road]``."""
    from vbident.errors import ScenarioError
    from vbident.road import roughness_of_class
    spec = built.spec.calibrate
    if spec.road_class is not None:
        return roughness_of_class(spec.road_class)
    r = built.spec.road
    if r.kind == "iso8608":
        if r.roughness is None:
            return roughness_of_class(r.road_class)           # a class is defined at 0.1 cycle/m
        return float(r.roughness * (r.n0 / 0.1) ** 2)         # Gd(n0) (n0 / 0.1)^2 = Gd(0.1)
    raise ScenarioError(f"{source}: calibrate.road_class: missing -- the road estimate needs the ISO 8608 class the "
                        f"road is believed to be (A..H) as its prior, and [road] is {r.kind!r}")


ROUND_TOLERANCE = 1e-3
"""Bridge and road fitted in turn stop when no search variable (log factor or log damping
ratio) moves by more than this between rounds (0.1 %)."""


@dataclass(frozen=True)
class JointResult:
    """:func:`calibrate_bridge_and_road`'s result: the bridge's fit (None without ``update``), the
    road estimate (None without ``roughness``) and the rounds taken."""

    bridge: CalibrationResult | None
    road: RoadEstimate | None
    rounds: int


def calibrate_bridge_and_road(initial_bridge, runs: list[Run], sensors: list[str], update: list[str], *,
                              roughness: float | None = None, road_spacing: float = ROAD_SPACING,
                              rounds: int = 8, update_modes: int | None = None, prior_std: float = 0.3,
                              gain_prior_std: float = 0.05, max_iterations: int = 100, fe_model=None,
                              continuation=None, status=None) -> JointResult:
    """The bridge (``update``) and, with ``roughness`` (the road prior's Gd(0.1), m^3), the road.

    Both unknown: in rounds, the road on the current bridge (:func:`estimate_road`, which also
    gives the records' basis G there), then the bridge with the road's *change* profiled out --
    at every bridge the records are simulated on the current profile z_c and a change dz adds
    G dz, dz the MAP of that linear problem -- until no bridge variable moves by more than
    ROUND_TOLERANCE (at that fixed point G belongs to the final bridge, so it is the joint
    optimum), at most ``rounds`` times; then the road once more on the final bridge. On the 30 m
    beam 15 % stiffer and twice as damped as the model, with a class C road the model does not
    know, this converges in six rounds to the truth (tests/test_calibrate.py); a fixed G, or the
    road and bridge fitted in turn each on the other's last value, stall at a wrong fixed point.
    """
    say = status or (lambda text: None)
    bridge, bridge_result, road_est, basis, gains, previous = as_modal(initial_bridge), None, None, None, None, None
    n_rounds = rounds if (roughness is not None and update) else 1
    done = 0
    for rnd in range(n_rounds):
        done = rnd + 1
        label = f" (round {rnd + 1}, at most {n_rounds})" if roughness is not None and update else ""
        if roughness is not None:
            say(f"estimating the road from {len(runs)} run(s){label}")
            road_est, basis = estimate_road(bridge, runs, sensors, roughness=roughness, spacing=road_spacing,
                                            gains=gains)
        if update:
            say(f"calibrating the bridge from {len(runs)} run(s){label}")
            cal = Calibration(initial_bridge, runs, sensors, list(update), update_modes, prior_std, gain_prior_std,
                              road=basis, road_noise_std=None if road_est is None else road_est.noise_std,
                              fe_model=fe_model)
            bridge_result = calibrate(cal, max_iterations, continuation if basis is None else ())
            bridge = bridge_result.bridge
            gains = cal.gains(bridge_result.x)
            if previous is not None and np.max(np.abs(bridge_result.x - previous)) < ROUND_TOLERANCE:
                break
            previous = bridge_result.x
    if roughness is not None and update:
        say(f"estimating the road from {len(runs)} run(s) (on the final bridge)")
        road_est, _ = estimate_road(bridge, runs, sensors, roughness=roughness, spacing=road_spacing, gains=gains)
    return JointResult(bridge_result, road_est, done)


def calibrate_scenario(built, source: str, status=None) -> ScenarioCalibration:
    """The whole ``vbident calibrate``: :func:`calibrate_bridge_and_road` with the scenario's
    ``[calibrate]`` choices, then the influence lines of the static channels from the runs (on
    the estimated road, if any). ``status(text)`` is told each step."""
    from vbident.errors import ScenarioError
    from vbident.scenario import fe_model_of
    spec = built.spec.calibrate
    runs, sensors, kinds = scenario_runs(built, source)
    gd = road_prior(built, source) if spec.road else None
    try:
        joint = calibrate_bridge_and_road(built.bridge, runs, sensors, list(spec.update), roughness=gd,
                                          road_spacing=spec.road_spacing, rounds=spec.road_rounds,
                                          update_modes=spec.update_modes, prior_std=spec.prior_std,
                                          gain_prior_std=spec.gain_prior_std, max_iterations=spec.max_iterations,
                                          continuation=spec.continuation,
                                          fe_model=fe_model_of(built.spec.bridge), status=status)
        if joint.road is not None:
            runs = _with_road(runs, joint.road.road())
        if status is not None:
            status("influence lines from the runs")
        lines = influence_lines_from_runs(runs, sensors, kinds, float(built.bridge.x_end), spec.influence_spacing)
    except ValueError as exc:
        raise ScenarioError(f"{source}: calibrate: {exc}") from None
    return ScenarioCalibration(joint.bridge, joint.road, lines, sensors, joint.rounds)
