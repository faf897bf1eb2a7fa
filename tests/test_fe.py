"""Finite-element bridges built with OpenSeesPy: the paper's slab and the Cypress Bayou
girder-deck span, against plate theory, hand estimates and the FE model's own static solution."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sl

from vbident import Crossing, Sensor, Vehicle, read_modal_npz
from vbident.bridge import fe
from vbident.bridge.modal import describe_modes
from vbident.scenario import GirderSpec, SlabSpec, load_scenario

KIRCHHOFF_21GPA = np.array([2.866, 6.820, 11.500, 16.797, 19.759, 25.910, 31.557, 31.673, 45.084, 46.094])
STATIONS = {"S1": (3.2, 2.0), "S2": (6.0, 2.0), "S4": (3.2, 4.0), "S5": (6.0, 4.0)}   # Table 1
ROUTES = {"R1": 1.0, "R2": 2.0, "R3": 4.0, "R4": 6.0}


@pytest.fixture(scope="module", autouse=True)
def cache(tmp_path_factory):
    """Every FE build of this module goes to a fresh cache folder."""
    mp = pytest.MonkeyPatch()
    mp.setenv("VBIDENT_CACHE_DIR", str(tmp_path_factory.mktemp("fe-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def slab21():
    return fe.slab_bridge(fe.SlabModel(youngs_modulus=21e9, modes=12))


@pytest.fixture(scope="module")
def slab():
    return fe.slab_bridge(fe.SlabModel())              # the paper's: 210 GPa, 50 modes


def test_slab_frequencies_against_kirchhoff_plate(slab21):
    f = slab21.frequencies_hz[:10]
    assert f[0] == pytest.approx(2.86, rel=0.01)
    np.testing.assert_allclose(f, KIRCHHOFF_21GPA, rtol=0.03)
    # shear-deformable shells sit at or below the thin-plate values for the torsion-type modes
    assert np.all(f[[1, 3, 6]] < KIRCHHOFF_21GPA[[1, 3, 6]])
    assert describe_modes(slab21)[:4] == ["1st bending", "1st torsion", "2nd bending", "2nd torsion"]


def test_slab_mesh_convergence():
    errs = []
    for mesh in [(12, 8), (24, 16), (48, 32)]:
        b = fe.slab_bridge(fe.SlabModel(youngs_modulus=21e9, modes=10, mesh=mesh))
        errs.append(np.abs(b.frequencies_hz / KIRCHHOFF_21GPA - 1))
    worst = [e.max() for e in errs]
    first = [e[0] for e in errs]
    assert worst[0] > worst[1] > worst[2] and worst[2] < 0.02, worst
    assert first[0] > first[1] > first[2] and first[2] < 0.001, first


def test_paper_modulus_scales_frequencies_by_sqrt10(slab21, slab):
    np.testing.assert_allclose(slab.frequencies_hz[:12], np.sqrt(10) * slab21.frequencies_hz, rtol=1e-6)
    assert slab.n_modes == 50 and 600 < slab.frequencies_hz[-1] < 900          # "near 700 Hz"


def test_mass_normalisation_and_total_mass(slab):
    m = fe.SlabModel()
    M = fe.consistent_mass(slab.x, slab.y, slab.quads, m.density * m.thickness)
    np.testing.assert_allclose(slab.shapes.T @ (M @ slab.shapes), np.eye(50), atol=1e-8)
    total = m.density * m.thickness * m.length * m.width
    assert M.sum() == pytest.approx(total, rel=1e-12)                       # the deck's mass
    eff = (slab.shapes.T @ (M @ np.ones(slab.x.size))) ** 2                # effective modal masses
    assert eff[0] / total == pytest.approx(8 / np.pi**2, rel=0.02)         # first mode ~ sin: 8/pi^2
    assert eff.sum() < total


def test_our_mass_matrix_is_opensees_mass_matrix():
    small = fe.SlabModel(modes=5, mesh=(6, 4))
    b = fe.slab_bridge(small)
    M_os = fe.slab_mass_matrix(small)
    free = ~np.isin(b.x, [0.0, small.length])                              # u_z free there
    M = fe.consistent_mass(b.x, b.y, b.quads, small.density * small.thickness).toarray()
    np.testing.assert_allclose(M_os[np.ix_(free, free)], M[np.ix_(free, free)], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(b.shapes.T @ M_os @ b.shapes, np.eye(5), atol=1e-8)


def test_static_load_through_modal_model_matches_fe_static(slab):
    m = fe.SlabModel()
    P = 1e5
    x, y, w = fe.slab_static_deflection(m, [[(6.0, 4.0, P)]])
    om2 = (2 * np.pi * slab.frequencies_hz) ** 2
    load = slab.shapes_at([6.0], [4.0])[0]
    truncation = {}
    for n in (10, 20, 50):
        wm = -slab.shapes[:, :n] @ (load[:n] / om2[:n]) * P
        near = np.abs(w[0]) > 0.2 * np.abs(w[0]).max()
        truncation[n] = np.max(np.abs(wm[near] - w[0][near])) / np.abs(w[0]).max()
    assert truncation[50] < 0.02, truncation                              # under the load and around
    assert truncation[10] > truncation[20] > truncation[50]


def test_strain_shape_is_half_thickness_times_curvature(slab21):
    m = fe.SlabModel(youngs_modulus=21e9)
    nx, ny = m.mesh
    w = slab21.shapes[:, 0].reshape(nx + 1, ny + 1)
    e = slab21.strain_shapes[:, 0].reshape(nx + 1, ny + 1)
    dx = m.length / nx
    curv = (w[2:] - 2 * w[1:-1] + w[:-2]) / dx**2                          # w_xx from the shape
    inner = slice(nx // 4, 3 * nx // 4)
    ratio = e[1:-1][inner] / ((m.thickness / 2) * curv[inner])
    np.testing.assert_allclose(ratio, 1.0, atol=0.02)
    assert np.all(e[1:-1][inner] * w[1:-1][inner] < 0)     # deflection down <-> bottom in tension


@pytest.fixture(scope="module")
def girder():
    return fe.girder_bridge(fe.GirderModel(modes=12))


def _composite_hand_estimate(m: fe.GirderModel):
    """Composite section by beam theory: transformed deck (n = E_deck / E_girder) on one girder
    with its share of the width; mass of deck, girders and diaphragms smeared along the span."""
    n = m.deck_modulus / m.girder_modulus
    b = m.width / m.girders
    t = m.deck_thickness
    y_deck = m.girder_depth + m.haunch + t / 2
    a_deck = n * b * t
    y_na = (m.girder_area * m.girder_centroid + a_deck * y_deck) / (m.girder_area + a_deck)
    inertia = (m.girder_inertia + m.girder_area * (y_na - m.girder_centroid) ** 2
               + a_deck * (y_deck - y_na) ** 2 + n * b * t**3 / 12)
    EI = m.girder_modulus * inertia * m.girders
    mass = (m.deck_density * t * m.width + m.girders * m.girder_density * m.girder_area
            + 3 * (m.girders - 1) * m.girder_spacing * m.diaphragm_width * m.diaphragm_depth
            * m.girder_density / m.span)
    return EI, mass, y_na


def test_girder_first_frequency_against_hand_estimates(girder):
    m = fe.GirderModel()
    EI, mass, _ = _composite_hand_estimate(m)
    L = m.span
    f_beam = np.pi / (2 * L**2) * np.sqrt(EI / mass)
    # bearings: Rayleigh-Ritz with the beam's sine and a rigid settlement on the 2 x girders springs
    kv = 2 * m.girders * m.bearing_modulus * m.bearing_area / m.bearing_thickness
    K = np.diag([np.pi**4 * EI / (2 * L**3), kv])
    Mr = np.array([[mass * L / 2, 2 * mass * L / np.pi], [2 * mass * L / np.pi, mass * L]])
    f_rr = np.sqrt(sl.eigh(K, Mr, eigvals_only=True)[0]) / (2 * np.pi)
    desc = describe_modes(girder)
    first = desc.index("1st bending")
    assert girder.frequencies_hz[first] == pytest.approx(f_rr, rel=0.02)
    # with rigid vertical and free horizontal bearings the FE model is the composite beam
    simple = fe.girder_bridge(fe.GirderModel(modes=6, bearing_modulus=5.35e11, bearing_shear_modulus=1e3))
    k = describe_modes(simple).index("1st bending")
    assert simple.frequencies_hz[k] == pytest.approx(f_beam, rel=0.01)
    assert desc[first + 1:first + 2] == ["1st torsion"]


def test_girder_bottom_flange_strain_shows_composite_action(girder):
    """Bottom-flange strain = curvature x height of the composite neutral axis above the girder
    bottom (full composite action through the rigid links): eps = y_na w''."""
    m = fe.GirderModel()
    _, _, y_na = _composite_hand_estimate(m)
    k = describe_modes(girder).index("1st bending")
    line = np.isclose(girder.y, m.girder_y[3])
    order = np.argsort(girder.x[line])
    xg, w, e = girder.x[line][order], girder.shapes[line, k][order], girder.strain_shapes[line, k][order]
    i = np.argmin(np.abs(xg - m.span / 2))
    dx = xg[1] - xg[0]
    curvature = (w[i + 1] - 2 * w[i] + w[i - 1]) / dx**2
    assert e[i] / curvature == pytest.approx(y_na, rel=0.03)


@pytest.mark.parametrize("route", list(ROUTES))
def test_crossing_routes_at_crawl_speed_match_fe_static(route, slab):
    """A vehicle along each of the paper's routes R1-R4 at crawl speed: the deflections at S1,
    S2, S4, S5 (the nearest FE nodes) when it is at midspan equal the FE static deflection
    under its weight there."""
    yr = ROUTES[route]
    m = fe.SlabModel()
    x, y, w = fe.slab_static_deflection(m, [[(6.0, yr, 5000.0 * 9.81)]])
    nodes = {s: int(np.argmin((x - sx) ** 2 + (y - sy) ** 2)) for s, (sx, sy) in STATIONS.items()}
    sensors = [Sensor(s, "displacement", x[k], y[k]) for s, k in nodes.items()]
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=0.5, y=yr)
    res = Crossing(slab.with_damping(0.05), [car], sensors, dt=0.02, duration=12.0).simulate(record_states=False)
    for s, k in nodes.items():
        assert res.response(s)[-1] == pytest.approx(w[0, k], rel=0.02), (route, s)


def test_modal_file_round_trip_gives_same_responses(slab, tmp_path):
    from vbident import write_modal_npz
    back = read_modal_npz(write_modal_npz(tmp_path / "slab.npz", slab))
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=10.0, y=2.0)
    s = [Sensor("S5", "strain", 6.0, 4.0), Sensor("S5a", "acceleration", 6.0, 4.0)]
    a = Crossing(slab, [car], s, dt=1e-3).simulate()
    b = Crossing(back, [car], s, dt=1e-3).simulate()
    np.testing.assert_array_equal(a.responses, b.responses)


def test_cache_avoids_rebuild_and_keys_on_inputs(monkeypatch, tmp_path):
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    small = fe.SlabModel(modes=4, mesh=(8, 4))
    first = fe.slab_bridge(small)
    assert len(list(tmp_path.glob("slab-*.npz"))) == 1

    def no_build(*a, **k):
        raise AssertionError("rebuilt although cached")
    monkeypatch.setattr(fe, "_run_isolated", no_build)
    again = fe.slab_bridge(small)
    np.testing.assert_array_equal(first.shapes, again.shapes)
    with pytest.raises(AssertionError, match="rebuilt"):
        fe.slab_bridge(dataclasses.replace(small, thickness=0.31))          # other inputs, other key


def test_scenario_keys_are_the_builders_inputs():
    """Every key of a slab/girder table is a builder input, except the damping keys every bridge
    kind shares (applied to the modes after the build)."""
    shared = {"kind", "damping", "rayleigh_modes"}
    assert set(SlabSpec.model_fields) - shared == {f.name for f in dataclasses.fields(fe.SlabModel)}
    assert set(GirderSpec.model_fields) - shared == {f.name for f in dataclasses.fields(fe.GirderModel)}


def test_paper_slab_example_scenario_simulates(tmp_path):
    from importlib import resources
    with resources.as_file(resources.files("vbident") / "examples" / "paper_slab.toml") as p:
        built = load_scenario(p)
    assert built.bridge.n_modes == 50 and built.bridge.y_range == (0.0, 8.0)
    res = built.crossing().simulate()
    assert res.responses.shape == (1, 4, 1201)
    assert res.response("S5_d").min() < 0 < res.response("S5_e").max()


def test_bad_slab_inputs_are_named(tmp_path):
    from vbident import ScenarioError
    p = tmp_path / "s.toml"
    base = ('[[vehicles]]\nmodel="sdof"\nmass=5000.0\nstiffness=1e6\nspeed=10.0\ny={y}\n'
            '[[sensors]]\nname="a"\nkind="displacement"\nx=6.0\ny=4.0\n[simulation]\ndt=0.001\n')
    p.write_text('[bridge]\nkind="slab"\nthicknes=0.3\n' + base.format(y=2.0))
    with pytest.raises(ScenarioError, match=r"bridge: unknown key 'thicknes'; did you mean 'thickness'"):
        load_scenario(p)
    p.write_text('[bridge]\nkind="slab"\nmesh=[24]\n' + base.format(y=2.0))
    with pytest.raises(ScenarioError, match=r"bridge.mesh"):
        load_scenario(p)
    p.write_text('[bridge]\nkind="slab"\nmodes=4\nmesh=[8, 4]\n' + base.format(y=9.0))
    with pytest.raises(ScenarioError, match=r"vehicles\[0\].y: 9.0 is off the deck \(allowed: 0 <= y <= 8\)"):
        load_scenario(p)


def test_modes_command_prints_table_writes_file_and_picture(tmp_path):
    from importlib import resources

    from typer.testing import CliRunner

    from vbident.cli import app
    p = tmp_path / "slab.toml"
    p.write_text('[bridge]\nkind = "slab"\nyoungs_modulus = 21e9\nmodes = 6\nmesh = [24, 16]\n')
    out, png = tmp_path / "m.npz", tmp_path / "m.png"
    r = CliRunner().invoke(app, ["modes", str(p), "-o", str(out), "--plot", str(png)])
    assert r.exit_code == 0, r.output
    assert "1st bending" in r.output and "1st torsion" in r.output and "2.87" in r.output
    back = read_modal_npz(out)
    assert back.n_modes == 6 and back.frequencies_hz[0] == pytest.approx(2.87, abs=0.01)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with resources.as_file(resources.files("vbident") / "examples" / "yang_yau.toml") as yy:
        r = CliRunner().invoke(app, ["modes", str(yy)])
    assert r.exit_code == 0 and "4.778" in r.output and "3rd bending" in r.output
    r = CliRunner().invoke(app, ["modes", str(p), "-o", str(tmp_path / "m.txt")])
    assert r.exit_code == 2 and "should end in .npz" in r.output
