"""Modal files from other programs: the CSV layout (round trip, units, every error) and ANSYS
MAPDL modal results (.rst) through the optional extra ``vbident[ansys]``.

The ANSYS tests use only the example result file shipped inside ansys-mapdl-reader. They skip
when the package is not installed, except under CI (CI=true), which installs the extra and where
a missing package is a failure."""

import os
import shutil
import sys

import numpy as np
import pytest
import scipy.linalg

from vbident.bridge.beam import BeamBridge
from vbident.bridge.files import (LENGTH_UNITS, MASS_UNITS, _face_quads, _grid_quads,
                                  read_ansys_rst, read_modal_csv, write_modal_csv)
from vbident.bridge.modal import ModalBridge
from vbident.errors import DataFileError


def plate_bridge(nx=4, ny=3, m=3, strain=True):
    """A small plate deck on a regular grid with made-up (finite, distinct) values."""
    xs, ys = np.linspace(0.0, 12.0, nx), np.linspace(0.0, 4.5, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    x, y = X.ravel(), Y.ravel()
    idx = np.arange(nx * ny).reshape(nx, ny)
    quads = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(),
                             idx[:-1, 1:].ravel()])
    k = np.arange(1, m + 1)
    shapes = np.sin(np.outer(x, k) * np.pi / 12.0) * np.cos(np.outer(y, k) / 3.0) / 77.7
    return ModalBridge(1.3 * k ** 1.7 + 0.1 / 3, 0.01 * k / 3, x, y, shapes,
                       shapes * 1.234e-5 if strain else None, quads)


def same(a: ModalBridge, b: ModalBridge):
    for name in ("frequencies_hz", "damping_ratios", "x", "y", "shapes", "strain_shapes", "quads"):
        u, v = getattr(a, name), getattr(b, name)
        assert (u is None) == (v is None), name
        if u is not None:
            assert u.shape == v.shape and np.array_equal(u, v), name


# ----------------------------------------------------------------------------- CSV round trip
def test_csv_round_trip_line_deck_with_strain(tmp_path):
    beam = BeamBridge(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0,
                      modes=6, damping_ratio=0.02, bottom_fibre=0.5).to_modal(101)
    paths = write_modal_csv(tmp_path / "beam", beam)
    assert sorted(paths) == ["modes", "nodes", "shapes"]
    assert paths["shapes"].read_text().splitlines()[0] == "node,mode,uz,strain"
    back = read_modal_csv(**paths)
    same(beam, back)
    assert back.is_line


def test_csv_round_trip_plate_deck(tmp_path):
    plate = plate_bridge(strain=False)
    paths = write_modal_csv(tmp_path, plate)
    assert paths["quads"].read_text().splitlines()[0] == "n1,n2,n3,n4"
    same(plate, read_modal_csv(**paths))


def test_csv_node_ids_are_arbitrary_and_rows_in_any_order(tmp_path):
    (tmp_path / "nodes.csv").write_text("node,x,y\n17,0,0\n3,5.0,0\n100,10,0\n")
    (tmp_path / "modes.csv").write_text("mode,frequency_hz,damping_ratio\n2,9.0,0.01\n1,3.0,0.02\n")
    (tmp_path / "shapes.csv").write_text(
        "node,mode,uz\n100,2,-1\n3,1,2\n17,1,0\n17,2,0.5\n3,2,0.25\n100,1,4\n")
    b = read_modal_csv(tmp_path / "nodes.csv", tmp_path / "modes.csv", tmp_path / "shapes.csv")
    np.testing.assert_array_equal(b.frequencies_hz, [3.0, 9.0])
    np.testing.assert_array_equal(b.damping_ratios, [0.02, 0.01])
    np.testing.assert_array_equal(b.x, [0.0, 5.0, 10.0])
    np.testing.assert_array_equal(b.shapes, [[0.0, 0.5], [2.0, 0.25], [4.0, -1.0]])
    assert b.strain_shapes is None


# ----------------------------------------------------------------------------- units
def fe_beam(metres: float, kilograms: float, n_el=16, modes=5):
    """Simply supported Euler-Bernoulli beam FE model (consistent mass) built and solved in the
    unit system (length unit = ``metres`` m, mass unit = ``kilograms`` kg, s): the numbers a
    user's FE program would write. Returns x, frequencies (Hz), mass-normalised vertical shapes
    and bottom-fibre strain shapes at the nodes, all in that unit system."""
    L, E, I, rho, A, c = 20.0, 30e9, 0.5, 2500.0, 2.0, 0.6            # SI
    L, I, A, c = L / metres, I / metres ** 4, A / metres ** 2, c / metres
    E, rho = E * metres / kilograms, rho * metres ** 3 / kilograms    # kg/(m s^2), kg/m^3
    h, mu, EI = L / n_el, rho * A, E * I
    ke = EI / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                 [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    me = mu * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                  [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    nd = 2 * (n_el + 1)
    K, M = np.zeros((nd, nd)), np.zeros((nd, nd))
    for e in range(n_el):
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += ke
        M[s, s] += me
    free = np.setdiff1d(np.arange(nd), [0, nd - 2])                   # w = 0 at both supports
    w2, v = scipy.linalg.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)])   # v^T M v = I
    full = np.zeros((nd, modes))
    full[free] = v[:, :modes]
    w, th = full[0::2], full[1::2]
    curv = np.empty_like(w)                                           # w'' of the Hermite cubic
    curv[:-1] = (-6 * w[:-1] - 4 * h * th[:-1] + 6 * w[1:] - 2 * h * th[1:]) / h ** 2
    curv[-1] = (6 * w[-2] + 2 * h * th[-2] - 6 * w[-1] + 4 * h * th[-1]) / h ** 2
    return np.linspace(0.0, L, n_el + 1), np.sqrt(w2[:modes]) / (2 * np.pi), w, c * curv


def write_csv(folder, x, y, f, zeta, shapes, strain):
    folder.mkdir()
    n, m = shapes.shape
    (folder / "nodes.csv").write_text("node,x,y\n" + "".join(
        f"{i + 1},{float(x[i])!r},{float(y[i])!r}\n" for i in range(n)))
    (folder / "modes.csv").write_text("mode,frequency_hz,damping_ratio\n" + "".join(
        f"{k + 1},{float(f[k])!r},{float(zeta[k])!r}\n" for k in range(m)))
    (folder / "shapes.csv").write_text("node,mode,uz,strain\n" + "".join(
        f"{i + 1},{k + 1},{float(shapes[i, k])!r},{float(strain[i, k])!r}\n" for i in range(n) for k in range(m)))
    return {p: folder / f"{p}.csv" for p in ("nodes", "modes", "shapes")}


@pytest.mark.parametrize("length_unit, mass_unit", [("mm", "t"), ("in", "lbf_s2_per_in"),
                                                    ("ft", "slug"), ("mm", "kg")])
def test_units_an_fe_model_solved_in_other_units_reads_as_the_si_one(tmp_path, length_unit, mass_unit):
    """The same beam solved in SI and in (length_unit, mass_unit): read with those units, the
    second file equals the first. Mass-normalised shapes change with the mass unit only
    (1/sqrt(mass)); strain shapes with both."""
    x0, f0, s0, e0 = fe_beam(1.0, 1.0)
    x1, f1, s1, e1 = fe_beam(LENGTH_UNITS[length_unit], MASS_UNITS[mass_unit])
    sign = np.sign(np.sum(s0 * s1, axis=0))        # eigenvector signs, per mode (one node can be a zero)
    s1, e1 = s1 * sign, e1 * sign
    if (length_unit, mass_unit) != ("mm", "kg"):   # the file's numbers really differ from SI's
        assert not np.allclose(s1, s0, rtol=0.1) and not np.allclose(x1, x0, rtol=0.1)
    zeta = np.full(f0.size, 0.02)
    si = read_modal_csv(**write_csv(tmp_path / "si", x0, 0 * x0, f0, zeta, s0, e0))
    other = read_modal_csv(**write_csv(tmp_path / "other", x1, 0 * x1, f1, zeta, s1, e1),
                           length_unit=length_unit, mass_unit=mass_unit)
    for name in ("frequencies_hz", "x", "shapes", "strain_shapes"):
        a, b = getattr(si, name), getattr(other, name)
        np.testing.assert_allclose(b, a, rtol=1e-8, atol=1e-10 * np.abs(a).max(), err_msg=name)
    # and the result is the physics of the SI beam (a BeamBridge is the continuum limit)
    beam = BeamBridge(length=20.0, youngs_modulus=30e9, second_moment=0.5, mass_per_length=5000.0,
                      modes=5, bottom_fibre=0.6)
    np.testing.assert_allclose(other.frequencies_hz[:3], beam.frequencies_hz[:3], rtol=1e-3)
    np.testing.assert_allclose(np.abs(other.shapes[8, 0]), np.abs(beam.shapes_at([10.0])[0, 0]),
                               rtol=1e-4)


def test_units_bottom_fibre_and_coordinates_convert(tmp_path):
    beam = BeamBridge(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0,
                      modes=3).to_modal(51)
    paths = write_modal_csv(tmp_path, beam)
    b = read_modal_csv(**paths, length_unit="ft", bottom_fibre=2.0)
    np.testing.assert_allclose(b.x, beam.x * 0.3048, rtol=1e-15)
    assert b.bottom_fibre == pytest.approx(0.6096, rel=1e-15)
    np.testing.assert_array_equal(b.shapes, beam.shapes)             # kg: shapes unchanged
    t = read_modal_csv(**paths, mass_unit="t")
    np.testing.assert_allclose(t.shapes, beam.shapes / np.sqrt(1000.0), rtol=1e-15)


def test_not_normalised_shapes_are_scaled_with_the_mass_matrix(tmp_path):
    rng = np.random.default_rng(3)
    n, m = 7, 3
    x = np.linspace(0.0, 6.0, n)
    lumped = rng.uniform(1.0, 3.0, n)                       # tonnes at the nodes
    phi = rng.normal(size=(n, m))
    unit = phi / np.sqrt(np.einsum("nm,n,nm->m", phi, lumped, phi))  # Phi^T M Phi = 1 (t)
    raw = unit * np.array([3.0, -0.2, 40.0])                # arbitrary scale per mode
    paths = write_csv(tmp_path / "f", x, 0 * x, [1.0, 2.0, 3.0], [0.0] * 3, raw, raw * 1e-3)
    b = read_modal_csv(**paths, mass_unit="t", normalised=False, mass_matrix=lumped)
    expect = unit * np.sign([3.0, -0.2, 40.0]) / np.sqrt(1000.0)
    np.testing.assert_allclose(b.shapes, expect, rtol=1e-12)
    np.testing.assert_allclose(b.strain_shapes, expect * 1e-3, rtol=1e-12)
    b2 = read_modal_csv(**paths, mass_unit="t", normalised=False, mass_matrix=np.diag(lumped))
    np.testing.assert_allclose(b2.shapes, expect, rtol=1e-12)
    with pytest.raises(DataFileError, match=r"normalised=False .* give mass_matrix="):
        read_modal_csv(**paths, normalised=False)
    with pytest.raises(DataFileError, match=r"mass_matrix has shape \(3,\); it must be \(7, 7\)"):
        read_modal_csv(**paths, normalised=False, mass_matrix=np.ones(3))
    with pytest.raises(DataFileError, match="only used with normalised=False"):
        read_modal_csv(**paths, mass_matrix=lumped)


# ----------------------------------------------------------------------------- CSV errors
def edit(path, old, new):
    text = path.read_text()
    assert old in text, (old, text[:200])
    path.write_text(text.replace(old, new, 1))


# (file, old text, new text, regex the message must match); the valid files are a 3-node line
# deck with 2 modes (write_modal_csv of small_line()).
CASES = [
    ("nodes", "node,x,y", "node,x", r"nodes file '.*nodes\.csv' lacks the column\(s\) y"),
    ("nodes", "node,x,y", "node,x,y,z", r"nodes file .* unknown column\(s\) z \(allowed: node, x, y\)"),
    ("modes", "mode,frequency_hz,damping_ratio", "mode,frequency,damping_ratio",
     r"modes file '.*modes\.csv' lacks the column\(s\) frequency_hz"),
    ("shapes", "node,mode,uz", "node,mode,w", r"shapes file .* lacks the column\(s\) uz"),
    ("nodes", "2,5,0\n", "2,abc,0\n", r"nodes file .*, column 'x', line 3: 'abc' is not a number"),
    ("nodes", "2,5,0\n", "2,nan,0\n", r"column 'x', line 3: 'nan' is not allowed .*NaN"),
    ("shapes", "2,1,2\n", "2,1,NaN\n", r"shapes file .*, column 'uz', line 4: 'NaN' is not allowed"),
    ("shapes", "2,1,2\n", "2,1,inf\n", r"column 'uz', line 4: 'inf' is not allowed"),
    ("nodes", "2,5,0\n", "2.5,5,0\n", r"column 'node', line 3: '2.5' is not an integer"),
    ("nodes", "3,10,0\n", "1,10,0\n", r"column 'node', line 4: node id 1 appears twice "
                                      r"\(first on line 2\)"),
    ("shapes", "3,2,-1\n", "9,2,-1\n", r"shapes file .*, column 'node', line 7: node 9 is not in "
                                       r"the nodes file"),
    ("shapes", "3,2,-1\n", "", r"shapes file .*, columns 'node','mode': no row for node 3, mode 2"),
    ("shapes", "3,2,-1\n", "3,1,-1\n", r"column 'node', line 7: node 3, mode 1 appears twice"),
    ("shapes", "3,2,-1\n", "3,3,-1\n", r"column 'mode', line 7: mode 3 is not in the modes file"),
    ("modes", "2,9,0.01\n", "2,2.5,0.01\n", r"modes file .*, column 'frequency_hz', line 3: mode 2 "
                                            r"has 2.5 Hz, below mode 1's 3.0 Hz"),
    ("modes", "1,3,0.02\n", "1,0,0.02\n", r"column 'frequency_hz', line 2: 0.0 Hz .* must be > 0"),
    ("modes", "2,9,0.01\n", "2,9,-0.01\n", r"modes file .*, column 'damping_ratio', line 3: -0.01 "
                                           r"for mode 2; damping ratios must be >= 0"),
    ("modes", "2,9,0.01\n", "3,9,0.01\n", r"column 'mode', line 3: mode 3 is outside 1..2"),
    ("modes", "2,9,0.01\n", "1,9,0.01\n", r"column 'mode', line 3: mode 1 appears twice"),
    ("nodes", "3,10,0\n", "3,10,0,7\n", r"nodes file .*, line 4: 4 values for the 3 columns"),
    ("nodes", "3,10,0\n", "3,10,1\n", r"column 'y', line 4: y = 1.0 differs .* give quads"),
    ("shapes", "node,mode,uz\n1,1,0\n1,2,0.5\n2,1,2\n2,2,0.25\n3,1,4\n3,2,-1\n", "node,mode,uz\n",
     r"shapes file .* has a header but no data rows"),
]


def small_line(folder):
    folder.mkdir(exist_ok=True)
    (folder / "nodes.csv").write_text("node,x,y\n1,0,0\n2,5,0\n3,10,0\n")
    (folder / "modes.csv").write_text("mode,frequency_hz,damping_ratio\n1,3,0.02\n2,9,0.01\n")
    (folder / "shapes.csv").write_text("node,mode,uz\n1,1,0\n1,2,0.5\n2,1,2\n2,2,0.25\n3,1,4\n3,2,-1\n")
    return {p: folder / f"{p}.csv" for p in ("nodes", "modes", "shapes")}


def test_the_small_line_files_are_valid(tmp_path):
    b = read_modal_csv(**small_line(tmp_path))
    assert b.n_modes == 2 and b.is_line


@pytest.mark.parametrize("which, old, new, message", CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_csv_error(tmp_path, which, old, new, message):
    paths = small_line(tmp_path)
    edit(paths[which], old, new)
    with pytest.raises(DataFileError, match=message):
        read_modal_csv(**paths)


def quads_case(tmp_path, text):
    paths = write_modal_csv(tmp_path, plate_bridge(nx=3, ny=2, m=2))
    paths["quads"].write_text(text)
    return paths


@pytest.mark.parametrize("text, message", [
    ("n1,n2,n3,n4\n1,2,4,3\n3,5,6,4\n",
     r"quads file .*, column 'n1', line 2: the quad 1, 2, 4, 3 has signed area -27 \(clockwise"),
    ("n1,n2,n3,n4\n1,2,4,4\n", r"column 'n1', line 2: the quad 1, 2, 4, 4 repeats a node"),
    ("n1,n2,n3,n4\n1,3,4,99\n", r"quads file .*, column 'n4', line 2: node 99 is not in the nodes file"),
    ("n1,n2,n3\n1,3,4\n", r"quads file .* lacks the column\(s\) n4"),
])
def test_csv_quads_errors(tmp_path, text, message):
    with pytest.raises(DataFileError, match=message):
        read_modal_csv(**quads_case(tmp_path, text))


def test_csv_quads_counter_clockwise_are_accepted(tmp_path):
    # nodes 1 (0, 0), 2 (0, 4.5), 3 (6, 0), 4 (6, 4.5), 5 (12, 0), 6 (12, 4.5)
    b = read_modal_csv(**quads_case(tmp_path, "n1,n2,n3,n4\n1,3,4,2\n3,5,6,4\n"))
    np.testing.assert_array_equal(b.quads, [[0, 2, 3, 1], [2, 4, 5, 3]])


def test_csv_file_and_argument_errors(tmp_path):
    paths = small_line(tmp_path)
    with pytest.raises(DataFileError, match=r"modes file '.*nope\.csv' does not exist"):
        read_modal_csv(paths["nodes"], tmp_path / "nope.csv", paths["shapes"])
    with pytest.raises(DataFileError, match=r"length_unit = 'km' is not allowed \(allowed: m, mm"):
        read_modal_csv(**paths, length_unit="km")
    with pytest.raises(DataFileError, match=r"mass_unit = 'lb' is not allowed .*lbf_s2_per_in"):
        read_modal_csv(**paths, mass_unit="lb")
    (tmp_path / "empty.csv").write_text("\n")
    with pytest.raises(DataFileError, match=r"nodes file .*empty\.csv' is empty"):
        read_modal_csv(tmp_path / "empty.csv", paths["modes"], paths["shapes"])
    edit(paths["nodes"], "3,10,0\n", "3,5,0\n")        # two nodes at x = 5 on a line deck
    with pytest.raises(DataFileError, match="distinct node x"):
        read_modal_csv(**paths)


# ----------------------------------------------------------------------------- deck faces
def test_face_quads_keep_corners_of_quadratic_faces_and_skip_edges():
    # an 8-node quadratic quad (corners 1-4, mid-sides 5-8) and a 20-node brick whose top face
    # is that quad's neighbour: corners 2, 9, 10, 3 on the deck; plus a beam along an edge.
    deck = {1: (0, 0), 2: (2, 0), 3: (2, 1), 4: (0, 1), 5: (1, 0), 6: (2, .5), 7: (1, 1), 8: (0, .5),
            9: (4, 0), 10: (4, 1), 11: (3, 0), 12: (4, .5), 13: (3, 1)}
    shell = [1, 2, 3, 4, 5, 6, 7, 8]
    brick = [2, 9, 10, 3, 90, 91, 92, 93, 11, 12, 13, 6] + [94, 95, 96, 97, 98, 99, 100, 101]
    beam = [1, 2, 0, 5]
    quads, tri, other = _face_quads([shell, brick, beam, shell], deck, 1e-9)
    assert tri == 0 and other == 0
    assert [sorted(q) for q in quads.tolist()] == [[1, 2, 3, 4], [2, 3, 9, 10]]
    for q in quads:                                     # counter-clockwise
        p = np.array([deck[i] for i in q])
        assert 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]) > 0
    _, tri, _ = _face_quads([[1, 2, 4]], deck, 1e-9)
    assert tri == 1


def test_grid_quads():
    x, y = np.meshgrid([0.0, 1.0, 2.5], [0.0, 0.7], indexing="ij")
    xy = np.column_stack([x.ravel(), y.ravel()])[[3, 0, 5, 1, 4, 2]]   # any order
    q = _grid_quads(xy, 1e-9)
    assert q.shape == (2, 4)
    for e in q:
        p = xy[e]
        assert 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]) > 0
    assert _grid_quads(xy[:-1], 1e-9) is None                        # a node missing
    assert _grid_quads(np.array([[0, 0], [1, 0], [0, 1], [1.5, 1]]), 1e-9) is None


# ----------------------------------------------------------------------------- ANSYS
def test_ansys_without_the_package_says_how_to_install(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ansys.mapdl.reader", None)
    with pytest.raises(DataFileError, match=r"ansys-mapdl-reader, which is not installed .*"
                                            r"pip install 'vbident\[ansys\]'"):
        read_ansys_rst(tmp_path / "file.rst")


@pytest.fixture
def mapdl():
    try:
        from ansys.mapdl import reader
        from ansys.mapdl.reader import examples
    except ImportError as exc:
        if os.environ.get("CI") == "true":
            pytest.fail(f"ansys-mapdl-reader is required under CI (install '.[test,ansys]'): {exc}")
        pytest.skip(f"ansys-mapdl-reader is not installed (pip install 'vbident[ansys]'): {exc}")
    return reader, examples


IN = dict(length_unit="in", mass_unit="lbf_s2_per_in")   # the shipped example: inch, titanium


def patched(tmp_path, examples, word, value, expect):
    """A copy of the shipped example with one 32-bit word of its headers changed."""
    path = tmp_path / "patched.rst"
    shutil.copyfile(examples.rstfile, path)
    a = np.fromfile(path, dtype="<i4")
    assert a[word] == expect
    a[word] = value
    a.tofile(path)
    return path


UNITS_WORD, KAN_WORD = 8, 103 + 2 + 7     # standard header item 'units'; result header 'kan'


def test_ansys_example_frequencies_and_shapes(mapdl):
    reader, examples = mapdl
    result = reader.read_binary(examples.rstfile)
    bridge = read_ansys_rst(examples.rstfile, **IN)
    # what the library itself reports for this modal analysis
    np.testing.assert_array_equal(bridge.frequencies_hz, result.time_values)
    assert bridge.n_modes == result.n_results == 6
    # the top face z = 5 in of the 1 x 1 x 5 in bar: 2 x 2 SOLID186 faces, 9 corner nodes
    assert bridge.shapes.shape == (9, 6) and bridge.quads.shape == (4, 4)
    assert not bridge.is_line and bridge.strain_shapes is None
    np.testing.assert_allclose(np.unique(bridge.x), [0.0, 0.0127, 0.0254], rtol=1e-12)
    np.testing.assert_allclose(np.unique(bridge.y), [0.0, 0.0127, 0.0254], rtol=1e-12)
    # UZ of each mode at those nodes, from the library, in SI (1/sqrt(kg))
    nnum, _ = result.nodal_solution(0)
    xyz = result.mesh.nodes[np.searchsorted(result.mesh.nnum, nnum)]
    top = nnum[np.isclose(xyz[:, 2], 5.0) & np.all(np.isclose(xyz[:, :2] * 2, np.round(xyz[:, :2] * 2)), 1)]
    assert top.size == 9
    rows = np.searchsorted(nnum, np.sort(top))
    for k in range(6):
        uz = result.nodal_solution(k)[1][rows, 2]
        np.testing.assert_allclose(bridge.shapes[:, k], uz / np.sqrt(MASS_UNITS["lbf_s2_per_in"]),
                                   rtol=1e-12)
    # interpolation works on the deck
    assert bridge.shapes_at([0.01], [0.02]).shape == (1, 6)


def test_ansys_example_is_mass_normalised(mapdl):
    """Mode 6 (20137 Hz) is the free-free bar's first axial mode, u_z = sqrt(2/m) cos(pi z/L):
    its end displacement checks the mass normalisation and the conversion to 1/sqrt(kg)."""
    reader, examples = mapdl
    result = reader.read_binary(examples.rstfile)
    rho = result.materials[1]["DENS"] * MASS_UNITS["lbf_s2_per_in"] / 0.0254 ** 3     # kg/m^3
    size = np.ptp(result.mesh.nodes, axis=0) * 0.0254                                # m
    mass = rho * np.prod(size)                                                       # kg
    bridge = read_ansys_rst(examples.rstfile, **IN)
    # 1 % below the rod theory's sqrt(2/m): lateral (Poisson) motion carries kinetic energy too
    assert bridge.shapes[:, 5].mean() == pytest.approx(np.sqrt(2.0 / mass), rel=0.03)
    bottom = read_ansys_rst(examples.rstfile, deck_z=0.0, **IN)
    assert bottom.shapes[:, 5].mean() == pytest.approx(-np.sqrt(2.0 / mass), rel=0.03)


def test_ansys_modes_and_deck_choice(mapdl):
    reader, examples = mapdl
    f = reader.read_binary(examples.rstfile).time_values
    b3 = read_ansys_rst(examples.rstfile, modes=3, **IN)
    np.testing.assert_array_equal(b3.frequencies_hz, f[:3])
    b = read_ansys_rst(examples.rstfile, modes=[6, 1, 3], damping_ratio=[0.01, 0.02, 0.03], **IN)
    np.testing.assert_array_equal(b.frequencies_hz, f[[0, 2, 5]])
    np.testing.assert_array_equal(b.damping_ratios, [0.01, 0.02, 0.03])
    mid = read_ansys_rst(examples.rstfile, deck_z=2.5, tolerance=1e-3, **IN)
    assert mid.shapes.shape == (9, 6)
    with pytest.raises(DataFileError, match=r"modes = 7: the file has 6 modes \(1..6\)"):
        read_ansys_rst(examples.rstfile, modes=7, **IN)
    with pytest.raises(DataFileError, match=r"modes = \[0, 2\]: mode numbers must be in 1..6"):
        read_ansys_rst(examples.rstfile, modes=[0, 2], **IN)
    with pytest.raises(DataFileError, match=r"0 node\(s\) lie at deck z = 0.1 .*z runs from 0.0 to 5.0"):
        read_ansys_rst(examples.rstfile, deck_z=0.1, **IN)
    with pytest.raises(DataFileError, match=r"damping_ratio must be one value or one per mode \(6\)"):
        read_ansys_rst(examples.rstfile, damping_ratio=[0.1, 0.2], **IN)


def test_ansys_units(mapdl, tmp_path):
    reader, examples = mapdl
    with pytest.raises(DataFileError, match=r"unit system is 'User Defined' .*give length_unit="):
        read_ansys_rst(examples.rstfile)
    inches = patched(tmp_path, examples, UNITS_WORD, 4, 0)          # /UNITS,BIN
    assert reader.read_binary(str(inches)).__repr__().count("inches") == 1
    same(read_ansys_rst(inches), read_ansys_rst(examples.rstfile, **IN))
    with pytest.raises(DataFileError, match=r"mass_unit = 't' contradicts the file's unit system "
                                            r"'U.S. Customary units \(inches\)'"):
        read_ansys_rst(inches, mass_unit="t")
    mm = read_ansys_rst(examples.rstfile, length_unit="mm", mass_unit="t")   # say it was mm, t
    np.testing.assert_allclose(mm.x, read_ansys_rst(examples.rstfile, **IN).x / 25.4, rtol=1e-12)


def test_ansys_not_a_modal_result(mapdl, tmp_path):
    reader, examples = mapdl
    static = patched(tmp_path, examples, KAN_WORD, 0, 2)
    with pytest.raises(DataFileError, match=r"analysis type 0 \(static\) is not a modal analysis"):
        read_ansys_rst(static, **IN)
    with pytest.raises(DataFileError, match=r"is a MAPDL FullFile file, not a result file \(\.rst\)"):
        read_ansys_rst(examples.fullfile, **IN)
    text = tmp_path / "text.rst"
    text.write_text("not a result\n")
    with pytest.raises(DataFileError, match=r"text\.rst' is not a readable MAPDL binary file"):
        read_ansys_rst(text, **IN)
    with pytest.raises(DataFileError, match=r"nope\.rst' does not exist"):
        read_ansys_rst(tmp_path / "nope.rst", **IN)


def test_ansys_not_normalised_needs_a_mass_matrix(mapdl):
    reader, examples = mapdl
    with pytest.raises(DataFileError, match=r"normalised=False .*give mass_matrix="):
        read_ansys_rst(examples.rstfile, normalised=False, **IN)
    result = reader.read_binary(examples.rstfile)
    ref = read_ansys_rst(examples.rstfile, **IN)
    nnum, d0 = result.nodal_solution(0)
    dof_ref = np.column_stack([np.repeat(nnum, 3), np.tile([0, 1, 2], nnum.size)])
    M = 4.0 * np.eye(dof_ref.shape[0])
    b = read_ansys_rst(examples.rstfile, normalised=False, mass_matrix=(dof_ref, M), **IN)
    for k in range(6):
        g = 4.0 * np.sum(result.nodal_solution(k)[1] ** 2)
        np.testing.assert_allclose(b.shapes[:, k], ref.shapes[:, k] / np.sqrt(g), rtol=1e-12)
    # the .full file shipped beside it (its mass matrix; the package's example is another run of
    # the model, so Phi^T M Phi is 0.89..1.04 rather than 1 -- the path is what is tested here)
    _, _, Mf = reader.read_binary(examples.fullfile).load_km(sort=True)
    bf = read_ansys_rst(examples.rstfile, normalised=False, mass_matrix=examples.fullfile, **IN)
    v = d0.ravel()                                     # (node, UX/UY/UZ) in dof_ref order
    np.testing.assert_allclose(bf.shapes[:, 0], ref.shapes[:, 0] / np.sqrt(v @ (Mf @ v)), rtol=1e-12)
    with pytest.raises(DataFileError, match="dof_ref must have shape"):
        read_ansys_rst(examples.rstfile, normalised=False, mass_matrix=(dof_ref, M[:3, :3]), **IN)
