"""Two revisions' truck identification side by side, seed by seed (prints a table; not a test).

bench_identify.py's cheaper search of the paper's truck (the ten parameters of Table 8 from the
S5 acceleration on the 12 m slab, noise-free, bounds 0.1x-10x, DE 20 x 10 x 3 with up to six
starts, target J <= 1e-20; issue 16's target: <= 3 s), each seed run by each revision in a
fresh subprocess, the revisions alternating seed by seed and round by round (the shared
machine's speed drifts by tens of per cent within minutes); each cell is the best wall time of
the rounds, with that run's CPU time (both cores; what the process got, so less sensitive to
the shared machine's other tenants than the wall time) and its simulation count (the same in
both revisions when only speed changed).
The revisions' ``src`` are exported as in bench_compare.py; each subprocess first simulates a
batch untimed (compiling or loading the kernels) and imports the optimisers' modules (pymoo,
scipy.optimize: 0.3 s in the first identification of a process, once per process as the
kernels' load; since 2026-12-20, ninth session). Before the timed processes, one untimed
process per revision compiles its kernels into numba's cache, so that every timed process loads
them, as a user's runs after the first do (bench_compare.py says why; since the tenth session).

    python benchmarks/bench_identify_compare.py [REV_BEFORE] [REV_AFTER] [--seeds 1,2,...,8] [--rounds R]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_compare import command_line, export

MEASURE = r"""
import json, sys, time
import numpy as np
from vbident import Crossing, Sensor, Vehicle, iso8608_road
from vbident.bridge import fe
from vbident.identify import Parameter, Settings, identify
seed = int(sys.argv[1])
slab = fe.slab_bridge(fe.SlabModel())
road = iso8608_road(64e-6, seed=1)
truck = Vehicle("two_axle_3d", {}, speed=10.0, y=2.0)
sensors = [Sensor("S5_d", "displacement", 6.0, 4.0), Sensor("S5_a", "acceleration", 6.0, 4.0),
           Sensor("S5_e", "strain", 6.0, 4.0)]
crossing = Crossing(slab, [truck], sensors, road, dt=1e-3)
names = ["body_mass", "pitch_inertia", "roll_inertia", "wheel_mass", "k_susp_front", "k_susp_rear",
         "c_susp_front", "c_susp_rear", "k_tyre_front", "k_tyre_rear"]
true = {n: truck.params[n] for n in names}
measured = crossing.simulate().responses[0, [1]]
crossing.simulate(np.array([[v * (1 + 0.01 * i) for v in true.values()] for i in range(12)]),
                  names=[(0, n) for n in names], record_states=False)       # compile or load, warm
import pymoo.algorithms.soo.nonconvex.de, pymoo.optimize, scipy.optimize   # loaded once per process
params = [Parameter(0, n, 0.1 * v, 10 * v, initial=v / 3, true=v) for n, v in true.items()]
settings = Settings(optimizer="de", seed=seed, population=20, generations=10, stages=3, restarts=6, target=1e-20)
t0, c0 = time.perf_counter(), time.process_time()
res = identify(crossing, params, ["S5_a"], measured, settings)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"wall": wall, "cpu": cpu, "evaluations": res.evaluations,
                  "error": max(p.error_pct for p in res.parameters)}))
"""


def measure(src: Path, seed: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    with tempfile.TemporaryDirectory() as cache:             # the slab's FE build, per process
        env["VBIDENT_CACHE_DIR"] = cache
        out = subprocess.run([sys.executable, "-c", MEASURE, str(seed)], env=env, check=True,
                             capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    args, option = command_line(sys.argv[1:])
    seeds = [int(s) for s in option("--seeds", "1,2,3,4,5,6,7,8").split(",")]
    rounds = int(option("--rounds", 2))
    before = args[0] if args else "HEAD~1"
    after = args[1] if len(args) > 1 else None
    with tempfile.TemporaryDirectory() as tmp:
        srcs = {"before": export(before, Path(tmp)), "after": export(after, Path(tmp))}
        print(f"# truck identification, ten parameters, {os.cpu_count()} cores; before = {before}, "
              f"after = {after or 'working tree'}; best of {rounds} fresh processes, alternating")
        print("| seed | before: wall s (cpu s, simulations) | after: wall s (cpu s, simulations) | after / before | "
              "largest error after (%) |")
        print("|---|---|---|---|---|")
        totals = {"before": 0.0, "after": 0.0}
        for src in srcs.values():                       # compile and cache each revision's kernels, untimed
            measure(src, seeds[0])
        for seed in seeds:
            best = {}
            for _ in range(rounds):
                for k, src in srcs.items():
                    r = measure(src, seed)
                    if k not in best or r["wall"] < best[k]["wall"]:
                        best[k] = r
            for k in totals:
                totals[k] += best[k]["wall"]
            cells = [f"{best[k]['wall']:.2f} ({best[k]['cpu']:.2f}, {best[k]['evaluations']:,})" for k in ("before", "after")]
            print(f"| {seed} | {cells[0]} | {cells[1]} | {best['after']['wall'] / best['before']['wall']:.2f} | "
                  f"{best['after']['error']:.1e} |", flush=True)
        print(f"| all | {totals['before']:.1f} | {totals['after']:.1f} | {totals['after'] / totals['before']:.2f} | |")


if __name__ == "__main__":
    main()
