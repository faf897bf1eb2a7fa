"""An independent reference solver for the coupled vehicle-bridge model of docs/model.md.

Written from scratch for the tests: it imports nothing from vbident (no integrator, no
interaction module, no vehicle matrices). It shares with vbident only the *inputs* -- a bridge
object (its own analytic beam, or the analytic plate below, which vbident can also take), a
road object with ``elevation(x)`` and ``slope(x)``, and plain parameter values -- and the
equations as documented:

    xi'' + 2 zeta omega xi' + omega^2 xi = - sum_j N_j^T F_j                  (Eq. 8, 21, 23)
    M u'' + C u' + K u                   =   g + sum_j a_j^T F_j              (Eq. 3, 22)
    Delta_j  = a_j u  - N_j xi  - r(x_j)                                       (Eq. 15)
    Delta_j' = a_j u' - N_j xi' - V N'_j xi - r'(x_j) V                        (Eq. 16)
    F_j      = max(0, -k_j Delta_j - c_j Delta_j')   (compressive positive)    (Eq. 2, 18)

``N_j = Phi(x_j, y_j)`` (zero off the deck), ``N'_j = dPhi/dx``. At t = 0 bridge and vehicles are
in static equilibrium with every wheel in contact, velocities zero.

Method. ``scipy.integrate.solve_ivp(method="DOP853")`` on the first-order form, tight
tolerances (rtol 1e-10; atol per component, scaled so that the error of every mode's share of
the acceleration is below ``acc_tol``), **piecewise**: the integration is restarted

* at every time a wheel (or moving force) enters or leaves the deck -- the shape under it has
  a slope discontinuity there, and the convective term ``V N'_j xi`` jumps;
* at every lift-off and landing, found as a sign change of the *unclamped* contact force
  ``-k_j Delta_j - c_j Delta_j'`` by solve_ivp's event location; inside a piece the contact set
  is fixed, so the right-hand side is smooth and DOP853 never steps across a kink.

Outputs are read from the dense output at the requested times; accelerations (bridge and
vehicle) are **evaluated from the equations of motion** at those times, not differenced.

Vehicle models (constant speed) are derived here from Newton's laws with the conventions of
docs/vehicles.md: translations up; pitch theta a right-hand rotation about +y (nose-down
positive: a body point d ahead of the centre of mass moves by -d theta); roll phi a right-hand
rotation about +x (a body point e to the left, +y, moves by +e phi); the reference point of a
multi-axle vehicle is its front axle; stiffness and damping of the 3D truck are per wheel.
Several vehicles at once (a convoy) are stacked block-diagonally.

Units SI; displacement and acceleration positive up; strain positive in tension; x from the
entry support.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

G = 9.81
"""Acceleration of gravity (m/s^2), the value docs/model.md states."""


# =============================================================================== bridges
@dataclass(frozen=True)
class AnalyticBeam:
    """Simply supported Euler-Bernoulli beam, the reference's own closed form:

        Phi_n(x) = sqrt(2 / (m L)) sin(n pi x / L),   omega_n = (n pi / L)^2 sqrt(EI / m),

    strain at the bottom fibre ``c Phi_n''`` (a sagging beam, w'' > 0, has its bottom fibre in
    tension). A line: y is ignored. Shapes are zero off the span."""

    length: float
    youngs_modulus: float
    second_moment: float
    mass_per_length: float
    modes: int
    damping_ratio: float = 0.0
    bottom_fibre: float | None = None

    def __post_init__(self):
        k = self._k
        object.__setattr__(self, "_fast", (k, self.amplitude, self.amplitude * k))

    @property
    def n_modes(self) -> int:
        return int(self.modes)

    @property
    def _k(self):
        return np.arange(1, self.n_modes + 1) * np.pi / self.length

    @property
    def omega(self):
        return self._k**2 * np.sqrt(self.youngs_modulus * self.second_moment / self.mass_per_length)

    @property
    def frequencies_hz(self):
        return self.omega / (2 * np.pi)

    @property
    def damping_ratios(self):
        return np.full(self.n_modes, float(self.damping_ratio))

    x_start = 0.0
    is_line = True
    y_range = None

    @property
    def x_end(self):
        return float(self.length)

    @property
    def has_strain(self):
        return self.bottom_fibre is not None

    @property
    def amplitude(self) -> float:
        """Largest value of any mode shape."""
        return float(np.sqrt(2.0 / (self.mass_per_length * self.length)))

    def _arg(self, x):
        x = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
        return x, np.multiply.outer(x, self._k), ((x >= 0) & (x <= self.length))[:, None]

    def shapes_at(self, x, y=None):
        x, a, on = self._arg(x)
        return np.where(on, self.amplitude * np.sin(a), 0.0)

    def slopes_at(self, x, y=None):
        x, a, on = self._arg(x)
        return np.where(on, self.amplitude * self._k * np.cos(a), 0.0)

    def strains_at(self, x, y=None):
        if self.bottom_fibre is None:
            raise ValueError("bottom_fibre is needed for strain")
        x, a, on = self._arg(x)
        return np.where(on, -self.bottom_fibre * self.amplitude * self._k**2 * np.sin(a), 0.0)

    def shapes_and_slopes_on(self, x, y):
        """(Phi, dPhi/dx) at points known to be on the span (no masking; the solver's fast path)."""
        k, amp, ampk = self._fast
        a = np.multiply.outer(x, k)
        return amp * np.sin(a), ampk * np.cos(a)


@dataclass(frozen=True, eq=False)
class NavierPlate:
    """Rectangular Kirchhoff plate simply supported on all four edges (Navier modes), a deck of
    ``length`` (x) by ``width`` (y), with the x = 0 and x = length edges the supports a vehicle
    crosses. Mode (p, q):

        Phi_pq(x, y) = 2 / sqrt(rho h L B) sin(p pi x / L) sin(q pi y / B)   (int rho h Phi^2 = 1)
        omega_pq     = pi^2 ((p / L)^2 + (q / B)^2) sqrt(D / (rho h)),   D = E h^3 / (12 (1 - nu^2))

    the ``modes`` lowest, ascending. Bottom longitudinal strain (z = -h/2, tension positive):
    ``eps_x = (h / 2) d2w/dx2``. Implements vbident's ``Bridge`` protocol, so the same object is
    the input of both vbident and the reference solver. Points off 0 <= x <= L see zero shapes;
    points with y outside the deck are an error."""

    length: float
    width: float
    thickness: float
    youngs_modulus: float
    density: float
    poisson_ratio: float = 0.15
    modes: int = 20
    damping_ratio: float = 0.0
    _pq: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        L, B = self.length, self.width
        n = int(np.ceil(np.sqrt(self.modes))) + self.modes
        p, q = np.meshgrid(np.arange(1, n + 1), np.arange(1, n + 1), indexing="ij")
        lam = (p / L) ** 2 + (q / B) ** 2
        order = np.lexsort((q.ravel(), p.ravel(), lam.ravel()))[: self.modes]
        object.__setattr__(self, "_pq", np.stack([p.ravel()[order], q.ravel()[order]], axis=1))
        object.__setattr__(self, "_fast", (self._kx, self._ky, self.amplitude))

    @property
    def n_modes(self):
        return int(self.modes)

    @property
    def mode_indices(self) -> np.ndarray:
        """(modes, 2) half-wave numbers (p along x, q across y) of each mode."""
        return self._pq.copy()

    @property
    def _rho_h(self):
        return self.density * self.thickness

    @property
    def omega(self):
        D = self.youngs_modulus * self.thickness**3 / (12 * (1 - self.poisson_ratio**2))
        kx, ky = self._kx, self._ky
        return (kx**2 + ky**2) * np.sqrt(D / self._rho_h)

    @property
    def frequencies_hz(self):
        return self.omega / (2 * np.pi)

    @property
    def damping_ratios(self):
        return np.full(self.n_modes, float(self.damping_ratio))

    @property
    def _kx(self):
        return self._pq[:, 0] * np.pi / self.length

    @property
    def _ky(self):
        return self._pq[:, 1] * np.pi / self.width

    x_start = 0.0
    is_line = False
    has_strain = True

    @property
    def x_end(self):
        return float(self.length)

    @property
    def y_range(self):
        return (0.0, float(self.width))

    @property
    def amplitude(self) -> float:
        return float(2.0 / np.sqrt(self._rho_h * self.length * self.width))

    def _prep(self, x, y):
        x = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
        y = np.broadcast_to(np.asarray(y, dtype=float), x.shape).ravel()
        if np.any((y < 0) | (y > self.width)):
            raise ValueError(f"points with y outside the deck 0 .. {self.width} m")
        on = ((x >= 0) & (x <= self.length))[:, None]
        return x, y, on

    def shapes_at(self, x, y):
        x, y, on = self._prep(x, y)
        return np.where(on, self.amplitude * np.sin(np.multiply.outer(x, self._kx))
                        * np.sin(np.multiply.outer(y, self._ky)), 0.0)

    def slopes_at(self, x, y):
        x, y, on = self._prep(x, y)
        return np.where(on, self.amplitude * self._kx * np.cos(np.multiply.outer(x, self._kx))
                        * np.sin(np.multiply.outer(y, self._ky)), 0.0)

    def strains_at(self, x, y):
        x, y, on = self._prep(x, y)
        return np.where(on, -0.5 * self.thickness * self.amplitude * self._kx**2
                        * np.sin(np.multiply.outer(x, self._kx)) * np.sin(np.multiply.outer(y, self._ky)), 0.0)

    def shapes_and_slopes_on(self, x, y):
        kx, ky, amp = self._fast
        ax = np.multiply.outer(x, kx)
        sy = amp * np.sin(np.multiply.outer(y, ky))
        return np.sin(ax) * sy, (kx * np.cos(ax)) * sy


# =============================================================================== vehicles
@dataclass(frozen=True, eq=False)
class RefVehicle:
    """A linear vehicle as the reference sees it: ``M u'' + C u' + K u = g + A^T F`` with
    ``A`` (wheels, DOFs) the contact rows, ``k, c`` (wheels,) the tyre springs and dampers,
    ``dx, dy`` the wheel offsets from the reference point, and its kinematics."""

    name: str
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    gravity: np.ndarray
    A: np.ndarray
    k: np.ndarray
    c: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    speed: float
    x0: float = 0.0
    y: float = 0.0
    dofs: tuple = ()
    wheels: tuple = ()

    @property
    def n_dof(self):
        return self.M.shape[0]

    @property
    def n_wheels(self):
        return self.A.shape[0]


def _springs(n, links):
    """Stiffness or damping matrix of springs whose elongation is ``b . u``: the potential
    energy 1/2 k (b . u)^2 of each gives K = sum k b b^T (its generalised force is -k (b.u) b)."""
    K = np.zeros((n, n))
    for kk, b in links:
        b = np.asarray(b, dtype=float)
        K += kk * np.outer(b, b)
    return K


def sdof(*, mass, stiffness, damping=0.0, speed, x0=0.0, y=0.0):
    """Paper Eq. 1-2: M d'' = -M g + F, F = -K Delta - C Delta'. One DOF (the mass, up); the
    vehicle's spring and damper stand on the road, so they are the 'tyre' (K_v = C_v = 0)."""
    z = np.zeros((1, 1))
    return RefVehicle("sdof", np.array([[mass]], float), z, z.copy(), np.array([-mass * G]),
                      np.array([[1.0]]), np.array([stiffness], float), np.array([damping], float),
                      np.zeros(1), np.zeros(1), float(speed), float(x0), float(y), ("bounce",), ("contact",))


def quarter_car(*, sprung_mass, unsprung_mass, k_susp, k_tyre, c_susp=0.0, c_tyre=0.0, speed, x0=0.0, y=0.0):
    """DOFs z_s, z_u (up):
        m_s z_s'' = -m_s g - k_s (z_s - z_u) - c_s (z_s' - z_u')
        m_u z_u'' = -m_u g + k_s (z_s - z_u) + c_s (z_s' - z_u') + F      (tyre under z_u)"""
    b = [1.0, -1.0]
    return RefVehicle("quarter_car", np.diag([sprung_mass, unsprung_mass]).astype(float),
                      _springs(2, [(c_susp, b)]), _springs(2, [(k_susp, b)]),
                      np.array([-sprung_mass * G, -unsprung_mass * G]), np.array([[0.0, 1.0]]),
                      np.array([k_tyre], float), np.array([c_tyre], float), np.zeros(1), np.zeros(1),
                      float(speed), float(x0), float(y), ("sprung", "unsprung"), ("tyre",))


def half_car(*, body_mass, pitch_inertia, axle_mass_front, axle_mass_rear, k_susp_front, k_susp_rear,
             k_tyre_front, k_tyre_rear, a_front, a_rear, c_susp_front=0.0, c_susp_rear=0.0,
             c_tyre_front=0.0, c_tyre_rear=0.0, cg_height=1.0, speed, x0=0.0, y=0.0):
    """DOFs z, theta, z_f, z_r. The body point d ahead of the centre of mass is at z - d theta
    (pitch nose-down positive). The front suspension's elongation is s_f = (z - a_f theta) - z_f,
    the rear's s_r = (z + a_r theta) - z_r; each pushes the body with f = -k s - c s' at its
    point, so

        m_b z''      = -m_b g + f_f + f_r
        I theta''    = -a_f f_f + a_r f_r     (an upward force ahead of the c.o.m. pitches nose-up)
        m_f z_f''    = -m_f g - f_f + F_f,    m_r z_r'' = -m_r g - f_r + F_r

    which is K = sum k b b^T with b_f = [1, -a_f, -1, 0], b_r = [1, a_r, 0, -1]. The front axle
    is the reference point (dx = 0), the rear axle at dx = -(a_f + a_r). ``cg_height`` only
    matters when the speed changes (not modelled here)."""
    bf, br = [1.0, -a_front, -1.0, 0.0], [1.0, a_rear, 0.0, -1.0]
    return RefVehicle("half_car", np.diag([body_mass, pitch_inertia, axle_mass_front, axle_mass_rear]).astype(float),
                      _springs(4, [(c_susp_front, bf), (c_susp_rear, br)]),
                      _springs(4, [(k_susp_front, bf), (k_susp_rear, br)]),
                      np.array([-body_mass * G, 0.0, -axle_mass_front * G, -axle_mass_rear * G]),
                      np.array([[0, 0, 1.0, 0], [0, 0, 0, 1.0]]),
                      np.array([k_tyre_front, k_tyre_rear], float), np.array([c_tyre_front, c_tyre_rear], float),
                      np.array([0.0, -(a_front + a_rear)]), np.zeros(2), float(speed), float(x0), float(y),
                      ("bounce", "pitch", "axle_front", "axle_rear"), ("front", "rear"))


def two_axle_3d(*, body_mass, pitch_inertia, roll_inertia, wheel_mass, k_susp_front, k_susp_rear,
                c_susp_front, c_susp_rear, k_tyre_front, k_tyre_rear, c_tyre_front, c_tyre_rear,
                a_front, a_rear, half_track, cg_height=1.5, cg_shift=0.0, speed, x0=0.0, y=0.0):
    """The paper's two-axle truck (Fig. 1b), 7 DOF: z, theta, phi, then wheel masses fl, fr, rl,
    rr. The body point (d ahead, e left of the centre of mass) moves by z - d theta + e phi. The
    suspension of wheel i (at d_i, e_i) has elongation s_i = z - d_i theta + e_i phi - w_i and
    pushes the body up with f_i = -k_i s_i - c_i s_i' at its point:

        m_b z'' = -m_b g + sum f_i;  I_p theta'' = sum (-d_i) f_i;  I_r phi'' = sum e_i f_i;
        m_w w_i'' = -m_w g - f_i + F_i                                     (per wheel values)

    i.e. K = sum k_i b_i b_i^T, b_i = [1, -d_i, e_i, -unit_i]. Front wheels at d = a_front
    (+ cg_shift: the centre of mass moves rearwards, axles fixed), rear at d = -(a_rear -
    cg_shift); left e = +half_track. The front axle is the reference point."""
    af, ar, e = a_front + cg_shift, a_rear - cg_shift, half_track
    wheels = [(af, e, "front"), (af, -e, "front"), (-ar, e, "rear"), (-ar, -e, "rear")]
    ks = {"front": k_susp_front, "rear": k_susp_rear}
    cs = {"front": c_susp_front, "rear": c_susp_rear}
    kt = {"front": k_tyre_front, "rear": k_tyre_rear}
    ct = {"front": c_tyre_front, "rear": c_tyre_rear}
    kl, cl = [], []
    for i, (d, ei, end) in enumerate(wheels):
        b = np.zeros(7)
        b[:3] = [1.0, -d, ei]
        b[3 + i] = -1.0
        kl.append((ks[end], b))
        cl.append((cs[end], b))
    M = np.diag([body_mass, pitch_inertia, roll_inertia] + [wheel_mass] * 4).astype(float)
    g = np.array([-body_mass * G, 0.0, 0.0] + [-wheel_mass * G] * 4)
    A = np.zeros((4, 7))
    A[np.arange(4), 3 + np.arange(4)] = 1.0
    return RefVehicle("two_axle_3d", M, _springs(7, cl), _springs(7, kl), g, A,
                      np.array([kt[w[2]] for w in wheels], float), np.array([ct[w[2]] for w in wheels], float),
                      np.array([d - af for d, _, _ in wheels]), np.array([ei for _, ei, _ in wheels]),
                      float(speed), float(x0), float(y),
                      ("bounce", "pitch", "roll", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"),
                      ("fl", "fr", "rl", "rr"))


MODELS = {"sdof": sdof, "quarter_car": quarter_car, "half_car": half_car, "two_axle_3d": two_axle_3d}


def vehicle(model: str, params: dict, *, speed: float, x0: float = 0.0, y: float = 0.0) -> RefVehicle:
    """A reference vehicle from a model name and its parameters (vbident's names)."""
    return MODELS[model](**params, speed=speed, x0=x0, y=y)


@dataclass(frozen=True)
class MovingForce:
    """A constant downward force P (N) whose point moves at ``speed`` from ``x0`` along ``y``."""

    P: float
    speed: float
    x0: float = 0.0
    y: float = 0.0


@dataclass(frozen=True)
class Station:
    name: str
    kind: str       # "displacement" | "acceleration" | "strain"
    x: float
    y: float = 0.0


# =============================================================================== result
@dataclass
class RefResult:
    """time (T,); responses (S, T) in the order of the stations given; contact_forces (nc, T)
    (compressive positive, 0 airborne); vehicle_displacements, _velocities, _accelerations (nv, T);
    xi, xid, xidd (m, T); airborne (nc, T) bool; events: [(t, wheel, 'lift-off'|'landing')];
    pieces: number of integration pieces; nfev: right-hand-side evaluations; seconds: wall time."""

    time: np.ndarray
    names: tuple
    responses: np.ndarray
    contact_forces: np.ndarray
    vehicle_displacements: np.ndarray
    vehicle_velocities: np.ndarray
    vehicle_accelerations: np.ndarray
    xi: np.ndarray
    xid: np.ndarray
    xidd: np.ndarray
    airborne: np.ndarray
    events: list
    pieces: int
    nfev: int
    seconds: float

    def response(self, name):
        return self.responses[self.names.index(name)]

    @property
    def lifted_off(self) -> bool:
        return any(kind == "lift-off" for _, _, kind in self.events)


# =============================================================================== solver
class _Problem:
    """The stacked system and its right-hand side on one piece (fixed on-deck set and contact
    set). State s = [xi (m), xi' (m), u (nv), u' (nv)]."""

    def __init__(self, bridge, vehicles, road, forces):
        self.bridge, self.road = bridge, road
        self.omega = np.asarray(bridge.frequencies_hz, float) * 2 * np.pi
        self.zeta = np.asarray(bridge.damping_ratios, float)
        self.m = self.omega.size
        nv = sum(v.n_dof for v in vehicles)
        nc = sum(v.n_wheels for v in vehicles)
        self.nv, self.nc = nv, nc
        self.M = np.zeros((nv, nv))
        self.C = np.zeros((nv, nv))
        self.K = np.zeros((nv, nv))
        self.g = np.zeros(nv)
        self.A = np.zeros((nc, nv))
        self.k, self.c = np.zeros(nc), np.zeros(nc)
        self.X0, self.V, self.Y = np.zeros(nc), np.zeros(nc), np.zeros(nc)
        r = w = 0
        for v in vehicles:                                   # block-diagonal stacking
            s, t = slice(r, r + v.n_dof), slice(w, w + v.n_wheels)
            self.M[s, s], self.C[s, s], self.K[s, s] = v.M, v.C, v.K
            self.g[s] = v.gravity
            self.A[t, s] = v.A
            self.k[t], self.c[t] = v.k, v.c
            self.X0[t] = v.x0 + v.dx
            self.V[t] = v.speed
            self.Y[t] = v.y + v.dy
            r, w = r + v.n_dof, w + v.n_wheels
        Minv = np.linalg.inv(self.M) if nv else np.zeros((0, 0))
        # u'' = M^-1 (g + A^T F - C u' - K u)  (Eq. 3): as  Minv g + Minv A^T F + Bz [u; u']
        self.Minvg, self.MinvAT = Minv @ self.g, Minv @ self.A.T
        self.Bz = -np.hstack([Minv @ self.K, Minv @ self.C])
        # [A u; A u'] = A2 [u; u']
        self.A2 = np.zeros((2 * nc, 2 * nv))
        self.A2[:nc, :nv] = self.A
        self.A2[nc:, nv:] = self.A
        self.forces = list(forces)
        self.fP = np.array([f.P for f in forces], float)
        self.fX0 = np.array([f.x0 for f in forces], float)
        self.fV = np.array([f.speed for f in forces], float)
        self.fY = np.array([f.y for f in forces], float)
        self.c1 = 2 * self.zeta * self.omega
        self.w2 = self.omega**2
        self.fast_road = road is not None and all(hasattr(road, a) for a in ("wavenumbers", "amplitudes", "phases"))
        if self.fast_road:
            self.road_w = 2 * np.pi * np.asarray(road.wavenumbers, float)
            self.road_a = np.asarray(road.amplitudes, float)
            self.road_p = np.asarray(road.phases, float)
            self.road_wa = -self.road_w * self.road_a
        # the profile is the same under every wheel path: wheels that share x share the road
        key = np.round(np.stack([self.X0, self.V], axis=1), 12)
        _, self.road_first, self.road_back = np.unique(key, axis=0, return_index=True, return_inverse=True)
        self.road_back = self.road_back.ravel()
        self.set_piece(np.ones(nc, bool), np.zeros(0, int), np.zeros(0, int))

    # ---------------------------------------------------------------- pieces
    def set_piece(self, active, on, fon):
        """active (nc,) wheels in contact; on: wheel indices on the deck; fon: forces on the deck."""
        self.active = np.asarray(active, bool).copy()
        self.on = np.asarray(on, int)
        self.on_v = self.on + self.nc                         # the same wheels' rows of Delta'
        self.fon = np.asarray(fon, int)
        self.Von, self.Yon = self.V[self.on], self.Y[self.on]
        # F_unclamped = -k Delta - c Delta' = KC [Delta; Delta']
        self.KC = -np.hstack([np.diag(self.k), np.diag(self.c)])

    def shapes(self, x, y):
        if hasattr(self.bridge, "shapes_and_slopes_on"):
            return self.bridge.shapes_and_slopes_on(x, y)
        return self.bridge.shapes_at(x, y), self.bridge.slopes_at(x, y)

    def road_at(self, x):
        """r(x) and dr/dx at the wheels."""
        if self.road is None:
            return np.zeros_like(x), np.zeros_like(x)
        if self.fast_road:                    # the same sum of cosines, evaluated in one pass
            if x.size == self.nc:             # the wheels: evaluate once per distinct path position
                arg = np.multiply.outer(x[self.road_first], self.road_w) + self.road_p
                return (np.cos(arg) @ self.road_a)[self.road_back], (np.sin(arg) @ self.road_wa)[self.road_back]
            arg = np.multiply.outer(x, self.road_w) + self.road_p
            return np.cos(arg) @ self.road_a, np.sin(arg) @ self.road_wa
        return np.asarray(self.road.elevation(x), float), np.asarray(self.road.slope(x), float)

    # ---------------------------------------------------------------- physics
    def accelerations(self, t, s):
        """xi'', u'', the contact forces F (zero for airborne wheels) and the unclamped forces
        -k Delta - c Delta' of every wheel, at state s."""
        m, nc = self.m, self.nc
        q, z = s[:2 * m], s[2 * m:]
        x = self.X0 + self.V * t
        D = self.A2 @ z                                       # [A u; A u']
        if self.road is not None:
            r, rs = self.road_at(x)
            D[:nc] -= r                                       # Eq. 15: - r(x_j)
            D[nc:] -= rs * self.V                             # Eq. 16: - r'(x_j) V
        N = None
        if self.on.size:
            N, dN = self.shapes(x[self.on], self.Yon)
            Nq = N @ q.reshape(2, m).T                        # [N xi, N xi']
            D[self.on] -= Nq[:, 0]                            # Eq. 15: - N xi
            D[self.on_v] -= Nq[:, 1] + self.Von * (dN @ q[:m])   # Eq. 16: - N xi' - V N' xi
        Fu = self.KC @ D                                      # Eq. 18, unclamped
        F = np.where(self.active, Fu, 0.0)
        xidd = -self.c1 * q[m:] - self.w2 * q[:m]             # Eq. 8
        if N is not None:
            xidd -= N.T @ F[self.on]                          # - sum N_j^T F_j
        if self.fon.size:
            xf = self.fX0[self.fon] + self.fV[self.fon] * t
            xidd -= self.bridge.shapes_at(xf, self.fY[self.fon]).T @ self.fP[self.fon]
        udd = self.Minvg + self.MinvAT @ F + self.Bz @ z      # Eq. 3
        return xidd, udd, F, Fu

    def rhs(self, t, s):
        xidd, udd, _, _ = self.accelerations(t, s)
        m, nv = self.m, self.nv
        out = np.empty_like(s)
        out[:m] = s[m:2 * m]
        out[m:2 * m] = xidd
        out[2 * m:2 * m + nv] = s[2 * m + nv:]
        out[2 * m + nv:] = udd
        return out

    def static_state(self, on):
        """Static equilibrium with every wheel in contact (velocities zero): with
        F = -k (A u - N xi - r), omega^2 xi + N^T F = 0 and K u - A^T F = g give
            (Omega^2 + N^T k N) xi - N^T k A u = -N^T k r
            -A^T k N xi + (K + A^T k A) u      =  g + A^T k r     (+ moving forces on the deck)."""
        m, nv, nc = self.m, self.nv, self.nc
        x = self.X0.copy()
        r, _ = self.road_at(x)
        Nf = np.zeros((nc, m))
        if len(on):
            Nf[on] = self.bridge.shapes_at(x[on], self.Y[on])
        kN, kA = self.k[:, None] * Nf, self.k[:, None] * self.A
        S = np.zeros((m + nv, m + nv))
        S[:m, :m] = np.diag(self.w2) + Nf.T @ kN
        S[:m, m:] = -Nf.T @ kA
        S[m:, :m] = -self.A.T @ kN
        S[m:, m:] = self.K + self.A.T @ kA
        b = np.concatenate([-kN.T @ r, self.g + kA.T @ r])
        fon = [i for i in range(len(self.forces)) if self.bridge.x_start <= self.fX0[i] <= self.bridge.x_end]
        if fon:
            b[:m] -= self.bridge.shapes_at(self.fX0[fon], self.fY[fon]).T @ self.fP[fon]
        sol = np.linalg.solve(S, b)
        xi, u = sol[:m], sol[m:]
        F = -self.k * (self.A @ u - Nf @ xi - r)
        return xi, u, F


def _crossings(x0, V, a, b, t_end):
    """Times in (0, t_end) at which points x0 + V t reach a and b."""
    out = []
    for x, v in zip(x0, V):
        for edge in (a, b):
            t = (edge - x) / v
            if 0 < t < t_end:
                out.append(t)
    return out


def solve(bridge, vehicles, times, road=None, stations=(), *, forces=(), rtol=1e-10, acc_tol=1e-9,
          vehicle_atol=1e-12, max_step=1e-3, max_pieces=20000) -> RefResult:
    """Solve the coupled model from t = 0 (static equilibrium) and sample it at ``times``.

    bridge : an object with the Bridge protocol (frequencies_hz, damping_ratios, x_start, x_end,
        shapes_at, slopes_at, strains_at); vehicles : RefVehicle list; road : None (smooth) or an
        object with elevation(x), slope(x); stations : objects with name, kind, x, y;
    forces : MovingForce list (downward constant loads, for closed-form checks);
    rtol : relative tolerance of DOP853; acc_tol (m/s^2): absolute tolerance on each mode's
        share of the acceleration (atol of xi_i is acc_tol / (omega_i^2 max|Phi_i|), of xi'_i
        acc_tol / (omega_i max|Phi_i|)); vehicle_atol: on vehicle displacements (m or rad),
        100 times it on their velocities;
    max_step (s): the largest DOP853 step. Events are found from the sign of the unclamped
        force at step ends, so a flight shorter than a step could be stepped over (when the deck
        is empty the modes no longer limit the step); after the solution, the contact state is
        checked against the sign of the unclamped force at every output time, and a missed
        event is an error, not a silent wrong answer.
    """
    t0 = _time.perf_counter()
    times = np.asarray(times, float)
    T = float(times[-1])
    P = _Problem(bridge, list(vehicles), road, forces)
    m, nv, nc = P.m, P.nv, P.nc
    xs, xe = float(bridge.x_start), float(bridge.x_end)
    # ---- absolute tolerances from the physical scales
    amp = getattr(bridge, "amplitude", None)
    if amp is None:
        gx = np.linspace(xs, xe, 101)
        yr = bridge.y_range or (0.0, 0.0)
        gy = np.linspace(yr[0], yr[1], 21)
        X, Y = np.meshgrid(gx, gy)
        amp = np.abs(bridge.shapes_at(X.ravel(), Y.ravel())).max(axis=0)
    amp = np.broadcast_to(np.asarray(amp, float), (m,))
    atol = np.concatenate([acc_tol / (P.w2 * amp), acc_tol / (P.omega * amp),
                           np.full(nv, vehicle_atol), np.full(nv, 100 * vehicle_atol)])
    # ---- piece boundaries: entries and exits of wheels and forces
    cuts = sorted(set(_crossings(P.X0, P.V, xs, xe, T) + _crossings(P.fX0, P.fV, xs, xe, T)))
    bounds = np.array([0.0] + cuts + [T])

    def on_sets(ta, tb):
        tm = 0.5 * (ta + tb)
        xw, xf = P.X0 + P.V * tm, P.fX0 + P.fV * tm
        return (np.flatnonzero((xw >= xs) & (xw <= xe)), np.flatnonzero((xf >= xs) & (xf <= xe)))

    on0, _ = on_sets(0.0, bounds[1])
    xi0, u0, Fs = P.static_state(on0)
    if np.any(Fs <= 0):
        raise ValueError(f"a wheel is not pressed onto the road in static equilibrium: {Fs}")
    state = np.concatenate([xi0, np.zeros(m), u0, np.zeros(nv)])
    active = np.ones(nc, bool)

    # ---- events: the unclamped force of each wheel crosses zero
    cache = {}

    def unclamped(t, s):
        key = (t, s.tobytes())
        if key not in cache:
            cache.clear()
            cache[key] = P.accelerations(t, s)[3]
        return cache[key]

    offset = np.zeros(nc)

    def make_event(j):
        def ev(t, s):
            return unclamped(t, s)[j] - offset[j]
        ev.terminal = True
        return ev

    events = [make_event(j) for j in range(nc)]
    pieces, log, nfev = [], [], 0
    t = 0.0
    ib = 0
    flipped = np.zeros(nc, bool)
    stuck = 0
    while t < T:
        while bounds[ib + 1] <= t:
            ib += 1
        tb = bounds[ib + 1]
        on, fon = on_sets(t, tb)
        P.set_piece(active, on, fon)
        for j, ev in enumerate(events):      # in contact: watch for the force falling through 0
            ev.direction = -1.0 if active[j] else 1.0
        # A wheel flipped at t starts its new piece with an unclamped force of ~1e-12 N of either
        # sign (the root's tolerance); measured from exactly that value, a force that turns
        # back at once (a grazing contact, a flight shorter than the first step) is caught at t
        # instead of being missed for the whole piece.
        offset[:] = np.where(flipped, unclamped(t, state), 0.0)
        sol = solve_ivp(P.rhs, (t, tb), state, method="DOP853", rtol=rtol, atol=atol, dense_output=True,
                        events=events, max_step=max_step)
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {sol.t[-1]}: {sol.message}")
        nfev += sol.nfev
        t_end = float(sol.t[-1])
        pieces.append((t, t_end, sol.sol, active.copy(), on, fon))
        flipped[:] = False
        if sol.status == 1:                       # an event: flip that wheel's contact
            hit = [j for j in range(nc) if sol.t_events[j].size]
            t_ev = min(float(sol.t_events[j][0]) for j in hit)
            for j in hit:
                if abs(float(sol.t_events[j][0]) - t_ev) <= 1e-12 * max(1.0, t_ev):
                    active[j] = not active[j]
                    flipped[j] = True
                    log.append((t_ev, j, "landing" if active[j] else "lift-off"))
            state = sol.y_events[hit[0]][0] if len(hit) == 1 else sol.sol(t_ev)
            stuck = stuck + 1 if t_ev <= t else 0
            if stuck > 4:
                raise RuntimeError(f"contact of wheel(s) {hit} flips back and forth at t = {t_ev} (chattering)")
            t = t_ev
        else:
            state = sol.y[:, -1]
            t = tb
        if len(pieces) > max_pieces:
            raise RuntimeError(f"more than {max_pieces} pieces (contact chattering?)")

    # ---- sample at the requested times, accelerations from the equations of motion
    starts = np.array([p[0] for p in pieces])
    which = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(pieces) - 1)
    ns = len(stations)
    Ps = np.zeros((ns, m))
    is_acc = np.zeros(ns, bool)
    for i, st in enumerate(stations):
        if st.kind == "strain":
            Ps[i] = bridge.strains_at([st.x], [st.y])[0]
        elif st.kind in ("displacement", "acceleration"):
            Ps[i] = bridge.shapes_at([st.x], [st.y])[0]
            is_acc[i] = st.kind == "acceleration"
        else:
            raise ValueError(f"unknown station kind {st.kind!r}")
    nt = times.size
    XI, XID, XIDD = np.zeros((m, nt)), np.zeros((m, nt)), np.zeros((m, nt))
    U, UD, UDD = np.zeros((nv, nt)), np.zeros((nv, nt)), np.zeros((nv, nt))
    FF, AIR = np.zeros((nc, nt)), np.zeros((nc, nt), bool)
    F_tol = 1e-6 * (np.abs(Fs).max() if nc else 1.0)
    worst = 0.0
    for ip, (ta, tb_, dense, act, on, fon) in enumerate(pieces):
        idx = np.flatnonzero(which == ip)
        if idx.size == 0:
            continue
        P.set_piece(act, on, fon)
        Yd = dense(np.clip(times[idx], ta, tb_))
        for n, i in enumerate(idx):
            s = Yd[:, n]
            xidd, udd, F, Fu = P.accelerations(times[i], s)
            worst = max(worst, float(np.max(np.where(act, -Fu, Fu), initial=0.0)))
            XI[:, i], XID[:, i], XIDD[:, i] = s[:m], s[m:2 * m], xidd
            U[:, i], UD[:, i], UDD[:, i] = s[2 * m:2 * m + nv], s[2 * m + nv:], udd
            FF[:, i] = np.maximum(F, 0.0)
            AIR[:, i] = ~act
    if worst > F_tol:
        raise RuntimeError(f"a lift-off or landing was missed (unclamped force {worst:.3g} N of the wrong sign "
                           f"at an output time): reduce max_step")
    resp = np.where(is_acc[:, None], Ps @ XIDD, Ps @ XI)
    return RefResult(times, tuple(st.name for st in stations), resp, FF, U, UD, UDD, XI, XID, XIDD, AIR, log,
                     len(pieces), nfev, _time.perf_counter() - t0)


def nrms(sim, ref) -> float:
    """Normalised RMS error ||sim - ref||_2 / ||ref||_2 over a record."""
    sim, ref = np.asarray(sim, float), np.asarray(ref, float)
    return float(np.linalg.norm(sim - ref) / np.linalg.norm(ref))
