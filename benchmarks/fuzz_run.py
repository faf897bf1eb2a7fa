"""The long fuzz run of issue 18: seeded hostile inputs of every kind (tests/fuzzing.py), each
read by the library, counted as accepted / refused / over budget / crashed.

    NUMBA_NUM_THREADS=1 python benchmarks/fuzz_run.py --n 10000 --seed 18 --crashes fuzz-crashes

``--n`` is the total number of inputs, shared over the kinds (``--kinds`` to choose; the
scenario kind gets twice the share of the others). Every input that crashes (any exception
other than a VbidentError, a refusal message over 2,000 characters or with a numpy repr, an
accepted input with NaN in it, or one over the time limit ``--timeout``) is copied with its
files, what was done to it and the traceback into ``--crashes/<kind>-<n>/``. One process, one
thread; the address space is capped (``--memory-gib``) so that an input asking for a huge array
fails with MemoryError (a crash) instead of taking the machine. The results go into
docs/reliability.md ("The fuzz suite").
"""

from __future__ import annotations

import argparse
import collections
import random
import resource
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))     # the repository's tests package

from tests import fuzzing  # noqa: E402


class _Slow(BaseException):          # not caught by run_case's `except Exception`
    pass


def _alarm(signum, frame):
    raise _Slow()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="total inputs over the kinds (default 10,000)")
    ap.add_argument("--seed", type=int, default=18)
    ap.add_argument("--kinds", default=",".join(fuzzing.KINDS))
    ap.add_argument("--crashes", type=Path, default=Path("fuzz-crashes"), help="folder for crashing inputs")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds per input before it counts as a crash")
    ap.add_argument("--memory-gib", type=float, default=6.0, help="address-space cap of this process (GiB)")
    ap.add_argument("--budget", action="store_true", help="scenarios: also huge modes, harmonics, meshes...")
    args = ap.parse_args(argv)
    kinds = [k for k in args.kinds.split(",") if k]
    for k in kinds:
        if k not in fuzzing.GENERATORS:
            ap.error(f"--kinds: unknown kind {k!r} (allowed: {', '.join(fuzzing.KINDS)})")
    cap = int(args.memory_gib * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (cap, resource.getrlimit(resource.RLIMIT_AS)[1]))
    signal.signal(signal.SIGALRM, _alarm)

    weights = {k: (2 if k == "scenario" else 1) for k in kinds}
    total_w = sum(weights.values())
    share = {k: args.n * w // total_w for k, w in weights.items()}
    share[kinds[0]] += args.n - sum(share.values())
    counts = {k: collections.Counter() for k in kinds}
    classes: dict[str, collections.Counter] = {k: collections.Counter() for k in kinds}
    seconds = collections.Counter()
    args.crashes.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    for kind in kinds:
        gen = fuzzing.GENERATORS[kind]
        for i in range(share[kind]):
            rng = random.Random(f"{args.seed}-{kind}-{i}")
            with tempfile.TemporaryDirectory(prefix="vbfuzz-") as tmp:
                folder = Path(tmp)
                t0 = time.perf_counter()
                try:
                    case = gen(rng, folder, budget=True) if (kind == "scenario" and args.budget) else gen(rng, folder)
                    signal.setitimer(signal.ITIMER_REAL, args.timeout)
                    try:
                        out = fuzzing.run_case(case)
                    finally:
                        signal.setitimer(signal.ITIMER_REAL, 0)
                except _Slow:
                    out = fuzzing.Outcome("crashed", f"over the time limit of {args.timeout:g} s")
                    case = locals().get("case")
                seconds[kind] += time.perf_counter() - t0
                counts[kind]["tried"] += 1
                counts[kind][out.status] += 1
                if out.status == "crashed":
                    cls = out.detail.split(":")[0][:80]
                    classes[kind][cls] += 1
                    dest = args.crashes / f"{kind}-{i:05d}"
                    fuzzing.cleanup(folder)
                    shutil.rmtree(dest, ignore_errors=True)
                    shutil.copytree(folder, dest, symlinks=True,
                                    ignore=lambda d, names: [n for n in names if (Path(d) / n).is_fifo()])
                    (dest / "CRASH.txt").write_text(
                        f"kind: {kind}\nseed: {args.seed}-{kind}-{i}\nwhat: {getattr(case, 'what', '?')}\n"
                        f"detail: {out.detail}\n\n{out.extra.get('traceback', '')}", encoding="utf-8", errors="replace")
                fuzzing.cleanup(folder)
    elapsed = time.perf_counter() - t_all

    cols = ("tried", "accepted", "refused", "over_budget", "crashed")
    print(f"fuzz run: seed {args.seed}, {args.n:,} inputs, {elapsed:.0f} s")
    print("| kind | " + " | ".join(c.replace("_", " ") for c in cols) + " | ms per input |")
    print("|---|" + "---:|" * (len(cols) + 1))
    for k in kinds:
        ms = 1000 * seconds[k] / max(counts[k]["tried"], 1)
        print(f"| {k} | " + " | ".join(f"{counts[k][c]:,}" for c in cols) + f" | {ms:.1f} |")
    tot = sum(counts.values(), collections.Counter())
    print("| **all** | " + " | ".join(f"**{tot[c]:,}**" for c in cols) + " | |")
    if any(classes.values()):
        print("\ncrash classes (inputs in " + str(args.crashes) + "):")
        for k in kinds:
            for cls, n in classes[k].most_common():
                print(f"  {k}: {n} x {cls}")
    return 1 if tot["crashed"] else 0


if __name__ == "__main__":
    sys.exit(main())
