"""Synthetic traffic for tests and demos: events (crossings) of a mix of trucks, weights,
speeds, lanes and noise levels, occasionally two vehicles on the bridge, simulated on the
bridge of a monitoring scenario and written in the event format. Every random choice comes
from ``numpy.random.default_rng(seed)``.

Road: by default every event rides the scenario's own ``[road]`` -- a bridge has one surface,
measured once (the paper's field test used a laser profiler), and the identification uses the
same profile. ``road_classes`` instead draws an unknown random profile of a random class for
each event: a robustness study of identification with the wrong (scenario) road, which B-WIM
does not need.
"""

from __future__ import annotations

from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Sequence

import numpy as np

from vbident.road import iso8608_road, roughness_of_class
from vbident.sensors import add_noise
from vbident.simulate import Crossing
from vbident.vehicles import Vehicle

SPRING_KEYS = ("k_susp_front", "k_susp_rear", "c_susp_front", "c_susp_rear", "k_tyre_front", "k_tyre_rear")


def draw_truck(model: str, rng: np.random.Generator, scale: float, spread: float) -> dict[str, float]:
    """Parameters of one truck of ``model``: the model's defaults with every mass
    (``VehicleModel.masses``) times ``scale``, and -- for ``spread`` > 0 -- the fleet's variety.
    Two- and three-axle 3D trucks: wheelbase times U(1 - spread, 1 + spread); tandem spacing
    1.2 m times U(1, 1 + spread); load position (``cg_shift``) U(-1, 1) * spread * wheelbase / 2;
    each suspension and tyre stiffness and damper times U(1 - 1.5 spread, 1 + 1.5 spread); pitch
    and roll inertia times scale * U(1 - spread, 1 + spread). Multi-axle planar trucks
    (``rigid_truck``, ``tractor_semitrailer``): every axle spacing times U(1 - spread,
    1 + spread) (the model's ``with_axle_spacings``), every per-axle spring and damper times
    U(1 - 1.5 spread, 1 + 1.5 spread), the pitch inertias times scale * U(1 - spread, 1 + spread).
    ``spread = 0`` gives the model's own truck scaled."""
    from vbident.vehicles import PER_AXLE

    veh = Vehicle(model, {}, speed=1.0)
    v, vmodel = veh.params, veh.definition
    params = {m: v[m] * scale for m in vmodel.masses}
    if spread <= 0:
        return params
    if vmodel.family is not None:
        spacings = veh.axle_spacings() * rng.uniform(1 - spread, 1 + spread, veh.axle_count - 1)
        params = {**vmodel.with_axle_spacings(v, list(spacings)), **params}     # the geometry, the masses scaled
        for k in v:
            if k.split("[")[0] in PER_AXLE[1:]:
                params[k] = v[k] * rng.uniform(1 - 1.5 * spread, 1 + 1.5 * spread)
            elif k.endswith("pitch_inertia"):
                params[k] = v[k] * scale * rng.uniform(1 - spread, 1 + spread)
        return params
    if "a_front" not in v or "roll_inertia" not in v:
        return params
    wheelbase = (v["a_front"] + v["a_rear"]) * rng.uniform(1 - spread, 1 + spread)
    ratio = wheelbase / (v["a_front"] + v["a_rear"])
    params.update(a_front=v["a_front"] * ratio, a_rear=v["a_rear"] * ratio,
                  cg_shift=rng.uniform(-1, 1) * spread * wheelbase / 2)
    if "tandem_spacing" in v:                               # a rear tandem (three_axle_3d)
        params["tandem_spacing"] = v["tandem_spacing"] * rng.uniform(1, 1 + spread)
    for k in SPRING_KEYS:
        params[k] = v[k] * rng.uniform(1 - 1.5 * spread, 1 + 1.5 * spread)
    for k in ("pitch_inertia", "roll_inertia"):
        params[k] = v[k] * scale * rng.uniform(1 - spread, 1 + spread)
    return params


def generate_traffic(folder: str | Path, built, n_events: int, *, seed: int, lanes: Sequence[float],
                     speeds: tuple[float, float] = (10.0, 30.0), weight_scale: tuple[float, float] = (0.6, 1.3),
                     road_classes: Sequence[str] | None = None, noise: tuple[float, float] = (0.02, 0.05),
                     two_vehicle_share: float = 0.1, models: Sequence[str] | None = None, spread: float = 0.2,
                     bridge_id: str = "bridge", start: datetime | None = None) -> list[Path]:
    """Write ``n_events`` synthetic events into ``folder``; returns their paths.

    ``built`` is a built scenario (its bridge, sensors and simulation step are used; the
    vehicles are drawn here, ``draw_truck``: masses times U(weight_scale), and with ``spread``
    the fleet's variety of wheelbase, load position, springs, dampers and inertias). The true
    gross weights, models, road class and noise level go into each event's
    ``truth``; the detected speed, lane, entry position and axle spacings into its vehicles.
    """
    from vbident.monitor.events import VehicleInfo, event_from_arrays, write_event

    rng = np.random.default_rng(seed)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    models = list(models or ("two_axle_3d", "three_axle_3d"))
    start = start or datetime(2026, 12, 14, 6, 0, tzinfo=timezone.utc)
    dt = built.dt
    names = [s.name for s in built.sensors]
    paths = []
    for k in range(n_events):
        n_veh = 2 if rng.random() < two_vehicle_share else 1
        vehicles, infos, weights, kinds = [], [], [], []
        rc = str(rng.choice(list(road_classes))) if road_classes else built.road_class
        for i in range(n_veh):
            model = str(rng.choice(models))
            params = draw_truck(model, rng, float(rng.uniform(*weight_scale)), spread)
            speed = float(rng.uniform(*speeds))
            lane = float(lanes[i % len(lanes)] if n_veh > 1 else rng.choice(list(lanes)))
            x0 = -float(rng.uniform(0.5, 3.0)) - 8.0 * i
            veh = Vehicle(model, params, speed=speed, x0=x0, y=lane, label=f"v{i}")
            vehicles.append(veh)
            spacings = tuple(float(d) for d in veh.axle_spacings())
            infos.append(VehicleInfo(speed_mps=speed, lane_y=lane, x0=x0, axle_spacings_m=spacings))
            weights.append(veh.gross_weight())
            kinds.append(model)
        level = float(rng.uniform(*noise))
        road_seed = int(rng.integers(0, 2**31))
        road = iso8608_road(roughness_of_class(rc), seed=road_seed) if road_classes else built.road
        cr = Crossing(built.bridge, vehicles, built.sensors, road, dt=dt, **built.integration())
        data = add_noise(cr.simulate(record_states=False).responses[0], level, seed=int(rng.integers(0, 2**31)))
        eid = f"{bridge_id}-{k:05d}"
        ev = event_from_arrays(eid, bridge_id, start + timedelta(minutes=3 * k), 1.0 / dt, names, data,
                               vehicles=tuple(infos), truth={"gross_weight_N": weights, "models": kinds,
                                                            "road_class": rc, "noise": level})
        paths.append(write_event(folder / f"{eid}.json", ev))
    return paths

