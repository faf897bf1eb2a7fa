"""The integrators side by side in one run: throughput of ``exact`` (the default), ``newmark``
and ``rk4`` on the benchmark's cases (prints a table; not a test).

Cases: SDOF and the paper's two-axle truck on a simply supported beam (Yang & Yau section,
2 % damping), 10 and 50 modes, 1 s at dt = 1 ms, batches of 1 and 200 parameter sets; three
sensors (displacement, acceleration, strain); smooth road, and the SDOF on an ISO class C road
at 25 m/s (``sdof/C``), where the exact integrator takes its automatic substeps. The
integrators are timed in turn, repeat by repeat, so a load on the machine hits them alike; the
best of the repeats is reported.

    python benchmarks/bench_integrators.py [--repeat N]
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from vbident import BeamBridge, Crossing, Sensor, Vehicle, iso8608_road
from vbident.road import roughness_of_class

YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)
SENSORS = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 12.5), Sensor("e", "strain", 12.5)]
INTEGRATORS = ("exact", "newmark", "rk4")


def case(vehicle: str, modes: int, batch: int, integrator: str):
    bridge = BeamBridge(**YY, modes=modes, damping_ratio=0.02, bottom_fibre=0.5)
    rng = np.random.default_rng(0)
    road = iso8608_road(roughness_of_class("C"), seed=1) if vehicle.endswith("/C") else None
    if vehicle.startswith("sdof"):
        car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=25.0)
        names = [(0, "mass"), (0, "stiffness"), (0, "damping")]
        values = np.column_stack([rng.uniform(2000, 20000, batch), rng.uniform(3e5, 3e6, batch),
                                  rng.uniform(50, 5000, batch)])
    else:
        car = Vehicle("two_axle_3d", {}, speed=25.0, x0=0.0, y=0.5)
        names = [(0, "body_mass"), (0, "k_susp_front"), (0, "k_tyre_rear")]
        values = np.column_stack([rng.uniform(15000, 35000, batch), rng.uniform(4e5, 1e6, batch),
                                  rng.uniform(3e6, 6e6, batch)])
    crossing = Crossing(bridge, [car], SENSORS, road, dt=1e-3, duration=1.0, integrator=integrator)
    return crossing, names, values


def main() -> None:
    import numba
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 3
    print(f"# integrators side by side, {os.cpu_count()} cores, numba {numba.__version__}, "
          f"{numba.config.NUMBA_NUM_THREADS} threads, best of {repeat}")
    print("| vehicle | modes | batch | " + " | ".join(f"{i} sims/s (substeps)" for i in INTEGRATORS)
          + " | exact / newmark |")
    print("|---|---|---|" + "---|" * (len(INTEGRATORS) + 1))
    for vehicle in ("sdof", "two_axle_3d", "sdof/C"):
        for modes in (10, 50):
            for batch in (1, 200):
                runs = {i: case(vehicle, modes, batch, i) for i in INTEGRATORS}
                best = {i: np.inf for i in INTEGRATORS}
                sub = {}
                for cr, names, values in runs.values():
                    cr.simulate(values[:1], names=names, record_states=False)        # compile / warm
                for _ in range(repeat):
                    for i, (cr, names, values) in runs.items():
                        t0 = time.perf_counter()
                        res = cr.simulate(values, names=names, record_states=False)
                        best[i] = min(best[i], time.perf_counter() - t0)
                        sub[i] = res.substeps
                rate = {i: batch / best[i] for i in INTEGRATORS}
                cells = " | ".join(f"{rate[i]:,.0f} ({sub[i]})" for i in INTEGRATORS)
                print(f"| {vehicle} | {modes} | {batch} | {cells} | {rate['exact'] / rate['newmark']:.2f} |",
                      flush=True)


if __name__ == "__main__":
    main()
