"""The synthetic field study (docs/reproduction.md, Table 11) on the wrong bridge model, before
and after calibration (prints the numbers; not a test).

Truth: the strain-updated Cypress Bayou girder model (30 modes), the three-axle dump truck on
Lane 1, average road (seed 2), 2 % noise at the seven girder stations (deflection and strain).
The engineer's model: the deflection-updated material set (fundamental 5.37 Hz against the
truth's 6.24 Hz, and other mode shapes). Calibration: three runs of the known three-axle truck
at 8, 12 and 16 m/s on the truth; ``vbident.calibrate`` with the items given on the command
line (``update_modes`` second). Then the field truck at 10 m/s is identified on the
deflection-updated model and on the calibrated one: the two-axle simplification below 3 Hz and
the three-axle model, from deflection and from strain.

    python benchmarks/bench_calibrate_field.py stiffness,mass,damping 5
    python benchmarks/bench_calibrate_field.py fe:deck_modulus,fe:girder_modulus,fe:bearing_modulus,fe:deck_density

``fe:<input>`` items rebuild the finite-element model with that input updated (the girder
model's moduli, densities, section properties; vbident.calibrate.fe_parameters).
"""

from __future__ import annotations

import sys
import time

from vbident.bridge import fe
from vbident.calibrate import Calibration, Run, calibrate
from vbident.identify import Parameter, Settings, identify
from vbident.road import iso8608_road, roughness_of_class
from vbident.sensors import add_noise
from vbident.simulate import Crossing
from vbident.studies.field import (DEFLECTION_UPDATED, LANE_Y, QUASI_STATIC_HZ, STRAIN_UPDATED, TANDEM_PARAMS,
                                   stations)
from vbident.studies.paper import TRUCK_PARAMS
from vbident.vehicles import MODELS, Vehicle


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    update = (argv[0] if argv else "stiffness,mass,damping").split(",")
    update_modes = int(argv[1]) if len(argv) > 1 else 5
    truth_bridge, other = fe.girder_bridge(STRAIN_UPDATED), fe.girder_bridge(DEFLECTION_UPDATED)
    sensors = stations(STRAIN_UPDATED)
    names = [s.name for s in sensors]
    road = iso8608_road(roughness_of_class("average"), seed=2)
    runs = []
    for k, v in enumerate((8.0, 12.0, 16.0)):
        truck = Vehicle("three_axle_3d", {}, speed=v, x0=0.0, y=LANE_Y)
        tr = Crossing(truth_bridge, [truck], sensors, road, dt=1e-3)
        measured = add_noise(tr.simulate().responses[0], 0.02, seed=10 + k)
        runs.append(Run(f"run{k + 1}", Crossing(other, [truck], sensors, road, dt=1e-3, duration=tr.duration),
                        measured))
    t0 = time.perf_counter()
    fe_model = DEFLECTION_UPDATED if any(u.startswith("fe:") for u in update) else None
    res = calibrate(Calibration(other, runs, names, update, update_modes=update_modes, fe_model=fe_model))
    for it in res.items():
        if it["item"] == "fe":
            print(f"{it['label']}: {it['input_from']:.4g} -> {it['input_to']:.4g} (truth "
                  f"{getattr(STRAIN_UPDATED, it['label'][3:]):.4g}), std {100 * it['relative_std']:.2g} %")
    print(f"# calibration ({', '.join(update)}, update_modes {update_modes}) from 3 runs: "
          f"{time.perf_counter() - t0:.0f} s, {res.evaluations} simulations, "
          f"J {sum(res.objective_initial_per_run):.3g} -> {res.objective:.3g}"
          + (f", continuation {', '.join(f'{c:.3g}' for c in res.continuation)} Hz" if res.continuation else ""))
    print("frequencies (Hz): truth", truth_bridge.frequencies_hz[:5].round(3), "model", other.frequencies_hz[:5].round(3),
          "calibrated", res.bridge.frequencies_hz[:5].round(3))
    truck = Vehicle("three_axle_3d", {}, speed=10.0, x0=0.0, y=LANE_Y, label="truck")
    truth = Crossing(truth_bridge, [truck], sensors, road, dt=1e-3)
    noisy = add_noise(truth.simulate().responses[0], 0.02, seed=1)
    two = MODELS["two_axle_3d"].parameters
    three = MODELS["three_axle_3d"].parameters
    print("\n| identification model | bridge model | response | gross weight error | J |")
    print("|---|---|---|---|---|")
    for mname, model, true, lowpass in (
            (f"two-axle below {QUASI_STATIC_HZ:g} Hz", "two_axle_3d", {n: two[n] for n in TRUCK_PARAMS}, QUASI_STATIC_HZ),
            ("three-axle", "three_axle_3d", {n: three[n] for n in TANDEM_PARAMS}, None)):
        for bname, bridge in (("deflection-updated", other), ("calibrated", res.bridge)):
            cr = Crossing(bridge, [Vehicle(model, {}, speed=10.0, y=LANE_Y)], sensors, road, dt=1e-3,
                          duration=truth.duration)
            for response in ("deflection", "strain"):
                sel = [i for i, n in enumerate(names) if n.endswith(response)]
                params = [Parameter(0, n, 0.1 * v, 10 * v, initial=v / 3, true=v) for n, v in true.items()]
                r = identify(cr, params, [names[i] for i in sel], noisy[sel],
                             Settings(seed=1, population=40, generations=40, stages=2, lowpass=lowpass))
                g, gt = r.gross_weight[0]["value_N"], truck.gross_weight()
                print(f"| {mname} | {bname} | {response} | {100 * (g - gt) / gt:+.2f} % | {r.objective:.3g} |",
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
