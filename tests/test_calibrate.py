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
from vbident import BeamBridge, add_noise, iso8608_road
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


@pytest.mark.parametrize("change, parts", [
    (lambda s: s.replace('measured = "run2.csv"', 'measured = "nowhere.csv"'),
     ["calibrate.runs[1].measured", "nowhere.csv", "does not exist"]),
    (lambda s: s.replace('update = ["stiffness", "damping"]', 'update = ["stiffness", "colour"]'),
     ["calibrate.update", "colour", "stiffness"]),
    (lambda s: s.replace("damping = 2.0e4\n", ""), ["vehicles[0]", "every parameter", "damping"]),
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
