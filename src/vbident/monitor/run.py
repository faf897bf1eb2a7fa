"""``vbident monitor``: identify every recorded crossing in a folder, on Dask, into SQLite.

The bridge scenario (TOML) gives the bridge, the sensors (their names are the event channels),
the simulation step, template vehicles (``[[vehicles]]``: a model and the values of the
parameters that are not identified; one per axle configuration) and ``[identify]`` (channels,
parameters of each template, bounds, settings). For each event the crossing is rebuilt with one
template vehicle per vehicle the axle detector saw -- the template with the detected number of
axles, given the detected axle spacings (``choose_template``) -- at its speed, lane and initial
position; the event's channels are resampled onto the
simulation's time base; the ``[identify]`` parameters of every vehicle are identified; and the
Moses B-WIM gross weight is computed from the same displacement and strain channels.

Execution: a local Dask cluster of single-threaded worker processes (one per core) by default,
or an existing cluster (``scheduler``). Only the driver writes the store, one transaction per
event (``vbident.monitor.store``): killing a worker or the driver loses at most the events in
flight, which stay pending and are processed by the next run -- every event exactly once.
A bad event file is recorded as failed with its reason; it never stops the run. So is an event
over the work budget (:mod:`vbident.budget`: its record longer than ``event_seconds``, or its
simulations over ``steps`` or ``memory_gib``), refused before any of its work starts.
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np

from vbident.errors import VbidentError


@functools.lru_cache(maxsize=4)
def _scenario(path: str):
    from vbident.scenario import load_scenario
    built = load_scenario(path)
    if built.identification is None:
        raise VbidentError(f"{path}: identify: missing (the monitor needs an [identify] table)")
    for k, t in enumerate(built.vehicles):
        mine = {p.name for p in built.identification.parameter_list() if p.vehicle == k}
        masses = list(t.definition.masses)
        if not mine & set(masses):
            raise VbidentError(f"{path}: identify.parameters: template vehicles[{k}] ({t.model}) identifies "
                               f"{sorted(mine) or 'nothing'} -- no mass, so every gross weight would be the "
                               f"template's own; identify at least one of {masses}")
    return built


def process_event(event_path: str, scenario_path: str) -> dict:
    """Identify one event (runs in a worker). Returns a dict with ``status`` 'done' or 'failed'.

    A done event's dict has ``objective``, ``evaluations`` (simulations), ``starts`` (the best
    objective of each start, in order), ``noise_objective`` (the records' own noise level,
    :meth:`~vbident.identify.IdentificationProblem.noise_objective`), ``elapsed_s``, and the
    ``vehicles`` and ``parameters`` that the store keeps."""
    import numba
    numba.set_num_threads(1)                                   # one worker process per core
    t0 = time.perf_counter()
    try:
        return _process(event_path, scenario_path, t0)
    except VbidentError as exc:
        return {"status": "failed", "error": str(exc)}
    except ValueError as exc:
        return {"status": "failed", "error": f"event {event_path!r}: {exc}"}


def _process(event_path: str, scenario_path: str, t0: float) -> dict:
    from vbident.identify import Parameter, identify
    from vbident.monitor.events import read_event
    from vbident.simulate import Crossing
    from vbident.vehicles import Vehicle

    from vbident import budget

    built = _scenario(scenario_path)
    ident = built.identification
    event = read_event(event_path)
    limits = built.limits                                # the scenario's budgets, for every event alike
    budget.check_event(event.data.shape[1], event.sample_rate_hz, built.dt, f"event {event_path!r}", limits)
    if not event.vehicles:
        raise VbidentError(f"event {event_path!r}: vehicles: no vehicle was detected (speed and lane are needed)")
    vehicles, templates = [], []
    for i, info in enumerate(event.vehicles):
        if info.speed_mps is None or info.lane_y is None or info.x0 is None:
            raise VbidentError(f"event {event_path!r}: vehicles[{i}]: speed_mps, lane_y and x0 are needed")
        k, params = choose_template(built.vehicles, info.axle_spacings_m, f"event {event_path!r}: vehicles[{i}]")
        templates.append(k)
        vehicles.append(Vehicle(built.vehicles[k].model, params, speed=info.speed_mps, x0=info.x0,
                                y=info.lane_y, label=f"v{i}"))
    duration = float(event.time[-1])
    crossing = Crossing(built.bridge, vehicles, built.sensors, built.road, dt=built.dt,
                        duration=duration, limits=limits, **built.integration())
    crossing.check_budget(ident.settings().population, record_states=False)   # a generation's batch
    missing = [s for s in ident.sensors if s not in event.names]
    if missing:
        raise VbidentError(f"event {event_path!r}: channels: {missing} missing (the event has {list(event.names)})")
    rows = [event.names.index(s) for s in ident.sensors]
    measured = np.array([np.interp(crossing.time, event.time, event.data[r]) for r in rows])
    kinds = {s.name: s.kind for s in built.sensors}
    static = [s for s in ident.sensors if kinds[s] in ("displacement", "strain")]
    bwim = bwim_cal = [None] * len(vehicles)
    if static:                                           # Moses B-WIM, every vehicle at once
        info_b = []
        for info, v in zip(event.vehicles, vehicles):
            spacings = info.axle_spacings_m if info.axle_spacings_m is not None else v.axle_spacings()
            info_b.append((info.speed_mps, info.x0, list(spacings), info.lane_y))
        sel = [ident.sensors.index(s) for s in static]
        sens = [next(x for x in built.sensors if x.name == s) for s in static]
        bwim = _bwim_or_none(built.bridge, sens, measured[sel], crossing.time, info_b)
        lines = built.influence_lines
        if lines is not None:                            # the calibrated lines' channels among the static ones
            have = [k for k, s in enumerate(static) if s in lines.sensors]
            if have:
                bwim_cal = _bwim_or_none(None, [sens[k] for k in have], measured[[sel[k] for k in have]],
                                         crossing.time, info_b, lines=lines)
    seed = [c if c is not None else m for c, m in zip(bwim_cal, bwim)]
    params = []
    wanted = ident.parameter_list()
    for i, k in enumerate(templates):
        for p in wanted:
            if p.vehicle == k:
                initial = p.initial
                if p.name == "body_mass" and seed[i] is not None:
                    initial = _body_mass_for(vehicles[i], seed[i], p)
                params.append(Parameter(i, p.name, p.lower, p.upper, initial, None, p.log))
    result = identify(crossing, params, ident.sensors, measured,
                      event_settings(ident.settings(), seeded=all(x is not None for x in seed),
                                     static=len(static) == len(ident.sensors),
                                     given=ident.keys_given))
    out_vehicles = []
    truth = event.truth or {}
    true_w = truth.get("gross_weight_N") or []
    for i, (v, info) in enumerate(zip(vehicles, event.vehicles)):
        g = result.gross_weight[i]
        out_vehicles.append({"vehicle": i, "model": v.model, "speed_mps": info.speed_mps, "lane_y": info.lane_y,
                             "gross_weight_N": g["value_N"], "gross_weight_std_N": g["std_N"],
                             "bwim_gross_weight_N": bwim[i], "bwim_calibrated_gross_weight_N": bwim_cal[i],
                             "true_gross_weight_N": true_w[i] if i < len(true_w) else None,
                             "road_class": truth.get("road_class"), "noise": truth.get("noise")})
    return {"status": "done", "bridge_id": event.bridge_id, "timestamp": event.timestamp.isoformat(),
            "objective": result.objective, "evaluations": result.evaluations,
            "starts": list(result.starts), "noise_objective": result.fit_state["problem"].noise_objective(),
            "elapsed_s": time.perf_counter() - t0, "vehicles": out_vehicles,
            "parameters": [{"vehicle": p.vehicle, "name": p.name, "value": p.value, "std": p.std}
                           for p in result.parameters]}


LOCAL_START = True
"""With a B-WIM seed for every vehicle, the first start is the polish of the seeded initial
values, without a global search (``Settings.local_start``)."""
NOISE_TARGET = 1.05
"""With displacement and strain channels only, every phase stops when the objective reaches
this multiple of the records' noise objective (``Settings.noise_target``; such records are
sampled finely enough for the third-difference estimate of their white noise)."""

POLISH_TOLERANCE = 1e-8
"""The polish of a monitored event stops when an accepted step lowers the objective by less than
this fraction of it (``Settings.polish_tolerance``; the library's default is round-off, 1e-14).
A record's objective sits at its noise level, n samples of it: a relative decrease of 1e-8 is a
parameter change of about sqrt(1e-8 n), under 1 % of a standard deviation for the benchmark's
~9,000 samples; the round-off tail it saves took a quarter of the polish's simulations, most of
them rejected steps (docs/monitor.md)."""


def event_settings(settings, *, seeded: bool, static: bool, given=frozenset()):
    """The scenario's ``[identify]`` settings as the monitor runs them for one event: with
    ``seeded`` (every vehicle has a B-WIM seed) ``local_start``, with ``static`` (only
    displacement and strain channels, no continuation) ``noise_target = NOISE_TARGET``, each
    unless the scenario sets that key itself (``given``: the keys its ``[identify]`` table
    sets). The further starts (``restarts``) search globally until one reaches the noise target
    (two starts agreeing above it do not end them: docs/identification.md). Every event's polish
    stops at ``polish_tolerance = POLISH_TOLERANCE`` unless the scenario sets it."""
    from dataclasses import replace
    over = {}
    if seeded and LOCAL_START and settings.polish and "local_start" not in given:
        over["local_start"] = True
    if (static and NOISE_TARGET and not settings.noise_target and not settings.continuation
            and "noise_target" not in given):
        over["noise_target"] = NOISE_TARGET
    if POLISH_TOLERANCE and "polish_tolerance" not in given:
        over["polish_tolerance"] = POLISH_TOLERANCE
    return replace(settings, **over) if over else settings


def _bwim_or_none(bridge, sensors, measured, time, vehicles, **kwargs) -> list:
    """B-WIM gross weights of the event's vehicles, or None each where the fit is refused (a
    baseline must not fail the event)."""
    from vbident.monitor.bwim import bwim_gross_weights
    try:
        return bwim_gross_weights(bridge, sensors, measured, time, vehicles, **kwargs)[0]
    except (ValueError, np.linalg.LinAlgError):
        return [None] * len(vehicles)


def _body_mass_for(vehicle, gross_weight_N: float, p) -> float:
    """The body mass that gives ``vehicle`` (a template) the gross weight ``gross_weight_N``,
    within the parameter's bounds: the B-WIM estimate seeds the search (the centre of its
    initial population) instead of the fixed ``initial``."""
    from vbident.vehicles import GRAVITY
    rest = vehicle.gross_weight() / GRAVITY - vehicle.params["body_mass"]
    return float(np.clip(gross_weight_N / GRAVITY - rest, p.lower, p.upper))


def axle_count(vehicle) -> int:
    """Number of axles (distinct longitudinal wheel positions) of a vehicle
    (:attr:`~vbident.vehicles.Vehicle.axle_count`)."""
    return vehicle.axle_count


def choose_template(templates, spacings, where: str) -> tuple[int, dict]:
    """The template for a detected vehicle, and its parameters with the detected geometry.

    ``templates`` are the scenario's ``[[vehicles]]``. With one template, every vehicle is fitted
    with it (the paper's simplification when the axle counts differ). With several, the first
    whose axle count equals the detected one (``len(spacings) + 1``) is taken; no match is an
    error naming the counts available; without axle spacings the first template is taken.
    When the axle counts agree the template's geometry is set from the detected spacings by the
    model's own rule (``VehicleModel.with_axle_spacings``, see docs/vehicles.md): two-axle
    models scale ``a_front + a_rear`` to the first spacing, ``three_axle_3d`` takes the tandem
    spacing from the second, the multi-axle planar models place every axle where detected.
    """
    counts = [axle_count(t) for t in templates]
    if spacings is None or len(templates) == 1:
        k = 0
    else:
        n = len(spacings) + 1
        if n not in counts:
            raise VbidentError(f"{where}: {n} axles detected but the scenario's templates have "
                               f"{', '.join(str(c) for c in counts)} axles (add a [[vehicles]] template with {n})")
        k = counts.index(n)
    t = templates[k]
    params = dict(t.params)
    if spacings is not None and len(spacings) + 1 == counts[k] and t.definition.with_axle_spacings is not None:
        s = [float(x) for x in spacings]
        if any(not np.isfinite(x) or x <= 0 for x in s):
            raise VbidentError(f"{where}: axle_spacings_m must be positive, got {list(spacings)}")
        params = t.definition.with_axle_spacings(params, s)
    return k, params


def longest_first(todo: list) -> list:
    """The pending ``(event_id, path)`` pairs, largest event file first (stable among equals).
    An event's cost grows with its record's length and its vehicles, and so does its file: the
    two-truck events, several times the cost of one truck, then start early instead of leaving
    one worker busy at the end of a run while the others idle. A file that cannot be read sorts
    last (its worker reports the error)."""
    def size(item) -> int:
        try:
            return os.path.getsize(item[1])
        except OSError:
            return -1
    return sorted(todo, key=size, reverse=True)


def local_cluster(workers: int):
    """The local Dask cluster of ``vbident monitor``: ``workers`` single-threaded worker
    processes, no dashboard, the workers' environment as :data:`~vbident.monitor.cluster.WORKER_ENVIRON`
    sets it (glibc's adaptive allocator kept)."""
    import dask
    from distributed import LocalCluster

    from vbident.monitor.cluster import worker_environ_config
    with dask.config.set(worker_environ_config()):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)


def _compile_kernels(built, jobs: int, compiling) -> None:
    """Compile the kernels the scenario's templates can run (:func:`vbident.precompile.for_vehicles`)
    that are not compiled yet, ``jobs`` at a time; ``compiling`` hears their names first."""
    from vbident import precompile

    needed = precompile.for_vehicles([t.definition for t in built.vehicles], built.integration()["integrator"])
    missing = [k for k, cached in precompile.status(needed).items() if not cached]
    if missing:
        if compiling is not None:
            compiling(missing)
        precompile.compile_kernels(missing, jobs)


def monitor(events_dir: str | Path, scenario: str | Path, db: str | Path, *, scheduler: str | None = None,
            workers: int | None = None, progress: Callable[[int, int, str], None] | None = None,
            compiling: Callable[[list[str]], None] | None = None) -> dict:
    """Process every pending event of ``events_dir``; returns counts of done / failed / pending.

    With a local cluster, the simulation kernels the scenario's templates need that are not
    compiled yet (the first run after an install) are compiled first, several at once in
    processes of their own (:func:`vbident.precompile.compile_kernels`), instead of by every
    worker at its first event; ``compiling`` is called with their names before. Workers of a
    separate scheduler (``scheduler``) compile on their own machines: run ``vbident compile``
    there once (docs/monitor.md)."""
    from distributed import Client, as_completed

    from vbident.monitor.events import list_events
    from vbident.monitor.store import Store

    scenario = str(Path(scenario).resolve())
    built = _scenario(scenario)                                 # bad scenario: fail before any work
    store = Store(db)
    try:
        store.register((p.stem, str(p.resolve())) for p in list_events(events_dir))
        todo = longest_first(store.pending())
        if not todo:
            return {"done": store.count("done"), "failed": store.count("failed"), "pending": 0}
        cluster = None
        if scheduler is None:
            n_workers = workers or os.cpu_count() or 1
            _compile_kernels(built, n_workers, compiling)
            cluster = local_cluster(n_workers)
        client = Client(cluster if cluster is not None else scheduler)
        try:
            futures = {client.submit(process_event, path, scenario, pure=False, key=f"event-{eid}"): eid
                       for eid, path in todo}
            n = 0
            for fut in as_completed(futures):
                eid = futures[fut]
                try:
                    out = fut.result()
                except Exception as exc:                        # a worker died or raised: record it
                    out = {"status": "failed", "error": f"worker error: {type(exc).__name__}: {exc}"}
                if out["status"] == "done":
                    store.record_success(eid, bridge_id=out["bridge_id"], timestamp=out["timestamp"],
                                         objective=out["objective"], evaluations=out["evaluations"],
                                         elapsed_s=out["elapsed_s"], vehicles=out["vehicles"],
                                         parameters=out["parameters"])
                else:
                    store.record_failure(eid, out["error"])
                n += 1
                if progress is not None:
                    progress(n, len(todo), eid)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return {"done": store.count("done"), "failed": store.count("failed"), "pending": len(store.pending())}
    finally:
        store.close()
