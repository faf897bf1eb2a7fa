"""Bad scenarios give one clear message per problem: the file, the key, the value and what is
allowed (docs/scenario.md; ``vbident.scenario`` docstring).

Each test checks the text of the message, not only that something raised.
"""

from __future__ import annotations

import json
import os
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import vbident
import vbident.scenario as scenario_module
from vbident.bridge import ModalBridge
from vbident.bridge.files import write_modal_npz
from vbident.errors import DataFileError, ScenarioError
from vbident.scenario import build_scenario, load_scenario, validate_scenario
from tests.fuzzing import toml_value

EXAMPLE = Path(vbident.__file__).parent / "examples" / "yang_yau.toml"
SOURCE = "case.toml"


# ----------------------------------------------------------------------------- helpers
def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(i, dict) for i in v)


def to_toml(d: dict, prefix: str = "") -> str:
    """A minimal TOML writer for scenario dicts (tables, arrays of tables, scalars, lists)."""
    lines = [f"{k} = {toml_value(v)}" for k, v in d.items()
             if not isinstance(v, dict) and not _is_table_array(v)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines += ["", f"[{prefix}{k}]", to_toml(v, f"{prefix}{k}.")]
        elif _is_table_array(v):
            for item in v:
                lines += ["", f"[[{prefix}{k}]]", to_toml(item, f"{prefix}{k}.")]
    return "\n".join(lines) + "\n"


@pytest.fixture
def example() -> dict:
    """The shipped Yang & Yau scenario as a dict (a fresh copy for every test)."""
    return tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))


def message_of(exc_info) -> str:
    msg = str(exc_info.value)
    assert "Traceback" not in msg
    assert "errors.pydantic.dev" not in msg, "pydantic's help URL leaked into the message"
    return msg


def assert_parts(msg: str, *parts: str) -> None:
    for p in parts:
        assert p in msg, f"{p!r} not in message:\n{msg}"


def validation_error(data: dict) -> str:
    with pytest.raises(ScenarioError) as ei:
        validate_scenario(data, SOURCE)
    msg = message_of(ei)
    assert msg.startswith(f"{SOURCE}: "), msg
    return msg


def build_error(data: dict, base_dir: Path) -> str:
    """The message of a scenario that validates but cannot be built."""
    spec = validate_scenario(data, SOURCE)
    with pytest.raises(ScenarioError) as ei:
        build_scenario(spec, base_dir, SOURCE)
    msg = message_of(ei)
    assert msg.startswith(f"{SOURCE}: "), msg
    return msg


def load_error(path: Path) -> str:
    with pytest.raises(ScenarioError) as ei:
        load_scenario(path)
    msg = message_of(ei)
    assert msg.startswith(f"{path}: "), msg
    return msg


# ----------------------------------------------------------------------------- a plate deck
PLATE_L, PLATE_W = 12.0, 8.0


def plate_bridge(with_quads: bool = True) -> ModalBridge:
    """A 12 m x 8 m rectangular deck, 13 x 5 nodes, three fake but valid modes."""
    nx, ny = 13, 5
    X, Y = np.meshgrid(np.linspace(0.0, PLATE_L, nx), np.linspace(0.0, PLATE_W, ny), indexing="ij")
    x, y = X.ravel(), Y.ravel()
    node = lambda i, j: i * ny + j                                           # noqa: E731
    quads = np.array([[node(i, j), node(i + 1, j), node(i + 1, j + 1), node(i, j + 1)]
                      for i in range(nx - 1) for j in range(ny - 1)])
    shapes = 1e-2 * np.column_stack([np.sin(np.pi * x / PLATE_L),
                                     np.sin(2 * np.pi * x / PLATE_L),
                                     np.sin(np.pi * x / PLATE_L) * np.cos(np.pi * y / PLATE_W)])
    return ModalBridge(np.array([3.0, 9.0, 12.0]), np.zeros(3), x, y, shapes,
                       None, quads if with_quads else None)


@pytest.fixture(scope="module")
def plate_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("plate")
    write_modal_npz(d / "plate.npz", plate_bridge())
    b = plate_bridge()
    np.savez(d / "no_shapes.npz", frequencies_hz=b.frequencies_hz, damping_ratios=b.damping_ratios,
             x=b.x, y=b.y, quads=b.quads)
    np.savez(d / "no_quads.npz", frequencies_hz=b.frequencies_hz, damping_ratios=b.damping_ratios,
             x=b.x, y=b.y, shapes=b.shapes)
    (d / "text.npz").write_text("this is not an npz file\n")
    return d


def plate_scenario(file: str = "plate.npz", vehicle_y: float = 4.0, sensor_y: float = 4.0,
                   sensor_kind: str = "displacement", **bridge) -> dict:
    return {
        "bridge": {"kind": "modal", "file": file, **bridge},
        "vehicles": [{"model": "sdof", "mass": 5750.0, "stiffness": 1.595e6, "speed": 27.0,
                      "y": vehicle_y}],
        "sensors": [{"name": "d", "kind": sensor_kind, "x": 6.0, "y": sensor_y}],
        "simulation": {"dt": 0.001},
    }


# ============================================================================= positive
def test_shipped_example_loads_and_simulates():
    built = load_scenario(EXAMPLE)
    result = built.crossing().simulate()
    assert result.sensor_names == ("mid_d", "mid_a", "mid_e")
    assert result.responses.shape == (1, 3, 901)            # 0.9 s at dt = 1 ms
    assert np.all(np.isfinite(result.responses))
    assert -result.response("mid_d").min() == pytest.approx(2.407e-3, rel=2e-3)


def test_toml_writer_round_trips_the_example(example, tmp_path):
    path = tmp_path / "copy.toml"
    path.write_text(to_toml(example))
    assert tomllib.loads(path.read_text()) == example
    assert load_scenario(path).spec == load_scenario(EXAMPLE).spec


def test_plate_scenario_is_valid(plate_dir):
    built = build_scenario(validate_scenario(plate_scenario(), SOURCE), plate_dir, SOURCE)
    assert built.bridge.y_range == (0.0, PLATE_W)


# ============================================================================= wrong types
def test_wrong_type_names_key_value_and_expected_type(example):
    example["bridge"]["length"] = "long"
    msg = validation_error(example)
    assert_parts(msg, "bridge.length", "'long'", "number")


def test_wrong_type_in_vehicle_parameter(example):
    example["vehicles"][0]["mass"] = "heavy"
    msg = validation_error(example)
    assert_parts(msg, "vehicles[0]", "mass", "must be a number", "'heavy'")


def test_wrong_type_of_a_table(example):
    example["vehicles"] = {"model": "sdof"}          # [vehicles] instead of [[vehicles]]
    msg = validation_error(example)
    assert_parts(msg, "vehicles", "valid list")


@pytest.mark.parametrize("section,key,value", [
    ("bridge", "length", "25"),
    ("vehicles", "speed", "27.78"),
    ("sensors", "x", "12.5"),
    ("simulation", "dt", "0.001"),
])
def test_numeric_string_is_rejected(example, section, key, value):
    table = example[section][0] if isinstance(example[section], list) else example[section]
    table[key] = value
    msg = validation_error(example)
    assert_parts(msg, key, repr(value))


@pytest.mark.parametrize("section,key", [("bridge", "length"), ("bridge", "modes"), ("simulation", "dt")])
def test_boolean_is_not_a_number(example, section, key):
    example[section][key] = True
    msg = validation_error(example)
    assert_parts(msg, f"{section}.{key}", "True")


# ============================================================================= missing keys
@pytest.mark.parametrize("section,key", [("bridge", "length"), ("bridge", "youngs_modulus"),
                                         ("simulation", "dt")])
def test_missing_key(example, section, key):
    del example[section][key]
    msg = validation_error(example)
    assert_parts(msg, f"{section}.{key}", "missing")


def test_missing_sdof_mass(example):
    del example["vehicles"][0]["mass"]
    msg = validation_error(example)
    assert_parts(msg, "vehicles[0]", "mass", "missing", "'sdof'")


def test_missing_vehicle_model(example):
    del example["vehicles"][0]["model"]
    msg = validation_error(example)
    assert_parts(msg, "vehicles[0].model", "missing")


def test_missing_bridge_kind(example):
    del example["bridge"]["kind"]
    msg = validation_error(example)
    assert_parts(msg, "bridge.kind", "missing")


def test_missing_table(example):
    del example["simulation"]
    msg = validation_error(example)
    assert_parts(msg, "simulation", "missing")


# ============================================================================= unknown keys
def test_unknown_bridge_key_suggests(example):
    example["bridge"]["lenght"] = example["bridge"].pop("length")
    msg = validation_error(example)
    assert_parts(msg, "bridge", "unknown key 'lenght'", "did you mean 'length'?", "allowed:",
                 "mass_per_length")


def test_unknown_vehicle_key_suggests(example):
    example["vehicles"][0]["stifness"] = example["vehicles"][0].pop("stiffness")
    msg = validation_error(example)
    assert_parts(msg, "vehicles[0]", "unknown key 'stifness'", "did you mean 'stiffness'?",
                 "mass, stiffness, damping")


def test_unknown_sensor_key_suggests(example):
    example["sensors"][1]["nmae"] = example["sensors"][1].pop("name")
    msg = validation_error(example)
    assert_parts(msg, "sensors[1]", "unknown key 'nmae'", "did you mean 'name'?",
                 "allowed: gain, kind, name, x, y")


def test_unknown_top_level_table_suggests(example):
    example["sensor"] = example.pop("sensors")
    msg = validation_error(example)
    assert_parts(msg, "unknown key 'sensor'", "did you mean 'sensors'?", "simulation", "vehicles")


def test_unknown_key_without_close_match_lists_allowed(example):
    example["vehicles"][0]["wheelbase"] = 4.0
    msg = validation_error(example)
    assert "did you mean" not in msg
    assert_parts(msg, "vehicles[0]", "unknown key 'wheelbase'", "mass, stiffness, damping")


# ============================================================================= unknown names
def test_unknown_bridge_kind_suggests(example):
    example["bridge"]["kind"] = "bem"
    msg = validation_error(example)
    assert_parts(msg, "bridge.kind", "'bem'", "did you mean 'beam'?", "allowed: beam, modal")


def test_unknown_road_kind_suggests(example):
    example["road"]["kind"] = "smoth"
    msg = validation_error(example)
    assert_parts(msg, "road.kind", "'smoth'", "did you mean 'smooth'?", "smooth, iso8608, profile")


def test_unknown_vehicle_model_suggests(example):
    example["vehicles"][0]["model"] = "sdfo"
    msg = validation_error(example)
    assert_parts(msg, "vehicles[0]", "'sdfo'", "did you mean 'sdof'?", "allowed: sdof")


def test_unknown_sensor_kind(example):
    example["sensors"][0]["kind"] = "displacment"
    msg = validation_error(example)
    assert_parts(msg, "sensors[0].kind", "'displacment'", "'displacement'", "'acceleration'", "'strain'")


def test_unknown_integrator(example):
    example["simulation"]["integrator"] = "rk5"
    msg = validation_error(example)
    assert_parts(msg, "simulation.integrator", "'rk5'", "'newmark'", "'rk4'")


# ============================================================================= out of range
@pytest.mark.parametrize("key,value,bound", [
    ("mass", -5750.0, "> 0"),
    ("mass", 0.0, "> 0"),
    ("stiffness", 0.0, "> 0"),
    ("stiffness", -1.595e6, "> 0"),
    ("damping", -10.0, ">= 0"),
])
def test_vehicle_parameter_out_of_range(example, key, value, bound):
    example["vehicles"][0][key] = value
    msg = validation_error(example)
    assert_parts(msg, "vehicles[0]", key, bound, repr(value))


def test_vehicle_parameter_not_finite(example):
    example["vehicles"][0]["mass"] = float("nan")
    msg = validation_error(example)
    assert_parts(msg, "vehicles[0]", "mass", "finite", "nan")


def test_negative_speed(example):
    example["vehicles"][0]["speed"] = -27.78
    msg = validation_error(example)
    assert_parts(msg, "vehicles[0].speed", "greater than 0", "-27.78")


@pytest.mark.parametrize("dt", [0.0, -0.001])
def test_non_positive_dt(example, dt):
    example["simulation"]["dt"] = dt
    msg = validation_error(example)
    assert_parts(msg, "simulation.dt", "greater than 0", f"got {dt!r}")


@pytest.mark.parametrize("key,value,what", [
    ("length", -25.0, "greater than 0"),
    ("length", float("inf"), "finite"),
    ("modes", 0, "greater than or equal to 1"),
    ("damping_ratio", -0.02, "greater than or equal to 0"),
])
def test_bridge_value_out_of_range(example, key, value, what):
    example["bridge"][key] = value
    msg = validation_error(example)
    assert_parts(msg, f"bridge.{key}", what)


def test_damping_list_of_wrong_length(example):
    example["bridge"]["damping_ratio"] = [0.01, 0.02]
    msg = validation_error(example)
    assert_parts(msg, "bridge", "damping_ratio", "2 values", "modes = 10")


def test_unusable_sensor_name(example):
    example["sensors"][0]["name"] = "time"
    msg = validation_error(example)
    assert_parts(msg, "sensors[0].name", "'time'", "not 'time'")


def test_every_problem_on_its_own_line(example):
    example["bridge"]["length"] = "long"
    del example["simulation"]["dt"]
    example["vehicles"][0]["mass"] = -1.0
    lines = validation_error(example).splitlines()
    assert len(lines) == 3, lines
    assert all(line.startswith(f"{SOURCE}: ") for line in lines)
    joined = "\n".join(lines)
    assert_parts(joined, "bridge.length", "simulation.dt", "vehicles[0]")


# ============================================================================= on the deck
def test_sensor_off_the_beam(example, tmp_path):
    example["sensors"][0]["x"] = 30.0
    msg = build_error(example, tmp_path)
    assert_parts(msg, "sensors[0].x", "30.0", "off the bridge", "0 <= x <= 25")


def test_sensor_before_the_beam(example, tmp_path):
    example["sensors"][1]["x"] = -1.0
    msg = build_error(example, tmp_path)
    assert_parts(msg, "sensors[1].x", "-1.0", "0 <= x <= 25")


@pytest.mark.parametrize("y", [9.0, -0.5])
def test_route_off_the_plate_deck(plate_dir, y):
    msg = build_error(plate_scenario(vehicle_y=y), plate_dir)
    assert_parts(msg, "vehicles[0].y", repr(y), "off the deck", "0 <= y <= 8")


def test_sensor_off_the_plate_deck(plate_dir):
    msg = build_error(plate_scenario(sensor_y=8.5), plate_dir)
    assert_parts(msg, "sensors[0].y", "8.5", "0 <= y <= 8")


def test_route_off_the_deck_through_a_file(plate_dir):
    path = plate_dir / "route.toml"
    path.write_text(to_toml(plate_scenario(vehicle_y=9.0)))
    msg = load_error(path)
    assert_parts(msg, "vehicles[0].y", "9.0", "0 <= y <= 8")


def test_vehicle_starting_past_the_bridge_names_x0(example, tmp_path):
    example["vehicles"][0]["x0"] = 100.0
    with pytest.raises(ScenarioError, match=r"vehicles\[0\]\.x0"):
        built = build_scenario(validate_scenario(example, SOURCE), tmp_path, SOURCE)
        built.crossing()


# ============================================================================= sensors
def test_strain_sensor_needs_bottom_fibre(example, tmp_path):
    del example["bridge"]["bottom_fibre"]
    msg = build_error(example, tmp_path)
    assert_parts(msg, "sensors[2].kind", "'strain'", "bridge.bottom_fibre")


def test_strain_sensor_on_plate_without_strain_shapes(plate_dir):
    msg = build_error(plate_scenario(sensor_kind="strain"), plate_dir)
    assert_parts(msg, "sensors[0].kind", "'strain'", "strain_shapes")


def test_duplicate_sensor_names(example, tmp_path):
    example["sensors"][2]["name"] = "mid_d"
    msg = build_error(example, tmp_path)
    assert_parts(msg, "sensors[2].name", "'mid_d'", "twice", "unique")


# ============================================================================= road
@pytest.mark.parametrize("road", [
    {"kind": "iso8608", "seed": 1},
    {"kind": "iso8608", "seed": 1, "class": "A", "roughness": 1e-6},
], ids=["neither", "both"])
def test_iso_road_needs_exactly_one_of_class_and_roughness(example, road):
    example["road"] = road
    msg = validation_error(example)
    assert_parts(msg, "road", "exactly one of 'class'", "'roughness'")


def test_unknown_road_class(example):
    example["road"] = {"kind": "iso8608", "class": "Z", "seed": 1}
    msg = validation_error(example)
    assert_parts(msg, "road", "class", "'Z'", "A, B, C, D, E, F, G, H")


def test_iso_road_needs_seed(example):
    example["road"] = {"kind": "iso8608", "class": "A"}
    msg = validation_error(example)
    assert_parts(msg, "road.seed", "missing")


def test_iso_cut_offs_in_order(example):
    example["road"] = {"kind": "iso8608", "class": "A", "seed": 1, "n_min": 5.0}
    msg = validation_error(example)
    assert_parts(msg, "road", "n_min = 5.0", "n_max = 4.0")


def test_negative_road_seed(example, tmp_path):
    example["road"] = {"kind": "iso8608", "class": "A", "seed": -1}
    path = tmp_path / "seed.toml"
    path.write_text(to_toml(example))
    msg = load_error(path)
    assert_parts(msg, "road.seed", "-1")


def _profile_scenario(example, tmp_path, csv_text: str) -> Path:
    (tmp_path / "road.csv").write_text(csv_text)
    example["road"] = {"kind": "profile", "file": "road.csv"}
    path = tmp_path / "profile.toml"
    path.write_text(to_toml(example))
    return path


def test_profile_road_too_short(example, tmp_path):
    xs = np.linspace(0.0, 10.0, 11)
    path = _profile_scenario(example, tmp_path,
                             "x,elevation\n" + "".join(f"{x},0.0\n" for x in xs))
    # the wheels travel over 0 .. 25 m: the problem shows when the crossing is built or simulated
    with pytest.raises((ScenarioError, DataFileError)) as ei:
        load_scenario(path).crossing().simulate()
    msg = message_of(ei)
    assert "road.csv" in msg, msg
    assert re.search(r"\b25(\.0*)?\b", msg), f"the wheels' range is not in: {msg}"
    assert re.search(r"\b10(\.0*)?\b", msg), f"the profile's range is not in: {msg}"


def test_profile_road_covering_the_crossing_simulates(example, tmp_path):
    xs = np.linspace(-1.0, 30.0, 63)
    path = _profile_scenario(example, tmp_path,
                             "x,elevation\n" + "".join(f"{x},{1e-3 * np.sin(x)}\n" for x in xs))
    result = load_scenario(path).crossing().simulate()
    assert np.all(np.isfinite(result.responses))


def test_profile_with_wrong_header(example, tmp_path):
    path = _profile_scenario(example, tmp_path, "position,z\n0,0\n10,0\n20,0\n30,0\n")
    msg = load_error(path)
    assert_parts(msg, "road.file", "road.csv", "x,elevation", "'position,z'")


def test_missing_profile_file(example, tmp_path):
    example["road"] = {"kind": "profile", "file": "nowhere.csv"}
    path = tmp_path / "profile.toml"
    path.write_text(to_toml(example))
    msg = load_error(path)
    assert_parts(msg, "road.file", "nowhere.csv", "does not exist")


# ============================================================================= modal files
def test_missing_modal_file(plate_dir):
    msg = build_error(plate_scenario(file="nothere.npz"), plate_dir)
    assert_parts(msg, "bridge.file", "nothere.npz", "does not exist")


def test_modal_file_lacking_a_key(plate_dir):
    msg = build_error(plate_scenario(file="no_shapes.npz"), plate_dir)
    assert_parts(msg, "bridge.file", "no_shapes.npz", "lacks the key(s) shapes",
                 "required: frequencies_hz, damping_ratios, x, y, shapes")


def test_plate_modal_file_without_quads(plate_dir):
    msg = build_error(plate_scenario(file="no_quads.npz"), plate_dir)
    assert_parts(msg, "bridge.file", "no_quads.npz", "'quads' is required")


def test_more_modes_than_the_file_has(plate_dir):
    msg = build_error(plate_scenario(modes=5), plate_dir)
    assert_parts(msg, "bridge.modes", "5", "3 modes", "1..3")


def test_modal_damping_list_of_wrong_length(plate_dir):
    msg = build_error(plate_scenario(damping_ratio=[0.01, 0.02]), plate_dir)
    assert_parts(msg, "bridge.damping_ratio", "2 values", "3 modes")


def test_modal_file_that_is_not_npz(plate_dir):
    msg = build_error(plate_scenario(file="text.npz"), plate_dir)
    assert_parts(msg, "bridge.file", "text.npz", "is not a .npz file")


def test_modal_file_that_is_not_npz_does_not_suggest_pickle(plate_dir):
    msg = build_error(plate_scenario(file="text.npz"), plate_dir)
    assert "pickle" not in msg, msg


# ============================================================================= the file itself
def test_invalid_toml_syntax(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('[bridge\nkind = "beam"\n')
    msg = load_error(path)
    assert_parts(msg, "not valid TOML", "line 1")


def test_duplicate_toml_key(tmp_path):
    path = tmp_path / "twice.toml"
    path.write_text('[bridge]\nlength = 25.0\nlength = 30.0\n')
    msg = load_error(path)
    assert_parts(msg, "not valid TOML", "line 3")


def test_missing_scenario_file(tmp_path):
    path = tmp_path / "absent.toml"
    msg = load_error(path)
    assert_parts(msg, "does not exist")


def test_scenario_file_not_utf8(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00\x01")
    msg = load_error(path)
    assert_parts(msg, "UTF-8")


# ============================================================================= silently accepted
def test_dt_longer_than_the_crossing(example, tmp_path):
    example["simulation"]["dt"] = 10.0
    with pytest.raises(ScenarioError, match=r"simulation\.dt"):
        built = build_scenario(validate_scenario(example, SOURCE), tmp_path, SOURCE)
        built.crossing()



@pytest.mark.parametrize("value", [0.0, -1.05])
def test_sensor_gain_must_be_positive(example, value):
    example["sensors"][0]["gain"] = value
    msg = validation_error(example)
    assert_parts(msg, "sensors[0].gain", "greater than 0")


# ----------------------------------------------------------------------------- the built scenario's API
def test_the_built_scenario_answers_without_its_pydantic_tables(example, tmp_path):
    """dt, identification, road_class: what the command line, the monitor and the traffic
    generator read (no ``built.spec.simulation`` / ``built.spec.identify`` outside scenario.py)."""
    from vbident.identify import Parameter, PosteriorSettings, Settings
    built = build_scenario(validate_scenario(example, SOURCE), tmp_path, SOURCE)
    assert built.dt == example["simulation"]["dt"] == built.crossing().dt
    assert built.identification is None and built.road_class == "smooth"
    example["road"] = {"kind": "iso8608", "class": "B", "seed": 3}
    example["identify"] = {"sensors": ["mid_d", "mid_e"], "seed": 4, "population": 10,
                           "parameters": [{"vehicle": 0, "name": "mass", "lower": 1000.0, "upper": 9000.0}]}
    built = build_scenario(validate_scenario(example, SOURCE), tmp_path, SOURCE)
    ident = built.identification
    assert built.road_class == "B"
    assert ident.sensors == ["mid_d", "mid_e"]
    assert ident.parameter_list() == [Parameter(0, "mass", 1000.0, 9000.0)]
    st = ident.settings()
    assert isinstance(st, Settings) and st.seed == 4 and st.population == 10
    assert ident.settings(seed=9, optimizer=None).seed == 9                      # None: not overridden
    assert ident.posterior_settings() is None
    post = ident.posterior_settings(enabled=True, seed=None)
    assert isinstance(post, PosteriorSettings) and post.seed == 4
    assert ident.keys_given == {"sensors", "seed", "population", "parameters"}
    example["road"] = {"kind": "iso8608", "roughness": 2e-5, "seed": 3}
    assert build_scenario(validate_scenario(example, SOURCE), tmp_path, SOURCE).road_class == "Gd=2e-05"


def test_one_did_you_mean_for_scenarios_and_event_files():
    import vbident.monitor.events as events
    import vbident.scenario as scenario
    from vbident.errors import did_you_mean
    assert scenario.did_you_mean is did_you_mean and events.did_you_mean is did_you_mean
    assert did_you_mean("lenght", ["length", "modes"]) == "; did you mean 'length'?"
    assert did_you_mean("zzz", ["length"]) == ""
    assert did_you_mean(3, ["length"]) == "" and did_you_mean("l" * 101, ["l" * 101]) == ""


# ---------------------------------------------------------------------------- hostile files
# Inputs that once crashed the reader with a Python traceback (issue 18's fuzzing campaign),
# kept as regression cases: each is one ScenarioError naming the file (and the key).
_BASE = (Path(__file__).resolve().parents[1] / "src" / "vbident" / "examples" / "paper_identify.toml").read_text()
HOSTILE = {
    "nested 1,000 deep": (_BASE + "\nx = " + "[" * 1000 + "]" * 1000 + "\n", "nested too deeply"),
    "an integer of 4,401 digits": (_BASE.replace("damping = 500.0", "damping = 1" + "0" * 4400, 1), "4300 digits"),
    "an integer too large for a float": (_BASE.replace("mass = 5000.0", "mass = 1" + "0" * 400, 1),
                                         "vehicles[0].mass: an integer of 401 digits is not allowed"),
    "latin-1 text": (_BASE.replace("# ", "# caf\u00e9 ", 1), "not a UTF-8 text file"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_a_hostile_scenario_file_is_one_scenario_error(tmp_path, name):
    text, expected = HOSTILE[name]
    path = tmp_path / "s.toml"
    path.write_bytes(text.encode("latin-1") if name == "latin-1 text" else text.encode("utf-8"))
    with pytest.raises(ScenarioError, match=re.escape(expected)) as err:
        load_scenario(path)
    assert str(path) in str(err.value) and len(str(err.value)) < 500


def test_a_byte_order_mark_is_accepted_as_in_csv_and_event_files(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + _BASE.encode("utf-8"))
    assert load_scenario(path).spec == validate_scenario(tomllib.loads(_BASE), str(path))


def test_files_that_are_not_scenarios_are_named_for_what_they_are(tmp_path, monkeypatch):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(ScenarioError, match="is not a regular file"):
        load_scenario(fifo)
    with pytest.raises(ScenarioError, match="is a folder"):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match="cannot be read"):
        load_scenario(Path("/proc/self/mem"))
    with pytest.raises(ScenarioError, match=r"cannot be read \(File name too long\)") as err:
        load_scenario(tmp_path / ("a" * 5000 + ".toml"))
    assert len(str(err.value)) < 400                                    # the name is cut
    big = tmp_path / "big.toml"
    big.write_text(_BASE)
    monkeypatch.setattr(scenario_module, "MAX_SCENARIO_BYTES", 100)
    with pytest.raises(ScenarioError, match="a scenario file may have at most 100"):
        load_scenario(big)


@pytest.mark.parametrize("label", ["truck,1", 'a"b', "two\nlines", "x" * 101, "tab\there"])
def test_a_vehicle_label_that_would_break_an_output_file_is_refused(tmp_path, label):
    text = EXAMPLE.read_text().replace('model = "sdof"', f'model = "sdof"\nlabel = {json.dumps(label)}', 1)
    path = tmp_path / "l.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match="is not a usable label"):
        load_scenario(path)


def test_a_sensor_name_with_a_control_character_is_refused(tmp_path):
    text = EXAMPLE.read_text()
    name = re.search(r'name = "([^"]+)"', text).group(1)
    path = tmp_path / "n.toml"
    path.write_text(text.replace(f'name = "{name}"', 'name = "mid\\u0007"', 1))
    with pytest.raises(ScenarioError, match="is not a usable column name"):
        load_scenario(path)
