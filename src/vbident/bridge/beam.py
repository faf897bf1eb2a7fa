"""Simply supported Euler-Bernoulli beam with closed-form modes.

For a uniform beam of span L, bending stiffness EI and mass per length m, simply supported at
x = 0 and x = L, mode n (n = 1, 2, ...) is

    Phi_n(x) = sqrt(2 / (m L)) sin(n pi x / L)          (mass-normalised: int m Phi_n^2 dx = 1)
    omega_n  = (n pi / L)^2 sqrt(EI / m)

and the bottom-fibre longitudinal strain of a deflection w(x) (positive up) is
``eps = c w''`` with c the distance from the neutral axis to the bottom fibre: a sagging beam
(w'' > 0) has its bottom fibre in tension (eps > 0).

Scope: no shear deformation, no rotary inertia, no axial force. The beam is a line: every
wheel loads it at its x whatever its y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vbident import budget
from vbident.bridge.modal import ModalBridge


class LineBeam:
    """What every analytic beam shares in the Bridge interface: a line deck from x = 0, Hz from
    ``omega``, the damping ratio broadcast over the modes, strain when ``bottom_fibre`` is set."""

    x_start = 0.0
    is_line = True
    y_range = None

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2.0 * np.pi)

    @property
    def damping_ratios(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.damping_ratio, dtype=float), (self.n_modes,)).copy()

    @property
    def has_strain(self) -> bool:
        return self.bottom_fibre is not None


@dataclass(frozen=True)
class BeamBridge(LineBeam):
    """Analytic simply supported beam (``kind = "beam"`` in a scenario).

    Parameters
    ----------
    length : span L (m)
    youngs_modulus : E (Pa)
    second_moment : I (m^4)
    mass_per_length : m (kg/m)
    modes : number of modes kept
    damping_ratio : modal damping ratio, a scalar for all modes or one per mode
    bottom_fibre : distance from the neutral axis to the bottom fibre (m), for strain; None if
        strain is not needed
    """

    length: float
    youngs_modulus: float
    second_moment: float
    mass_per_length: float
    modes: int = 10
    damping_ratio: float | tuple[float, ...] = 0.0
    bottom_fibre: float | None = None

    def __post_init__(self) -> None:
        for name in ("length", "youngs_modulus", "second_moment", "mass_per_length"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        if int(self.modes) < 1:
            raise ValueError(f"modes must be >= 1, got {self.modes!r}")
        budget.check_modes(int(self.modes))
        z = np.atleast_1d(np.asarray(self.damping_ratio, dtype=float))
        if z.size not in (1, int(self.modes)) or np.any(z < 0):
            raise ValueError(f"damping_ratio must be >= 0, one value or one per mode ({self.modes})")

    # ----------------------------------------------------------------- Bridge interface
    @property
    def n_modes(self) -> int:
        return int(self.modes)

    @property
    def _k(self) -> np.ndarray:
        return np.arange(1, self.n_modes + 1) * np.pi / self.length

    @property
    def omega(self) -> np.ndarray:
        return self._k**2 * np.sqrt(self.youngs_modulus * self.second_moment / self.mass_per_length)

    @property
    def x_end(self) -> float:
        return float(self.length)

    @property
    def _amp(self) -> float:
        return float(np.sqrt(2.0 / (self.mass_per_length * self.length)))

    def _on(self, x):
        x = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
        return x, ((x >= 0.0) & (x <= self.length))[:, None]

    def shapes_at(self, x, y=None) -> np.ndarray:
        """Phi_n(x) at positions ``x`` (m along the span), shape (points, modes); zero off the
        span. ``y`` (lateral position) is accepted and ignored: a line deck."""
        x, on = self._on(x)
        return np.where(on, self._amp * np.sin(np.outer(x, self._k)), 0.0)

    def slopes_at(self, x, y=None) -> np.ndarray:
        """dPhi_n/dx at positions ``x`` (m), shape (points, modes); zero off the span; ``y`` ignored."""
        x, on = self._on(x)
        return np.where(on, self._amp * self._k * np.cos(np.outer(x, self._k)), 0.0)

    def curvatures_at(self, x, y=None) -> np.ndarray:
        """d2Phi_n/dx2 at positions ``x`` (m), shape (points, modes); zero off the span; ``y`` ignored."""
        x, on = self._on(x)
        return np.where(on, -self._amp * self._k**2 * np.sin(np.outer(x, self._k)), 0.0)

    def strains_at(self, x, y=None) -> np.ndarray:
        """Bottom-fibre strain of each mode at positions ``x`` (m), c * Phi_n'' (tension positive),
        (points, modes); ``y`` ignored."""
        if self.bottom_fibre is None:
            raise ValueError("bottom_fibre is needed for strain on a beam bridge")
        return self.bottom_fibre * self.curvatures_at(x)

    # ----------------------------------------------------------------- helpers
    def to_modal(self, n_nodes: int = 201) -> ModalBridge:
        """The same modes sampled on ``n_nodes`` equally spaced nodes along the span (a line deck),
        with strain shapes when ``bottom_fibre`` is set."""
        x = np.linspace(0.0, self.length, int(n_nodes))
        strain = self.strains_at(x) if self.bottom_fibre is not None else None
        return ModalBridge(self.frequencies_hz, self.damping_ratios, x, np.zeros_like(x),
                           self.shapes_at(x), strain)
