"""Hostile inputs for the fuzz suite (issue 18): generators of scenario files, measured CSVs,
modal files (``.npz`` and the CSV layout), event files and road / speed profiles, each a
mutation of a valid input, and the one property every reader must keep.

**The property.** Every input is either *accepted* -- the reader returns an object without a
NaN or an infinity in it -- or *refused* with a :class:`~vbident.errors.VbidentError` whose
message is at most :data:`MAX_MESSAGE` characters, names the file and shows numbers as plain
Python values (never ``np.float64(...)``). Any other exception is a *crash*. A refusal by a work
budget (an error class named ``*Budget*``, if the library has one) is counted as *over budget*.

Every generator is a function ``(rng, folder) -> Case`` of a :class:`random.Random` (seeded by
the caller: hypothesis in tests/test_fuzz.py, a fixed seed in benchmarks/fuzz_run.py) and an
empty folder into which it writes the input's files; nothing else is random. Generators only
parse and validate (a scenario is loaded and built, never simulated), so each input takes
milliseconds; values that ask for unbounded work (``modes``, ``harmonics``, mesh sizes) are
drawn from a bounded pool unless the caller asks for the work-budget mutations (``budget``).
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import re
import tomllib
import traceback
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

import vbident
from vbident.errors import VbidentError

EXAMPLES = Path(vbident.__file__).parent / "examples"
MAX_MESSAGE = 2000
"""Longest refusal message allowed (characters)."""
KINDS = ("scenario", "measured", "modal_npz", "modal_csv", "event", "profile")


# ---------------------------------------------------------------------------- outcomes
@dataclass
class Case:
    """One generated input: what was done to the valid input (``what``), the call that reads it
    and a check of what an accepted input returns (raises AssertionError on NaN etc.)."""

    kind: str
    what: str
    call: Callable[[], Any]
    check: Callable[[Any], None] = lambda result: None
    file: str | tuple[str, ...] = ""        # the file a refusal must name (a tuple: one of them)


@dataclass
class Outcome:
    status: str                             # accepted | refused | over_budget | crashed
    detail: str = ""
    extra: dict = field(default_factory=dict)


def _is_budget_error(exc: BaseException) -> bool:
    """A refusal by a work budget: a ``BudgetError``, or a scenario's message naming a limit."""
    return any("budget" in c.__name__.lower() for c in type(exc).__mro__) or "VBIDENT_LIMIT_" in str(exc)


def message_problem(msg: str, file: str = "") -> str | None:
    """Why a refusal message breaks the rule, or None."""
    if not msg.strip():
        return "empty message"
    if len(msg) > MAX_MESSAGE:
        return f"message of {len(msg):,} characters (allowed: {MAX_MESSAGE})"
    if re.search(r"np\.(float|int|bool|str)\w*\(", msg):
        return "a numpy repr in the message"
    if "Traceback" in msg:
        return "a traceback in the message"
    if "errors.pydantic.dev" in msg:
        return "pydantic's help URL in the message"
    names = [Path(f).name for f in ((file,) if isinstance(file, str) else file) if f]
    if names and not any(n in msg or n[:60] in msg or repr(n)[1:61] in msg for n in names):
        return f"the message does not name the file {names[0][:60]!r}"
    return None


def run_case(case: Case) -> Outcome:
    """Read the input and classify the outcome (see the module docstring)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with np.errstate(all="ignore"):
                result = case.call()
                case.check(result)
    except AssertionError as exc:
        return Outcome("crashed", f"accepted with a bad result: {exc}")
    except VbidentError as exc:
        msg = str(exc)
        problem = message_problem(msg, case.file)
        if problem is not None:
            return Outcome("crashed", f"{type(exc).__name__} ({problem}): {msg[:500]}")
        return Outcome("over_budget" if _is_budget_error(exc) else "refused", msg)
    except RecursionError:
        return Outcome("crashed", "RecursionError")
    except Exception as exc:  # noqa: BLE001 - every other exception is a crash
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        return Outcome("crashed", f"{type(exc).__name__}: {str(exc)[:300]}", {"traceback": "".join(tb)[-4000:]})
    return Outcome("accepted")


def _finite(name: str, a) -> None:
    a = np.asarray(a, dtype=float)
    assert np.all(np.isfinite(a)), f"{name} has non-finite values"


# ---------------------------------------------------------------------------- hostile values
NUMBERS = [0, -1, 1, 2, 3, 0.0, -0.0, -10.0, 0.5, 1e-9, 1e9, 1e20, 1e300, -1e300, 1e-300, -1e-300,
           5e-324, 1.7976931348623157e308, math.nan, math.inf, -math.inf, 10**400, -10**400, 2**63,
           2**53 + 1, 7, 25.0, 1e6]
"""Numbers a key may be given; large integers only as large as :data:`SMALL_COUNTS` allows
where the key counts work (see :data:`WORK_KEYS`)."""
STRINGS = ["", " ", "x" * 5000, "\u202eevil", "caf\u00e9", "\U0001F600", "\x00", "a,b", 'q"uote',
           "two\nlines", "../../etc/passwd", "nan", "inf", "1e999", "25", "true", "sdof ", "SDOF",
           "beam", "\u0000\u0007\u001b[31m", "A", "good", "x" * 101, "modal", "time"]
WORK_KEYS = {"modes", "harmonics", "mesh", "substeps", "population", "generations", "stages",
             "restarts", "polish_iterations", "posterior_steps", "posterior_walkers", "max_iterations",
             "road_rounds", "update_modes", "girders"}
"""Keys whose size is work: the scenario generator gives them only small values unless asked for
the work-budget mutations (the budgets are tested in tests/test_budget.py)."""
SMALL_COUNTS = [0, -1, 1, 2, 3, 7, 2.5, True]


def hostile_value(rng: random.Random, current: Any, key: str = "", budget: bool = False) -> Any:
    """A value of the wrong type, size or sign for ``key`` (whose valid value is ``current``)."""
    if key in WORK_KEYS and not budget:
        pool = SMALL_COUNTS + [[current], "3", {"n": 3}, math.nan]
        return rng.choice(pool)
    r = rng.random()
    if r < 0.35:
        return rng.choice(NUMBERS)
    if r < 0.55:
        return rng.choice(STRINGS)
    if r < 0.65:
        return [current]                                    # e.g. model = ["sdof"]
    if r < 0.72:
        return {"value": current}
    if r < 0.77:
        return rng.choice([True, False])
    if r < 0.82:
        return rng.choice([[], {}, [[]], [{}], [1, "a"], [math.nan], [1e300, -1e300]])
    if r < 0.87:                                            # nesting (the parser's depth limit is ~1000)
        v: Any = current
        for _ in range(rng.choice([2, 10, 50, 200])):
            v = [v]
        return v
    if r < 0.92:                                            # a long list
        return [rng.choice(NUMBERS[:12])] * rng.choice([5, 100, 3000])
    if isinstance(current, bool):
        return not current
    if isinstance(current, (int, float)):                   # scaled
        factor = rng.choice([-1, 0, 1e-300, 1e300, 1e-12, 1e12, 10**400])
        try:
            return current * factor if current else rng.choice(NUMBERS)
        except OverflowError:                               # a float times 10**400
            return 10**400
    if isinstance(current, str):
        return rng.choice([current.upper(), current + "x", current[:-1], current * 50, current + "\x00"])
    return rng.choice(NUMBERS + STRINGS)


def extreme_value(rng: random.Random, current: float, key: str = "", budget: bool = False):
    """A value of the same type and sign as ``current`` but of an extreme magnitude (valid for
    the schema, so that the build, not the validation, meets it)."""
    if isinstance(current, int):
        if key in WORK_KEYS and not budget:
            return rng.choice([1, 2, 3, 4, 8])
        return rng.choice([0, 1, 2**31, 2**53, 2**63, 10**18]) * (1 if current >= 0 else -1)
    factor = rng.choice([1e-300, 1e300, 5e-324 / max(abs(current), 1e-300), 1e-12, 1e12, 1e-6, 1e6, 1e100, 1e-100,
                         1.7e308 / max(abs(current), 1.0), 1.0 + 1e-15, 0.0])
    with np.errstate(all="ignore"):
        v = float(np.float64(current) * factor)
    return v if math.isfinite(v) else math.copysign(1.7976931348623157e308, current or 1.0)


# ---------------------------------------------------------------------------- TOML writing
_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def toml_key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def toml_value(v: Any) -> str:
    """``v`` as an inline TOML value (tables inline, no null)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(i) for i in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(str(k))} = {toml_value(x)}" for k, x in v.items() if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(d: dict) -> str:
    """A scenario dict as TOML: scalars first, then each table as ``[table]`` (inline below)."""
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in d.items() if not isinstance(v, dict) and v is not None]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"\n[{toml_key(k)}]")
            lines += [f"{toml_key(str(a))} = {toml_value(b)}" for a, b in v.items() if b is not None]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- files pointed to
def write_hostile_target(rng: random.Random, folder: Path, name: str, good: bytes | None) -> str:
    """A file name (relative to ``folder``) that is missing, a folder, a FIFO, unreadable, a
    device, too long, latin-1, binary, empty, or ``good`` (bytes) mutated; returns the name."""
    r = rng.randrange(12)
    if r == 0:
        return "missing_" + name
    if r == 1:
        (folder / ("dir_" + name)).mkdir(exist_ok=True)
        return "dir_" + name
    if r == 2:
        p = folder / ("fifo_" + name)
        if not p.exists():
            os.mkfifo(p)
        return p.name
    if r == 3:
        return rng.choice(["/proc/self/mem", "/dev/null", "/dev/zero", "/etc/shadow", "/"])
    if r == 4:
        return "a" * rng.choice([300, 5000]) + name
    if r == 5:
        return rng.choice(["bad\x00name.csv", "", ".", "..", "~/x.csv", "*"])
    if r == 6:
        data = (good or b"x,elevation\n") .replace(b"\n", "\u00e9\n".encode("latin-1"), 2)
    elif r == 7:
        data = bytes(random.Random(rng.random()).randrange(256) for _ in range(rng.choice([1, 64, 4096])))
    elif r == 8:
        data = b""
    elif r == 9:
        p = folder / ("ro_" + name)
        p.write_bytes(good or b"")
        p.chmod(0)
        return p.name
    else:
        data = mutate_bytes(rng, good or b"")
    (folder / ("t_" + name)).write_bytes(data)
    return "t_" + name


def mutate_bytes(rng: random.Random, data: bytes) -> bytes:
    """A byte-level mutation: truncation, a flipped byte, inserted junk, a BOM, CR line ends."""
    b = bytearray(data)
    for _ in range(rng.randint(1, 3)):
        r = rng.randrange(7)
        if r == 0 and b:
            del b[rng.randrange(len(b)):]
        elif r == 1 and b:
            b[rng.randrange(len(b))] = rng.randrange(256)
        elif r == 2:
            i = rng.randrange(len(b) + 1)
            b[i:i] = rng.choice([b"\x00", b"\xff\xfe", b",,,", b'"', b"\r", b"\n\n", b"nan", b"1e999", b"\xe9"])
        elif r == 3:
            b[0:0] = b"\xef\xbb\xbf"
        elif r == 4:
            b = bytearray(bytes(b).replace(b"\n", b"\r\n"))
        elif r == 5 and b:
            i = rng.randrange(len(b))
            b[i:i] = b[i:i + 40] * rng.choice([2, 100])
        else:
            b = bytearray(bytes(b).replace(b",", rng.choice([b";", b", ", b",,", b"\t"]), 1))
    return bytes(b)


# ---------------------------------------------------------------------------- two-column profiles
def good_profile(kind: str, n: int = 80) -> str:
    """A valid road profile (``x,elevation`` over -40 .. 120 m) or speed profile (``time,speed``)."""
    if kind == "road":
        x = np.linspace(-40.0, 120.0, n)
        return "x,elevation\n" + "".join(f"{float(a)!r},{1e-3 * math.sin(a)!r}\n" for a in x)
    t = np.linspace(0.0, 20.0, n)
    return "time,speed\n" + "".join(f"{float(a)!r},{float(12.0 + 0.1 * a)!r}\n" for a in t)


def mutate_csv_text(rng: random.Random, text: str) -> str:
    """A cell-, row- or header-level mutation of a CSV text."""
    rows = [r.split(",") for r in text.splitlines()]
    for _ in range(rng.randint(1, 3)):
        r = rng.randrange(10)
        i = rng.randrange(len(rows)) if rows else 0
        if not rows:
            rows = [[""]]
        if r <= 3:                                               # a cell
            j = rng.randrange(len(rows[i])) if rows[i] else 0
            cell = rng.choice(["", "nan", "inf", "-inf", "1e999", "1e-320", "-0", "0x10", "1_000", "abc",
                               "\u00e9", "1,5", '"3"', " 3 ", "1e308", "-1e308", "+3", "\x00", "1e-200",
                               "9" * 400, "True", "None", "0", "-5", "1." + "0" * 3000])
            if rows[i]:
                rows[i][j] = cell
            else:
                rows[i] = [cell]
        elif r == 4:                                             # a row
            del rows[i]
        elif r == 5:
            rows.insert(i, rng.choice([[], [""], ["1"], ["1", "2", "3"], [","], ["#", "comment"]]))
        elif r == 6:                                             # the header
            rows[0] = rng.choice([[], ["x"], ["X", "Elevation"], ["time", "time"], ["", ""],
                                  ["\ufefftime", "speed"], ["x", "elevation", "extra"], ["elevation", "x"],
                                  ["1", "2"], [" x", "elevation "], ["x" * 5000, "y"]])
        elif r == 7:                                             # sort order
            body = rows[1:]
            rng.shuffle(body)
            rows = rows[:1] + body
        elif r == 8:                                             # a column the same everywhere
            c = rng.randrange(2)
            v = rng.choice(["0", "0.0", "1e-200", "1e200", "-1"])
            rows = rows[:1] + [[v if k == c else x for k, x in enumerate(row)] for row in rows[1:]]
        else:                                                    # rows duplicated / few rows
            rows = rows[:rng.choice([1, 2, 3, 4])] if rng.random() < 0.5 else rows + rows[1:]
    return "\n".join(",".join(r) for r in rows) + rng.choice(["\n", "", "\n\n", "\r\n"])


def gen_profile(rng: random.Random, folder: Path) -> Case:
    """A road profile (``ProfileRoad.from_csv``) or speed profile (``read_speed_profile``) file."""
    from vbident.road import ProfileRoad
    from vbident.scenario import read_speed_profile
    which = rng.choice(["road", "speed"])
    good = good_profile(which)
    if rng.random() < 0.15:
        name = write_hostile_target(rng, folder, f"{which}.csv", good.encode())
        path = folder / name if not name.startswith("/") else Path(name)
        what = f"{which} profile: hostile target {name[:40]!r}"
    else:
        text = mutate_csv_text(rng, good)
        data = text.encode("utf-8")
        if rng.random() < 0.2:
            data = mutate_bytes(rng, data)
        path = folder / f"{which}.csv"
        path.write_bytes(data)
        what = f"{which} profile: mutated content"

    if which == "road":
        def call():
            road = ProfileRoad.from_csv(path)
            mid = np.linspace(road.x[0], road.x[-1], 7)
            return road, mid

        def check(res):
            road, mid = res
            _finite("elevation", road.elevation(mid))
            _finite("slope", road.slope(mid))
    else:
        def call():
            return read_speed_profile(path)

        def check(res):
            _finite("time", res[0])
            _finite("speed", res[1])
    return Case("profile", what, call, check, str(path))


# ---------------------------------------------------------------------------- measured CSV
def gen_measured(rng: random.Random, folder: Path) -> Case:
    """A measured-responses CSV (``read_measured_csv``, ``measured_time_span``)."""
    from vbident.measured import measured_time_span, read_measured_csv
    n = rng.choice([5, 50, 200])
    t = np.arange(n) * 0.01
    names = ["d1", "a1", "e1"]
    cols = [-1e-3 * np.sin(np.pi * t / t[-1]), 0.05 * np.sin(40 * t), 2e-5 * np.sin(np.pi * t / t[-1])]
    text = "time," + ",".join(names) + "\n" + "".join(
        f"{float(t[i])!r}," + ",".join(repr(float(c[i])) for c in cols) + "\n" for i in range(n))
    if rng.random() < 0.1:
        name = write_hostile_target(rng, folder, "meas.csv", text.encode())
        path = folder / name if not name.startswith("/") else Path(name)
        what = f"measured: hostile target {name[:40]!r}"
    else:
        data = mutate_csv_text(rng, text).encode("utf-8") if rng.random() < 0.8 else text.encode()
        if rng.random() < 0.25:
            data = mutate_bytes(rng, data)
        path = folder / "meas.csv"
        path.write_bytes(data)
        what = "measured: mutated content"
    wanted = rng.sample(names, rng.randint(1, 3))
    kinds = [{"d1": "displacement", "a1": "acceleration", "e1": "strain"}[w] for w in wanted]
    sim_t = np.arange(rng.choice([3, n // 2 + 3, n])) * rng.choice([0.01, 0.005, 0.02])
    use_kinds = rng.random() < 0.7
    span = rng.random() < 0.3

    def call():
        if span:
            return measured_time_span(path)
        return read_measured_csv(path, wanted, sim_t, kinds=kinds if use_kinds else None)

    def check(res):
        if span:
            _finite("time span", res)
        else:
            _finite("values", res.values)
            assert np.isfinite(res.original_dt) and res.original_dt > 0, "original_dt"
    return Case("measured", what, call, check, str(path))


# ---------------------------------------------------------------------------- modal files
def _good_modal_arrays(rng: random.Random) -> dict[str, np.ndarray]:
    from vbident.bridge import BeamBridge
    if rng.random() < 0.5:
        b = BeamBridge(20.0, 3.5e10, 1.4, 18000.0, modes=4, damping_ratio=0.02, bottom_fibre=0.8).to_modal(21)
        out = {k: getattr(b, k) for k in ("frequencies_hz", "damping_ratios", "x", "y", "shapes", "strain_shapes")}
        return out
    nx, ny = 6, 3                                                    # a small plate
    X, Y = np.meshgrid(np.linspace(0, 10, nx), np.linspace(0, 4, ny), indexing="ij")
    x, y = X.ravel(), Y.ravel()
    shapes = np.column_stack([np.sin(k * np.pi * x / 10) * (1 + 0.1 * y) * 1e-3 for k in (1, 2, 3)])
    quads = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            a = i * ny + j
            quads.append([a, a + ny, a + ny + 1, a + 1])
    return {"frequencies_hz": np.array([2.0, 7.5, 16.0]), "damping_ratios": np.full(3, 0.02), "x": x, "y": y,
            "shapes": shapes, "quads": np.array(quads)}


def _hostile_array(rng: random.Random, a: np.ndarray) -> np.ndarray:
    r = rng.randrange(14)
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return _array_mutation(rng, a, r)
    except (TypeError, ValueError, OverflowError, IndexError):   # e.g. a string array scaled, a 0-d array
        return a


def _array_mutation(rng: random.Random, a: np.ndarray, r: int) -> np.ndarray:
    if r == 0:
        return a.astype(complex)
    if r == 1:
        return a.astype(str)
    if r == 2:
        return np.array(rng.choice([math.nan, math.inf, 1e300, 5e-324, 0.0, -1.0]))    # 0-d
    if r == 3:
        b = a.astype(float).copy()
        if b.size:
            b.flat[rng.randrange(b.size)] = rng.choice([math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -1.0])
        return b
    if r == 4:
        return a[: rng.randrange(max(a.shape[0], 1))] if a.ndim else a
    if r == 5:
        return a.T if a.ndim == 2 else a.reshape(-1, 1)
    if r == 6:
        return np.zeros((0,) + a.shape[1:], dtype=a.dtype)
    if r == 7:
        return a.astype(bool)
    if r == 8:
        return (a * rng.choice([1e300, 1e-300, -1, 1e200])).astype(float)
    if r == 9:
        return a.astype(np.float16)
    if r == 10:
        return np.array(a, dtype=np.int64) * (2**62 if rng.random() < 0.5 else 1)
    if r == 11:
        return np.tile(a, 2) if a.ndim else a
    if r == 12:
        return a[::-1]
    return np.array([a, a]) if a.size < 1000 else a


def gen_modal_npz(rng: random.Random, folder: Path) -> Case:
    """A modal ``.npz`` file (``read_modal_npz``)."""
    from vbident.bridge.files import read_modal_npz
    arrays = _good_modal_arrays(rng)
    path = folder / "modes.npz"
    r = rng.random()
    if r < 0.1:
        buf = folder / "good.npz"
        np.savez(buf, **arrays)
        name = write_hostile_target(rng, folder, "modes.npz", buf.read_bytes())
        path = folder / name if not name.startswith("/") else Path(name)
        what = f"modal npz: hostile target {name[:40]!r}"
    else:
        for _ in range(rng.randint(1, 3)):
            k = rng.choice(sorted(arrays) + ["<delete>", "<unknown>"])
            if k == "<delete>":
                arrays.pop(rng.choice(sorted(arrays)), None)
            elif k == "<unknown>":
                arrays[rng.choice(["extra", "Shapes", "frequencies", "allow_pickle"])] = np.zeros(3)
            else:
                arrays[k] = _hostile_array(rng, arrays[k])
        np.savez(path, **arrays)
        what = "modal npz: mutated arrays " + ", ".join(sorted(arrays))
        if r > 0.85:                                              # the zip itself
            data = path.read_bytes()
            if rng.random() < 0.5:
                path.write_bytes(mutate_bytes(rng, data))
                what = "modal npz: damaged zip"
            else:                                                # a member that is not a .npy
                with warnings.catch_warnings(), zipfile.ZipFile(path, "a") as z:
                    warnings.simplefilter("ignore")
                    z.writestr(rng.choice(["junk.npy", "shapes.npy", "x.txt"]), rng.choice([b"", b"\x93NUMPY", b"junk" * 10]))
                what = "modal npz: a bad member"
    bottom = rng.choice([None, None, 0.5, 1e300, 5e-324])

    def call():
        return read_modal_npz(path, bottom_fibre=bottom)

    def check(b):
        _modal_check(b)
    return Case("modal_npz", what, call, check, str(path))


def _modal_check(b) -> None:
    _finite("frequencies_hz", b.frequencies_hz)
    assert np.all(np.asarray(b.frequencies_hz) > 0), "frequencies must be > 0"
    _finite("damping_ratios", b.damping_ratios)
    _finite("shapes", b.shapes)
    if b.is_line:
        x = np.linspace(b.x_start, b.x_end, 5)
        y = np.zeros(5)
    else:                                   # element centres (a deck may have holes: refused where a wheel is)
        x, y = b.x[b.quads].mean(axis=1), b.y[b.quads].mean(axis=1)
    _finite("shapes_at", b.shapes_at(x, y))
    _finite("slopes_at", b.slopes_at(x, y))
    if b.has_strain:
        _finite("strains_at", b.strains_at(x, y))


def gen_modal_csv(rng: random.Random, folder: Path) -> Case:
    """The CSV layout of a modal bridge (``read_modal_csv``: nodes, modes, shapes, quads)."""
    from vbident.bridge.files import read_modal_csv
    a = _good_modal_arrays(rng)
    n, m = a["shapes"].shape
    texts = {
        "nodes": "node,x,y\n" + "".join(f"{i + 1},{float(a['x'][i])!r},{float(a['y'][i])!r}\n" for i in range(n)),
        "modes": "mode,frequency_hz,damping_ratio\n" + "".join(
            f"{k + 1},{float(a['frequencies_hz'][k])!r},{float(a['damping_ratios'][k])!r}\n" for k in range(m)),
        "shapes": "node,mode,uz\n" + "".join(f"{i + 1},{k + 1},{float(a['shapes'][i, k])!r}\n" for i in range(n) for k in range(m)),
    }
    if "quads" in a:
        texts["quads"] = "n1,n2,n3,n4\n" + "".join(",".join(str(v + 1) for v in q) + "\n" for q in a["quads"])
    target = rng.choice(sorted(texts))
    paths = {}
    what = f"modal csv: {target} mutated"
    for k, text in texts.items():
        p = folder / f"{k}.csv"
        if k == target:
            if rng.random() < 0.12:
                name = write_hostile_target(rng, folder, f"{k}.csv", text.encode())
                p = folder / name if not name.startswith("/") else Path(name)
                what = f"modal csv: {target} a hostile target {name[:40]!r}"
            else:
                data = mutate_csv_text(rng, text).encode("utf-8")
                if rng.random() < 0.2:
                    data = mutate_bytes(rng, data)
                p.write_bytes(data)
        else:
            p.write_text(text)
        paths[k] = p
    units = rng.choice([("m", "kg"), ("m", "kg"), ("mm", "t"), ("furlong", "kg"), ("m", ["kg"])])
    normalised = rng.random() < 0.85
    mass = None if normalised else rng.choice([np.ones(n), np.eye(n), np.ones(3), np.full(n, math.nan), "x"])

    def call():
        return read_modal_csv(paths["nodes"], paths["modes"], paths["shapes"], paths.get("quads"),
                              length_unit=units[0], mass_unit=units[1], normalised=normalised, mass_matrix=mass)
    return Case("modal_csv", what, call, _modal_check, tuple(str(p) for p in paths.values()))


# ---------------------------------------------------------------------------- events
def good_event() -> dict:
    t = np.arange(40) / 100.0
    return {
        "format": "vbident-event/1", "event_id": "span3-000123", "bridge_id": "cypress-bayou-span3",
        "timestamp": "2026-12-14T10:15:03Z", "sample_rate_hz": 100.0,
        "vehicles": [{"speed_mps": 12.3, "lane_y": 4.0, "x0": -2.0, "axle_spacings_m": [5.65, 1.2]}],
        "channels": {"S1_strain": [float(v) for v in 1e-5 * np.sin(np.pi * t / t[-1])],
                     "S1_deflection": [float(v) for v in -1e-3 * np.sin(np.pi * t / t[-1])]},
        "truth": {"gross_weight_N": [271831.0], "models": ["three_axle_3d"], "road_class": "C", "noise": 0.02},
    }


def _leaves(d: Any, path=()):
    """(path, value) of every value of a nested dict/list document (containers included)."""
    yield path, d
    if len(path) > 12:                                       # not into a nesting of our own
        return
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(d, list) and len(d) <= 50:
        for i, v in enumerate(d):
            yield from _leaves(v, path + (i,))


def _set(doc: Any, path: tuple, value: Any) -> None:
    for p in path[:-1]:
        doc = doc[p]
    doc[path[-1]] = value


def _delete(doc: Any, path: tuple) -> None:
    for p in path[:-1]:
        doc = doc[p]
    del doc[path[-1]]


def mutate_document(rng: random.Random, doc: dict, budget: bool = False, keep: Callable[[tuple], bool] = lambda p: True) -> list[str]:
    """Mutate a nested dict in place (a value replaced, a key deleted or added, a table made a
    list or a scalar); returns the key paths changed."""
    changed = []
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        leaves = [(p, v) for p, v in _leaves(doc) if p and keep(p)]
        if not leaves:
            break
        path, value = rng.choice(leaves)
        key = str(next((p for p in reversed(path) if isinstance(p, str)), ""))
        r = rng.random()
        if r < 0.3 and isinstance(value, (int, float)) and not isinstance(value, bool):
            _set(doc, path, extreme_value(rng, value, key, budget))
        elif r < 0.7:
            _set(doc, path, hostile_value(rng, value, key, budget))
        elif r < 0.82:
            _delete(doc, path)
        else:
            parent = doc
            for p in path[:-1]:
                parent = parent[p]
            if isinstance(parent, dict):
                parent[rng.choice(["unknown", "lenght", "x" * 300, "\u00e9t\u00e9", "", " ", "a.b", "MODEL",
                                   "model2", "kind ", "\x7f"])] = rng.choice(NUMBERS + STRINGS)
            else:
                _set(doc, path, hostile_value(rng, value, key, budget))
        changed.append(".".join(str(p) for p in path))
    return changed


def gen_event(rng: random.Random, folder: Path) -> Case:
    """An event file (``read_event``)."""
    from vbident.monitor.events import read_event
    doc = good_event()
    path = folder / "event.json"
    r = rng.random()
    if r < 0.1:
        name = write_hostile_target(rng, folder, "event.json", json.dumps(doc).encode())
        path = folder / name if not name.startswith("/") else Path(name)
        what = f"event: hostile target {name[:40]!r}"
    else:
        changed = mutate_document(rng, doc)
        try:
            data = json.dumps(doc, ensure_ascii=rng.random() < 0.5).encode("utf-8", "surrogatepass")
        except ValueError:                                   # NaN is written as NaN by json; fine
            data = b"{}"
        if r > 0.8:
            data = mutate_bytes(rng, data)
        path.write_bytes(data)
        what = "event: " + "; ".join(changed)

    def check(ev):
        _finite("data", ev.data)
        assert math.isfinite(ev.sample_rate_hz) and ev.sample_rate_hz > 0, "sample_rate_hz"
    return Case("event", what, lambda: read_event(path), check, str(path))


# ---------------------------------------------------------------------------- scenarios
def _example(name: str) -> dict:
    return tomllib.loads((EXAMPLES / name).read_text(encoding="utf-8"))


def scenario_bases() -> dict[str, dict]:
    """Valid scenarios the generator mutates: the shipped examples and the kinds the tests use
    (continuous beam with Rayleigh damping and springs, a modal file, multi-axle vehicles, ISO
    road with features, a measured road profile, a speed profile, [identify], [calibrate],
    [bwim]). ``"files"`` lists the files each needs (written by :func:`write_base_files`)."""
    yang = _example("yang_yau.toml")
    cont = {
        "bridge": {"kind": "beam", "spans": [20.0, 25.0, 20.0], "youngs_modulus": 3.5e10, "second_moment": 1.39,
                   "mass_per_length": 18358.0, "modes": 6, "damping": "rayleigh", "damping_ratio": 0.02,
                   "rayleigh_modes": [1, 3], "bottom_fibre": 0.9, "support_stiffness": [1e12, 1e9, 1e9, 1e12]},
        "vehicles": [{"model": "half_car", "speed": 15.0, "x0": -5.0, "label": "car", "body_mass": 1200.0,
                      "pitch_inertia": 1500.0, "axle_mass_front": 80.0, "axle_mass_rear": 80.0, "k_susp_front": 3e4,
                      "k_susp_rear": 3e4, "k_tyre_front": 2e5, "k_tyre_rear": 2e5, "a_front": 1.2, "a_rear": 1.4,
                      "c_susp_front": 1500.0}],
        "road": {"kind": "iso8608", "class": "B", "seed": 3, "harmonics": 200,
                 "features": [{"kind": "step", "x": -0.05, "height": -0.01, "length": 0.05},
                              {"kind": "bump", "x": 30.0, "height": 0.02, "length": 1.0}]},
        "sensors": [{"name": "m1_d", "kind": "displacement", "x": 10.0},
                    {"name": "m2_a", "kind": "acceleration", "x": 32.5, "gain": 1.1},
                    {"name": "s_e", "kind": "strain", "x": 20.0}],
        "simulation": {"dt": 0.002, "integrator": "newmark", "substeps": 2},
        "identify": {"sensors": ["m1_d", "m2_a"], "optimizer": "ga", "population": 10, "generations": 3,
                     "continuation": [4.0, 8.0], "parameters": [
                         {"vehicle": 0, "name": "body_mass", "lower": 500.0, "upper": 5000.0, "initial": 1500.0}]},
    }
    modal = {
        "bridge": {"kind": "modal", "file": "modes.npz", "modes": 3, "damping_ratio": [0.01, 0.02, 0.03]},
        "vehicles": [{"model": "quarter_car", "speed": 10.0, "sprung_mass": 400.0, "unsprung_mass": 40.0,
                      "k_susp": 2e4, "k_tyre": 2e5, "c_susp": 1000.0}, {"model": "sdof", "mass": 4000.0, "stiffness": 1e6,
                                                              "speed_profile": "speed.csv", "x0": -10.0}],
        "road": {"kind": "profile", "file": "road.csv"},
        "sensors": [{"name": "d", "kind": "displacement", "x": 10.0}, {"name": "e", "kind": "strain", "x": 5.0}],
        "simulation": {"dt": 0.01, "duration": 3.0, "quasi_static_above": math.inf},
        "bwim": {"influence_lines": "influence.csv"},
    }
    truck = {
        "bridge": {"kind": "beam", "length": 30.0, "youngs_modulus": 3.5e10, "second_moment": 2.0,
                   "mass_per_length": 20000.0, "damping_ratio": 0.02, "modes": 5},
        "vehicles": [{"model": "tractor_semitrailer", "speed": 22.0, "x0": -10.0,
                      "axle_offsets_tractor": [-1.4, 2.4], "axle_offsets_trailer": [3.7, 5.0, 6.3],
                      "axle_masses": [700.0, 1100.0, 750.0, 750.0, 750.0], "k_susp": [4e5, 1e6, 1e6, 1e6, 1e6],
                      "k_tyre": [1.75e6, 3.5e6, 3.5e6, 3.5e6, 3.5e6], "tractor_mass": 6000.0,
                      "tractor_pitch_inertia": 15000.0, "trailer_mass": 24000.0, "trailer_pitch_inertia": 400000.0,
                      "tractor_to_pin": 3.0, "trailer_to_pin": 6.0},
                     {"model": "rigid_truck", "speed": 18.0, "x0": -30.0, "acceleration": -0.5},
                     {"model": "two_axle_3d", "speed": 12.0, "x0": -50.0}],
        "road": {"kind": "iso8608", "roughness": 2e-5, "n0": 0.159155, "seed": 7, "n_min": 0.05, "n_max": 2.0,
                 "harmonics": 100},
        "sensors": [{"name": "mid", "kind": "displacement", "x": 15.0}],
        "simulation": {"dt": 0.01, "integrator": "rk4"},
        "calibrate": {"update": ["stiffness", "damping", "gain"], "runs": [{"measured": "run1.csv", "speed": 20.0}],
                      "continuation": [2.0, 4.0], "road": True, "road_class": "B"},
    }
    return {"yang_yau": yang, "paper_identify": _example("paper_identify.toml"), "paper_slab": _example("paper_slab.toml"),
            "continuous": cont, "modal": modal, "trucks": truck}


FE_BASES = {"paper_identify", "paper_slab"}
"""Bases with a finite-element bridge: only read and validated (the build runs OpenSees)."""


def write_base_files(folder: Path) -> dict[str, bytes]:
    """The files the bases point to, written into ``folder``; returns their contents by name."""
    from vbident.bridge import BeamBridge
    from vbident.bridge.files import write_modal_npz
    b = BeamBridge(20.0, 3.5e10, 1.4, 18000.0, modes=4, damping_ratio=0.02, bottom_fibre=0.8)
    write_modal_npz(folder / "modes.npz", b.to_modal(41))
    x = np.linspace(0.0, 20.0, 41)
    files = {
        "road.csv": good_profile("road").encode(),
        "speed.csv": good_profile("speed").encode(),
        "influence.csv": ("lane_y,x,d\n" + "".join(f"0.0,{float(a)!r},{-1e-9 * math.sin(math.pi * a / 20)!r}\n" for a in x)).encode(),
        "run1.csv": b"time,mid\n0,0\n0.1,1e-4\n0.2,0\n",
    }
    for k, v in files.items():
        (folder / k).write_bytes(v)
    files["modes.npz"] = (folder / "modes.npz").read_bytes()
    return files


FILE_KEYS = {("bridge", "file"), ("road", "file"), ("bwim", "influence_lines")}


def _file_paths(doc: dict) -> list[tuple]:
    out = [p for p in FILE_KEYS if isinstance(doc.get(p[0]), dict) and p[1] in doc[p[0]]]
    for i, v in enumerate(doc.get("vehicles", []) if isinstance(doc.get("vehicles"), list) else []):
        if isinstance(v, dict) and "speed_profile" in v:
            out.append(("vehicles", i, "speed_profile"))
    return out


def text_mutation(rng: random.Random, text: str) -> tuple[bytes, str]:
    """A TOML text mutated as text: deep nesting, a long integer, a BOM, latin-1, junk bytes,
    truncation, a duplicate table, a huge string."""
    r = rng.randrange(9)
    if r == 0:
        n = rng.choice([100, 999, 1000, 5000])
        return (text + f"\ndeep = {'[' * n}{']' * n}\n").encode(), f"nesting {n} deep"
    if r == 1:
        digits = rng.choice([400, 4300, 4301, 10000])
        key = rng.choice(["mass", "dt", "x", "length", "seed", "modes"])
        new, k = re.subn(rf"^(\s*{key}\s*=\s*)[^\n#]+", lambda m: m.group(1) + "1" + "0" * (digits - 1), text, count=1, flags=re.M)
        return (new if k else text + f"\nbig = 1{'0' * (digits - 1)}\n").encode(), f"an integer of {digits} digits for {key}"
    if r == 2:
        return b"\xef\xbb\xbf" + text.encode(), "byte-order mark"
    if r == 3:
        return (text.replace("\n", " # caf\u00e9\n", 1)).encode("latin-1", "replace"), "latin-1"
    if r == 4:
        return mutate_bytes(rng, text.encode()), "byte mutation"
    if r == 5:
        return text.encode()[: rng.randrange(len(text) + 1)], "truncated"
    if r == 6:
        return (text + "\n[simulation]\ndt = 0.1\n").encode(), "a table twice"
    if r == 7:
        return (text + f'\n[unknown_table]\nvalue = "{"v" * rng.choice([10, 100000])}"\n').encode(), "an unknown table"
    return (text.replace("=", "= 1e999 #", 1)).encode(), "1e999"


def gen_scenario(rng: random.Random, folder: Path, budget: bool = False) -> Case:
    """A scenario file mutated (keys, types, values, the files it points to, or its text);
    read, validated and built with ``load_scenario`` (FE bridges: validated only)."""
    from vbident.scenario import _read_toml, load_scenario, validate_scenario
    bases = scenario_bases()
    name = rng.choice(sorted(bases))
    doc = copy.deepcopy(bases[name])
    files = write_base_files(folder)
    whats = [name]
    r = rng.random()
    if r < 0.2 and _file_paths(doc):                       # a file it points to
        fpath = rng.choice(_file_paths(doc))
        fname = str(fpath[-1] if fpath[-1] != "speed_profile" else "speed_profile")
        own = {"file": doc[fpath[0]].get("file") if fpath[0] in ("bridge", "road") else None}.get(fname)
        base_name = {("bridge", "file"): "modes.npz", ("road", "file"): "road.csv",
                     ("bwim", "influence_lines"): "influence.csv"}.get(fpath, own or "speed.csv")
        if rng.random() < 0.5:
            target = write_hostile_target(rng, folder, base_name, files.get(base_name))
        else:                                               # the file's content mutated
            good = files.get(base_name, b"")
            if base_name.endswith(".csv"):
                data = mutate_csv_text(rng, good.decode()).encode()
            else:
                data = mutate_bytes(rng, good)
            target = "m_" + base_name
            (folder / target).write_bytes(data)
        _set(doc, fpath, target)
        whats.append(f"{'.'.join(map(str, fpath))} = {target[:40]!r}")
    elif r < 0.85:
        whats += mutate_document(rng, doc, budget)
    text = to_toml(doc)
    data = text.encode("utf-8", "surrogatepass")
    if r >= 0.85:
        data, what = text_mutation(rng, text)
        whats.append(what)
    path = folder / "scenario.toml"
    path.write_bytes(data)
    fe = name in FE_BASES

    def call():
        if fe:
            return validate_scenario(_read_toml(path), str(path))
        return load_scenario(path)

    def check(built):
        if fe:
            return
        _modal_check_bridge(built.bridge)
        for v in built.vehicles:
            _finite(f"vehicle {v.label} natural frequencies", v.natural_frequencies())
        x = np.linspace(-5.0, built.bridge.x_end + 5.0, 9)
        base = getattr(built.road, "base", built.road)
        if hasattr(base, "x"):
            x = np.clip(x, base.x[0], base.x[-1])
        _finite("road elevation", built.road.elevation(x))
    return Case("scenario", "; ".join(whats), call, check, str(path))


def _modal_check_bridge(b) -> None:
    f = np.asarray(b.frequencies_hz, dtype=float)
    assert f.size >= 1, "a bridge without modes"
    _finite("bridge frequencies", f)
    assert np.all(f > 0), "bridge frequencies must be > 0"
    _finite("bridge damping", b.damping_ratios)
    x = np.linspace(b.x_start, b.x_end, 5)
    _finite("bridge shapes", b.shapes_at(x, np.zeros(5)))


GENERATORS: dict[str, Callable[[random.Random, Path], Case]] = {
    "scenario": gen_scenario, "measured": gen_measured, "modal_npz": gen_modal_npz,
    "modal_csv": gen_modal_csv, "event": gen_event, "profile": gen_profile,
}


def cleanup(folder: Path) -> None:
    """Make every file of ``folder`` removable again (a generator may chmod one to 0)."""
    for p in folder.rglob("*"):
        try:
            if not p.is_symlink():
                p.chmod(0o700 if p.is_dir() else 0o600)
        except OSError:
            pass
