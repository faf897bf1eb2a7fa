"""The identification problem (paper Section 3, Eq. 27): bounded vehicle parameters, the
residual between measured and simulated responses, evaluated for a whole population at once.

Objective. For each channel c of the identification (a sensor named in ``[identify] sensors``)
the residual is ``r_c = (s_c - m_c) / ||m_c||`` with ``m_c`` the measured and ``s_c`` the
simulated time history on the simulation's time base. Dividing by the measured channel's norm
(its RMS times sqrt(T)) makes channels of different kinds -- displacement in m, acceleration
in m/s^2, strain -- commensurable, so they can be fused. The objective is

    J = sum_c ||r_c||^2 = sum_c ||s_c - m_c||^2 / ||m_c||^2,

i.e. the sum over channels of the squared relative residual of Eq. 27; the paper's own
``F_obj = sqrt(sum (r_m - r_s)^2)`` (Eq. 27) is reported per channel as well. With one channel
J is Eq. 27 squared and divided by a constant, so it has the same minimiser.

Band. For the frequency continuation of the search (``Settings.continuation``) the problem can
be restricted to a band: with ``band = f_c`` (Hz) both the simulated and the measured channels
pass the same zero-phase 4th-order Butterworth low-pass (``scipy.signal.sosfiltfilt``) before the
residual, and each channel is normalised by its filtered measured norm. ``band = None`` (the
default, and the final stage unless ``Settings.lowpass`` is set) is the full record. In a band
the residuals are correlated; for white noise the Gauss-Newton covariance stays
s^2 (J^T J)^-1 with s^2 the *unfiltered* per-sample variance, estimated as
||r_band||^2 / (n_eff - p) with n_eff = n * 2 f_c / f_s (``effective_residuals``).

Parameter space. The search runs on normalised coordinates z in [0, 1]^p. A parameter whose
bounds span a decade or more (upper / lower >= 10, lower > 0; the paper's 0.1x-10x bounds span
two) is searched in log space, ``p = lower (upper / lower)^z``: a GA's mutation and crossover
then act on relative changes, so 600 kg and 6,000 kg are as easy to reach from 2,000 kg, and the
residual is much closer to quadratic in ln p near the optimum. Others are linear.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class Parameter:
    """One identified parameter: vehicle index, parameter name, bounds, optional initial value
    (the centre of the initial population) and true value (to report Eq. 28 errors)."""

    vehicle: int
    name: str
    lower: float
    upper: float
    initial: float | None = None
    true: float | None = None
    log: bool | None = None          # None: automatic (bounds spanning >= a decade, lower > 0)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lower) and np.isfinite(self.upper) and self.lower < self.upper):
            raise ValueError(f"parameter {self.name!r}: need lower < upper, got [{self.lower}, {self.upper}]")
        if self.initial is not None and not self.lower <= self.initial <= self.upper:
            raise ValueError(f"parameter {self.name!r}: initial {self.initial} outside [{self.lower}, {self.upper}]")
        if self.log is None:
            object.__setattr__(self, "log", bool(self.lower > 0 and self.upper / self.lower >= 10.0))
        elif self.log and self.lower <= 0:
            raise ValueError(f"parameter {self.name!r}: log space needs lower > 0")

    @property
    def key(self) -> tuple[int, str]:
        return (self.vehicle, self.name)

    def to_value(self, z):
        z = np.asarray(z, dtype=float)
        if self.log:
            return self.lower * (self.upper / self.lower) ** z
        return self.lower + z * (self.upper - self.lower)

    def to_z(self, value):
        value = np.asarray(value, dtype=float)
        if self.log:
            return np.log(value / self.lower) / np.log(self.upper / self.lower)
        return (value - self.lower) / (self.upper - self.lower)

    def dvalue_dz(self, z):
        """d value / d z at z (for the uncertainty's chain rule)."""
        if self.log:
            return self.to_value(z) * np.log(self.upper / self.lower)
        return np.full_like(np.asarray(z, dtype=float), self.upper - self.lower)


@dataclass
class IdentificationProblem:
    """Residuals and objective of a crossing against measured responses, batched.

    ``measured`` is (S, T) on ``crossing.time`` for the sensors named in ``sensors`` (in that
    order). Every call to :meth:`residuals` or :meth:`objective` is one batched simulation;
    ``evaluations`` counts the simulated parameter sets.
    """

    crossing: object
    parameters: Sequence[Parameter]
    sensors: Sequence[str]
    measured: np.ndarray
    evaluations: int = 0
    _scale: np.ndarray = field(init=False, repr=False)
    _band: float | None = field(init=False, repr=False, default=None)
    _sos: np.ndarray | None = field(init=False, repr=False, default=None)
    _target: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        names = [s.name for s in self.crossing.sensors]
        missing = [s for s in self.sensors if s not in names]
        if missing:
            raise ValueError(f"no sensor(s) {missing} in the crossing (sensors: {', '.join(names)})")
        m = np.asarray(self.measured, dtype=float)
        if m.shape != (len(self.sensors), self.crossing.time.size):
            raise ValueError(f"measured has shape {m.shape}, expected ({len(self.sensors)}, {self.crossing.time.size})")
        norms = np.linalg.norm(m, axis=1)
        if np.any(norms == 0):
            raise ValueError("a measured channel is identically zero")
        self.measured = m
        self._scale = norms
        self._target = m
        keys = [p.key for p in self.parameters]
        if len(set(keys)) != len(keys):
            raise ValueError("a parameter is listed twice")

    @property
    def names(self) -> list[tuple[int, str]]:
        return [p.key for p in self.parameters]

    @property
    def band(self) -> float | None:
        """Low-pass cutoff (Hz) applied to simulated and measured channels; None: full band."""
        return self._band

    @band.setter
    def band(self, cutoff: float | None) -> None:
        if cutoff is None:
            self._band, self._sos, self._target = None, None, self.measured
            self._scale = np.linalg.norm(self.measured, axis=1)
            return
        from scipy.signal import butter
        fs = self._sample_rate
        if not 0.0 < cutoff < 0.5 * fs:
            raise ValueError(f"continuation cutoff {cutoff!r} Hz is not between 0 and the Nyquist frequency "
                             f"{0.5 * fs:g} Hz of the record")
        self._sos = butter(4, cutoff, fs=fs, output="sos")
        self._band = float(cutoff)
        self._target = self._filter(self.measured)
        norms = np.linalg.norm(self._target, axis=1)
        if np.any(norms == 0):
            raise ValueError(f"a measured channel has no content below the continuation cutoff {cutoff:g} Hz")
        self._scale = norms

    @property
    def effective_residuals(self) -> float:
        """Independent residuals: n in the full band, n * 2 f_c / f_s in a low-passed band
        (filtered white noise keeps that share of its degrees of freedom)."""
        if self._band is None:
            return float(self.measured.size)
        return float(self.measured.size) * min(1.0, 2.0 * self._band / self._sample_rate)

    @property
    def _sample_rate(self) -> float:
        t = self.crossing.time
        return 1.0 / (t[1] - t[0])

    def _filter(self, x: np.ndarray) -> np.ndarray:
        if self._sos is None:
            return x
        from scipy.signal import sosfiltfilt
        return sosfiltfilt(self._sos, x, axis=-1)

    def values_of(self, z: np.ndarray) -> np.ndarray:
        """Physical parameter values (B, p) of normalised points z (B, p)."""
        z = np.atleast_2d(z)
        return np.column_stack([p.to_value(z[:, i]) for i, p in enumerate(self.parameters)])

    def z_of(self, values: np.ndarray) -> np.ndarray:
        values = np.atleast_2d(values)
        return np.column_stack([p.to_z(values[:, i]) for i, p in enumerate(self.parameters)])

    def simulate(self, values: np.ndarray) -> np.ndarray:
        """Simulated responses (B, S, T) of the identification's sensors."""
        values = np.atleast_2d(values)
        self.evaluations += values.shape[0]
        res = self.crossing.simulate(values, names=self.names, record_states=False, strict=False,
                                     sensors=self.sensors)          # only the measured channels
        return res.responses

    def residuals(self, values: np.ndarray) -> np.ndarray:
        """Normalised residuals (B, S * T); rows of failed (non-finite) simulations are inf."""
        sim = self.simulate(values)
        if self._sos is not None:
            finite = np.all(np.isfinite(sim), axis=(1, 2))[:, None, None]
            sim = np.where(finite, self._filter(np.where(finite, sim, 0.0)), np.inf)
        r = ((sim - self._target[None]) / self._scale[None, :, None]).reshape(sim.shape[0], -1)
        bad = ~np.all(np.isfinite(r), axis=1)
        r[bad] = np.inf
        return r

    def objective(self, values: np.ndarray) -> np.ndarray:
        """J = sum_c ||s_c - m_c||^2 / ||m_c||^2 for each row of values (B,)."""
        r = self.residuals(values)
        with np.errstate(over="ignore", invalid="ignore"):
            J = np.sum(r * r, axis=1)
        return np.where(np.isfinite(J), J, np.inf)

    def noise_objective(self) -> float:
        """The objective that the measured records' own white noise gives at the true
        parameters, estimated from the records: per channel the noise variance from third
        differences, sigma^2 = mean((Delta^3 m)^2) / 20 (white noise of variance sigma^2 has
        Var(Delta^3) = 20 sigma^2; a response sampled finely enough contributes little), and
        J_noise = sum_c n sigma_c^2 / ||m_c||^2 (in a band, times its share 2 f_c / f_s)."""
        m = self.measured
        if m.shape[1] < 8:
            return 0.0
        var = np.mean(np.diff(m, n=3, axis=1) ** 2, axis=1) / 20.0
        J = float(np.sum(m.shape[1] * var / np.sum(m * m, axis=1)))
        if self._band is not None:
            J *= min(1.0, 2.0 * self._band / self._sample_rate)
        return J

    def eq27(self, values: np.ndarray) -> np.ndarray:
        """The paper's F_obj = sqrt(sum_i (r_m(i) - r_s(i))^2) per channel, (S,) for one set."""
        sim = self.simulate(np.atleast_2d(values))[0]
        return np.sqrt(np.sum((self.measured - sim) ** 2, axis=1))
