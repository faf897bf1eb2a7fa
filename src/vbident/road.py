"""Road surface profiles (paper Section 2.3, Eq. 9-10).

A road is a function of the distance x along the bridge axis (the same x as the bridge: x = 0 at
the entry support; x < 0 is the approach). It returns the elevation ``r(x)`` (m, positive up)
and its slope ``dr/dx``; the tyre damper sees ``dr/dx * V`` (Eq. 16). The profile is
two-dimensional (the same under every wheel path), as in the paper.

ISO 8608 random profile
-----------------------
Displacement PSD (one-sided, m^3/cycle):

    Gd(n) = Gd(n0) (n / n0)^-2,    n_min <= n <= n_max           (Eq. 10)

Convention: **n0 = 0.1 cycle/m (ISO 8608)** unless ``n0`` is given. The paper (after Huang &
Wang 1992) uses n0 = 1/(2 pi) cycle/m; a roughness coefficient quoted at n0 = 1/(2 pi) is the
same road as ``Gd(0.1) = Gd(1/(2 pi)) * (1/(2 pi) / 0.1)^2 = 2.533 * Gd(1/(2 pi))``: pass
``n0=1/(2*pi)`` and the value as quoted, and it is converted.

A class letter means the ISO 8608 *geometric mean* of the class at n0 = 0.1 cycle/m:
A 16e-6, B 64e-6, C 256e-6, D 1024e-6, E 4096e-6, F 16384e-6, G 65536e-6, H 262144e-6 m^3.
The words of the paper map to the ISO classes: very_good = A, good = B, average = C, poor = D,
very_poor = E.

Synthesis (Eq. 9): ``r(x) = sum_k A_k cos(2 pi n_k x + theta_k)`` with ``harmonics`` equal
bands of width dn between the default cut-offs ``n_min = 0.01`` and ``n_max = 4.0`` cycle/m
(wavelengths 100 m to 0.25 m), n_k at the centre of band k and random phases theta_k uniform on
[0, 2 pi) from ``numpy.random.default_rng(seed)``. The amplitude is ``A_k = sqrt(2 P_k)`` with
P_k the exact integral of Gd over band k, so the variance of the profile is exactly the
band-limited variance ``Gd(n0) n0^2 (1/n_min - 1/n_max)``; with narrow bands this is Eq. 9's
``sqrt(2 Gd(n_k) dn)``.

Deterministic road features
---------------------------
A :class:`RoadFeature` is a ramp, a step (an expansion joint) or a bump of height ``h`` (m,
positive up; negative: a drop or a pothole) whose transition starts at ``x = x_f`` (the same
axis as above: negative on the approach) and lasts ``length = L > 0`` (m). With
``s = (x - x_f) / L`` clipped to [0, 1]:

    bump:  r_f(x) = h (1 - cos(2 pi s)) / 2 = h sin^2(pi s)       0 outside [x_f, x_f + L]  (C1)
    step:  r_f(x) = h (1 - cos(pi s)) / 2   = h sin^2(pi s / 2)   h for x >= x_f + L         (C1)
    ramp:  r_f(x) = h s                                           h for x >= x_f + L         (C0)

and their slopes ``h pi / L sin(2 pi s)``, ``h pi / (2 L) sin(pi s)`` and ``h / L`` on
[x_f, x_f + L), 0 elsewhere (at the ramp's two kinks the slope is the right-hand one). A step or
a ramp stays at ``h`` for every larger x: a settled approach slab is a ramp of negative height
followed by a step (or ramp) of the opposite height.

:class:`FeatureRoad` adds any number of features to any base road (smooth, ISO 8608, a
measured profile): ``r = r_base + sum_f r_f`` and likewise the slope. Its ``bandwidth`` (the
simulator's highest spatial frequency of the road, which sets the ``exact`` integrator's
substeps when an acceleration is measured) is the larger of the base's and
``max_f 2 / L_f`` (cycle/m). ``2 / L`` is the first zero of the bump's spectrum, the end of
its main lobe: 99.95 % of the bump's elevation energy and 98.9 % of its slope energy
lie below it (the step's slope, a half sine of length L: 99.76 %), so the shortest wavelength
the rule then resolves is half the feature's length and the cosine of the bump itself
(1 / L cycle/m) advances at most half of ``ROAD_PHASE_PER_STEP`` per step. A ramp's kinks
have no finite bandwidth (its slope spectrum decays as 1/n: 5 % of the slope energy lies
above 2 / L); the same rule is used for it, and the kinks are resolved only to the step:
the simulator holds the road linear over an internal step h_s, which is off by at most
``(h / L) V h_s / 4`` (m) during the one step that contains a kink.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from vbident import budget
from vbident.errors import DataFileError, InputError

ISO_N0 = 0.1
"""ISO 8608 reference wave number (cycle/m)."""

PAPER_N0 = 1.0 / (2.0 * np.pi)
"""The paper's reference wave number (cycle/m), Eq. 10."""

ISO_CLASSES = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}
"""Geometric mean Gd(n0 = 0.1 cycle/m) of each ISO 8608 class (m^3)."""

CLASS_WORDS = {"very_good": "A", "good": "B", "average": "C", "poor": "D", "very_poor": "E"}


def roughness_of_class(name: str) -> float:
    """Gd(0.1 cycle/m) of an ISO class letter (A..H) or word (good, average, ...), in m^3."""
    key = CLASS_WORDS.get(name.lower(), name.upper())
    if key not in ISO_CLASSES:
        allowed = ", ".join(list(ISO_CLASSES) + list(CLASS_WORDS))
        raise ValueError(f"unknown road class {name!r} (allowed: {allowed})")
    return ISO_CLASSES[key]


class Road:
    """What every road offers the simulator: :meth:`elevation` r(x) (m, positive up) and
    :meth:`slope` dr/dx at positions x (any shape), :attr:`bandwidth` (its highest spatial
    frequency, cycle/m: it sets the ``exact`` integrator's substeps when an acceleration is
    measured) and :meth:`tabulated` (the road the simulator evaluates over [lo, hi]: a faster
    equivalent, or the road itself where tabulating gains nothing)."""

    bandwidth = 0.0
    """Highest spatial frequency of the profile (cycle/m)."""

    def elevation(self, x) -> np.ndarray:
        """Elevation r(x) (m, positive up)."""
        raise NotImplementedError

    def slope(self, x) -> np.ndarray:
        """Slope dr/dx at x."""
        raise NotImplementedError

    def tabulated(self, lo: float, hi: float) -> "Road":
        """The road the simulator evaluates for wheels between x = ``lo`` and ``hi`` (m): this
        road itself (a road whose exact values are cheap needs no table)."""
        return self


class SmoothRoad(Road):
    """A perfectly smooth road: r = 0 everywhere."""

    bandwidth = 0.0
    """Highest spatial frequency of the profile (cycle/m)."""

    def elevation(self, x) -> np.ndarray:
        return np.zeros_like(np.asarray(x, dtype=float))

    def slope(self, x) -> np.ndarray:
        return np.zeros_like(np.asarray(x, dtype=float))


TABLE_STEP = 0.0025
"""Grid (m) on which the simulator tabulates a harmonic road before interpolating it."""


@dataclass(frozen=True)
class HarmonicRoad(Road):
    """A sum of cosines ``r(x) = sum A_k cos(2 pi n_k x + theta_k)`` (Eq. 9): ``wavenumbers``
    n_k (cycle/m), ``amplitudes`` A_k (m), ``phases`` theta_k (rad).

    :meth:`elevation` and :meth:`slope` sum the cosines exactly. The simulator evaluates the
    road under every wheel at every step for every kinematic case, so it uses
    :meth:`tabulated`: the exact sum on a ``TABLE_STEP`` = 2.5 mm grid (100 points per
    wavelength at the default n_max = 4 cycle/m), interpolated by a cubic spline: for a
    class B profile the error is 1.4e-9 of the peak elevation and 6.5e-7 of the peak slope.
    """

    wavenumbers: np.ndarray   # n_k, cycle/m
    amplitudes: np.ndarray    # A_k, m
    phases: np.ndarray        # theta_k, rad
    _table: dict = field(default_factory=dict, repr=False, compare=False)

    def tabulated(self, lo: float, hi: float):
        """A cubic-spline version of the road covering [lo, hi] (grown in 10 m blocks, cached)."""
        lo, hi = np.floor(lo / 10.0) * 10.0, np.ceil(hi / 10.0) * 10.0 + 10.0
        t = self._table.get("spline")
        if t is None or lo < t[0] or hi > t[1]:
            if t is not None:
                lo, hi = min(lo, t[0]), max(hi, t[1])
            x = np.arange(lo, hi + TABLE_STEP / 2, TABLE_STEP)
            spline = CubicSpline(x, self.elevation(x))
            self._table["spline"] = (lo, hi, spline, spline.derivative())
        return _Tabulated(*self._table["spline"][2:], bandwidth=self.bandwidth)

    def _apply(self, x, fn, scale) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        flat = x.ravel()
        out = np.empty_like(flat)
        w = 2.0 * np.pi * self.wavenumbers
        a = self.amplitudes * scale
        step = budget.road_block(w.size)                   # bounded memory, whatever the harmonics
        for s in range(0, flat.size, step):
            arg = np.outer(flat[s:s + step], w) + self.phases
            out[s:s + step] = fn(arg) @ a
        return out.reshape(x.shape)

    def elevation(self, x) -> np.ndarray:
        return self._apply(x, np.cos, 1.0)

    def slope(self, x) -> np.ndarray:
        return self._apply(x, np.sin, -2.0 * np.pi * self.wavenumbers)

    @property
    def bandwidth(self) -> float:
        """Highest spatial frequency of the profile (cycle/m)."""
        return float(np.max(self.wavenumbers)) if np.size(self.wavenumbers) else 0.0

    @property
    def variance(self) -> float:
        """Variance of the profile over all x (sum of A_k^2 / 2)."""
        return float(0.5 * np.sum(self.amplitudes**2))


@dataclass(frozen=True)
class _Tabulated(Road):
    spline: object
    dspline: object
    bandwidth: float = 0.0

    def elevation(self, x):
        return self.spline(np.asarray(x, dtype=float))

    def slope(self, x):
        return self.dspline(np.asarray(x, dtype=float))


def iso8608_psd(n, roughness: float, n0: float = ISO_N0) -> np.ndarray:
    """Gd(n) = roughness * (n / n0)^-2 (m^3/cycle), Eq. 10."""
    return roughness * (np.asarray(n, dtype=float) / n0) ** -2.0


def iso8608_road(roughness: float, *, seed: int, n0: float = ISO_N0, n_min: float = 0.01,
                 n_max: float = 4.0, harmonics: int = 1000) -> HarmonicRoad:
    """A random ISO 8608 profile with ``Gd(n0) = roughness`` (m^3), see the module docstring:
    ``harmonics`` cosines at the centres of equal bands between ``n_min`` and ``n_max``
    (cycle/m), random phases from ``seed`` (the same seed gives the same road); ``n0`` is the
    reference wavenumber at which ``roughness`` is given (ISO: 0.1 cycle/m)."""
    if not roughness > 0:
        raise ValueError(f"roughness must be > 0 (m^3), got {roughness!r}")
    if not 0 < n_min < n_max:
        raise ValueError(f"cut-offs must satisfy 0 < n_min < n_max, got {n_min!r}, {n_max!r}")
    if harmonics < 1:
        raise ValueError(f"harmonics must be >= 1, got {harmonics!r}")
    budget.check_road_harmonics(harmonics)            # before its arrays are built
    with np.errstate(all="ignore"):
        gd_iso = float(np.float64(roughness) * (np.float64(n0) / ISO_N0) ** 2)   # the same road at n0 = 0.1 cycle/m
        edges = np.linspace(n_min, n_max, harmonics + 1)
        band = gd_iso * ISO_N0**2 * (1.0 / edges[:-1] - 1.0 / edges[1:])
        amplitude = np.sqrt(2.0 * band)
    if not (np.all(np.isfinite(amplitude)) and np.isfinite(np.sum(amplitude)) and np.all(np.isfinite(edges))):
        raise InputError(f"roughness = {float(roughness)!r} m^3 at n0 = {float(n0)!r} cycle/m with n_min = "
                         f"{float(n_min)!r}, n_max = {float(n_max)!r}: the harmonics' amplitudes are beyond what a "
                         "float can hold (check the magnitudes and the units)")
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2.0 * np.pi, harmonics)
    return HarmonicRoad(0.5 * (edges[:-1] + edges[1:]), amplitude, phases)


class ProfileRoad(Road):
    """A measured profile: ``elevation`` (m) at stations ``x`` (m, strictly increasing),
    interpolated by a cubic spline so that the slope is continuous. Asking outside the
    stations is an error. ``source`` names the profile in messages."""

    def __init__(self, x, elevation, source: str = "profile"):
        x = np.asarray(x, dtype=float)
        z = np.asarray(elevation, dtype=float)
        if x.ndim != 1 or x.size < 4 or z.shape != x.shape:
            raise DataFileError(f"{source}: needs at least 4 rows of x, elevation")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
            raise DataFileError(f"{source}: x and elevation must be finite numbers")
        if np.any(np.diff(x) <= 0):
            raise DataFileError(f"{source}: column 'x' must be strictly increasing")
        self.x, self.z, self.source = x, z, source
        with np.errstate(all="ignore"):
            try:
                self._spline = CubicSpline(x, z)
                self._dspline = self._spline.derivative()
                ok = bool(np.all(np.isfinite(self._spline.c)) and np.all(np.isfinite(self.bandwidth)))
            except ValueError:
                ok = False
        if not ok:
            raise DataFileError(f"{source}: the cubic spline through the profile is not finite (elevations "
                                "or station spacings beyond what a float can hold: check the units, m)")

    @property
    def bandwidth(self) -> float:
        """Highest spatial frequency the stations resolve (cycle/m): half over the smallest spacing."""
        return float(0.5 / np.min(np.diff(self.x)))

    def _check(self, x):
        x = np.asarray(x, dtype=float)
        if x.size and (x.min() < self.x[0] - 1e-9 or x.max() > self.x[-1] + 1e-9):
            raise DataFileError(
                f"{self.source}: the wheels travel over x = {x.min():.3f} .. {x.max():.3f} m but the "
                f"profile covers only x = {self.x[0]:.3f} .. {self.x[-1]:.3f} m")
        return x

    def elevation(self, x) -> np.ndarray:
        return self._spline(self._check(x))

    def slope(self, x) -> np.ndarray:
        return self._dspline(self._check(x))

    @classmethod
    def from_csv(cls, path: str | Path) -> "ProfileRoad":
        """Read the CSV file at ``path``, header ``x,elevation`` (m, m)."""
        from vbident.csvfiles import read_two_columns
        x, z = read_two_columns(path, ("x", "elevation"), "road profile", min_rows=4)
        return cls(x, z, source=f"road profile {str(path)!r}")


# ---------------------------------------------------------------------- deterministic features
FEATURE_KINDS = ("ramp", "step", "bump")
"""The kinds of :class:`RoadFeature`."""

FEATURE_FIELDS = ("kind", "x", "height", "length")
"""The fields of a :class:`RoadFeature` (the keys of its mapping form, e.g. a TOML table)."""

FEATURE_BANDWIDTH_FACTOR = 2.0
"""A feature of transition length L counts as road content up to this / L cycle/m (module
docstring: the end of the bump's spectral main lobe)."""


@dataclass(frozen=True)
class RoadFeature:
    """A ramp, a step or a bump on the road (see the module docstring for the shapes).

    Parameters
    ----------
    kind : ``"ramp"``, ``"step"`` or ``"bump"``.
    x : float
        Start of the transition along the bridge axis (m; 0 at the entry support, negative on
        the approach).
    height : float
        Height ``h`` (m, positive up; negative for a drop or a pothole). A step or a ramp stays
        at ``h`` beyond ``x + length``; a bump returns to 0.
    length : float
        Transition length ``L`` (m, > 0).

    Raises
    ------
    ValueError
        An unknown kind, a value that is not a finite number, or ``length <= 0``; the message
        names the field, the value and what is allowed.

    Examples
    --------
    >>> joint = RoadFeature("step", x=25.0, height=-0.01, length=0.05)
    >>> float(joint.elevation(30.0))
    -0.01
    """

    kind: str
    x: float
    height: float
    length: float

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in FEATURE_KINDS:
            raise ValueError(f"road feature field 'kind' is {self.kind!r}; allowed: "
                             f"{', '.join(repr(k) for k in FEATURE_KINDS)}")
        for name in ("x", "height", "length"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not np.isfinite(float(v)):
                raise ValueError(f"road {self.kind} field {name!r} is {v!r}; allowed: a finite "
                                 f"number (m)")
            object.__setattr__(self, name, float(v))
        if not self.length > 0:
            raise ValueError(f"road {self.kind} field 'length' is {self.length!r}; allowed: a "
                             f"number > 0 (m)")

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "road feature") -> "RoadFeature":
        """A feature from ``data``, a mapping with exactly the keys ``kind, x, height, length``
        (e.g. a TOML table); ``source`` prefixes the message of a missing or unknown key."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: expected a table with keys {', '.join(FEATURE_FIELDS)}, "
                             f"got {data!r}")
        missing = [k for k in FEATURE_FIELDS if k not in data]
        unknown = sorted(str(k) for k in data if k not in FEATURE_FIELDS)
        if missing or unknown:
            what = "; ".join(p for p in (f"missing {', '.join(missing)}" if missing else "",
                                         f"unknown {', '.join(unknown)}" if unknown else "") if p)
            raise ValueError(f"{source}: {what} (allowed keys: {', '.join(FEATURE_FIELDS)})")
        return cls(**{k: data[k] for k in FEATURE_FIELDS})

    def to_dict(self) -> dict:
        """The mapping form (the inverse of :meth:`from_dict`)."""
        return {"kind": self.kind, "x": self.x, "height": self.height, "length": self.length}

    @property
    def x_end(self) -> float:
        """End of the transition, ``x + length`` (m)."""
        return self.x + self.length

    @property
    def bandwidth(self) -> float:
        """Highest spatial frequency counted for this feature, ``2 / length`` (cycle/m)."""
        return FEATURE_BANDWIDTH_FACTOR / self.length

    def _s(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.x) / self.length, 0.0, 1.0)

    def elevation(self, x) -> np.ndarray:
        """Elevation ``r_f(x)`` of the feature alone (m)."""
        x = np.asarray(x, dtype=float)
        s, h = self._s(x), self.height
        if self.kind == "bump":
            inside = (x > self.x) & (x < self.x_end)
            return np.where(inside, h * np.sin(np.pi * s) ** 2, 0.0)
        if self.kind == "step":
            return h * np.sin(0.5 * np.pi * s) ** 2
        return h * s

    def slope(self, x) -> np.ndarray:
        """Slope ``dr_f/dx`` of the feature alone (on [x, x + length), 0 elsewhere)."""
        x = np.asarray(x, dtype=float)
        s, h, L = self._s(x), self.height, self.length
        inside = (x >= self.x) & (x < self.x_end)
        if self.kind == "bump":
            d = h * np.pi / L * np.sin(2.0 * np.pi * s)
        elif self.kind == "step":
            d = h * 0.5 * np.pi / L * np.sin(np.pi * s)
        else:
            d = np.full_like(s, h / L)
        return np.where(inside, d, 0.0)


def _features_of(features) -> tuple[RoadFeature, ...]:
    if isinstance(features, (RoadFeature, Mapping)):
        features = [features]
    if not isinstance(features, Iterable) or isinstance(features, str):
        raise ValueError(f"road features must be a list of RoadFeature (or tables with keys "
                         f"{', '.join(FEATURE_FIELDS)}), got {features!r}")
    return tuple(f if isinstance(f, RoadFeature)
                 else RoadFeature.from_dict(f, source=f"road feature {i + 1}")
                 for i, f in enumerate(features))


def _add_features(values: np.ndarray, x, features, what: str) -> np.ndarray:
    out = np.array(values, dtype=float)
    for f in features:
        out = out + getattr(f, what)(x)
    return out


def _describe(road) -> str:
    """A one-line description of a road (its arrays summarised)."""
    if isinstance(road, HarmonicRoad):
        n = np.asarray(road.wavenumbers)
        span = f", {n.min():.4g}..{n.max():.4g} cycle/m" if n.size else ""
        return f"HarmonicRoad({n.size} harmonics{span}, std {np.sqrt(road.variance):.4g} m)"
    if isinstance(road, ProfileRoad):
        return (f"ProfileRoad({road.source!r}, {road.x.size} stations, "
                f"x = {road.x[0]:.6g}..{road.x[-1]:.6g} m)")
    if isinstance(road, SmoothRoad):
        return "SmoothRoad()"
    return repr(road)


class FeatureRoad(Road):
    """A base road with deterministic features added: ``r = r_base + sum_f r_f``.

    Parameters
    ----------
    base : any road (:class:`SmoothRoad`, :class:`HarmonicRoad`, :class:`ProfileRoad`, ...);
        None: smooth. A :class:`FeatureRoad` base is flattened (its features come first).
    features : :class:`RoadFeature` objects or mappings with keys ``kind, x, height, length``.

    Attributes
    ----------
    base : the base road.
    features : tuple of :class:`RoadFeature`, in the order given.

    Notes
    -----
    :meth:`elevation` and :meth:`slope` are exact (the base's own values plus the features').
    :meth:`tabulated` is what the simulator evaluates: the base's tabulated spline where the base
    has one (a :class:`HarmonicRoad`), the base itself otherwise, plus the features exactly (a
    ramp's kink is never splined). A :class:`ProfileRoad` base keeps its range check: asking
    outside its stations is an error, features or not. :attr:`bandwidth` is the larger of the
    base's and ``max 2 / length`` over the features (module docstring).
    """

    def __init__(self, base, features):
        base = SmoothRoad() if base is None else base
        features = _features_of(features)
        if isinstance(base, FeatureRoad):
            base, features = base.base, base.features + features
        self.base = base
        self.features = features

    def elevation(self, x) -> np.ndarray:
        """Elevation (m) at x: the base's plus every feature's."""
        return _add_features(self.base.elevation(x), x, self.features, "elevation")

    def slope(self, x) -> np.ndarray:
        """Slope dr/dx at x: the base's plus every feature's."""
        return _add_features(self.base.slope(x), x, self.features, "slope")

    def tabulated(self, lo: float, hi: float) -> "FeatureRoad":
        """The road for the simulator over [lo, hi]: the base tabulated if it can be, plus the
        features exactly."""
        return FeatureRoad(self.base.tabulated(lo, hi), self.features)

    @property
    def feature_bandwidth(self) -> float:
        """``max 2 / length`` over the features (cycle/m); 0 without features."""
        return max((f.bandwidth for f in self.features), default=0.0)

    @property
    def bandwidth(self) -> float:
        """Highest spatial frequency of the road (cycle/m): the base's or the features'."""
        return max(float(self.base.bandwidth), self.feature_bandwidth)

    def __repr__(self) -> str:
        feats = ", ".join(repr(f) for f in self.features)
        return f"FeatureRoad(base={_describe(self.base)}, features=({feats}{',' if len(self.features) == 1 else ''}))"


def with_features(base, features=()):
    """``base`` with ``features`` added (a :class:`FeatureRoad`), or ``base`` itself (None:
    a :class:`SmoothRoad`) when there are none.

    >>> road = with_features(SmoothRoad(), [{"kind": "bump", "x": -10.0, "height": 0.02, "length": 1.0}])
    >>> round(float(road.elevation(-9.5)), 6), road.bandwidth
    (0.02, 2.0)
    """
    base = SmoothRoad() if base is None else base
    features = _features_of(features if features is not None else ())
    return FeatureRoad(base, features) if features else base
