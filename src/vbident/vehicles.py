"""Linear multibody vehicles touching the deck at wheels (paper Section 2.1, Eq. 1-3, 15-18).

Every vehicle model, whatever its size, is reduced to the same few arrays:

* ``M_v, C_v, K_v`` (nd x nd): mass, damping and stiffness of the vehicle's own DOFs (the
  suspension; the tyres are *not* in ``K_v``), DOF displacements positive upward (rotations by
  the right-hand rule, documented by each model);
* ``gravity`` (nd,): the gravity load on each DOF (``-m g`` on translations, 0 on rotations);
* for each wheel ``j``: a contact row ``a_j`` (nd,) such that the vertical displacement of the
  wheel's lower end is ``a_j . d_v``, a tyre spring ``k_j`` and damper ``c_j`` between that
  point and the road or deck, and an offset ``(dx_j, dy_j)`` of the contact point from the
  vehicle's reference point (dx along travel, positive ahead; dy across, positive towards +y).

The tyre deformation of wheel j is (Eq. 15-16)

    Delta_j   = a_j . d_v - w_b(x_j, y_j) - r(x_j)
    Delta_j'  = a_j . d_v' - dw_b/dt|contact - dr/dx V

and the force on the vehicle is ``F_j = -k_j Delta_j - c_j Delta_j'`` (Eq. 2, 18), compressive
positive; a wheel whose force would be tensile leaves the road (F_j = 0) and lands again.

The SDOF model of the paper (Fig. 1a) is one DOF whose "tyre" is the vehicle spring and damper:
``M_v = [mass]``, ``K_v = C_v = 0``, ``a = [1]``, ``k = stiffness``, ``c = damping``.

All assembly functions are batched: every parameter is an array of shape ``(batch,)`` and
every matrix gets a leading batch axis, so a whole GA population is assembled at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

GRAVITY = 9.81
"""Acceleration of gravity (m/s^2) used for every gravity load."""

KINEMATIC_PARAMETERS = ("speed", "x0", "y")
"""Parameters of every vehicle that set where it is rather than what it is."""


@dataclass(frozen=True)
class VehicleMatrices:
    """Batched matrices of one vehicle model; leading axis = batch (see module docstring)."""

    M: np.ndarray          # (B, nd, nd)
    C: np.ndarray          # (B, nd, nd)
    K: np.ndarray          # (B, nd, nd)
    gravity: np.ndarray    # (B, nd)
    contact: np.ndarray    # (B, nw, nd)
    k_tyre: np.ndarray     # (B, nw)
    c_tyre: np.ndarray     # (B, nw)
    dx: np.ndarray         # (B, nw)
    dy: np.ndarray         # (B, nw)

    @property
    def n_dof(self) -> int:
        return self.M.shape[-1]

    @property
    def n_wheels(self) -> int:
        return self.contact.shape[1]


@dataclass(frozen=True)
class VehicleModel:
    """A named linear vehicle model.

    ``parameters`` maps each physical parameter name to its default (None: no default, must be
    given); ``positive`` lists those that must be > 0 (others must be >= 0); ``assemble`` turns
    a dict of ``(batch,)`` arrays into :class:`VehicleMatrices`.
    """

    name: str
    parameters: dict[str, float | None]
    positive: frozenset[str]
    dofs: tuple[str, ...]
    wheels: tuple[str, ...]
    assemble: Callable[[dict[str, np.ndarray]], VehicleMatrices]
    description: str = ""

    def gross_weight(self, params: dict[str, float]) -> float:
        """Total weight (N) = -sum of the gravity loads."""
        one = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in params.items()}
        return float(-self.assemble(one).gravity[0].sum())


def _sdof(p: dict[str, np.ndarray]) -> VehicleMatrices:
    """SDOF sprung mass (paper Fig. 1a, Eq. 1-2). DOF: vertical displacement of the mass, up.

    M_v d'' = -M_v g + F,   F = -K_v Delta - C_v Delta'   (Eq. 1-2)
    """
    m, k, c = p["mass"], p["stiffness"], p["damping"]
    B = m.shape[0]
    zeros = np.zeros((B, 1, 1))
    return VehicleMatrices(
        M=m.reshape(B, 1, 1).copy(), C=zeros, K=zeros.copy(), gravity=(-GRAVITY * m).reshape(B, 1),
        contact=np.ones((B, 1, 1)), k_tyre=k.reshape(B, 1).copy(), c_tyre=c.reshape(B, 1).copy(),
        dx=np.zeros((B, 1)), dy=np.zeros((B, 1)))


MODELS: dict[str, VehicleModel] = {
    "sdof": VehicleModel(
        name="sdof",
        parameters={"mass": None, "stiffness": None, "damping": 0.0},
        positive=frozenset({"mass", "stiffness"}),
        dofs=("bounce",),
        wheels=("contact",),
        assemble=_sdof,
        description="single-degree-of-freedom sprung mass (paper Fig. 1a): mass (kg), "
                    "stiffness (N/m), damping (N s/m)",
    ),
}


def get_model(name: str) -> VehicleModel:
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown vehicle model {name!r} (allowed: {', '.join(MODELS)})") from None


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of a scenario: a model, its physical parameters, and how it travels.

    ``x0`` is the position of the reference point (SDOF: the contact point; multi-axle: the front
    axle) at t = 0; it moves in +x at constant ``speed`` (m/s) along the lateral line ``y``.
    """

    model: str
    params: dict[str, float]
    speed: float
    x0: float = 0.0
    y: float = 0.0
    label: str = ""
    _model: VehicleModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        spec = get_model(self.model)
        object.__setattr__(self, "_model", spec)
        full = {}
        for name, default in spec.parameters.items():
            if name in self.params:
                full[name] = float(self.params[name])
            elif default is None:
                raise ValueError(f"vehicle model {self.model!r} needs parameter {name!r}")
            else:
                full[name] = float(default)
        unknown = set(self.params) - set(spec.parameters)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)} for vehicle model {self.model!r} "
                             f"(allowed: {', '.join(spec.parameters)})")
        for name, v in full.items():
            if not np.isfinite(v) or v < 0 or (name in spec.positive and v == 0):
                bound = "> 0" if name in spec.positive else ">= 0"
                raise ValueError(f"{name} must be {bound}, got {v!r}")
        if not (np.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"speed must be > 0, got {self.speed!r}")
        object.__setattr__(self, "params", full)

    @property
    def spec(self) -> VehicleModel:
        return self._model

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Every parameter that a batch may vary: the model's, then speed, x0, y."""
        return tuple(self.spec.parameters) + KINEMATIC_PARAMETERS

    def value(self, name: str) -> float:
        if name in KINEMATIC_PARAMETERS:
            return float(getattr(self, name))
        return self.params[name]

    def gross_weight(self) -> float:
        return self.spec.gross_weight(self.params)

    def matrices(self) -> VehicleMatrices:
        """The model's matrices for the nominal parameters (a batch of one)."""
        return self.spec.assemble({k: np.array([v]) for k, v in self.params.items()})

    def wheel_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(dx, dy) of each wheel's contact point from the reference point, nominal values."""
        m = self.matrices()
        return m.dx[0].copy(), m.dy[0].copy()
