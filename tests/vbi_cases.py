"""Crossing cases shared by tests/test_reference_solver.py and benchmarks/bench_accuracy.py.

Each case is plain data (bridge, vehicles, road, sensors) turned into two independent
computations from the same numbers: a vbident ``Crossing`` and the reference solver of
tests/reference_vbi.py (its own beam and vehicle matrices; the plate is an input shared by
both). The road is an input too: vbident's ``iso8608_road`` output, seeded.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from tests import reference_vbi as rv
from vbident import BeamBridge, Crossing, Sensor, Vehicle, iso8608_road
from vbident.road import roughness_of_class

# ------------------------------------------------------------------ vehicles (SI units)
HALF_CAR = dict(body_mass=10000.0, pitch_inertia=20000.0, axle_mass_front=1000.0, axle_mass_rear=1000.0,
                k_susp_front=1e6, k_susp_rear=1e6, c_susp_front=1e4, c_susp_rear=1e4,
                k_tyre_front=1e6, k_tyre_rear=1e6, c_tyre_front=1e4, c_tyre_rear=1e4,
                a_front=2.0, a_rear=2.0)
"""The half car of docs/vehicles.md (its 'Check')."""

PAPER_TRUCK = dict(body_mass=24808.0, pitch_inertia=172160.0, roll_inertia=31496.0, wheel_mass=725.4,
                   k_susp_front=727812.0, k_susp_rear=1969034.0, c_susp_front=2189.6, c_susp_rear=7181.8,
                   k_tyre_front=1972900.0, k_tyre_rear=4735000.0, c_tyre_front=0.0, c_tyre_rear=0.0,
                   a_front=4.5562, a_rear=1.6938, half_track=0.915)
"""The paper's two-axle truck (Section 4.6; a_front, a_rear and half_track from docs/vehicles.md),
every value given explicitly so that no default of either code enters."""

# ------------------------------------------------------------------ bridges
YANG_YAU = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0, bottom_fibre=0.5)
"""src/vbident/examples/yang_yau.toml: f1 = 4.78 Hz."""

SLAB_BEAM = dict(length=12.0, youngs_modulus=210e9, second_moment=8.0 * 0.3**3 / 12, mass_per_length=2300.0 * 8.0 * 0.3,
                 bottom_fibre=0.15)
"""The paper's 12 m x 8 m x 0.3 m slab (E = 210 GPa as printed, density 2300 kg/m^3) as an
Euler beam: EI = E b h^3 / 12, m = rho b h; f1 = 9.03 Hz, the REFERENCES.md beam estimate
2.8545 Hz x sqrt(10); the 5th mode 226 Hz."""

BEAM_30 = dict(length=30.0, youngs_modulus=3.5e10, second_moment=2.5, mass_per_length=20000.0, bottom_fibre=0.8)
"""REFERENCES.md's 30 m beam: omega_1 = 22.9375 rad/s (f1 = 3.65 Hz)."""

BEAM_20 = dict(length=20.0, youngs_modulus=2.1e11, second_moment=0.02, mass_per_length=2000.0, bottom_fibre=0.3)
"""REFERENCES.md's Fryba beam: f1 = 5.69 Hz."""

BEAM_40 = dict(length=40.0, youngs_modulus=3.5e10, second_moment=1.15, mass_per_length=12000.0, bottom_fibre=0.9)
"""A 40 m span with f1 = 1.80 Hz (20 modes reach 720 Hz)."""

PLATE = dict(length=12.0, width=8.0, thickness=0.3, youngs_modulus=21e9, density=2300.0, poisson_ratio=0.15)
"""The paper's slab as a Navier plate (all four edges simply supported), concrete E = 21 GPa:
f_11 = 9.38 Hz; 50 modes reach 321 Hz."""


ROAD_HARMONICS = 200
"""Bands of the test roads: the full 0.01-4 cycle/m range (wavelengths 100 m to 0.25 m) with a
0.02 cycle/m resolution (the profile repeats every 50 m, longer than any case's path). The
reference sums the cosines exactly in every right-hand side, so fewer bands than vbident's
default 1000 keep it fast; the road is an input shared by both computations."""


@dataclass(frozen=True)
class VehicleSpec:
    model: str
    params: dict
    speed: float
    x0: float = 0.0
    y: float = 0.0


@dataclass(frozen=True)
class Case:
    """A crossing: ``bridge`` = ("beam" | "plate", parameters, modes, damping ratio); ``road`` =
    None (smooth) or (ISO 8608 class letter, seed), synthesised with ``ROAD_HARMONICS`` bands
    between vbident's default cut-offs 0.01 and 4 cycle/m; ``sensors`` = (name, kind, x, y)."""

    name: str
    bridge: tuple
    vehicles: tuple
    sensors: tuple
    road: tuple | None = None
    note: str = ""
    _cache: dict = field(default_factory=dict, repr=False, compare=False, hash=False)

    # ---- inputs
    def road_object(self):
        if self.road is None:
            return None
        cls, seed = self.road
        return iso8608_road(roughness_of_class(cls), seed=seed, harmonics=ROAD_HARMONICS)

    def plate(self):
        kind, params, modes, zeta = self.bridge
        return rv.NavierPlate(**params, modes=modes, damping_ratio=zeta)

    def vbident_bridge(self):
        kind, params, modes, zeta = self.bridge
        if kind == "beam":
            return BeamBridge(**params, modes=modes, damping_ratio=zeta)
        return self.plate()

    def reference_bridge(self):
        kind, params, modes, zeta = self.bridge
        if kind == "beam":
            return rv.AnalyticBeam(**params, modes=modes, damping_ratio=zeta)
        return self.plate()

    def with_modes(self, modes: int, name: str | None = None) -> "Case":
        kind, params, _, zeta = self.bridge
        return replace(self, name=name or f"{self.name}@{modes}", bridge=(kind, params, modes, zeta), _cache={})

    # ---- the two computations
    def crossing(self, **kw) -> Crossing:
        """vbident's Crossing at dt = 1 ms; no integrator or substeps unless given in ``kw``."""
        road = self.road_object()
        vehicles = [Vehicle(v.model, dict(v.params), speed=v.speed, x0=v.x0, y=v.y) for v in self.vehicles]
        sensors = [Sensor(n, k, x, y) for n, k, x, y in self.sensors]
        return Crossing(self.vbident_bridge(), vehicles, sensors, road, dt=0.001, **kw)

    def times(self) -> np.ndarray:
        return self.crossing().time

    def reference(self, **kw) -> rv.RefResult:
        """The reference solution at vbident's output times (cached per keyword set)."""
        key = tuple(sorted(kw.items()))
        if key not in self._cache:
            vehicles = [rv.vehicle(v.model, v.params, speed=v.speed, x0=v.x0, y=v.y) for v in self.vehicles]
            stations = [rv.Station(n, k, x, y) for n, k, x, y in self.sensors]
            self._cache[key] = rv.solve(self.reference_bridge(), vehicles, self.times(), self.road_object(),
                                        stations, **kw)
        return self._cache[key]


def _three(prefix, x, y=0.0):
    return ((f"{prefix}_d", "displacement", x, y), (f"{prefix}_a", "acceleration", x, y), (f"{prefix}_e", "strain", x, y))


# ------------------------------------------------------------------ the issue's cases
ISSUE_CASES = (
    Case("yang_yau", ("beam", YANG_YAU, 8, 0.0),
         (VehicleSpec("sdof", dict(mass=5750.0, stiffness=1.595e6, damping=0.0), speed=27.78),),
         _three("mid", 12.5) + _three("q", 6.25),
         note="issue: Newmark midspan acceleration 19 %"),
    Case("paper_slab_beam", ("beam", SLAB_BEAM, 5, 0.0),
         (VehicleSpec("sdof", dict(mass=5000.0, stiffness=1e6, damping=0.0), speed=10.0),),
         _three("x5", 5.0),
         note="issue: Newmark at x = 5 m: acceleration 46 %, displacement 0.07 %, strain 0.28 %"),
    Case("half_car_30m", ("beam", BEAM_30, 12, 0.01),
         (VehicleSpec("half_car", HALF_CAR, speed=20.0),),
         _three("mid", 15.0) + _three("x10", 10.0),
         note="issue: Newmark midspan acceleration 8.2 %"),
)

# ------------------------------------------------------------------ further cases
TEST_CASES = (
    Case("sdof_damped_rough", ("beam", BEAM_20, 10, 0.02),
         (VehicleSpec("sdof", dict(mass=8000.0, stiffness=2e6, damping=2e4), speed=25.0),),
         _three("mid", 10.0) + _three("x7", 7.0), road=("B", 11),
         note="SDOF with damping, 2 % bridge damping, class B road"),
    Case("quarter_car_approach", ("beam", BEAM_40, 20, 0.01),
         (VehicleSpec("quarter_car", dict(sprung_mass=4000.0, unsprung_mass=500.0, k_susp=4e5, c_susp=8e3,
                                          k_tyre=2e6, c_tyre=2e3), speed=25.0, x0=-8.0),),
         _three("mid", 20.0) + _three("x13", 13.0), road=("C", 5),
         note="starts 8 m before the bridge on a class C road; 20 modes"),
    Case("liftoff", ("beam", BEAM_20, 8, 0.02),
         (VehicleSpec("quarter_car", dict(sprung_mass=600.0, unsprung_mass=60.0, k_susp=4e4, c_susp=2400.0,
                                          k_tyre=1.5e6, c_tyre=300.0), speed=30.0, x0=-10.0),),
         _three("mid", 10.0) + _three("x6", 6.0), road=("B", 5),
         note="a light stiff quarter car at 30 m/s on class B: its wheel leaves the road on the bridge"),
    Case("convoy", ("beam", BEAM_30, 10, 0.02),
         (VehicleSpec("half_car", HALF_CAR, speed=20.0),
          VehicleSpec("sdof", dict(mass=6000.0, stiffness=1.5e6, damping=6e3), speed=20.0, x0=-8.0)),
         _three("mid", 15.0) + _three("x21", 21.0), road=("B", 4),
         note="half car followed 8 m behind by an SDOF vehicle, class B road"),
    Case("truck_plate", ("plate", PLATE, 50, 0.02),
         (VehicleSpec("two_axle_3d", PAPER_TRUCK, speed=15.0, x0=-2.0, y=2.5),),
         _three("c", 6.0, 4.0) + _three("s1", 3.2, 2.0) + _three("s2", 8.0, 6.0), road=("B", 1),
         note="the paper's 3D truck off-centre (y = 2.5 m) on a 50-mode plate, class B road"),
)

ALL_CASES = ISSUE_CASES + TEST_CASES
CASES = {c.name: c for c in ALL_CASES}
