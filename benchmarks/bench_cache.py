"""The kernels as numba caches them, with and without vbident.numba_cache, in one process
(prints a table; not a test).

Issue 16's cases (``bench_kernel.case``: batch 200, 50 beam modes, 1 s at 1 ms, three sensors):
the SDOF (its lanes kernel) and the paper's truck (the per-member kernel). Two fresh processes
compile both kernels into two empty cache folders, one with numba's own finalize
(``numba_cache`` disabled) and one as vbident compiles them; a third process loads both
versions of each kernel from disk -- what every run after the first does -- and calls them in
turn, best of ``--repeat`` (default 15) on 1 and 2 threads, with the compiling process's own
in-memory code ("as compiled", numba's default, not cached) beside them. Alternating in one
process cancels the shared machine's drift, which moved its peak by 2x within minutes.

    python benchmarks/bench_cache.py [--repeat N]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

COMPILE = r"""
import sys
sys.path.insert(0, sys.argv[1])
from vbident import numba_cache
if sys.argv[2] == "numba":
    numba_cache._install = lambda: False            # numba's own finalize
from bench_kernel import case, timed
from vbident import integrate
for name in ("sdof", "truck"):
    crossing, names, values = case(name)
    timed(crossing, names, values, integrate.PRECOMPUTE_PER_MEMBER)
"""

MEASURE = r"""
import json, sys
import numba
sys.path.insert(0, sys.argv[1])
from numba.core.caching import NullCache
from bench_kernel import case, timed
from vbident import integrate, integrate_lanes
folders = json.loads(sys.argv[2])
repeat = int(sys.argv[3])
rows = []
for name, key, make, store in (("sdof", (1, 1), integrate_lanes._lanes_kernel_with, integrate_lanes._KERNELS),
                               ("truck", (7, 4), integrate._exact_kernel_with, integrate._EXACT_KERNELS)):
    crossing, names, values = case(name)
    versions = {}
    for label, folder in folders.items():
        numba.config.CACHE_DIR = folder
        versions[label] = make(*key)                # this version's cache locator: that folder
    numba.config.CACHE_DIR = None
    fresh = make(*key)
    fresh.dispatcher._cache = NullCache()           # compiled here, not cached
    versions["as compiled"] = fresh
    for label, kernel in versions.items():          # load (or compile) each, untimed
        store[key] = kernel
        timed(crossing, names, values, integrate.PRECOMPUTE_PER_MEMBER)
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        best = {label: (float("inf"), 0.0) for label in versions}
        for _ in range(repeat):
            for label, kernel in versions.items():
                store[key] = kernel
                best[label] = min(best[label], timed(crossing, names, values, integrate.PRECOMPUTE_PER_MEMBER))
        rows.append({"case": name, "threads": threads, "best": best})
print(json.dumps(rows))
"""


def main() -> None:
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 15
    with tempfile.TemporaryDirectory() as tmp:
        folders = {"numba's cache": str(Path(tmp) / "numba"), "vbident's cache": str(Path(tmp) / "vbident")}
        for label, folder in folders.items():
            env = {**os.environ, "NUMBA_CACHE_DIR": folder}
            subprocess.run([sys.executable, "-c", COMPILE, str(HERE), "numba" if "numba" in label else "vbident"],
                           env=env, check=True)
        out = subprocess.run([sys.executable, "-c", MEASURE, str(HERE), json.dumps(folders), str(repeat)],
                             check=True, capture_output=True, text=True)
    rows = json.loads(out.stdout.strip().splitlines()[-1])
    labels = list(rows[0]["best"])
    print(f"# kernels loaded from numba's on-disk cache, one process alternating, best of {repeat}; "
          "batch 200, 50 modes, 1 s at 1 ms, 3 sensors")
    print("| case | threads | " + " | ".join(f"{la}: sims/s (kernel ms / call ms)" for la in labels)
          + " | vbident's / numba's |")
    print("|---|---|" + "---|" * (len(labels) + 1))
    for r in rows:
        best = r["best"]
        cells = [f"{200 / best[la][0]:,.0f} ({1e3 * best[la][1]:.1f} / {1e3 * best[la][0]:.1f})" for la in labels]
        ratio = best["numba's cache"][0] / best["vbident's cache"][0]
        print(f"| {r['case']} | {r['threads']} | " + " | ".join(cells) + f" | {ratio:.2f} |")


if __name__ == "__main__":
    main()
