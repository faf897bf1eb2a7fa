"""Responses at stations (paper Eq. 5-7, 26) and measurement noise (Section 4.8).

* displacement: ``w(x, y, t) = Phi(x, y) xi(t)`` (m, positive up);
* acceleration: ``Phi(x, y) xi''(t)`` (m/s^2, positive up);
* strain: ``Psi(x, y) xi(t)``, with ``Psi`` the bottom longitudinal strain shapes (tension
  positive). The paper estimates strain by a central difference of nodal displacements (Eq. 26);
  here strain comes from the strain shapes of the bridge model (the beam's ``c Phi''``, or the
  ``strain_shapes`` of a modal file), which is the same quantity without the finite difference.

Noise (Section 4.8): ``noisy = clean + level * RMS(clean) * N(0, 1)``, independent per sample,
per channel and per batch member, from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

SensorKind = Literal["displacement", "acceleration", "strain"]
SENSOR_KINDS = ("displacement", "acceleration", "strain")


@dataclass(frozen=True)
class Sensor:
    """A measurement station on the deck: its ``name`` (a column of the response files), its
    ``kind`` (``displacement``, ``acceleration`` or ``strain``), its position ``x`` (m along the
    bridge from the entry support) and ``y`` (m across the deck; ignored on a beam) and its
    calibration factor ``gain``."""

    name: str
    kind: SensorKind
    x: float
    y: float = 0.0
    gain: float = 1.0
    """The sensor's calibration factor: it reads ``gain`` times the true response (1: exact;
    ``vbident calibrate`` with ``update = ["gain"]`` estimates it)."""

    def __post_init__(self) -> None:
        if self.kind not in SENSOR_KINDS:
            raise ValueError(f"sensor kind {self.kind!r} is not one of {', '.join(SENSOR_KINDS)}")
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise ValueError(f"sensor {self.name!r}: gain must be > 0, got {self.gain!r}")


def sensor_shapes(bridge, sensors: list[Sensor]) -> tuple[np.ndarray, np.ndarray]:
    """Rows of modal shapes that turn ``xi`` (or ``xi''``) into each sensor's reading.

    Returns ``(Ps, is_acc)``: Ps (S, m), each row times the sensor's ``gain``; is_acc (S,) True
    where the row multiplies ``xi''``.
    """
    m = bridge.n_modes
    Ps = np.zeros((len(sensors), m))
    is_acc = np.zeros(len(sensors), dtype=bool)
    for s, sen in enumerate(sensors):
        if sen.kind == "strain":
            Ps[s] = bridge.strains_at([sen.x], [sen.y])[0]
        else:
            Ps[s] = bridge.shapes_at([sen.x], [sen.y])[0]
            is_acc[s] = sen.kind == "acceleration"
        Ps[s] *= sen.gain
    return Ps, is_acc


def add_noise(responses: np.ndarray, level: float, seed: int) -> np.ndarray:
    """Return ``responses + level * RMS * N(0, 1)`` (Section 4.8); RMS per channel over time.

    ``responses`` has time on its last axis, e.g. (batch, sensors, steps) or (sensors, steps);
    ``level`` is a fraction (0.05: 5 %); ``seed`` (an integer >= 0) seeds the generator, so the
    same seed gives the same noise.
    """
    if not (np.isfinite(level) and level >= 0):
        raise ValueError(f"noise level must be >= 0 (a fraction: 0.05 is 5 %), got {level!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    r = np.asarray(responses, dtype=float)
    rms = np.sqrt(np.mean(r**2, axis=-1, keepdims=True))
    rng = np.random.default_rng(seed)
    return r + level * rms * rng.standard_normal(r.shape)
