"""Where a monitored event's time goes: the monitor benchmark's scenario (road C), a few events
processed one after another in this process under cProfile, the time grouped by what it is
spent on (prints a table; not a test).

    python benchmarks/profile_event.py [N_EVENTS]

The events are the benchmark's (``generate_traffic``, seed 2, road C) -- single- and two-truck
events as they come; the first event is processed once before profiling, so that the kernels
are compiled or loaded and the caches are warm. One process, numba's threads as configured
(``NUMBA_NUM_THREADS``), BLAS on one thread as in a Dask worker.
"""

from __future__ import annotations

import cProfile
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

GROUPS = [  # (label, [(file substring, function name or None for any), ...]); first match wins
    ("exact kernel", [("integrate.py", "exact_kernel"), ("integrate.py", "kernel")]),   # (its versions: kernel)
    ("vehicles' step matrices", [("integrate.py", "vehicle_foh_matrices"), ("_linalg.py", "inv")]),
    ("static equilibrium", [("interaction.py", "static_equilibrium"), ("_linalg.py", "solve")]),
    ("contact geometry, kink corrections, products", [("interaction.py", None), ("integrate.py", None),
                                                      ("road.py", None), ("bridge/", None)]),
    ("least squares (polish)", [("scipy/optimize", None)]),
    ("global search (pymoo)", [("pymoo", None)]),
    ("B-WIM", [("bwim.py", None)]),
]


def main() -> None:
    from bench_monitor import scenario_text

    from vbident.monitor.run import process_event
    from vbident.monitor.traffic import generate_traffic
    from vbident.scenario import load_scenario

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 4
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        scen = root / "slab.toml"
        scen.write_text(scenario_text([]).replace("{road}", "C"))
        generate_traffic(root / "events", load_scenario(scen), n + 1, seed=2, lanes=[2.0, 6.0], bridge_id="slabC")
        events = sorted((root / "events").glob("*.json"))
        process_event(str(events[0]), str(scen))                       # compile / load, warm
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        results = [process_event(str(e), str(scen)) for e in events[1:]]
        prof.disable()
        wall = time.perf_counter() - t0
    stats = pstats.Stats(prof).stats
    spent = {label: 0.0 for label, _ in GROUPS}
    total = 0.0
    for (file, _, func), (_, _, tottime, _, _) in stats.items():
        total += tottime
        for label, keys in GROUPS:
            if any(f in file and (name is None or name == func) for f, name in keys):
                spent[label] += tottime
                break
    sims = sum(r.get("evaluations", 0) for r in results)
    trucks = sum(len(r.get("vehicles", [])) for r in results)
    print(f"# {len(results)} events ({trucks} trucks), {sims:,} simulations, {wall:.1f} s "
          f"({wall / len(results):.2f} s per event), numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}")
    print("| spent on | s | share |")
    print("|---|---|---|")
    for label, s in spent.items():
        print(f"| {label} | {s:.2f} | {100 * s / total:.0f} % |")
    rest = total - sum(spent.values())
    print(f"| the rest (Python bookkeeping, numpy set-up) | {rest:.2f} | {100 * rest / total:.0f} % |")
    if "--top" in sys.argv:
        pstats.Stats(prof).sort_stats(os.environ.get("SORT", "tottime")).print_stats(int(os.environ.get("TOPN", "15")))


if __name__ == "__main__":
    main()
