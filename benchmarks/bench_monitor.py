"""Synthetic traffic through `vbident monitor`: throughput on this machine and the gross-weight
accuracy of our identification against the Moses B-WIM baseline (prints; not a test).

    python benchmarks/bench_monitor.py [N_EVENTS] [--seven]      (default 200 events)

``--seven`` identifies seven template parameters (adds pitch inertia and both tyre
stiffnesses) with a larger budget (DE 30 x 20).

The paper's slab (50 modes), deflection and strain at S2, S5 and midspan of route R4's side;
traffic: two- and three-axle trucks (0.6-1.3 x the paper's masses), 10-30 m/s, lanes y = 2 and
6 m, 2-5 % noise, one event in ten with two trucks; the bridge's road is of ISO class B, C or D
(one profile per bridge, known to the identification, as a profiler gives it). Identified with a two-axle
template (body mass, wheel mass, suspension stiffnesses): three-axle trucks are fitted with the
paper's simplification, as in the field.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

SCENARIO = """
[bridge]
kind = "slab"
modes = 50
damping_ratio = 0.02
[road]
kind = "iso8608"
class = "{road}"
seed = 7
[[vehicles]]
model = "two_axle_3d"
speed = 15.0
y = 2.0
[[sensors]]
name = "S2_d"
kind = "displacement"
x = 6.0
y = 2.0
[[sensors]]
name = "S5_d"
kind = "displacement"
x = 6.0
y = 4.0
[[sensors]]
name = "S6_d"
kind = "displacement"
x = 6.0
y = 6.0
[[sensors]]
name = "S2_e"
kind = "strain"
x = 6.0
y = 2.0
[[sensors]]
name = "S5_e"
kind = "strain"
x = 6.0
y = 4.0
[[sensors]]
name = "S6_e"
kind = "strain"
x = 6.0
y = 6.0
[simulation]
dt = 0.002
[identify]
sensors = ["S2_d", "S5_d", "S6_d", "S2_e", "S5_e", "S6_e"]
population = 20
generations = 15
stages = 1
polish_iterations = 25
[[identify.parameters]]
vehicle = 0
name = "body_mass"
lower = 5000.0
upper = 60000.0
initial = 20000.0
[[identify.parameters]]
vehicle = 0
name = "wheel_mass"
lower = 100.0
upper = 3000.0
initial = 700.0
[[identify.parameters]]
vehicle = 0
name = "k_susp_front"
lower = 1e5
upper = 1e7
initial = 7e5
[[identify.parameters]]
vehicle = 0
name = "k_susp_rear"
lower = 2e5
upper = 2e7
initial = 2e6
"""


EXTRA = """
[[identify.parameters]]
vehicle = 0
name = "pitch_inertia"
lower = 2e4
upper = 2e6
initial = 1.7e5
[[identify.parameters]]
vehicle = 0
name = "k_tyre_front"
lower = 2e5
upper = 2e7
initial = 2e6
[[identify.parameters]]
vehicle = 0
name = "k_tyre_rear"
lower = 5e5
upper = 5e7
initial = 4.7e6
"""


def main() -> None:
    import numpy as np

    from vbident.monitor.report import accuracy_class
    from vbident.monitor.run import monitor
    from vbident.monitor.store import Store
    from vbident.monitor.traffic import generate_traffic
    from vbident.scenario import load_scenario

    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    n = int(args[0]) if args else 200
    scenario_text = SCENARIO
    if "--seven" in sys.argv:
        scenario_text = (SCENARIO.replace("population = 20", "population = 30")
                         .replace("generations = 15", "generations = 20") + EXTRA)
    rows, fails, t_gen, t_run, counts = [], [], 0.0, 0.0, {}
    with tempfile.TemporaryDirectory() as tmp:
        for k, road in enumerate("BCD"):
            root = Path(tmp) / road
            root.mkdir()
            scen = root / "slab.toml"
            scen.write_text(scenario_text.replace("{road}", road))
            share = n // 3 + (1 if k < n % 3 else 0)
            t0 = time.perf_counter()
            generate_traffic(root / "events", load_scenario(scen), share, seed=1 + k, lanes=[2.0, 6.0],
                             bridge_id=f"slab{road}")
            t_gen += time.perf_counter() - t0
            t0 = time.perf_counter()
            c = monitor(root / "events", scen, root / "r.sqlite")
            t_run += time.perf_counter() - t0
            counts = {key: counts.get(key, 0) + c[key] for key in c}
            with Store(root / "r.sqlite") as s:
                rows += [dict(r) for r in s.rows("SELECT * FROM vehicles")]
                fails += [dict(r) for r in s.rows("SELECT error FROM events WHERE status='failed'")]
    print(f"{n} events generated in {t_gen:.0f} s; monitor: {counts} in {t_run:.0f} s "
          f"= {60 * n / t_run:.1f} events/min on 2 cores")
    if fails:
        print("failures:", fails[:3])

    def err(r, key):
        return None if r[key] is None else (r[key] - r["true_gross_weight_N"]) / r["true_gross_weight_N"] * 100

    print("| set | vehicles | ours mean / std (%) | ours class | B-WIM mean / std (%) | B-WIM class |")
    print("|---|---|---|---|---|---|")
    groups = [("all", rows), ("speed >= 20 m/s", [r for r in rows if r["speed_mps"] >= 20]),
              ("speed >= 20 m/s, road C-D", [r for r in rows if r["speed_mps"] >= 20 and r["road_class"] in "CD"])]
    for rc in "BCD":
        groups.append((f"road {rc}", [r for r in rows if r["road_class"] == rc]))
    for name, g in groups:
        if not g:
            continue
        e = np.array([err(r, "gross_weight_N") for r in g])
        b = np.array([x for x in (err(r, "bwim_gross_weight_N") for r in g) if x is not None])
        bt = f"{b.mean():+.2f} / {b.std():.2f}" if b.size else "–"
        print(f"| {name} | {len(g)} | {e.mean():+.2f} / {e.std():.2f} | {accuracy_class(e)} | {bt} | "
              f"{accuracy_class(b) if b.size else '–'} ({b.size} single-vehicle events) |")


if __name__ == "__main__":
    main()
