"""Identification on data vbident did not compute.

Every test in tests/test_identify.py fits data from vbident's own simulator, so its discretisation
error cancels. Here the "measured" responses come from tests/reference_vbi.py -- an independent
solver of the same equations (its own beam, vehicle matrices and DOP853 integration with tight
tolerances, accelerations from the equations of motion) -- sampled at vbident's 1 ms output
times; vbident identifies with what a user gets by default: the default integrator
(``exact``), dt = 1 ms, the optimiser's documented defaults (``Settings()``: DE, population 40,
40 generations, 3 stages, least-squares polish; docs/identification.md), bounds 0.1x-10x the true
values and initial population around one third of them (the paper's Section 3). The half car
adds the documented restarts: single starts find its best basin four times in five.

Cases (bridge and vehicle data from tests/vbi_cases.py, shared with the reference-solver tests):

* the paper's SDOF vehicle (M = 5000 kg, K = 1e6 N/m, C = 500 N s/m, 10 m/s) on the paper's
  12 m slab as a beam, twice: the issue's case (5 modes, smooth road, station x = 5 m) and the
  paper's (10 modes -- the top three above the 500 Hz Nyquist rate of the step, where the exact
  integrator splits off the quasi-static part --, ISO class B road, x = 6 m); from the
  displacement, the acceleration and the strain alone;
* the half car of docs/vehicles.md on the 30 m beam (12 modes, 1 % damping) at 20 m/s on a class
  B road, six parameters from midspan acceleration + displacement (the exact integrator's
  default substeps for that road and speed: 2 per 1 ms);
* the paper's two-axle 3D truck off the centre line on a plate whose mode shapes depend on y
  (see its test for why nine parameters, not ten);
* the SDOF with 5 % noise over twelve noise seeds: the reported standard deviation describes
  the actual scatter.

Each identifying model has the same modes as the reference: what is tested is the time
integration, not modal truncation (truncation is the user's choice of modes: docs/validation.md).
The roads are synthesised with ``vbi_cases.ROAD_HARMONICS`` bands (the reference sums every
cosine in every right-hand side); every random thing is seeded. benchmarks/
bench_identify_independent.py prints the same identifications with ``integrator="newmark"``.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests import reference_vbi as rv
from tests import vbi_cases as vc
from vbident import BeamBridge, Crossing, Sensor, Vehicle, add_noise, iso8608_road
from vbident.identify import POORLY_IDENTIFIED, Parameter, Settings, identify
from vbident.road import roughness_of_class
from vbident.studies.paper import TRUCK_PARAMS

SDOF = {"mass": 5000.0, "stiffness": 1.0e6, "damping": 500.0}
HALF_CAR_UNKNOWNS = ("body_mass", "pitch_inertia", "k_susp_front", "k_susp_rear", "k_tyre_front", "k_tyre_rear")
TRUCK_NINE = tuple(n for n in TRUCK_PARAMS if n != "roll_inertia")


def class_b_road(n_max: float = 4.0):
    """ISO 8608 class B ("good"), seed 1, vbident's cut-offs 0.01 .. n_max cycle/m."""
    return iso8608_road(roughness_of_class("B"), seed=1, harmonics=vc.ROAD_HARMONICS, n_max=n_max)


def paper_parameters(true: dict, names) -> list[Parameter]:
    """Bounds 0.1x-10x of the true values, initial values one third of them (Section 3)."""
    return [Parameter(0, n, 0.1 * true[n], 10.0 * true[n], initial=true[n] / 3.0, true=true[n]) for n in names]


def independent(bridge, ref_bridge, model: str, params: dict, sensors, road, *, speed: float, y: float = 0.0):
    """vbident's Crossing with every default (integrator, dt = 1 ms) and the reference
    solver's responses (S, T) at the crossing's output times."""
    crossing = Crossing(bridge, [Vehicle(model, dict(params), speed=speed, y=y)],
                        [Sensor(*s) for s in sensors], road, dt=1e-3)       # the exact integrator
    ref = rv.solve(ref_bridge, [rv.vehicle(model, params, speed=speed, y=y)], crossing.time, road,
                   [rv.Station(*s) for s in sensors])
    return crossing, ref.responses


def own_misfit(crossing, measured) -> np.ndarray:
    """Normalised RMS difference per channel between vbident's own simulation of the true
    vehicle and the independent data: what the identification has to live with."""
    own = crossing.simulate().responses[0]
    return np.array([rv.nrms(own[i], measured[i]) for i in range(measured.shape[0])])


def errors(result) -> dict[str, float]:
    return {p.name: p.error_pct for p in result.parameters}


def with_integrator(crossing, integrator: str):
    """The same crossing with another integrator (and its default substeps)."""
    return Crossing(crossing.bridge, crossing.vehicles, crossing.sensors, crossing.road, dt=crossing.dt,
                    duration=crossing.duration, integrator=integrator)


# ----------------------------------------------------------------------------- the data
SDOF_CASES = {
    # the issue's: Newmark identified K 6.7 % and C 3.8 % off from this displacement, and M 10.8 %,
    # K 18.9 %, C 90 % off from this acceleration
    "issue_5_modes_smooth": dict(modes=5, x=5.0, road=None),
    # the paper's setting: good road, station at midspan, 10 modes (modes 8-10 above 500 Hz)
    "paper_10_modes_class_b": dict(modes=10, x=6.0, road="B"),
}
CHANNELS = ("displacement", "acceleration", "strain")


def sdof_case(name: str):
    """(crossing, measured) of one of SDOF_CASES, sensors named after CHANNELS."""
    c = SDOF_CASES[name]
    sensors = [(kind, kind, c["x"]) for kind in CHANNELS]
    return independent(BeamBridge(**vc.SLAB_BEAM, modes=c["modes"]), rv.AnalyticBeam(**vc.SLAB_BEAM, modes=c["modes"]),
                       "sdof", SDOF, sensors, class_b_road() if c["road"] else None, speed=10.0)


HALF_CAR_SENSORS = ("mid_a", "mid_d")


def half_car_case(road):
    """(crossing, measured): the docs' half car at 20 m/s over the 30 m beam (12 modes, 1 %)."""
    sensors = [("mid_a", "acceleration", 15.0), ("mid_d", "displacement", 15.0)]
    return independent(BeamBridge(**vc.BEAM_30, modes=12, damping_ratio=0.01),
                       rv.AnalyticBeam(**vc.BEAM_30, modes=12, damping_ratio=0.01),
                       "half_car", vc.HALF_CAR, sensors, road, speed=20.0)


def truck_case(n_max: float = 2.83):
    """(crossing, measured): the paper's truck on route R2 of the slab as a Navier plate
    (concrete E = 21 GPa, 20 modes), 10 m/s, class B road to n_max cycle/m, S5 acceleration."""
    plate = rv.NavierPlate(**vc.PLATE, modes=20, damping_ratio=0.0)
    return independent(plate, plate, "two_axle_3d", vc.PAPER_TRUCK, [("S5_a", "acceleration", 6.0, 4.0)],
                       class_b_road(n_max=n_max), speed=10.0, y=2.0)


@pytest.fixture(scope="module")
def sdof_data():
    return {name: sdof_case(name) for name in SDOF_CASES}


# ----------------------------------------------------------------------------- 1. SDOF
@pytest.mark.parametrize("channel", CHANNELS)
@pytest.mark.parametrize("case", list(SDOF_CASES))
def test_sdof_from_each_response_on_independent_data(sdof_data, case, channel):
    """M and K within 0.05 %, C within 1 %, from one response of one station."""
    crossing, measured = sdof_data[case]
    k = CHANNELS.index(channel)
    # the data are not vbident's own: its simulation of the true vehicle differs (1.5e-6 to
    # 7.5e-4 here, far above round-off, so nothing cancels)
    misfit = own_misfit(crossing, measured)[k]
    assert 1e-8 < misfit < 2e-3, misfit
    res = identify(crossing, paper_parameters(SDOF, SDOF), [channel], measured[[k]], Settings())
    err = errors(res)
    assert err["mass"] < 0.05 and err["stiffness"] < 0.05 and err["damping"] < 1.0, (case, channel, err)


# ----------------------------------------------------------------------------- 2. half car
def test_half_car_six_parameters_on_independent_data():
    """The half car of docs/vehicles.md (10 t body, 20 t m^2, suspensions and tyres 1e6 N/m and
    1e4 N s/m, axles 2 m either side of the centre of mass) at 20 m/s over the 30 m beam (12
    modes, 1 % damping) on a class B road: body mass, pitch inertia and the four spring
    stiffnesses from midspan acceleration + displacement, all within 0.5 %.

    On a smooth road (the issue's case) the body is excited only by the deck's deflection and
    the springs are close to unidentifiable: a 1 % change of a spring moves the responses by
    1-2e-4 (normalised), so the exact integrator's 6.8e-4 misfit in acceleration already puts the
    springs 3-18 % and the pitch inertia 4 % off, from the best of three starts
    (benchmarks/bench_identify_independent.py); a road is what real crossings have."""
    crossing, measured = half_car_case(class_b_road())
    assert np.all(own_misfit(crossing, measured) > 1e-8)
    # one single start in five (optimiser seeds 1-5) stops in another basin (J = 3.6e-3 against
    # 2.2e-6, pitch inertia 460 % off): restarts, as docs/identification.md advises for a
    # multimodal problem, until the best basin has been found twice (8 seeds of 8 then agree)
    res = identify(crossing, paper_parameters(vc.HALF_CAR, HALF_CAR_UNKNOWNS), list(HALF_CAR_SENSORS), measured,
                   Settings(restarts=3))
    err = errors(res)
    assert max(err.values()) < 0.5, err


# ----------------------------------------------------------------------------- 3. 3D truck
def test_full_scale_truck_on_a_plate_ten_parameters():
    """The paper's two-axle truck (Table 8's ten parameters) on route R2 (y = 2 m, off the
    centre line) of the paper's slab as a Navier plate (12 m x 8 m x 0.3 m, concrete E = 21 GPa,
    every edge simply supported, so the shapes depend on y; 20 modes up to 131 Hz), 10 m/s,
    class B road; the acceleration at S5 (6, 4) alone, as Table 8: all ten within 1 %.

    The roll inertia is the weakest: the road is the same under both wheel paths
    (docs/model.md), so the body rolls only with the deck's slow twist under the wheels; +10 %
    of roll inertia moves the S5 acceleration by 0.022 %, a third of the 0.07 % misfit left
    between vbident at 1 ms (two automatic substeps for the road) and the reference (asserted
    below: the data carry it, but weakly). Identified: 0.69 % off, the other nine within 0.07 %.

    Road: class B with the 0.01-2.83 cycle/m cut-offs (REFERENCES.md lists both 0.01-4 and
    0.011-2.83 in use; wavelengths below 0.35 m are bridged by a real tyre's footprint). With
    4 cycle/m the nine others stay within 0.23 % and the roll inertia drifts to 3.5 %
    (benchmarks/bench_identify_independent.py --cases test)."""
    truck = vc.PAPER_TRUCK
    crossing, measured = truck_case(n_max=2.83)
    misfit = own_misfit(crossing, measured)[0]
    assert misfit < 1.5e-3, misfit                      # independent data: nothing cancels,
    assert misfit > 1e-5, misfit                        # but no discretisation error either
    nominal = np.array([[truck["roll_inertia"]], [1.1 * truck["roll_inertia"]]])
    r = crossing.simulate(nominal, names=[(0, "roll_inertia")], record_states=False).responses[:, 0]
    roll_effect = np.linalg.norm(r[1] - r[0]) / np.linalg.norm(r[0])
    assert misfit / 10 < roll_effect < misfit, (roll_effect, misfit)
    res = identify(crossing, paper_parameters(truck, TRUCK_PARAMS), ["S5_a"], measured, Settings())
    err = errors(res)
    assert max(err.values()) < 1.0, err
    assert max(v for k, v in err.items() if k != "roll_inertia") < 0.2, err


# ----------------------------------------------------------------------------- 4. noise
def test_noisy_sdof_reported_std_matches_the_scatter(sdof_data):
    """5 % noise (Section 4.8, seeds 0-11) on the independent displacement of the paper's case:
    for M and K the empirical std of the twelve estimates is within [0.5, 2] of the mean
    reported std and the mean error within 3 reported std / sqrt(12). Damping is flagged poorly
    identified (relative std > 10 %) in every run; its estimates scatter by tens of percent, one
    run at the lower bound, far from Gaussian, so for it only: the reported std does not
    understate the scatter."""
    crossing, clean = sdof_data["paper_10_modes_class_b"]
    k = CHANNELS.index("displacement")
    params = paper_parameters(SDOF, SDOF)
    seeds = range(12)
    values, stds = [], []
    for seed in seeds:
        res = identify(crossing, params, ["displacement"], add_noise(clean[[k]], 0.05, seed=seed), Settings())
        values.append([p.value for p in res.parameters])
        stds.append([p.std for p in res.parameters])
        assert res.parameters[2].relative_std > POORLY_IDENTIFIED
    values, stds = np.array(values), np.array(stds)
    n = len(seeds)
    true = np.array([SDOF[p.name] for p in params])
    empirical = values.std(axis=0, ddof=1)
    reported = stds.mean(axis=0)
    ratio = empirical / reported
    bias = np.abs(values.mean(axis=0) - true) / (reported / np.sqrt(n))
    summary = {p.name: (round(float(ratio[i]), 3), round(float(bias[i]), 3)) for i, p in enumerate(params)}
    for i in (0, 1):                                         # mass, stiffness
        assert 0.5 <= ratio[i] <= 2.0 and bias[i] < 3.0, summary
    assert ratio[2] <= 2.0, summary                          # damping


# ----------------------------------------------------------------------------- 5. the monitor's shortcuts
@pytest.mark.parametrize("channel", ["displacement", "strain"])
def test_noise_estimate_and_seeded_noise_stop_on_independent_data(sdof_data, channel):
    """The monitor's cheaper identification (Settings.local_start and noise_target) on the
    reference solver's records with 5 % noise: the noise objective estimated from the records'
    third differences is within 10 % of the one the added noise gives, and a polish of a seed
    10 % off (as a B-WIM seed is) with the search stopping at 1.05x the noise lands as close to
    the truth as the full default search, in fewer simulations. Displacement and strain only:
    the channels the monitor uses it on (an acceleration's third differences carry signal)."""
    from vbident.identify.problem import IdentificationProblem
    crossing, clean = sdof_data["paper_10_modes_class_b"]
    k = CHANNELS.index(channel)
    measured = add_noise(clean[[k]], 0.05, seed=3)
    noise = measured - clean[[k]]
    true_noise_objective = float(np.sum(noise * noise) / np.sum(measured * measured))
    params = paper_parameters(SDOF, SDOF)
    estimate = IdentificationProblem(crossing, params, [channel], measured).noise_objective()
    assert abs(estimate / true_noise_objective - 1) < 0.10, (estimate, true_noise_objective)
    seeded = [Parameter(0, n, 0.1 * v, 10.0 * v, initial=1.1 * v, true=v) for n, v in SDOF.items()]
    fast = identify(crossing, seeded, [channel], measured, Settings(local_start=True, noise_target=1.05, restarts=2))
    full = identify(crossing, params, [channel], measured, Settings())
    assert fast.evaluations < full.evaluations / 5, (fast.evaluations, full.evaluations)
    for a, b in zip(fast.parameters[:2], full.parameters[:2]):              # mass, stiffness
        assert abs(a.value - b.value) <= 2.0 * b.std, (a.name, a.value, b.value, b.std)
        assert abs(a.value / a.true - 1) <= 3.0 * a.relative_std + 1e-3, (a.name, a.value)
