"""The exact kernel of two revisions compiled in one process and called in turn (prints a table;
not a test).

    python benchmarks/bench_kernel_revisions.py REV_BEFORE [REV_AFTER] [--case truck|sdof|...] [--repeat N]

Each revision's ``src/vbident/integrate.py`` (REV_AFTER: the working tree's by default) is loaded
as a module of its own with numba's cache off, and its per-member kernel for the case's sizes
takes the place of the working tree's (``integrate._EXACT_KERNELS``); the working tree's
simulator prepares every call, so only the kernel differs. The two are called alternately,
``--repeat`` times (default 20) on 1 and on 2 numba threads, best of the repeats: on the shared
development machine this is the comparison to trust -- fresh processes of the same code differed
by 1.3x within one run (docs/performance.md, "eleventh session"). Cases: ``bench_kernel.case``
(batch 200, 50 beam modes, 1 s at 1 ms, three sensors). A revision's kernel must take the working
tree's arguments; one from before the mirror coordinates (e3e8577) is given the first 16 vehicle
arrays, as it unpacks them.
"""

from __future__ import annotations

import subprocess
import sys
import time
import types
from pathlib import Path

import numba
import numpy as np

from vbident import integrate

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_kernel import case, timed  # noqa: E402

SIZES = {"sdof": (1, 1), "truck": (7, 4), "truck + tyre dampers": (7, 4)}
OLD_UNPACK = "Phi, G0, G1, W, PW, Gg, Zu, Zv, Minv, C, K, g, pl, A, kt, ct = vehicles\n"


def source(rev: str | None) -> str:
    if rev is None:
        return Path(integrate.__file__).read_text()
    return subprocess.run(["git", "-C", str(HERE.parent), "show", f"{rev}:src/vbident/integrate.py"],
                          capture_output=True, text=True, check=True).stdout


def kernel_of(label: str, text: str, sizes: tuple[int, int]):
    text = text.replace("cache=True", "cache=False").replace(OLD_UNPACK, OLD_UNPACK[:-1] + "[:16]\n")
    module = types.ModuleType(f"bench_revision_{label}")
    module.__file__ = integrate.__file__
    sys.modules[module.__name__] = module
    exec(compile(text, f"<{label}: integrate.py>", "exec"), module.__dict__)
    return module._exact_kernel_with(*sizes)


def main() -> None:
    opt = {k: sys.argv[sys.argv.index(k) + 1] for k in ("--case", "--repeat") if k in sys.argv}
    args = [a for i, a in enumerate(sys.argv[1:], 1) if not a.startswith("--") and sys.argv[i - 1] not in opt]
    revs = {"before": args[0], "after": args[1] if len(args) > 1 else None}
    name = opt.get("--case", "truck")
    repeat = int(opt.get("--repeat", 20))
    crossing, names, values = case(name)
    sizes = SIZES[name]
    kernels = {label: kernel_of(label, source(rev), sizes) for label, rev in revs.items()}
    reference = None
    for label, kernel in kernels.items():                # compile each, and compare the results
        integrate._EXACT_KERNELS[sizes] = kernel
        t0 = time.perf_counter()
        timed(crossing, names, values, integrate.PRECOMPUTE_PER_MEMBER)
        r = crossing.simulate(values[:20], names=names, record_states=False).responses
        reference = r if reference is None else reference
        diff = float(np.max(np.abs(r - reference)) / np.max(np.abs(reference)))
        print(f"# {label} ({revs[label] or 'working tree'}): compiled in {time.perf_counter() - t0:.1f} s, "
              f"largest difference from before {diff:.1e} of the largest response")
    print(f"# {name}, batch 200, 50 modes, 1 s at 1 ms; best of {repeat}, alternating in one process")
    print("| threads | before: kernel / call ms (sims/s) | after: kernel / call ms (sims/s) | after / before (call) |")
    print("|---|---|---|---|")
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        best = {label: (float("inf"), float("inf")) for label in kernels}
        for _ in range(repeat):
            for label, kernel in kernels.items():
                integrate._EXACT_KERNELS[sizes] = kernel
                best[label] = min(best[label], timed(crossing, names, values, integrate.PRECOMPUTE_PER_MEMBER))
        cells = [f"{1e3 * k:.1f} / {1e3 * c:.1f} ({values.shape[0] / c:,.0f})" for c, k in best.values()]
        print(f"| {threads} | {cells[0]} | {cells[1]} | {best['before'][0] / best['after'][0]:.2f} |")


if __name__ == "__main__":
    main()
