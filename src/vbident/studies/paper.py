"""The paper's case studies (Section 4, Tables 2-10, Figs. 5-7) and a synthetic field study
after Section 5 (Table 11), run by ``vbident reproduce``.

Common setting (Section 4): the 12 m x 8 m x 0.3 m slab, E = 210 GPa as printed, 50 modes as
truth; SDOF vehicle M = 5,000 kg, K = 1.0e6 N/m, C = 500 N s/m at 10 m/s along route R2
(y = 2 m); "good" road (ISO class B, seed 1); stations of Table 1; dt = 1 ms; bounds 0.1x-10x
the true values, initial population around one third of them. Each case changes one factor.
The "measured" data are simulated with the true parameters (and noise where stated); the
identification model is the same except where the table studies a model difference (Table 2:
fewer modes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from vbident.bridge import fe
from vbident.identify import Parameter, Settings, identify
from vbident.road import iso8608_road, roughness_of_class
from vbident.sensors import Sensor, add_noise
from vbident.simulate import Crossing
from vbident.vehicles import Vehicle

STATIONS = {"S1": (3.2, 2.0), "S2": (6.0, 2.0), "S4": (3.2, 4.0), "S5": (6.0, 4.0)}   # Table 1
ROUTES = {"R1": 1.0, "R2": 2.0, "R3": 4.0, "R4": 6.0}
SDOF = {"mass": 5000.0, "stiffness": 1.0e6, "damping": 500.0}
RESPONSES = {"deflection": "displacement", "acceleration": "acceleration", "strain": "strain"}
CONTINUATION = (4.0, 5.0, 6.0, 7.0, 8.0, 10.0, 12.0, 14.0, 17.0, 20.0, 25.0)
"""The truck's frequency-continuation ladder (Hz): the first band holds the body modes
(1-3 Hz) and not the wheel hop (~10 Hz, next to the slab's 9.06 Hz)."""
TRUCK_PARAMS = ["body_mass", "pitch_inertia", "roll_inertia", "wheel_mass", "k_susp_front", "k_susp_rear",
                "c_susp_front", "c_susp_rear", "k_tyre_front", "k_tyre_rear"]

# the paper's identification errors (%), Tables 2-10: {case: {response: [M, K, C]}} or per parameter
PAPER = {
    "2": {"5 modes": {"deflection": [1.354, 4.408, 331.640], "acceleration": [1.440, 4.125, 9.664],
                      "strain": [0.584, 78.696, 90.000]},
          "10 modes": {"deflection": [0.542, 0.140, 90.000], "acceleration": [6.080, 2.486, 63.524],
                       "strain": [1.500, 55.940, 90.000]},
          "20 modes": {"deflection": [0.040, 0.944, 34.200], "acceleration": [0.000, 0.002, 0.004],
                       "strain": [0.280, 1.538, 96.400]}},
    "3": {"S1": {"deflection": [0, 0, 0.006], "acceleration": [0, 0, 0.005], "strain": [0, 0, 0.001]},
          "S2": {"deflection": [0, 0, 0.009], "acceleration": [0, 0, 0.001], "strain": [0, 0, 0.003]},
          "S4": {"deflection": [0, 0, 0.005], "acceleration": [0, 0, 0.003], "strain": [0, 0, 0.000]},
          "S5": {"deflection": [0, 0, 0.002], "acceleration": [0, 0, 0.000], "strain": [0, 0, 0.009]}},
    "4": {"5 m/s": {"deflection": [0, 0, 0.003], "acceleration": [0, 0, 0.001], "strain": [0, 0, 0.008]},
          "10 m/s": {"deflection": [0, 0, 0.004], "acceleration": [0, 0, 0.005], "strain": [0, 0, 0.008]},
          "20 m/s": {"deflection": [0, 0, 0.006], "acceleration": [0, 0, 0.003], "strain": [0, 0, 0.004]}},
    "5": {"R1": {"deflection": [0, 0, 0.001], "acceleration": [0, 0, 0.007], "strain": [0, 0, 0.001]},
          "R2": {"deflection": [0, 0, 0.002], "acceleration": [0, 0, 0.007], "strain": [0, 0, 0.009]},
          "R3": {"deflection": [0, 0, 0.005], "acceleration": [0, 0, 0.010], "strain": [0, 0, 0.002]}},
    "6": {"two vehicles": {"deflection": [0.008, 0.034, 0.089, 0.009, 0.009, 0.016],
                           "acceleration": [0.008, 0.031, 0.080, 0.002, 0.042, 0.059],
                           "strain": [0.008, 0.046, 0.078, 0.003, 0.012, 0.028]}},
    "7": {"three vehicles": {"deflection": [0.015, 0.289, 0.556, 0.064, 0.042, 0.400, 0.080, 0.129, 1.452],
                             "acceleration": [0.099, 0.302, 1.993, 0.008, 0.292, 0.270, 0.098, 0.400, 0.425],
                             "strain": [0.031, 0.225, 0.792, 0.023, 0.155, 1.531, 0.022, 0.163, 0.171]}},
    "8": {"two-axle truck": {"acceleration": [0.01, 1.43, 0.72, 0.45, 1.07, 0.92, 0.50, 0.53, 0.22, 0.20],
                             "deflection": [0.00, 0.02, 0.09, 0.06, 0.05, 0.01, 0.05, 0.11, 0.03, 0.06],
                             "strain": [0.03, 0.07, 0.11, 0.19, 0.12, 0.01, 0.04, 0.14, 0.24, 0.12]}},
    "9": {"good": {"deflection": [0, 0, 0.006], "acceleration": [0, 0, 0.004], "strain": [0, 0, 0.005]},
          "average": {"deflection": [0, 0, 0.004], "acceleration": [0, 0, 0.004], "strain": [0, 0, 0.001]},
          "poor": {"deflection": [0, 0, 0.005], "acceleration": [0, 0, 0.009], "strain": [0, 0, 0.005]}},
    "10": {"1 %": {"deflection": [1.200, 0.406, 60.800], "acceleration": [1.060, 1.131, 2.200],
                   "strain": [1.120, 0.848, 174.400]},
           "5 %": {"deflection": [3.680, 3.786, 63.000], "acceleration": [3.940, 4.408, 3.200],
                   "strain": [3.680, 4.125, 169.600]},
           "10 %": {"deflection": [10.080, 2.147, 150.400], "acceleration": [5.220, 4.408, 9.000],
                    "strain": [8.800, 10.678, 99.200]}},
}
TABLE_TITLES = {"2": "number of modes in the model (truth: 50)", "3": "measurement stations",
                "4": "vehicle speeds", "5": "travelling routes", "6": "two vehicles on R1, 4 m apart",
                "7": "three vehicles: two side by side on R1 and R4, a third 4 m ahead on R1",
                "8": "full-scale two-axle truck at 10 m/s, S5", "9": "road surface condition",
                "10": "measurement noise"}


@dataclass
class Case:
    table: str
    case: str
    vehicles: list                     # [(model, params, x0, y)]
    station: str = "S5"
    speed: float = 10.0
    road_class: str = "good"
    model_modes: int | None = None     # modes of the identification model (Table 2)
    noise: float = 0.0
    identify: list = field(default_factory=list)    # parameter names per vehicle
    settings: dict = field(default_factory=dict)
    responses: tuple = ("deflection", "acceleration", "strain")


def paper_cases(quick: bool = False) -> list[Case]:
    """Every case of Tables 2-10 (``quick``: one or two per table, single response)."""
    sd = [("sdof", SDOF, 0.0, ROUTES["R2"])]
    ident = [list(SDOF)]
    cases = []
    for n in ((10, 20) if quick else (5, 10, 20)):
        cases.append(Case("2", f"{n} modes", sd, model_modes=n, identify=ident))
    for s in (("S5",) if quick else ("S1", "S2", "S4", "S5")):
        cases.append(Case("3", s, sd, station=s, identify=ident))
    for v in (() if quick else (5.0, 10.0, 20.0)):
        cases.append(Case("4", f"{v:g} m/s", sd, speed=v, identify=ident))
    for r in (() if quick else ("R1", "R2", "R3")):
        cases.append(Case("5", r, [("sdof", SDOF, 0.0, ROUTES[r])], identify=ident))
    if not quick:
        cases.append(Case("6", "two vehicles", [("sdof", SDOF, 0.0, 1.0), ("sdof", SDOF, -4.0, 1.0)],
                          identify=ident * 2, settings=dict(population=60, generations=60)))
        cases.append(Case("7", "three vehicles", [("sdof", SDOF, -4.0, 1.0), ("sdof", SDOF, -4.0, 6.0),
                                                  ("sdof", SDOF, 0.0, 1.0)],
                          identify=ident * 3, settings=dict(population=80, generations=60)))
    cases.append(Case("8", "two-axle truck", [("two_axle_3d", {}, 0.0, ROUTES["R2"])],
                      identify=[TRUCK_PARAMS],
                      settings=dict(population=40, generations=40, restarts=4, target=1e-20,
                                    continuation=CONTINUATION),
                      responses=("acceleration",) if quick else ("acceleration", "deflection", "strain")))
    for rc in (() if quick else ("good", "average", "poor")):
        cases.append(Case("9", rc, sd, road_class=rc, identify=ident))
    for lv in ((0.05,) if quick else (0.01, 0.05, 0.10)):
        cases.append(Case("10", f"{100 * lv:g} %", sd, noise=lv, identify=ident))
    if quick:
        for c in cases:
            if c.table != "8":
                c.responses = ("deflection",)
    return cases


def _sensors() -> list[Sensor]:
    out = []
    for s, (x, y) in STATIONS.items():
        for r, kind in RESPONSES.items():
            out.append(Sensor(f"{s}_{r}", kind, x, y))
    return out


def run_case(case: Case, slab, seed: int = 1) -> list[dict]:
    """Identify the case from each of its responses; one row per identified parameter."""
    vehicles = [Vehicle(m, p, speed=case.speed, x0=x0, y=y, label=f"v{i}")
                for i, (m, p, x0, y) in enumerate(case.vehicles)]
    road = iso8608_road(roughness_of_class(case.road_class), seed=1)
    sensors = _sensors()
    truth = Crossing(slab, vehicles, sensors, road, dt=1e-3)
    clean = truth.simulate().responses[0]
    model_bridge = slab if case.model_modes is None else slab.truncated(case.model_modes)
    model = Crossing(model_bridge, vehicles, sensors, road, dt=1e-3, duration=truth.duration)
    rows = []
    for response in case.responses:
        name = f"{case.station}_{response}"
        k = [s.name for s in sensors].index(name)
        measured = clean[[k]]
        if case.noise:
            measured = add_noise(measured, case.noise, seed=seed)
        params = [Parameter(i, n, 0.1 * v.value(n), 10 * v.value(n), initial=v.value(n) / 3, true=v.value(n))
                  for i, (v, names) in enumerate(zip(vehicles, case.identify)) for n in names]
        t0 = time.perf_counter()
        res = identify(model, params, [name], measured, Settings(seed=seed, **case.settings))
        elapsed = time.perf_counter() - t0
        paper = PAPER.get(case.table, {}).get(case.case, {}).get(response)
        for j, p in enumerate(res.parameters):
            rows.append({"table": case.table, "case": case.case, "response": response, "vehicle": p.vehicle,
                         "parameter": p.name, "true": p.true, "identified": p.value, "error_pct": p.error_pct,
                         "std": p.std, "relative_std": p.relative_std,
                         "paper_error_pct": None if paper is None else _paper_error(case, paper, j),
                         "evaluations": res.evaluations, "elapsed_s": elapsed})
    return rows


def _paper_error(case: Case, paper: list, j: int):
    """The paper's error for the j-th identified parameter (M, K, C per vehicle, in order)."""
    return paper[j] if j < len(paper) else None


def sensitivity_study(slab, out_dir):
    """Figs. 5-7: responses at S5 with each of M, K, C raised by 10 %."""
    from vbident.sensitivity import plot_sensitivity, sensitivity
    car = Vehicle("sdof", SDOF, speed=10.0, y=ROUTES["R2"])
    s = [Sensor(f"S5_{r}", kind, *STATIONS["S5"]) for r, kind in RESPONSES.items()]
    cr = Crossing(slab, [car], s, iso8608_road(roughness_of_class("good"), seed=1), dt=1e-3)
    res = sensitivity(cr, [(0, "mass"), (0, "stiffness"), (0, "damping")])
    plot_sensitivity(out_dir / "figs5-7_sensitivity.png", res, title="Figs. 5-7: each parameter +10 %")
    return res


def paper_slab():
    return fe.slab_bridge(fe.SlabModel())
