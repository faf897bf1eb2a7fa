"""Modal bridges: the value type every bridge model reduces to (paper Section 2.2, Eq. 5-8).

A bridge enters the coupled vehicle-bridge equations only through

* its natural circular frequencies ``omega`` (rad/s) and modal damping ratios ``zeta``
  (Eq. 8: ``xi'' + 2 omega zeta xi' + omega^2 xi = p``, the modal force ``p = -N^T F`` with
  ``N`` the shapes at the contact points and ``F`` the contact forces, compressive positive,
  displacements positive up: the sign convention of docs/architecture.md), and
* the mass-normalised vertical mode shapes ``Phi`` (``Phi^T M Phi = I``) evaluated at the
  moving contact points, together with their x-derivative (the convective term
  ``d[N_b]/dx * V`` of Eq. 18), and the bottom longitudinal strain shapes at strain stations.

:class:`ModalBridge` holds the shapes on the nodes of a deck and interpolates them at a contact
point with element shape functions (Eq. 12-17):

* a **line deck** (all node ``y`` equal; a beam) interpolates along ``x`` with a cubic spline
  per mode, so that the shape and its x-derivative are continuous;
* a **plate deck** (``quads`` given) uses the bilinear shape functions of each 4-node element
  (isoparametric; the x-derivative through the inverse Jacobian), exactly as a finite-element
  load vector would be assembled with Eq. 13-14.

Scope: vertical shapes only (no lateral or torsional coupling of the contact force other than
through the vertical shape across the deck); points outside ``x_start <= x <= x_end`` are off
the bridge (on the approach road) and see a zero shape. A point inside that range but not on
any deck element raises ``ValueError``.

Units: SI; frequencies in Hz at the interface (``frequencies_hz``), rad/s inside (``omega``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree


@runtime_checkable
class Bridge(Protocol):
    """What the coupled solver needs from a bridge. :class:`ModalBridge` and
    :class:`~vbident.bridge.beam.BeamBridge` implement it."""

    @property
    def frequencies_hz(self) -> np.ndarray: ...

    @property
    def damping_ratios(self) -> np.ndarray: ...

    @property
    def n_modes(self) -> int: ...

    @property
    def x_start(self) -> float: ...

    @property
    def x_end(self) -> float: ...

    @property
    def is_line(self) -> bool: ...

    @property
    def y_range(self) -> tuple[float, float] | None: ...

    @property
    def has_strain(self) -> bool: ...

    def shapes_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Mode shapes (positive up) at points ``x`` (m along the bridge), ``y`` (m across),
        shape (points, modes); zero off the bridge."""
        ...

    def slopes_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """x-derivatives of the mode shapes at points ``x``, ``y`` (m), (points, modes)."""
        ...

    def strains_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bottom longitudinal strain of each mode (tension positive) at points ``x``, ``y`` (m),
        (points, modes)."""
        ...


def omega_of(bridge: Bridge) -> np.ndarray:
    """Natural circular frequencies (rad/s) of a bridge."""
    return 2.0 * np.pi * np.asarray(bridge.frequencies_hz, dtype=float)


def rayleigh_damping(omega, ratio, modes=(1, 2)) -> tuple[np.ndarray, float, float]:
    """Modal damping ratios of Rayleigh damping ``C = alpha M + beta K`` with the given ratio(s)
    on two modes: ``zeta_n = alpha / (2 omega_n) + beta omega_n / 2``.

    Parameters
    ----------
    omega : (m,) natural circular frequencies (rad/s).
    ratio : the damping ratio on both modes, or two values, one per mode.
    modes : the two (1-based, distinct) modes the ratio is set on.

    Returns ``(zeta, alpha, beta)``: every mode's ratio, alpha (1/s) and beta (s). Modes far
    from the two get ``zeta >= 1`` (overdamped) at high frequency; the integrators treat them
    exactly. Raises ValueError naming the argument for modes out of range, equal modes, equal
    frequencies or a negative ratio, alpha or beta.
    """
    w = np.asarray(omega, dtype=float)
    i, j = (int(k) for k in modes)
    if len(tuple(modes)) != 2 or i == j or min(i, j) < 1 or max(i, j) > w.size:
        raise ValueError(f"rayleigh_modes: two distinct modes between 1 and {w.size} are needed, got {list(modes)}")
    z = np.broadcast_to(np.asarray(ratio, dtype=float), (2,))
    if not np.all(np.isfinite(z)) or np.any(z < 0):
        raise ValueError(f"damping_ratio: must be >= 0 (one value, or one per Rayleigh mode), got {z.tolist()}")
    wi, wj = w[i - 1], w[j - 1]
    if np.isclose(wi, wj, rtol=1e-9):
        raise ValueError(f"rayleigh_modes: modes {i} and {j} have the same frequency ({wi / (2 * np.pi):.6g} Hz): "
                         "choose two modes apart")
    alpha, beta = np.linalg.solve([[0.5 / wi, 0.5 * wi], [0.5 / wj, 0.5 * wj]], z)
    if alpha < 0 or beta < 0:
        raise ValueError(f"damping_ratio: {z.tolist()} on modes {i} and {j} needs a negative Rayleigh coefficient "
                         f"(alpha = {alpha:.4g} 1/s, beta = {beta:.4g} s): give a ratio that grows with frequency")
    return alpha / (2.0 * w) + beta * w / 2.0, float(alpha), float(beta)


@dataclass(frozen=True, eq=False)
class ModalBridge:
    """A bridge given by its modes on deck nodes (the ``.npz`` modal file of docs/scenario.md).

    Attributes
    ----------
    frequencies_hz : (m,) natural frequencies, ascending (Hz).
    damping_ratios : (m,) modal damping ratios (fraction of critical).
    x, y : (n,) deck-surface node coordinates (m).
    shapes : (n, m) vertical displacement of each mass-normalised mode at the nodes.
    strain_shapes : (n, m) or None; bottom longitudinal strain of each mode at the nodes.
    quads : (k, 4) or None; deck elements as node indices, counter-clockwise. Required unless
        the deck is a line (all ``y`` equal).
    bottom_fibre : float or None; for a line deck without ``strain_shapes``, the distance from
        the neutral axis to the bottom fibre, so that strain = bottom_fibre * curvature.
    """

    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    x: np.ndarray
    y: np.ndarray
    shapes: np.ndarray
    strain_shapes: np.ndarray | None = None
    quads: np.ndarray | None = None
    bottom_fibre: float | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        f = np.ascontiguousarray(self.frequencies_hz, dtype=float)
        z = np.ascontiguousarray(self.damping_ratios, dtype=float)
        x = np.ascontiguousarray(self.x, dtype=float)
        y = np.ascontiguousarray(self.y, dtype=float)
        s = np.ascontiguousarray(self.shapes, dtype=float)
        if f.ndim != 1 or f.size == 0:
            raise ValueError(f"frequencies_hz must be a non-empty 1-D array, got shape {f.shape}")
        m = f.size
        if not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise ValueError("frequencies_hz must be finite and > 0")
        if np.any(np.diff(f) < 0):
            raise ValueError("frequencies_hz must be ascending")
        if z.shape != (m,) or np.any(z < 0) or not np.all(np.isfinite(z)):
            raise ValueError(f"damping_ratios must have shape ({m},) with values >= 0, got {z.shape}")
        if x.ndim != 1 or y.shape != x.shape or x.size < 2:
            raise ValueError(f"x and y must be 1-D of equal length >= 2, got {x.shape} and {y.shape}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            bad = int(np.flatnonzero(~(np.isfinite(x) & np.isfinite(y)))[0])
            raise ValueError(f"node coordinates must be finite numbers, node {bad} has "
                             f"x = {float(x[bad])!r}, y = {float(y[bad])!r}")
        n = x.size
        if s.shape != (n, m):
            raise ValueError(f"shapes must have shape (nodes, modes) = ({n}, {m}), got {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ValueError("shapes contain NaN or infinite values")
        ss = None
        if self.strain_shapes is not None:
            ss = np.ascontiguousarray(self.strain_shapes, dtype=float)
            if ss.shape != (n, m):
                raise ValueError(f"strain_shapes must have shape ({n}, {m}), got {ss.shape}")
        q = None
        line = bool(np.ptp(y) == 0.0)
        if self.quads is not None:
            q = np.ascontiguousarray(self.quads, dtype=np.int64)
            if q.ndim != 2 or q.shape[1] != 4 or q.shape[0] == 0:
                raise ValueError(f"quads must have shape (k, 4), got {q.shape}")
            if q.min() < 0 or q.max() >= n:
                raise ValueError(f"quads reference node indices outside 0..{n - 1}")
        elif not line:
            raise ValueError("the deck nodes are not on one line (y varies): 'quads' is required")
        if line:
            order = np.argsort(x, kind="stable")
            if np.any(np.diff(x[order]) <= 0):
                raise ValueError("a line deck needs distinct node x coordinates")
        for name, value in (("frequencies_hz", f), ("damping_ratios", z), ("x", x), ("y", y),
                            ("shapes", s), ("strain_shapes", ss), ("quads", q)):
            object.__setattr__(self, name, value)

    # ----------------------------------------------------------------- basic properties
    @property
    def n_modes(self) -> int:
        return int(self.frequencies_hz.size)

    @property
    def omega(self) -> np.ndarray:
        return omega_of(self)

    @property
    def is_line(self) -> bool:
        return bool(np.ptp(self.y) == 0.0)

    @property
    def x_start(self) -> float:
        return float(self.x.min())

    @property
    def x_end(self) -> float:
        return float(self.x.max())

    @property
    def y_range(self) -> tuple[float, float] | None:
        return None if self.is_line else (float(self.y.min()), float(self.y.max()))

    @property
    def has_strain(self) -> bool:
        return self.strain_shapes is not None or (self.is_line and self.bottom_fibre is not None)

    # ----------------------------------------------------------------- derived bridges
    def truncated(self, n_modes: int) -> "ModalBridge":
        """The first ``n_modes`` modes (a copy)."""
        if not 1 <= n_modes <= self.n_modes:
            raise ValueError(f"modes = {n_modes}: the bridge has {self.n_modes} modes (1..{self.n_modes})")
        k = slice(0, n_modes)
        return ModalBridge(self.frequencies_hz[k], self.damping_ratios[k], self.x, self.y,
                           self.shapes[:, k],
                           None if self.strain_shapes is None else self.strain_shapes[:, k],
                           self.quads, self.bottom_fibre)

    def with_damping(self, damping_ratios) -> "ModalBridge":
        """A copy with other modal ``damping_ratios`` (one per mode; a scalar applies to all)."""
        z = np.broadcast_to(np.asarray(damping_ratios, dtype=float), (self.n_modes,)).copy()
        return ModalBridge(self.frequencies_hz, z, self.x, self.y, self.shapes,
                           self.strain_shapes, self.quads, self.bottom_fibre)

    # ----------------------------------------------------------------- interpolation
    def _line_splines(self):
        if "line" not in self._cache:
            order = np.argsort(self.x, kind="stable")
            xs = self.x[order]
            sp = CubicSpline(xs, self.shapes[order], axis=0)
            ssp = None
            if self.strain_shapes is not None:
                ssp = CubicSpline(xs, self.strain_shapes[order], axis=0)
            self._cache["line"] = (sp, sp.derivative(1), sp.derivative(2), ssp)
        return self._cache["line"]

    def _locate(self, x: np.ndarray, y: np.ndarray):
        """Element, node indices, bilinear weights and their x-derivatives for points on a plate
        deck. Returns (nodes (P,4), w (P,4), dwdx (P,4)); rows of points off the deck
        (x outside the deck's x range) are zero."""
        key = (x.tobytes(), y.tobytes())               # shapes and slopes at the same points:
        last = self._cache.get("located")              # located once (contact_geometry asks both)
        if last is not None and last[0] == key:
            return last[1]
        located = self._locate_points(x, y)
        self._cache["located"] = (key, located)
        return located

    def _grid(self):
        """The deck's elements as a tensor grid of axis-aligned rectangles, when they are one
        (an FE slab's or girder deck's regular mesh): (grid x, grid y, element of each cell
        (nx, ny), each element's corner signs along x and y (k, 4)); else None."""
        if "grid" in self._cache:
            return self._cache["grid"]
        q = self.quads
        xe, ye = self.x[q], self.y[q]
        gx, gy = np.unique(xe), np.unique(ye)
        grid = None
        if gx.size >= 2 and gy.size >= 2 and (gx.size - 1) * (gy.size - 1) == q.shape[0]:
            ix = np.searchsorted(gx, xe.min(1))
            iy = np.searchsorted(gy, ye.min(1))
            right, top = xe == gx[np.minimum(ix + 1, gx.size - 1)][:, None], ye == gy[np.minimum(iy + 1, gy.size - 1)][:, None]
            left, bottom = xe == gx[ix][:, None], ye == gy[iy][:, None]
            # every corner on the cell's own grid lines, two of each kind, each cell one element
            corners = ((left | right).all(1) & (bottom | top).all(1) & (left.sum(1) == 2) & (bottom.sum(1) == 2)
                       & (ix < gx.size - 1) & (iy < gy.size - 1))
            if corners.all():
                cell = np.full((gx.size - 1, gy.size - 1), -1, dtype=np.int64)
                cell[ix, iy] = np.arange(q.shape[0])
                if (cell >= 0).all():
                    grid = (gx, gy, cell, np.where(right, 1.0, -1.0), np.where(top, 1.0, -1.0))
        self._cache["grid"] = grid
        return grid

    def _locate_points(self, x: np.ndarray, y: np.ndarray):
        """:meth:`_locate` without its one-entry cache: on a regular grid of rectangles by
        searching the grid lines, else through a k-d tree of the element centres and a Newton
        inverse of each candidate's bilinear map."""
        grid = self._grid()
        if grid is not None:
            return self._locate_on_grid(x, y, grid)
        q = self.quads
        xe, ye = self.x[q], self.y[q]                  # (k, 4)
        if "tree" not in self._cache:
            self._cache["tree"] = cKDTree(np.column_stack([xe.mean(1), ye.mean(1)]))
        tree = self._cache["tree"]
        P = x.size
        nodes = np.zeros((P, 4), dtype=np.int64)
        w = np.zeros((P, 4))
        dwdx = np.zeros((P, 4))
        on = (x >= self.x_start) & (x <= self.x_end)
        idx_on = np.flatnonzero(on)
        if idx_on.size == 0:
            return nodes, w, dwdx
        xp, yp = x[idx_on], y[idx_on]
        k = min(8, q.shape[0])
        _, cand = tree.query(np.column_stack([xp, yp]), k=k)
        cand = cand.reshape(idx_on.size, k)
        sa = np.array([-1.0, 1.0, 1.0, -1.0])
        ta = np.array([-1.0, -1.0, 1.0, 1.0])
        found = np.zeros(idx_on.size, dtype=bool)
        for c in range(k):
            todo = np.flatnonzero(~found)
            if todo.size == 0:
                break
            el = cand[todo, c]
            X, Y = xe[el], ye[el]                     # (p, 4)
            s = np.zeros(todo.size)
            t = np.zeros(todo.size)
            for _ in range(12):                       # Newton inverse of the bilinear map
                N = 0.25 * (1 + s[:, None] * sa) * (1 + t[:, None] * ta)
                Ns = 0.25 * sa * (1 + t[:, None] * ta)
                Nt = 0.25 * ta * (1 + s[:, None] * sa)
                rx = (N * X).sum(1) - xp[todo]
                ry = (N * Y).sum(1) - yp[todo]
                a, b = (Ns * X).sum(1), (Nt * X).sum(1)
                cc, d = (Ns * Y).sum(1), (Nt * Y).sum(1)
                det = a * d - b * cc
                ds = (d * rx - b * ry) / det
                dt = (-cc * rx + a * ry) / det
                s -= ds
                t -= dt
                if max(np.abs(ds).max(), np.abs(dt).max()) < 1e-13:
                    break
            inside = (np.abs(s) <= 1 + 1e-9) & (np.abs(t) <= 1 + 1e-9)
            hit = todo[inside]
            if hit.size == 0:
                continue
            s, t, el = s[inside], t[inside], el[inside]
            X, Y = xe[el], ye[el]
            N = 0.25 * (1 + s[:, None] * sa) * (1 + t[:, None] * ta)
            Ns = 0.25 * sa * (1 + t[:, None] * ta)
            Nt = 0.25 * ta * (1 + s[:, None] * sa)
            # Jacobian J = [[x_s, y_s], [x_t, y_t]];  [N_x, N_y] = J^-1 [N_s, N_t]
            xs_, ys_ = (Ns * X).sum(1), (Ns * Y).sum(1)
            xt_, yt_ = (Nt * X).sum(1), (Nt * Y).sum(1)
            det = xs_ * yt_ - ys_ * xt_
            Nx = (yt_[:, None] * Ns - ys_[:, None] * Nt) / det[:, None]
            rows = idx_on[hit]
            nodes[rows] = q[el]
            w[rows] = N
            dwdx[rows] = Nx
            found[hit] = True
        if not found.all():
            bad = idx_on[~found][0]
            raise ValueError(f"point (x={x[bad]:.4g}, y={y[bad]:.4g}) is not on any deck element")
        return nodes, w, dwdx

    def _locate_on_grid(self, x: np.ndarray, y: np.ndarray, grid):
        """:meth:`_locate_points` on a tensor grid of rectangles: the same bilinear weights,
        ``N_a = (1 + sx_a s)(1 + sy_a t) / 4`` with s, t in [-1, 1] across the cell."""
        gx, gy, cell, sx, sy = grid
        P = x.size
        nodes = np.zeros((P, 4), dtype=np.int64)
        w = np.zeros((P, 4))
        dwdx = np.zeros((P, 4))
        on = np.flatnonzero((x >= self.x_start) & (x <= self.x_end))
        if on.size == 0:
            return nodes, w, dwdx
        xp, yp = x[on], y[on]
        tol = 1e-9 * max(1.0, float(gy[-1] - gy[0]))
        off = (yp < gy[0] - tol) | (yp > gy[-1] + tol)
        if off.any():
            bad = on[np.flatnonzero(off)[0]]
            raise ValueError(f"point (x={x[bad]:.4g}, y={y[bad]:.4g}) is not on any deck element")
        i = np.clip(np.searchsorted(gx, xp, side="right") - 1, 0, gx.size - 2)
        j = np.clip(np.searchsorted(gy, yp, side="right") - 1, 0, gy.size - 2)
        el = cell[i, j]
        dx, dy = gx[i + 1] - gx[i], gy[j + 1] - gy[j]
        s = 2.0 * (xp - gx[i]) / dx - 1.0
        t = 2.0 * (yp - gy[j]) / dy - 1.0
        ex, ey = sx[el], sy[el]
        nodes[on] = self.quads[el]
        w[on] = 0.25 * (1 + ex * s[:, None]) * (1 + ey * t[:, None])
        dwdx[on] = 0.25 * ex * (1 + ey * t[:, None]) * (2.0 / dx)[:, None]
        return nodes, w, dwdx

    def _evaluate(self, x, y, what: str) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
        y = np.broadcast_to(np.asarray(y, dtype=float), x.shape).ravel()
        out = np.zeros((x.size, self.n_modes))
        on = (x >= self.x_start) & (x <= self.x_end)
        if self.is_line:
            sp, dsp, d2sp, ssp = self._line_splines()
            if what == "shape":
                out[on] = sp(x[on])
            elif what == "slope":
                out[on] = dsp(x[on])
            elif ssp is not None:
                out[on] = ssp(x[on])
            elif self.bottom_fibre is not None:
                out[on] = self.bottom_fibre * d2sp(x[on])
            else:
                raise ValueError("this bridge has no strain shapes (give strain_shapes or bottom_fibre)")
            return out
        nodes, w, dwdx = self._locate(x, y)
        if what == "shape":
            src, wt = self.shapes, w
        elif what == "slope":
            src, wt = self.shapes, dwdx
        else:
            if self.strain_shapes is None:
                raise ValueError("this bridge has no strain shapes")
            src, wt = self.strain_shapes, w
        # the four nodes' weights as a sparse (points, nodes) matrix: no (points, 4, modes) gather
        P = x.size
        weights = csr_matrix((wt.ravel(), nodes.ravel(), np.arange(0, 4 * P + 1, 4)), shape=(P, src.shape[0]))
        return np.asarray(weights @ src)

    def shapes_at(self, x, y) -> np.ndarray:
        """Mode shapes ``Phi_i(x, y)`` (vertical, positive up) at points, shape (points, modes);
        zero off the bridge."""
        return self._evaluate(x, y, "shape")

    def slopes_at(self, x, y) -> np.ndarray:
        """x-derivatives ``dPhi_i/dx`` at points ``x``, ``y`` (m), shape (points, modes); zero off
        the bridge."""
        return self._evaluate(x, y, "slope")

    def strains_at(self, x, y) -> np.ndarray:
        """Bottom longitudinal strain of each mode at points ``x``, ``y`` (m), tension positive,
        (points, modes)."""
        return self._evaluate(x, y, "strain")


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


def _sign_changes(v: np.ndarray, floor: float) -> int:
    s = np.sign(v[np.abs(v) > floor])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def describe_modes(bridge, samples: tuple[int, int] = (81, 33)) -> list[str]:
    """A short description of each mode from its vertical shape on the deck: half-waves along
    x and nodal lines across y -- "1st bending", "2nd bending", "1st torsion",
    "1st bending, 2 nodal lines across" -- or "in-plane or lateral (little vertical motion)"
    when the mode's vertical amplitude is under 15 % of the typical mode's."""
    xs = np.linspace(bridge.x_start, bridge.x_end, samples[0])[1:-1]
    if bridge.y_range is None:
        ys = np.array([0.0])
    else:
        lo, hi = bridge.y_range
        ys = np.linspace(lo, hi, samples[1])
        ys = ys[1:-1] if ys.size > 2 else ys
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    S = bridge.shapes_at(X.ravel(), Y.ravel()).reshape(xs.size, ys.size, bridge.n_modes)
    amp = np.abs(S).max(axis=(0, 1))
    typical = np.median(amp)
    out = []
    for k in range(bridge.n_modes):
        if amp[k] < 0.15 * typical or amp[k] == 0:
            out.append("in-plane or lateral (little vertical motion)")
            continue
        i, j = np.unravel_index(np.argmax(np.abs(S[:, :, k])), S.shape[:2])
        along = _sign_changes(S[:, j, k], 0.05 * amp[k]) + 1
        across = _sign_changes(S[i, :, k], 0.05 * amp[k])
        if across == 0:
            out.append(f"{_ordinal(along)} bending")
        elif across == 1:
            out.append(f"{_ordinal(along)} torsion")
        else:
            out.append(f"{_ordinal(along)} bending, {across} nodal lines across")
    return out
