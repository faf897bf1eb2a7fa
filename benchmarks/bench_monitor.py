"""Synthetic traffic through `vbident monitor`: throughput on this machine and the gross-weight
accuracy of our identification against the Moses B-WIM baseline (prints; not a test).

    python benchmarks/bench_monitor.py [N_EVENTS] [--basic] [--one-template] [--starts=N] [--wide-search] [--scheduler]
                                       [--unknown-road] [--integrator=NAME]

Default (200 events): one template per axle configuration (two- and three-axle trucks, chosen
by the detected axle count, wheelbase and tandem spacing from the detected spacings), ten and
eleven identified parameters (masses, suspension stiffness and damping, tyre stiffness, pitch
inertia, load position ``cg_shift``), up to four starts: the first the polish of the B-WIM-seeded
initial values, the others DE 20 x 15 + polish, stopping at the records' noise level or when
two starts agree (``vbident.monitor.run.event_settings``). ``--wide-search``: DE 40 x 30 per
start (the default before 2026-12-15; the local first start and the noise stop stay).
``--basic``: the first version's budget -- body and wheel masses, suspension stiffnesses and
load position, DE 20 x 15, one start. ``--one-template``: every truck fitted with the two-axle
template (the paper's simplification for the field test). ``--starts=N``: at most N starts
instead of four. ``--integrator=NAME``: the scenario's integrator (default vbident's,
``exact``). ``--unknown-road``: the bridge's road is one profile of its class that the
identification does not know (it assumes another profile of the same class, seed 8 instead of
7). ``--per-event-road``: every event rides its own random profile of the bridge's class (a
harder robustness study: no calibration can know these). ``--mis-modelled``: the true bridge is
15 % stiffer than the model, damped 3 % instead of 2 %, and displacement sensor S5_d reads 5 %
high. ``--calibrate``: before monitoring, ``vbident calibrate`` (library) updates the model
(stiffness, damping, sensor gains) from six runs of the known paper truck (10, 15, 20 m/s in
each lane, 2 % noise), measures the B-WIM influence lines from them (the B-WIM column is then
the calibrated one), and with ``--unknown-road`` also estimates the road profile, which the
identification then uses; ``--no-gains``: calibrate stiffness and damping only. ``--scheduler``: the
same code against a separate ``dask scheduler`` process and two ``dask worker`` processes on loopback,
for the events/min of the remote mode. ``--workers=N``: N local worker processes (or N remote
ones with ``--scheduler``) instead of one per core.

The paper's slab (50 modes), deflection and strain at S2, S5 and midspan of route R4's side;
traffic (``generate_traffic``): two- and three-axle trucks (0.6-1.3 x the paper's masses, and
the fleet's variety: wheelbase +-20 %, load position, springs and dampers +-30 %, inertias
+-20 %), 10-30 m/s, lanes y = 2 and 6 m, 2-5 % noise, one event in ten with two trucks; the
bridge's road is of ISO class B, C or D (one profile per bridge, known to the identification,
as a profiler gives it).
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
[[vehicles]]
model = "three_axle_3d"
speed = 15.0
y = 6.0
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
[[identify.parameters]]
vehicle = 0
name = "cg_shift"
lower = -2.0
upper = 2.0
initial = 0.0
[[identify.parameters]]
vehicle = 1
name = "body_mass"
lower = 5000.0
upper = 60000.0
initial = 20000.0
[[identify.parameters]]
vehicle = 1
name = "wheel_mass_front"
lower = 100.0
upper = 3000.0
initial = 700.0
[[identify.parameters]]
vehicle = 1
name = "wheel_mass_rear"
lower = 50.0
upper = 1500.0
initial = 350.0
[[identify.parameters]]
vehicle = 1
name = "k_susp_front"
lower = 1e5
upper = 1e7
initial = 7e5
[[identify.parameters]]
vehicle = 1
name = "k_susp_rear"
lower = 1e5
upper = 1e7
initial = 1e6
[[identify.parameters]]
vehicle = 1
name = "cg_shift"
lower = -2.0
upper = 2.0
initial = 0.0
"""


def _parameters(rows) -> str:
    """[[identify.parameters]] blocks for both templates: rows of (name, lower, upper, initial
    of template 0, initial of template 1)."""
    return "".join(f"""
[[identify.parameters]]
vehicle = {k}
name = "{n}"
lower = {lo:g}
upper = {hi:g}
initial = {ini[k]:g}
""" for k in (0, 1) for n, lo, hi, *ini in rows)


# the default's further parameters: pitch inertia, tyre stiffnesses, suspension dampers
EXTRA = (_parameters([("pitch_inertia", 2e4, 2e6, 1.7e5, 1.7e5), ("k_tyre_front", 2e5, 2e7, 2e6, 2e6),
                      ("k_tyre_rear", 5e5, 5e7, 4.7e6, 2.35e6)])
         + _parameters([("c_susp_front", 300, 3e4, 2e3, 2e3), ("c_susp_rear", 300, 3e4, 5e3, 5e3)]))


def one_template(text: str) -> str:
    """The paper's simplification: every truck fitted with the two-axle template (drop template 1)."""
    head, rest = text.split("[[vehicles]]\nmodel = \"three_axle_3d\"", 1)
    rest = rest.split("\n", 3)[3]
    blocks = rest.split("[[identify.parameters]]")
    keep = [b for b in blocks[1:] if "vehicle = 1" not in b]
    return head + blocks[0] + "".join("[[identify.parameters]]" + b for b in keep)


def scenario_text(argv) -> str:
    text = SCENARIO
    if "--basic" not in argv:
        if "--wide-search" in argv:                      # the search before 2026-12-15's cut: DE 40 x 30
            text = text.replace("population = 20", "population = 40").replace("generations = 15", "generations = 30")
        text = (text.replace("polish_iterations = 25", "polish_iterations = 40")
                .replace("stages = 1", "stages = 1\nrestarts = 4") + EXTRA)
    if "--one-template" in argv:
        text = one_template(text)
    starts = [a.split("=", 1)[1] for a in argv if a.startswith("--starts=")]
    if starts:
        text = text.replace("restarts = 4", f"restarts = {int(starts[0])}")
    integrator = [a.split("=", 1)[1] for a in argv if a.startswith("--integrator=")]
    if integrator:
        text = text.replace("[simulation]\n", f"[simulation]\nintegrator = \"{integrator[0]}\"\n")
    return text


STIFFER, TRUE_DAMPING, GAIN_SENSOR, GAIN = 1.15, 0.03, "S5_d", 1.05
CAL_RUNS = [(lane, v) for lane in (2.0, 6.0) for v in (10.0, 15.0, 20.0)]
FREE_VIBRATION = 1.0
"""Seconds of each calibration run's record after the truck has left (the bridge's free vibration,
which the road cannot explain)."""


def _sections(text: str) -> tuple[str, str]:
    """(the scenario's [bridge] and [road] head, the [[sensors]] blocks)."""
    head = text[:text.index("[[vehicles]]")]
    sensors = text[text.index("[[sensors]]"):text.index("[simulation]")]
    return head, sensors


def true_scenario(root: Path, text: str, built, argv) -> str:
    """The bridge the events come from: the scenario's, or (``--mis-modelled``) stiffer, more
    damped and with one sensor's gain off; with ``--unknown-road`` its road is seed 7 while the
    model believes seed 8."""
    import numpy as np

    from vbident.bridge.files import write_modal_npz
    from vbident.bridge.modal import ModalBridge
    if "--mis-modelled" not in argv:
        return text
    b = built.bridge
    true = ModalBridge(b.frequencies_hz * np.sqrt(STIFFER), np.full(b.n_modes, TRUE_DAMPING), b.x, b.y, b.shapes,
                       b.strain_shapes, b.quads, b.bottom_fibre)
    write_modal_npz(root / "true.npz", true)
    head, rest = text.split("[road]", 1)
    out = '[bridge]\nkind = "modal"\nfile = "true.npz"\n\n[road]' + rest
    return out.replace(f'name = "{GAIN_SENSOR}"', f'name = "{GAIN_SENSOR}"\ngain = {GAIN}', 1)


def calibrated_scenario(root: Path, text: str, true_built, argv, seed: int) -> tuple[str, dict]:
    """Calibrate the model of ``text`` from runs of the known paper truck on the true bridge
    (``true_built``); returns the monitor scenario on the calibrated model and a summary."""
    from vbident.bridge.files import write_modal_npz
    from vbident.calibrate import calibrate_scenario
    from vbident.csvfiles import write_responses_csv
    from vbident.scenario import load_scenario
    from vbident.sensors import add_noise
    from vbident.simulate import Crossing
    from vbident.vehicles import Vehicle

    truck = Vehicle("two_axle_3d", {}, speed=10.0).params
    names = [s.name for s in true_built.sensors]
    runs = ""
    for k, (lane, v) in enumerate(CAL_RUNS):
        veh = Vehicle("two_axle_3d", truck, speed=v, x0=-3.0, y=lane)
        cr = Crossing(true_built.bridge, [veh], true_built.sensors, true_built.road, dt=true_built.spec.simulation.dt,
                      **true_built.integration())
        cr = Crossing(true_built.bridge, [veh], true_built.sensors, true_built.road, dt=true_built.spec.simulation.dt,
                      duration=cr.duration + FREE_VIBRATION, **true_built.integration())
        data = add_noise(cr.simulate(record_states=False).responses[0], 0.02, seed=seed + k)
        write_responses_csv(root / f"run{k}.csv", cr.time, names, data)
        runs += f'\n[[calibrate.runs]]\nmeasured = "run{k}.csv"\nspeed = {v}\nx0 = -3.0\ny = {lane}\n'
    head, sensors = _sections(text)
    road = "unknown" if "--unknown-road" in argv else "known"
    update = '["stiffness", "damping", "gain"]' if "--mis-modelled" in argv else '[]'
    if "--no-gains" in argv and "--mis-modelled" in argv:
        update = '["stiffness", "damping"]'
    cal_text = (head + "[[vehicles]]\nmodel = \"two_axle_3d\"\nspeed = 10.0\nx0 = -3.0\ny = 2.0\n"
                + "".join(f"{n} = {x!r}\n" for n, x in truck.items()) + "\n" + sensors
                + "[simulation]\ndt = 0.002\n\n[calibrate]\nupdate = " + update
                + ("\nroad = true\n" if road == "unknown" else "\n") + runs)
    (root / "calibrate.toml").write_text(cal_text)
    from vbident.calibrate import as_modal
    built = load_scenario(root / "calibrate.toml")
    cal = calibrate_scenario(built, "calibrate.toml")
    write_modal_npz(root / "calibrated.npz", cal.bridge.bridge if cal.bridge is not None else as_modal(built.bridge))
    cal.influence.to_csv(root / "calibrated_influence.csv")
    rest = text.split("[road]", 1)[1]
    if cal.road is not None:
        cal.road.to_csv(root / "calibrated_road.csv")
        rest = '\nkind = "profile"\nfile = "calibrated_road.csv"\n\n' + rest[rest.index("[[vehicles]]"):]
    out = '[bridge]\nkind = "modal"\nfile = "calibrated.npz"\n\n[road]' + rest
    for n, g in cal.gains().items():
        out = out.replace(f'name = "{n}"', f'name = "{n}"\ngain = {g!r}', 1)
    out += '\n[bwim]\ninfluence_lines = "calibrated_influence.csv"\n'
    items = {it["label"]: round(it["to"], 4) for it in cal.bridge.items()} if cal.bridge is not None else {}
    if cal.road is not None:
        items["road J per run"] = [f"{a:.3g} -> {b:.3g}" for a, b in
                                   zip(cal.road.objective_initial_per_run, cal.road.objective_per_run)]
    summary = dict(items, road_simulations=cal.road.simulations if cal.road else 0)
    return out, summary


def main() -> None:
    import contextlib

    import numpy as np

    from vbident.monitor.accuracy import accuracy_class, confidence_class
    from vbident.monitor.cluster import SeparateCluster
    from vbident.monitor.run import monitor
    from vbident.monitor.store import Store
    from vbident.monitor.traffic import generate_traffic
    from vbident.scenario import load_scenario

    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    n = int(args[0]) if args else 200
    text = scenario_text(sys.argv)
    rows, fails, t_gen, t_run, counts, busy, sims = [], [], 0.0, 0.0, {}, 0.0, 0
    workers = next((int(a.split("=", 1)[1]) for a in sys.argv if a.startswith("--workers=")), None)
    remote = SeparateCluster(workers or 2) if "--scheduler" in sys.argv else contextlib.nullcontext()
    with tempfile.TemporaryDirectory() as tmp, remote as cluster:
        for k, road in enumerate("BCD"):
            root = Path(tmp) / road
            root.mkdir()
            scen = root / "slab.toml"
            model_text = text.replace("{road}", road)
            scen.write_text(model_text)
            share = n // 3 + (1 if k < n % 3 else 0)
            t0 = time.perf_counter()
            truth = root / "true.toml"
            truth.write_text(true_scenario(root, model_text, load_scenario(scen), sys.argv))
            if "--unknown-road" in sys.argv:                # the model believes another profile of the class
                model_text = model_text.replace("seed = 7", "seed = 8", 1)
                scen.write_text(model_text)
            true_built = load_scenario(truth)
            if "--calibrate" in sys.argv:
                t1 = time.perf_counter()
                cal_text, summary = calibrated_scenario(root, model_text, true_built, sys.argv, seed=100 * (k + 1))
                scen.write_text(cal_text)
                print(f"road {road}: calibrated in {time.perf_counter() - t1:.0f} s: {summary}")
            per_event = {"road_classes": (road,)} if "--per-event-road" in sys.argv else {}
            generate_traffic(root / "events", true_built, share, seed=1 + k, lanes=[2.0, 6.0],
                             bridge_id=f"slab{road}", **per_event)
            t_gen += time.perf_counter() - t0
            t0 = time.perf_counter()
            c = monitor(root / "events", scen, root / "r.sqlite",
                        scheduler=cluster.address if cluster is not None else None, workers=workers)
            t_run += time.perf_counter() - t0
            counts = {key: counts.get(key, 0) + c[key] for key in c}
            with Store(root / "r.sqlite") as s:
                rows += [dict(r) for r in s.rows("SELECT * FROM vehicles")]
                fails += [dict(r) for r in s.rows("SELECT error FROM events WHERE status='failed'")]
                done = s.rows("SELECT elapsed_s, evaluations FROM events")
                busy += sum(r["elapsed_s"] or 0.0 for r in done)
                sims += sum(r["evaluations"] or 0 for r in done)
    n_w = workers or 2
    mode = (f"separate scheduler + {n_w} worker processes" if cluster is not None
            else f"local cluster, {workers or 'one per core'} worker(s)")
    print(f"{n} events generated in {t_gen:.0f} s; monitor ({mode}): {counts} in {t_run:.0f} s "
          f"= {60 * n / t_run:.1f} events/min on 2 cores; {sims:,} simulations; the events' own time {busy:.0f} s "
          f"({busy / n:.2f} s per event, {60 * n * n_w / busy:.1f} events/min if nothing else took time)")
    if fails:
        print("failures:", fails[:3])

    bwim_key = "bwim_calibrated_gross_weight_N" if "--calibrate" in sys.argv else "bwim_gross_weight_N"

    def err(r, key):
        return None if r[key] is None else (r[key] - r["true_gross_weight_N"]) / r["true_gross_weight_N"] * 100

    def classes(e):
        if len(e) < 2:
            return "–"
        name, pi = confidence_class(e)
        return f"{accuracy_class(e)} / {name} (pi {pi:.3f})"

    label = "B-WIM (calibrated lines)" if "--calibrate" in sys.argv else "B-WIM (model lines)"
    print(f"| set | vehicles | ours mean / std (%) | ours class: empirical / COST 323 | {label} mean / std (%) | "
          f"{label} class: empirical / COST 323 |")
    print("|---|---|---|---|---|---|")
    single = [r for r in rows if r["event_id"] not in {q["event_id"] for q in rows if q["vehicle"] == 1}]
    groups = [("all", rows), ("single-vehicle events", single),
              ("two-vehicle events", [r for r in rows if r not in single]),
              ("speed < 20 m/s", [r for r in rows if r["speed_mps"] < 20]),
              ("speed >= 20 m/s", [r for r in rows if r["speed_mps"] >= 20]),
              ("speed >= 20 m/s, road C-D", [r for r in rows if r["speed_mps"] >= 20 and r["road_class"] in "CD"])]
    for rc in "BCD":
        groups.append((f"road {rc}", [r for r in rows if r["road_class"] == rc]))
    for name, g in groups:
        if not g:
            continue
        e = np.array([err(r, "gross_weight_N") for r in g])
        b = np.array([x for x in (err(r, bwim_key) for r in g) if x is not None])
        bt = f"{b.mean():+.2f} / {b.std():.2f}" if b.size else "–"
        print(f"| {name} | {len(g)} | {e.mean():+.2f} / {e.std():.2f} | {classes(e)} | {bt} | "
              f"{classes(b) if b.size else '–'} |")


if __name__ == "__main__":
    main()
