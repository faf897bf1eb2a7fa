"""Work budgets (docs/reliability.md, "Work budgets"; issue 18 item 2): every input that would
exhaust the machine -- huge ``modes``, ``harmonics``, ``substeps``, a stiff vehicle under RK4,
a memory-filling batch, a huge FE mesh, an FE build that runs too long, a monitor event with a
days-long record -- is refused before the work starts, with one message naming the key, the
value, the estimate, the limit and how to raise it; the limits come from the machine, a
scenario's ``[limits]`` and ``VBIDENT_LIMIT_<KEY>``. Each case is fast: it is refused before
anything large is allocated (checked with tracemalloc, which sees numpy's allocations)."""

from __future__ import annotations

import os
import re
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import vbident
from vbident import budget
from vbident.cli import app
from vbident.errors import BudgetError, InputError, VbidentError

EXAMPLE = Path(vbident.__file__).parent / "examples" / "yang_yau.toml"
ENV = {"COLUMNS": "200", "NO_COLOR": "1"}


@pytest.fixture(autouse=True)
def _no_limit_overrides(monkeypatch):
    for key in budget.KEYS:
        monkeypatch.delenv(budget.env_var(key), raising=False)


@pytest.fixture(autouse=True)
def kernels_cached(monkeypatch):
    from vbident import integrate
    monkeypatch.setattr(integrate, "version_cached", lambda dispatcher: True)
    monkeypatch.setattr(integrate, "COMPILE_NOTICE", None)


def scenario(tmp_path: Path, *edits: tuple[str, str], extra: str = "") -> Path:
    """The Yang & Yau example with (regex, replacement) edits and extra tables appended."""
    text = EXAMPLE.read_text()
    for pattern, new in edits:
        text, n = re.subn(pattern, new, text, flags=re.M)
        assert n == 1, pattern
    path = tmp_path / "s.toml"
    path.write_text(text + "\n" + extra)
    return path


def refused(tmp_path: Path, path: Path, *parts: str, max_s: float = 5.0) -> str:
    """``vbident simulate`` on ``path``: exit 2 within ``max_s``, one message naming ``parts``,
    no traceback, no output file."""
    out = tmp_path / "out.csv"
    t0 = time.perf_counter()
    result = CliRunner().invoke(app, ["simulate", str(path), "-o", str(out)], env=ENV)
    elapsed = time.perf_counter() - t0
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr, result.exception)
    assert "Traceback" not in result.stderr + result.stdout
    for p in parts:
        assert p in result.stderr, f"{p!r} not in stderr:\n{result.stderr}"
    assert elapsed < max_s, elapsed
    assert not out.exists()
    assert len(result.stderr) < 1000, result.stderr            # one bounded message
    return result.stderr


def peak_mib(fn) -> float:
    """Peak traced allocation (MiB) while ``fn`` runs (numpy's arrays included)."""
    tracemalloc.start()
    try:
        fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak / 2**20


# ---------------------------------------------------------------------------- the cases
def test_huge_modes_are_refused_before_they_are_built(tmp_path):
    msg = refused(tmp_path, scenario(tmp_path, (r"^modes = 10", "modes = 100000000")),
                  "bridge.modes = 100,000,000", "limit modes = 5,000", "[limits] modes", "VBIDENT_LIMIT_MODES")
    assert "MemoryError" not in msg


def test_huge_harmonics_are_refused_before_the_road_is_built(tmp_path):
    path = scenario(tmp_path, (r'^kind = "smooth"', 'kind = "iso8608"\nclass = "B"\nseed = 1\nharmonics = 100000000'))
    refused(tmp_path, path, "harmonics = 100,000,000", "road_harmonics = 100,000", "VBIDENT_LIMIT_ROAD_HARMONICS")


def test_huge_substeps_are_refused_by_the_step_budget(tmp_path):
    path = scenario(tmp_path, (r"^dt = 0.001.*$", "dt = 0.001\nsubsteps = 1000000"))
    refused(tmp_path, path, "900,000,000 internal time steps", "substeps 1,000,000 (given)",
            "limit steps = 50,000,000", "[limits] steps", "VBIDENT_LIMIT_STEPS")


def test_a_stiff_vehicle_under_rk4_is_refused_by_the_step_budget(tmp_path):
    path = scenario(tmp_path, (r"^stiffness = 1.595e6.*$", "stiffness = 1.595e22"),
                    (r"^dt = 0.001.*$", 'dt = 0.001\nintegrator = "rk4"'))
    refused(tmp_path, path, "chosen by rk4 for stability", "limit steps", 'integrator = "exact"', max_s=30.0)


def test_memory_budget_names_the_sizes_and_the_limit_keys(tmp_path):
    path = scenario(tmp_path, extra="[limits]\nmemory_gib = 0.0001\n")
    refused(tmp_path, path, "of memory", "bridge modes = 10", "901 time samples", "limit memory_gib = 0.0001 GiB",
            "[limits] memory_gib", "VBIDENT_LIMIT_MEMORY_GIB")


def test_the_environment_overrides_the_scenarios_limits(tmp_path, monkeypatch):
    path = scenario(tmp_path, extra="[limits]\nmemory_gib = 0.0001\n")
    monkeypatch.setenv("VBIDENT_LIMIT_MEMORY_GIB", "4")
    out = tmp_path / "out.csv"
    result = CliRunner().invoke(app, ["simulate", str(path), "-o", str(out)], env=ENV)
    assert result.exit_code == 0, result.stderr
    assert out.is_file()


def test_inf_turns_a_limit_off_and_bad_limits_are_refused(tmp_path, monkeypatch):
    assert budget.limits({"steps": float("inf")}).steps == float("inf")
    with pytest.raises(BudgetError, match="limits.fe_nodes: -1"):
        budget.Limits(fe_nodes=-1)
    monkeypatch.setenv("VBIDENT_LIMIT_STEPS", "lots")
    with pytest.raises(BudgetError, match="VBIDENT_LIMIT_STEPS: 'lots' is not allowed"):
        budget.limits()
    monkeypatch.delenv("VBIDENT_LIMIT_STEPS")
    result = CliRunner().invoke(app, ["simulate", str(scenario(tmp_path, extra="[limits]\nmemory_gb = 1\n")),
                                      "-o", str(tmp_path / "o.csv")], env=ENV)
    assert result.exit_code == 2 and "limits: unknown key 'memory_gb'; did you mean 'memory_gib'?" in result.stderr


def test_the_default_memory_limit_is_half_the_machine():
    lim = budget.Limits()
    assert lim.memory_gib == pytest.approx(budget.machine_memory_bytes() / 2**31)
    assert 0.5 < lim.memory_gib < 1e5


def test_a_crossing_refuses_a_batch_before_allocating_it():
    from vbident import BeamBridge, Crossing, Sensor, Vehicle
    bridge = BeamBridge(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0, modes=10)
    car = Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 0.0}, speed=27.78)
    crossing = Crossing(bridge, [car], [Sensor("mid", "displacement", 12.5)], dt=0.001,
                        limits=budget.Limits(memory_gib=0.05))
    crossing.simulate()                                   # one member: a few MB
    masses = np.linspace(4000.0, 8000.0, 20_000)[:, None]   # outputs alone: 20,000 x 3 x 901 x 8 B = 0.4 GiB
    with pytest.raises(BudgetError, match=r"batch of 20,000.*memory_gib = 0.05 GiB") as info:
        assert peak_mib(lambda: crossing.simulate(masses, names=[(0, "mass")])) < 20
    assert isinstance(info.value, InputError) and isinstance(info.value, ValueError)


def test_huge_modes_with_the_mode_limit_off_are_refused_by_memory_before_any_array():
    from vbident import BeamBridge, Crossing, Sensor, Vehicle
    lim = budget.Limits(modes=float("inf"))
    with budget.using(lim):
        bridge = BeamBridge(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0,
                            modes=10**9)
    car = Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6}, speed=27.78)

    def build():
        with pytest.raises(BudgetError, match="bridge modes = 1,000,000,000"):
            Crossing(bridge, [car], [Sensor("mid", "displacement", 12.5)], dt=0.001, limits=lim)
    assert peak_mib(build) < 5


def test_a_harmonic_road_is_evaluated_in_bounded_memory():
    from vbident.road import HarmonicRoad
    n = 20_000
    road = HarmonicRoad(np.linspace(0.01, 4.0, n), np.full(n, 1e-4), np.zeros(n))
    x = np.linspace(0.0, 20.0, 2000)
    assert peak_mib(lambda: road.elevation(x)) < 3 * budget.ROAD_EVALUATION_BYTES / 2**20 + 5
    assert budget.road_block(1) == 4096 and budget.road_block(10**9) == 1


# ---------------------------------------------------------------------------- FE builds
def _no_build(monkeypatch):
    from vbident.bridge import fe

    def fail(*a, **k):
        raise AssertionError("an OpenSees process was started")
    monkeypatch.setattr(fe, "_run_isolated", fail)


def test_a_huge_slab_mesh_is_refused_before_opensees_starts(tmp_path, monkeypatch):
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path / "cache"))
    _no_build(monkeypatch)
    path = tmp_path / "slab.toml"
    path.write_text(Path(vbident.__file__).parent.joinpath("examples", "paper_slab.toml").read_text()
                    .replace('kind = "slab"', 'kind = "slab"\nmesh = [400, 400]', 1))
    refused(tmp_path, path, "bridge: mesh = [400, 400]: a slab deck of 160,801 nodes", "limit fe_nodes = 10,000",
            "[limits] fe_nodes", "VBIDENT_LIMIT_FE_NODES")


def test_a_girder_mesh_that_crashed_opensees_is_refused_and_modes_beyond_the_mesh_too(monkeypatch):
    from vbident.bridge import fe
    _no_build(monkeypatch)
    with pytest.raises(BudgetError, match=r"mesh = \[20, 100\]: a girder deck of 12,663 nodes"):
        fe.girder_bridge(fe.GirderModel(mesh=(20, 100)), use_cache=False)
    with pytest.raises(ValueError, match=r"modes = 5000: the mesh \[2, 1\] allows 1..160"):
        fe.GirderModel(mesh=(2, 1), modes=5000)


def test_an_fe_build_failure_is_one_bounded_line_with_the_log_kept(tmp_path, monkeypatch):
    from vbident.bridge import fe
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    with pytest.raises(RuntimeError) as info:
        fe._run_isolated("slab", {"length": 12.0})         # the child fails: no 'mesh'
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 600, msg
    assert "exited with code 1: KeyError: 'mesh'" in msg and "Traceback" not in msg
    log = Path(msg.rsplit("(full output: ", 1)[1].rstrip(")"))
    assert "Traceback" in log.read_text() and log.parent == tmp_path / "logs"
    crash = fe._failure("girder", -11, "x" * 10_000 + "\nsome Error in OpenSees " + "y" * 5000, None)
    assert "killed by SIGSEGV" in crash and "coarser bridge.mesh" in crash and len(crash) < 600


def test_an_fe_build_over_its_time_budget_is_stopped(tmp_path, monkeypatch):
    from vbident.bridge import fe
    monkeypatch.setenv("VBIDENT_CACHE_DIR", str(tmp_path))
    t0 = time.perf_counter()
    with budget.using(budget.Limits(fe_seconds=0.3)):
        with pytest.raises(BudgetError, match=r"OpenSees slab build: still running after 0.3 s.*fe_seconds"):
            fe.slab_bridge(fe.SlabModel(modes=5), use_cache=False)
    assert time.perf_counter() - t0 < 5


# ---------------------------------------------------------------------------- the monitor
def test_a_monitor_event_with_a_days_long_record_is_failed_fast(tmp_path):
    from vbident.monitor.events import event_from_arrays, write_event
    from vbident.monitor.run import process_event
    from tests.test_monitor import SCENARIO
    scen = tmp_path / "bridge.toml"
    scen.write_text(SCENARIO)
    names = ["mid_d", "mid_e", "q_e"]
    data = np.zeros((3, 860))
    ev = event_from_arrays("slow", "beam25", "2026-12-18T12:00:00+00:00", 0.1, names, data,
                           vehicles=[{"speed_mps": 15.0, "lane_y": 0.0, "x0": 0.0, "axle_spacings_m": [4.0]}])
    path = write_event(tmp_path / "slow.json", ev)
    t0 = time.perf_counter()
    out = process_event(str(path), str(scen))
    assert time.perf_counter() - t0 < 10
    assert out["status"] == "failed"
    err = out["error"]
    assert "sample_rate_hz = 0.1" in err and "8,590 s" in err and "event_seconds = 600 s" in err
    assert "VBIDENT_LIMIT_EVENT_SECONDS" in err and len(err) < 1000


def test_the_monitor_applies_the_scenarios_limits_to_every_event(tmp_path):
    from vbident.monitor.events import event_from_arrays, write_event
    from vbident.monitor.run import process_event
    from tests.test_monitor import SCENARIO
    scen = tmp_path / "bridge.toml"
    scen.write_text(SCENARIO + "\n[limits]\nevent_seconds = 1.0\n")
    ev = event_from_arrays("e", "beam25", "2026-12-18T12:00:00+00:00", 500.0, ["mid_d", "mid_e", "q_e"],
                           np.zeros((3, 1000)), vehicles=[{"speed_mps": 15.0, "lane_y": 0.0, "x0": 0.0}])
    out = process_event(str(write_event(tmp_path / "e.json", ev)), str(scen))
    assert out["status"] == "failed" and "event_seconds = 1 s" in out["error"], out
    assert isinstance(BudgetError("x"), VbidentError)


def test_the_documented_defaults_are_the_codes(tmp_path):
    text = (Path(__file__).parents[1] / "docs" / "reliability.md").read_text()
    for key in budget.KEYS:
        assert f"`{key}`" in text and budget.env_var(key) in text, key
    for value in ("50,000,000", "5,000", "10,000", "600 s", "100,000"):
        assert value in text
    assert os.path.exists(Path(__file__).parents[1] / "docs" / "scenario.md")
    assert "[limits]" in (Path(__file__).parents[1] / "docs" / "scenario.md").read_text()
