"""The fuzz suite (issue 18): property-based hostile inputs for every reader of the library.

Each input -- a scenario file (mutated keys, types, values, the files it points to, its text), a
measured CSV, a modal file (``.npz`` and the CSV layout), an event file, a road or speed profile
-- is either accepted (and then holds no NaN or infinity) or refused with a VbidentError whose
message is bounded, names the file and shows plain numbers; nothing else. The generators are in
tests/fuzzing.py, shared with the longer seeded run of benchmarks/fuzz_run.py. Hypothesis draws
the generators' random choices, derandomized (the same inputs on every run) and bounded to a few
hundred inputs per kind (about 20 s in all). Nothing is simulated: scenarios are read,
validated and built.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests import fuzzing
from vbident.errors import ScenarioError
from vbident.scenario import validate_scenario

FUZZ = settings(max_examples=250, deadline=None, derandomize=True, database=None, print_blob=False,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.data_too_large])


def _check(kind: str, rng: random.Random, **kw) -> fuzzing.Outcome:
    with tempfile.TemporaryDirectory(prefix="vbfuzz-") as tmp:
        folder = Path(tmp)
        try:
            case = fuzzing.GENERATORS[kind](rng, folder, **kw)
            out = fuzzing.run_case(case)
        finally:
            fuzzing.cleanup(folder)
    assert out.status != "crashed", f"{kind}: {case.what}\n{out.detail}\n{out.extra.get('traceback', '')}"
    return out


@FUZZ
@given(st.randoms(use_true_random=False))
def test_scenario_files_are_accepted_or_refused_with_one_message(rng):
    _check("scenario", rng)


@settings(FUZZ, max_examples=60)
@given(st.randoms(use_true_random=False))
def test_scenarios_asking_for_unbounded_work_are_refused_by_a_budget_or_accepted(rng):
    _check("scenario", rng, budget=True)


@pytest.mark.parametrize("kind", ["measured", "modal_npz", "modal_csv", "event", "profile"])
@settings(FUZZ, max_examples=200)
@given(rng=st.randoms(use_true_random=False))
def test_data_files(kind, rng):
    """200 inputs of each other kind: measured CSVs, modal .npz files, the modal CSV layout,
    event files, road and speed profiles."""
    _check(kind, rng)


# ---------------------------------------------------------------------------- the key is named
def _scalar_paths(doc, path=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _scalar_paths(v, path + (k,))
    elif isinstance(doc, list) and doc and all(isinstance(x, dict) for x in doc):
        for i, v in enumerate(doc):
            yield from _scalar_paths(v, path + (i,))
    elif path:
        yield path


BASES = fuzzing.scenario_bases()
PATHS = sorted({(name,) + p for name, doc in BASES.items() for p in _scalar_paths(doc)}, key=str)
WRONG_TYPES = st.one_of(st.lists(st.integers(0, 3), min_size=1, max_size=3), st.dictionaries(st.just("a"), st.integers(), min_size=1),
                        st.text(min_size=0, max_size=30), st.booleans())


def _key_text(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


@settings(FUZZ, max_examples=300)
@given(st.sampled_from(PATHS), WRONG_TYPES)
def test_a_value_of_the_wrong_type_is_refused_naming_its_key(where, value):
    """``model = ["sdof"]``, ``length = "25"``, ``dt = true``, ``x = {a = 1}``: validation
    refuses each with a message that names the key (``vehicles[0].model``) -- or accepts a value
    of a type the key takes (a string label, a boolean flag, a list of update items)."""
    name, *path = where
    doc = json.loads(json.dumps(BASES[name]))
    target = doc
    for p in path[:-1]:
        target = target[p]
    old = target[path[-1]]
    if type(value) is type(old) or (isinstance(old, list) and isinstance(value, list)):
        return                                                  # the same type: not this test's concern
    target[path[-1]] = value
    try:
        validate_scenario(doc, "case.toml")
    except ScenarioError as exc:
        msg = str(exc)
        assert fuzzing.message_problem(msg, "case.toml") is None, msg
        key = _key_text(tuple(path))
        leaf = str(path[-1])
        table = _key_text(tuple(path[:-1]))
        assert key in msg or (leaf in msg and table.split("[")[0] in msg) or \
            (leaf in ("model", "kind") and table in msg), f"{key!r} not named in: {msg}"


# ---------------------------------------------------------------------------- the command line
HOSTILE_CLI = {
    "model = [\"sdof\"]": ('model = "sdof"', 'model = ["sdof"]', "vehicles[0]"),
    "mass = 1e400 digits": ("mass = 5750.0", "mass = 1" + "0" * 400, "vehicles[0].mass"),
    "E = I = 1e300": ("youngs_modulus = 2.87e9", "youngs_modulus = 1e300", "bridge"),
    "nested 1,000 deep": ("[simulation]", "x = " + "[" * 1000 + "]" * 1000 + "\n[simulation]", "nested too deeply"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE_CLI))
def test_the_command_line_refuses_with_exit_2_and_one_message(tmp_path, name):
    old, new, part = HOSTILE_CLI[name]
    text = (fuzzing.EXAMPLES / "yang_yau.toml").read_text()
    if name == "E = I = 1e300":
        text = text.replace("second_moment = 2.9", "second_moment = 1e300")
    assert old in text
    path = tmp_path / "s.toml"
    path.write_text(text.replace(old, new, 1))
    out = tmp_path / "out.csv"
    proc = subprocess.run([sys.executable, "-c", "from vbident.cli import main; main()", "simulate", str(path),
                           "-o", str(out)], capture_output=True, text=True, timeout=120,
                          env={"PATH": "/usr/bin:/bin", "NUMBA_NUM_THREADS": "1", "COLUMNS": "200", "NO_COLOR": "1"})
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr and proc.stderr.startswith("error: "), proc.stderr[-2000:]
    assert part in proc.stderr and len(proc.stderr) <= fuzzing.MAX_MESSAGE + 10, proc.stderr[-2000:]
    assert not out.exists()


def test_the_generators_are_reproducible(tmp_path):
    """The same seed gives the same input (the benchmark's counts can be rerun)."""
    texts = []
    for run in range(2):
        folder = tmp_path / str(run)
        folder.mkdir()
        fuzzing.gen_scenario(random.Random("seed-3"), folder)
        texts.append((folder / "scenario.toml").read_bytes())
    assert texts[0] == texts[1]
