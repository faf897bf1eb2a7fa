"""``vbident monitor``: identify every recorded crossing in a folder, on Dask, into SQLite.

The bridge scenario (TOML) gives the bridge, the sensors (their names are the event channels),
the simulation step, a template vehicle (``[[vehicles]][0]``: the model and the values of the
parameters that are not identified) and ``[identify]`` (channels, parameters, bounds, settings).
For each event the crossing is rebuilt with one template vehicle per vehicle the axle detector
saw, at its speed, lane and initial position; the event's channels are resampled onto the
simulation's time base; the ``[identify]`` parameters of every vehicle are identified; and the
Moses B-WIM gross weight is computed from the same displacement and strain channels.

Execution: a local Dask cluster of single-threaded worker processes (one per core) by default,
or an existing cluster (``scheduler``). Only the driver writes the store, one transaction per
event (``vbident.monitor.store``): killing a worker or the driver loses at most the events in
flight, which stay pending and are processed by the next run -- every event exactly once.
A bad event file is recorded as failed with its reason; it never stops the run.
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
    if built.spec.identify is None:
        raise VbidentError(f"{path}: identify: missing (the monitor needs an [identify] table)")
    return built


def process_event(event_path: str, scenario_path: str) -> dict:
    """Identify one event (runs in a worker). Returns a dict with ``status`` 'done' or 'failed'."""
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
    from vbident.monitor.bwim import bwim_gross_weight
    from vbident.monitor.events import read_event
    from vbident.simulate import Crossing
    from vbident.vehicles import Vehicle

    built = _scenario(scenario_path)
    spec = built.spec.identify
    event = read_event(event_path)
    if not event.vehicles:
        raise VbidentError(f"event {event_path!r}: vehicles: no vehicle was detected (speed and lane are needed)")
    template = built.vehicles[0]
    vehicles = []
    for i, info in enumerate(event.vehicles):
        if info.speed_mps is None or info.lane_y is None or info.x0 is None:
            raise VbidentError(f"event {event_path!r}: vehicles[{i}]: speed_mps, lane_y and x0 are needed")
        vehicles.append(Vehicle(template.model, template.params, speed=info.speed_mps, x0=info.x0,
                                y=info.lane_y, label=f"v{i}"))
    duration = float(event.time[-1])
    crossing = Crossing(built.bridge, vehicles, built.sensors, built.road, dt=built.spec.simulation.dt,
                        duration=duration)
    missing = [s for s in spec.sensors if s not in event.names]
    if missing:
        raise VbidentError(f"event {event_path!r}: channels: {missing} missing (the event has {list(event.names)})")
    rows = [event.names.index(s) for s in spec.sensors]
    measured = np.array([np.interp(crossing.time, event.time, event.data[r]) for r in rows])
    params = [Parameter(i, p.vehicle_name, p.lower, p.upper, p.initial, None, p.log)
              for i in range(len(vehicles)) for p in _template_params(spec)]
    result = identify(crossing, params, spec.sensors, measured, spec.settings())
    out_vehicles = []
    truth = event.truth or {}
    true_w = truth.get("gross_weight_N") or []
    kinds = {s.name: s.kind for s in built.sensors}
    static = [s for s in spec.sensors if kinds[s] in ("displacement", "strain")]
    for i, (v, info) in enumerate(zip(vehicles, event.vehicles)):
        bwim = None
        if len(vehicles) == 1 and static:
            spacings = info.axle_spacings_m
            if spacings is None:
                spacings = tuple(-np.diff(np.unique(v.wheel_offsets()[0])[::-1]))
            try:
                sel = [spec.sensors.index(s) for s in static]
                sens = [next(x for x in built.sensors if x.name == s) for s in static]
                bwim = bwim_gross_weight(built.bridge, sens, measured[sel], crossing.time, info.speed_mps,
                                         info.x0, list(spacings), info.lane_y).gross_weight_N
            except (ValueError, np.linalg.LinAlgError):
                bwim = None
        g = result.gross_weight[i]
        out_vehicles.append({"vehicle": i, "model": v.model, "speed_mps": info.speed_mps, "lane_y": info.lane_y,
                             "gross_weight_N": g["value_N"], "gross_weight_std_N": g["std_N"],
                             "bwim_gross_weight_N": bwim,
                             "true_gross_weight_N": true_w[i] if i < len(true_w) else None,
                             "road_class": truth.get("road_class"), "noise": truth.get("noise")})
    return {"status": "done", "bridge_id": event.bridge_id, "timestamp": event.timestamp.isoformat(),
            "objective": result.objective, "evaluations": result.evaluations,
            "elapsed_s": time.perf_counter() - t0, "vehicles": out_vehicles,
            "parameters": [{"vehicle": p.vehicle, "name": p.name, "value": p.value, "std": p.std}
                           for p in result.parameters]}


class _P:
    """An [identify] parameter as a template for every vehicle of an event."""

    def __init__(self, p):
        self.vehicle_name, self.lower, self.upper, self.initial, self.log = p.name, p.lower, p.upper, p.initial, p.log


def _template_params(spec):
    return [_P(p) for p in spec.parameters if p.vehicle == 0]


def monitor(events_dir: str | Path, scenario: str | Path, db: str | Path, *, scheduler: str | None = None,
            workers: int | None = None, progress: Callable[[int, int, str], None] | None = None) -> dict:
    """Process every pending event of ``events_dir``; returns counts of done / failed / pending."""
    from distributed import Client, LocalCluster, as_completed

    from vbident.monitor.events import list_events
    from vbident.monitor.store import Store

    scenario = str(Path(scenario).resolve())
    _scenario(scenario)                                         # bad scenario: fail before any work
    store = Store(db)
    try:
        store.register((p.stem, str(p.resolve())) for p in list_events(events_dir))
        todo = store.pending()
        if not todo:
            return {"done": store.count("done"), "failed": store.count("failed"), "pending": 0}
        cluster = None
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                   processes=True, dashboard_address=None)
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
