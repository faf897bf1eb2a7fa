"""Identification wall time and simulation count per optimiser (prints a table; not a test).

The paper's cases on the 12 m slab (50 modes, E as printed), good road, station S5, bounds
0.1x-10x the true values, initial population around one third of them, noise-free:

* SDOF (M, K, C) from the S5 displacement, acceleration and strain;
* the full-scale two-axle truck, the ten parameters of Table 8, from the S5 acceleration: DE
  60 x 60 x 3 stages, one start; and DE 20 x 10 x 3 with up to six starts, stopping at J <= 1e-20
  (on 2026-12-15 seeds 1, 2, 4 reached the optimum with 930-2,160 simulations instead of 11,076;
  seed 3 stopped in a wrong basin at J = 0.06 that two starts had found; since two starts
  agreeing above a target no longer stop the run, its third start reaches J ~ 1e-24).

    python benchmarks/bench_identify.py [--quick]
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

import numpy as np

from vbident import Crossing, Sensor, Vehicle, iso8608_road
from vbident.bridge import fe
from vbident.identify import Parameter, Settings, identify

S5 = [Sensor("S5_d", "displacement", 6.0, 4.0), Sensor("S5_a", "acceleration", 6.0, 4.0),
      Sensor("S5_e", "strain", 6.0, 4.0)]


def run(label, crossing, true, channel, settings):
    k = [s.name for s in S5].index(channel)
    measured = crossing.simulate().responses[0, [k]]
    params = [Parameter(0, n, 0.1 * v, 10 * v, initial=v / 3, true=v) for n, v in true.items()]
    t0 = time.perf_counter()
    res = identify(crossing, params, [channel], measured, settings)
    wall = time.perf_counter() - t0
    errs = np.array([p.error_pct for p in res.parameters])
    mk = errs[:2].max() if len(errs) == 3 else errs.max()
    print(f"| {label} | {channel} | {settings.optimizer}{' + polish' if settings.polish else ''} | "
          f"{res.evaluations:,} | {wall:.1f} | {mk:.2e} | {errs.max():.2e} |", flush=True)


def main() -> None:
    quick = "--quick" in sys.argv
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("VBIDENT_CACHE_DIR", tmp)
        slab = fe.slab_bridge(fe.SlabModel())
        road = iso8608_road(64e-6, seed=1)
        sdof = {"mass": 5000.0, "stiffness": 1.0e6, "damping": 500.0}
        cr = Crossing(slab, [Vehicle("sdof", sdof, speed=10.0, y=2.0)], S5, road, dt=1e-3)
        cr.simulate()                                       # compile / load the kernels
        print("| case | response | optimiser | simulations | wall (s) | max error M, K (%) | max error all (%) |")
        print("|---|---|---|---|---|---|---|")
        for opt in ("ga", "de"):
            for pol in (True, False):
                for ch in (["S5_d"] if quick else ["S5_d", "S5_a", "S5_e"]):
                    run("SDOF", cr, sdof, ch, Settings(optimizer=opt, polish=pol, seed=1))
        truck = Vehicle("two_axle_3d", {}, speed=10.0, y=2.0)
        names = ["body_mass", "pitch_inertia", "roll_inertia", "wheel_mass", "k_susp_front", "k_susp_rear",
                 "c_susp_front", "c_susp_rear", "k_tyre_front", "k_tyre_rear"]
        crt = Crossing(slab, [truck], S5, road, dt=1e-3)
        true = {n: truck.params[n] for n in names}
        for opt in (("de",) if quick else ("ga", "de")):
            run("two-axle truck, 10 parameters", crt, true, "S5_a",
                Settings(optimizer=opt, seed=1, population=60, generations=60, stages=3))
        # the cheaper search: a small population with restarts (the robustness comes from the
        # starts, not the population); noise-free data reach J ~ 1e-25, so 1e-20 ends the starts
        for seed in ((1,) if quick else (1, 2, 3, 4)):
            run(f"two-axle truck, 10 parameters, seed {seed}", crt, true, "S5_a",
                Settings(optimizer="de", seed=seed, population=20, generations=10, stages=3, restarts=6,
                         target=1e-20))


if __name__ == "__main__":
    main()
