"""BLAS's threads kept off the cores the simulation kernels run on, and the serial kernels' threads.

numba runs the exact kernel on every core (``numba.get_num_threads()``). OpenBLAS, which numpy
and scipy call for their linear algebra, keeps its worker threads spinning on the cores for a
while after each call returns, waiting for the next one. A numba kernel called right after a
BLAS call then shares its cores with those spinning threads: in a truck identification, where
scipy's ``least_squares`` takes an SVD of the Jacobian between two batches of simulations, the
Jacobian's batches took 2.2 ms per member instead of 0.9 (benchmarks/bench_identify.py, seed 2:
4.5 s against 3.0 s; docs/performance.md, "eighth session").

:func:`single_threaded_blas` runs a block (or, as a decorator, a function) with BLAS on one
thread: its calls are small (a residual Jacobian's SVD, a covariance), so one thread costs them
nothing and no worker is woken to spin. The caller's BLAS threads are restored afterwards.

:func:`over_members` runs a serial numba kernel (the SDOF's, ``vbident.integrate.SERIAL_SIZES``)
over a batch on as many threads as numba's parallel kernels use, each on a contiguous range of
members (:func:`member_ranges`).
"""

from __future__ import annotations

import functools
from contextlib import contextmanager


@contextmanager
def single_threaded_blas():
    """Run the block with the BLAS libraries loaded in the process limited to one thread
    (threadpoolctl); restored on exit, also on an exception."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


def with_single_threaded_blas(function):
    """Decorator: :func:`single_threaded_blas` around every call of ``function``."""

    @functools.wraps(function)
    def wrapped(*args, **kwargs):
        with single_threaded_blas():
            return function(*args, **kwargs)

    return wrapped


_POOL = None
_POOL_KEY = (0, 0)                                  # (process id, workers) of the pool


def _pool(workers: int):
    """The process's pool of at least ``workers`` threads; made again in a forked child (which
    does not inherit its parent's threads) and to grow."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    global _POOL, _POOL_KEY
    if _POOL is None or _POOL_KEY[0] != os.getpid() or _POOL_KEY[1] < workers:
        if _POOL is not None and _POOL_KEY[0] == os.getpid():
            _POOL.shutdown(wait=False)              # replaced by a larger one: its threads end
        _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="vbident-kernel")
        _POOL_KEY = (os.getpid(), workers)
    return _POOL


def member_ranges(n: int, parts: int) -> list[tuple[int, int]]:
    """``n`` batch members in at most ``parts`` contiguous ranges (lo, hi), none empty, whose
    sizes differ by at most one.

    >>> member_ranges(5, 2), member_ranges(1, 4), member_ranges(0, 2)
    ([(0, 2), (2, 5)], [(0, 1)], [])
    """
    parts = max(1, min(int(parts), int(n)))
    bounds = [n * i // parts for i in range(parts + 1)]
    return [(bounds[i], bounds[i + 1]) for i in range(parts) if bounds[i + 1] > bounds[i]]


def over_members(function, n: int, args: tuple, threads: int | None = None) -> None:
    """Run ``function(lo, hi, *args)`` over the members 0..n-1 of a batch in
    :func:`member_ranges` on ``threads`` threads (default ``numba.get_num_threads()``, which
    ``NUMBA_NUM_THREADS`` and ``numba.set_num_threads`` set, as for numba's parallel kernels):
    the first range on the calling thread, the others on the process's pool. ``function`` is a
    serial numba kernel that releases the GIL (``nogil=True``) and writes only its own members'
    rows of the outputs. A kernel not yet compiled or loaded in this process runs its first
    range alone first, so that one thread compiles it. Every range has finished when this
    returns; then the first range's exception, or the first other one, is raised."""
    from concurrent.futures import wait

    if threads is None:
        import numba

        threads = numba.get_num_threads()
    ranges = member_ranges(n, threads)
    if ranges and not getattr(function, "overloads", True):     # compiles (or loads) on this call
        function(*ranges[0], *args)
        ranges = ranges[1:]
    if len(ranges) <= 1:
        for lo, hi in ranges:
            function(lo, hi, *args)
        return
    futures = [_pool(len(ranges) - 1).submit(function, lo, hi, *args) for lo, hi in ranges[1:]]
    try:
        function(*ranges[0], *args)
    finally:
        wait(futures)
    for future in futures:
        future.result()
