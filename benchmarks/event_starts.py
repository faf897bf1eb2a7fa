"""Where a monitored event's simulations go, start by start: the monitor benchmark's events
(``generate_traffic``, seed 2, road C, as ``bench_monitor.py``) processed one after another in
this process; per event the vehicles, simulations, seconds, each start's best objective as a
multiple of the records' noise objective, and the gross-weight errors; then the shares of the
events that went on to restarts and of the two-vehicle events (prints; not a test).

    python benchmarks/event_starts.py [N_EVENTS]

An event ends after its first start (the polish of the B-WIM seed) when that reaches
``NOISE_TARGET`` x the noise objective (monitor.run); the others run further global starts.
The first event also compiles or loads the kernels: its seconds are left out of the sums.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    from bench_monitor import scenario_text

    from vbident.monitor.run import NOISE_TARGET, process_event
    from vbident.monitor.traffic import generate_traffic
    from vbident.scenario import load_scenario

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        scen = root / "slab.toml"
        scen.write_text(scenario_text([]).replace("{road}", "C"))
        generate_traffic(root / "events", load_scenario(scen), n, seed=2, lanes=[2.0, 6.0], bridge_id="slabC")
        print("| event | vehicles | simulations | s | starts: J / J_noise | gross weight error (%) |")
        print("|---|---|---|---|---|---|")
        for k, path in enumerate(sorted((root / "events").glob("*.json"))):
            r = process_event(str(path), str(scen))
            if r["status"] != "done":
                print(f"| {path.name} | failed: {r['error']} |")
                continue
            ratios = [s / r["noise_objective"] for s in r["starts"]]
            errors = [100 * (v["gross_weight_N"] / v["true_gross_weight_N"] - 1) for v in r["vehicles"]]
            rows.append((len(r["vehicles"]), r["evaluations"], r["elapsed_s"] if k else 0.0, len(ratios)))
            print(f"| {path.stem} | {len(errors)} | {r['evaluations']:,} | {r['elapsed_s']:.2f} | "
                  f"{', '.join(f'{x:.3f}' for x in ratios)} | {', '.join(f'{e:+.2f}' for e in errors)} |")
    sims, secs = sum(r[1] for r in rows), sum(r[2] for r in rows)
    more = [r for r in rows if r[3] > 1]
    two = [r for r in rows if r[0] > 1]
    print(f"\n{len(rows)} events, {sims:,} simulations, {secs:.1f} s after the first (noise target {NOISE_TARGET}).")
    print(f"events with restarts: {len(more)}, {100 * sum(r[1] for r in more) / sims:.0f} % of the simulations, "
          f"{100 * sum(r[2] for r in more) / secs:.0f} % of the time")
    print(f"two-vehicle events: {len(two)}, {100 * sum(r[1] for r in two) / sims:.0f} % of the simulations, "
          f"{100 * sum(r[2] for r in two) / secs:.0f} % of the time")


if __name__ == "__main__":
    main()
