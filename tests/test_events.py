"""Event files (vbident-event/1): round trip, and every refusal of an untrusted file with its message."""

import json
import os
import re
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from vbident.errors import DataFileError
from vbident.monitor import events as ev_mod
from vbident.monitor.events import (FORMAT, MAX_EVENT_BYTES, Event, VehicleInfo, event_from_arrays,
                                    list_events, read_event, write_event)

CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def _doc(**changes) -> dict:
    """A valid event document; ``changes`` replace (or, with value ``...``, remove) keys."""
    doc = {
        "format": FORMAT,
        "event_id": "span3-20261214T101503Z-000123",
        "bridge_id": "cypress-bayou-span3",
        "timestamp": "2026-12-14T10:15:03Z",
        "sample_rate_hz": 1000.0,
        "vehicles": [{"speed_mps": 12.3, "lane_y": 4.0, "x0": -2.0, "axle_spacings_m": [5.65, 1.2]}],
        "channels": {"S1_strain": [0.0, 1.2e-6, 2.0e-6, 1.0e-6, 0.0],
                     "S1_deflection": [0.0, -1e-5, -2e-5, -1e-5, 0.0]},
        "truth": {"gross_weight_N": [271831.0], "models": ["three_axle_3d"], "road_class": "C",
                  "noise": 0.02},
    }
    for k, v in changes.items():
        if v is ...:
            doc.pop(k, None)
        else:
            doc[k] = v
    return doc


def _file(tmp_path, content, name="event.json"):
    p = tmp_path / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    elif isinstance(content, str):
        p.write_text(content, encoding="utf-8")
    else:
        p.write_text(json.dumps(content), encoding="utf-8")
    return p


def _refused(path, *fragments, **kw) -> str:
    """read_event(path) raises a DataFileError starting ``event '<path>': `` containing fragments."""
    with pytest.raises(DataFileError) as info:
        read_event(path, **kw)
    msg = str(info.value)
    assert msg.startswith(f"event {str(path)!r}: "), msg
    for f in fragments:
        assert f in msg, f"{f!r} not in {msg!r}"
    assert not CONTROL.search(msg), msg
    return msg


def _event(**kw) -> Event:
    args = dict(event_id="e-1", bridge_id="b-1", timestamp="2026-12-14T10:15:03.250Z",
                sample_rate_hz=512.0, names=["S1_strain", "S2.defl-z"],
                data=np.random.default_rng(1).normal(size=(2, 200)) * 1e-6)
    args.update(kw)
    return event_from_arrays(**args)


# ---------------------------------------------------------------------------- round trip
def test_round_trip_write_read(tmp_path):
    truth = {"gross_weight_N": [271831.0, 98000.5], "models": ["three_axle_3d", "two_axle_3d"],
             "road_class": "very_good", "noise": 0.02}
    vehicles = [VehicleInfo(speed_mps=12.3, lane_y=4.0, x0=-2.0, axle_spacings_m=(5.65, 1.2)),
                {"speed_mps": 25.0, "axle_spacings_m": [3.9]}]
    data = np.random.default_rng(0).normal(size=(3, 1001)) * np.array([[1e-6], [1e-3], [0.1]])
    data[0, 0] = -0.0
    data[1, 1] = 5e-324                                   # subnormal survives
    ev = event_from_arrays("span3-20261214T101503Z-000123", "cypress-bayou-span3",
                           datetime(2026, 12, 14, 11, 15, 3, 123456, tzinfo=timezone(timedelta(hours=1))),
                           1000.0, ["S1_strain", "S1_deflection", "A1"], data, vehicles=vehicles,
                           truth=truth)
    p = write_event(tmp_path / "e1.json", ev)
    assert p == tmp_path / "e1.json" and os.listdir(tmp_path) == ["e1.json"]   # no temp file left
    back = read_event(p)
    assert np.array_equal(back.data, data) and back.data.dtype == np.float64
    assert np.signbit(back.data[0, 0]) and back.data[1, 1] == 5e-324
    assert back.timestamp == ev.timestamp and back.timestamp.utcoffset() == timedelta(hours=1)
    assert back.names == ("S1_strain", "S1_deflection", "A1")
    assert back.vehicles == (VehicleInfo(12.3, 4.0, -2.0, (5.65, 1.2)),
                             VehicleInfo(speed_mps=25.0, axle_spacings_m=(3.9,)))
    assert back.truth == truth
    assert (back.event_id, back.bridge_id, back.sample_rate_hz) == (ev.event_id, ev.bridge_id, 1000.0)
    assert back.source == str(p) and ev.source == "<arrays>"
    assert np.allclose(back.time, np.arange(1001) / 1000.0) and back.time[-1] == 1.0
    assert not back.data.flags.writeable and not ev.data.flags.writeable
    # the file is ordinary JSON with UTC written as Z
    doc = json.loads(p.read_text())
    assert doc["format"] == FORMAT and doc["timestamp"] == "2026-12-14T11:15:03.123456+01:00"
    write_event(tmp_path / "e2.json", _event())
    assert json.loads((tmp_path / "e2.json").read_text())["timestamp"] == "2026-12-14T10:15:03.250000Z"


def test_overwrite_is_atomic_and_a_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    p = write_event(tmp_path / "e.json", _event())
    before = p.read_bytes()

    def boom(src, dst):
        raise OSError("disk full")
    monkeypatch.setattr(ev_mod.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        write_event(p, _event(event_id="other"))
    assert p.read_bytes() == before and os.listdir(tmp_path) == ["e.json"]


def test_minimal_file_integers_bom_and_the_example_of_the_docs(tmp_path):
    doc = _doc(vehicles=..., truth=..., sample_rate_hz=1000, channels={"S1": [0, 1, -2]})
    ev = read_event(_file(tmp_path, b"\xef\xbb\xbf" + json.dumps(doc).encode()))
    assert ev.vehicles == () and ev.truth is None and ev.sample_rate_hz == 1000.0
    assert ev.data.tolist() == [[0.0, 1.0, -2.0]]
    assert ev.timestamp == datetime(2026, 12, 14, 10, 15, 3, tzinfo=timezone.utc)
    full = read_event(_file(tmp_path, _doc(), "full.json"))
    assert full.names == ("S1_strain", "S1_deflection") and full.data.shape == (2, 5)
    assert full.vehicles[0].axle_spacings_m == (5.65, 1.2)


# ---------------------------------------------------------------------------- the file itself
def test_oversized_file_is_refused_before_it_is_opened(tmp_path, monkeypatch):
    p = _file(tmp_path, _doc())
    size = p.stat().st_size

    def no_open(*a, **k):
        raise AssertionError("the file was opened")
    monkeypatch.setattr(ev_mod.os, "open", no_open)
    _refused(p, f"the file is {size:,} bytes, more than the limit of 100 bytes (max_bytes)",
             max_bytes=100)
    assert MAX_EVENT_BYTES == 64 * 2**20


def test_truncated_file(tmp_path):
    text = json.dumps(_doc())
    _refused(_file(tmp_path, text[:len(text) // 2]), "is not valid JSON: Unterminated string",
             "(line 1, column", ", character", "the file ends early (truncated?)")
    _refused(_file(tmp_path, text[:-1], "b.json"), "is not valid JSON", "truncated?")
    _refused(_file(tmp_path, "", "c.json"), "the file is empty")
    _refused(_file(tmp_path, text[:100] + "\n  ", "d.json"), "ends early (truncated?)")
    msg = _refused(_file(tmp_path, text.replace(",", ";", 1), "e.json"), "is not valid JSON: Expecting")
    assert "ends early" not in msg


def test_not_utf8(tmp_path):
    raw = json.dumps(_doc()).replace("cypress", "cypr\u00e9ss").encode("latin-1")
    _refused(_file(tmp_path, raw), "is not UTF-8 text (byte 0xe9 at offset", "line 1")


def test_deeply_nested(tmp_path):
    text = '{"format": "vbident-event/1", "channels": ' + "[" * 200_000 + "]" * 200_000 + "}"
    _refused(_file(tmp_path, text), "nested too deeply")


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_nan_and_infinity_literals(tmp_path, literal):
    text = json.dumps(_doc()).replace("1.2e-06", literal)
    _refused(_file(tmp_path, text), f"channels.S1_strain[1]: {literal} (NaN and Infinity are not JSON "
             "numbers) is not allowed")
    text = json.dumps(_doc()).replace('"sample_rate_hz": 1000.0', f'"sample_rate_hz": {literal}')
    _refused(_file(tmp_path, text, "b.json"), f"sample_rate_hz: {literal} (NaN", "finite number")


def test_numbers_that_overflow(tmp_path):
    text = json.dumps(_doc()).replace("1.2e-06", "1e999")
    _refused(_file(tmp_path, text), "channels.S1_strain[1]: inf is not finite", "1e999")
    text = json.dumps(_doc()).replace("12.3", "-1e999")
    _refused(_file(tmp_path, text, "b.json"), "vehicles[0].speed_mps: -inf is not finite")
    text = json.dumps(_doc()).replace("1.2e-06", "1" * 5000)    # beyond Python's int-digit limit
    _refused(_file(tmp_path, text, "c.json"), "channels.S1_strain[1]: inf is not finite")


@pytest.mark.parametrize("value, shown", [("1.5e-6", "the string '1.5e-6'"), (True, "the boolean true"),
                                          (None, "the null null"), ([1.0], "the array [1.0]"),
                                          ({"v": 1}, "the object {'v': 1}")])
def test_non_numbers_in_a_channel(tmp_path, value, shown):
    doc = _doc()
    doc["channels"]["S1_deflection"][3] = value
    _refused(_file(tmp_path, doc), f"channels.S1_deflection[3]: must be a number, got {shown}")


def test_ragged_and_short_channels(tmp_path):
    doc = _doc()
    doc["channels"]["S1_deflection"].pop()
    _refused(_file(tmp_path, doc), "channels.S1_deflection: has 4 samples but channels.S1_strain has 5; "
             "every channel must have the same number of samples")
    _refused(_file(tmp_path, _doc(channels={"S1": [0.0, 1.0]}), "b.json"),
             "channels.S1: has 2 samples; at least 3 are needed")
    _refused(_file(tmp_path, _doc(channels={}), "c.json"), "channels: has 0 channels (allowed: 1-64)")
    many = {f"S{i}": [0.0, 1.0, 2.0] for i in range(65)}
    _refused(_file(tmp_path, _doc(channels=many), "d.json"), "channels: has 65 channels")
    _refused(_file(tmp_path, _doc(channels=[[0.0, 1.0, 2.0]]), "e.json"),
             "channels: must be an object mapping channel names")
    _refused(_file(tmp_path, _doc(channels={"S1": "0,1,2"}), "f.json"),
             "channels.S1: must be an array of numbers, got the string '0,1,2'")


def test_sample_count_limit(monkeypatch, tmp_path):
    monkeypatch.setattr(ev_mod, "MAX_SAMPLES", 4)
    _refused(_file(tmp_path, _doc()), "channels.S1_strain: has 5 samples (allowed: at most 4)")


@pytest.mark.parametrize("name, fragment", [
    ("S 1", "character ' ' at position 1"), ("S1/../x", "character '/' at position 2"),
    ("time", "'time' is not allowed as a channel name"), (".hidden", "it starts with '.'"),
    ("x" * 65, "is 65 characters long"), ("<b>", "character '<' at position 0")])
def test_bad_channel_names(tmp_path, name, fragment):
    doc = _doc(channels={"S1": [0.0, 1.0, 2.0], name: [0.0, 1.0, 2.0]})
    _refused(_file(tmp_path, doc), "channels: channel name: ", fragment)


# ---------------------------------------------------------------------------- identifiers
@pytest.mark.parametrize("value, fragment", [
    ("../etc/passwd", "'../etc/passwd' is not allowed: character '/' at position 2"),
    ("x'; DROP TABLE events;--", "character \"'\" at position 1"),
    ("<script>alert(1)</script>", "character '<' at position 0"),
    ("..", "it starts with '.'"), ("-rf", "it starts with '-'"),
    ("", "is empty"), ("a" * 129, "'" + "a" * 40 + "'... is 129 characters long"),
    ("span\u0131", "character '\u0131' at position 4"),            # a non-ASCII letter
    ("a\x1b[31mred", "character '\\x1b' at position 1"),             # escaped, never raw
    ("a\u202eb", "character '\\u202e' at position 1"),               # bidi override, escaped
    (123, "must be a string"), (None, "got the null null")])
@pytest.mark.parametrize("key", ["event_id", "bridge_id"])
def test_bad_identifiers(tmp_path, key, value, fragment):
    msg = _refused(_file(tmp_path, _doc(**{key: value})), f"{key}: ", fragment,
                   "1-128 characters A-Z a-z 0-9 . _ : -, starting with a letter or digit")
    assert "\u202e" not in msg


def test_identifiers_in_the_allowed_alphabet_are_accepted(tmp_path):
    ev = read_event(_file(tmp_path, _doc(event_id="A" * 128, bridge_id="z.9_x:y-1")))
    assert ev.event_id == "A" * 128 and ev.bridge_id == "z.9_x:y-1"


# ---------------------------------------------------------------------------- other fields
@pytest.mark.parametrize("value, fragment", [
    ("2026-12-14T10:15:03", "has no timezone; add 'Z' (UTC) or an offset such as '+01:00'"),
    ("2026-12-14", "has no timezone"),
    ("14/12/2026 10:15", "is not an ISO 8601 date and time"),
    ("2026-13-14T10:15:03Z", "is not an ISO 8601 date and time"),
    ("2026-12-14T10:15:03Z" + " " * 60, "at most 64 ASCII characters"),
    (1765707303, "must be an ISO 8601 date and time with a timezone as a string")])
def test_bad_timestamp(tmp_path, value, fragment):
    _refused(_file(tmp_path, _doc(timestamp=value)), "timestamp: ", fragment)


@pytest.mark.parametrize("value, fragment", [
    (0, "0 is out of range (allowed: > 0 and <= 100000 Hz)"), (-5.0, "out of range"),
    (100000.5, "100000.5 is out of range"), (True, "must be a number (> 0 and <= 100000 Hz), got the boolean true"),
    ("1000", "got the string '1000'")])
def test_bad_sample_rate(tmp_path, value, fragment):
    _refused(_file(tmp_path, _doc(sample_rate_hz=value)), "sample_rate_hz: ", fragment)


def test_sample_rate_limits_are_inclusive_above(tmp_path):
    assert read_event(_file(tmp_path, _doc(sample_rate_hz=100000))).sample_rate_hz == 1e5


@pytest.mark.parametrize("vehicle, fragment", [
    ({"speed_mps": 0}, "vehicles[0].speed_mps: 0 is out of range (allowed: > 0 and <= 60 m/s)"),
    ({"speed_mps": 60.01}, "vehicles[0].speed_mps: 60.01 is out of range"),
    ({"lane_y": "4"}, "vehicles[0].lane_y: must be a number (m), got the string '4'"),
    ({"x0": None}, "vehicles[0].x0: is null; leave the key out"),
    ({"axle_spacings_m": [5.0, 30.0]}, "vehicles[0].axle_spacings_m[1]: 30.0 is out of range (allowed: > 0 and < 30 m)"),
    ({"axle_spacings_m": [0.0]}, "vehicles[0].axle_spacings_m[0]: 0.0 is out of range"),
    ({"axle_spacings_m": [1.0] * 11}, "vehicles[0].axle_spacings_m: has 11 entries (allowed: 1-10"),
    ({"axle_spacings_m": []}, "has 0 entries"),
    ({"speed": 12.0}, "vehicles[0]: unknown key 'speed'; did you mean 'speed_mps'?"),
    ("truck", "vehicles[0]: must be an object with optional keys")])
def test_bad_vehicles(tmp_path, vehicle, fragment):
    _refused(_file(tmp_path, _doc(vehicles=[vehicle], truth=...)), fragment)


def test_vehicle_count(tmp_path):
    _refused(_file(tmp_path, _doc(vehicles=[{}] * 9, truth=...)),
             "vehicles: has 9 entries (allowed: 0-8 vehicles)")
    _refused(_file(tmp_path, _doc(vehicles={"speed_mps": 3.0}), "b.json"), "vehicles: must be an array")
    ev = read_event(_file(tmp_path, _doc(vehicles=[{}] * 8, truth=...), "c.json"))
    assert ev.vehicles == (VehicleInfo(),) * 8


@pytest.mark.parametrize("truth, fragment", [
    ({"gross_weight_N": [0.0]}, "truth.gross_weight_N[0]: 0.0 is out of range (allowed: > 0 N)"),
    ({"gross_weight_N": [1.0, 2.0]}, "truth.gross_weight_N: has 2 entries but there are 1 vehicles"),
    ({"models": ["a<b>"]}, "truth.models[0]: 'a<b>' is not allowed: character '<'"),
    ({"models": [], "gross_weight_N": [1.0]}, "truth.models: has 0 entries but there are 1 vehicles"),
    ({"road_class": 3}, "truth.road_class: must be a string"),
    ({"noise": -0.1}, "truth.noise: -0.1 is out of range (allowed: >= 0)"),
    ({"seed": 3}, "truth: unknown key 'seed' (allowed: gross_weight_N, models, road_class, noise)"),
    ({"gross_weight": [1.0]}, "did you mean 'gross_weight_N'?"),
    (None, "truth: is null; leave the key out"), ([1.0], "truth: must be an object")])
def test_bad_truth(tmp_path, truth, fragment):
    _refused(_file(tmp_path, _doc(truth=truth)), fragment)


def test_truth_without_detected_vehicles(tmp_path):
    ev = read_event(_file(tmp_path, _doc(vehicles=[], truth={"gross_weight_N": [1.0, 2.0],
                                                              "models": ["sdof", "sdof"]})))
    assert ev.truth == {"gross_weight_N": [1.0, 2.0], "models": ["sdof", "sdof"]}
    _refused(_file(tmp_path, _doc(vehicles=[], truth={"gross_weight_N": [1.0, 2.0], "models": ["sdof"]}),
                   "b.json"), "truth: gross_weight_N has 2 entries but models has 1")


# ---------------------------------------------------------------------------- structure
def test_unknown_key_with_did_you_mean(tmp_path):
    doc = _doc()
    doc["chanels"] = doc.pop("channels")
    _refused(_file(tmp_path, doc), "unknown key 'chanels'; did you mean 'channels'? (allowed: format, "
             "event_id, bridge_id, timestamp, sample_rate_hz, vehicles, channels, truth)")
    _refused(_file(tmp_path, _doc(comment="x"), "b.json"), "unknown key 'comment' (allowed:")


def test_missing_key(tmp_path):
    _refused(_file(tmp_path, _doc(timestamp=...)), "timestamp: missing (required: format, event_id")


def test_duplicate_key(tmp_path):
    text = json.dumps(_doc()).replace('"bridge_id"', '"event_id": "a", "bridge_id"')
    _refused(_file(tmp_path, text), "the key 'event_id' appears twice in one object")


@pytest.mark.parametrize("value, fragment", [
    ("vbident-event/2", "format: the string 'vbident-event/2' is not supported (this version of vbident "
     "reads 'vbident-event/1')"),
    (1, "format: 1 is not supported"), (..., "format: missing")])
def test_wrong_format_version(tmp_path, value, fragment):
    _refused(_file(tmp_path, _doc(format=value)), fragment)


def test_top_level_must_be_an_object(tmp_path):
    _refused(_file(tmp_path, [1, 2, 3]), "(top level): must be a JSON object", "got the array [1, 2, 3]")


def test_messages_escape_control_characters_and_are_short(tmp_path):
    doc = _doc()
    doc["evil\x1b]0;pwned\x07\n" + "k" * 500] = 1
    msg = _refused(_file(tmp_path, doc), "unknown key 'evil\\x1b]0;pwned\\x07\\n")
    shown = msg.split("unknown key ", 1)[1].split(" (allowed", 1)[0]
    assert len(shown) <= 100, shown
    doc = _doc()
    doc["channels"]["S1_strain"][2] = "\x00" * 10_000
    msg = _refused(_file(tmp_path, doc, "b.json"), "channels.S1_strain[2]: must be a number, got the "
                   "string '\\x00\\x00", "(10000 characters)")
    assert len(msg) < 250
    doc = _doc(timestamp=[[[[["deep"] * 1000]]]])
    msg = _refused(_file(tmp_path, doc, "c.json"), "timestamp: ", "got the array [[[<1 items>]]]")


def test_error_names_the_path_with_escapes(tmp_path):
    p = _file(tmp_path, _doc(event_id="a b"), "we\x1bird.json")
    _refused(p, "event_id: 'a b'")


# ---------------------------------------------------------------------------- file kinds
def test_symlink_is_refused(tmp_path):
    target = _file(tmp_path, _doc())
    link = tmp_path / "link.json"
    link.symlink_to(target)
    _refused(link, "is a symbolic link")
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "nowhere.json")
    _refused(dangling, "is a symbolic link")


def test_folder_fifo_and_missing_file_are_refused(tmp_path):
    (tmp_path / "dir.json").mkdir()
    _refused(tmp_path / "dir.json", "is a folder; an event must be a regular .json file")
    os.mkfifo(tmp_path / "fifo.json")
    _refused(tmp_path / "fifo.json", "is not a regular file")
    _refused(tmp_path / "missing.json", "does not exist")
    _refused(tmp_path / "nul\x00.json", "is not a usable path")


def test_list_events_ignores_others_and_sorts(tmp_path):
    for name in ["b.json", "a.json", "c-10.json", "c-9.json"]:
        write_event(tmp_path / name, _event())
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "e.json.tmp").write_text("x")
    (tmp_path / "E.JSON").write_text("x")
    (tmp_path / ".hidden.json").write_text("x")
    (tmp_path / "sub.json").mkdir()
    (tmp_path / "sub.json" / "inner.json").write_text("x")
    outside = tmp_path.parent / f"{tmp_path.name}-outside.json"
    outside.write_text("x")
    (tmp_path / "link-out.json").symlink_to(outside)
    (tmp_path / "link-in.json").symlink_to(tmp_path / "a.json")
    found = list_events(tmp_path)
    assert found == [tmp_path / n for n in ["a.json", "b.json", "c-10.json", "c-9.json"]]
    assert all(read_event(p).event_id == "e-1" for p in found)
    assert list_events(str(tmp_path / "sub.json")) == [tmp_path / "sub.json" / "inner.json"]
    with pytest.raises(DataFileError, match="event folder .*: does not exist"):
        list_events(tmp_path / "nope")
    with pytest.raises(DataFileError, match="is not a folder"):
        list_events(tmp_path / "notes.txt")


# ---------------------------------------------------------------------------- in-memory events
def test_event_from_arrays_checks_its_arguments():
    with pytest.raises(ValueError, match=r"event_from_arrays: timestamp: '2026-12-14T10:15:03' has no timezone"):
        _event(timestamp=datetime(2026, 12, 14, 10, 15, 3))
    with pytest.raises(ValueError, match=r"data: must have shape \(channels, samples\) = \(2, T\), got shape \(3, 200\)"):
        _event(data=np.zeros((3, 200)))
    bad = np.zeros((2, 10))
    bad[1, 7] = np.nan
    with pytest.raises(ValueError, match=r"data\[1, 7\] \(channel 'S2.defl-z'\): nan is not finite"):
        _event(data=bad)
    with pytest.raises(ValueError, match="must be an array of real numbers, got dtype bool"):
        _event(data=np.ones((2, 10), dtype=bool))
    with pytest.raises(ValueError, match="names\\[1\\]: 'S1_strain' is also names\\[0\\]"):
        _event(names=["S1_strain", "S1_strain"])
    with pytest.raises(ValueError, match="event_id: '../x' is not allowed"):
        _event(event_id="../x")
    with pytest.raises(ValueError, match=r"vehicles\[0\]\.speed_mps: 61 is out of range"):
        _event(vehicles=[{"speed_mps": np.int64(61)}])
    with pytest.raises(ValueError, match=r"data: has 2 samples; at least 3"):
        _event(data=np.zeros((2, 2)))
    src = np.ones((2, 5))
    ev = _event(data=src)
    src[0, 0] = 7.0
    assert ev.data[0, 0] == 1.0                       # copied


def test_write_event_checks_the_event_and_the_name(tmp_path):
    good = _event()
    forged = Event(**{**good.__dict__, "event_id": "../../etc/cron.d/x"})
    with pytest.raises(ValueError, match="write_event: event_id: '../../etc/cron.d/x' is not allowed"):
        write_event(tmp_path / "x.json", forged)
    with pytest.raises(ValueError, match="must end in '.json'"):
        write_event(tmp_path / "x.txt", good)
    assert os.listdir(tmp_path) == []
