"""How fast the command line starts: ``vbident --help``, an argument error and an option error,
each run ten times in fresh processes of this interpreter (prints the least and the median wall
time and the least CPU time; not a test). The issue-16 target is under 0.3 s for each.

    python benchmarks/bench_cli.py

With ``PYTHONDONTWRITEBYTECODE`` set (as on some CI machines) an editable install compiles
vbident's own modules at every start; run it once without it so that their bytecode is cached,
as a normal install has it.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import time

CASES = [("--help",), ("monitor",), ("simulate", "--bogus")]


def timed(args, runs: int = 10) -> tuple[float, float, float]:
    walls, cpus = [], []
    for _ in range(runs):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "vbident.cli", *args], capture_output=True)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        walls.append(time.perf_counter() - t0)
        cpus.append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
    walls.sort()
    return walls[0], walls[len(walls) // 2], min(cpus)


def main() -> None:
    from importlib.metadata import version
    print(f"typer {version('typer')}, click {version('click')}, rich {version('rich')}")
    print("| `vbident ...` | wall: least / median (s) | CPU: least (s) |")
    print("|---|---|---|")
    for args in CASES:
        least, median, cpu = timed(args)
        print(f"| `{' '.join(args)}` | {least:.3f} / {median:.3f} | {cpu:.3f} |")


if __name__ == "__main__":
    main()
