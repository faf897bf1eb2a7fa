"""Every input the fuzz suite (tests/test_fuzz.py, benchmarks/fuzz_run.py) found crashing a
reader, kept as a small explicit case: each is now one VbidentError naming the file and the key
or column, bounded in length, with plain numbers -- or, where marked, accepted."""

from __future__ import annotations

import copy
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

import vbident
from vbident.bridge import BeamBridge
from vbident.bridge.files import read_modal_csv, read_modal_npz, write_modal_csv
from vbident.csvfiles import read_two_columns
from vbident.errors import DataFileError, ScenarioError, joined_problems, shown, shown_path
from vbident.measured import read_measured_csv
from vbident.monitor.events import read_event
from vbident.road import ProfileRoad, iso8608_road
from vbident.scenario import build_scenario, read_speed_profile, validate_scenario

EXAMPLE = Path(vbident.__file__).parent / "examples" / "yang_yau.toml"


def refused(exc_type, fn, *parts):
    with pytest.raises(exc_type) as err:
        fn()
    msg = str(err.value)
    assert len(msg) <= 2000 and "np.float64" not in msg and "Traceback" not in msg, msg
    for p in parts:
        assert p in msg, f"{p!r} not in {msg!r}"
    return msg


@pytest.fixture
def example():
    return tomllib.loads(EXAMPLE.read_text())


def build(doc, tmp_path):
    return build_scenario(validate_scenario(doc, "case.toml"), tmp_path, "case.toml")


# ---------------------------------------------------------------------------- message helpers
def test_values_in_messages_are_plain_and_cut():
    assert shown(np.float64(-10.0)) == "-10.0" and shown(np.int64(3)) == "3"
    assert shown(10**400) == "<an integer of about 401 digits>"
    assert len(shown("x" * 5000)) < 120 and "5,000 characters" in shown("x" * 5000)
    assert shown([1.0] * 3000).endswith("(3,000 items)") and len(shown([1.0] * 3000)) < 120
    assert len(shown_path("a" * 5000)) < 230
    text = joined_problems([f"problem {i}: " + "x" * 100 for i in range(100)])
    assert len(text) <= 2000 and text.endswith("more problem(s)")


# ---------------------------------------------------------------------------- two-column profiles
@pytest.mark.parametrize("content, part", [
    ("x,elevation\n0,0\ncaf\u00e9,1\n".encode("latin-1"), "is not UTF-8 text (byte 0xe9 at line 3"),   # UnicodeDecodeError
    (b"x,elevation\n0,0\n1,1e999\n2,0\n3,0\n", "line 3, column 'elevation': '1e999' is not a finite number"),
    (b"x,elevation\n0,0\n1,1_000\n2,0\n3,0\n", "line 3, column 'elevation': '1_000' is not a number"),
    (b"x,elevation\n0,0\n1,2,3\n", "line 3 has 3 cells, not 2"),
    (("x" * 5000 + ",elevation\n").encode(), "(5,010 characters)"),                                              # a 5 kB echo
    (b"x,elevation\n0,0\n1,1e308\n2,-1e308\n3,1e308\n", "the cubic spline through the profile is not finite"),  # ValueError
])
def test_a_road_profile_file(tmp_path, content, part):
    path = tmp_path / "road.csv"
    path.write_bytes(content)
    refused(DataFileError, lambda: ProfileRoad.from_csv(path), "road profile", "road.csv", part)


def test_files_a_scenario_points_to_that_are_not_files(tmp_path):
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    cases = [(fifo, "is not a regular file"), (tmp_path, "is a folder"), (Path("/proc/self/mem"), "cannot be read"),
             (tmp_path / ("a" * 5000), "cannot be read (File name too long)"), (tmp_path / "x\x00y", "cannot be read"),
             (tmp_path / "missing.csv", "does not exist")]
    for path, part in cases:                       # was OSError, a hang on the FIFO, or "does not exist"
        for fn in (lambda: read_two_columns(path, ("x", "elevation"), "road profile"),
                   lambda: read_speed_profile(path),
                   lambda: read_measured_csv(path, ["a"], np.arange(5) * 0.1),
                   lambda: read_modal_npz(path)):
            refused(DataFileError, fn, part)


def test_a_speed_profile_shows_plain_numbers(tmp_path):
    path = tmp_path / "speed.csv"
    path.write_text("time,speed\n0,10\n1,-5\n")
    refused(DataFileError, lambda: read_speed_profile(path), "column 'speed' must be >= 0, got -5.0")


# ---------------------------------------------------------------------------- measured CSV
@pytest.mark.filterwarnings("ignore::vbident.measured.MeasuredDataWarning")     # the 1e308 file is coarse too
def test_measured_csv_cases(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("x" * 5000 + ",a\n0,1\n")                                       # a 5 kB header echoed
    refused(DataFileError, lambda: read_measured_csv(path, ["a"], np.arange(3) * 0.1), "(5,000 characters)")
    t = np.arange(10) * 0.01
    rows = [f"{float(x)!r},{v}" for x, v in zip(t, [0, 1e-3, -1e308, 1e-3, 0, 1e-3, 0, 1e-3, 0, 1e-3])]
    path.write_text("time,a\n" + "\n".join(rows) + "\n")                           # was accepted with NaN
    refused(DataFileError, lambda: read_measured_csv(path, ["a"], np.arange(19) * 0.005),
            "column 'a' has values of up to 1e+308, too large to interpolate")


# ---------------------------------------------------------------------------- modal files
def _plate(tmp_path, **changes):
    nx, ny = 4, 3
    X, Y = np.meshgrid(np.linspace(0, 10, nx), np.linspace(0, 4, ny), indexing="ij")
    x, y = X.ravel(), Y.ravel()
    quads = [[i * ny + j, (i + 1) * ny + j, (i + 1) * ny + j + 1, i * ny + j + 1] for i in range(nx - 1) for j in range(ny - 1)]
    a = {"frequencies_hz": np.array([2.0, 5.0]), "damping_ratios": np.full(2, 0.02), "x": x, "y": y,
         "shapes": np.column_stack([np.sin(np.pi * x / 10), np.sin(2 * np.pi * x / 10)]) * 1e-3, "quads": np.array(quads)}
    a.update(changes)
    np.savez(tmp_path / "m.npz", **a)
    return tmp_path / "m.npz"


@pytest.mark.parametrize("change, part", [
    ({"x": np.linspace(0, 10, 12) * 1e300}, "x has a node at"),                              # IndexError in the search
    ({"x": np.r_[np.nan, np.linspace(1, 10, 11)]}, "x contains NaN or infinite values"),    # IndexError / kd-tree
    ({"shapes": np.zeros((12, 2), dtype=complex)}, "shapes has dtype complex128"),
    ({"quads": np.zeros((6, 4), dtype=float)}, "quads has dtype float64"),
    ({"frequencies_hz": np.array(["a", "b"])}, "frequencies_hz has dtype <U1"),
])
def test_a_modal_npz_file(tmp_path, change, part):
    path = _plate(tmp_path, **change)
    refused(DataFileError, lambda: read_modal_npz(path), "modal file", "m.npz", part)


def test_a_line_modal_file_whose_splines_overflow(tmp_path):
    b = BeamBridge(20.0, 3.5e10, 1.4, 18000.0, modes=3, bottom_fibre=0.5).to_modal(11)
    np.savez(tmp_path / "m.npz", frequencies_hz=b.frequencies_hz, damping_ratios=b.damping_ratios, x=b.x, y=b.y,
             shapes=b.shapes, strain_shapes=b.strain_shapes / np.abs(b.strain_shapes).max() * 1.7e308)   # `dydx`
    refused(DataFileError, lambda: read_modal_npz(tmp_path / "m.npz"), "m.npz", "interpolated between the nodes are not finite")


def test_modal_csv_cases(tmp_path):
    b = BeamBridge(20.0, 3.5e10, 1.4, 18000.0, modes=2).to_modal(5)
    p = write_modal_csv(tmp_path, b)
    text = p["nodes"].read_text().splitlines()
    p["nodes"].write_text("\n".join(text[:2] + ["9" * 30 + text[2][1:]] + text[3:]) + "\n")   # OverflowError
    refused(DataFileError, lambda: read_modal_csv(**p), "nodes.csv", "column 'node'", "is not an integer")
    write_modal_csv(tmp_path, b)
    refused(DataFileError, lambda: read_modal_csv(**p, mass_unit=["kg"]), "mass_unit = ['kg'] is not allowed")  # TypeError
    refused(DataFileError, lambda: read_modal_csv(**p, normalised=False, mass_matrix="x"),
            "mass_matrix is not an array of numbers")                                                       # ValueError


# ---------------------------------------------------------------------------- events
def test_an_event_with_a_5000_character_name_is_refused_briefly(tmp_path):
    msg = refused(DataFileError, lambda: read_event(tmp_path / ("a" * 5000 + ".json")), "cannot be read")
    assert len(msg) < 400


# ---------------------------------------------------------------------------- scenarios
def test_a_long_value_is_cut_in_scenario_messages(example):
    example["bridge"]["youngs_modulus"] = [0.0] * 3000                               # was a 15 kB message
    msg = refused(ScenarioError, lambda: validate_scenario(example, "case.toml"), "bridge.youngs_modulus", "(3,000 items)")
    assert len(msg) < 300
    example["bridge"]["youngs_modulus"] = 2.87e9
    example["sensors"] = [dict(s, **{"a.b": 1, "x" * 300: 2}) for s in example["sensors"] * 30]
    refused(ScenarioError, lambda: validate_scenario(example, "case.toml"), "more problem(s)")


@pytest.mark.parametrize("key, value, part", [
    ("youngs_modulus", 1e300, "bridge: the natural frequencies are not finite"),        # was NaN in the CSV
    ("mass_per_length", 2.303e-297, "Hz (allowed: at most 1e+09 Hz)"),                   # 4.8e150 Hz: NaN
    ("modes", 2**63, "bridge"),                                                          # was an empty bridge
])
def test_a_beam_whose_modes_overflow(example, tmp_path, key, value, part):
    example["bridge"][key] = value
    if key == "youngs_modulus":
        example["bridge"]["second_moment"] = 1e300
    refused(ScenarioError, lambda: build(example, tmp_path), "case.toml", part)


@pytest.mark.parametrize("params", [{"mass": 5e-324}, {"stiffness": 1e300}])
def test_a_vehicle_whose_matrices_overflow(example, tmp_path, params):
    example["vehicles"][0].update(params)
    refused(ScenarioError, lambda: build(example, tmp_path), "vehicles[0]:", "natural frequencies above 1e+09 Hz")


def test_an_iso_road_whose_amplitudes_overflow(example, tmp_path):
    example["road"] = {"kind": "iso8608", "roughness": 1e300, "n0": 1e10, "seed": 1}       # OverflowError
    refused(ScenarioError, lambda: build(example, tmp_path), "case.toml: road: roughness = 1e+300")
    with pytest.raises(ValueError, match="beyond what a float can hold"):
        iso8608_road(1e300, seed=1, n0=1e10)


def test_a_speed_too_large_to_cross(tmp_path):
    doc = copy.deepcopy(tomllib.loads(EXAMPLE.read_text()))
    doc["vehicles"][0].update(speed=1.7976931348623157e308, acceleration=-1.0)             # OverflowError
    refused(ScenarioError, lambda: build(doc, tmp_path), "vehicles[0]: speed = 1.7976931348623157e+308")


@pytest.mark.parametrize("bridge, part", [
    ({"spans": [20.0, 1.7976931348623157e308, 20.0]}, "spans"),                                       # OverflowError
    ({"spans": [20.0, 2.5e-5, 20.0], "support_stiffness": [1e12, 1e9, 1e9, 1e12]}, "spans"),          # minutes
    ({"spans": [20.0, 25.0, 20.0], "support_stiffness": [1e12, 1e9, 1e30, 1e12]}, "give inf"),        # minutes
])
def test_a_continuous_beam_out_of_the_root_search_range(example, tmp_path, bridge, part):
    example["bridge"].pop("length")
    example["bridge"].update(bridge)
    refused(ScenarioError, lambda: build(example, tmp_path), "bridge.", part)


def test_a_bwim_influence_file_that_is_a_fifo(example, tmp_path):
    os.mkfifo(tmp_path / "lines.csv")                                                     # InfluenceLines.from_csv hung
    example["bwim"] = {"influence_lines": "lines.csv"}
    refused(ScenarioError, lambda: build(example, tmp_path), "bwim.influence_lines", "is not a regular file")


def test_influence_lines_from_a_fifo_a_folder_or_latin1_are_refused_without_blocking(tmp_path):
    """InfluenceLines.from_csv used to open a FIFO (and block) and to pass its own message; it
    goes through the one file check now."""
    from vbident.monitor.bwim import InfluenceLines
    fifo = tmp_path / "lines.csv"
    os.mkfifo(fifo)
    with pytest.raises(DataFileError, match="is not a regular file"):
        InfluenceLines.from_csv(fifo)
    with pytest.raises(DataFileError, match="is a folder"):
        InfluenceLines.from_csv(tmp_path)
    latin = tmp_path / "latin.csv"
    latin.write_bytes("lane_y,x,S\n2,0,0\n2,1,\xe9\n".encode("latin-1"))
    with pytest.raises(DataFileError, match=r"is not UTF-8 text \(byte 0xe9 at line 3"):
        InfluenceLines.from_csv(latin)


def test_a_modal_bridge_with_a_node_coordinate_not_finite_is_refused_when_made():
    """ModalBridge used to accept it and fail with an IndexError when a wheel was located."""
    from vbident.bridge import ModalBridge
    x = np.array([0.0, 5.0, np.nan, 15.0])
    with pytest.raises(ValueError, match=r"node 2 has x = nan"):
        ModalBridge(frequencies_hz=np.array([2.0]), damping_ratios=np.array([0.02]), x=x, y=0 * x,
                    shapes=np.ones((4, 1)))
