"""Bridge-model calibration (vbident.calibrate, `vbident calibrate`): each update item recovers
a known model error from data the calibrated model did not compute (the independent reference
solver of tests/reference_vbi.py on the true bridge), what the runs cannot determine is
reported, and bad calibration input is refused with exit 2 and a message naming it."""

import json

import numpy as np
import pytest

from tests import reference_vbi as rv
from tests import vbi_cases as vc
from tests.test_identify_independent import independent
from vbident import BeamBridge, Crossing, Sensor, Vehicle, add_noise, iso8608_road
from vbident.calibrate import Calibration, Run, calibrate
from vbident.road import roughness_of_class

MODES = 6
SENSORS = [("mid_d", "displacement", 15.0), ("mid_a", "acceleration", 15.0), ("q_e", "strain", 10.0)]
STIFFER, DAMPING = 1.15, 0.02          # the true bridge: 15 % stiffer, twice the model's damping


def nominal():
    return BeamBridge(**vc.BEAM_30, modes=MODES, damping_ratio=0.01)


def true_reference(stiffness=STIFFER, mass=1.0):
    b = dict(vc.BEAM_30)
    b["youngs_modulus"] *= stiffness
    b["mass_per_length"] *= mass
    return rv.AnalyticBeam(**b, modes=MODES, damping_ratio=DAMPING)


@pytest.fixture(scope="module")
def runs():
    """Two crossings of the known half car (14 and 20 m/s, class B road), 2 % noise."""
    road = iso8608_road(roughness_of_class("B"), seed=1, harmonics=vc.ROAD_HARMONICS, n_max=2.83)
    out = {}
    for key, ref in (("stiffer", true_reference()), ("heavier", true_reference(stiffness=1.1, mass=1.2))):
        out[key] = []
        for k, v in enumerate((14.0, 20.0)):
            crossing, measured = independent(nominal(), ref, "half_car", vc.HALF_CAR, SENSORS, road, speed=v)
            out[key].append(Run(f"run{k}", crossing, add_noise(measured, 0.02, seed=k + 1)))
    return out


def items(result):
    return {it["label"]: it for it in result.items()}


def test_stiffness_and_damping_from_two_runs(runs):
    cal = Calibration(nominal(), runs["stiffer"], [s[0] for s in SENSORS], ["stiffness", "damping"])
    res = calibrate(cal)
    it = items(res)
    assert it["stiffness"]["to"] == pytest.approx(STIFFER, rel=2e-3)
    assert it["damping ratio"]["to"] == pytest.approx(DAMPING, rel=0.03)
    assert all(i["determined"] for i in it.values())
    # the frequencies of the written model: the nominal ones times sqrt(1.15)
    assert np.allclose(res.bridge.frequencies_hz / cal.base.frequencies_hz, np.sqrt(it["stiffness"]["to"]))
    assert res.objective < 0.05 * sum(res.objective_initial_per_run)
    # the std describes the error (2 % noise, two runs): within four std
    assert abs(it["stiffness"]["to"] - STIFFER) < 4 * it["stiffness"]["std"] + 1e-4


def test_frequencies_and_damping_per_mode(runs):
    cal = Calibration(nominal(), runs["stiffer"], [s[0] for s in SENSORS], ["frequencies", "damping_per_mode"],
                      update_modes=2)
    res = calibrate(cal)
    it = items(res)
    for n in (1, 2):
        assert it[f"frequency {n}"]["to"] == pytest.approx(np.sqrt(STIFFER), rel=2e-3)
    assert it["damping ratio 1"]["to"] == pytest.approx(DAMPING, rel=0.05)


def test_mass_and_stiffness_together(runs):
    """Frequencies carry stiffness / mass; the static deflection carries the stiffness alone:
    both factors come out (the true bridge: 10 % stiffer, 20 % heavier)."""
    cal = Calibration(nominal(), runs["heavier"], [s[0] for s in SENSORS], ["stiffness", "mass", "damping"])
    it = items(calibrate(cal))
    assert it["stiffness"]["to"] == pytest.approx(1.1, rel=0.01)
    assert it["mass"]["to"] == pytest.approx(1.2, rel=0.01)


def test_sensor_gain(runs):
    """A displacement transducer reading 5 % high: its gain comes out, the others stay at 1."""
    off = [Run(r.name, r.crossing, r.measured * np.array([[1.05], [1.0], [1.0]])) for r in runs["stiffer"]]
    cal = Calibration(nominal(), off, [s[0] for s in SENSORS], ["stiffness", "damping", "gain"])
    it = items(calibrate(cal))
    assert it["gain mid_d"]["to"] == pytest.approx(1.05, rel=3e-3)
    assert it["gain mid_a"]["to"] == pytest.approx(1.0, abs=5e-3)
    assert it["stiffness"]["to"] == pytest.approx(STIFFER, rel=3e-3)


def test_what_the_runs_cannot_determine_is_reported(runs):
    """The 6th mode (≈ 131 Hz) is barely excited by a half car at these speeds: its frequency
    stays where the prior holds it, and the report says so."""
    cal = Calibration(nominal(), runs["stiffer"], ["mid_d"], ["frequencies"], update_modes=MODES)
    res = calibrate(cal)
    it = items(res)
    assert it["frequency 1"]["determined"]
    assert not it[f"frequency {MODES}"]["determined"]


@pytest.mark.parametrize("kw, match", [
    (dict(update=["stiffness", "frequencies"]), "redundant"),
    (dict(update=["temperature"]), "not supported"),
    (dict(update=["damping", "damping_per_mode"]), "redundant"),
    (dict(update=["frequencies"], update_modes=99), "update_modes"),
])
def test_bad_update_items(runs, kw, match):
    with pytest.raises(ValueError, match=match):
        Calibration(nominal(), runs["stiffer"], ["mid_d"], **kw)


def test_fe_input_update_rebuilds_the_model():
    """``fe:<input>`` rebuilds the finite-element model with that input scaled (here the slab's
    Young's modulus, truth 1.2 x the model's; the record from the truth's own FE build, 1 %
    noise): the factor comes back, and what cannot be updated is refused with the allowed list."""
    import dataclasses

    from vbident.bridge import fe
    from vbident.sensors import Sensor
    from vbident.simulate import Crossing
    from vbident.vehicles import Vehicle
    model = fe.SlabModel(mesh=(12, 4), modes=8, damping_ratio=0.02)
    truth = fe.slab_bridge(dataclasses.replace(model, youngs_modulus=1.2 * model.youngs_modulus))
    sensors = [Sensor("mid_d", "displacement", 6.0, 4.0)]
    veh = [Vehicle("sdof", {"mass": 2e4, "stiffness": 2e6, "damping": 2e4}, speed=12.0, y=4.0)]
    measured = add_noise(Crossing(truth, veh, sensors, dt=2e-3).simulate().responses[0], 0.01, seed=3)
    nominal_slab = fe.slab_bridge(model)
    run = Run("r", Crossing(nominal_slab, veh, sensors, dt=2e-3), measured)
    res = calibrate(Calibration(nominal_slab, [run], ["mid_d"], ["fe:youngs_modulus"], fe_model=model),
                    max_iterations=30)
    it = items(res)["fe:youngs_modulus"]
    assert it["to"] == pytest.approx(1.2, rel=0.01) and it["input_to"] == pytest.approx(1.2 * 210e9, rel=0.01)
    with pytest.raises(ValueError, match="allowed: fe:thickness, fe:youngs_modulus, fe:density"):
        Calibration(nominal_slab, [run], ["mid_d"], ["fe:poisson_ratio"], fe_model=model)
    with pytest.raises(ValueError, match="need a finite-element bridge"):
        Calibration(nominal_slab, [run], ["mid_d"], ["fe:youngs_modulus"])


# ----------------------------------------------------------------------------- B-WIM lines
def _bwim_runs(runs):
    """The static channels of the runs as (measured, time, lane, axles) for influence_from_runs."""
    from vbident.calibrate import influence_lines_from_runs
    return influence_lines_from_runs(runs, [s[0] for s in SENSORS], [s[1] for s in SENSORS], 30.0)


def test_influence_lines_from_runs_weigh_other_trucks_on_the_true_bridge(runs):
    """Lines measured from the two runs of the known half car on the true bridge (15 % stiffer
    than the model): B-WIM of other trucks (other mass, other speeds; reference-solver data)
    comes out within 2 %, while the model's lines are 10-13 % low."""
    from vbident.monitor.bwim import bwim_gross_weights, vehicle_axles
    from vbident.sensors import Sensor
    lines = _bwim_runs(runs["stiffer"])
    assert lines.sensors == ("mid_d", "q_e") and lines.lanes.tolist() == [0.0]
    sens = [Sensor(n, k, x) for n, k, x in SENSORS if k != "acceleration"]
    road = iso8608_road(roughness_of_class("B"), seed=1, harmonics=vc.ROAD_HARMONICS, n_max=2.83)
    for speed, body in ((12.0, 4000.0), (22.0, 8000.0)):
        params = dict(vc.HALF_CAR, body_mass=body)
        cr, measured = independent(nominal(), true_reference(), "half_car", params, SENSORS, road, speed=speed)
        measured = add_noise(measured, 0.02, seed=9)[[0, 2]]
        spacings, loads = vehicle_axles(cr.vehicles[0])
        vehicles = [(speed, cr.vehicles[0].x0, spacings, 0.0)]
        calibrated = bwim_gross_weights(None, sens, measured, cr.time, vehicles, lines=lines)[0][0]
        model = bwim_gross_weights(nominal(), sens, measured, cr.time, vehicles)[0][0]
        assert abs(calibrated / loads.sum() - 1) < 0.02, (speed, calibrated / loads.sum())
        assert model / loads.sum() - 1 < -0.09, (speed, model / loads.sum())


def test_influence_lines_file_round_trip_and_lane_refusal(runs, tmp_path):
    from vbident.monitor.bwim import InfluenceLines
    lines = _bwim_runs(runs["stiffer"])
    path = tmp_path / "lines.csv"
    lines.to_csv(path)
    back = InfluenceLines.from_csv(path)
    assert back.sensors == lines.sensors and np.array_equal(back.x, lines.x)
    assert np.array_equal(back.lines, lines.lines)
    assert back.at([15.0], 0.4).shape == (2, 1)
    with pytest.raises(ValueError, match="no calibrated influence line for lane y = 3"):
        back.at([15.0], 3.0)
    with pytest.raises(ValueError, match="no channel 'mid_a'"):
        back.for_sensors(["mid_a"])
    path.write_text("lane,x,mid_d\n0,0,0\n")
    with pytest.raises(Exception, match="header must be lane_y,x"):
        InfluenceLines.from_csv(path)


# ----------------------------------------------------------------------------- the road
@pytest.fixture(scope="module")
def rough_runs():
    """Three runs of the known half car (10, 14, 20 m/s) on the true beam with a class C road
    that the calibration does not know (its crossings ride a smooth road); reference-solver
    data, 2 % noise."""
    from vbident.road import SmoothRoad
    from vbident.sensors import Sensor
    from vbident.simulate import Crossing
    from vbident.vehicles import Vehicle
    road = iso8608_road(roughness_of_class("C"), seed=3, harmonics=vc.ROAD_HARMONICS, n_max=2.83)
    true = BeamBridge(**dict(vc.BEAM_30, youngs_modulus=STIFFER * vc.BEAM_30["youngs_modulus"]), modes=MODES,
                      damping_ratio=DAMPING)
    out = []
    for k, v in enumerate((10.0, 14.0, 20.0)):
        cr = Crossing(true, [Vehicle("half_car", dict(vc.HALF_CAR), speed=v)], [Sensor(*s) for s in SENSORS],
                      SmoothRoad(), dt=1e-3)
        ref = rv.solve(true_reference(), [rv.vehicle("half_car", vc.HALF_CAR, speed=v)], cr.time, road,
                       [rv.Station(*s) for s in SENSORS])
        out.append(Run(f"run{k}", cr, add_noise(ref.responses, 0.02, seed=k + 1)))
    return true, road, out


def test_road_from_runs_explains_the_records_to_the_noise(rough_runs):
    """The estimated profile takes each run's misfit from ~1 (the smooth road's: the
    acceleration is mostly the road's) to the noise (3 channels x 0.02^2 = 1.2e-3); the profile
    is within 15 % RMS of the truth (the profile's mean and mean slope removed, which do not move
    the bridge), and the responses on it are within 3 % (acceleration) and 0.1 % (displacement,
    strain) of those on the true road."""
    from vbident.calibrate import estimate_road, simulate_runs
    true, road, runs = rough_runs
    names = [s[0] for s in SENSORS]
    est, basis = estimate_road(true, runs, names, roughness=roughness_of_class("C"))
    assert all(j > 0.9 for j in est.objective_initial_per_run)
    assert all(j < 2.5e-3 for j in est.objective_per_run), est.objective_per_run
    moving = np.isfinite(est.std)
    x = est.x[moving]

    def detrend(z):
        return z - np.polyval(np.polyfit(x, z, 1), x)
    err = detrend(est.elevation[moving] - road.elevation(x))
    assert np.std(err) < 0.15 * np.std(detrend(road.elevation(x))), (np.std(err), np.std(road.elevation(x)))
    on_true = simulate_runs(true, runs, names, road=road)
    on_est = simulate_runs(true, runs, names, road=est.road())
    for a, b in zip(on_true, on_est):
        rel = [np.linalg.norm(a[i] - b[i]) / np.linalg.norm(a[i]) for i in range(3)]
        assert rel[0] < 1e-3 and rel[2] < 1e-3 and rel[1] < 0.03, rel


def test_road_estimate_is_a_profile_file(rough_runs, tmp_path):
    from vbident.calibrate import estimate_road
    from vbident.road import ProfileRoad
    true, _, runs = rough_runs
    est, _ = estimate_road(true, runs[:1], ["mid_d"], roughness=roughness_of_class("C"), spacing=0.5)
    est.to_csv(tmp_path / "road.csv")
    back = ProfileRoad.from_csv(tmp_path / "road.csv")
    assert np.allclose(back.elevation(est.x), est.elevation)
    with pytest.raises(ValueError, match="road_spacing"):
        estimate_road(true, runs[:1], ["mid_d"], roughness=1e-6, spacing=0.0)


def test_bridge_and_road_both_unknown(rough_runs):
    """The model 15 % too soft and half as damped, and the class C road unknown: fitted jointly
    (calibrate_bridge_and_road) from one run at 20 m/s with a second of free vibration (2 ms steps,
    nodes every 0.2 m to keep the test short), the bridge comes back within 0.3 % (stiffness)
    and 10 % (damping; with two runs, 1 ms and 0.1 m nodes it was within 5 %), and the misfit
    falls tenfold (to the noise only with 0.1 m nodes, as test_road_from_runs... shows)."""
    from vbident.calibrate import _with_road, calibrate_bridge_and_road
    from vbident.simulate import Crossing
    _, road, runs = rough_runs
    longer = []
    for run in runs[2:]:
        c = run.crossing
        cr = Crossing(c.bridge, c.vehicles, c.sensors, c.road, dt=2e-3, duration=c.duration + 1.0)
        ref = rv.solve(true_reference(), [rv.vehicle("half_car", vc.HALF_CAR, speed=c.vehicles[0].speed)], cr.time,
                       road, [rv.Station(*s) for s in SENSORS])
        longer.append(Run(run.name, cr, add_noise(ref.responses, 0.02, seed=7)))
    joint = calibrate_bridge_and_road(nominal(), longer, [s[0] for s in SENSORS], ["stiffness", "damping"],
                                      roughness=roughness_of_class("C"), road_spacing=0.2)
    it = items(joint.bridge)
    assert it["stiffness"]["to"] == pytest.approx(STIFFER, rel=3e-3), it
    assert it["damping ratio"]["to"] == pytest.approx(DAMPING, rel=0.10), it["damping ratio"]
    assert 2 <= joint.rounds <= 8
    for a, b in zip(joint.road.objective_initial_per_run, joint.road.objective_per_run):
        assert b < 0.1 * a, (a, b)
    assert _with_road(longer, joint.road.road())[0].crossing.road is not None


# ----------------------------------------------------------------------------- command line
SCENARIO = """
[bridge]
kind = "beam"
length = 30.0
youngs_modulus = {E}
second_moment = 2.5
mass_per_length = 20000.0
bottom_fibre = 0.8
modes = 6
damping_ratio = {zeta}

[[vehicles]]
model = "sdof"
mass = 20000.0
stiffness = 2.0e6
damping = 2.0e4
speed = {speed}

[road]
kind = "iso8608"
class = "B"
seed = 1

[[sensors]]
name = "mid_d"
kind = "displacement"
x = 15.0

[[sensors]]
name = "q_e"
kind = "strain"
x = 10.0

[simulation]
dt = 0.001
"""

CALIBRATE = """
[calibrate]
update = ["stiffness", "damping"]
[[calibrate.runs]]
measured = "run1.csv"
speed = 14.0
[[calibrate.runs]]
measured = "run2.csv"
speed = 20.0
"""


def test_calibrate_command_end_to_end(tmp_path):
    """Two runs simulated on the true beam (15 % stiffer, damping 0.02), calibrated from the
    nominal one: the .npz reads back as [bridge] kind = "modal", the report and the table."""
    from typer.testing import CliRunner

    from vbident.cli import app
    run = CliRunner()
    for k, v in enumerate((14.0, 20.0)):
        truth = tmp_path / f"truth{k}.toml"
        truth.write_text(SCENARIO.format(E=1.15 * 3.5e10, zeta=0.02, speed=v))
        r = run.invoke(app, ["simulate", str(truth), "-o", str(tmp_path / f"run{k + 1}.csv"), "--noise", "0.02",
                             "--seed", str(k + 1)])
        assert r.exit_code == 0, r.output
    scen = tmp_path / "calibrate.toml"
    scen.write_text(SCENARIO.format(E=3.5e10, zeta=0.01, speed=10.0) + CALIBRATE)
    out = tmp_path / "calibrated.npz"
    r = run.invoke(app, ["calibrate", str(scen), "-o", str(out)], env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    report = json.loads(out.with_suffix(".json").read_text())
    stiff = next(i for i in report["items"] if i["item"] == "stiffness")
    assert stiff["to"] == pytest.approx(1.15, rel=0.01) and stiff["determined"]
    assert len(report["runs"]) == 2 and all(x["objective"] < x["objective_initial"] for x in report["runs"])
    assert "stiffness" in r.output and "calibrated from 2 run(s)" in r.output
    # the calibrated model is a modal file the scenario's [bridge] reads
    from vbident.scenario import load_scenario
    modal = tmp_path / "modal.toml"
    modal.write_text(SCENARIO.format(E=3.5e10, zeta=0.01, speed=10.0).split("[[vehicles]]")[0]
                     .replace('kind = "beam"', 'kind = "modal"\nfile = "calibrated.npz"')
                     .replace("length = 30.0\n", "").replace("youngs_modulus = 35000000000.0\n", "")
                     .replace("second_moment = 2.5\n", "").replace("mass_per_length = 20000.0\n", "")
                     .replace("bottom_fibre = 0.8\n", "").replace("modes = 6\n", "").replace("damping_ratio = 0.01\n", "")
                     + "[[vehicles]]" + SCENARIO.split("[[vehicles]]")[1].format(speed=10.0))
    built = load_scenario(modal)
    assert built.bridge.frequencies_hz[0] == pytest.approx(
        np.sqrt(1.15) * 3.65, rel=0.01)


def test_calibrate_command_road_and_influence_lines(tmp_path):
    """``road = true`` with the road unknown (the calibration scenario believes a smooth road):
    the profile and the influence lines are written next to the model, the profile takes the
    misfit down, and a scenario reads both ([road] kind = "profile", [bwim] influence_lines)."""
    from typer.testing import CliRunner

    from vbident.cli import app
    from vbident.scenario import load_scenario
    run = CliRunner()
    for k, v in enumerate((14.0, 20.0)):
        truth = tmp_path / f"truth{k}.toml"
        truth.write_text(SCENARIO.format(E=3.5e10, zeta=0.01, speed=v).replace('class = "B"', 'class = "C"'))
        r = run.invoke(app, ["simulate", str(truth), "-o", str(tmp_path / f"run{k + 1}.csv"), "--noise", "0.01",
                             "--seed", str(k + 1)])
        assert r.exit_code == 0, r.output
    smooth = SCENARIO.format(E=3.5e10, zeta=0.01, speed=10.0).replace('kind = "iso8608"\nclass = "B"\nseed = 1',
                                                                       'kind = "smooth"')
    scen = tmp_path / "calibrate.toml"
    scen.write_text(smooth + CALIBRATE.replace('update = ["stiffness", "damping"]', 'road = true\nroad_class = "C"'))
    out = tmp_path / "cal.npz"
    r = run.invoke(app, ["calibrate", str(scen), "-o", str(out)], env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["road"]["file"] == "cal_road.csv" and report["influence_lines"]["file"] == "cal_influence.csv"
    for x in report["road"]["runs"]:
        assert x["objective"] < 0.2 * x["objective_initial"], x
    assert "road:" in r.output
    use = tmp_path / "use.toml"
    use.write_text(smooth.replace('kind = "smooth"', 'kind = "profile"\nfile = "cal_road.csv"')
                   + '\n[bwim]\ninfluence_lines = "cal_influence.csv"\n')
    built = load_scenario(use)
    assert built.influence_lines.sensors == ("mid_d", "q_e")
    use.write_text(smooth + '\n[bwim]\ninfluence_lines = "missing.csv"\n')
    r = run.invoke(app, ["simulate", str(use), "-o", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and "bwim.influence_lines" in r.output and "missing.csv" in r.output, r.output


@pytest.mark.parametrize("change, parts", [
    (lambda s: s.replace('measured = "run2.csv"', 'measured = "nowhere.csv"'),
     ["calibrate.runs[1].measured", "nowhere.csv", "does not exist"]),
    (lambda s: s.replace('update = ["stiffness", "damping"]', 'update = ["stiffness", "colour"]'),
     ["calibrate.update", "colour", "stiffness"]),
    (lambda s: s.replace("damping = 2.0e4\n", ""), ["vehicles[0]", "every parameter", "damping"]),
    (lambda s: s.replace('update = ["stiffness", "damping"]', 'update = []'), ["calibrate", "nothing to calibrate"]),
    (lambda s: s.replace('update = ["stiffness", "damping"]', 'road = true\nroad_class = "Q"'),
     ["calibrate.road_class", "Q"]),
    (lambda s: s.replace('update = ["stiffness", "damping"]', 'update = ["stiffness"]\ncontinuation = [3.0, 2.0]'),
     ["calibrate.continuation", "ascending", "[3.0, 2.0]"]),
    (lambda s: s.replace('update = ["stiffness", "damping"]', 'update = ["stiffness"]\ncontinuation = [2000.0]'),
     ["continuation", "2000.0 Hz", "Nyquist"]),
])
def test_bad_calibration_input(tmp_path, change, parts):
    from typer.testing import CliRunner

    from vbident.cli import app
    for k in (1, 2):
        (tmp_path / f"run{k}.csv").write_text("time,mid_d,q_e\n0,0,0\n1,-1e-3,1e-5\n5,0,0\n")
    scen = tmp_path / "calibrate.toml"
    scen.write_text(change(SCENARIO.format(E=3.5e10, zeta=0.01, speed=10.0) + CALIBRATE))
    r = CliRunner().invoke(app, ["calibrate", str(scen), "-o", str(tmp_path / "out.npz")])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    for part in parts:
        assert part in r.output, r.output


def test_continuation_avoids_the_side_minimum_of_a_ringing_bridge():
    """An undamped bridge rings after the vehicle has left: with the model's frequencies 48 %
    low (the truth 2.2 times stiffer) the full-band least squares from the model stops in a side
    minimum (the free vibration a cycle off); the default continuation -- a first fit below half
    the model's fundamental, where the records are quasi-static -- reaches the truth, in fewer
    simulations. Data: the independent reference solver, 2 % noise."""
    sensors = [("mid_d", "displacement", 15.0), ("q_d", "displacement", 7.5)]
    model = BeamBridge(**vc.BEAM_30, modes=4, damping_ratio=0.0)
    truth = dict(vc.BEAM_30)
    truth["youngs_modulus"] *= 2.2
    ref = rv.AnalyticBeam(**truth, modes=4, damping_ratio=0.0)
    runs = []
    for k, v in enumerate((12.0, 18.0)):
        cr = Crossing(model, [Vehicle("half_car", dict(vc.HALF_CAR), speed=v)], [Sensor(*s) for s in sensors],
                      dt=2e-3, duration=30.0 / v + 3.0)
        data = rv.solve(ref, [rv.vehicle("half_car", vc.HALF_CAR, speed=v)], cr.time, None,
                        [rv.Station(*s) for s in sensors]).responses
        runs.append(Run(f"run{k}", cr, add_noise(data, 0.02, seed=k + 1)))
    names = [s[0] for s in sensors]
    plain = calibrate(Calibration(model, runs, names, ["stiffness"]), continuation=())
    default = calibrate(Calibration(model, runs, names, ["stiffness"]))
    assert default.continuation == pytest.approx((0.5 * model.frequencies_hz[0],))
    assert default.to_dict()["continuation_hz"] == list(default.continuation)
    assert items(default)["stiffness"]["to"] == pytest.approx(2.2, rel=2e-3)
    assert abs(items(plain)["stiffness"]["to"] - 2.2) > 0.1                  # the side minimum
    assert plain.objective > 10 * default.objective
    assert default.evaluations < plain.evaluations
