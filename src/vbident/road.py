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
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from vbident.errors import DataFileError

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


class SmoothRoad:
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
class HarmonicRoad:
    """A sum of cosines ``r(x) = sum A_k cos(2 pi n_k x + theta_k)`` (Eq. 9).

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
        return _Tabulated(*self._table["spline"][2:])

    def _apply(self, x, fn, scale) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        flat = x.ravel()
        out = np.empty_like(flat)
        w = 2.0 * np.pi * self.wavenumbers
        a = self.amplitudes * scale
        for s in range(0, flat.size, 4096):               # bounded memory
            arg = np.outer(flat[s:s + 4096], w) + self.phases
            out[s:s + 4096] = fn(arg) @ a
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
class _Tabulated:
    spline: object
    dspline: object

    def elevation(self, x):
        return self.spline(np.asarray(x, dtype=float))

    def slope(self, x):
        return self.dspline(np.asarray(x, dtype=float))


def iso8608_psd(n, roughness: float, n0: float = ISO_N0) -> np.ndarray:
    """Gd(n) = roughness * (n / n0)^-2 (m^3/cycle), Eq. 10."""
    return roughness * (np.asarray(n, dtype=float) / n0) ** -2.0


def iso8608_road(roughness: float, *, seed: int, n0: float = ISO_N0, n_min: float = 0.01,
                 n_max: float = 4.0, harmonics: int = 1000) -> HarmonicRoad:
    """A random ISO 8608 profile with ``Gd(n0) = roughness`` (m^3), see the module docstring."""
    if not roughness > 0:
        raise ValueError(f"roughness must be > 0 (m^3), got {roughness!r}")
    if not 0 < n_min < n_max:
        raise ValueError(f"cut-offs must satisfy 0 < n_min < n_max, got {n_min!r}, {n_max!r}")
    if harmonics < 1:
        raise ValueError(f"harmonics must be >= 1, got {harmonics!r}")
    gd_iso = roughness * (n0 / ISO_N0) ** 2           # the same road at n0 = 0.1 cycle/m
    edges = np.linspace(n_min, n_max, harmonics + 1)
    band = gd_iso * ISO_N0**2 * (1.0 / edges[:-1] - 1.0 / edges[1:])
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2.0 * np.pi, harmonics)
    return HarmonicRoad(0.5 * (edges[:-1] + edges[1:]), np.sqrt(2.0 * band), phases)


class ProfileRoad:
    """A measured profile: elevation at stations x (strictly increasing), interpolated by a
    cubic spline so that the slope is continuous. Asking outside the stations is an error."""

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
        self._spline = CubicSpline(x, z)
        self._dspline = self._spline.derivative()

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
        """Read a CSV with header ``x,elevation`` (m, m)."""
        from vbident.csvfiles import read_two_columns
        x, z = read_two_columns(path, ("x", "elevation"), "road profile", min_rows=4)
        return cls(x, z, source=f"road profile {str(path)!r}")
