"""Two revisions of vbident side by side in one run: simulator throughput (prints a table; not
a test).

    python benchmarks/bench_compare.py [REV_BEFORE] [REV_AFTER] [--repeat N] [--rounds R] [--threads 1,2]
                                       [--cases sdof,truck]

REV_BEFORE defaults to the commit where issue 16's second session started (367d2ea), REV_AFTER
to the working tree. Each revision's ``src`` is exported with ``git archive`` into a temporary
folder and imported from there (``PYTHONPATH``) by fresh subprocesses of this interpreter, so
both run with the same dependencies; the revisions alternate repeat by repeat and each cell is
the best of the repeats. Cases: issue 16's, those of ``bench_kernel.case`` (batch 200, 50 beam
modes of the Yang & Yau section, 2 % damping, 1 s at 1 ms, a displacement, an acceleration and a
strain sensor) -- the SDOF, the paper's two-axle truck, and the truck with tyre dampers -- on 1
and 2 numba threads. Before the timed
processes of a case, one untimed process per revision compiles its kernels into numba's
on-disk cache, so that every timed process loads them from there, as every run after the first
does for a user: the process that compiles a parallel kernel runs other code than the one numba
caches (vbident.numba_cache), and a compiling round used to be the best of the rounds for a
revision compiled afresh. The first call of each timed subprocess loads the cached kernels and
is not timed. ``--rounds``: how
many fresh processes per revision and cell (alternating; default 2). The machine's measured peak
(a float64 matrix product on both cores) is printed before and after: the shared machine's speed
varies, by up to 2x within minutes on 2026-12-19, so compare the revisions within one run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BEFORE = "367d2ea"

MEASURE = r"""
import json, sys
sys.path.insert(0, sys.argv[3])                 # this tree's benchmarks: bench_kernel's cases and timing
from bench_kernel import case, timed
from vbident import integrate
name, repeat = sys.argv[1], int(sys.argv[2])
crossing, names, values = case(name)
default = integrate.PRECOMPUTE_PER_MEMBER
timed(crossing, names, values, default)                                  # compile or load, warm
call, kern = min(timed(crossing, names, values, default) for _ in range(repeat))
print(json.dumps({"call": call, "kernel": kern}))
"""


def export(rev: str | None, into: Path) -> Path:
    """The revision's ``src`` folder (the working tree's when rev is None)."""
    if rev is None:
        return ROOT / "src"
    archive = into / f"{rev}.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), rev, "src"], check=True)
    target = into / rev
    with tarfile.open(archive) as tar:
        tar.extractall(target, filter="data")
    return target / "src"


def measure(src: Path, case: str, threads: int, repeat: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_NUM_THREADS": str(threads)}
    out = subprocess.run([sys.executable, "-c", MEASURE, case, str(repeat), str(ROOT / "benchmarks")], env=env, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def command_line(argv: list[str]):
    """The positional arguments of ``argv`` (a list, emptied of each option's value as the
    option is read) and ``option(name, default)``, the value after ``--name``."""
    args = [a for a in argv if not a.startswith("--")]

    def option(name, default):
        if name not in argv:
            return default
        value = argv[argv.index(name) + 1]
        args.remove(value)
        return value

    return args, option


def main() -> None:
    args, option = command_line(sys.argv[1:])
    repeat = int(option("--repeat", 3))
    rounds = int(option("--rounds", 2))
    thread_counts = [int(t) for t in option("--threads", "1,2").split(",")]
    cases = option("--cases", "sdof,truck,truck + tyre dampers").split(",")
    before = args[0] if args else DEFAULT_BEFORE
    after = args[1] if len(args) > 1 else None
    with tempfile.TemporaryDirectory() as tmp:
        srcs = {"before": export(before, Path(tmp)), "after": export(after, Path(tmp))}
        print(f"# exact kernel, {os.cpu_count()} cores; before = {before}, after = {after or 'working tree'}; "
              f"batch 200, 50 modes, 1 s at 1 ms, 3 sensors; best of {repeat} (each a fresh process)")
        print(f"# the machine's peak now: {peak_gflops():.0f} GFLOP/s (float64 matrix product, both cores)")
        print("| case | threads | before: sims/s (kernel ms / call ms) | after: sims/s (kernel ms / call ms) | "
              "after / before |")
        print("|---|---|---|---|---|")
        for case in cases:
            for src in srcs.values():                    # compile and cache each revision's kernels first,
                measure(src, case, 1, 1)                 # untimed: the timed processes load them (see above)
            for threads in thread_counts:
                best = {}
                for _ in range(rounds):                  # alternate the revisions
                    for k, src in srcs.items():
                        r = measure(src, case, threads, repeat)
                        if k not in best or r["call"] < best[k]["call"]:
                            best[k] = r
                cells = [f"{200 / best[k]['call']:,.0f} ({1e3 * best[k]['kernel']:.1f} / {1e3 * best[k]['call']:.1f})"
                         for k in ("before", "after")]
                print(f"| {case} | {threads} | {cells[0]} | {cells[1]} | "
                      f"{best['before']['call'] / best['after']['call']:.2f} |", flush=True)
        print(f"# the machine's peak now: {peak_gflops():.0f} GFLOP/s")


def peak_gflops() -> float:
    """bench_performance's measure of the machine's peak, in a fresh process (BLAS on all cores)."""
    code = "import sys; sys.path.insert(0, sys.argv[1]); from bench_performance import peak_gflops; print(peak_gflops())"
    out = subprocess.run([sys.executable, "-c", code, str(ROOT / "benchmarks")], check=True, capture_output=True,
                         text=True)
    return float(out.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    main()
