"""The exact kernel per member against in lanes (vbident.integrate_lanes), in one process
(prints a table; not a test).

Issue 16's cases (``bench_kernel.case``: batch 200, 50 beam modes, 1 s at 1 ms, three
sensors): the SDOF, which runs in lanes by default, and the paper's truck with its size added
to ``LANE_SIZES`` (it runs per member by default; this row is why). On 1 and 2 numba threads
the variants alternate call by call and each cell is the best of ``--repeat`` calls (default
15), with the kernel's share of the call; lanes: the default ``LANES`` and, with ``--lanes``,
other maxima (``lane_count`` then chooses each call's width).

    python benchmarks/bench_lanes.py [--repeat N] [--lanes 32,64,128]
"""

from __future__ import annotations

import os
import sys

import numba

from bench_kernel import case, timed
from vbident import integrate, integrate_lanes


def main() -> None:
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 15
    lanes = ([int(x) for x in sys.argv[sys.argv.index("--lanes") + 1].split(",")]
             if "--lanes" in sys.argv else [integrate_lanes.LANES])
    default = integrate_lanes.LANES
    variants = [0] + lanes
    print(f"# exact kernel per member (lanes 0) and in lanes (most per chunk), {os.cpu_count()} cores, "
          f"numba {numba.__version__}; batch 200, 50 modes, 1 s at 1 ms; best of {repeat}, alternating")
    print("| case | threads | " + " | ".join(f"lanes {v}: sims/s (kernel ms / call ms)" for v in variants) + " |")
    print("|---|---|" + "---|" * len(variants))
    integrate_lanes.LANE_SIZES = integrate_lanes.LANE_SIZES | {(7, 4)}
    for vehicle in ("sdof", "truck"):
        crossing, names, values = case(vehicle)
        for threads in (1, 2):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            best = {v: (float("inf"), 0.0) for v in variants}
            for rep in range(repeat + 1):
                for v in variants:
                    integrate_lanes.LANES = v
                    call, kernel = timed(crossing, names, values, integrate.PRECOMPUTE_PER_MEMBER)
                    if rep:                                 # the first round compiles or loads
                        best[v] = min(best[v], (call, kernel))
            cells = [f"{len(values) / c:,.0f} ({1e3 * k:.1f} / {1e3 * c:.1f})" for c, k in best.values()]
            print(f"| {vehicle} | {threads} | " + " | ".join(cells) + " |", flush=True)
    integrate_lanes.LANES = default


if __name__ == "__main__":
    main()
