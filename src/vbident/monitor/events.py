"""Event files: one recorded crossing of a bridge, as a field logger writes it (JSON).

The format (``"format": "vbident-event/1"``) and its limits are documented in ``docs/events.md``.
Event files come from field loggers and are **untrusted**: :func:`read_event` checks the file
before it reads it and every value after, and refuses anything outside the format with a
:class:`~vbident.errors.DataFileError` whose message starts with ``event '<path>': `` and names
the field (``vehicles[1].speed_mps``, ``channels.S1_strain[17]``) and the value found. Values
in messages are shown with :func:`repr` (so control characters from the file appear escaped)
and cut to about 80 characters.

Safety rules of the reader
    * the size is checked (``os.lstat``, then ``os.fstat`` of the opened file) **before** the
      content is read; a file larger than ``max_bytes`` (default :data:`MAX_EVENT_BYTES`,
      64 MiB) is refused, and at most ``max_bytes + 1`` bytes are ever read;
    * symbolic links, folders, FIFOs, devices and sockets are refused (the file is opened with
      ``O_NOFOLLOW | O_NONBLOCK``, so a file swapped for a link or a FIFO between the check and
      the open is refused too, and never blocks);
    * the bytes are decoded as UTF-8 strictly (an optional leading byte-order mark is ignored);
    * the text is parsed with :mod:`json` only (no pickle, eval or YAML); NaN / Infinity
      literals, numbers that overflow to infinity (``1e999``), duplicate keys in an object and
      nesting deeper than the interpreter's recursion limit are refused;
    * identifiers (``event_id``, ``bridge_id``, channel names, truth labels) are restricted to
      a small ASCII alphabet that cannot express a path, a quote, markup or a control
      character, because they reach file names, SQL (as bound parameters) and HTML reports.

>>> import numpy as np
>>> ev = event_from_arrays("span3-000123", "cypress-bayou-span3", "2026-12-14T10:15:03Z", 1000.0,
...                        ["S1_strain"], np.zeros((1, 5)))
>>> ev.data.shape, float(ev.time[-1])
((1, 5), 0.004)
"""

from __future__ import annotations

import itertools
import json
import math
import os
import stat
import string
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from vbident.errors import DataFileError, did_you_mean, shown_path

__all__ = ["Event", "VehicleInfo", "read_event", "write_event", "event_from_arrays", "list_events",
           "FORMAT", "MAX_EVENT_BYTES", "MAX_VEHICLES", "MAX_AXLE_SPACINGS", "MAX_AXLE_SPACING_M",
           "MAX_SPEED_MPS", "MAX_SAMPLE_RATE_HZ", "MAX_CHANNELS", "MIN_SAMPLES", "MAX_SAMPLES"]

FORMAT = "vbident-event/1"
"""The value of the ``format`` key this version reads and writes."""
MAX_EVENT_BYTES = 64 * 2**20
"""Largest event file :func:`read_event` reads by default (and :func:`write_event` writes)."""
MAX_VEHICLES = 8
MAX_AXLE_SPACINGS = 10
MAX_AXLE_SPACING_M = 30.0          # exclusive
MAX_SPEED_MPS = 60.0               # inclusive
MAX_SAMPLE_RATE_HZ = 100_000.0     # inclusive
MAX_CHANNELS = 64
MIN_SAMPLES = 3
MAX_SAMPLES = 2_000_000

_ALNUM = frozenset(string.ascii_letters + string.digits)
_ID_REST = _ALNUM | frozenset("._:-")
_ID_CHARS = "A-Z a-z 0-9 . _ : -"
_CHANNEL_REST = _ALNUM | frozenset("_.-")
_CHANNEL_CHARS = "A-Z a-z 0-9 _ . -"
_MAX_TIMESTAMP_CHARS = 64
_SHOW = 80

_TOP_KEYS = ("format", "event_id", "bridge_id", "timestamp", "sample_rate_hz", "vehicles",
             "channels", "truth")
_REQUIRED = ("format", "event_id", "bridge_id", "timestamp", "sample_rate_hz", "channels")
_VEHICLE_KEYS = ("speed_mps", "lane_y", "x0", "axle_spacings_m")
_TRUTH_KEYS = ("gross_weight_N", "models", "road_class", "noise")


# ---------------------------------------------------------------------------- the objects
@dataclass(frozen=True)
class VehicleInfo:
    """What the axle detector saw of one vehicle; ``None`` where it saw nothing.

    ``speed_mps`` (m/s), ``lane_y`` (m, across the deck), ``x0`` (m, along the bridge from the
    entry support: the first axle's position at the first sample) and ``axle_spacings_m``
    (m, between consecutive axles, front to rear).
    """

    speed_mps: float | None = None
    lane_y: float | None = None
    x0: float | None = None
    axle_spacings_m: tuple[float, ...] | None = None


@dataclass(frozen=True, eq=False)
class Event:
    """One recorded crossing. ``data`` is (channels, samples), float64 and read-only; channel
    ``k`` of ``names`` is row ``k``; sample ``j`` is at ``time[j] = j / sample_rate_hz`` s."""

    event_id: str
    bridge_id: str
    timestamp: datetime          # timezone-aware
    sample_rate_hz: float
    vehicles: tuple[VehicleInfo, ...]
    names: tuple[str, ...]
    data: np.ndarray
    truth: dict | None
    source: str                  # the file read, or "<arrays>"

    @property
    def time(self) -> np.ndarray:
        """Sample times (s) from the first sample: ``k / sample_rate_hz``."""
        return np.arange(self.data.shape[1]) / self.sample_rate_hz


# ---------------------------------------------------------------------------- messages
class _Invalid(Exception):
    """A problem with one field; the caller adds the file (or the function) in front."""


class _Constant:
    """A NaN / Infinity / -Infinity literal of the file, kept so the field can be named."""

    __slots__ = ("text",)

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


class _DuplicateKey(Exception):
    def __init__(self, key: str):
        self.key = key


_JSON_TYPE = {str: "string", list: "array", dict: "object", bool: "boolean", type(None): "null",
              int: "number", float: "number", tuple: "array"}


def _brief(v: Any, depth: int = 0) -> str:
    """A short repr: never builds the repr of a big container, never prints a raw control char."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, str):
        return repr(v[:_SHOW + 1])
    if isinstance(v, (bool, np.bool_)) or v is None:
        return "null" if v is None else ("true" if v else "false")
    if isinstance(v, (float, _Constant)):
        return repr(v)
    if isinstance(v, (int, np.integer)):
        v = int(v)
        return repr(v) if v.bit_length() <= 200 else f"<an integer of {v.bit_length()} bits>"
    if isinstance(v, (list, tuple)):
        if depth >= 2:
            return f"[<{len(v)} items>]" if v else "[]"
        inner = ", ".join(_brief(x, depth + 1) for x in v[:6])
        return "[" + inner + (", ..." if len(v) > 6 else "") + "]"
    if isinstance(v, Mapping):
        if depth >= 2:
            return f"{{<{len(v)} keys>}}"
        items = list(itertools.islice(v.items(), 6))
        inner = ", ".join(f"{_brief(k, depth + 1)}: {_brief(x, depth + 1)}" for k, x in items)
        return "{" + inner + (", ..." if len(v) > 6 else "") + "}"
    if isinstance(v, np.ndarray):
        return f"<array of shape {v.shape}, dtype {v.dtype}>"
    return f"<{type(v).__name__} object>"


def _show(v: Any) -> str:
    """``v`` for a message: escaped, at most about 80 characters, with its JSON type if useful."""
    text = _brief(v)
    if len(text) > _SHOW:
        text = text[:_SHOW - 3] + "..."
        if isinstance(v, (str, list, tuple, Mapping)):
            text += f" ({len(v)} {'characters' if isinstance(v, str) else 'items'})"
    return text


def _got(v: Any) -> str:
    """``v`` with its type: "the string '12'", "the array [1, 2]", "NaN"."""
    if isinstance(v, _Constant):
        return f"{v.text} (NaN and Infinity are not JSON numbers)"
    kind = _JSON_TYPE.get(type(v))
    if kind is None or kind == "number":
        return _show(v)
    return f"the {kind} {_show(v)}"


# ---------------------------------------------------------------------------- field checks
def _is_number(v: Any) -> bool:
    return (isinstance(v, (int, float, np.integer, np.floating))
            and not isinstance(v, (bool, np.bool_)))


def _number(v: Any, field: str, what: str) -> float:
    """A finite number (int or float, not a boolean); ``what`` describes the allowed range."""
    if isinstance(v, _Constant):
        raise _Invalid(f"{field}: {_got(v)} is not allowed; must be a finite number ({what})")
    if not _is_number(v):
        raise _Invalid(f"{field}: must be a number ({what}), got {_got(v)}")
    try:
        x = float(v)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise _Invalid(f"{field}: {_show(v)} is not finite (a number too large for a 64-bit float, "
                       f"such as 1e999, overflows to infinity); must be a finite number ({what})")
    return x


def _ranged(v: Any, field: str, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool,
            unit: str = "") -> float:
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '<='} {hi:g}")
    what = " and ".join(parts) + (f" {unit}" if unit else "") if parts else "any finite value"
    x = _number(v, field, what)
    if lo is not None and (x < lo or (lo_open and x == lo)) or \
            hi is not None and (x > hi or (hi_open and x == hi)):
        raise _Invalid(f"{field}: {_show(v)} is out of range (allowed: {what})")
    return x


def _identifier(v: Any, field: str, first: frozenset, rest: frozenset, chars: str,
                max_len: int) -> str:
    """A string of 1..max_len characters of ``rest`` starting with one of ``first``."""
    rule = f"1-{max_len} characters {chars}, starting with a letter or digit"
    if not isinstance(v, str):
        raise _Invalid(f"{field}: must be a string ({rule}), got {_got(v)}")
    if not v:
        raise _Invalid(f"{field}: is empty (allowed: {rule})")
    if len(v) > max_len:
        raise _Invalid(f"{field}: {_show(v[:40])}... is {len(v)} characters long (allowed: {rule})")
    for i, ch in enumerate(v):
        if ch not in rest:
            raise _Invalid(f"{field}: {_show(v)} is not allowed: character {ch!r} at position {i} "
                           f"(allowed: {rule})")
    if v[0] not in first:
        raise _Invalid(f"{field}: {_show(v)} is not allowed: it starts with {v[0]!r} "
                       f"(allowed: {rule})")
    return v


def _event_id(v: Any, field: str) -> str:
    return _identifier(v, field, _ALNUM, _ID_REST, _ID_CHARS, 128)


def _timestamp(v: Any, field: str = "timestamp") -> datetime:
    example = "e.g. '2026-12-14T10:15:03Z' or '2026-12-14T11:15:03+01:00'"
    if isinstance(v, datetime):
        dt = v
    elif not isinstance(v, str):
        raise _Invalid(f"{field}: must be an ISO 8601 date and time with a timezone as a string "
                       f"({example}), got {_got(v)}")
    else:
        if len(v) > _MAX_TIMESTAMP_CHARS or not v.isascii() or not v.isprintable():
            raise _Invalid(f"{field}: {_show(v)} is not an ISO 8601 date and time ({example}; at "
                           f"most {_MAX_TIMESTAMP_CHARS} ASCII characters)")
        try:
            dt = datetime.fromisoformat(v)
        except ValueError:
            raise _Invalid(f"{field}: {_show(v)} is not an ISO 8601 date and time "
                           f"({example})") from None
    if dt.tzinfo is None or dt.utcoffset() is None:
        raise _Invalid(f"{field}: {_show(v if isinstance(v, str) else v.isoformat())} has no "
                       f"timezone; add 'Z' (UTC) or an offset such as '+01:00' ({example})")
    return dt


def _sample_rate(v: Any, field: str = "sample_rate_hz") -> float:
    return _ranged(v, field, 0.0, MAX_SAMPLE_RATE_HZ, True, False, "Hz")


def _array(v: Any, field: str, lo: int, hi: int, what: str) -> Sequence:
    if not isinstance(v, (list, tuple)):
        raise _Invalid(f"{field}: must be an array of {lo}-{hi} {what}, got {_got(v)}")
    if not lo <= len(v) <= hi:
        raise _Invalid(f"{field}: has {len(v)} entries (allowed: {lo}-{hi} {what})")
    return v


def _check_object(v: Any, field: str, keys) -> None:
    """``v`` must be a mapping whose keys are all among ``keys`` (each optional)."""
    if not isinstance(v, Mapping):
        raise _Invalid(f"{field}: must be an object with optional keys {', '.join(keys)}, got {_got(v)}")
    for key in v:
        if key not in keys:
            raise _Invalid(f"{field}: unknown key {_show(key)}{did_you_mean(key, keys)} "
                           f"(allowed: {', '.join(keys)})")


def _vehicle(v: Any, field: str) -> VehicleInfo:
    if isinstance(v, VehicleInfo):
        v = {k: getattr(v, k) for k in _VEHICLE_KEYS if getattr(v, k) is not None}
    _check_object(v, field, _VEHICLE_KEYS)
    out: dict[str, Any] = {}
    for key in _VEHICLE_KEYS:
        if key not in v:
            continue
        x = v[key]
        f = f"{field}.{key}"
        if x is None:
            raise _Invalid(f"{f}: is null; leave the key out when the detector did not measure it")
        if key == "speed_mps":
            out[key] = _ranged(x, f, 0.0, MAX_SPEED_MPS, True, False, "m/s")
        elif key in ("lane_y", "x0"):
            out[key] = _number(x, f, "m")
        else:
            spacings = _array(x, f, 1, MAX_AXLE_SPACINGS, "spacings in m")
            out[key] = tuple(_ranged(s, f"{f}[{i}]", 0.0, MAX_AXLE_SPACING_M, True, True, "m")
                             for i, s in enumerate(spacings))
    return VehicleInfo(**out)


def _vehicles(v: Any, field: str = "vehicles") -> tuple[VehicleInfo, ...]:
    items = _array(v, field, 0, MAX_VEHICLES, "vehicles")
    return tuple(_vehicle(x, f"{field}[{i}]") for i, x in enumerate(items))


def _truth(v: Any, n_vehicles: int, field: str = "truth") -> dict | None:
    if v is None:
        return None
    _check_object(v, field, _TRUTH_KEYS)
    out: dict[str, Any] = {}
    for key in _TRUTH_KEYS:
        if key not in v:
            continue
        x = v[key]
        f = f"{field}.{key}"
        if key == "gross_weight_N":
            items = _array(x, f, 0, MAX_VEHICLES, "weights in N")
            out[key] = [_ranged(w, f"{f}[{i}]", 0.0, None, True, False, "N")
                        for i, w in enumerate(items)]
        elif key == "models":
            items = _array(x, f, 0, MAX_VEHICLES, "model names")
            out[key] = [_identifier(m, f"{f}[{i}]", _ALNUM, _ID_REST, _ID_CHARS, 64)
                        for i, m in enumerate(items)]
        elif key == "road_class":
            out[key] = _identifier(x, f, _ALNUM, _ID_REST, _ID_CHARS, 64)
        else:
            out[key] = _ranged(x, f, 0.0, None, False, False)
    for key in ("gross_weight_N", "models"):
        if key in out and n_vehicles and len(out[key]) != n_vehicles:
            raise _Invalid(f"{field}.{key}: has {len(out[key])} entries but there are {n_vehicles} "
                           f"vehicles; give one per vehicle")
    if "gross_weight_N" in out and "models" in out and \
            len(out["gross_weight_N"]) != len(out["models"]):
        raise _Invalid(f"{field}: gross_weight_N has {len(out['gross_weight_N'])} entries but models "
                       f"has {len(out['models'])}; give one of each per vehicle")
    return out


def _channel_name(v: Any, field: str) -> str:
    name = _identifier(v, field, _ALNUM, _CHANNEL_REST, _CHANNEL_CHARS, 64)
    if name == "time":
        raise _Invalid(f"{field}: 'time' is not allowed as a channel name (it is the time column "
                       f"of response files)")
    return name


def _check_samples(n: int, field: str) -> None:
    if n < MIN_SAMPLES:
        raise _Invalid(f"{field}: has {n} samples; at least {MIN_SAMPLES} are needed")
    if n > MAX_SAMPLES:
        raise _Invalid(f"{field}: has {n:,} samples (allowed: at most {MAX_SAMPLES:,})")


def _channels_from_json(v: Any) -> tuple[tuple[str, ...], np.ndarray]:
    if not isinstance(v, dict):
        raise _Invalid(f"channels: must be an object mapping channel names to arrays of numbers, "
                       f"got {_got(v)}")
    if not 1 <= len(v) <= MAX_CHANNELS:
        raise _Invalid(f"channels: has {len(v)} channels (allowed: 1-{MAX_CHANNELS})")
    names = tuple(_channel_name(k, "channels: channel name") for k in v)
    first = None
    for name in names:
        col = v[name]
        f = f"channels.{name}"
        if not isinstance(col, list):
            raise _Invalid(f"{f}: must be an array of numbers, got {_got(col)}")
        _check_samples(len(col), f)
        if first is None:
            first = name
        elif len(col) != len(v[first]):
            raise _Invalid(f"{f}: has {len(col)} samples but channels.{first} has {len(v[first])}; "
                           f"every channel must have the same number of samples")
    data = np.empty((len(names), len(v[first])))
    for k, name in enumerate(names):
        col = v[name]
        f = f"channels.{name}"
        if not set(map(type, col)) <= {int, float}:
            for i, x in enumerate(col):
                if type(x) not in (int, float):
                    raise _Invalid(f"{f}[{i}]: must be a number, got {_got(x)}"
                                   if not isinstance(x, _Constant) else
                                   f"{f}[{i}]: {_got(x)} is not allowed; every sample must be a "
                                   f"finite number")
        data[k] = col
        bad = ~np.isfinite(data[k])
        if bad.any():
            i = int(np.argmax(bad))
            raise _Invalid(f"{f}[{i}]: {_show(col[i])} is not finite (a number too large for a "
                           f"64-bit float, such as 1e999, overflows to infinity); every sample "
                           f"must be a finite number")
        v[name] = None                   # free the list of floats as soon as it is copied
    return names, data


def _channels_from_arrays(names: Any, data: Any) -> tuple[tuple[str, ...], np.ndarray]:
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise _Invalid(f"names: must be a sequence of channel names, got {_got(names)}")
    if not 1 <= len(names) <= MAX_CHANNELS:
        raise _Invalid(f"names: has {len(names)} channels (allowed: 1-{MAX_CHANNELS})")
    names = tuple(_channel_name(n, f"names[{i}]") for i, n in enumerate(names))
    seen: dict[str, int] = {}
    for i, n in enumerate(names):
        if n in seen:
            raise _Invalid(f"names[{i}]: {n!r} is also names[{seen[n]}]; channel names must be unique")
        seen[n] = i
    try:
        arr = np.asarray(data)
    except (ValueError, TypeError) as exc:
        raise _Invalid(f"data: is not a (channels, samples) array of numbers ({exc})") from None
    if arr.dtype.kind not in "iuf":
        raise _Invalid(f"data: must be an array of real numbers, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[0] != len(names):
        raise _Invalid(f"data: must have shape (channels, samples) = ({len(names)}, T), got "
                       f"shape {arr.shape}")
    _check_samples(arr.shape[1], "data")
    out = np.array(arr, dtype=np.float64, copy=True)
    bad = ~np.isfinite(out)
    if bad.any():
        k, i = np.argwhere(bad)[0]
        raise _Invalid(f"data[{k}, {i}] (channel {names[k]!r}): {float(out[k, i])!r} is not finite; every "
                       f"sample must be a finite number")
    return names, out


def _make_event(event_id, bridge_id, timestamp, sample_rate_hz, names, data, vehicles, truth,
                source) -> Event:
    data.flags.writeable = False
    return Event(event_id=event_id, bridge_id=bridge_id, timestamp=timestamp,
                 sample_rate_hz=sample_rate_hz, vehicles=vehicles, names=names, data=data,
                 truth=truth, source=source)


def _validated(event_id, bridge_id, timestamp, sample_rate_hz, names, data, vehicles, truth,
               source) -> Event:
    eid = _event_id(event_id, "event_id")
    bid = _event_id(bridge_id, "bridge_id")
    ts = _timestamp(timestamp)
    fs = _sample_rate(sample_rate_hz)
    veh = _vehicles(vehicles)
    tr = _truth(truth, len(veh))
    nm, arr = _channels_from_arrays(names, data)
    return _make_event(eid, bid, ts, fs, nm, arr, veh, tr, source)


def event_from_arrays(event_id: str, bridge_id: str, timestamp: datetime | str,
                      sample_rate_hz: float, names: Sequence[str], data, vehicles=(),
                      truth: dict | None = None) -> Event:
    """An :class:`Event` from in-memory values, checked against the same rules as a file.

    ``timestamp`` is a timezone-aware :class:`~datetime.datetime` or an ISO 8601 string with a
    timezone; ``data`` is (channels, samples), copied to a read-only float64 array; ``vehicles``
    are :class:`VehicleInfo` or mappings with the keys of the file. A value outside the format
    raises :class:`ValueError` naming the argument (``event_from_arrays: <field>: ...``).
    """
    try:
        return _validated(event_id, bridge_id, timestamp, sample_rate_hz, names, data, vehicles,
                          truth, "<arrays>")
    except _Invalid as exc:
        raise ValueError(f"event_from_arrays: {exc}") from None


# ---------------------------------------------------------------------------- reading
def _where(path: Path) -> str:
    return f"event {shown_path(path)}"          # a long name is cut


def _read_bytes(path: Path, max_bytes: int, where: str) -> bytes:
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        raise DataFileError(f"{where}: does not exist") from None
    except OSError as exc:
        raise DataFileError(f"{where}: cannot be read ({exc.strerror or exc})") from None
    except ValueError:                     # e.g. a NUL character in the path
        raise DataFileError(f"{where}: is not a usable path") from None
    if stat.S_ISLNK(st.st_mode):
        raise DataFileError(f"{where}: is a symbolic link; event files must be regular files "
                            f"(symbolic links are not followed)")
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise DataFileError(f"{where}: is {kind}; an event must be a regular .json file")
    if st.st_size > max_bytes:
        raise DataFileError(f"{where}: the file is {st.st_size:,} bytes, more than the limit of "
                            f"{max_bytes:,} bytes (max_bytes)")
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) \
        | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise DataFileError(f"{where}: cannot be opened ({exc.strerror or exc}); it must be a "
                            f"regular file, not a symbolic link") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise DataFileError(f"{where}: is not a regular file")
        if st.st_size > max_bytes:
            raise DataFileError(f"{where}: the file is {st.st_size:,} bytes, more than the limit "
                                f"of {max_bytes:,} bytes (max_bytes)")
        try:
            raw = fh.read(max_bytes + 1)
        except OSError as exc:
            raise DataFileError(f"{where}: cannot be read ({exc.strerror or exc})") from None
    if len(raw) > max_bytes:
        raise DataFileError(f"{where}: the file grew past the limit of {max_bytes:,} bytes "
                            f"(max_bytes) while it was read")
    return raw


def _decode(raw: bytes, where: str) -> str:
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        return raw.decode("utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise DataFileError(f"{where}: is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                            f"{exc.start}, line {line}); an event file is UTF-8 JSON") from None


def _parse_int(text: str):
    # a JSON integer becomes a Python int only while it is small: a long digit string would hit
    # the int-conversion limit (ValueError) or overflow float(); as a float it is inf, refused.
    return int(text) if len(text) <= 18 else float(text)


def _pairs(pairs: list) -> dict:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        for k, _ in pairs:
            if k in seen:
                raise _DuplicateKey(k)
            seen.add(k)
    return out


def _parse(text: str, where: str) -> Any:
    try:
        return json.loads(text, parse_constant=_Constant, parse_int=_parse_int,
                          object_pairs_hook=_pairs)
    except json.JSONDecodeError as exc:
        # an unterminated string always runs to the end of the text
        at_end = exc.pos >= len(text.rstrip()) or exc.msg.startswith("Unterminated string")
        end = "; the file ends early (truncated?)" if at_end else ""
        raise DataFileError(f"{where}: is not valid JSON: {exc.msg} (line {exc.lineno}, column "
                            f"{exc.colno}, character {exc.pos}){end}") from None
    except RecursionError:
        raise DataFileError(f"{where}: is nested too deeply (arrays or objects nested beyond the "
                            f"parser's recursion limit); an event nests at most 4 levels") from None
    except _DuplicateKey as exc:
        raise DataFileError(f"{where}: the key {_show(exc.key)} appears twice in one object; "
                            f"every key must be unique") from None


def _from_json(doc: Any, source: str) -> Event:
    if not isinstance(doc, dict):
        raise _Invalid(f"(top level): must be a JSON object {{\"format\": \"{FORMAT}\", ...}}, "
                       f"got {_got(doc)}")
    if "format" not in doc:
        raise _Invalid(f"format: missing; an event file has \"format\": \"{FORMAT}\"")
    if doc["format"] != FORMAT or not isinstance(doc["format"], str):
        raise _Invalid(f"format: {_got(doc['format'])} is not supported (this version of vbident "
                       f"reads {FORMAT!r})")
    for key in doc:
        if key not in _TOP_KEYS:
            raise _Invalid(f"unknown key {_show(key)}{did_you_mean(key, _TOP_KEYS)} (allowed: "
                           f"{', '.join(_TOP_KEYS)})")
    for key in _REQUIRED:
        if key not in doc:
            raise _Invalid(f"{key}: missing (required: {', '.join(_REQUIRED)})")
    eid = _event_id(doc["event_id"], "event_id")
    bid = _event_id(doc["bridge_id"], "bridge_id")
    ts = _timestamp(doc["timestamp"])
    fs = _sample_rate(doc["sample_rate_hz"])
    veh = _vehicles(doc.get("vehicles", []))
    if "truth" in doc and doc["truth"] is None:
        raise _Invalid("truth: is null; leave the key out when there is no truth")
    tr = _truth(doc.get("truth"), len(veh))
    names, data = _channels_from_json(doc["channels"])
    return _make_event(eid, bid, ts, fs, names, data, veh, tr, source)


def read_event(path, *, max_bytes: int = MAX_EVENT_BYTES) -> Event:
    """Read and check one event file (see the module docstring and ``docs/events.md``).

    Every problem raises :class:`~vbident.errors.DataFileError` with a message starting
    ``event '<path>': `` that names the field and the offending value.
    """
    path = Path(path)
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 1:
        raise ValueError(f"max_bytes must be a positive integer, got {max_bytes!r}")
    where = _where(path)
    raw = _read_bytes(path, max_bytes, where)
    if not raw.strip():
        raise DataFileError(f"{where}: the file is empty; an event file is a JSON object "
                            f"{{\"format\": \"{FORMAT}\", ...}}")
    text = _decode(raw, where)
    del raw
    doc = _parse(text, where)
    del text
    try:
        return _from_json(doc, str(path))
    except _Invalid as exc:
        raise DataFileError(f"{where}: {exc}") from None


# ---------------------------------------------------------------------------- writing
def _timestamp_text(ts: datetime) -> str:
    text = ts.isoformat()
    return text[:-6] + "Z" if text.endswith("+00:00") else text


def _encode(event: Event) -> bytes:
    dumps = json.dumps
    head = [("format", FORMAT), ("event_id", event.event_id), ("bridge_id", event.bridge_id),
            ("timestamp", _timestamp_text(event.timestamp)),
            ("sample_rate_hz", event.sample_rate_hz)]
    lines = [f" {dumps(k)}: {dumps(v, allow_nan=False)}" for k, v in head]
    vehicles = []
    for v in event.vehicles:
        d = {k: getattr(v, k) for k in _VEHICLE_KEYS if getattr(v, k) is not None}
        if "axle_spacings_m" in d:
            d["axle_spacings_m"] = list(d["axle_spacings_m"])
        vehicles.append(dumps(d, allow_nan=False))
    lines.append(' "vehicles": [' + ", ".join(vehicles) + "]")
    chans = [f"  {dumps(n)}: {dumps(row, allow_nan=False)}"
             for n, row in zip(event.names, event.data.tolist())]
    lines.append(' "channels": {\n' + ",\n".join(chans) + "\n }")
    if event.truth is not None:
        lines.append(f' "truth": {dumps(event.truth, allow_nan=False)}')
    return ("{\n" + ",\n".join(lines) + "\n}\n").encode("utf-8")


def write_event(path, event: Event) -> Path:
    """Write ``event`` to ``path`` (``.json``) atomically and return the path.

    The event is checked first (as :func:`event_from_arrays` does; a bad value raises
    :class:`ValueError`), written to a temporary file in the same folder (a hidden name not
    ending in ``.json``, so :func:`list_events` never sees a half-written file), flushed to disk
    and renamed over ``path`` with :func:`os.replace`. Floats are written with :func:`repr`, so
    reading the file back gives the same arrays bit for bit. An event whose file would be larger
    than :data:`MAX_EVENT_BYTES` is refused.
    """
    path = Path(path)
    if path.suffix != ".json":
        raise ValueError(f"write_event: {str(path)!r}: an event file name must end in '.json'")
    if not isinstance(event, Event):
        raise ValueError(f"write_event: event must be an Event, got {type(event).__name__}")
    try:
        event = _validated(event.event_id, event.bridge_id, event.timestamp, event.sample_rate_hz,
                           event.names, event.data, event.vehicles, event.truth, event.source)
    except _Invalid as exc:
        raise ValueError(f"write_event: {exc}") from None
    payload = _encode(event)
    if len(payload) > MAX_EVENT_BYTES:
        raise ValueError(f"write_event: the event would take {len(payload):,} bytes, more than "
                         f"MAX_EVENT_BYTES = {MAX_EVENT_BYTES:,}; split the record into shorter "
                         f"events or fewer channels")
    folder = path.parent
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    try:                                   # make the rename itself durable (POSIX)
        dfd = os.open(folder, os.O_RDONLY)
    except OSError:                        # pragma: no cover - e.g. Windows
        return path
    try:
        os.fsync(dfd)
    except OSError:                        # pragma: no cover
        pass
    finally:
        os.close(dfd)
    return path


# ---------------------------------------------------------------------------- listing
def list_events(folder) -> list[Path]:
    """The event files of ``folder``: regular files whose name ends in ``.json``, sorted by name.

    Not recursive. Symbolic links (wherever they point), sub-folders, hidden files (name
    starting with ``.``, such as the temporary files of :func:`write_event` or macOS ``._``
    files) and other names are skipped. A missing folder raises
    :class:`~vbident.errors.DataFileError`.
    """
    folder = Path(folder)
    where = f"event folder {shown_path(folder)}"
    try:
        entries = list(os.scandir(folder))
    except FileNotFoundError:
        raise DataFileError(f"{where}: does not exist") from None
    except NotADirectoryError:
        raise DataFileError(f"{where}: is not a folder") from None
    except OSError as exc:
        raise DataFileError(f"{where}: cannot be listed ({exc.strerror or exc})") from None
    except ValueError:                     # e.g. a NUL character in the path
        raise DataFileError(f"{where}: is not a usable path") from None
    names = []
    for entry in entries:
        if not entry.name.endswith(".json") or entry.name.startswith("."):
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                names.append(entry.name)
        except OSError:
            continue
    return [folder / n for n in sorted(names)]
