"""Modal bridges: the .npz file, interpolation at contact points (Eq. 12-17), and the same
crossing on a beam and on a modal file written from its modes."""

import numpy as np
import pytest

from vbident import (BeamBridge, Crossing, DataFileError, ModalBridge, Sensor, Vehicle,
                     iso8608_road, read_modal_npz, write_modal_npz)

YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)


def test_beam_and_modal_file_give_the_same_responses(tmp_path):
    beam = BeamBridge(**YY, modes=10, damping_ratio=0.02, bottom_fibre=0.5)
    path = write_modal_npz(tmp_path / "beam.npz", beam.to_modal(401))
    modal = read_modal_npz(path)
    assert modal.is_line and modal.n_modes == 10
    np.testing.assert_allclose(modal.frequencies_hz, beam.frequencies_hz, rtol=1e-15)
    sensors = [Sensor("d", "displacement", 11.0), Sensor("a", "acceleration", 7.3),
               Sensor("e", "strain", 12.5)]
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=15.0, x0=-3.0)
    road = iso8608_road(64e-6, seed=2)
    r_beam = Crossing(beam, [car], sensors, road, dt=1e-3).simulate()
    r_modal = Crossing(modal, [car], sensors, road, dt=1e-3).simulate()
    for name in ("d", "a", "e"):
        a, b = r_beam.response(name), r_modal.response(name)
        assert np.max(np.abs(a - b)) < 1e-5 * np.abs(a).max(), name


def test_line_deck_strain_from_curvature_when_no_strain_shapes(tmp_path):
    beam = BeamBridge(**YY, modes=5, bottom_fibre=0.5)
    m = beam.to_modal(801)
    line = ModalBridge(m.frequencies_hz, m.damping_ratios, m.x, m.y, m.shapes, bottom_fibre=0.5)
    x = np.linspace(1.0, 24.0, 17)
    np.testing.assert_allclose(line.strains_at(x, 0 * x), beam.strains_at(x), rtol=0,
                               atol=1e-4 * np.abs(beam.strains_at(x)).max())
    no = ModalBridge(m.frequencies_hz, m.damping_ratios, m.x, m.y, m.shapes)
    assert not no.has_strain
    with pytest.raises(ValueError, match="strain"):
        no.strains_at([3.0], [0.0])


def _plate(nx=6, ny=4, L=12.0, W=8.0, distort=0.0, modes=3):
    xs, ys = np.linspace(0, L, nx + 1), np.linspace(0, W, ny + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    # move interior nodes to make general (non-rectangular) quads
    inner = (X > 0) & (X < L) & (Y > 0) & (Y < W)
    X = X + distort * inner * np.sin(3.1 * X + 1.7 * Y)
    Y = Y + distort * inner * np.cos(2.3 * X - 0.9 * Y)
    x, y = X.ravel(), Y.ravel()
    idx = np.arange(x.size).reshape(nx + 1, ny + 1)
    quads = np.array([[idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]]
                      for i in range(nx) for j in range(ny)])
    # fields that bilinear elements reproduce exactly: a + b x + c y + d x y
    coef = np.array([[0.1, 0.02, -0.03, 0.004], [0.0, -0.05, 0.01, 0.002], [1.0, 0.0, 0.0, 0.0]])[:modes]
    shapes = np.stack([c[0] + c[1] * x + c[2] * y + c[3] * x * y for c in coef], axis=1)
    return ModalBridge(np.arange(1.0, modes + 1), np.zeros(modes), x, y, shapes, shapes * 1e-3, quads), coef


@pytest.mark.parametrize("distort", [0.0, 0.25])
def test_plate_deck_bilinear_interpolation_is_exact_for_bilinear_fields(distort):
    deck, coef = _plate(distort=distort)
    rng = np.random.default_rng(0)
    px, py = rng.uniform(0, 12, 200), rng.uniform(0, 8, 200)
    got = deck.shapes_at(px, py)
    slope = deck.slopes_at(px, py)
    for k, c in enumerate(coef):
        if distort == 0.0:       # on rectangles a + bx + cy + dxy is in the element space
            np.testing.assert_allclose(got[:, k], c[0] + c[1] * px + c[2] * py + c[3] * px * py, atol=1e-12)
            np.testing.assert_allclose(slope[:, k], c[1] + c[3] * py, atol=1e-12)
        elif c[3] == 0.0:        # on general quads only linear fields are
            np.testing.assert_allclose(got[:, k], c[0] + c[1] * px + c[2] * py, atol=1e-12)
            np.testing.assert_allclose(slope[:, k], c[1], atol=1e-10)
    np.testing.assert_allclose(deck.strains_at(px, py), got * 1e-3, atol=1e-14)
    # off the bridge (approach): zero; inside the x range but off the deck: an error
    assert np.all(deck.shapes_at([-1.0, 12.5], [4.0, 4.0]) == 0.0)
    with pytest.raises(ValueError, match="not on any deck element"):
        deck.shapes_at([6.0], [9.0])
    assert deck.y_range == (0.0, 8.0) and not deck.is_line


@pytest.mark.parametrize("order", ["as built", "corners rotated, elements shuffled"])
def test_plate_deck_on_a_regular_grid_is_located_by_its_grid_lines(order):
    """A deck meshed as a tensor grid of rectangles (an FE slab's) is located by searching its
    grid lines; a distorted one is not a grid. Both ways give the same shapes and slopes (to
    round-off) at random points, at the nodes, on the grid lines and at both supports."""
    deck, _ = _plate(nx=12, ny=5, distort=0.0)
    if order != "as built":
        rng = np.random.default_rng(3)
        q = np.roll(deck.quads, 1, axis=1)[rng.permutation(deck.quads.shape[0])]
        deck = ModalBridge(deck.frequencies_hz, deck.damping_ratios, deck.x, deck.y, deck.shapes,
                           deck.strain_shapes, q)
    assert deck._grid() is not None
    assert _plate(nx=12, ny=5, distort=0.25)[0]._grid() is None
    rng = np.random.default_rng(1)
    gx, gy = np.linspace(0, 12, 13), np.linspace(0, 8, 6)
    px = np.concatenate([rng.uniform(0, 12, 300), np.repeat(gx, 6), [0.0, 12.0, 0.0, 12.0]])
    py = np.concatenate([rng.uniform(0, 8, 300), np.tile(gy, 13), [0.0, 8.0, 3.3, 4.1]])
    on_grid = [deck.shapes_at(px, py), deck.slopes_at(px, py), deck.strains_at(px, py)]
    deck._cache.clear()
    deck._cache["grid"] = None                                           # the k-d tree and Newton
    by_tree = [deck.shapes_at(px, py), deck.slopes_at(px, py), deck.strains_at(px, py)]
    interior = ~np.isin(px, gx)                     # on a grid line x the slope jumps: either side
    for k, (a, b) in enumerate(zip(on_grid, by_tree)):
        rows = interior if k == 1 else slice(None)
        np.testing.assert_allclose(a[rows], b[rows], rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match="not on any deck element"):
        ModalBridge(deck.frequencies_hz, deck.damping_ratios, deck.x, deck.y, deck.shapes,
                    quads=deck.quads).shapes_at([6.0], [9.0])


def test_plate_deck_slope_is_consistent_with_shape():
    deck, _ = _plate(nx=24, ny=8, distort=0.0)
    x = np.linspace(0.3, 11.7, 50)
    y = np.full_like(x, 3.3)
    h = 1e-6
    fd = (deck.shapes_at(x + h, y) - deck.shapes_at(x - h, y)) / (2 * h)
    np.testing.assert_allclose(deck.slopes_at(x, y), fd, atol=1e-6)


def test_modal_file_errors(tmp_path):
    with pytest.raises(DataFileError, match="does not exist"):
        read_modal_npz(tmp_path / "nope.npz")
    np.savez(tmp_path / "bad.npz", frequencies_hz=np.array([1.0, 2.0]), x=np.zeros(3))
    with pytest.raises(DataFileError, match="lacks the key.*damping_ratios"):
        read_modal_npz(tmp_path / "bad.npz")
    m = BeamBridge(**YY, modes=3).to_modal(11)
    np.savez(tmp_path / "shape.npz", frequencies_hz=m.frequencies_hz, damping_ratios=m.damping_ratios,
             x=m.x, y=m.y, shapes=m.shapes[:, :2])
    with pytest.raises(DataFileError, match=r"shapes must have shape \(nodes, modes\) = \(11, 3\)"):
        read_modal_npz(tmp_path / "shape.npz")
    np.savez(tmp_path / "plate.npz", frequencies_hz=m.frequencies_hz, damping_ratios=m.damping_ratios,
             x=m.x, y=np.linspace(0, 1, 11), shapes=m.shapes)
    with pytest.raises(DataFileError, match="'quads' is required"):
        read_modal_npz(tmp_path / "plate.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(DataFileError, match="is not a .npz file"):
        read_modal_npz(tmp_path / "text.npz")


def test_vehicle_on_plate_deck_crosses_and_loads_under_its_lane(tmp_path):
    """A plate deck of a simply supported 'beam' mode that also varies across: the wheel at
    y sees the shape at y (the force enters through N(x, y), Eq. 14)."""
    L, W = 12.0, 8.0
    nx, ny = 48, 8
    xs, ys = np.linspace(0, L, nx + 1), np.linspace(0, W, ny + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    x, y = X.ravel(), Y.ravel()
    idx = np.arange(x.size).reshape(nx + 1, ny + 1)
    quads = np.array([[idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]]
                      for i in range(nx) for j in range(ny)])
    m_total = 2300 * 0.3 * L * W
    phi = np.sqrt(2 / m_total) * np.sin(np.pi * x / L) * (1 + 0.5 * (y - W / 2) / W)
    deck = ModalBridge([3.0], [0.0], x, y, phi[:, None], None, quads)
    path = write_modal_npz(tmp_path / "deck.npz", deck)
    deck = read_modal_npz(path)
    peaks = []
    for lane in (2.0, 6.0):
        car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6}, speed=10.0, y=lane)
        r = Crossing(deck, [car], [Sensor("s", "displacement", 6.0, 4.0)], dt=1e-3).simulate()
        peaks.append(-r.response("s").min())
    # the modal force scales with the shape under the lane: (1 - 0.125) vs (1 + 0.125)
    assert peaks[1] / peaks[0] == pytest.approx(1.125 / 0.875, rel=0.03)
