"""Bridge weigh-in-motion after Moses (1979): axle weights by least squares on a bridge record.

A vehicle crossing at known speed ``v`` with known axle spacings puts axle i at

    x_i(t) = x0 - d_i + v t,        d_0 = 0,  d_i = s_1 + ... + s_i        (axle_positions)

(``x0``: the front axle's position at t = 0; ``s_k``: the spacing between axles k-1 and k, as
an axle detector gives them). If the bridge responded statically, each sensor s would read

    m_s(t) = sum_i A_i IL_s(x_i(t), y)

with ``A_i`` the axle weights (N) and ``IL_s(x, y)`` the influence line of that sensor: its
static response to a unit (1 N) downward point load at (x, y), zero off the bridge. Moses'
estimate is the least-squares fit

    min_A  sum_s sum_t ( (m_s(t) - sum_i A_i IL_s(x_i(t))) / rms_s )^2                  (moses)

with every channel divided by the RMS of its record, so that strain (~1e-5) and deflection
(~1e-3 m) channels weigh alike when fused. Axles may be grouped (a tandem fitted as one weight,
shared equally by its axles: the group's column is the mean of its axles' columns). The gross weight is the sum of the fitted weights.

Influence lines come from the bridge's modes (mass-normalised, ``Phi^T M Phi = I``): the static
solution of ``omega_i^2 xi_i = -Phi_i^T F`` for a unit downward load ``F = 1`` N (compressive
positive, the contact-force sign of docs/architecture.md) gives

    IL_s(x, y) = - sum_i R_i(s) Phi_i(x, y) / omega_i^2                       (influence_lines)

with ``R_i(s)`` the mode shape (displacement sensor, positive up) or the bottom strain shape
(strain sensor, tension positive) at the sensor. This is **modally truncated**: the static
flexibility of the modes not kept is missing. For a simply supported beam the deflection series
converges as 1/n^4 (50 modes: the neglected tail is < 3e-6 of the midspan peak) but the strain
(moment) series only as 1/n^2 (50 modes: ~0.8 % short at the peak under the sensor, where
the exact line has a kink). Use the same truncation as the data it is fitted to: a record
simulated by :class:`~vbident.simulate.Crossing` with m modes contains exactly the m-mode static
response, so the m-mode influence line is the consistent one; for a field record
``static_correction=True`` gives the exact line of a :class:`~vbident.bridge.beam.BeamBridge`
(:func:`beam_influence_exact`; for other bridges the static flexibility is not known from the
modes alone and it is refused).

Assumptions (Moses' and ours): the response is static (no bridge or vehicle dynamics -- the
method's known weakness at speed on a rough road), the speed is constant and known, the axle
spacings are known and the vehicle is alone on the bridge in one lane at lateral position y.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from vbident.bridge.beam import BeamBridge
from vbident.bridge.modal import omega_of
from vbident.sensors import Sensor

DEFAULT_MAX_CONDITION = 1.0e3
"""Largest condition number of the (RMS-normalised) least-squares matrix :func:`moses` accepts:
the relative error of the weights can be this many times the relative misfit of the record.
A two-axle truck on a 25 m span gives about 2.5, a front axle plus a 1.2 m tandem about 25."""


# ---------------------------------------------------------------------------- influence lines
def _sensor_rows(bridge, sensors: Sequence[Sensor]) -> np.ndarray:
    rows = np.zeros((len(sensors), bridge.n_modes))
    for k, sen in enumerate(sensors):
        if sen.kind == "acceleration":
            raise ValueError(f"sensor {sen.name!r} measures acceleration, which has no static influence "
                             "line: B-WIM needs displacement or strain sensors")
        if sen.kind == "strain":
            rows[k] = bridge.strains_at([sen.x], [sen.y])[0]
        elif sen.kind == "displacement":
            rows[k] = bridge.shapes_at([sen.x], [sen.y])[0]
        else:  # pragma: no cover - Sensor validates its kind
            raise ValueError(f"sensor {sen.name!r}: unknown kind {sen.kind!r}")
        rows[k] *= sen.gain
    return rows


def influence_lines(bridge, sensors: Sequence[Sensor], xs, y: float = 0.0,
                    static_correction: bool = False) -> np.ndarray:
    """Static response of each sensor to a unit (1 N) downward point load at (x, y), for each x.

    Returns (S, len(xs)): displacement in m (positive up, so mostly negative), strain (bottom
    fibre, tension positive). Zero where x is off the bridge. From the bridge's modes,
    ``-sum_i R_i(s) Phi_i(x, y) / omega_i^2`` (modal truncation, see the module docstring);
    with ``static_correction=True`` the exact static line of a :class:`BeamBridge`
    (:func:`beam_influence_exact`), refused for other bridges.
    """
    sensors = list(sensors)
    if not sensors:
        raise ValueError("at least one sensor is needed")
    xs = np.atleast_1d(np.asarray(xs, dtype=float)).ravel()
    if not np.all(np.isfinite(xs)):
        raise ValueError("load positions xs must be finite")
    rows = _sensor_rows(bridge, sensors)          # refuses acceleration, checks strain shapes
    if static_correction:
        if not isinstance(bridge, BeamBridge):
            raise ValueError("static_correction needs the bridge's exact static flexibility, known here "
                             f"only for a BeamBridge (got {type(bridge).__name__}): use the modal lines "
                             "with enough modes")
        return np.stack([s.gain * beam_influence_exact(bridge, s, xs) for s in sensors])
    omega2 = omega_of(bridge) ** 2
    load = bridge.shapes_at(xs, np.full(xs.shape, float(y)))     # (nx, m), zero off the bridge
    return -(rows / omega2) @ load.T


def beam_influence_exact(beam: BeamBridge, sensor: Sensor, xs) -> np.ndarray:
    """Exact static influence line (len(xs),) of a sensor at x = a on a simply supported
    Euler-Bernoulli beam, unit downward load at x (every mode summed):

    * displacement (positive up): ``-x (L - a) (2 L a - a^2 - x^2) / (6 EI L)`` for x <= a and
      the same with x and a swapped for x > a; at midspan ``-x (3 L^2 - 4 x^2) / (48 EI)`` for
      x <= L/2;
    * bottom strain: ``c M(a) / EI`` with the moment ``M(a) = x (L - a) / L`` (x <= a) or
      ``a (L - x) / L`` (x > a), c the bottom fibre distance.

    Zero for x off the span.
    """
    L, EI = float(beam.length), float(beam.youngs_modulus * beam.second_moment)
    a = float(sensor.x)
    if sensor.kind == "acceleration":
        raise ValueError(f"sensor {sensor.name!r} measures acceleration, which has no static influence line")
    if not 0.0 <= a <= L:
        return np.zeros(np.atleast_1d(np.asarray(xs, dtype=float)).size)
    x = np.atleast_1d(np.asarray(xs, dtype=float)).ravel()
    lo, hi = np.minimum(x, a), np.maximum(x, a)
    on = (x >= 0.0) & (x <= L)
    if sensor.kind == "displacement":
        w = -lo * (L - hi) * (2 * L * hi - hi**2 - lo**2) / (6.0 * EI * L)
    else:
        if beam.bottom_fibre is None:
            raise ValueError("bottom_fibre is needed for strain on a beam bridge")
        w = beam.bottom_fibre * lo * (L - hi) / (L * EI)
    return np.where(on, w, 0.0)


# ---------------------------------------------------------------------------- axles
def axle_positions(time, speed: float, x0: float, spacings) -> np.ndarray:
    """Axle positions (n_axles, T): ``x_i(t) = x0 - d_i + v t``, d_i the distance of axle i
    behind the front axle (the running sum of ``spacings``, n_axles - 1 values, m)."""
    t = np.atleast_1d(np.asarray(time, dtype=float)).ravel()
    s = np.atleast_1d(np.asarray(spacings, dtype=float)).ravel()
    if not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be > 0 (m/s), got {speed!r}")
    if not np.isfinite(x0):
        raise ValueError(f"x0 must be finite, got {x0!r}")
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise ValueError(f"axle spacings must be > 0 (m), got {s.tolist()}")
    d = np.concatenate([[0.0], np.cumsum(s)])
    return float(x0) - d[:, None] + float(speed) * t[None, :]


def vehicle_axles(vehicle) -> tuple[np.ndarray, np.ndarray]:
    """``(spacings, static_axle_loads_N)`` of a :class:`~vbident.vehicles.Vehicle`: its wheels
    grouped into axles by their longitudinal offset (front to rear), the spacings between
    consecutive axles (m) and :meth:`~vbident.vehicles.Vehicle.static_wheel_loads` summed per
    axle (N) -- what an axle detector and a static scale would give
    (:meth:`~vbident.vehicles.Vehicle.axle_spacings`, :meth:`~vbident.vehicles.Vehicle.static_axle_loads`)."""
    return vehicle.axle_spacings(), vehicle.static_axle_loads()


# ---------------------------------------------------------------------------- least squares
@dataclass(frozen=True)
class BwimResult:
    """A B-WIM estimate.

    Attributes
    ----------
    axle_weights_N : (n_groups,) fitted weight of each axle group (each axle unless grouped), N.
    gross_weight_N : their sum, N.
    residual : relative misfit ``||r|| / ||m||`` of the RMS-normalised records (0: the static
        model explains the record exactly).
    condition : 2-norm condition number of the RMS-normalised least-squares matrix.
    groups : the axle indices of each group.
    fitted : (S, T) the static response of the fitted weights, in the units of ``measured``.
    channel_scale : (S,) the RMS of each measured channel the fit divided by (1 if not normalised).
    """

    axle_weights_N: np.ndarray
    gross_weight_N: float
    residual: float
    condition: float
    groups: tuple[tuple[int, ...], ...]
    fitted: np.ndarray
    channel_scale: np.ndarray


def _groups(groups, n: int) -> tuple[tuple[int, ...], ...]:
    if groups is None:
        return tuple((i,) for i in range(n))
    out = tuple(tuple(int(i) for i in g) for g in groups)
    flat = [i for g in out for i in g]
    if any(len(g) == 0 for g in out):
        raise ValueError("an axle group is empty")
    bad = [i for i in flat if not 0 <= i < n]
    if bad:
        raise ValueError(f"axle groups name axle(s) {bad}, but there are {n} axles (0..{n - 1}): "
                         "wrong number of axles?")
    if sorted(flat) != list(range(n)):
        missing = sorted(set(range(n)) - set(flat))
        twice = sorted({i for i in flat if flat.count(i) > 1})
        raise ValueError(f"axle groups must put each of the {n} axles in exactly one group "
                         f"(missing {missing}, repeated {twice})")
    return out


def _influence_at(influence, axle_x: np.ndarray, S: int) -> np.ndarray:
    """Influence ordinates (S, n, T) of every sensor at every axle position."""
    n, T = axle_x.shape
    if callable(influence):
        G = np.asarray(influence(axle_x.ravel()), dtype=float)
        if G.shape != (S, n * T):
            raise ValueError(f"the influence callable returned shape {G.shape} for {n * T} positions; "
                             f"expected ({S}, {n * T}) (one row per measured channel)")
        return G.reshape(S, n, T)
    if isinstance(influence, tuple) and len(influence) == 2:
        xs = np.asarray(influence[0], dtype=float).ravel()
        vals = np.atleast_2d(np.asarray(influence[1], dtype=float))
        if vals.shape != (S, xs.size):
            raise ValueError(f"precomputed influence lines have shape {vals.shape}; expected "
                             f"({S}, {xs.size}) for {S} channels on {xs.size} positions")
        if xs.size < 2 or np.any(np.diff(xs) <= 0):
            raise ValueError("precomputed influence positions must be strictly increasing (>= 2 of them)")
        return np.stack([np.interp(axle_x, xs, v, left=0.0, right=0.0) for v in vals])
    G = np.asarray(influence, dtype=float)
    if G.shape != (S, n, T):
        raise ValueError(f"influence must be a callable x -> (S, x.size), a pair (xs, lines (S, len(xs))) "
                         f"or the ordinates at the axles (S, n_axles, T) = ({S}, {n}, {T}); got an array "
                         f"of shape {G.shape}")
    return G


def moses(measured, time, influence: Callable | tuple | np.ndarray, axle_x, *,
          groups: Sequence[Sequence[int]] | None = None, normalise: bool = True,
          max_condition: float = DEFAULT_MAX_CONDITION,
          max_residual: float | None = None, require_positive: bool = True) -> BwimResult:
    """Moses' B-WIM: axle weights by least squares on measured records (module docstring).

    Parameters
    ----------
    measured : (S, T) or (T,) records (static part included: zero with the bridge unloaded).
    time : (T,) sample times (s).
    influence : the influence lines of the S channels, as a callable ``f(x) -> (S, x.size)``
        (x: 1-D positions; zero off the bridge), a pair ``(xs, lines)`` with lines (S, len(xs))
        sampled on increasing xs (interpolated linearly, zero outside xs), or the ordinates at
        the axles already evaluated, (S, n_axles, T).
    axle_x : (n_axles, T) axle positions (m), e.g. from :func:`axle_positions`.
    groups : axle indices fitted as one weight each, e.g. ``[[0], [1, 2]]`` for a tandem (the
        group's weight is its total, assumed shared equally by its axles); default one weight
        per axle. Every axle must be in exactly one group.
    normalise : divide each channel (record and influence) by the RMS of its record.
    max_condition : refuse (ValueError) a problem whose normalised least-squares matrix has a
        larger condition number (axles too close to be told apart: group them).
    max_residual : if given, refuse a fit whose relative misfit is larger (the record is not
        explained by these axles: wrong number of axles or spacings, or a second vehicle).
    require_positive : refuse (ValueError) a fit with a weight <= 0, which no axle has (too many
        axles, wrong spacings, or axles too close to be told apart).
    """
    m = np.asarray(measured, dtype=float)
    if m.ndim == 1:
        m = m[None, :]
    if m.ndim != 2 or m.shape[1] == 0:
        raise ValueError(f"measured must be (sensors, samples), got shape {np.shape(measured)}")
    S, T = m.shape
    t = np.atleast_1d(np.asarray(time, dtype=float)).ravel()
    if t.size != T:
        raise ValueError(f"time has {t.size} samples but measured has {T}")
    if not (np.all(np.isfinite(m)) and np.all(np.isfinite(t))):
        raise ValueError("measured and time must be finite")
    ax = np.atleast_2d(np.asarray(axle_x, dtype=float))
    if ax.ndim != 2 or ax.shape[1] != T:
        raise ValueError(f"axle_x must be (n_axles, T) = (n, {T}), got shape {np.shape(axle_x)}")
    if not np.all(np.isfinite(ax)):
        raise ValueError("axle positions must be finite")
    n = ax.shape[0]
    grp = _groups(groups, n)
    G = _influence_at(influence, ax, S)                            # (S, n, T)

    scale = np.sqrt(np.mean(m**2, axis=1)) if normalise else np.ones(S)
    if np.any(scale == 0):
        raise ValueError(f"channel(s) {np.flatnonzero(scale == 0).tolist()} are zero throughout: "
                         "nothing to fit")
    never = [i for i in range(n) if not np.any(G[:, i, :])]
    if never:
        raise ValueError(f"axle(s) {never} never load the bridge during the record (zero influence "
                         "throughout): check x0, the speed, the spacings and the record's length")
    # a group's weight is shared equally by its axles: its column is the mean of theirs
    Gg = np.stack([G[:, list(g), :].mean(axis=1) for g in grp], axis=1)  # (S, ng, T)
    A = (Gg / scale[:, None, None]).transpose(0, 2, 1).reshape(S * T, len(grp))
    b = (m / scale[:, None]).ravel()
    w, _, rank, sv = np.linalg.lstsq(A, b, rcond=None)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    if not cond <= max_condition:
        raise ValueError(f"the B-WIM least squares is ill-conditioned (condition number {cond:.3g} > "
                         f"{max_condition:.3g}, rank {rank} of {len(grp)}): the axle groups {list(grp)} "
                         "cannot be told apart from these records (axles too close together, or too few "
                         "samples on the bridge) -- group close axles, e.g. a tandem, as one weight")
    fit_n = A @ w
    residual = float(np.linalg.norm(b - fit_n) / np.linalg.norm(b))
    if max_residual is not None and residual > max_residual:
        raise ValueError(f"the static fit with {n} axles leaves a relative misfit of {residual:.3g} "
                         f"(> max_residual {max_residual:.3g}): the record is not explained by these axles "
                         "-- wrong number of axles or spacings, a wrong speed, or more than one vehicle?")
    if require_positive and np.any(w <= 0):
        bad = [list(grp[k]) for k in np.flatnonzero(w <= 0)]
        raise ValueError(f"the fit gives axle group(s) {bad} a weight <= 0 ({', '.join(f'{x:.4g}' for x in w)} N): "
                         "no axle weighs that -- too many axles or wrong spacings, or axles too close to be "
                         "told apart (group them); require_positive=False returns the fit anyway")
    fitted = np.einsum("sgt,g->st", Gg, w)
    return BwimResult(axle_weights_N=w, gross_weight_N=float(w.sum()), residual=residual,
                      condition=cond, groups=grp, fitted=fitted, channel_scale=scale)


def bwim_gross_weight(bridge, sensors: Sequence[Sensor], measured, time, speed: float, x0: float,
                      spacings, lane_y: float = 0.0, *, groups: Sequence[Sequence[int]] | None = None,
                      static_correction: bool = False, **kwargs) -> BwimResult:
    """B-WIM of one vehicle from records of ``sensors`` on ``bridge``: axle positions from
    ``speed``, the front axle's position ``x0`` at t = 0 and the axle ``spacings``; influence
    lines from the bridge at lateral position ``lane_y`` (:func:`influence_lines`, evaluated
    exactly at every axle position); then :func:`moses` (``kwargs``: ``normalise``,
    ``max_condition``, ``max_residual``)."""
    sensors = list(sensors)
    m = np.asarray(measured, dtype=float)
    if m.ndim == 1:
        m = m[None, :]
    if m.shape[0] != len(sensors):
        raise ValueError(f"measured has {m.shape[0]} channels but {len(sensors)} sensors are given")
    _sensor_rows(bridge, sensors)                 # refuse acceleration before any work
    ax = axle_positions(time, speed, x0, spacings)

    def influence(x):
        return influence_lines(bridge, sensors, x, lane_y, static_correction=static_correction)

    return moses(m, time, influence, ax, groups=groups, **kwargs)


def bwim_gross_weights(bridge, sensors: Sequence[Sensor], measured, time, vehicles, *,
                       static_correction: bool = False, lines: InfluenceLines | None = None,
                       **kwargs) -> tuple[list[float], BwimResult]:
    """B-WIM of every vehicle of a record at once (multiple presence): ``vehicles`` is a list of
    ``(speed, x0, spacings, lane_y)``; each axle is given the influence lines of its own lane,
    all axles are fitted together by :func:`moses` (``kwargs`` as there) and each vehicle's
    gross weight is the sum of its axles. Returns (gross weights in vehicle order, the fit).

    The lines are the model's (:func:`influence_lines` of ``bridge``) unless ``lines`` gives
    calibrated ones (:func:`influence_from_runs`, the field practice; ``bridge`` is then not used)."""
    sensors = list(sensors)
    m = np.atleast_2d(np.asarray(measured, dtype=float))
    if m.shape[0] != len(sensors):
        raise ValueError(f"measured has {m.shape[0]} channels but {len(sensors)} sensors are given")
    if not vehicles:
        raise ValueError("no vehicles to weigh")
    if lines is None:
        _sensor_rows(bridge, sensors)
    else:
        lines = lines.for_sensors([s.name for s in sensors])
    blocks, axles, owner = [], [], []
    for k, (speed, x0, spacings, lane_y) in enumerate(vehicles):
        ax = axle_positions(time, speed, x0, spacings)
        n, T = ax.shape
        if lines is None:
            G = np.asarray(influence_lines(bridge, sensors, ax.ravel(), lane_y, static_correction=static_correction))
        else:
            G = lines.at(ax.ravel(), lane_y)
        blocks.append(G.reshape(len(sensors), n, T))
        axles.append(ax)
        owner += [k] * n
    result = moses(m, time, np.concatenate(blocks, axis=1), np.concatenate(axles, axis=0), **kwargs)
    per = [0.0] * len(vehicles)
    for g, w in zip(result.groups, result.axle_weights_N):
        for i in g:
            per[owner[i]] += float(w) / len(g)
    return per, result


# ---------------------------------------------------------------------------- calibrated lines
@dataclass(frozen=True)
class InfluenceLines:
    """Influence lines measured from calibration runs (:func:`influence_from_runs`), per lane.

    Attributes
    ----------
    sensors : the channels' names.
    lanes : (n_lanes,) lateral position y (m) of each calibrated lane.
    x : (K,) strictly increasing positions of the line's nodes (m); the line is piecewise linear
        between them and zero outside.
    lines : (n_lanes, S, K) the ordinates (response per N of axle load).
    smoothing : (n_lanes, S) the regularisation weight each line was fitted with (GCV's choice).
    """

    sensors: tuple[str, ...]
    lanes: np.ndarray
    x: np.ndarray
    lines: np.ndarray
    smoothing: np.ndarray

    LANE_TOLERANCE = 1.0
    """A vehicle's lane must be within this distance (m) of a calibrated lane."""

    def lane(self, y: float) -> int:
        k = int(np.argmin(np.abs(self.lanes - float(y))))
        if not abs(self.lanes[k] - float(y)) <= self.LANE_TOLERANCE:
            raise ValueError(f"no calibrated influence line for lane y = {float(y):g} m (calibrated lanes: "
                             f"{', '.join(f'{v:g}' for v in self.lanes)} m, tolerance {self.LANE_TOLERANCE:g} m): "
                             "add calibration runs in that lane")
        return k

    def for_sensors(self, names: Sequence[str]) -> "InfluenceLines":
        """The lines of the channels ``names`` (in that order)."""
        missing = [n for n in names if n not in self.sensors]
        if missing:
            raise ValueError(f"the influence lines have no channel {missing[0]!r} (they have "
                             f"{', '.join(self.sensors)})")
        idx = [self.sensors.index(n) for n in names]
        return InfluenceLines(tuple(names), self.lanes, self.x, self.lines[:, idx], self.smoothing[:, idx])

    def at(self, xs, y: float) -> np.ndarray:
        """Ordinates (S, len(xs)) of lane ``y``'s lines at positions xs (zero off the nodes' span)."""
        k = self.lane(y)
        xs = np.asarray(xs, dtype=float).ravel()
        return np.stack([np.interp(xs, self.x, v, left=0.0, right=0.0) for v in self.lines[k]])

    def to_csv(self, path) -> None:
        """Write ``lane_y,x,<sensor>...``: one row per lane and node."""
        with open(path, "w") as f:
            f.write(",".join(("lane_y", "x") + self.sensors) + "\n")
            for k, y in enumerate(self.lanes):
                for j, x in enumerate(self.x):
                    f.write(",".join([repr(float(y)), repr(float(x))] + [repr(float(v)) for v in self.lines[k, :, j]])
                            + "\n")

    @classmethod
    def from_csv(cls, path) -> "InfluenceLines":
        """Read the file :meth:`to_csv` writes (every lane on the same nodes)."""
        from vbident.errors import DataFileError, decoded_text, read_input_file, shown_path
        where = f"influence lines {shown_path(path)}"
        # the one check of a data file (a FIFO or a folder refused before it is opened)
        text = decoded_text(read_input_file(path, "influence lines"), where,
                            "a CSV of lane_y, x and one column per sensor")
        lines_ = text.splitlines()
        header = (lines_[0] if lines_ else "").strip().split(",")
        rows = [line.split(",") for line in lines_[1:] if line.strip()]
        if header[:2] != ["lane_y", "x"] or len(header) < 3:
            raise DataFileError(f"{where}: the header must be lane_y,x,<sensor>,... (got {','.join(header)[:200]!r})")
        try:
            a = np.array([[float(c) for c in r] for r in rows])
        except ValueError as exc:
            raise DataFileError(f"{where}: a value is not a number ({exc})") from None
        if a.ndim != 2 or a.shape[0] < 2 or a.shape[1] != len(header) or not np.all(np.isfinite(a)):
            raise DataFileError(f"{where}: needs >= 2 rows of {len(header)} finite numbers each")
        lanes = np.unique(a[:, 0])
        blocks = [a[a[:, 0] == y] for y in lanes]
        x = blocks[0][:, 1]
        if any(b.shape[0] != x.size or np.any(b[:, 1] != x) for b in blocks) or np.any(np.diff(x) <= 0):
            raise DataFileError(f"{where}: every lane must list the same strictly increasing x")
        lines = np.stack([b[:, 2:].T for b in blocks])
        return cls(tuple(header[2:]), lanes, x, lines, np.full(lines.shape[:2], np.nan))


def influence_from_runs(runs, sensors: Sequence[str], x, *, zero_ends: bool = True,
                        smoothing: float | None = None) -> InfluenceLines:
    """Influence lines from calibration runs of vehicles with known axle loads (matrix method of
    OBrien, Quilligan and Karoumi 2006, regularised).

    ``runs``: a sequence of ``(measured (S, T), time (T,), lane_y, axles)`` with ``axles`` a list
    of ``(positions (T,), load_N)`` -- each axle's position at every sample (e.g. a row of
    :func:`axle_positions`) and its static load. ``x``: the nodes of the piecewise-linear line
    (e.g. every 0.25 m from 0 to the span; with ``zero_ends`` the line is held at zero on the
    first and last node, the supports).

    For each lane and channel the ordinates c minimise

        sum_runs sum_t ( m(t) - sum_axles A_a IL(x_a(t)) )^2  +  lam * || D2 c ||^2

    (D2: second differences, a smoothness penalty that damps the dynamic ripple the static model
    cannot explain). ``lam`` is chosen per line by generalised cross-validation (minimise
    ``n ||r||^2 / (n - tr H)^2`` over a log grid) unless ``smoothing`` gives it (relative to
    ``trace(B^T B) / trace(D2^T D2)``). Runs whose lanes are within 1 m of each other are
    fitted together as one lane; each vehicle's axles must all be in its run's lane.
    """
    x = np.asarray(x, dtype=float).ravel()
    if x.size < 3 or np.any(np.diff(x) <= 0) or not np.all(np.isfinite(x)):
        raise ValueError("influence nodes x must be >= 3 finite, strictly increasing positions")
    sensors = tuple(sensors)
    runs = list(runs)
    if not runs:
        raise ValueError("no calibration runs")
    lanes: list[float] = []
    members: list[list[int]] = []
    for r, (_, _, y, _) in enumerate(runs):
        near = [k for k, v in enumerate(lanes) if abs(v - float(y)) <= InfluenceLines.LANE_TOLERANCE]
        if near:
            members[near[0]].append(r)
        else:
            lanes.append(float(y))
            members.append([r])
    K = x.size
    free = np.arange(1, K - 1) if zero_ends else np.arange(K)
    D = np.diff(np.eye(K), n=2, axis=0)[:, free]
    out = np.zeros((len(lanes), len(sensors), K))
    lams = np.zeros((len(lanes), len(sensors)))
    for k, idx in enumerate(members):
        Bs, Ms = [], []
        for r in idx:
            m, t, _, axles = runs[r]
            m = np.atleast_2d(np.asarray(m, dtype=float))
            t = np.asarray(t, dtype=float).ravel()
            if m.shape != (len(sensors), t.size):
                raise ValueError(f"run {r}: measured has shape {m.shape}; expected ({len(sensors)}, {t.size})")
            B = np.zeros((t.size, K))
            for pos, load in axles:
                B += float(load) * _hat_matrix(np.asarray(pos, dtype=float).ravel(), x)
            Bs.append(B[:, free])
            Ms.append(m.T)
        B = np.concatenate(Bs)
        if not np.any(B):
            raise ValueError(f"lane y = {lanes[k]:g} m: no axle is ever on the nodes' span during the runs")
        DtD = D.T @ D
        base = np.trace(B.T @ B) / np.trace(DtD)
        grid = np.array([smoothing]) if smoothing is not None else np.logspace(-6, 6, 49)
        out[k][:, free], lams[k] = _smoothed_lines(Bs, Ms, DtD, base, grid)
    return InfluenceLines(sensors, np.array(lanes), x, out, lams)


def _smoothed_lines(Bs, Ms, DtD, base, grid):
    """Ordinates (S, K_free) and the chosen weight (S,) of each channel's line: for each weight of
    the grid the regularised normal equations; the weight minimising the leave-one-run-out
    prediction error (with two or more runs: the dynamic ripple of one run, at another speed,
    falls elsewhere in x, so fitting it is penalised) or else GCV."""
    B, M = np.concatenate(Bs), np.concatenate(Ms)
    BtB, BtM = B.T @ B, B.T @ M
    S, n = M.shape[1], B.shape[0]
    parts = [(b.T @ b, b.T @ m, b, m) for b, m in zip(Bs, Ms)]
    scores = np.zeros((grid.size, S))
    for g, lam in enumerate(grid):
        A = BtB + lam * base * DtD
        if len(parts) >= 2 and grid.size > 1:
            for btb, btm, b, m in parts:          # fit without this run, predict it
                c = np.linalg.solve(A - btb, BtM - btm)
                scores[g] += np.sum((m - b @ c) ** 2, axis=0)
        elif grid.size > 1:
            c = np.linalg.solve(A, BtM)
            dof = n - np.trace(np.linalg.solve(A, BtB))
            scores[g] = n * np.sum((M - B @ c) ** 2, axis=0) / max(dof, 1.0) ** 2
    best = np.argmin(scores, axis=0)
    lines = np.zeros((S, B.shape[1]))
    for s in range(S):
        lines[s] = np.linalg.solve(BtB + grid[best[s]] * base * DtD, BtM[:, s])
    return lines, grid[best]


def _hat_matrix(pos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(T, K): the piecewise-linear interpolation weights of the nodes x at positions pos (zero
    outside [x_0, x_K-1])."""
    T, K = pos.size, x.size
    W = np.zeros((T, K))
    on = (pos >= x[0]) & (pos <= x[-1])
    j = np.clip(np.searchsorted(x, pos[on], side="right") - 1, 0, K - 2)
    f = (pos[on] - x[j]) / (x[j + 1] - x[j])
    rows = np.flatnonzero(on)
    W[rows, j] = 1.0 - f
    W[rows, j + 1] = f
    return W
