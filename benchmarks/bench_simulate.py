"""Forward-simulation throughput of the batch entry point (prints a table; not a test).

SDOF vehicle on a simply supported beam, 1 s of crossing at dt = 1 ms (1001 output steps),
Newmark average acceleration; a batch varies mass, stiffness and damping. Also the wall time
of `vbident simulate` on the Yang & Yau example (a fresh process: imports, numba cache load,
CSV writing included).

    python benchmarks/bench_simulate.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import numpy as np

from vbident import BeamBridge, Crossing, Sensor, Vehicle

YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)


def throughput(modes: int, batch: int, integrator: str = "newmark", repeat: int = 3) -> tuple[float, int]:
    bridge = BeamBridge(**YY, modes=modes, damping_ratio=0.02, bottom_fibre=0.5)
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=25.0)
    sensors = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 12.5), Sensor("e", "strain", 12.5)]
    cr = Crossing(bridge, [car], sensors, dt=1e-3, duration=1.0, integrator=integrator)
    rng = np.random.default_rng(0)
    vals = np.column_stack([rng.uniform(500, 50000, batch), rng.uniform(1e5, 1e7, batch), rng.uniform(50, 5000, batch)])
    names = [(0, "mass"), (0, "stiffness"), (0, "damping")]
    cr.simulate(vals[:1], names=names, record_states=False)          # compile / load cache
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = cr.simulate(vals, names=names, record_states=False)
        best = min(best, time.perf_counter() - t0)
    return batch / best, res.substeps


def cli_wall_time() -> float:
    exe = Path(sys.executable).with_name("vbident")
    with resources.as_file(resources.files("vbident") / "examples" / "yang_yau.toml") as scen, \
            tempfile.TemporaryDirectory() as tmp:
        subprocess.run([str(exe), "simulate", str(scen), "-o", os.path.join(tmp, "o.csv")], check=True,
                       capture_output=True)                         # warm the numba cache
        t0 = time.perf_counter()
        subprocess.run([str(exe), "simulate", str(scen), "-o", os.path.join(tmp, "o.csv")], check=True,
                       capture_output=True)
        return time.perf_counter() - t0


def main() -> None:
    import numba
    print(f"# vbident forward throughput, {os.cpu_count()} cores, numba {numba.__version__}, "
          f"{numba.config.NUMBA_NUM_THREADS} threads")
    print("| integrator | modes | batch | substeps | simulations/s |")
    print("|---|---|---|---|---|")
    for integrator in ("newmark", "rk4"):
        for modes in (10, 50):
            for batch in (1, 200):
                rate, sub = throughput(modes, batch, integrator)
                print(f"| {integrator} | {modes} | {batch} | {sub} | {rate:,.0f} |")
    print(f"\n`vbident simulate` Yang & Yau example (fresh process, warm cache): {cli_wall_time():.2f} s")


if __name__ == "__main__":
    main()
