"""`vbident compile` from an empty numba cache: each kernel's compile and the whole command's wall
time, one kernel at a time and several at once (prints a table; not a test).

Each run gets a fresh ``NUMBA_CACHE_DIR``, so it compiles every kernel as the first run after an
install does; the per-kernel seconds are those the command prints (the call in its own process,
the import excluded).

    python benchmarks/bench_compile.py [--jobs 1,2] [--kernels truck,general,...]
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run(jobs: int, kernels: str | None) -> tuple[float, dict[str, float]]:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cmd = [sys.executable, "-m", "vbident.cli", "compile", "--jobs", str(jobs)]
        cmd += ["--kernels", kernels] if kernels else ["--all"]
        t0 = time.perf_counter()
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
        wall = time.perf_counter() - t0
    seconds = {m.group(1): float(m.group(2)) for m in re.finditer(r"^\s+(\S+)\s+compiled in ([\d.]+) s", out, re.M)}
    return wall, seconds


def main() -> None:
    jobs = [int(j) for j in sys.argv[sys.argv.index("--jobs") + 1].split(",")] if "--jobs" in sys.argv else [1, 2]
    kernels = sys.argv[sys.argv.index("--kernels") + 1] if "--kernels" in sys.argv else None
    rows = {j: run(j, kernels) for j in jobs}
    from vbident.precompile import KERNELS

    names = [k for k in KERNELS if k in next(iter(rows.values()))[1]]
    print(f"# vbident compile from an empty cache, {os.cpu_count()} cores ({Path(sys.executable).name})")
    print("| processes at once | " + " | ".join(names) + " | sum of the kernels | wall time of the command |")
    print("|---|" + "---|" * (len(names) + 2))
    for j, (wall, seconds) in rows.items():
        cells = " | ".join(f"{seconds.get(n, float('nan')):.1f} s" for n in names)
        print(f"| {j} | {cells} | {sum(seconds.values()):.1f} s | {wall:.1f} s |")


if __name__ == "__main__":
    main()
