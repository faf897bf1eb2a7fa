"""Identification errors on data vbident did not compute, per integrator (prints a table; not a
test).

The "measured" responses come from the independent DOP853 solver tests/reference_vbi.py at
vbident's 1 ms output times; vbident identifies with dt = 1 ms, the integrator given (with its
default substeps) and the documented optimiser defaults (``Settings()``; the half car with
``restarts = 3``, as its test), bounds 0.1x-10x, initial one third of the truth. The cases are those of tests/test_identify_independent.py:

* ``issue``: the issue's table. The paper's SDOF (M, K, C) on the 12 m slab as a 5-mode beam,
  smooth road, station x = 5 m, from the displacement and from the acceleration; the half car of
  docs/vehicles.md on the 30 m beam (12 modes, 1 %), smooth road, six parameters from midspan
  acceleration + displacement. The issue measured, with the old Newmark default: SDOF from
  displacement K 6.7 %, C 3.8 % off; from acceleration M 10.8 %, K 18.9 %, C 90 %; half car
  pitch inertia 750 %, tyre stiffnesses 300-500 %, suspension 2-5 %.
* ``test``: the tests' cases. The SDOF with 10 modes on a class B road at x = 6 m (displacement,
  acceleration, strain), the half car on a class B road, and the 3D truck on the Navier plate
  from the S5 acceleration: nine parameters on the 0.01-2.83 cycle/m road (the test), the same
  on the 0.01-4 cycle/m road, and all ten.

Columns: the normalised RMS misfit of vbident's own simulation of the true vehicle against the
reference in each channel used (what the identification has to live with), the identification
error (Eq. 28, %) of every parameter, simulations and seconds.

    python benchmarks/bench_identify_independent.py [--integrator NAME ...] [--cases issue|test|all]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))     # the repository's tests package

from tests import test_identify_independent as ti  # noqa: E402
from tests import vbi_cases as vc  # noqa: E402
from vbident.identify import Settings, identify  # noqa: E402
from vbident.simulate import INTEGRATORS  # noqa: E402
from vbident.studies.paper import TRUCK_PARAMS  # noqa: E402

SHORT = {"mass": "M", "stiffness": "K", "damping": "C", "body_mass": "m_b", "pitch_inertia": "I_p",
         "roll_inertia": "I_r", "wheel_mass": "m_w", "k_susp_front": "ks_f", "k_susp_rear": "ks_r",
         "c_susp_front": "cs_f", "c_susp_rear": "cs_r", "k_tyre_front": "kt_f", "k_tyre_rear": "kt_r"}


DATA = {
    "SDOF 5 modes, smooth": lambda: ti.sdof_case("issue_5_modes_smooth"),
    "half car, smooth": lambda: ti.half_car_case(None),
    "SDOF 10 modes, class B": lambda: ti.sdof_case("paper_10_modes_class_b"),
    "half car, class B": lambda: ti.half_car_case(ti.class_b_road()),
    "truck, road to 2.83 c/m": lambda: ti.truck_case(2.83),
    "truck, road to 4 c/m": lambda: ti.truck_case(4.0),
}
"""Independent data (crossing, measured) of each case, computed once."""


HALF_CAR_SETTINGS = Settings(restarts=3)
"""As the half-car test: restarts until the best basin is found twice (docs/identification.md)."""


def cases(which: str):
    """(label, data, true values, unknowns, sensors[, settings]) per row; default Settings()."""
    out = []
    if which in ("issue", "all"):
        out += [("SDOF 5 modes smooth, displacement", "SDOF 5 modes, smooth", ti.SDOF, tuple(ti.SDOF),
                 ("displacement",)),
                ("SDOF 5 modes smooth, acceleration", "SDOF 5 modes, smooth", ti.SDOF, tuple(ti.SDOF),
                 ("acceleration",)),
                ("half car smooth, acc + disp", "half car, smooth", vc.HALF_CAR, ti.HALF_CAR_UNKNOWNS,
                 ti.HALF_CAR_SENSORS, HALF_CAR_SETTINGS)]
    if which in ("test", "all"):
        out += [(f"SDOF 10 modes class B, {ch}", "SDOF 10 modes, class B", ti.SDOF, tuple(ti.SDOF), (ch,))
                for ch in ti.CHANNELS]
        out += [("half car class B, acc + disp", "half car, class B", vc.HALF_CAR, ti.HALF_CAR_UNKNOWNS,
                 ti.HALF_CAR_SENSORS, HALF_CAR_SETTINGS),
                ("truck 9 param., road to 2.83 c/m", "truck, road to 2.83 c/m", vc.PAPER_TRUCK, ti.TRUCK_NINE,
                 ("S5_a",)),
                ("truck 9 param., road to 4 c/m", "truck, road to 4 c/m", vc.PAPER_TRUCK, ti.TRUCK_NINE,
                 ("S5_a",)),
                ("truck 10 param., road to 2.83 c/m", "truck, road to 2.83 c/m", vc.PAPER_TRUCK,
                 tuple(TRUCK_PARAMS), ("S5_a",))]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--integrator", action="append", choices=INTEGRATORS,
                    help="integrator(s) of the identifying model (default: newmark, then exact, the default)")
    ap.add_argument("--cases", choices=("issue", "test", "all"), default="issue")
    args = ap.parse_args()
    integrators = args.integrator or ["newmark", "exact"]
    data: dict = {}
    print("# identification errors (%) on independent data (tests/reference_vbi.py), dt = 1 ms, Settings()")
    print("# (half car: restarts = 3);")
    print("# sub: internal steps per 1 ms (the integrator's default); misfit: worst normalised RMS")
    print("# difference between vbident's simulation of the true vehicle and the data, channels used")
    print(f"{'case':36s} {'integrator':10s} {'sub':>3s} {'misfit':>9s}  errors (%)")
    for label, key, true, unknowns, sensors, *settings in cases(args.cases):
        settings = settings[0] if settings else Settings()
        if key not in data:
            t0 = time.perf_counter()
            data[key] = DATA[key]()
            print(f"# reference solution, {key}: {time.perf_counter() - t0:.1f} s")
        crossing, measured = data[key]
        names = [s.name for s in crossing.sensors]
        rows = [names.index(s) for s in sensors]
        for integrator in integrators:
            model = ti.with_integrator(crossing, integrator)
            misfit = ti.own_misfit(model, measured)[rows]
            substeps = model.simulate().substeps
            t0 = time.perf_counter()
            res = identify(model, ti.paper_parameters(true, unknowns), list(sensors), measured[rows], settings)
            seconds = time.perf_counter() - t0
            err = "  ".join(f"{SHORT.get(p.name, p.name)} {p.error_pct:.3g}" for p in res.parameters)
            print(f"{label:36s} {integrator:10s} {substeps:3d} {max(misfit):9.2e}  {err}   "
                  f"[{res.evaluations} sim., {len(res.starts)} start(s), {seconds:.1f} s]", flush=True)


if __name__ == "__main__":
    main()
