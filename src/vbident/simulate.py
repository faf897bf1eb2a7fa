"""The batched forward model: vehicles crossing a bridge, responses at sensors.

>>> from vbident import BeamBridge, Vehicle, Sensor, Crossing
>>> bridge = BeamBridge(length=25.0, youngs_modulus=2.87e9, second_moment=2.9,
...                     mass_per_length=2303.0, modes=10)
>>> car = Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 0.0}, speed=27.78)
>>> crossing = Crossing(bridge, [car], [Sensor("mid", "displacement", 12.5)], dt=0.001)
>>> result = crossing.simulate()                     # a batch of one
>>> round(float(-result.response("mid").min()), 5)   # peak midspan deflection (m)
0.00241

A batch varies any named parameter of any vehicle, including its speed, x0 and y:

>>> import numpy as np
>>> masses = np.linspace(4000.0, 8000.0, 200)[:, None]
>>> batch = crossing.simulate(masses, names=[(0, "mass")], record_states=False)
>>> batch.responses.shape                            # (batch, sensors, steps)
(200, 1, 901)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from vbident import budget, integrate
from vbident.bridge.modal import omega_of
from vbident.errors import InputError
from vbident.interaction import (ContactGeometry, Motion, contact_geometry, rk4_stable_step,
                                 stack_vehicles, static_equilibrium)
from vbident.road import SmoothRoad
from vbident.sensors import Sensor, sensor_shapes
from vbident.vehicles import KINEMATIC_PARAMETERS, Vehicle, breaks_sign

INTEGRATORS = ("exact", "newmark", "rk4")
QUASI_STATIC_ABOVE = np.pi
"""``exact`` integrator: modes with omega h above this are treated as quasi-static plus free
vibration (see :func:`vbident.integrate.modal_foh_coefficients`); np.inf: none."""
QUASI_STATIC_SPLIT = True
"""``exact`` integrator: move the quasi-static modes' work out of the kernel's time loop when a
batch shares its geometry and those modes start at rest (:func:`vbident.integrate.quasi_static_split`;
the same numbers to round-off, fewer operations). False: every mode in the loop."""
ROAD_PHASE_PER_STEP = 0.15
"""``exact`` integrator, default substeps when an acceleration is measured: enough internal
steps that the road's shortest wavelength under the fastest wheel advances by at most this
phase (rad) per step, 2 pi n_max V_max h <= 0.15 (the contact forces are held linear over a
step: their error is second order in that phase, and it is the acceleration that carries the
road's high-frequency content; displacement and strain are within 0.05 % with one step)."""
GEOMETRY_CACHE = 4
MAX_DAMPING_RATIO = 1e6
"""Largest modal damping ratio a Crossing takes: the exact step's coefficients agree with the
Van Loan exponential to 2e-11 at 1e6 and lose their digits from about 1e12 (tests)."""
"""Contact geometries (shapes and road under every wheel) a Crossing keeps for reuse."""


def _whole(ratio: float) -> int:
    """The substeps a step ratio asks for: ceil(ratio), at least 1; a ratio beyond any budget
    (inf, from a zero stable step) stays a finite integer that the budget then refuses."""
    ratio = float(ratio)
    if not ratio < 1e18:
        return 10**18
    return max(1, int(np.ceil(ratio - 1e-9)))


def time_to_leave(vehicle: Vehicle, x_end: float) -> float:
    """Time (s) at which the rearmost wheel of ``vehicle`` reaches ``x_end`` (the bridge's end):
    np.inf when it stops (or its speed profile ends) before. The one rule for a crossing's
    default duration and the scenario's checks."""
    target = x_end - vehicle.wheel_offsets()[0].min()
    return Motion(vehicle.x0, vehicle.speed, vehicle.acceleration, vehicle.speed_profile).time_to_reach(target)


def _kinematic_rows(vehicles, per, veh) -> np.ndarray:
    """The packed kinematic rows (B, 4 n_vehicles + 2 nc): ``KINEMATIC_PARAMETERS`` of every
    vehicle in turn, then each wheel's dx, then each wheel's dy (the layout :meth:`Crossing._kinematics`
    reads)."""
    return np.concatenate([np.stack([per[i][n] for n in KINEMATIC_PARAMETERS], axis=1)
                           for i in range(len(vehicles))] + [veh.dx, veh.dy], axis=1)


@dataclass(frozen=True)
class SimulationResult:
    """Responses of a batch of simulations.

    Attributes
    ----------
    time : (T,) output times (s), ``t = k dt``.
    sensor_names : names of the S sensors, in the order of axis 1 of ``responses``.
    responses : (B, S, T) sensor readings, indexed by batch member, sensor, time (SI units).
    contact_labels : names of the nc wheels (``"<vehicle>.<wheel>"``).
    contact_forces : (B, nc, T) tyre forces, compressive positive (N); 0 while a wheel is airborne.
    dof_labels : names of the nv vehicle DOFs (``"<vehicle>.<dof>"``).
    vehicle_displacements, vehicle_accelerations : (B, nv, T) or None (``record_states=False``);
        measured from the unloaded spring position, positive up.
    parameter_names : ((vehicle, name), ...) of the columns of ``parameter_values``.
    parameter_values : (B, P) the parameter sets simulated.
    substeps : internal steps per output step.
    """

    time: np.ndarray
    sensor_names: tuple[str, ...]
    responses: np.ndarray
    contact_labels: tuple[str, ...]
    contact_forces: np.ndarray
    dof_labels: tuple[str, ...]
    vehicle_displacements: np.ndarray | None
    vehicle_accelerations: np.ndarray | None
    parameter_names: tuple[tuple[int, str], ...]
    parameter_values: np.ndarray
    substeps: int

    def response(self, name: str, member: int = 0) -> np.ndarray:
        """Time history (T,) of sensor ``name`` for batch member ``member``."""
        try:
            s = self.sensor_names.index(name)
        except ValueError:
            raise KeyError(f"no sensor {name!r} (sensors: {', '.join(self.sensor_names)})") from None
        return self.responses[member, s]


class Crossing:
    """Vehicles crossing a bridge: the coupled model of Eq. 18-25, ready to simulate batches.

    Parameters
    ----------
    bridge : a :class:`~vbident.bridge.modal.Bridge` (beam or modal).
    vehicles : the vehicles, with nominal parameters.
    sensors : stations whose responses are returned.
    road : road profile (default smooth).
    dt : output sample interval (s).
    duration : simulated time (s); default until the last wheel has left the bridge.
    integrator : ``"exact"`` (default; every mode and the vehicles advanced exactly under
        contact forces held linear over a step, see docs/model.md), ``"newmark"`` (average
        acceleration, unconditionally stable) or ``"rk4"`` (the paper's; internal step chosen for
        stability).
    substeps : internal steps per output step; default: for ``exact`` with an acceleration
        sensor, enough that the road's shortest wavelength advances at most
        ``ROAD_PHASE_PER_STEP`` rad per step (else 1), 1 for Newmark, the smallest stable
        number for RK4.
    quasi_static_above : ``exact`` only: modes with omega h above this are quasi-static plus
        free vibration (default pi, the step's Nyquist rate; ``np.inf``: none).
    limits : the work budget (:class:`vbident.budget.Limits`; default :func:`vbident.budget.current`):
        a crossing whose one simulation would exceed it is refused here, before any array is
        built, and every :meth:`simulate` checks its batch again (:class:`~vbident.errors.BudgetError`).
    """

    def __init__(self, bridge, vehicles: Sequence[Vehicle], sensors: Sequence[Sensor], road=None, *,
                 dt: float, duration: float | None = None, integrator: str = "exact",
                 substeps: int | None = None, quasi_static_above: float = QUASI_STATIC_ABOVE,
                 limits: budget.Limits | None = None):
        if not vehicles:
            raise InputError("at least one vehicle is needed")
        if not (np.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be > 0, got {dt!r}")
        if integrator not in INTEGRATORS:
            raise InputError(f"integrator {integrator!r} is not one of {', '.join(INTEGRATORS)}")
        if substeps is not None and int(substeps) < 1:
            raise InputError(f"substeps must be >= 1, got {substeps!r}")
        self.bridge = bridge
        self.vehicles = tuple(vehicles)
        self.sensors = tuple(sensors)
        self.road = road if road is not None else SmoothRoad()
        self.dt = float(dt)
        self.integrator = integrator
        self.substeps = None if substeps is None else int(substeps)
        self.quasi_static_above = float(quasi_static_above)
        if duration is None:
            duration = self.default_duration()
        if not (np.isfinite(duration) and duration > 0):
            raise InputError(f"duration must be > 0, got {duration!r} (do the vehicles reach the bridge?)")
        self.duration = float(duration)
        self.limits = limits if limits is not None else budget.current()
        self.n_out = int(round(self.duration / self.dt)) + 1
        self.check_budget()                          # before any array of the crossing is built
        self.time = np.arange(self.n_out) * self.dt
        self.omega = omega_of(bridge)
        self.zeta = np.asarray(bridge.damping_ratios, dtype=float)
        bad = np.flatnonzero(~((self.zeta >= 0) & (self.zeta <= MAX_DAMPING_RATIO)))
        if bad.size:
            raise InputError(f"the bridge's damping ratio of mode {bad[0] + 1} is {float(self.zeta[bad[0]])!r}; "
                             f"allowed: 0 to {MAX_DAMPING_RATIO:g} (a real deck is damped a few per cent; beyond "
                             "that the exact step's coefficients lose their digits)")
        self.Ps, self.is_acc = sensor_shapes(bridge, list(self.sensors))
        self.contact_labels = tuple(f"{v.label or f'v{i}'}.{w}" for i, v in enumerate(self.vehicles)
                                    for w in v.definition.wheels)
        self.dof_labels = tuple(f"{v.label or f'v{i}'}.{d}" for i, v in enumerate(self.vehicles)
                                for d in v.definition.dofs)
        self._geometry_cache: dict = {}
        self._modal_steps: dict = {}
        self._derived: dict = {}
        self._v_max: dict = {}

    def check_budget(self, batch: int = 1, *, substeps: int | None = None, geometries: int = 1,
                     record_states: bool = True, substeps_from: str = "given") -> None:
        """Refuse (:class:`~vbident.errors.BudgetError`) a simulation of ``batch`` members that
        would exceed the crossing's limits (:func:`vbident.budget.check_simulation`): its internal
        steps, or the memory of its arrays. Arithmetic only: it allocates nothing. ``substeps``:
        the internal steps per output step (default: the crossing's, else 1); ``geometries``: the
        distinct kinematics in the batch; ``record_states``: the vehicle states are kept too;
        ``substeps_from``: where the substeps came from, for the message."""
        nc = sum(len(v.definition.wheels) for v in self.vehicles)
        nv = sum(len(v.definition.dofs) for v in self.vehicles)
        sub = substeps if substeps is not None else (self.substeps or 1)
        budget.check_simulation(modes=int(self.bridge.n_modes), samples=self.n_out, wheels=nc, dofs=nv,
                                sensors=len(self.sensors), substeps=int(sub), substeps_from=substeps_from,
                                batch=int(batch), geometries=int(geometries), rk4=self.integrator == "rk4",
                                record_states=record_states, limits=self.limits)

    # ------------------------------------------------------------------ parameters
    @property
    def parameter_names(self) -> tuple[tuple[int, str], ...]:
        """Every (vehicle index, parameter name) a batch may vary."""
        return tuple((i, n) for i, v in enumerate(self.vehicles) for n in v.parameter_names)

    def default_duration(self) -> float:
        """Time until the rearmost wheel of the last vehicle leaves the bridge."""
        times = []
        for i, v in enumerate(self.vehicles):
            t = time_to_leave(v, self.bridge.x_end)
            if not np.isfinite(t):
                raise InputError(f"vehicle {i} stops (or its speed profile ends) before it has left the "
                                 f"bridge: give a duration")
            times.append(t)
        return max(times)

    def _kinematics(self, rows: np.ndarray, nc: int, wheel_vehicle: np.ndarray,
                    dof_vehicle: np.ndarray, t: np.ndarray):
        """Wheel positions and speeds (G, T, nc), lateral positions (G, nc) and each DOF's
        vehicle acceleration (G, T, nv) for the G distinct kinematic rows
        [KINEMATIC_PARAMETERS per vehicle | dx per wheel | dy per wheel] (:func:`_kinematic_rows`)."""
        G, nv_ = rows.shape[0], len(self.vehicles)
        nk, col = len(KINEMATIC_PARAMETERS), {n: j for j, n in enumerate(KINEMATIC_PARAMETERS)}
        X = np.empty((G, t.size, nc))
        V = np.empty((G, t.size, nc))
        AX = np.empty((G, t.size, dof_vehicle.size))
        dx, dy = rows[:, nk * nv_:nk * nv_ + nc], rows[:, nk * nv_ + nc:]
        Y = rows[:, col["y"]:nk * nv_:nk][:, wheel_vehicle] + dy
        for g in range(G):
            for i, v in enumerate(self.vehicles):
                k = rows[g, nk * i:nk * i + nk]
                x, vel, a = Motion(k[col["x0"]], k[col["speed"]], k[col["acceleration"]], v.speed_profile).at(t)
                w = wheel_vehicle == i
                X[g][:, w] = x[:, None] + dx[g, w]
                V[g][:, w] = vel[:, None]
                AX[g][:, dof_vehicle == i] = np.broadcast_to(np.asarray(a, dtype=float), t.shape)[:, None]
        return X, V, Y, AX

    def _batch_params(self, values, names, B):
        """Per vehicle, a dict name -> (B,) array of every parameter."""
        per = [{n: np.full(B, v.value(n)) for n in v.parameter_names} for v in self.vehicles]
        if values is not None:
            valid = set(self.parameter_names)
            for c, key in enumerate(names):
                key = (int(key[0]), str(key[1]))
                if key not in valid:
                    raise InputError(f"unknown parameter {key}: vehicle {key[0]} has "
                                     f"{', '.join(self.vehicles[key[0]].parameter_names) if 0 <= key[0] < len(self.vehicles) else 'no such vehicle'}")
                per[key[0]][key[1]] = values[:, c].astype(float)
        return per

    def _vehicle_matrices(self, per):
        mats = []
        for v, p in zip(self.vehicles, per):
            phys = {n: p[n] for n in v.definition.parameters}
            mats.append(v.definition.assemble(phys))
        return stack_vehicles(mats)

    # ------------------------------------------------------------------ simulation
    def simulate(self, values=None, *, names: Sequence[tuple[int, str]] | None = None,
                 record_states: bool = True, strict: bool = True,
                 sensors: Sequence[str] | None = None) -> SimulationResult:
        """Simulate a batch of crossings that differ in some vehicle parameters.

        Parameters
        ----------
        values : array_like, shape (B, P), optional
            For each batch member, the values of the parameters named in ``names``; the other
            parameters keep their nominal values. None: the nominal vehicles (a batch of one).
        names : sequence of (int, str), optional
            ``[(vehicle index, parameter name), ...]``, one per column of ``values``; kinematic
            names (speed, x0, y, acceleration) are allowed.
        record_states : bool, default True
            Also return the vehicles' DOF displacements and accelerations.
        strict : bool, default True
            A member whose static equilibrium has a wheel pulled off the road (possible for a
            statically indeterminate tandem with extreme parameters) is an error; with
            ``strict=False`` its responses are NaN instead (an optimiser then discards it).
        sensors : sequence of str, optional
            Names of the crossing's sensors to compute, in this order (an identification's
            measured channels: the kernel reads no other sensor at each step); None: all. The
            rows are those of the full run (the time step and substeps are chosen from all
            the crossing's sensors either way).

        Returns
        -------
        SimulationResult
            ``responses`` (B, S, T) at the sensors, ``contact_forces`` (B, nc, T) (compressive
            positive), the vehicle states when recorded, the time base and the labels.
        """
        if values is None:
            names = ()
            values_arr = np.zeros((1, 0))
        else:
            values_arr = np.atleast_2d(np.asarray(values, dtype=float))
            if names is None or values_arr.shape[1] != len(names):
                raise InputError(f"values has {values_arr.shape[1]} columns but names has "
                                 f"{0 if names is None else len(names)} entries")
            if not np.all(np.isfinite(values_arr)):
                raise InputError("parameter values must be finite")
        B = values_arr.shape[0]
        chosen, Ps, is_acc = self._chosen_sensors(sensors)
        per = self._batch_params(values_arr if names else None, names, B)
        for i, p in enumerate(per):
            model = self.vehicles[i].definition
            for n, arr in p.items():
                rule = model.sign_rule(n)
                if breaks_sign(rule, arr):
                    raise InputError(f"vehicle {i} parameter {n!r} must be {rule}")
        for i, v in enumerate(self.vehicles):
            if v.speed_profile is not None and any(int(k[0]) == i and k[1] in ("speed", "acceleration")
                                                   for k in names):
                raise InputError(f"vehicle {i} follows a speed profile: its speed and acceleration "
                                 "cannot be varied")
        veh = self._vehicle_matrices(per)
        nc = veh.A.shape[1]
        nv = veh.M.shape[1]

        # distinct kinematics -> one geometry each
        kin = _kinematic_rows(self.vehicles, per, veh)
        if np.all(kin == kin[:1]):                      # one geometry (an identification of
            uniq, gidx = kin[:1], np.zeros(B, dtype=np.int64)   # mechanical parameters): no sort
        else:
            uniq, gidx = np.unique(kin, axis=0, return_inverse=True)
            gidx = np.ascontiguousarray(gidx.ravel(), dtype=np.int64)
        wv, dv = veh.wheel_vehicle, veh.dof_vehicle
        G = uniq.shape[0]
        self.check_budget(B, geometries=G, record_states=record_states)

        def geometry_on(t):
            # the geometry depends only on the kinematics: identification calls this again and
            # again with the same rows, so the last few are kept (bounded: GEOMETRY_CACHE entries)
            key = (uniq.tobytes(), uniq.shape, t.size, float(t[-1]) if t.size else 0.0)
            if key not in self._geometry_cache:
                X, V, Y, AX = self._kinematics(uniq, nc, wv, dv, t)
                if len(self._geometry_cache) >= GEOMETRY_CACHE:
                    self._geometry_cache.pop(next(iter(self._geometry_cache)))
                self._geometry_cache[key] = (contact_geometry(self.bridge, self.road, X, V, Y),
                                             np.ascontiguousarray(AX))
            return self._geometry_cache[key]

        substeps = self.substeps
        if self.integrator == "rk4" and substeps is None:
            h = rk4_stable_step(self.omega, self.zeta, veh, geometry_on(self.time)[0])
            substeps = _whole(self.dt / h)
        if self.integrator == "exact" and substeps is None and bool(np.any(self.is_acc)):
            n_road = float(self.road.bandwidth)
            if n_road > 0:
                key = (uniq.tobytes(), uniq.shape)
                if key not in self._v_max:             # the fastest wheel's speed, per kinematics
                    if len(self._v_max) >= GEOMETRY_CACHE:
                        self._v_max.pop(next(iter(self._v_max)))
                    self._v_max[key] = float(np.abs(self._kinematics(uniq, nc, wv, dv, self.time)[1]).max())
                substeps = _whole(2 * np.pi * n_road * self._v_max[key] * self.dt / ROAD_PHASE_PER_STEP)
        if substeps is not None and substeps != self.substeps:     # chosen here: check it first
            self.check_budget(B, substeps=substeps, geometries=G, record_states=record_states,
                              substeps_from=f"chosen by {self.integrator}"
                              + (" for stability" if self.integrator == "rk4" else " for the road's bandwidth"))
        substeps = substeps or 1
        h = self.dt / substeps
        n_int = (self.n_out - 1) * substeps
        per_step = 2 if self.integrator == "rk4" else 1
        t_geo = np.arange(n_int * per_step + 1) * (h / per_step)
        geo, axd = geometry_on(t_geo)

        # static equilibrium at t = 0 and the initial accelerations
        N0, dN0 = geo.N[gidx, 0], geo.dN[gidx, 0]
        r0, rd0, V0 = geo.r[gidx, 0], geo.rdot[gidx, 0], geo.V[gidx, 0]
        load0 = veh.pitch_load * axd[gidx, 0]
        xi0, u0, Fs = static_equilibrium(self.omega, veh, N0, r0, load0)
        invalid = np.any(Fs < 0, axis=1)
        if np.any(invalid) and strict:
            b, j = np.argwhere(Fs < 0)[0]
            raise InputError(f"wheel {self.contact_labels[j]} is not pressed onto the road in static "
                             f"equilibrium (force {Fs[b, j]:.4g} N): check the vehicle's parameters")
        F0 = Fs + veh.c * (V0 * np.einsum("bjm,bm->bj", dN0, xi0) + rd0)
        F0 = np.maximum(F0, 0.0)
        B_ = xi0.shape[0]
        xid0 = np.zeros_like(xi0)
        xidd0 = -(self.omega**2) * xi0 - np.einsum("bjm,bj->bm", N0, F0)
        v0 = np.zeros_like(u0)
        Minv = np.linalg.inv(veh.M)
        a0 = np.einsum("bvw,bw->bv", Minv,
                       veh.gravity + load0 + np.einsum("bjv,bj->bv", veh.A, F0)
                       - np.einsum("bvw,bw->bv", veh.K, u0))

        S = len(chosen)
        resp = np.zeros((B_, S, self.n_out))
        forces = np.zeros((B_, nc, self.n_out))
        if record_states:
            ust = np.zeros((B_, nv, self.n_out))
            ast = np.zeros((B_, nv, self.n_out))
        else:
            ust = ast = np.zeros((1, 1, 1))
        c = np.ascontiguousarray
        if self.integrator == "exact":
            if self._modal_steps.get("h") != h:          # they depend on the bridge and h only
                self._modal_steps = {"h": h, "cb": integrate.modal_foh_coefficients(
                    self.omega, self.zeta, h, self.quasi_static_above)}
            cb = self._modal_steps["cb"]
            # the free part q = xi - e p of the quasi-static modes (e = 1 / omega^2 on those, else 0),
            # with p = -N^T F and its rate from the tyre law's rate (F' = -k Delta', Eq. 16)
            p0 = -np.einsum("bjm,bj->bm", N0, F0)
            Fd0 = np.where(F0 > 0, -veh.k * (-V0 * np.einsum("bjm,bm->bj", dN0, xi0) - rd0), 0.0)
            pd0 = -np.einsum("bjm,bj->bm", dN0, V0 * F0) - np.einsum("bjm,bj->bm", N0, Fd0)
            q0, qd0 = xi0 - cb[8] * p0, xid0 - cb[8] * pd0
            sizes = integrate.fixed_sizes(nv, veh.k.shape[1])
            # a truck that is its own mirror image runs in the coordinates where its propagator is
            # block diagonal (integrate.mirror_basis); the others, and every other size, as they are
            mirror, T, (M_, C_, K_, Minv_, g_, pl_, A_, u0_) = integrate.in_mirror_coordinates(
                sizes, veh.M, veh.C, veh.K, Minv, veh.gravity, veh.pitch_load, veh.A, u0, veh.k, veh.c)
            Phi, G0, G1 = integrate.vehicle_foh_matrices(M_, C_, K_, h)
            W = np.einsum("brv,bjv->brj", G1, A_)
            PW = Phi @ W + np.einsum("brv,bjv->brj", G0, A_)
            Gg = np.einsum("brv,bv->br", G0 + G1, g_)
            Zu = np.einsum("bjv,bvl->bjl", A_, W[:, :nv])
            Zv = np.einsum("bjv,bvl->bjl", A_, W[:, nv:])
            accelerating = bool(np.any(veh.pitch_load != 0) and np.any(axd != 0))
            ev_step, ev_kx, ev_kv = self._kinks(geo, h, cb[8])
            pre = integrate.precomputes(B_, geo.N.shape[0], nv, veh.k.shape[1])
            dampers = bool(np.any(veh.c != 0))
            E1, E2, E3 = self._products(geo, h, cb, dampers) if pre else (np.zeros((1, 1, 1, 1)),) * 3
            split = (self._split(geo, h, cb, (ev_step, ev_kx, ev_kv), substeps, dampers, chosen, Ps, is_acc)
                     if pre else None)
            integrate.exact_kernel(
                (self.omega, self.zeta, cb),
                (geo.N, geo.dN, c(geo.V), geo.r, geo.rdot, gidx, ev_step, ev_kx, ev_kv, axd),
                (Phi, G0, G1, c(W), c(PW), c(Gg), c(Zu), c(Zv), c(Minv_), c(C_), c(K_),
                 c(g_), c(pl_), c(A_), c(veh.k), c(veh.c), mirror),
                (c(q0), c(qd0), c(u0_), v0, c(F0)),
                (Ps, is_acc),
                (substeps, n_int, accelerating, record_states),
                (pre, E1, E2, E3, split),
                *sizes,
                (resp, forces, ust, ast))
            if record_states and T is not None:        # back to the vehicle's own DOFs: u = T^T u'
                ust = np.einsum("bwv,bwt->bvt", T, ust)
                ast = np.einsum("bwv,bwt->bvt", T, ast)
        elif self.integrator == "newmark":
            Sinv = np.linalg.inv(veh.M + integrate.GAMMA * h * veh.C + integrate.BETA * h * h * veh.K)
            Z = np.einsum("bjv,bvw,blw->bjl", veh.A, Sinv, veh.A)
            with integrate.compiling(integrate.newmark_kernel, "newmark"):
                integrate.newmark_kernel(
                    (self.omega, self.zeta),
                    (geo.N, geo.dN, c(geo.V), geo.r, geo.rdot, gidx, axd),
                    (c(Sinv), c(veh.C), c(veh.K), c(veh.gravity), c(veh.pitch_load), c(veh.A), c(veh.k),
                     c(veh.c), c(Z)),
                    (c(xi0), xid0, c(xidd0), c(u0), v0, c(a0), c(F0)),
                    (Ps, is_acc),
                    (h, substeps, n_int, record_states),
                    (resp, forces, ust, ast))
        else:
            with integrate.compiling(integrate.rk4_kernel, "rk4"):
                integrate.rk4_kernel(
                    (self.omega, self.zeta),
                    (geo.N, geo.dN, c(geo.V), geo.r, geo.rdot, gidx, axd),
                    (c(Minv), c(veh.C), c(veh.K), c(veh.gravity), c(veh.pitch_load), c(veh.A), c(veh.k), c(veh.c)),
                    (c(xi0), xid0, c(u0), v0),
                    (Ps, is_acc),
                    (h, substeps, n_int, record_states),
                    (resp, forces, ust, ast))
        if np.any(invalid):
            resp[invalid] = np.nan
            forces[invalid] = np.nan
        return SimulationResult(
            time=self.time, sensor_names=tuple(s.name for s in chosen), responses=resp,
            contact_labels=self.contact_labels, contact_forces=forces, dof_labels=self.dof_labels,
            vehicle_displacements=ust if record_states else None,
            vehicle_accelerations=ast if record_states else None,
            parameter_names=tuple((int(a), str(b)) for a, b in names), parameter_values=values_arr,
            substeps=substeps)

    def _per_geometry(self, name: str, geo: ContactGeometry, key: tuple, compute):
        """What depends only on a contact geometry and ``key`` (the step, ...), kept beside the
        geometry cache (as many entries) so that an identification's repeated calls reuse it."""
        cache = self._derived.setdefault(name, [])
        for g, k, value in cache:
            if g is geo and k == key:
                return value
        value = compute()
        self._derived[name] = ([(geo, key, value)] + cache)[:GEOMETRY_CACHE]
        return value

    def _kinks(self, geo: ContactGeometry, h: float, e: np.ndarray):
        """:func:`vbident.integrate.kink_corrections` of a contact geometry and step."""
        return self._per_geometry("kinks", geo, (h,), lambda: integrate.kink_corrections(
            self.omega, self.zeta, h, e, geo.x, geo.V, geo.dN, self.bridge.x_start, self.bridge.x_end))

    def _products(self, geo: ContactGeometry, h: float, cb: np.ndarray, dampers: bool):
        """:func:`vbident.integrate.contact_products` of a contact geometry and step."""
        return self._per_geometry("products", geo, (h, dampers), lambda: integrate.contact_products(
            geo.N, geo.dN, cb[9], cb[10], dampers))

    def _split(self, geo: ContactGeometry, h: float, cb: np.ndarray, kinks: tuple, out_every: int,
               dampers: bool, chosen: tuple, Ps: np.ndarray, is_acc: np.ndarray):
        """:func:`vbident.integrate.quasi_static_split` of a contact geometry and step for the
        ``chosen`` sensors, whose rows are ``Ps, is_acc`` (None when no mode is quasi-static at
        this step, or ``QUASI_STATIC_SPLIT`` is off)."""
        if not QUASI_STATIC_SPLIT:
            return None
        key = (h, out_every, dampers, tuple(sensor.name for sensor in chosen))
        return self._per_geometry("split", geo, key, lambda: integrate.quasi_static_split(
            cb, geo.N, geo.dN, *kinks, Ps, is_acc, self.zeta, out_every, dampers))

    def _chosen_sensors(self, names: Sequence[str] | None):
        """The sensors ``simulate(sensors=names)`` computes (a single name may be given as a
        string), with their rows of ``Ps, is_acc``."""
        if names is None:
            return self.sensors, self.Ps, self.is_acc
        if isinstance(names, str):
            names = [names]
        known = [s.name for s in self.sensors]
        unknown = [n for n in names if n not in known]
        if unknown or not names:
            raise InputError(f"sensors: {unknown if unknown else 'an empty list'} is not a list of the "
                             f"crossing's sensors ({', '.join(known)})")
        rows = [known.index(n) for n in names]
        return (tuple(self.sensors[r] for r in rows), np.ascontiguousarray(self.Ps[rows]),
                np.ascontiguousarray(self.is_acc[rows]))

    def geometry(self) -> ContactGeometry:
        """Contact geometry of the nominal vehicles on the output grid (for inspection)."""
        per = self._batch_params(None, None, 1)
        veh = self._vehicle_matrices(per)
        kin = _kinematic_rows(self.vehicles, per, veh)
        X, V, Y, _ = self._kinematics(kin, veh.A.shape[1], veh.wheel_vehicle, veh.dof_vehicle, self.time)
        return contact_geometry(self.bridge, self.road, X, V, Y)
