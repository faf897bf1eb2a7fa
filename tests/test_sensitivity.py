"""Sensitivity of the bridge responses to the vehicle parameters (paper Section 4.8, Figs. 5-7)."""

import doctest

import numpy as np
import pytest

import vbident.sensitivity
from vbident import BeamBridge, Crossing, Sensor, Vehicle
from vbident.scenario import load_scenario
from vbident.sensitivity import SensitivityResult, default_parameters, plot_sensitivity, sensitivity

# the paper's SDOF vehicle (Section 4) at 10 m/s over a 12 m beam equivalent to its slab
# (8 m x 0.3 m, E = 210 GPa, 2300 kg/m^3), midspan stations
BRIDGE = BeamBridge(length=12.0, youngs_modulus=210e9, second_moment=8 * 0.3**3 / 12,
                    mass_per_length=2300.0 * 8 * 0.3, modes=4, damping_ratio=0.02, bottom_fibre=0.15)
NOMINAL = {"mass": 5000.0, "stiffness": 1.0e6, "damping": 500.0}
SENSORS = [Sensor("mid_d", "displacement", 6.0), Sensor("mid_a", "acceleration", 6.0),
           Sensor("mid_e", "strain", 6.0)]
MKC = [(0, "mass"), (0, "stiffness"), (0, "damping")]


def crossing_with(**params):
    car = Vehicle("sdof", {**NOMINAL, **params}, speed=10.0)
    return Crossing(BRIDGE, [car], SENSORS, dt=0.002)


@pytest.fixture(scope="module")
def result():
    return sensitivity(crossing_with(), MKC)


def test_shapes_and_metadata(result):
    assert isinstance(result, SensitivityResult)
    T = result.time.size
    assert result.nominal.shape == (3, T)
    assert result.perturbed.shape == (3, 3, T)
    assert result.normalised.shape == (3, 3, T)
    assert result.relative_change.shape == (3, 3)
    assert result.sensor_names == ("mid_d", "mid_a", "mid_e")
    assert result.sensor_kinds == ("displacement", "acceleration", "strain")
    assert result.parameters == tuple(MKC)
    assert result.labels == ("mass", "stiffness", "damping")
    assert result.step == 0.10
    np.testing.assert_array_equal(result.values, [5000.0, 1.0e6, 500.0])


def test_nominal_equals_plain_simulation(result):
    plain = crossing_with().simulate(record_states=False).responses[0]
    assert np.all(np.abs(result.nominal - plain) <= 1e-12 * np.abs(plain).max(axis=-1, keepdims=True))


@pytest.mark.parametrize("p, name", list(enumerate(["mass", "stiffness", "damping"])))
def test_perturbed_members_equal_single_simulations(result, p, name):
    raised = crossing_with(**{name: NOMINAL[name] * 1.10}).simulate(record_states=False).responses[0]
    # equal to round-off relative to each channel's size (a batch sums the condensation's modal
    # products once per geometry, a single simulation per member: the order of the sums differs)
    scale = np.abs(raised).max(axis=-1, keepdims=True)
    assert np.all(np.abs(result.perturbed[p] - raised) <= 1e-12 * scale)


def test_relative_change_and_normalised_definitions(result):
    r0, rp = result.nominal, result.perturbed
    expect = np.linalg.norm(rp - r0, axis=-1) / np.linalg.norm(r0, axis=-1)
    np.testing.assert_allclose(result.relative_change, expect, rtol=1e-14)
    np.testing.assert_allclose(result.normalised, (rp - r0) / np.log(1.1), rtol=1e-14)
    np.testing.assert_array_equal(result.response("mid_e", (0, "damping")), rp[2, 2])
    np.testing.assert_array_equal(result.response("mid_d"), r0[0])
    assert "damping" in result.table()


def test_damping_is_the_least_influential(result):
    """Figs. 5-7: +10 % mass changes every response clearly, +10 % stiffness visibly, +10 %
    damping hardly at all. Measured here (rows M, K, C; columns displacement, acceleration,
    strain): M 1.0e-1, 1.0e-1, 1.0e-1; K 3.8e-4, 7.1e-3, 3.8e-4; C 6.0e-6, 2.0e-4, 6.0e-6."""
    rel = result.relative_change
    m, k, c = rel
    # the weight is 10 % larger, so is the static part of every response
    assert np.all((0.095 < m) & (m < 0.105))
    # M > K > C on every response kind, each by more than an order of magnitude
    assert np.all(m > 10 * k) and np.all(k > 10 * c)
    # damping +10 % changes deflection and strain by less than 0.01 %, acceleration by < 0.1 %
    assert c[0] < 1e-4 and c[2] < 1e-4 and c[1] < 1e-3
    # deflection and strain at the same station respond alike
    np.testing.assert_allclose(rel[:, 0], rel[:, 2], rtol=0.05)


def test_step_other_than_ten_percent():
    res = sensitivity(crossing_with(), [(0, "mass")], step=-0.05)
    np.testing.assert_allclose(res.relative_change[0, [0, 2]], 0.05, rtol=0.05)
    assert res.labels == ("mass",)


def test_zero_nominal_is_refused():
    crossing = crossing_with(damping=0.0)
    with pytest.raises(ValueError, match=r"\(0, 'damping'\) has nominal value 0"):
        sensitivity(crossing, MKC)
    with pytest.raises(ValueError, match=r"\(0, 'x0'\) has nominal value 0"):
        sensitivity(crossing_with(), [(0, "x0")])
    # a non-zero kinematic parameter is fine
    assert sensitivity(crossing_with(), [(0, "speed")]).perturbed.shape[0] == 1


@pytest.mark.parametrize("params, step, match", [
    ([], 0.1, "no parameters"),
    ([(0, "mass"), (0, "mass")], 0.1, "more than once"),
    ([(1, "mass")], 0.1, "no vehicle 1"),
    ([(0, "masss")], 0.1, "has no parameter 'masss'"),
    ([(0, "mass")], 0.0, "step must be"),
    ([(0, "mass")], -1.0, "step must be"),
    ([(0, "mass")], float("nan"), "step must be"),
])
def test_bad_arguments(params, step, match):
    with pytest.raises(ValueError, match=match):
        sensitivity(crossing_with(), params, step=step)


def test_labels_name_the_vehicle_when_there_are_several():
    cars = [Vehicle("sdof", NOMINAL, speed=10.0, label="a"),
            Vehicle("sdof", NOMINAL, speed=10.0, x0=-8.0)]
    crossing = Crossing(BRIDGE, cars, SENSORS[:1], dt=0.004)
    res = sensitivity(crossing, [(0, "mass"), (1, "mass")])
    assert res.labels == ("a.mass", "v1.mass")


def test_plot_writes_png(result, tmp_path):
    out = plot_sensitivity(tmp_path / "sens.png", result)
    assert out == tmp_path / "sens.png"
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_doctests():
    failures, tried = doctest.testmod(vbident.sensitivity, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failures == 0


SCENARIO = """
[bridge]
kind = "beam"
length = 12.0
youngs_modulus = 210e9
second_moment = 0.018
mass_per_length = 5520.0
bottom_fibre = 0.15
modes = 3

[[vehicles]]
model = "{model}"
{params}
speed = 10.0

[[sensors]]
name = "mid_d"
kind = "displacement"
x = 6.0

[simulation]
dt = 0.01
"""

IDENTIFY = """
[identify]
sensors = ["mid_d"]

[[identify.parameters]]
vehicle = 0
name = "stiffness"
lower = 1e5
upper = 1e7

[[identify.parameters]]
vehicle = 0
name = "mass"
lower = 500.0
upper = 50000.0
"""


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_scenario(path)


def test_default_parameters_without_identify(tmp_path):
    sdof = write(tmp_path, SCENARIO.format(model="sdof", params="mass = 5000.0\nstiffness = 1e6\ndamping = 0.0"))
    assert default_parameters(sdof) == [(0, "mass"), (0, "stiffness")]       # damping 0 left out
    damped = write(tmp_path, SCENARIO.format(model="sdof", params="mass = 5000.0\nstiffness = 1e6\ndamping = 500.0"))
    assert default_parameters(damped) == MKC
    qc = write(tmp_path, SCENARIO.format(model="quarter_car", params="sprung_mass = 4000.0\nunsprung_mass = 500.0\n"
                                         "k_susp = 4e5\nc_susp = 1e4\nk_tyre = 2e6"))
    assert default_parameters(qc) == [(0, "sprung_mass"), (0, "unsprung_mass"), (0, "k_susp"),
                                      (0, "c_susp"), (0, "k_tyre")]          # c_tyre = 0 left out
    res = sensitivity(damped.crossing(), default_parameters(damped))
    assert res.relative_change.shape == (3, 1)


def test_default_parameters_with_identify(tmp_path):
    built = write(tmp_path, SCENARIO.format(model="sdof", params="mass = 5000.0\nstiffness = 1e6\ndamping = 500.0")
                  + IDENTIFY)
    assert default_parameters(built) == [(0, "stiffness"), (0, "mass")]
