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

import dataclasses
import functools
from collections.abc import MutableMapping
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

GRAVITY = 9.81
"""Acceleration of gravity (m/s^2) used for every gravity load."""

KINEMATIC_PARAMETERS = ("speed", "x0", "y", "acceleration")
"""Parameters of every vehicle that set where it is rather than what it is, in this order (also
the order of a vehicle's columns in the simulator's packed kinematic rows)."""

POSITIVE_KINEMATICS = frozenset({"speed"})
"""The kinematic parameters that must be > 0 (the others take any finite value)."""


def breaks_sign(rule: str | None, values) -> bool:
    """True when any of ``values`` breaks the sign rule ``rule`` (``"> 0"``, ``">= 0"`` or None:
    any value) of :meth:`VehicleModel.sign_rule`; NaN breaks every rule but None. The one test of
    a vehicle parameter's sign, for single values (a scenario, a :class:`Vehicle`) and batches
    (the simulator)."""
    if rule is None:
        return False
    v = np.asarray(values, dtype=float)
    return bool(np.any(~(v > 0) if rule == "> 0" else ~(v >= 0)))


def speed_profile_problem(times, speeds) -> tuple[str, float] | None:
    """The first rule a speed history breaks, or None: ``("pairs", n)`` fewer than 2 (time, speed)
    pairs (or arrays of different shapes), ``("finite", nan)``, ``("increasing", nan)`` time not
    strictly increasing, ``("speed", min)`` a speed < 0, ``("start", t0)`` the history starts
    after t = 0. ``times`` (s) and ``speeds`` (m/s) are 1-D arrays. The one home of these rules:
    a :class:`Vehicle` and a scenario's speed-profile file word them for their reader."""
    t, v = np.asarray(times, dtype=float), np.asarray(speeds, dtype=float)
    if t.ndim != 1 or t.size < 2 or v.shape != t.shape:
        return ("pairs", float(t.size))
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        return ("finite", float("nan"))
    if np.any(np.diff(t) <= 0):
        return ("increasing", float("nan"))
    if np.any(v < 0):
        return ("speed", v.min())
    if t[0] > 0:
        return ("start", t[0])
    return None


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
    pitch_load: np.ndarray | None = None   # (B, nd): load per unit longitudinal acceleration
    weight: np.ndarray | None = None       # (B,): total weight (N); None: -sum(gravity)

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
    given); ``positive`` lists those that must be > 0, ``signed`` those that may take any finite
    value (the others must be >= 0); ``assemble`` turns
    a dict of ``(batch,)`` arrays into :class:`VehicleMatrices`.
    """

    name: str
    parameters: dict[str, float | None]
    positive: frozenset[str]
    dofs: tuple[str, ...]
    wheels: tuple[str, ...]
    assemble: Callable[[dict[str, np.ndarray]], VehicleMatrices]
    description: str = ""
    signed: frozenset[str] = frozenset()    # parameters that may be negative (any finite value)
    check: Callable[[dict[str, float]], list[str]] | None = None   # geometry rules beyond the signs
    with_axle_spacings: Callable[[dict[str, float], list[float]], dict[str, float]] | None = None
    family: str | None = None               # the axle-count family this model is a member of
    masses: tuple[str, ...] = ()            # the translational mass parameters (sum x g = weight)

    def gross_weight(self, params: dict[str, float]) -> float:
        """Total weight (N): the sum of every translational mass times g."""
        one = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in params.items()}
        m = self.assemble(one)
        return float(m.weight[0] if m.weight is not None else -m.gravity[0].sum())

    def sign_rule(self, name: str) -> str | None:
        """The sign a parameter (of this model, or a kinematic one) must have: ``"> 0"``
        (``positive``, and the speed), None (``signed``, and x0, y, acceleration: any finite
        value) or ``">= 0"`` (every other parameter). Tested by :func:`breaks_sign`."""
        if name in self.positive or name in POSITIVE_KINEMATICS:
            return "> 0"
        if name in self.signed or name in KINEMATIC_PARAMETERS:
            return None
        return ">= 0"

    def problems(self, params: dict[str, float]) -> list[str]:
        """What is wrong with a full set of parameter values (empty: nothing): non-finite values,
        signs, and the model's own geometry rules."""
        out = []
        for name, v in params.items():
            rule = self.sign_rule(name)
            if not np.isfinite(v):
                out.append(f"{name}: must be finite, got {v!r}")
            elif breaks_sign(rule, v):
                out.append(f"{name}: must be {rule}, got {v!r}")
        if not out and self.check is not None and set(self.parameters) <= set(params):
            out.extend(self.check(params))
        return out

    def _wheel_axle_keys(self, params: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """(keys, axles): each wheel's longitudinal offset rounded to 1e-9 m, and the distinct
        ones front (largest offset) first."""
        dx = self.assemble({k: np.array([v]) for k, v in params.items()}).dx[0]
        keys = np.round(dx, 9)
        return keys, np.unique(keys)[::-1]

    def axles(self, params: dict[str, float]) -> np.ndarray:
        """Each axle's longitudinal offset from the reference point (m, positive ahead; the wheels
        grouped by their offset, to 1e-9 m), front axle first: 0 for the front axle of a
        multi-axle model, negative behind it. ``params`` is a full set of the model's parameter
        values; the axle count is the length."""
        return self._wheel_axle_keys(params)[1]

    def wheel_axles(self, params: dict[str, float]) -> np.ndarray:
        """The index (into :meth:`axles`, front axle 0) of the axle of each wheel, in the order of
        ``wheels``, for the parameter values ``params``."""
        keys, axles = self._wheel_axle_keys(params)
        return np.array([int(np.flatnonzero(axles == k)[0]) for k in keys], dtype=int)


class _Assembly:
    """Builds batched vehicle matrices from masses, spring-damper links and wheels.

    A link between two points of the vehicle is given by the row ``b`` (nd,) or (B, nd) such
    that its elongation is ``b . u``; it adds ``k b b^T`` to K and ``c b b^T`` to C.
    """

    def __init__(self, B: int, nd: int):
        self.B, self.nd = B, nd
        self.M = np.zeros((B, nd, nd))
        self.C = np.zeros((B, nd, nd))
        self.K = np.zeros((B, nd, nd))
        self.g = np.zeros((B, nd))
        self.pitch_load = np.zeros((B, nd))
        self.weight = np.zeros(B)
        self.wheels: list[tuple] = []

    def mass(self, dof: int, m: np.ndarray, translational: bool = True) -> None:
        self.M[:, dof, dof] += m
        if translational:
            self.g[:, dof] -= GRAVITY * m
            self.weight += GRAVITY * m

    def link(self, b, k: np.ndarray, c: np.ndarray) -> None:
        b = np.broadcast_to(np.asarray(b, dtype=float), (self.B, self.nd))
        bb = b[:, :, None] * b[:, None, :]
        self.K += k[:, None, None] * bb
        self.C += c[:, None, None] * bb

    def wheel(self, dof: int, k: np.ndarray, c: np.ndarray, dx, dy) -> None:
        self.wheels.append((dof, k, c, np.broadcast_to(dx, (self.B,)), np.broadcast_to(dy, (self.B,))))

    def unit(self, dof: int) -> np.ndarray:
        e = np.zeros(self.nd)
        e[dof] = 1.0
        return e

    def body_point(self, d, e=None) -> np.ndarray:
        """Row giving the vertical displacement of the body point ``d`` ahead of and ``e`` to the
        left (+y) of the centre of mass: ``z - d theta + e phi`` (DOFs 0, 1, 2 = bounce, pitch,
        roll; without roll when ``e`` is None)."""
        r = np.zeros((self.B, self.nd))
        r[:, 0] = 1.0
        r[:, 1] = -np.asarray(d, dtype=float)
        if e is not None:
            r[:, 2] = np.asarray(e, dtype=float)
        return r

    def done(self) -> VehicleMatrices:
        nw = len(self.wheels)
        A = np.zeros((self.B, nw, self.nd))
        k = np.zeros((self.B, nw))
        c = np.zeros((self.B, nw))
        dx = np.zeros((self.B, nw))
        dy = np.zeros((self.B, nw))
        for j, (dof, kj, cj, dxj, dyj) in enumerate(self.wheels):
            A[:, j, dof] = 1.0
            k[:, j], c[:, j], dx[:, j], dy[:, j] = kj, cj, dxj, dyj
        return VehicleMatrices(self.M, self.C, self.K, self.g, A, k, c, dx, dy, self.pitch_load, self.weight)


def _sdof(p: dict[str, np.ndarray]) -> VehicleMatrices:
    """SDOF sprung mass (paper Fig. 1a, Eq. 1-2). DOF: vertical displacement of the mass, up.

        M_v d'' = -M_v g + F,   F = -K_v Delta - C_v Delta'   (Eq. 1-2)

    The vehicle's spring and damper take the place of a tyre between the mass and the road.
    """
    a = _Assembly(p["mass"].shape[0], 1)
    a.mass(0, p["mass"])
    a.wheel(0, p["stiffness"], p["damping"], 0.0, 0.0)
    return a.done()


def _quarter_car(p: dict[str, np.ndarray]) -> VehicleMatrices:
    """Quarter car: sprung mass on a suspension spring and damper over an unsprung (wheel) mass
    on a tyre spring and damper. DOFs (up): 0 sprung mass, 1 unsprung mass.

        m_s z_s'' = -m_s g - k_s (z_s - z_u) - c_s (z_s' - z_u')
        m_u z_u'' = -m_u g + k_s (z_s - z_u) + c_s (z_s' - z_u') + F_tyre
    """
    a = _Assembly(p["sprung_mass"].shape[0], 2)
    a.mass(0, p["sprung_mass"])
    a.mass(1, p["unsprung_mass"])
    a.link(a.unit(0) - a.unit(1), p["k_susp"], p["c_susp"])
    a.wheel(1, p["k_tyre"], p["c_tyre"], 0.0, 0.0)
    return a.done()


def _half_car(p: dict[str, np.ndarray]) -> VehicleMatrices:
    """Half car (4 DOF): body bounce z (up, at the centre of mass), body pitch theta (right-hand
    about +y: positive is nose-down, a point d ahead of the centre of mass moves by -d theta),
    front axle z_f and rear axle z_r (up). The front axle is ``a_front`` ahead of the centre of
    mass and is the vehicle's reference point; the rear axle is ``a_rear`` behind it.

        M diag(m_b, I_p, m_f, m_r);  suspension links (z - a_f theta) - z_f and (z + a_r theta) - z_r;
        tyres under z_f and z_r. Longitudinal acceleration a_x adds the pitch moment
        -m_b h a_x (h = cg_height above the road; braking pitches nose-down).
    """
    B = p["body_mass"].shape[0]
    a = _Assembly(B, 4)
    a.mass(0, p["body_mass"])
    a.mass(1, p["pitch_inertia"], translational=False)
    a.mass(2, p["axle_mass_front"])
    a.mass(3, p["axle_mass_rear"])
    af, ar = p["a_front"], p["a_rear"]
    a.link(a.body_point(af) - a.unit(2), p["k_susp_front"], p["c_susp_front"])
    a.link(a.body_point(-ar) - a.unit(3), p["k_susp_rear"], p["c_susp_rear"])
    a.wheel(2, p["k_tyre_front"], p["c_tyre_front"], 0.0, 0.0)
    a.wheel(3, p["k_tyre_rear"], p["c_tyre_rear"], -(af + ar), 0.0)
    a.pitch_load[:, 1] = -p["body_mass"] * p["cg_height"]
    return a.done()


def _truck_3d(p: dict[str, np.ndarray], rear_axles: tuple[float, ...]) -> VehicleMatrices:
    """Rigid body (bounce z, pitch theta, roll phi) on 2 + 2 len(rear_axles) wheel masses.
    ``rear_axles`` are offsets of each rear axle from the rear group's centre (+ ahead)."""
    B = p["body_mass"].shape[0]
    n_w = 2 + 2 * len(rear_axles)
    a = _Assembly(B, 3 + n_w)
    a.mass(0, p["body_mass"])
    a.mass(1, p["pitch_inertia"], translational=False)
    a.mass(2, p["roll_inertia"], translational=False)
    # cg_shift moves the body's centre of mass rearwards with the axles fixed (load position)
    af, ar, e = p["a_front"] + p["cg_shift"], p["a_rear"] - p["cg_shift"], p["half_track"]
    mf = p.get("wheel_mass_front", p.get("wheel_mass"))
    mr = p.get("wheel_mass_rear", p.get("wheel_mass"))
    axles = [(af, mf, "front")] + [(-ar + s, mr, "rear") for s in rear_axles]
    dof = 3
    for d, m_w, end in axles:
        for side in (1.0, -1.0):                      # left (+y), then right
            a.mass(dof, m_w)
            a.link(a.body_point(d, side * e) - a.unit(dof), p[f"k_susp_{end}"], p[f"c_susp_{end}"])
            a.wheel(dof, p[f"k_tyre_{end}"], p[f"c_tyre_{end}"], d - af, side * e)
            dof += 1
    a.pitch_load[:, 1] = -p["body_mass"] * p["cg_height"]
    return a.done()


def _two_axle_3d(p: dict[str, np.ndarray]) -> VehicleMatrices:
    """The paper's full-scale two-axle vehicle (Fig. 1b, Fig. 4), 7 DOF: body bounce z (up, at
    the centre of mass), pitch theta (right-hand about +y: nose-down positive; a body point d
    ahead of the centre of mass moves by -d theta), roll phi (right-hand about +x, the direction
    of travel: a body point e to the left, +y, moves by +e phi), then the wheel masses front-left,
    front-right, rear-left, rear-right (up). Each wheel mass hangs from the body point above it
    on a suspension spring and damper and stands on a tyre spring and damper; the front axle is
    ``a_front`` ahead of the centre of mass (the vehicle's reference point), the rear axle
    ``a_rear`` behind it, the wheels ``half_track`` either side of the centre line. All stiffness
    and damping values are per wheel. Longitudinal acceleration a_x adds the pitch moment
    -body_mass * cg_height * a_x. ``cg_shift`` (m, default 0, either sign) moves the centre of
    mass rearwards by that distance with the axles where they are: the body's load position,
    which sets the static axle-load split (front axle load = m_b g (a_rear - cg_shift) / L +
    2 m_w g, L = a_front + a_rear) without changing the wheel positions.
    """
    return _truck_3d(p, (0.0,))


def _three_axle_3d(p: dict[str, np.ndarray]) -> VehicleMatrices:
    """Front axle plus a rear tandem (Section 5.2's dump truck without the paper's equivalent
    axle), 9 DOF: body bounce, pitch, roll as in ``two_axle_3d``, then wheel masses front-left,
    front-right, tandem-front-left, -right, tandem-rear-left, -right. ``a_rear`` is the distance
    from the centre of mass to the centre of the tandem, whose axles are ``tandem_spacing``
    apart; the tandem axles are independent (no load-equalising beam), each with the rear
    suspension and tyre values per wheel."""
    s = p["tandem_spacing"]
    if np.all(s == s[0]):
        return _truck_3d(p, (s[0] / 2, -s[0] / 2))
    # the spacing varies across the batch: assemble member by member
    parts = [_truck_3d({k: v[i:i + 1] for k, v in p.items()}, (s[i] / 2, -s[i] / 2)) for i in range(s.size)]
    return VehicleMatrices(*[np.concatenate([getattr(q, f.name) for q in parts])
                             for f in dataclasses.fields(VehicleMatrices)])


PER_AXLE = ("axle_masses", "k_susp", "c_susp", "k_tyre", "c_tyre")
"""Per-axle arrays of the multi-axle planar models, one value per axle, front axle first."""


def indexed(name: str, i: int) -> str:
    """The scalar parameter name of axle ``i`` (1-based) of a per-axle array: ``k_susp[3]``."""
    return f"{name}[{i}]"


def _axle_names(name: str, n: int) -> tuple[str, ...]:
    """``name[1]`` ... ``name[n]``: the scalar parameters of a per-axle array."""
    return tuple(indexed(name, i) for i in range(1, n + 1))


def _axle_values(p: dict, name: str, n: int) -> list:
    """The values of axles 1..n of a per-axle array ``name``."""
    return [p[k] for k in _axle_names(name, n)]


def _tractor_axle_positions(o1, o2, p1, p2) -> list:
    """Every axle's distance behind the tractor's front axle, from the axle offsets of each body
    (``o1``, ``o2``, rearwards from its centre of mass) and the pin distances ``p1`` (tractor
    centre of mass to the pin) and ``p2`` (pin to the trailer's centre of mass)."""
    return [o - o1[0] for o in o1] + [p1 + p2 + o - o1[0] for o in o2]


def _rigid_truck(p: dict[str, np.ndarray], n: int) -> VehicleMatrices:
    """One rigid body (bounce z at the centre of mass, pitch theta nose-down positive) on ``n``
    axles, each a vertical DOF below the body point above it, on a suspension spring and damper,
    standing on a tyre spring and damper. ``axle_offsets[i]`` is axle i's distance behind the
    centre of mass (m, negative: ahead of it), so its body point moves by ``z + o_i theta``.
    DOFs: bounce, pitch, axle 1 ... axle n (up). Values per axle (both wheels of the axle)."""
    B = p["body_mass"].shape[0]
    a = _Assembly(B, 2 + n)
    a.mass(0, p["body_mass"])
    a.mass(1, p["pitch_inertia"], translational=False)
    off, mass, ks, cs, kt, ct = (_axle_values(p, name, n) for name in ("axle_offsets",) + PER_AXLE)
    for i in range(n):
        a.mass(2 + i, mass[i])
        a.link(a.body_point(-off[i]) - a.unit(2 + i), ks[i], cs[i])
        a.wheel(2 + i, kt[i], ct[i], off[0] - off[i], 0.0)
    a.pitch_load[:, 1] = -p["body_mass"] * p["cg_height"]
    return a.done()


def _tractor_semitrailer(p: dict[str, np.ndarray], n1: int, n2: int) -> VehicleMatrices:
    """Tractor and semitrailer, two rigid bodies joined by a pin (the fifth wheel), on ``n1`` +
    ``n2`` axles. Each body bounces and pitches (nose-down positive); the pin is ``tractor_to_pin``
    behind the tractor's centre of mass and ``trailer_to_pin`` ahead of the trailer's, and the
    two bodies' points there move together:

        z_tractor + p1 theta_tractor = z_trailer - p2 theta_trailer        (the pin)

    which eliminates the trailer's bounce (the independent coordinates are the tractor's bounce
    and pitch and the trailer's pitch; the pin force is the constraint's reaction and needs no
    spring). Axles hang from the body above them as in ``rigid_truck``, with offsets from each
    body's centre of mass (``axle_offsets_tractor``, ``axle_offsets_trailer``, positive
    rearwards). DOFs: tractor bounce, tractor pitch, trailer pitch, axle 1 ... axle n1 + n2.
    Longitudinal acceleration adds ``-m h a_x`` to each body's pitch (both centres of mass and
    the pin at ``cg_height``: each body braked by its own axles)."""
    B = p["tractor_mass"].shape[0]
    n = n1 + n2
    a = _Assembly(B, 4 + n)                       # full coordinates: z1, th1, z2, th2, axles
    a.mass(0, p["tractor_mass"])
    a.mass(1, p["tractor_pitch_inertia"], translational=False)
    a.mass(2, p["trailer_mass"])
    a.mass(3, p["trailer_pitch_inertia"], translational=False)
    o1 = _axle_values(p, "axle_offsets_tractor", n1)
    o2 = _axle_values(p, "axle_offsets_trailer", n2)
    p1, p2 = p["tractor_to_pin"], p["trailer_to_pin"]
    behind_front = _tractor_axle_positions(o1, o2, p1, p2)
    mass, ks, cs, kt, ct = (_axle_values(p, name, n) for name in PER_AXLE)
    for i in range(n):
        body = np.zeros((B, 4 + n))
        if i < n1:
            body[:, 0], body[:, 1] = 1.0, o1[i]
        else:
            body[:, 2], body[:, 3] = 1.0, o2[i - n1]
        a.mass(4 + i, mass[i])
        a.link(body - a.unit(4 + i), ks[i], cs[i])
        a.wheel(4 + i, kt[i], ct[i], -behind_front[i], 0.0)
    h = p["cg_height"]
    a.pitch_load[:, 1] = -p["tractor_mass"] * h
    a.pitch_load[:, 3] = -p["trailer_mass"] * h
    T = np.zeros((B, 4 + n, 3 + n))
    T[:, 0, 0] = T[:, 1, 1] = T[:, 3, 2] = 1.0
    T[:, 2, 0], T[:, 2, 1], T[:, 2, 2] = 1.0, p1, p2           # z2 = z1 + p1 th1 + p2 th2
    T[:, 4:, 3:] = np.eye(n)
    m = a.done()
    Tt = np.swapaxes(T, 1, 2)
    return VehicleMatrices(Tt @ m.M @ T, Tt @ m.C @ T, Tt @ m.K @ T, np.einsum("bd,bdu->bu", m.gravity, T),
                           m.contact @ T, m.k_tyre, m.c_tyre, m.dx, m.dy,
                           np.einsum("bd,bdu->bu", m.pitch_load, T), m.weight)


def _increasing(name: str, values: list[float]) -> list[str]:
    if any(b <= a for a, b in zip(values, values[1:])):
        return [f"{name}: must increase from the front axle to the rear (positive rearwards), got {values}"]
    return []


def _rigid_truck_check(n: int):
    def check(p: dict[str, float]) -> list[str]:
        return _increasing("axle_offsets", _axle_values(p, "axle_offsets", n))
    return check


def _tractor_check(n1: int, n2: int):
    def check(p: dict[str, float]) -> list[str]:
        o1, o2 = _axle_values(p, "axle_offsets_tractor", n1), _axle_values(p, "axle_offsets_trailer", n2)
        out = _increasing("axle_offsets_tractor", o1) + _increasing("axle_offsets_trailer", o2)
        first_trailer = p["tractor_to_pin"] + p["trailer_to_pin"] + o2[0]
        if not out and first_trailer <= o1[-1]:
            out.append(f"axle_offsets_trailer: the trailer's first axle ({first_trailer:.3f} m behind the tractor's "
                       f"centre of mass: tractor_to_pin + trailer_to_pin + axle_offsets_trailer[1]) must be behind "
                       f"the tractor's last ({o1[-1]:.3f} m)")
        return out
    return check


def _rigid_spacings(n: int):
    """Axle positions from detected spacings, the centre of mass at the same fraction of the
    front-to-rear axle distance as in the template."""
    def apply(params: dict[str, float], spacings: list[float]) -> dict[str, float]:
        off = _axle_values(params, "axle_offsets", n)
        d = np.concatenate([[0.0], np.cumsum(spacings)])
        frac = -off[0] / (off[-1] - off[0])
        out = dict(params)
        for i in range(n):
            out[indexed("axle_offsets", i + 1)] = float(d[i] - frac * d[-1])
        return out
    return apply


def _tractor_spacings(n1: int, n2: int):
    """Axle positions from detected spacings: each body's axles where detected; the tractor's
    centre of mass and the pin scaled with the tractor's axle group (front to last tractor axle),
    the trailer's centre of mass at the same fraction from the pin to its axle group's centre."""
    def apply(params: dict[str, float], spacings: list[float]) -> dict[str, float]:
        o1 = _axle_values(params, "axle_offsets_tractor", n1)
        o2 = _axle_values(params, "axle_offsets_trailer", n2)
        p1, p2 = params["tractor_to_pin"], params["trailer_to_pin"]
        old = np.array(_tractor_axle_positions(o1, o2, p1, p2))
        new = np.concatenate([[0.0], np.cumsum(spacings)])
        c1, pin = -o1[0], p1 - o1[0]                                    # behind the front axle
        scale = new[n1 - 1] / old[n1 - 1] if n1 > 1 else 1.0
        c1n, pinn = c1 * scale, pin * scale
        mid_old, mid_new = old[n1:].mean(), new[n1:].mean()
        c2 = pin + p2
        c2n = pinn + (c2 - pin) / (mid_old - pin) * (mid_new - pinn)
        out = dict(params, tractor_to_pin=float(pinn - c1n), trailer_to_pin=float(c2n - pinn))
        for i in range(n1):
            out[indexed("axle_offsets_tractor", i + 1)] = float(new[i] - c1n)
        for i in range(n2):
            out[indexed("axle_offsets_trailer", i + 1)] = float(new[n1 + i] - c2n)
        return out
    return apply


def _two_axle_spacings(params: dict[str, float], spacings: list[float]) -> dict[str, float]:
    """Wheelbase ``a_front + a_rear`` scaled to the detected spacing, the centre of mass at the
    same fraction of it."""
    scale = spacings[0] / (params["a_front"] + params["a_rear"])
    return dict(params, a_front=params["a_front"] * scale, a_rear=params["a_rear"] * scale)


def _three_axle_spacings(params: dict[str, float], spacings: list[float]) -> dict[str, float]:
    """The tandem spacing from the second spacing, the front axle to the tandem centre
    ``s1 + s2 / 2``, the centre of mass at the same fraction of it."""
    scale = (spacings[0] + spacings[1] / 2) / (params["a_front"] + params["a_rear"])
    return dict(params, tandem_spacing=spacings[1], a_front=params["a_front"] * scale,
                a_rear=params["a_rear"] * scale)


@dataclass(frozen=True)
class VehicleFamily:
    """Models of any number of axles (``rigid_truck``, ``tractor_semitrailer``): the axle
    layout comes from the lengths of the geometry arrays, and each layout is one
    :class:`VehicleModel` whose per-axle values are scalar parameters ``name[i]`` (1-based,
    front axle first). ``defaults`` is a realistic vehicle, used when no geometry array is given
    (any value given overrides its default, per-axle lists must then have its axle count); with
    a geometry of one's own every value without a zero default is needed."""

    name: str
    description: str
    geometry: tuple[str, ...]                   # arrays whose lengths set the layout
    scalars: dict[str, float | None]
    arrays: tuple[str, ...]                     # every per-axle array (geometry first)
    damping_arrays: tuple[str, ...]             # default 0 when a layout of one's own is given
    positive: frozenset[str]
    build: Callable[..., VehicleModel]
    defaults: dict[str, object]

    def layout(self, geometry_lengths: tuple[int, ...]) -> VehicleModel:
        return _family_model(self.name, geometry_lengths)

    def expand(self, params: dict) -> tuple[VehicleModel, dict[str, float]]:
        """The layout model and the flat parameters (``name[i]`` keys) of user parameters that
        give per-axle values as sequences (or already as ``name[i]`` keys). Raises ValueError
        naming the key for a wrong length, a missing geometry or a value that is not a number."""
        flat: dict[str, object] = {}
        lengths: dict[str, int] = {}
        for key, value in params.items():
            if isinstance(value, (list, tuple, np.ndarray)):
                if key not in self.arrays:
                    raise ValueError(f"{key}: a list is allowed only for the per-axle arrays of {self.name!r} "
                                     f"({', '.join(self.arrays)})")
                lengths[key] = len(value)
                flat.update((indexed(key, i + 1), v) for i, v in enumerate(value))
            else:
                base = key.split("[", 1)[0]
                if base in self.arrays and key != base:
                    lengths[base] = max(lengths.get(base, 0), _axle_index(key) or 0)
                elif key in self.arrays:
                    raise ValueError(f"{key}: give one value per axle as a list, front axle first")
                flat[key] = value
        given = [g for g in self.geometry if g in lengths]
        if not given:                     # the default vehicle's layout, values overridden
            own = dict(lengths)
            flat = {**_flatten(self.defaults), **flat}
            lengths = {k: len(v) for k, v in self.defaults.items() if isinstance(v, (list, tuple))}
            n = sum(lengths[g] for g in self.geometry)
            for key, m in own.items():
                if m != n:
                    raise ValueError(f"{key}: {m} values, but the default {self.name} has {n} axles (give "
                                     f"{' and '.join(self.geometry)} for a layout of your own)")
        elif len(given) < len(self.geometry):
            missing = [g for g in self.geometry if g not in lengths]
            raise ValueError(f"{missing[0]}: missing ({self.name!r} needs {' and '.join(self.geometry)})")
        shape = tuple(lengths[g] for g in self.geometry)
        model = self.layout(shape)
        n = sum(shape)
        for key, m in lengths.items():
            if key not in self.geometry and m != n:
                raise ValueError(f"{key}: {m} values, but the {self.name} has {n} axles "
                                 f"({' + '.join(str(x) for x in shape)} from {', '.join(self.geometry)})")
        return model, flat


def _axle_index(key: str) -> int | None:
    try:
        return int(key.split("[", 1)[1].rstrip("]"))
    except (IndexError, ValueError):
        return None


def _flatten(values: dict[str, object]) -> dict[str, float]:
    out = {}
    for k, v in values.items():
        if isinstance(v, (list, tuple)):
            out.update((indexed(k, i + 1), float(x)) for i, x in enumerate(v))
        else:
            out[k] = float(v)
    return out


def _layout_parameters(family: "VehicleFamily", shape: tuple[int, ...]) -> dict[str, float | None]:
    default_shape = tuple(len(family.defaults[g]) for g in family.geometry)
    use = _flatten(family.defaults) if shape == default_shape else {}
    out: dict[str, float | None] = {k: use.get(k, v) for k, v in family.scalars.items()}
    for g, n in zip(family.geometry, shape):
        out.update((k, use.get(k)) for k in _axle_names(g, n))
    for name in family.arrays:
        if name in family.geometry:
            continue
        zero = 0.0 if name in family.damping_arrays else None
        out.update((k, use.get(k, zero)) for k in _axle_names(name, sum(shape)))
    return out


def _build_rigid(family: "VehicleFamily", shape: tuple[int, ...]) -> VehicleModel:
    (n,) = shape
    if n < 2:
        raise ValueError(f"axle_offsets: a rigid_truck needs at least 2 axles, got {n}")
    params = _layout_parameters(family, shape)
    return VehicleModel(
        name=family.name, parameters=params,
        positive=frozenset(k for k in params if k.split("[")[0] in family.positive),
        dofs=("bounce", "pitch") + tuple(f"axle_{i}" for i in range(1, n + 1)),
        wheels=tuple(f"axle_{i}" for i in range(1, n + 1)),
        assemble=lambda p: _rigid_truck(p, n),
        description=f"{family.description} ({n} axles, {n + 2} DOF)",
        signed=frozenset(_axle_names("axle_offsets", n)),
        check=_rigid_truck_check(n), with_axle_spacings=_rigid_spacings(n), family=family.name,
        masses=("body_mass",) + _axle_names("axle_masses", n))


def _build_tractor(family: "VehicleFamily", shape: tuple[int, ...]) -> VehicleModel:
    n1, n2 = shape
    if n1 < 2 or n2 < 1:
        raise ValueError(f"axle_offsets_tractor, axle_offsets_trailer: a tractor_semitrailer needs at least 2 "
                         f"tractor axles and 1 trailer axle, got {n1} and {n2}")
    params = _layout_parameters(family, shape)
    n = n1 + n2
    return VehicleModel(
        name=family.name, parameters=params,
        positive=frozenset(k for k in params if k.split("[")[0] in family.positive),
        dofs=("tractor_bounce", "tractor_pitch", "trailer_pitch") + tuple(f"axle_{i}" for i in range(1, n + 1)),
        wheels=tuple(f"axle_{i}" for i in range(1, n + 1)),
        assemble=lambda p: _tractor_semitrailer(p, n1, n2),
        description=f"{family.description} ({n1} + {n2} axles, {n + 3} DOF)",
        signed=frozenset(_axle_names("axle_offsets_tractor", n1) + _axle_names("axle_offsets_trailer", n2)),
        check=_tractor_check(n1, n2), with_axle_spacings=_tractor_spacings(n1, n2), family=family.name,
        masses=("tractor_mass", "trailer_mass") + _axle_names("axle_masses", n))


# A 32 t four-axle rigid tipper: twin steer axles 1.9 m apart, a drive tandem 1.35 m apart, 5.9 m
# from the first steer axle to the first drive axle; values per axle (two or four tyres).
_RIGID_DEFAULTS = dict(
    body_mass=28500.0, pitch_inertia=178000.0, cg_height=1.8,
    axle_offsets=[-3.871, -1.971, 2.029, 3.379], axle_masses=[650.0, 650.0, 1100.0, 1100.0],
    k_susp=[6.0e5, 6.0e5, 1.2e6, 1.2e6], c_susp=[1.5e4, 1.5e4, 2.5e4, 2.5e4],
    k_tyre=[1.75e6, 1.75e6, 3.5e6, 3.5e6], c_tyre=[2.0e3, 2.0e3, 4.0e3, 4.0e3])

# A 36 t five-axle tractor-semitrailer (the US 3-S2, FHWA class 9): steer axle, drive tandem
# 1.3 m apart 4.6 m behind it, the pin 0.25 m ahead of the drive tandem's centre, the trailer's
# tandem 1.3 m apart 11.0 m behind the pin; axle loads near 53 / 151 / 151 kN (12,000 / 34,000 /
# 34,000 lb).
_TRACTOR_DEFAULTS = dict(
    tractor_mass=5600.0, tractor_pitch_inertia=14000.0, trailer_mass=26300.0, trailer_pitch_inertia=420000.0,
    tractor_to_pin=3.604, trailer_to_pin=5.81, cg_height=1.8,
    axle_offsets_tractor=[-1.396, 3.204, 4.504], axle_offsets_trailer=[4.54, 5.84],
    axle_masses=[700.0, 1100.0, 1100.0, 750.0, 750.0],
    k_susp=[4.0e5, 1.0e6, 1.0e6, 1.0e6, 1.0e6], c_susp=[1.0e4, 2.0e4, 2.0e4, 2.0e4, 2.0e4],
    k_tyre=[1.75e6, 3.5e6, 3.5e6, 3.5e6, 3.5e6], c_tyre=[2.0e3, 4.0e3, 4.0e3, 4.0e3, 4.0e3])

FAMILIES: dict[str, VehicleFamily] = {
    "rigid_truck": VehicleFamily(
        name="rigid_truck", description="planar rigid truck: body bounce and pitch, one DOF per axle",
        geometry=("axle_offsets",), scalars={"body_mass": None, "pitch_inertia": None, "cg_height": 1.0},
        arrays=("axle_offsets",) + PER_AXLE, damping_arrays=("c_susp", "c_tyre"),
        positive=frozenset({"body_mass", "pitch_inertia", "axle_masses", "k_susp", "k_tyre"}),
        build=_build_rigid, defaults=_RIGID_DEFAULTS),
    "tractor_semitrailer": VehicleFamily(
        name="tractor_semitrailer",
        description="planar tractor-semitrailer: two bodies (bounce, pitch) joined by a pin, one DOF per axle",
        geometry=("axle_offsets_tractor", "axle_offsets_trailer"),
        scalars={"tractor_mass": None, "tractor_pitch_inertia": None, "trailer_mass": None,
                 "trailer_pitch_inertia": None, "tractor_to_pin": None, "trailer_to_pin": None, "cg_height": 1.0},
        arrays=("axle_offsets_tractor", "axle_offsets_trailer") + PER_AXLE, damping_arrays=("c_susp", "c_tyre"),
        positive=frozenset({"tractor_mass", "tractor_pitch_inertia", "trailer_mass", "trailer_pitch_inertia",
                            "tractor_to_pin", "trailer_to_pin", "axle_masses", "k_susp", "k_tyre"}),
        build=_build_tractor, defaults=_TRACTOR_DEFAULTS),
}


@functools.lru_cache(maxsize=None)
def _family_model(name: str, shape: tuple[int, ...]) -> VehicleModel:
    family = FAMILIES[name]
    return family.build(family, shape)


def _static_axle_split(assemble, params: dict[str, float]) -> np.ndarray:
    """Static wheel loads (N) of a vehicle standing on rigid level ground."""
    one = {k: np.array([v], dtype=float) for k, v in params.items()}
    m = assemble(one)
    Kt = m.K[0] + np.einsum("j,jv,jw->vw", m.k_tyre[0], m.contact[0], m.contact[0])
    u = np.linalg.solve(Kt, m.gravity[0])
    return -m.k_tyre[0] * (m.contact[0] @ u)


# The paper's truck (Section 4.6) and field truck (Section 5.2)
_TRUCK = dict(body_mass=24808.0, pitch_inertia=172160.0, roll_inertia=31496.0, k_susp_front=727812.0,
              k_susp_rear=1969034.0, c_susp_front=2189.6, c_susp_rear=7181.8, k_tyre_front=1972900.0,
              k_tyre_rear=4735000.0, c_tyre_front=0.0, c_tyre_rear=0.0, half_track=0.915, cg_height=1.5,
              cg_shift=0.0)
_WHEELBASE = 6.25
_FIELD_LOADS = (80.0e3, 95.6e3, 95.6e3)


def _paper_truck_geometry() -> tuple[float, float]:
    """a_front, a_rear such that the static axle loads of the two-axle model are in the ratio
    80.0 : 191.2 kN (Section 5.2) with a 6.25 m wheelbase. The body's share of the front load
    is m_b g a_rear / L, the wheels add 2 m_w g: a_rear = (W_f - 2 m_w g) L / (m_b g) with
    W_f = W 80.0 / 271.2 and W the model's total weight."""
    m_w = 725.4
    W = (_TRUCK["body_mass"] + 4 * m_w) * GRAVITY
    front = W * _FIELD_LOADS[0] / sum(_FIELD_LOADS)
    a_rear = (front - 2 * m_w * GRAVITY) * _WHEELBASE / (_TRUCK["body_mass"] * GRAVITY)
    return _WHEELBASE - a_rear, a_rear


_A_FRONT, _A_REAR = _paper_truck_geometry()

_TRUCK_PARAMS = {**_TRUCK, "wheel_mass": 725.4, "a_front": _A_FRONT, "a_rear": _A_REAR}
_TANDEM_PARAMS = {**_TRUCK, "wheel_mass_front": 725.4, "wheel_mass_rear": 362.7,
                  "k_susp_rear": _TRUCK["k_susp_rear"] / 2, "c_susp_rear": _TRUCK["c_susp_rear"] / 2,
                  "k_tyre_rear": _TRUCK["k_tyre_rear"] / 2, "tandem_spacing": 1.2}


@functools.cache
def _tandem_geometry() -> tuple[float, float]:
    """a_front, a_rear of the three-axle truck such that the front axle carries 80.0 / 271.2 of
    the weight with 6.25 m from the front axle to the tandem centre (solved numerically: with
    independent tandem axles the body's pitch makes the split statically indeterminate). Solved
    on first use (the first time ``MODELS["three_axle_3d"]`` is looked up), not at import."""
    from scipy.optimize import brentq

    target = _FIELD_LOADS[0] / sum(_FIELD_LOADS)

    def excess(a_rear):
        f = _static_axle_split(_three_axle_3d, {**_TANDEM_PARAMS, "a_front": _WHEELBASE - a_rear, "a_rear": a_rear})
        return f[:2].sum() / f.sum() - target

    a_rear = brentq(excess, 0.5, _WHEELBASE - 0.5, xtol=1e-12)
    return _WHEELBASE - a_rear, a_rear


class _Models(MutableMapping):
    """name -> :class:`VehicleModel`, in the order given; an entry given as a function is
    built on first lookup (``three_axle_3d``: its default geometry is solved then, not at import)."""

    def __init__(self, entries: dict):
        self._entries = dict(entries)

    def __getitem__(self, name: str) -> VehicleModel:
        entry = self._entries[name]
        if not isinstance(entry, VehicleModel):
            entry = self._entries[name] = entry()
        return entry

    def __setitem__(self, name: str, model: VehicleModel) -> None:
        self._entries[name] = model

    def __delitem__(self, name: str) -> None:
        del self._entries[name]

    def __contains__(self, name) -> bool:
        return name in self._entries

    def __iter__(self):
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"MODELS({', '.join(self._entries)})"


def _three_axle_model() -> VehicleModel:
    a_front, a_rear = _tandem_geometry()
    return VehicleModel(
        name="three_axle_3d",
        parameters={**_TANDEM_PARAMS, "a_front": a_front, "a_rear": a_rear},
        positive=frozenset({"body_mass", "pitch_inertia", "roll_inertia", "wheel_mass_front", "wheel_mass_rear",
                            "k_susp_front", "k_susp_rear", "k_tyre_front", "k_tyre_rear", "half_track",
                            "a_front", "a_rear", "tandem_spacing"}),
        dofs=("bounce", "pitch", "roll", "wheel_fl", "wheel_fr", "wheel_t1l", "wheel_t1r", "wheel_t2l", "wheel_t2r"),
        wheels=("fl", "fr", "t1l", "t1r", "t2l", "t2r"),
        assemble=_three_axle_3d,
        masses=("body_mass", "wheel_mass_front", "wheel_mass_rear"),
        description="three-axle truck: front axle and rear tandem 1.2 m apart (9 DOF; Section 5.2)",
        signed=frozenset({"cg_shift"}),
        with_axle_spacings=_three_axle_spacings,
    )


MODELS: MutableMapping[str, VehicleModel] = _Models({
    "sdof": VehicleModel(
        name="sdof",
        parameters={"mass": None, "stiffness": None, "damping": 0.0},
        positive=frozenset({"mass", "stiffness"}),
        dofs=("bounce",),
        wheels=("contact",),
        assemble=_sdof,
        masses=("mass",),
        description="single-degree-of-freedom sprung mass (paper Fig. 1a): mass (kg), "
                    "stiffness (N/m), damping (N s/m)",
    ),
    "quarter_car": VehicleModel(
        name="quarter_car",
        parameters={"sprung_mass": None, "unsprung_mass": None, "k_susp": None, "c_susp": 0.0,
                    "k_tyre": None, "c_tyre": 0.0},
        positive=frozenset({"sprung_mass", "unsprung_mass", "k_susp", "k_tyre"}),
        dofs=("sprung", "unsprung"),
        wheels=("tyre",),
        assemble=_quarter_car,
        masses=("sprung_mass", "unsprung_mass"),
        description="quarter car: sprung and unsprung mass, suspension and tyre springs and dampers",
    ),
    "half_car": VehicleModel(
        name="half_car",
        parameters={"body_mass": None, "pitch_inertia": None, "axle_mass_front": None,
                    "axle_mass_rear": None, "k_susp_front": None, "k_susp_rear": None,
                    "c_susp_front": 0.0, "c_susp_rear": 0.0, "k_tyre_front": None, "k_tyre_rear": None,
                    "c_tyre_front": 0.0, "c_tyre_rear": 0.0, "a_front": None, "a_rear": None,
                    "cg_height": 1.0},
        positive=frozenset({"body_mass", "pitch_inertia", "axle_mass_front", "axle_mass_rear",
                            "k_susp_front", "k_susp_rear", "k_tyre_front", "k_tyre_rear", "a_front", "a_rear"}),
        dofs=("bounce", "pitch", "axle_front", "axle_rear"),
        wheels=("front", "rear"),
        assemble=_half_car,
        masses=("body_mass", "axle_mass_front", "axle_mass_rear"),
        description="half car (4 DOF): body bounce and pitch, front and rear axle masses",
        with_axle_spacings=_two_axle_spacings,
    ),
    "two_axle_3d": VehicleModel(
        name="two_axle_3d",
        parameters=dict(_TRUCK_PARAMS),
        positive=frozenset({"body_mass", "pitch_inertia", "roll_inertia", "wheel_mass", "k_susp_front",
                            "k_susp_rear", "k_tyre_front", "k_tyre_rear", "half_track", "a_front", "a_rear"}),
        dofs=("bounce", "pitch", "roll", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"),
        wheels=("fl", "fr", "rl", "rr"),
        assemble=_two_axle_3d,
        masses=("body_mass", "wheel_mass"),
        description="the paper's full-scale two-axle 3D truck (7 DOF; defaults: Section 4.6)",
        signed=frozenset({"cg_shift"}),
        with_axle_spacings=_two_axle_spacings,
    ),
    "three_axle_3d": _three_axle_model,
})


MODEL_NAMES = tuple(MODELS) + tuple(FAMILIES)
"""Every vehicle model a scenario may name: the fixed ones, then the axle-count families."""


def get_model(name: str) -> VehicleModel:
    """A fixed model by name (families need their layout: :func:`resolve_model`)."""
    try:
        return MODELS[name]
    except KeyError:
        if name in FAMILIES:
            return resolve_model(name, {})[0]
        raise ValueError(f"unknown vehicle model {name!r} (allowed: {', '.join(MODEL_NAMES)})") from None


def resolve_model(name: str, params: dict) -> tuple[VehicleModel, dict]:
    """The model of a vehicle and its parameters with per-axle lists flattened to ``name[i]``
    keys. For a fixed model the parameters come back as given; for a family
    (``rigid_truck``, ``tractor_semitrailer``) the layout is read from the geometry arrays
    (or is the family's default vehicle when none is given). Raises ValueError naming the key."""
    if name in MODELS:
        return MODELS[name], dict(params)
    if name in FAMILIES:
        return FAMILIES[name].expand(params)
    raise ValueError(f"unknown vehicle model {name!r} (allowed: {', '.join(MODEL_NAMES)})")


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of a scenario: a ``model`` (a name of ``MODEL_NAMES``), its physical
    ``params`` (name -> SI value; the model's defaults fill the rest), an optional ``label`` for
    reports, and how it travels.

    ``x0`` is the position of the reference point (SDOF: the contact point; multi-axle: the front
    axle) at t = 0; it moves in +x along the lateral line ``y`` (its centre line) at ``speed``
    (m/s) with constant ``acceleration`` (m/s^2; negative brakes, to a stop at most), or follows
    ``speed_profile`` = (times, speeds), in which case ``speed`` is the profile's first speed.
    """

    model: str
    params: dict[str, float]
    speed: float
    x0: float = 0.0
    y: float = 0.0
    label: str = ""
    acceleration: float = 0.0
    speed_profile: tuple[np.ndarray, np.ndarray] | None = None
    _model: VehicleModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        vmodel, given = resolve_model(self.model, self.params)
        object.__setattr__(self, "_model", vmodel)
        full = {}
        for name, default in vmodel.parameters.items():
            if name in given:
                full[name] = float(given[name])
            elif default is None:
                raise ValueError(f"vehicle model {self.model!r} needs parameter {name!r}")
            else:
                full[name] = float(default)
        unknown = set(given) - set(vmodel.parameters)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)} for vehicle model {self.model!r} "
                             f"(allowed: {', '.join(vmodel.parameters)})")
        problems = vmodel.problems(full)
        if problems:
            raise ValueError("; ".join(problems))
        if not np.isfinite(self.speed) or breaks_sign(vmodel.sign_rule("speed"), self.speed):
            raise ValueError(f"speed must be > 0, got {self.speed!r}")
        if not np.isfinite(self.acceleration):
            raise ValueError(f"acceleration must be finite, got {self.acceleration!r}")
        if self.speed_profile is not None:
            t, v = (np.asarray(a, dtype=float) for a in self.speed_profile)
            problem = speed_profile_problem(t, v)
            if problem is not None:
                rule, value = problem
                raise ValueError({
                    "pairs": "speed_profile needs at least 2 (time, speed) pairs",
                    "finite": "speed_profile: time and speed must be finite",
                    "increasing": "speed_profile: time must be strictly increasing",
                    "speed": f"speed_profile: speed must be >= 0, got {value!r}",
                    "start": f"speed_profile must start at t <= 0, starts at {value!r}"}[rule])
            if self.acceleration != 0:
                raise ValueError("give either acceleration or speed_profile, not both")
            object.__setattr__(self, "speed_profile", (t, v))
        object.__setattr__(self, "params", full)

    @property
    def definition(self) -> VehicleModel:
        """The vehicle's :class:`VehicleModel` (its parameters, DOFs, wheels, assembly; "spec"
        names only the pydantic classes of scenario.py)."""
        return self._model

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Every parameter that a batch may vary: the model's, then ``KINEMATIC_PARAMETERS``."""
        return tuple(self._model.parameters) + KINEMATIC_PARAMETERS

    def value(self, name: str) -> float:
        """The value of parameter ``name``: a model parameter or a kinematic one (speed, ...)."""
        if name in KINEMATIC_PARAMETERS:
            return float(getattr(self, name))
        return self.params[name]

    def gross_weight(self) -> float:
        return self._model.gross_weight(self.params)

    def natural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies (Hz, ascending) of the vehicle standing on rigid ground:
        eigenvalues of (K_v + sum_j k_j a_j^T a_j, M_v)."""
        from scipy.linalg import eigh
        m = self.matrices()
        Kt = m.K[0] + np.einsum("j,jv,jw->vw", m.k_tyre[0], m.contact[0], m.contact[0])
        return np.sqrt(np.abs(eigh(Kt, m.M[0], eigvals_only=True))) / (2 * np.pi)

    def static_wheel_loads(self) -> np.ndarray:
        """Wheel loads (N, compressive positive) standing still on rigid level ground."""
        return _static_axle_split(self._model.assemble, self.params)

    def axles(self) -> np.ndarray:
        """Each axle's longitudinal offset from the reference point (m, positive ahead), front
        axle first (:meth:`VehicleModel.axles` of the nominal parameters)."""
        return self._model.axles(self.params)

    @property
    def axle_count(self) -> int:
        """Number of axles (distinct longitudinal wheel positions)."""
        return len(self.axles())

    def axle_spacings(self) -> np.ndarray:
        """Distances between consecutive axles (m, front to rear): what an axle detector gives."""
        return -np.diff(self.axles())

    def static_axle_loads(self) -> np.ndarray:
        """:meth:`static_wheel_loads` summed per axle (N, front axle first): what a static scale
        gives."""
        loads = self.static_wheel_loads()
        of = self._model.wheel_axles(self.params)
        return np.array([loads[of == a].sum() for a in range(len(self.axles()))])

    def matrices(self) -> VehicleMatrices:
        """The model's matrices for the nominal parameters (a batch of one)."""
        return self._model.assemble({k: np.array([v]) for k, v in self.params.items()})

    def wheel_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(dx, dy) of each wheel's contact point from the reference point, nominal values."""
        m = self.matrices()
        return m.dx[0].copy(), m.dy[0].copy()
