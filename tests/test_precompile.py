"""`vbident compile` (vbident.precompile): each kernel is compiled by a run that takes that
kernel's path, with the argument types real runs pass (so the cached code is the code they
load), in a process of its own; the command's options, its check and its errors."""

from importlib import resources

import numba
import numpy as np
import pytest
from typer.testing import CliRunner

from vbident import (BeamBridge, Crossing, Sensor, Vehicle, integrate, iso8608_road, precompile, read_modal_npz,
                     write_modal_npz)
from vbident.cli import app
from vbident.errors import InputError

YY = dict(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0)
SENSORS = [Sensor("d", "displacement", 11.0), Sensor("a", "acceleration", 7.3), Sensor("e", "strain", 12.5)]


class _Recorded:
    """Each kernel call's numba dispatcher and its arguments' numba types; the kernel itself does
    not run (nothing is compiled), its outputs stay as the simulator allocated them."""

    def __init__(self, monkeypatch, dispatchers):
        self.dispatchers = dispatchers              # each kernel's dispatcher, taken before the patch
        self.calls = []
        calls = self.calls

        def kernel_call(kernel, n, *args):
            calls.append((kernel.dispatcher, tuple(numba.typeof(a) for a in args)))

        monkeypatch.setattr(integrate.Kernel, "__call__", kernel_call)
        for name in ("newmark_kernel", "rk4_kernel"):
            real = getattr(integrate, name)

            def call(*args, real=real):
                calls.append((real, tuple(numba.typeof(a) for a in args)))

            monkeypatch.setattr(integrate, name, call)

    def of(self, run):
        """The (dispatcher, types) of every kernel call ``run`` makes."""
        del self.calls[:]
        run()
        return list(self.calls)


@pytest.fixture
def recorded(monkeypatch):
    return _Recorded(monkeypatch, {k: info.dispatcher() for k, info in precompile.KERNELS.items()})


def _truck_batch():
    truck = Vehicle("two_axle_3d", {}, speed=12.0, y=2.0, x0=-2.0)
    crossing = Crossing(BeamBridge(**YY, modes=40, damping_ratio=0.02, bottom_fibre=0.5), [truck], SENSORS,
                        iso8608_road(64e-6, seed=3), dt=1e-3, duration=0.4)
    values = np.column_stack([np.linspace(0.8, 1.2, 11) * truck.params["body_mass"],
                              np.linspace(0.8, 1.2, 11) * truck.params["k_susp_rear"]])
    crossing.simulate(values, names=[(0, "body_mass"), (0, "k_susp_rear")], record_states=False, sensors=["a", "d"])


def _truck_accelerating_on_a_modal_file(tmp_path):
    modal = read_modal_npz(write_modal_npz(tmp_path / "beam.npz", BeamBridge(**YY, modes=12).to_modal(301)))
    truck = Vehicle("two_axle_3d", {}, speed=10.0, acceleration=-1.5)
    Crossing(modal, [truck], SENSORS[:2], dt=2e-3, duration=0.3).simulate()


HALF_CAR = {"body_mass": 12000.0, "pitch_inertia": 4.0e4, "axle_mass_front": 700.0, "axle_mass_rear": 1100.0,
            "k_susp_front": 4.0e5, "k_susp_rear": 1.0e6, "c_susp_front": 1.0e4, "c_susp_rear": 2.0e4,
            "k_tyre_front": 1.5e6, "k_tyre_rear": 3.0e6, "c_tyre_front": 500.0, "a_front": 2.5, "a_rear": 2.0}


def _others():
    beam = BeamBridge(**YY, modes=20, damping_ratio=0.02, bottom_fibre=0.5)
    for vehicles in ([Vehicle("three_axle_3d", {}, speed=15.0)],
                     [Vehicle("two_axle_3d", {}, speed=15.0), Vehicle("two_axle_3d", {}, speed=15.0, x0=-12.0)],
                     [Vehicle("half_car", HALF_CAR, speed=15.0)]):          # with a tyre damper
        Crossing(beam, vehicles, SENSORS, iso8608_road(16e-6, seed=1), dt=1e-3, duration=0.3).simulate()


def _sdof(speed=20.0):
    return Vehicle("sdof", {"mass": 5750.0, "stiffness": 1.595e6, "damping": 100.0}, speed=speed)


def _sdof_identification_batch():
    crossing = Crossing(BeamBridge(**YY, modes=10, damping_ratio=0.02), [_sdof()], SENSORS[:2], dt=1e-3, duration=0.5)
    values = np.column_stack([np.linspace(4000, 7000, 40), np.linspace(1e6, 2e6, 40)])
    crossing.simulate(values, names=[(0, "mass"), (0, "stiffness")], record_states=False)


def _sdof_scenario():
    from vbident.scenario import load_scenario

    with resources.as_file(resources.files("vbident") / "examples" / "yang_yau.toml") as path:
        load_scenario(path).crossing().simulate()


def _sdof_many_modes():
    # a soft beam (first mode 0.28 Hz): its 40 modes are all below the step's quasi-static limit
    beam = BeamBridge(**{**YY, "second_moment": 0.01}, modes=40, damping_ratio=0.02, bottom_fibre=0.5)
    Crossing(beam, [_sdof()], SENSORS, iso8608_road(64e-6, seed=2), dt=1e-3, duration=0.3).simulate()
    values = np.column_stack([np.linspace(4000, 7000, 12)])
    Crossing(beam, [_sdof()], SENSORS, dt=1e-3, duration=0.3).simulate(values, names=[(0, "mass")],
                                                                      record_states=False)


def _sdof_speeds():
    Crossing(BeamBridge(**YY, modes=10, bottom_fibre=0.5), [_sdof()], SENSORS, dt=1e-3, duration=0.3).simulate(
        [[18.0], [22.0], [25.0]], names=[(0, "speed")])


def test_each_kernel_is_compiled_by_its_own_path_with_the_types_real_runs_pass(recorded, tmp_path):
    real = {
        "truck": [_truck_batch, lambda: _truck_accelerating_on_a_modal_file(tmp_path)],
        "general": [_others],
        "sdof-lanes": [_sdof_identification_batch, _sdof_scenario],
        "sdof": [_sdof_many_modes, _sdof_speeds],
        "newmark": [lambda: Crossing(BeamBridge(**YY, modes=10, bottom_fibre=0.5), [_sdof()], SENSORS, iso8608_road(64e-6, seed=1),
                                     dt=1e-3, duration=0.3, integrator="newmark").simulate(record_states=False)],
        "rk4": [lambda: Crossing(BeamBridge(**YY, modes=6, bottom_fibre=0.5), [_sdof()], SENSORS, dt=1e-3, duration=0.2,
                                 integrator="rk4").simulate(np.array([[5000.0], [6000.0]]), names=[(0, "mass")])],
    }
    assert set(real) == set(precompile.KERNELS)
    for name, info in precompile.KERNELS.items():
        warm = recorded.of(info.run)
        assert len(warm) == 1 and warm[0][0] is recorded.dispatchers[name], name
        types = warm[0][1]
        for run in real[name]:
            calls = recorded.of(run)
            assert calls, name
            for dispatcher, t in calls:
                assert dispatcher is recorded.dispatchers[name], name
                assert t == types, f"{name}: a real run passes other types than its compile run"


def test_the_kernels_are_distinct_and_the_defaults_are_the_exact_integrators():
    dispatchers = [info.dispatcher() for info in precompile.KERNELS.values()]
    assert len({id(d) for d in dispatchers}) == len(dispatchers)
    assert {precompile.KERNELS[k].integrator for k in precompile.DEFAULT} == {"exact"}
    assert {precompile.KERNELS[k].integrator for k in precompile.EXTRA} == {"newmark", "rk4"}
    assert precompile.names(None) == list(precompile.DEFAULT)
    assert precompile.names("rk4", every=True) == ["newmark", "rk4"]
    assert precompile.names(" sdof ,truck,sdof") == ["truck", "sdof"]


@pytest.mark.parametrize("spec, match", [("bogus", "'bogus' is not a kernel .allowed: truck, general"),
                                         ("sdof-lane", "did you mean 'sdof-lanes'"),
                                         (" , ", "names no kernel")])
def test_an_unknown_kernel_is_refused_by_name(spec, match):
    with pytest.raises(InputError, match=match):
        precompile.names(spec)


def test_compile_in_a_process_of_its_own_then_cached():
    """The SDOF's per-member kernel (the cheapest, ~15 s if not cached yet) compiled through a
    spawned process; afterwards this process sees it cached, and a second request only reports it."""
    seen = []
    out = precompile.compile_kernels(["sdof"], jobs=1, progress=seen.append)
    assert [o.name for o in out] == ["sdof"] and seen == out
    assert precompile.status(["sdof"]) == {"sdof": True}
    again = precompile.compile_kernels(["sdof"])
    assert again == [precompile.Compiled("sdof", False, 0.0)]
    one = precompile.compile_one("sdof")                # in this process: loaded or run, not compiled
    assert not one.compiled and one.seconds >= 0
    with pytest.raises(InputError, match="--jobs: -1"):
        precompile.compile_kernels(["sdof"], jobs=-1)


def test_the_command(monkeypatch):
    runner = CliRunner()
    res = runner.invoke(app, ["compile", "--kernels", "sdof"])
    assert res.exit_code == 0, res.output
    assert "sdof" in res.output and ("cached" in res.output or "compiled in" in res.output)
    res = runner.invoke(app, ["compile", "--check", "--kernels", "sdof"])
    assert res.exit_code == 0 and "compiled" in res.output and "not compiled" not in res.output
    monkeypatch.setattr(precompile, "status", lambda kernels: {k: k != "truck" for k in kernels})
    res = runner.invoke(app, ["compile", "--check"])
    assert res.exit_code == 1
    assert "truck       not compiled" in res.output and "run: vbident compile --kernels truck" in res.output
    res = runner.invoke(app, ["compile", "--kernels", "sdof,bogus"])
    assert res.exit_code == 2 and "'bogus' is not a kernel" in res.output
    res = runner.invoke(app, ["compile", "--jobs", "-2"])
    assert res.exit_code == 2 and "--jobs: -2 is not allowed" in res.output


def test_the_cache_folder_is_the_kernels_cache():
    folder = precompile.cache_folder()
    assert folder and folder == str(precompile.KERNELS["truck"].dispatcher()._cache._cache_path)
