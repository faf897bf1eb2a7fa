r"""Continuous Euler-Bernoulli beam over several spans with exact modes.

A uniform beam (bending stiffness EI, mass per length m) runs continuously over spans
``L_1, ..., L_N`` laid end to end from x = 0; support j (j = 0..N) sits at
``x_j = L_1 + ... + L_j``. By default every support is a rigid pin (w = 0, no moment
restraint); optionally each support carries a vertical spring ``k_j`` (N/m; ``inf`` = rigid,
0 = free) and a rotational spring ``r_j`` (N m/rad; 0 = pin, ``inf`` = clamp).

Equations
---------
In span i, with local coordinate ``xi`` (0 <= xi <= L_i), free vibration at circular
frequency omega obeys ``EI w'''' = m omega^2 w``, so with ``beta^4 = omega^2 m / EI`` and the
span frequency parameter ``lambda_i = beta L_i``

    w_i(xi) = c1 sin(beta xi) + c2 cos(beta xi) + c3 exp(-beta xi) + c4 exp(-beta (L_i - xi)),

the exponentially scaled form that never overflows. For ``lambda_i < 2`` this basis becomes
nearly degenerate (it tends to a cubic), and the span uses instead the power-series functions
``f1 = sum u^k/(4k)!``, ``f2 = s sum u^k/(4k+1)!``, ``f3 = s^2 sum u^k/(4k+2)!``,
``f4 = s^3 sum u^k/(4k+3)!`` with ``s = xi/L_i``, ``u = (lambda_i s)^4`` (the Krylov functions
divided by powers of lambda: exact, and equal to ``1, s, s^2/2, s^3/6`` at omega = 0).

Member end forces, in the convention of the static stiffness matrix
``EI/L^3 [[12, 6L, -12, 6L], [6L, 4L^2, -6L, 2L^2], ...]`` on the end displacements
``d = (w(0), w'(0), w(L), w'(L))``, are

    F1 = EI w'''(0),  M1 = -EI w''(0),  F2 = -EI w'''(L),  M2 = EI w''(L),

and the exact (frequency-dependent) member dynamic stiffness is ``K_i(omega) = B A^-1`` where
``A`` maps the four coefficients to ``d`` and ``B`` to the end forces. At each support the
member end forces plus the spring forces balance:

    sum of member F at the support + k_j w_j = 0,    sum of member M + r_j theta_j = 0.

Assembled over the support degrees of freedom (rotations; vertical displacements too where
a support is not rigid; a clamped rotation or rigid support is removed), this is the global
dynamic stiffness ``K(omega)``.

Natural frequencies: the Wittrick-Williams algorithm. The number of natural frequencies
strictly below a trial omega is

    J(omega) = sum_i J0_i(omega) + s{K(omega)},

with ``s{K}`` the number of negative eigenvalues of K and ``J0_i`` the number of
clamped-clamped natural frequencies of span i below omega, i.e. of roots of
``cos(lambda) cosh(lambda) = 1`` below ``lambda_i``:

    J0 = i - (1 - (-1)^i sgn(1 - cosh(lambda) cos(lambda))) / 2,   i = floor(lambda / pi),

where the sign is evaluated as ``sgn(2 e^-lambda - (1 + e^-2 lambda) cos lambda)`` (no
overflow). K_i is evaluated in closed form for ``lambda >= 2``, e.g.
``K_22 = EI lambda (sin cosh - cos sinh) / (L (1 - cos cosh))``, with numerators and
denominator scaled by e^-lambda, which keeps it accurate next to its poles (the
clamped-clamped frequencies, where only the rank-one pole part is large); below, as ``B A^-1``
in the power-series basis. Each frequency is bracketed by bisection on J until a bracket holds
exactly one; it is then refined with Brent's method, to ~1e-15 relative, on the determinant of
the support-condition matrix C(omega) below -- an entire function of omega (no poles) whose
zeros are exactly the natural frequencies, so it changes sign once in such a bracket. A
repeated frequency (e.g. equal spans isolated by clamped supports) is refined by bisection on J
alone, to 1e-14 relative.

Mode shapes: the span coefficients are the null vector (SVD) of C(omega_n), the 4N x 4N matrix
of the support conditions on the 4N span coefficients (at each support: zero displacement
on each side or continuity plus the force balance above; zero rotation on each side or
continuity plus the moment balance; two conditions at an end support, four at an interior
one); a repeated frequency gives a null space of that dimension, of which an arbitrary
mass-orthonormal basis is returned. Shapes, slopes and curvatures are evaluated analytically
from the coefficients.

Normalisation and signs
-----------------------
Mass-normalised: ``integral over the whole beam of m Phi_n^2 dx = 1`` (Gauss-Legendre per span,
exact to rounding for these shapes). Sign: ``Phi_n'(0) > 0`` -- the mode leaves the entry
support upwards, as :class:`~vbident.bridge.beam.BeamBridge`'s ``sin(n pi x/L)`` does. Where
that slope is negligible, ``L_1 |Phi_n'(0)| <= 1e-6 max|Phi_n|`` (e.g. a clamped entry), the
first of ``Phi_n(0)``, ``Phi_n''(0)``, ``Phi_n'''(0)`` whose Taylor term
``L_1^k |Phi_n^(k)(0)| / k!`` exceeds that threshold is made positive (so a clamped entry has
``Phi_n''(0) > 0``); failing all four, the same test at the start of the next span, and so on.

Vertical displacement is positive upward; the bottom-fibre strain of a deflection w is
``c w''`` (c = ``bottom_fibre``), tension positive, so sagging (w'' > 0) is tension and the
hogging over an interior support is compression.

Scope: no shear deformation, rotary inertia or axial force; uniform section over the whole
beam; supports are points. The beam is a line: every wheel loads it at its x whatever its y.
A point exactly at an interior support takes its values from the span on its right (shape and
slope are continuous there; curvature too unless that support has a rotational spring).
:meth:`ContinuousBeamBridge.to_modal` samples the modes for :class:`ModalBridge`, whose single
cubic spline per mode is C2 through the supports, whereas the exact curvature (strain) has a
kink there (the reaction): the default nodes are graded towards every interior support, which
keeps the splined strain within a few 1e-5 of its amplitude there (measured for 10 modes of
three spans; shapes within ~1e-5). A rotational spring at an interior support makes the
strain jump there, which no spline follows: the error is then confined to the nearest
graded nodes.
"""

from __future__ import annotations

import bisect
import math
import numbers
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from vbident import budget
from vbident.bridge.beam import LineBeam
from vbident.bridge.modal import ModalBridge

__all__ = ["ContinuousBeamBridge"]

_SERIES_BELOW = 2.0          # spans with lambda below this use the power-series basis
_SERIES_TERMS = 10           # enough for u = lambda^4 <= 16 to rounding
_INV_FACT = np.array([1.0 / math.factorial(n) for n in range(4 * _SERIES_TERMS + 4)])
_FIRST_CC_ROOT = 4.730040744862704   # first root of cos(l) cosh(l) = 1


# --------------------------------------------------------------------------- basis functions
def _series_basis(lam, s, order):
    """Power-series basis f1..f4 (s-derivative ``order``, 0..3); lam and s broadcast; (..., 4)."""
    lam = np.minimum(lam, _SERIES_BELOW)          # callers mask larger lambdas out
    u = (lam * s) ** 4
    f = []
    for j in range(4):
        g = np.full(np.shape(u), _INV_FACT[4 * (_SERIES_TERMS - 1) + j])
        for k in range(_SERIES_TERMS - 2, -1, -1):
            g = g * u + _INV_FACT[4 * k + j]
        f.append(g * s**j)
    l4 = lam**4
    # d/ds f1 = lambda^4 f4, d/ds f_j = f_(j-1) (j = 2, 3, 4)
    cols = [f[j - order] if j >= order else l4 * f[j - order + 4] for j in range(4)]
    return np.stack(np.broadcast_arrays(*cols), axis=-1)


def _trig_exp_basis(lam, s, order):
    """sin z, cos z, exp(-z), exp(z - lambda) with z = lambda s (s-derivative ``order``)."""
    z = lam * s
    sn, cs, e1, e2 = np.sin(z), np.cos(z), np.exp(-z), np.exp(z - lam)
    cols = ((sn, cs, e1, e2), (cs, -sn, -e1, e2), (-sn, -cs, e1, e2), (-cs, sn, -e1, e2))[order]
    scale = np.asarray(lam, dtype=float)[..., None] ** order
    return np.stack(np.broadcast_arrays(*cols), axis=-1) * scale


def _span_eval(lam, coef, s, order, length):
    """Physical ``order``-th x-derivative of every mode in one span at local s (P,): (P, M).

    lam (M,) the span's lambda per mode, coef (M, 4) the basis coefficients."""
    out = np.empty((s.size, lam.size))
    series = lam < _SERIES_BELOW
    for mask, fn in ((series, _series_basis), (~series, _trig_exp_basis)):
        if mask.any():
            b = fn(lam[mask][None, :], s[:, None], order)          # (P, m, 4)
            out[:, mask] = np.einsum("pmj,mj->pm", b, coef[mask])
    return out / length**order


def _clamped_count(lam):
    """Number of clamped-clamped natural frequencies of a span below lambda (element-wise)."""
    lam = np.asarray(lam, dtype=float)
    i = np.floor(lam / np.pi).astype(np.int64)
    e = np.exp(-lam)
    g = 2.0 * e - (1.0 + e * e) * np.cos(lam)     # = 2 e^-lambda (1 - cosh(lambda) cos(lambda))
    sg = np.where(g >= 0.0, 1, -1)
    par = np.where(i % 2 == 0, 1, -1)
    j0 = i - (1 - par * sg) // 2
    return np.where(lam < 0.9 * _FIRST_CC_ROOT, 0, j0)


def _end_values(lam, series=None):
    """s-derivatives 0..3 of the basis at s = 0 and s = 1 for spans of parameter lam (N,):
    two arrays (N, order, basis) = (N, 4, 4). ``series`` (N,) bool forces the basis choice."""
    lam = np.atleast_1d(np.asarray(lam, dtype=float))
    N = lam.size
    e = np.exp(-lam)
    sn, cs = np.sin(lam), np.cos(lam)
    t0 = np.zeros((N, 4, 4))
    t1 = np.empty((N, 4, 4))
    # at s = 0: (sin, cos, exp(-z), exp(z - lambda)) and derivatives / lambda^order
    t0[:, 0, 1] = t0[:, 0, 2] = t0[:, 1, 0] = t0[:, 2, 2] = 1.0
    t0[:, 1, 2] = t0[:, 2, 1] = t0[:, 3, 0] = t0[:, 3, 2] = -1.0
    t0[:, :, 3] = e[:, None]
    t1[:, 0, 0], t1[:, 0, 1], t1[:, 0, 2] = sn, cs, e
    t1[:, 1, 0], t1[:, 1, 1], t1[:, 1, 2] = cs, -sn, -e
    t1[:, 2, 0], t1[:, 2, 1], t1[:, 2, 2] = -sn, -cs, e
    t1[:, 3, 0], t1[:, 3, 1], t1[:, 3, 2] = -cs, sn, -e
    t1[:, :, 3] = 1.0
    pw = lam[:, None, None] ** np.arange(4)[None, :, None]
    t0 *= pw
    t1 *= pw
    ser = lam < _SERIES_BELOW if series is None else np.asarray(series, dtype=bool)
    if ser.any():
        u = np.minimum(lam, _SERIES_BELOW) ** 4
        f = np.empty((N, 4))
        for j in range(4):
            g = np.full(N, _INV_FACT[4 * (_SERIES_TERMS - 1) + j])
            for k in range(_SERIES_TERMS - 2, -1, -1):
                g = g * u + _INV_FACT[4 * k + j]
            f[:, j] = g
        s1 = np.empty((N, 4, 4))
        for k in range(4):
            for j in range(4):
                s1[:, k, j] = f[:, j - k] if j >= k else u * f[:, j - k + 4]
        t0[ser] = np.eye(4)
        t1[ser] = s1[ser]
    return t0, t1


def _member_stiffness(lam, length, ei):
    """Exact dynamic stiffness of spans, (N, 4, 4), on (w1, theta1, w2, theta2).

    For lambda >= 2 the closed form (numerators and denominator 1 - cos cosh scaled by
    e^-lambda), which stays accurate next to a pole (a clamped-clamped frequency of the span),
    where only its rank-one pole part is large; below, B A^-1 in the power-series basis."""
    lam = np.atleast_1d(np.asarray(lam, dtype=float))
    L = np.broadcast_to(np.asarray(length, dtype=float), lam.shape)
    K = np.empty((lam.size, 4, 4))
    ser = lam < _SERIES_BELOW
    if ser.any():
        d0, d1 = _end_values(lam[ser], np.ones(int(ser.sum()), dtype=bool))
        sc = (L[ser][:, None] ** np.arange(4))[:, :, None]
        d0, d1 = d0 / sc, d1 / sc                                      # physical x-derivatives
        A = np.stack([d0[:, 0], d0[:, 1], d1[:, 0], d1[:, 1]], axis=1)
        B = np.stack([ei * d0[:, 3], -ei * d0[:, 2], -ei * d1[:, 3], ei * d1[:, 2]], axis=1)
        Ks = np.linalg.solve(np.transpose(A, (0, 2, 1)), np.transpose(B, (0, 2, 1))).transpose(0, 2, 1)
        K[ser] = 0.5 * (Ks + np.transpose(Ks, (0, 2, 1)))
    big = ~ser
    if big.any():
        lb, Lb = lam[big], L[big]
        e = np.exp(-lb)
        sn, cs = np.sin(lb), np.cos(lb)
        ch, sh = 0.5 * (1.0 + e * e), 0.5 * (1.0 - e * e)             # cosh, sinh times e^-lambda
        den = e - ch * cs                                             # (1 - cos cosh) e^-lambda
        den = np.where(den == 0.0, np.finfo(float).tiny, den)
        f3, f2, f1 = ei * lb**3 / Lb**3 / den, ei * lb**2 / Lb**2 / den, ei * lb / Lb / den
        k11 = f3 * (cs * sh + sn * ch)
        k12 = f2 * sn * sh
        k13 = -f3 * (sn * e + sh)
        k14 = f2 * (ch - cs * e)
        k22 = f1 * (sn * ch - cs * sh)
        k24 = f1 * (sh - sn * e)
        Kb = np.empty((lb.size, 4, 4))
        Kb[:, 0] = np.stack([k11, k12, k13, k14], axis=-1)
        Kb[:, 1] = np.stack([k12, k22, -k14, k24], axis=-1)
        Kb[:, 2] = np.stack([k13, -k14, k11, -k12], axis=-1)
        Kb[:, 3] = np.stack([k14, k24, -k12, k22], axis=-1)
        K[big] = Kb
    return K


# --------------------------------------------------------------------------- validation
def _positive(name, v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}") from None
    if not (np.isfinite(f) and f > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return f


def _support_values(name, v, n_supports, unit, meaning):
    """A scalar or len n_supports sequence of stiffnesses >= 0 (inf allowed) -> tuple."""
    if isinstance(v, (str, bytes)):
        raise ValueError(f"{name} must be a number or a sequence of {n_supports} numbers, got {v!r}")
    a = np.asarray(v, dtype=object)
    if a.ndim == 0:
        vals = [v] * n_supports
    elif a.ndim == 1:
        vals = list(v)
        if len(vals) != n_supports:
            raise ValueError(f"{name} must be a scalar or one value per support, len(spans) + 1 = "
                             f"{n_supports}, got {len(vals)} values")
    else:
        raise ValueError(f"{name} must be a scalar or a 1-D sequence of {n_supports} values, got {v!r}")
    out = []
    for j, x in enumerate(vals):
        try:
            f = float(x)
        except (TypeError, ValueError):
            raise ValueError(f"{name}[{j}] must be a number >= 0 ({unit}; {meaning}), got {x!r}") from None
        if np.isnan(f) or f < 0:
            raise ValueError(f"{name}[{j}] must be >= 0 ({unit}; {meaning}), got {x!r}")
        out.append(f)
    return tuple(out)


# --------------------------------------------------------------------------- the bridge
@dataclass(frozen=True)
class ContinuousBeamBridge(LineBeam):
    """Uniform Euler-Bernoulli beam continuous over several spans, exact modes (see module).

    Parameters
    ----------
    spans : lengths of the spans (m), in order from the entry support at x = 0.
    youngs_modulus : E (Pa)
    second_moment : I (m^4)
    mass_per_length : m (kg/m)
    modes : number of modes kept (the lowest).
    damping_ratio : modal damping ratio, a scalar for all modes or one per mode.
    bottom_fibre : distance from the neutral axis to the bottom fibre (m), for strain; None if
        strain is not needed.
    support_stiffness : vertical spring at each support (N/m): None = rigid supports; a scalar
        for every support or a sequence of ``len(spans) + 1``; ``inf`` = rigid, 0 = free.
    support_rotational_stiffness : rotational spring at each support (N m/rad): None = pins
        (no restraint); a scalar or a sequence of ``len(spans) + 1``; ``inf`` = clamped.

    The supports must stop rigid-body motion: at least two supports with a vertical restraint,
    or one with both a vertical and (any) rotational restraint.

    Examples
    --------
    >>> b = ContinuousBeamBridge((20.0, 20.0), 3.0e10, 1.2, 5000.0, modes=4)
    >>> np.round(b.frequencies_hz / b.frequencies_hz[0], 4)    # simply supported, propped
    array([1.    , 1.5622, 4.    , 5.0625])
    """

    spans: tuple[float, ...]
    youngs_modulus: float
    second_moment: float
    mass_per_length: float
    modes: int = 10
    damping_ratio: float | tuple[float, ...] = 0.0
    bottom_fibre: float | None = None
    support_stiffness: float | tuple[float, ...] | None = None
    support_rotational_stiffness: float | tuple[float, ...] | None = None
    _omega: np.ndarray = field(default=None, init=False, repr=False, compare=False)
    _lam: np.ndarray = field(default=None, init=False, repr=False, compare=False)
    _coef: np.ndarray = field(default=None, init=False, repr=False, compare=False)
    _asm: tuple = field(default=None, init=False, repr=False, compare=False)
    _ctpl: tuple = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        sp = self.spans
        try:
            ndim = np.ndim(np.asarray(sp, dtype=object))
        except ValueError:
            ndim = -1
        if isinstance(sp, (str, bytes)) or ndim != 1:
            raise ValueError(f"spans must be a non-empty sequence of span lengths > 0 (m), "
                             f"e.g. (20.0,) for one span; got {sp!r}")
        if len(sp) == 0:
            raise ValueError("spans must be a non-empty sequence of span lengths > 0 (m), got an empty one")
        spans = [_positive(f"spans[{i}]", v) for i, v in enumerate(sp)]
        object.__setattr__(self, "spans", tuple(spans))
        for name in ("youngs_modulus", "second_moment", "mass_per_length"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        m = self.modes
        integral = isinstance(m, numbers.Integral) or (isinstance(m, float) and m.is_integer())
        if isinstance(m, bool) or not integral or m < 1:
            raise ValueError(f"modes must be an integer >= 1, got {m!r}")
        object.__setattr__(self, "modes", int(m))
        budget.check_modes(self.modes)                 # before the root search for every mode
        z = np.atleast_1d(np.asarray(self.damping_ratio, dtype=float))
        if z.ndim != 1 or z.size not in (1, self.modes) or np.any(~np.isfinite(z)) or np.any(z < 0):
            raise ValueError(f"damping_ratio must be finite and >= 0, one value or one per mode "
                             f"({self.modes}), got {self.damping_ratio!r}")
        if np.ndim(self.damping_ratio) > 0:
            object.__setattr__(self, "damping_ratio", tuple(float(v) for v in z))
        if self.bottom_fibre is not None:
            object.__setattr__(self, "bottom_fibre", _positive("bottom_fibre", self.bottom_fibre))
        ns = len(spans) + 1
        for name, unit, meaning in (
                ("support_stiffness", "N/m", "inf = rigid, 0 = free"),
                ("support_rotational_stiffness", "N m/rad", "0 = pinned, inf = clamped")):
            v = getattr(self, name)
            if v is not None:
                vals = _support_values(name, v, ns, unit, meaning)
                object.__setattr__(self, name, vals[0] if np.ndim(v) == 0 else vals)
        kv, kr = self._kv, self._kr
        nv, nr = int(np.count_nonzero(kv > 0)), int(np.count_nonzero(kr > 0))
        if nv == 0 or (nv == 1 and nr == 0):
            raise ValueError(
                f"support_stiffness = {self.support_stiffness!r} and support_rotational_stiffness = "
                f"{self.support_rotational_stiffness!r} leave the beam free to move as a rigid body: "
                "at least two supports need a vertical restraint (support_stiffness > 0), or one "
                "needs both a vertical and a rotational restraint")
        self._solve()

    # ----------------------------------------------------------------- support data
    @property
    def _L(self) -> np.ndarray:
        return np.asarray(self.spans, dtype=float)

    @property
    def _xs(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self._L)])

    @property
    def _kv(self) -> np.ndarray:
        v = self.support_stiffness
        return np.broadcast_to(np.asarray(np.inf if v is None else v, dtype=float), (len(self.spans) + 1,))

    @property
    def _kr(self) -> np.ndarray:
        v = self.support_rotational_stiffness
        return np.broadcast_to(np.asarray(0.0 if v is None else v, dtype=float), (len(self.spans) + 1,))

    @property
    def _ei(self) -> float:
        return self.youngs_modulus * self.second_moment

    def _beta(self, omega):
        return (np.asarray(omega, dtype=float) ** 2 * self.mass_per_length / self._ei) ** 0.25

    # ----------------------------------------------------------------- Bridge interface
    @property
    def n_modes(self) -> int:
        return int(self.modes)

    @property
    def omega(self) -> np.ndarray:
        """Natural circular frequencies (rad/s), ascending."""
        return self._omega.copy()


    @property
    def x_end(self) -> float:
        return float(sum(self.spans))

    @property
    def supports(self) -> np.ndarray:
        """x of every support (m), from 0 to ``x_end``."""
        return self._xs

    def _evaluate(self, x, order: int) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
        out = np.zeros((x.size, self.n_modes))
        xs, L = self._xs, self._L
        idx = np.flatnonzero((x >= 0.0) & (x <= xs[-1]))
        if idx.size == 0:
            return out
        span = np.clip(np.searchsorted(xs, x[idx], side="right") - 1, 0, L.size - 1)
        for i in range(L.size):
            sel = idx[span == i]
            if sel.size:
                s = np.clip((x[sel] - xs[i]) / L[i], 0.0, 1.0)
                out[sel] = _span_eval(self._lam[i], self._coef[i], s, order, L[i])
        return out

    def shapes_at(self, x, y=None) -> np.ndarray:
        """Phi_n(x) at positions ``x`` (m from the entry support), shape (points, modes); zero off
        the bridge. ``y`` (lateral position) is accepted and ignored: a line deck."""
        return self._evaluate(x, 0)

    def slopes_at(self, x, y=None) -> np.ndarray:
        """dPhi_n/dx at positions ``x`` (m), shape (points, modes); zero off the bridge; ``y`` ignored."""
        return self._evaluate(x, 1)

    def curvatures_at(self, x, y=None) -> np.ndarray:
        """d2Phi_n/dx2 at positions ``x`` (m), shape (points, modes); zero off the bridge; ``y`` ignored."""
        return self._evaluate(x, 2)

    def strains_at(self, x, y=None) -> np.ndarray:
        """Bottom-fibre strain of each mode at positions ``x`` (m), c * Phi_n'' (tension positive),
        (points, modes); ``y`` ignored."""
        if self.bottom_fibre is None:
            raise ValueError("bottom_fibre is needed for strain on a continuous beam bridge")
        return self.bottom_fibre * self._evaluate(x, 2)

    def to_modal(self, n_nodes: int | None = None) -> ModalBridge:
        """The same modes sampled on deck nodes (a line deck), with strain shapes when
        ``bottom_fibre`` is set.

        Every support is a node. ``n_nodes=None`` (recommended): each span is divided evenly at
        a spacing h of at most ``x_end / 200`` and ``0.3 / beta`` of the highest mode (spline
        error ~ (h beta)^4 / 384 of a shape's amplitude), and 10 more nodes are added on each
        side of every interior support at h/2, h/4, ..., h/1024 from it: the exact strain has
        a kink there (the reaction) that a cubic spline, C2 through its nodes, smooths over
        about one node spacing. A given ``n_nodes`` is shared among the spans in proportion to
        their lengths (at least 4 intervals each), evenly spaced, without that grading."""
        L, xs = self._L, self._xs
        grading = []
        if n_nodes is None:
            h = min(self.x_end / 200.0, 0.3 / float(self._beta(self._omega[-1])))
            nint = np.maximum(np.ceil(L / h).astype(int), 4)
            hs = L / nint
            for j in range(1, L.size):
                grading += [xs[j] - hs[j - 1] * 0.5**k for k in range(1, 11)]
                grading += [xs[j] + hs[j] * 0.5**k for k in range(1, 11)]
        else:
            if isinstance(n_nodes, bool) or not isinstance(n_nodes, numbers.Integral) \
                    or n_nodes < 4 * L.size + 1:
                raise ValueError(f"n_nodes must be an integer >= 4 * len(spans) + 1 = {4 * L.size + 1}, "
                                 f"got {n_nodes!r}")
            total = int(n_nodes) - 1
            share = L / L.sum() * total
            nint = np.maximum(np.floor(share).astype(int), 4)
            while nint.sum() > total:                  # the 4-interval floors took too many
                nint[np.argmax(np.where(nint > 4, nint - share, -np.inf))] -= 1
            while nint.sum() < total:                  # largest remainder
                nint[np.argmax(share - nint)] += 1
        x = np.concatenate([np.linspace(xs[i], xs[i + 1], nint[i] + 1)[: -1] for i in range(L.size)]
                           + [xs[-1:], np.array(grading)])
        x = np.sort(x)
        strain = self.strains_at(x) if self.bottom_fibre is not None else None
        return ModalBridge(self.frequencies_hz, self.damping_ratios, x, np.zeros_like(x),
                           self.shapes_at(x), strain)

    # ----------------------------------------------------------------- helpers
    @staticmethod
    def member_dynamic_stiffness(omega: float, length: float, bending_stiffness: float,
                                 mass_per_length: float) -> np.ndarray:
        """Exact dynamic stiffness (4, 4) of one uniform span on (w1, theta1, w2, theta2), end
        forces (F1, M1, F2, M2) = (EI w'''(0), -EI w''(0), -EI w'''(L), EI w''(L)); at
        omega = 0 the static stiffness matrix. ``omega`` (rad/s), ``length`` (m),
        ``bending_stiffness`` EI (N m^2), ``mass_per_length`` (kg/m)."""
        beta = (float(omega) ** 2 * mass_per_length / bending_stiffness) ** 0.25
        return _member_stiffness(np.array([beta * length]), length, bending_stiffness)[0]

    @staticmethod
    def clamped_clamped_count(lam) -> np.ndarray:
        """Number of roots of cos(l) cosh(l) = 1 (l > 0) below lam (the Wittrick-Williams J0)."""
        return _clamped_count(lam)

    def count_below(self, omega: float) -> int:
        """Wittrick-Williams count: the number of natural frequencies strictly below ``omega``
        (rad/s) -- of all the beam's modes, not only the kept ones."""
        return self._count(float(omega))

    # ----------------------------------------------------------------- global dynamic stiffness
    def _dof_maps(self):
        """Global index of each support's (w, theta), -1 where removed; number of dofs."""
        kv, kr = self._kv, self._kr
        n = 0
        w_idx, t_idx = [], []
        for j in range(kv.size):
            w_idx.append(n if np.isfinite(kv[j]) else -1)
            n += int(np.isfinite(kv[j]))
            t_idx.append(n if np.isfinite(kr[j]) else -1)
            n += int(np.isfinite(kr[j]))
        return np.array(w_idx), np.array(t_idx), n

    def _assembly(self):
        """Precomputed scatter of member matrices into the nondimensional global matrix."""
        w_idx, t_idx, n = self._dof_maps()
        N = len(self.spans)
        lref = float(np.mean(self._L))
        loc = np.stack([w_idx[:-1], t_idx[:-1], w_idx[1:], t_idx[1:]], axis=1)     # (N, 4)
        scale = np.array([lref, 1.0, lref, 1.0])
        members, a, b = np.meshgrid(np.arange(N), np.arange(4), np.arange(4), indexing="ij")
        ga, gb = loc[members, a], loc[members, b]
        keep = (ga >= 0) & (gb >= 0)
        flat = (ga * n + gb)[keep]
        sel = (members[keep], a[keep], b[keep])
        fac = (scale[a] * scale[b])[keep] * lref / self._ei
        diag = np.zeros(n)
        kv, kr = self._kv, self._kr
        for j in range(kv.size):
            if w_idx[j] >= 0:
                diag[w_idx[j]] += kv[j] * lref**3 / self._ei
            if t_idx[j] >= 0:
                diag[t_idx[j]] += kr[j] * lref / self._ei
        return n, flat, sel, fac, diag

    def _khat(self, omega: float):
        """Nondimensional global dynamic stiffness (congruent to K) and the spans' lambdas."""
        n, flat, sel, fac, diag = self._asm
        lam = self._L * float(self._beta(omega))
        Km = _member_stiffness(lam, self._L, self._ei)
        K = np.bincount(flat, weights=Km[sel] * fac, minlength=n * n).astype(float).reshape(n, n)
        K[np.diag_indices(n)] += diag
        return K, lam

    def _count(self, omega: float) -> int:
        """J(omega) = sum of the spans' J0 + negative eigenvalues of K(omega)."""
        if omega <= 0.0:
            return 0
        K, lam = self._khat(omega)
        j0 = int(_clamped_count(lam).sum())
        return j0 + (int(np.count_nonzero(np.linalg.eigvalsh(K) < 0.0)) if K.size else 0)

    # ----------------------------------------------------------------- frequencies
    def _frequencies(self) -> np.ndarray:
        M = self.n_modes
        c = math.sqrt(self._ei / self.mass_per_length)
        # probes (omega, J) sorted by omega; J(0) = 0 as the supports stop rigid motion
        ws, Js = [0.0], [0]

        def probe(w):
            J = self._count(w)
            k = bisect.bisect_left(ws, w)
            ws.insert(k, w)
            Js.insert(k, J)
            return J

        w = 1.2 * c * (math.pi * M / self.x_end) ** 2
        while probe(w) < M:
            w *= 2.0
        out = np.empty(M)
        tried = {}
        for n in range(1, M + 1):
            while True:
                k = next(i for i, J in enumerate(Js) if J >= n)
                lo, hi = ws[k - 1], ws[k]
                if Js[k - 1] == n - 1 and Js[k] == n and lo > 0 and tried.get(lo) != hi:
                    tried[lo] = hi
                    root = self._refine(lo, hi)
                    if root is not None:
                        break
                if hi - lo <= 1e-14 * hi:
                    root = 0.5 * (lo + hi)
                    break
                probe(0.5 * (lo + hi))
            out[n - 1] = root
        return out

    def _refine(self, lo: float, hi: float):
        """Brent on det C (the support-condition matrix, an entire function of omega whose
        zeros are the natural frequencies) over a bracket holding one frequency; None if the
        signs at the ends do not differ."""
        series = self._L * float(self._beta(hi)) < _SERIES_BELOW        # one basis throughout
        ref = np.linalg.slogdet(self._conditions(lo, series))[1]

        def f(w):
            sign, logdet = np.linalg.slogdet(self._conditions(w, series))
            return sign * math.exp(min(max(logdet - ref, -700.0), 700.0))

        flo, fhi = f(lo), f(hi)
        if flo == 0.0:
            return lo
        if fhi == 0.0:
            return hi
        if np.sign(flo) == np.sign(fhi):
            return None
        return brentq(f, lo, hi, xtol=1e-15 * lo, rtol=1e-15, maxiter=200)

    # ----------------------------------------------------------------- mode shapes
    def _condition_template(self):
        """Rows of the support conditions as (row, span, end, derivative order, factor)."""
        N, ei = len(self.spans), self._ei
        kv, kr = self._kv, self._kr
        terms, r = [], 0
        for j in range(N + 1):
            sides = ([(j - 1, 1, 1.0)] if j > 0 else []) + ([(j, 0, -1.0)] if j < N else [])
            # vertical: displacement (order 0), force from order 3 (F = -sigma EI w^(3));
            # rotation: order 1, moment from order 2 (M = sigma EI w^(2)); sigma = +1 for the
            # span on the left of the support (its end s = 1), -1 for the span on the right
            for kd, kf, sgn, spring in ((0, 3, -1.0, kv[j]), (1, 2, 1.0, kr[j])):
                if np.isinf(spring):                       # rigid / clamped on each side
                    for i, end, _ in sides:
                        terms.append((r, i, end, kd, 1.0))
                        r += 1
                    continue
                if len(sides) == 2:                        # continuity
                    (il, el, _), (ir, er, _) = sides
                    terms += [(r, il, el, kd, 1.0), (r, ir, er, kd, -1.0)]
                    r += 1
                terms += [(r, i, end, kf, sgn * sigma * ei) for i, end, sigma in sides]
                if spring:
                    terms.append((r, sides[0][0], sides[0][1], kd, spring))
                r += 1
        t = np.array(terms, dtype=float)
        return (t[:, 0].astype(int), t[:, 1].astype(int), t[:, 2].astype(int), t[:, 3].astype(int),
                t[:, 4])

    def _conditions(self, omega: float, series=None) -> np.ndarray:
        """The 4N x 4N matrix of support conditions on the span coefficients, rows scaled to a
        largest entry of 1. ``series`` (N,) bool forces each span's basis."""
        L = self._L
        N = L.size
        lam = L * float(self._beta(omega))
        d = np.stack(_end_values(lam, series))                         # (end, N, order, 4)
        d = d / (L[None, :, None, None] ** np.arange(4)[None, None, :, None])
        row, span, end, order, fac = self._ctpl
        C = np.zeros((4 * N, N, 4))
        np.add.at(C, (row, span), fac[:, None] * d[end, span, order])
        C = C.reshape(4 * N, 4 * N)
        return C / np.abs(C).max(axis=1, keepdims=True)

    def _gauss(self, lam_max):
        """Gauss-Legendre nodes on [0, 1] and weights per span, enough for lambda."""
        out = []
        for lm in lam_max:
            g, wg = np.polynomial.legendre.leggauss(int(30 + math.ceil(lm)))
            out.append((0.5 * (g + 1.0), 0.5 * wg))
        return out

    def _solve(self) -> None:
        object.__setattr__(self, "_asm", self._assembly())
        object.__setattr__(self, "_ctpl", self._condition_template())
        omega = self._frequencies()
        L, m = self._L, self.mass_per_length
        N, M = L.size, omega.size
        lam = L[:, None] * self._beta(omega)[None, :]                 # (N, M)
        coef = np.zeros((N, M, 4))
        # groups of coincident frequencies (repeated eigenvalues)
        groups, start = [], 0
        for n in range(1, M + 1):
            if n == M or omega[n] - omega[n - 1] > 1e-9 * omega[n]:
                groups.append(range(start, n))
                start = n
        for g in groups:
            w = float(np.mean(omega[list(g)]))
            vh = np.linalg.svd(self._conditions(w))[2]
            null = vh[-len(g):][::-1]                                  # (r, 4N)
            for a, n in enumerate(g):
                omega[n] = w
                lam[:, n] = L * float(self._beta(w))
                coef[:, n, :] = null[a].reshape(N, 4)
        # mass normalisation (and orthonormalisation within repeated frequencies)
        quad = self._gauss(lam.max(axis=1))
        vals = [_span_eval(lam[i], coef[i], quad[i][0], 0, L[i]) for i in range(N)]
        for g in groups:
            idx = list(g)
            G = sum(m * L[i] * (vals[i][:, idx] * quad[i][1][:, None]).T @ vals[i][:, idx]
                    for i in range(N))
            ev, Q = np.linalg.eigh(G)
            T = Q / np.sqrt(ev)
            for i in range(N):
                coef[i][idx] = np.einsum("ab,bj->aj", T.T, coef[i][idx])
                vals[i][:, idx] = vals[i][:, idx] @ T
        # signs
        amp = np.max([np.abs(v).max(axis=0) for v in vals], axis=0)   # (M,)
        for n in range(M):
            sign = 1.0
            for i in range(N):
                t = [_span_eval(lam[i][n:n + 1], coef[i][n:n + 1], np.zeros(1), k, L[i])[0, 0]
                     * L[i] ** k / math.factorial(k) for k in range(4)]
                lead = [v for v in (t[1], t[0], t[2], t[3]) if abs(v) > 1e-6 * amp[n]]
                if lead:
                    sign = math.copysign(1.0, lead[0])
                    break
            coef[:, n, :] *= sign
        object.__setattr__(self, "_omega", omega)
        object.__setattr__(self, "_lam", lam)
        object.__setattr__(self, "_coef", coef)
