"""Identification with a wrong bridge model, before and after calibration (prints a table; not a
test).

The true bridge: the 30 m beam of tests/vbi_cases.py, 15 % stiffer and twice as damped (2 %)
as the engineer's model (1 %), 6 modes. Every "measured" record comes from the independent
reference solver tests/reference_vbi.py on the true bridge, with 2 % noise.

1. Calibration: two runs of a known calibration vehicle (the half car of tests/vbi_cases.py,
   every parameter known) at 14 and 20 m/s, class B road; ``vbident.calibrate`` updates
   ``stiffness`` and ``damping`` of the nominal model.
2. Identification of a truck of unknown mass: the same half car with a 30 % heavier body
   (13,000 kg), its body mass, pitch inertia and the four springs identified from midspan
   displacement + acceleration at 17 m/s (restarts = 3), on (a) the nominal model, (b) the
   calibrated model, (c) the true bridge (sampled to its modal form like the calibrated one).

    python benchmarks/bench_calibrate.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))     # the repository's tests package

from tests import reference_vbi as rv  # noqa: E402
from tests import vbi_cases as vc  # noqa: E402
from tests.test_identify_independent import independent  # noqa: E402
from vbident import BeamBridge, Crossing, add_noise, iso8608_road  # noqa: E402
from vbident.calibrate import Calibration, Run, calibrate  # noqa: E402
from vbident.identify import Parameter, Settings, identify  # noqa: E402
from vbident.road import roughness_of_class  # noqa: E402

MODES = 6
SENSORS = [("mid_d", "displacement", 15.0), ("mid_a", "acceleration", 15.0)]
UNKNOWN = ("body_mass", "pitch_inertia", "k_susp_front", "k_susp_rear", "k_tyre_front", "k_tyre_rear")


def main() -> int:
    road = iso8608_road(roughness_of_class("B"), seed=1, harmonics=vc.ROAD_HARMONICS, n_max=2.83)
    nominal = BeamBridge(**vc.BEAM_30, modes=MODES, damping_ratio=0.01)
    true_b = dict(vc.BEAM_30, youngs_modulus=1.15 * vc.BEAM_30["youngs_modulus"])
    reference = rv.AnalyticBeam(**true_b, modes=MODES, damping_ratio=0.02)
    true_model = BeamBridge(**true_b, modes=MODES, damping_ratio=0.02).to_modal()
    runs = []
    for k, v in enumerate((14.0, 20.0)):
        cr, meas = independent(nominal, reference, "half_car", vc.HALF_CAR, SENSORS, road, speed=v)
        runs.append(Run(f"run{k + 1}", cr, add_noise(meas, 0.02, seed=k + 1)))
    t0 = time.perf_counter()
    res = calibrate(Calibration(nominal, runs, [s[0] for s in SENSORS], ["stiffness", "damping"]))
    print(f"# calibration from 2 runs: {time.perf_counter() - t0:.1f} s, {res.evaluations} simulations")
    for it in res.items():
        print(f"  {it['label']}: {it['from']:.4g} -> {it['to']:.5g} +- {it['std']:.2g}")
    calibrated = res.bridge
    truck = dict(vc.HALF_CAR, body_mass=13000.0)
    crossing, measured = independent(nominal, reference, "half_car", truck, SENSORS, road, speed=17.0)
    measured = add_noise(measured, 0.02, seed=7)
    true_w = crossing.vehicles[0].gross_weight()
    print("\n| bridge model | gross weight error | body mass error | J | seconds |")
    print("|---|---|---|---|---|")
    for label, bridge in (("nominal (15 % too soft, half the damping)", nominal), ("calibrated", calibrated),
                          ("true bridge", true_model)):
        cr = Crossing(bridge, crossing.vehicles, crossing.sensors, road, dt=1e-3, duration=crossing.duration)
        params = [Parameter(0, n, 0.1 * truck[n], 10 * truck[n], initial=truck[n] / 3, true=truck[n]) for n in UNKNOWN]
        t0 = time.perf_counter()
        out = identify(cr, params, [s[0] for s in SENSORS], measured, Settings(restarts=3))
        w = out.gross_weight[0]["value_N"]
        body = next(p for p in out.parameters if p.name == "body_mass")
        print(f"| {label} | {100 * (w - true_w) / true_w:+.2f} % | {body.error_pct:.2f} % | {out.objective:.3g} | "
              f"{time.perf_counter() - t0:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
