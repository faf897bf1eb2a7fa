"""A synthetic field study after Section 5 (no measured data is available): the Cypress Bayou
girder span, the three-axle dump truck (80.0 / 95.6 / 95.6 kN, tandem 1.2 m) crossing Lane 1 on
a rough road, measured with noise at the seven girder stations (0.305 m from midspan, S1-S7),
identified with the paper's two-axle simplification and with the three-axle model, on the
bridge model that generated the data and on the other updated material set (model error).
Table 11's layout plus gross vehicle weight.

The two-axle simplification is fitted twice: on the full record (its residual stays at
J = 0.8-2.7: the equivalent axle enters the span at once where the tandem's two axles enter
0.12 s apart, about 3/4 of the bridge's 6.24 Hz period, so the free vibration it excites is a
different one, and the least-squares compromise underestimates the weight by 21-25 % from
strain) and on the quasi-static band below ``QUASI_STATIC_HZ`` = 3 Hz, half the bridge's
fundamental frequency (``Settings.lowpass``), which carries the axle loads but not the free
vibration the simplified model gets wrong.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from vbident.bridge import fe
from vbident.identify import Parameter, Settings, identify
from vbident.road import iso8608_road, roughness_of_class
from vbident.sensors import Sensor, add_noise
from vbident.simulate import Crossing
from vbident.studies.paper import TRUCK_PARAMS
from vbident.vehicles import MODELS, Vehicle

STRAIN_UPDATED = fe.GirderModel()
DEFLECTION_UPDATED = fe.GirderModel(deck_modulus=24.77e9, girder_modulus=27.67e9, diaphragm_modulus=10.0e9,
                                    deck_density=2705.0, bearing_modulus=33.06e6)
LANE_Y = 4.0
QUASI_STATIC_HZ = 3.0
TANDEM_PARAMS = ["body_mass", "pitch_inertia", "roll_inertia", "wheel_mass_front", "wheel_mass_rear",
                 "k_susp_front", "k_susp_rear", "c_susp_front", "c_susp_rear", "k_tyre_front", "k_tyre_rear"]


def stations(model: fe.GirderModel) -> list[Sensor]:
    x = model.span / 2 - 0.305
    out = []
    for g, y in enumerate(model.girder_y):
        out.append(Sensor(f"S{g + 1}_deflection", "displacement", x, float(y)))
        out.append(Sensor(f"S{g + 1}_strain", "strain", x, float(y)))
    return out


def run_field(quick: bool = False, seed: int = 1, noise: float = 0.02) -> tuple[list[dict], dict]:
    """Rows (model, bridge, response, parameter, true, identified, error) and the data for Fig. 13."""
    truth_bridge = fe.girder_bridge(STRAIN_UPDATED)
    other_bridge = fe.girder_bridge(DEFLECTION_UPDATED)
    sensors = stations(STRAIN_UPDATED)
    road = iso8608_road(roughness_of_class("average"), seed=2)
    truck = Vehicle("three_axle_3d", {}, speed=10.0, x0=0.0, y=LANE_Y, label="truck")
    truth = Crossing(truth_bridge, [truck], sensors, road, dt=1e-3)
    clean = truth.simulate().responses[0]
    noisy = add_noise(clean, noise, seed=seed)
    two_axle = MODELS["two_axle_3d"].parameters
    two = ("two_axle_3d", {n: two_axle[n] for n in TRUCK_PARAMS})
    models = {
        "two-axle (paper)": (*two, None),
        f"two-axle (paper), below {QUASI_STATIC_HZ:g} Hz": (*two, QUASI_STATIC_HZ),
        "three-axle": ("three_axle_3d", {n: MODELS["three_axle_3d"].parameters[n] for n in TANDEM_PARAMS}, None),
    }
    bridges = {"strain-updated (data's)": truth_bridge, "deflection-updated (model error)": other_bridge}
    responses = ("deflection",) if quick else ("deflection", "strain")
    rows, fig13 = [], {}
    settings = (Settings(seed=seed, population=40, generations=40, stages=2) if quick
                else Settings(seed=seed, population=80, generations=60, stages=3))
    for (mname, (model, true, lowpass)) in models.items():
        for bname, bridge in bridges.items():
            if quick and (mname == "three-axle" or lowpass) and bname.startswith("deflection"):
                continue
            guess = Vehicle(model, {}, speed=10.0, y=LANE_Y, label="truck")
            cr = Crossing(bridge, [guess], sensors, road, dt=1e-3, duration=truth.duration)
            for response in responses:
                names = [s.name for s in sensors if s.name.endswith(response)]
                sel = [[s.name for s in sensors].index(n) for n in names]
                params = [Parameter(0, n, 0.1 * v, 10 * v, initial=v / 3, true=v) for n, v in true.items()]
                t0 = time.perf_counter()
                res = identify(cr, params, names, noisy[sel], replace(settings, lowpass=lowpass))
                elapsed = time.perf_counter() - t0
                gvw = res.gross_weight[0]["value_N"]
                for p in res.parameters:
                    rows.append({"table": "11", "case": f"{mname}, {bname}", "response": response, "vehicle": 0,
                                 "parameter": p.name, "true": p.true, "identified": p.value,
                                 "error_pct": p.error_pct, "std": p.std, "relative_std": p.relative_std,
                                 "paper_error_pct": None, "evaluations": res.evaluations, "elapsed_s": elapsed})
                rows.append({"table": "11", "case": f"{mname}, {bname}", "response": response, "vehicle": 0,
                             "parameter": "gross_vehicle_weight", "true": truck.gross_weight(), "identified": gvw,
                             "error_pct": abs(gvw - truck.gross_weight()) / truck.gross_weight() * 100,
                             "std": res.gross_weight[0]["std_N"], "relative_std": res.gross_weight[0]["std_N"] / gvw,
                             "paper_error_pct": {"deflection": 3.83, "strain": 2.45}[response]
                             if mname.startswith("two") and bname.startswith("strain") else None,
                             "objective": res.objective,
                             "evaluations": res.evaluations, "elapsed_s": elapsed})
                if mname == "two-axle (paper)" and bname.startswith("strain") and response == "deflection":
                    values = np.array([[p.value for p in res.parameters]])
                    rec = cr.simulate(values, names=[(0, p.name) for p in res.parameters], record_states=False)
                    k = [s.name for s in sensors].index("S4_deflection")
                    ks = [s.name for s in sensors].index("S4_strain")
                    fig13 = {"time": truth.time, "S4_deflection": (noisy[k], rec.responses[0, k]),
                             "S4_strain": (noisy[ks], rec.responses[0, ks])}
    return rows, fig13
