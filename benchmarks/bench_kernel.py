"""The exact kernel before and after the precomputed contact products, in one run (prints a
table; not a test).

Issue 16's cases: batch 200, 50 beam modes (Yang & Yau section, 2 % damping), 1 s at 1 ms,
three sensors; the SDOF and the paper's two-axle truck on a smooth road, and the truck with
tyre dampers (the E2, E3 sums). "before" sums the condensation's modal products per batch
member inside the kernel (``PRECOMPUTE_PER_MEMBER`` set out of reach), "after" takes them
precomputed per geometry and step (``vbident.integrate.contact_products``). The two variants
are timed in turn, repeat by repeat, on 1 and on 2 numba threads; the best of the repeats is
reported, with the whole call's wall time and the kernel's share.

    python benchmarks/bench_kernel.py [--repeat N]
"""

from __future__ import annotations

import os
import sys
import time

import numba
import numpy as np

from vbident import BeamBridge, Crossing, Sensor, Vehicle, integrate

YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)
SENSORS = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 12.5), Sensor("e", "strain", 12.5)]


def case(vehicle: str, batch: int = 200, modes: int = 50):
    bridge = BeamBridge(**YY, modes=modes, damping_ratio=0.02, bottom_fibre=0.5)
    rng = np.random.default_rng(0)
    if vehicle == "sdof":
        car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=25.0)
        names = [(0, "mass"), (0, "stiffness"), (0, "damping")]
        values = np.column_stack([rng.uniform(2000, 20000, batch), rng.uniform(3e5, 3e6, batch),
                                  rng.uniform(50, 5000, batch)])
    else:
        params = {} if vehicle == "truck" else {"c_tyre_front": 2000.0, "c_tyre_rear": 4000.0}
        car = Vehicle("two_axle_3d", params, speed=25.0, x0=0.0, y=0.5)
        names = [(0, "body_mass"), (0, "k_susp_front"), (0, "k_tyre_rear")]
        values = np.column_stack([rng.uniform(15000, 35000, batch), rng.uniform(4e5, 1e6, batch),
                                  rng.uniform(3e6, 6e6, batch)])
    return Crossing(bridge, [car], SENSORS, dt=1e-3, duration=1.0), names, values


def timed(crossing, names, values, threshold):
    """(whole call, kernel) seconds of one call with the given PRECOMPUTE_PER_MEMBER."""
    integrate.PRECOMPUTE_PER_MEMBER = threshold
    kernel = integrate.exact_kernel
    spent = []

    def wrapped(*args):
        t0 = time.perf_counter()
        kernel(*args)
        spent.append(time.perf_counter() - t0)

    integrate.exact_kernel = wrapped
    try:
        t0 = time.perf_counter()
        crossing.simulate(values, names=names, record_states=False)
        return time.perf_counter() - t0, spent[0]
    finally:
        integrate.exact_kernel = kernel


def main() -> None:
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 3
    default = integrate.PRECOMPUTE_PER_MEMBER
    variants = {"before": 10**9, "after": default}
    print(f"# exact kernel, {os.cpu_count()} cores, numba {numba.__version__}, batch 200, 50 modes, "
          f"1 s at 1 ms, best of {repeat}")
    print("| case | threads | before: sims/s (kernel ms / call ms) | after: sims/s (kernel ms / call ms) | "
          "after / before |")
    print("|---|---|---|---|---|")
    for vehicle in ("sdof", "truck", "truck + tyre dampers"):
        crossing, names, values = case(vehicle)
        for threads in (1, 2):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            for v in variants.values():
                timed(crossing, names, values[:8], v)                            # compile / warm, caches
            best = {k: (np.inf, np.inf) for k in variants}
            for _ in range(repeat):
                for k, v in variants.items():
                    call, kern = timed(crossing, names, values, v)
                    if call < best[k][0]:
                        best[k] = (call, kern)
            cells = [f"{values.shape[0] / best[k][0]:,.0f} ({1e3 * best[k][1]:.1f} / {1e3 * best[k][0]:.1f})"
                     for k in variants]
            print(f"| {vehicle} | {numba.get_num_threads()} | {cells[0]} | {cells[1]} | "
                  f"{best['before'][0] / best['after'][0]:.2f} |", flush=True)
    integrate.PRECOMPUTE_PER_MEMBER = default


if __name__ == "__main__":
    main()
