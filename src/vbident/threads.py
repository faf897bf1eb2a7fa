"""BLAS's threads kept off the cores the simulation kernels run on.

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
