"""BLAS on one thread while identifying (vbident.threads): OpenBLAS's worker threads spin on the
cores after each call and slow down the numba kernel called next (docs/performance.md, "eighth
session"); identify and attach_posterior run with BLAS limited to one thread and give the
caller's limit back; the serial kernels run over a batch on threads (threads.over_members)."""

import numpy as np
import pytest
from numba import njit
from threadpoolctl import threadpool_info, threadpool_limits

from vbident import BeamBridge, Crossing, Sensor, Vehicle, integrate, integrate_lanes, threads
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


# ---- the serial kernels on threads (threads.over_members) ----


@njit(nogil=True)
def _count(lo, hi, out):
    for b in range(lo, hi):
        out[b] += 1.0


@pytest.mark.parametrize("n", [0, 1, 5, 200])
@pytest.mark.parametrize("workers", [1, 2, 3])
def test_every_member_runs_once_on_its_range(n, workers):
    out = np.zeros(n)
    threads.over_members(_count, n, (out,), threads=workers)
    np.testing.assert_array_equal(out, 1.0)
    ranges = threads.member_ranges(n, workers)
    assert sum(hi - lo for lo, hi in ranges) == n and len(ranges) == min(n, workers)
    assert all(a[1] == b[0] for a, b in zip(ranges, ranges[1:]))


def test_the_ranges_run_on_several_threads_and_the_first_error_is_raised():
    import threading

    seen = []

    def record(lo, hi, fail_at):
        seen.append((lo, threading.current_thread().name))
        if lo == fail_at:
            raise ValueError(f"range from {lo}")

    threads.over_members(record, 10, (-1,), threads=2)
    assert sorted(lo for lo, _ in seen) == [0, 5]
    assert len({name for _, name in seen}) == 2                 # the caller's thread and the pool's
    with pytest.raises(ValueError, match="range from 5"):       # a pool thread's error reaches the caller
        threads.over_members(record, 10, (5,), threads=2)


def test_a_kernel_that_compiles_runs_its_first_range_alone_first():
    order = []

    def kernel(lo, hi):
        order.append((lo, kernel.overloads.copy()))
        kernel.overloads["compiled"] = True               # as numba's dispatcher after its first call

    kernel.overloads = {}
    threads.over_members(kernel, 4, (), threads=2)
    assert order == [(0, {}), (2, {"compiled": True})]


def test_the_serial_sdof_kernels_give_the_same_numbers_on_one_and_two_threads(monkeypatch):
    """The SDOF's per-member kernel is serial (integrate.SERIAL_SIZES) and runs on
    threads.over_members, its lanes kernel and the truck's are parallel: the same bits on 1 and
    2 threads."""
    import numba

    assert integrate.exact_version(1, 1).parallel is False
    assert integrate.exact_version(7, 4).parallel is True
    assert integrate_lanes.lanes_version(1, 1).parallel is True
    bridge = BeamBridge(length=20.0, youngs_modulus=3e10, second_moment=1.0, mass_per_length=5000.0, modes=6)
    car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=20.0)
    crossing = Crossing(bridge, [car], [Sensor("a", "acceleration", 10.0), Sensor("d", "displacement", 7.0)],
                        dt=2e-3, duration=0.5)
    values = np.column_stack([np.linspace(3000, 9000, 37), np.linspace(5e5, 2e6, 37)])
    names = [(0, "mass"), (0, "stiffness")]
    calls = []
    over = threads.over_members
    monkeypatch.setattr(threads, "over_members", lambda f, n, a, threads=None: (calls.append(n), over(f, n, a, threads)))
    before = numba.get_num_threads()
    results = {}
    try:
        for lanes in (0, integrate_lanes.LANES):
            monkeypatch.setattr(integrate_lanes, "LANES", lanes)
            for t in (1, 2):
                numba.set_num_threads(min(t, numba.config.NUMBA_NUM_THREADS))
                results[lanes, t] = crossing.simulate(values, names=names).responses
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(results[0, 1], results[0, 2])
    np.testing.assert_array_equal(results[integrate_lanes.LANES, 1], results[integrate_lanes.LANES, 2])
    np.testing.assert_allclose(results[0, 1], results[integrate_lanes.LANES, 1], rtol=0, atol=1e-12 * np.abs(results[0, 1]).max())
    assert 37 in calls                                   # the per-member kernel over the 37 members
