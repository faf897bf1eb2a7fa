"""Rayleigh damping (C = alpha M + beta K) for every bridge kind: the modal ratios against the
closed form, overdamped high modes integrated against an independent ODE solution, and the
scenario keys with their errors."""

import numpy as np
import pytest

from tests import reference as ref
from vbident import BeamBridge, Crossing, Sensor, Vehicle
from vbident.bridge import write_modal_npz
from vbident.bridge.modal import omega_of, rayleigh_damping
from vbident.errors import ScenarioError
from vbident.scenario import load_scenario

BEAM = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)


def test_ratios_are_the_closed_form_on_the_two_modes_and_between():
    w = omega_of(BeamBridge(**BEAM, modes=12))
    zeta, alpha, beta = rayleigh_damping(w, 0.03, (1, 3))
    # equal ratio on modes i, j: alpha = 2 zeta wi wj / (wi + wj), beta = 2 zeta / (wi + wj)
    assert alpha == pytest.approx(2 * 0.03 * w[0] * w[2] / (w[0] + w[2]), rel=1e-13)
    assert beta == pytest.approx(2 * 0.03 / (w[0] + w[2]), rel=1e-13)
    assert zeta[0] == pytest.approx(0.03, rel=1e-13) and zeta[2] == pytest.approx(0.03, rel=1e-13)
    assert zeta[1] < 0.03 < zeta[3]                      # below between the modes, above outside
    np.testing.assert_allclose(zeta, alpha / (2 * w) + beta * w / 2, rtol=1e-14)
    # one ratio per mode
    zeta2, a2, b2 = rayleigh_damping(w, (0.01, 0.05), (2, 5))
    assert zeta2[1] == pytest.approx(0.01, rel=1e-12) and zeta2[4] == pytest.approx(0.05, rel=1e-12)
    # mass-proportional only: beta = 0 when zeta falls as 1 / omega between the two modes
    zeta3, a3, b3 = rayleigh_damping(w, (0.04, 0.04 * w[0] / w[1]), (1, 2))
    assert b3 == pytest.approx(0.0, abs=1e-15) and a3 == pytest.approx(2 * 0.04 * w[0], rel=1e-12)


@pytest.mark.parametrize("ratio, modes, match", [
    (0.02, (1, 1), "two distinct modes"),
    (0.02, (0, 2), "two distinct modes"),
    (0.02, (1, 13), "between 1 and 12"),
    (-0.01, (1, 2), "must be >= 0"),
    ((0.05, 0.001), (1, 2), "negative Rayleigh coefficient"),
])
def test_bad_rayleigh_arguments_name_the_key(ratio, modes, match):
    w = omega_of(BeamBridge(**BEAM, modes=12))
    with pytest.raises(ValueError, match=match):
        rayleigh_damping(w, ratio, modes)


def test_overdamped_high_modes_match_an_independent_ode_solution():
    """5 % on modes 1 and 2 of a 20-mode beam makes modes 10 and above overdamped (zeta up to
    4; modes 11-20 are above the step's Nyquist rate): a sprung mass crossing it agrees with
    solve_ivp of the same modal equations, the acceleration included. (Before overdamped modes
    were exempted from the quasi-static split the acceleration was 30 % off at the entry.)"""
    bridge = BeamBridge(**BEAM, modes=20)
    zeta, _, _ = rayleigh_damping(omega_of(bridge), 0.05, (1, 2))
    assert zeta[9] > 1.0 and zeta[-1] > 3.5
    damped = BeamBridge(**BEAM, modes=20, damping_ratio=tuple(zeta))
    M, k, c, v = 5750.0, 1.595e6, 2e3, 27.8
    car = Vehicle("sdof", {"mass": M, "stiffness": k, "damping": c}, speed=v)
    x = BEAM["length"] / 2
    res = Crossing(damped, [car], [Sensor("mid", "displacement", x), Sensor("acc", "acceleration", x)],
                   dt=5e-4).simulate()
    w_ref, _, F_ref, a_ref = ref.sprung_mass_on_beam(
        BEAM["length"], BEAM["youngs_modulus"] * BEAM["second_moment"], BEAM["mass_per_length"], 20, M, k, c, v,
        res.time, zeta=zeta, acceleration=True)
    for got, want, tol in ((res.response("mid"), w_ref, 1e-5), (res.response("acc"), a_ref, 2e-3),
                           (res.contact_forces[0, 0], F_ref, 1e-4)):
        assert np.max(np.abs(got - want)) < tol * np.max(np.abs(want - want[0]))


def _scenario(tmp_path, bridge: str, name="s.toml") -> str:
    text = f"""
[bridge]
{bridge}
[[vehicles]]
model = "sdof"
mass = 5750.0
stiffness = 1.595e6
speed = 27.8
[[sensors]]
name = "mid"
kind = "displacement"
x = 12.5
[simulation]
dt = 0.001
"""
    path = tmp_path / name
    path.write_text(text)
    return str(path)


BEAM_TOML = """kind = "beam"
length = 25.0
youngs_modulus = 2.87e9
second_moment = 2.9
mass_per_length = 2303.0
modes = 12
"""


def test_every_bridge_kind_takes_rayleigh_damping(tmp_path):
    beam = load_scenario(_scenario(tmp_path, BEAM_TOML + 'damping = "rayleigh"\ndamping_ratio = 0.02\n'))
    expected, _, _ = rayleigh_damping(omega_of(beam.bridge), 0.02, (1, 2))
    np.testing.assert_allclose(beam.bridge.damping_ratios, expected, rtol=1e-14)
    assert beam.bridge.damping_ratios[0] == pytest.approx(0.02) and beam.bridge.damping_ratios[-1] > 0.2
    # a modal file: the ratios replace the file's
    write_modal_npz(tmp_path / "m.npz", BeamBridge(**BEAM, modes=12, damping_ratio=0.05).to_modal())
    modal = load_scenario(_scenario(tmp_path, 'kind = "modal"\nfile = "m.npz"\ndamping = "rayleigh"\n'
                                              'damping_ratio = [0.01, 0.03]\nrayleigh_modes = [2, 4]\n', "m.toml"))
    expected, _, _ = rayleigh_damping(omega_of(modal.bridge), (0.01, 0.03), (2, 4))
    np.testing.assert_allclose(modal.bridge.damping_ratios, expected, rtol=1e-12)
    # the default stays modal: one ratio for every mode
    plain = load_scenario(_scenario(tmp_path, BEAM_TOML + "damping_ratio = 0.02\n", "p.toml"))
    np.testing.assert_array_equal(plain.bridge.damping_ratios, 0.02)


@pytest.mark.parametrize("extra, match", [
    ('damping = "rayleigh"\ndamping_ratio = [0.01, 0.02, 0.03]\n', "one value or two"),
    ('damping = "rayleigh"\ndamping_ratio = 0.02\nrayleigh_modes = [3, 3]\n', "two different modes"),
    ('damping = "rayleigh"\ndamping_ratio = 0.02\nrayleigh_modes = [1, 30]\n', "between 1 and 12"),
    ('damping_ratio = 0.02\nrayleigh_modes = [1, 2]\n', "bridge.rayleigh_modes: goes with damping"),
    ('damping = "raleigh"\n', "'modal' or 'rayleigh'"),
])
def test_bad_rayleigh_keys_are_refused_with_the_key(tmp_path, extra, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(_scenario(tmp_path, BEAM_TOML + extra))
