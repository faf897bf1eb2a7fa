"""BLAS on one thread while identifying (vbident.threads): OpenBLAS's worker threads spin on the
cores after each call and slow down the numba kernel called next (docs/performance.md, "eighth
session"); identify and attach_posterior run with BLAS limited to one thread and give the
caller's limit back."""

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from vbident import BeamBridge, Crossing, Sensor, Vehicle
from vbident.identify import IdentificationProblem, Parameter, Settings, attach_posterior, identify
from vbident.identify.posterior import PosteriorSettings
from vbident.threads import single_threaded_blas


def blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


@pytest.fixture()
def two_blas_threads():
    """The caller's limit, 2, so that a limit of 1 inside is seen (a machine whose BLAS runs
    one thread by default would otherwise pass without the limit)."""
    if not blas_threads():
        pytest.fail("no BLAS library found by threadpoolctl: numpy's wheels ship OpenBLAS")
    with threadpool_limits(limits=2, user_api="blas"):
        assert set(blas_threads()) == {2}
        yield


def test_the_context_limits_blas_and_restores_it_also_on_error(two_blas_threads):
    with single_threaded_blas():
        assert set(blas_threads()) == {1}
    assert set(blas_threads()) == {2}
    with pytest.raises(RuntimeError), single_threaded_blas():
        raise RuntimeError("inside")
    assert set(blas_threads()) == {2}


def test_identification_simulates_with_blas_on_one_thread(two_blas_threads, monkeypatch):
    bridge = BeamBridge(length=20.0, youngs_modulus=3e10, second_moment=1.0, mass_per_length=5000.0, modes=4)
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1.0e6, "damping": 500.0}, speed=15.0)
    crossing = Crossing(bridge, [car], [Sensor("a", "acceleration", 10.0)], dt=2e-3)
    measured = crossing.simulate().responses[0]
    seen = []
    simulate = IdentificationProblem.simulate

    def spy(self, values):
        seen.append(tuple(blas_threads()))
        return simulate(self, values)

    monkeypatch.setattr(IdentificationProblem, "simulate", spy)
    params = [Parameter(0, "mass", 1000.0, 20000.0), Parameter(0, "stiffness", 2e5, 5e6)]
    res = identify(crossing, params, ["a"], measured,
                   Settings(optimizer="de", population=6, generations=2, stages=1, seed=1))
    assert seen and set(seen) == {(1,) * len(blas_threads())}
    assert set(blas_threads()) == {2}
    assert abs(res.value(0, "mass") / 5000.0 - 1) < 1e-3      # and it still identifies
    seen.clear()
    attach_posterior(res, PosteriorSettings(walkers=6, steps=10, burn=0, seed=1))
    assert seen and set(seen) == {(1,) * len(blas_threads())}
    assert set(blas_threads()) == {2}
