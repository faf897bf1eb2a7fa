"""The simulation kernels compiled before their first use: ``vbident compile``.

numba compiles each kernel at its first call after an install and caches it on disk (next to
the installed source, or in ``NUMBA_CACHE_DIR``), per CPU model. That first call takes about
15 s for the SDOF's per-member kernel and 47-60 s for each parallel one (docs/performance.md).
:func:`compile_kernels` pays it ahead of time -- in a deployment script, a container build, on
each machine type of a Dask cluster -- in separate processes, several kernels at once, and
:func:`status` says which are cached. Each kernel is compiled by the call the simulator itself
makes, on a small crossing that takes that kernel's path (:data:`KERNELS`), so the cached code
has the argument types every later run passes (one signature per kernel: a test checks them
against real runs).

    >>> sorted(KERNELS) == sorted(DEFAULT + EXTRA)
    True
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Callable

from vbident.errors import InputError, did_you_mean, shown


@dataclass(frozen=True)
class KernelInfo:
    """One compiled simulation kernel: its name in ``vbident compile``, its integrator, which runs
    use it, how to get its numba dispatcher without compiling it, and a small crossing whose
    simulation calls it. ``seconds`` is the compile measured on the development machine (2
    cores, one at a time), for the order: the longest start first."""

    name: str
    integrator: str
    used_by: str
    dispatcher: Callable[[], object]
    run: Callable[[], None]
    seconds: float


def _beam(modes: int):
    from vbident.bridge.beam import BeamBridge

    return BeamBridge(length=25.0, youngs_modulus=2.87e9, second_moment=2.9, mass_per_length=2303.0,
                      modes=modes, damping_ratio=0.02, bottom_fibre=0.5)


def _simulate(vehicles, *, modes: int = 8, integrator: str = "exact", values=None, names=None) -> None:
    """One short simulation of ``vehicles`` on a 25 m beam with a displacement, an acceleration and
    a strain gauge at midspan (every kind of sensor row the kernels take)."""
    from vbident.sensors import Sensor
    from vbident.simulate import Crossing

    sensors = [Sensor("d", "displacement", 12.5), Sensor("a", "acceleration", 12.5), Sensor("e", "strain", 12.5)]
    crossing = Crossing(_beam(modes), vehicles, sensors, dt=1e-3, duration=0.2, integrator=integrator)
    crossing.simulate(values, names=names)


def _sdof(speed: float = 20.0, x0: float = 0.0):
    from vbident.vehicles import Vehicle

    return Vehicle("sdof", {"mass": 5000.0, "stiffness": 1.0e6, "damping": 500.0}, speed=speed, x0=x0)


def _run_sdof() -> None:
    # two speeds: two geometries of one member each, which no lanes chunk takes -- the per-member kernel
    _simulate([_sdof()], values=[[20.0], [21.0]], names=[(0, "speed")])


def _run_sdof_lanes() -> None:
    _simulate([_sdof()])                               # one geometry, 8 modes in the loop: the lanes


def _run_truck() -> None:
    from vbident.vehicles import Vehicle

    _simulate([Vehicle("two_axle_3d", {}, speed=15.0, y=1.0)])


def _run_general() -> None:
    _simulate([_sdof(), _sdof(x0=-3.0)])               # 2 DOFs, 2 wheels: not a fixed size


def _exact(nv: int, nc: int):
    def dispatcher():
        from vbident import integrate

        return integrate.exact_version(nv, nc).dispatcher
    return dispatcher


def _lanes():
    from vbident import integrate_lanes

    return integrate_lanes.lanes_version(1, 1).dispatcher


def _newmark():
    from vbident import integrate

    return integrate.newmark_kernel


def _rk4():
    from vbident import integrate

    return integrate.rk4_kernel


KERNELS: dict[str, KernelInfo] = {k.name: k for k in (
    KernelInfo("truck", "exact", "the paper's two-axle 3D truck", _exact(7, 4), _run_truck, 41.0),
    KernelInfo("general", "exact", "every other vehicle and several vehicles at once", _exact(0, 0), _run_general, 48.0),
    KernelInfo("sdof-lanes", "exact", "an SDOF on at most 32 dynamic modes (batches in vector lanes)", _lanes,
               _run_sdof_lanes, 37.0),
    KernelInfo("sdof", "exact", "an SDOF on more modes, or with its speed identified", _exact(1, 1), _run_sdof, 11.0),
    KernelInfo("newmark", "newmark", "integrator = \"newmark\"", _newmark, lambda: _simulate([_sdof()], integrator="newmark"),
               15.0),
    KernelInfo("rk4", "rk4", "integrator = \"rk4\"", _rk4, lambda: _simulate([_sdof()], integrator="rk4"), 25.0),
)}
"""Every simulation kernel, by name, in the order `vbident compile` lists them (each one's
``seconds``, measured one at a time on the development machine with benchmarks/bench_compile.py,
orders the compiles: the longest first)."""

DEFAULT = ("truck", "general", "sdof-lanes", "sdof")
"""What ``vbident compile`` compiles without ``--kernels``: the default (exact) integrator's kernels."""

EXTRA = ("newmark", "rk4")
"""The other integrators' kernels (``vbident compile --all``)."""


def names(spec: str | None, every: bool = False) -> list[str]:
    """The kernels a ``--kernels`` value names (comma-separated; None: :data:`DEFAULT`, with
    ``every`` also :data:`EXTRA`), in :data:`KERNELS`' order; an unknown name is an
    :class:`~vbident.errors.InputError` naming it and the allowed ones.

    >>> names("sdof, truck"), names(None, every=True)[-2:]
    (['truck', 'sdof'], ['newmark', 'rk4'])
    """
    if spec is None:
        chosen = set(DEFAULT) | (set(EXTRA) if every else set())
    else:
        chosen = {s.strip() for s in spec.split(",") if s.strip()}
        if not chosen:
            raise InputError(f"--kernels: {shown(spec)} names no kernel (allowed: {', '.join(KERNELS)})")
        for s in sorted(chosen):
            if s not in KERNELS:
                raise InputError(f"--kernels: {shown(s)} is not a kernel (allowed: {', '.join(KERNELS)})"
                                 f"{did_you_mean(s, KERNELS)}")
        if every:
            chosen |= set(EXTRA)
    return [k for k in KERNELS if k in chosen]


def for_vehicles(models, integrator: str = "exact") -> list[str]:
    """The kernels that crossings of these vehicle models (:class:`~vbident.vehicles.VehicleModel`)
    can run with ``integrator``, one vehicle or several at a time (several: the general kernel):
    what ``vbident monitor`` compiles before it starts its workers.

    >>> from vbident.vehicles import MODELS
    >>> for_vehicles([MODELS["two_axle_3d"]]), for_vehicles([MODELS["sdof"]], "rk4")
    (['truck', 'general'], ['rk4'])
    """
    from vbident import integrate

    if integrator != "exact":
        return [integrator]
    chosen = {"general"}
    for model in models:
        size = integrate.fixed_sizes(len(model.dofs), len(model.wheels))
        chosen |= {(7, 4): {"truck"}, (1, 1): {"sdof", "sdof-lanes"}}.get(size, {"general"})
    return [k for k in KERNELS if k in chosen]


def status(kernels) -> dict[str, bool]:
    """Whether each named kernel is compiled for this machine and the installed source
    (:func:`vbident.integrate.version_cached`: it ran in this process or numba's on-disk index
    holds it); nothing is compiled."""
    from vbident import integrate

    return {k: integrate.version_cached(KERNELS[k].dispatcher()) for k in kernels}


def cache_folder() -> str:
    """Where numba writes the kernels' cache on this install (the first kernel's locator: next
    to the installed source when that folder is writable, else ``NUMBA_CACHE_DIR`` or numba's
    per-user folder); "" if numba's internals changed."""
    try:
        return str(KERNELS["sdof"].dispatcher()._cache._cache_path)
    except Exception:                                   # numba internals changed: unknown
        return ""


@dataclass(frozen=True)
class Compiled:
    """One kernel's outcome: ``compiled`` False when it was in the cache already (loaded, not
    compiled), ``seconds`` the wall time of its process's call (import excluded)."""

    name: str
    compiled: bool
    seconds: float


def compile_one(name: str) -> Compiled:
    """Compile kernel ``name`` in this process (its small crossing's simulation; loaded instead
    if it is cached) and report how long the call took."""
    info = KERNELS[name]
    from vbident import integrate

    cached = integrate.version_cached(info.dispatcher())
    t0 = time.perf_counter()
    info.run()
    return Compiled(name, not cached, time.perf_counter() - t0)


def cores() -> int:
    """The cores this process may run on (its CPU affinity, which a container or ``taskset``
    limits; ``os.cpu_count()`` where that is not known)."""
    import os

    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:                              # not on Linux
        return os.cpu_count() or 1


def compile_kernels(kernels, jobs: int = 0, progress: Callable[[Compiled], None] | None = None,
                    starting: Callable[[list[str], int], None] | None = None) -> list[Compiled]:
    """Compile the named kernels that are not cached, each in a fresh process (``spawn``), ``jobs``
    at a time (0: one per core; each compile runs on one core), the longest first; ``starting``
    is called with the names to compile and the processes at once before (only when there are
    some), ``progress`` with each outcome as it ends. Kernels already cached are reported as such
    without a process. Returns the outcomes in :data:`KERNELS`' order. A process's error is raised here."""
    kernels = [k for k in KERNELS if k in set(kernels)]
    if jobs < 0:
        raise InputError(f"--jobs: {jobs} is not allowed (>= 0; 0: one per core)")
    done = {k: Compiled(k, False, 0.0) for k, cached in status(kernels).items() if cached}
    for k in done.values():
        if progress is not None:
            progress(k)
    todo = sorted((k for k in kernels if k not in done), key=lambda k: -KERNELS[k].seconds)
    if todo:
        workers = min(len(todo), jobs or cores())
        if starting is not None:
            starting(todo, workers)
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(compile_one, k) for k in todo]
            for future in as_completed(futures):
                outcome = future.result()
                done[outcome.name] = outcome
                if progress is not None:
                    progress(outcome)
    return [done[k] for k in kernels]
