"""Work budgets: what a run would cost, estimated before any of it is allocated or started,
and refused when it would exceed the machine (docs/reliability.md, "Work budgets").

Every budget is a number of :class:`Limits`; a run that would exceed one raises
:class:`~vbident.errors.BudgetError` naming the key and its value, the estimate, the limit and
how to raise it. Each limit is read, in this order of precedence, from

1. the environment: ``VBIDENT_LIMIT_<KEY>`` (e.g. ``VBIDENT_LIMIT_MEMORY_GIB=64``),
2. the scenario's ``[limits]`` table (e.g. ``memory_gib = 64``),
3. the default below, derived from the machine where it depends on it.

``inf`` turns a limit off. The checks are arithmetic on the sizes (modes, samples, substeps,
wheels, batch members, mesh nodes, harmonics, an event's samples and rate) and cost
microseconds; they run where the work starts (:class:`vbident.simulate.Crossing` and its
``simulate``, :func:`vbident.road.iso8608_road`, the FE builders of :mod:`vbident.bridge.fe`,
the monitor's every event).

>>> lim = Limits(memory_gib=1.0)
>>> check_simulation(modes=10, samples=1001, wheels=1, dofs=1, sensors=1, limits=lim)
>>> check_simulation(modes=10**8, samples=1001, wheels=1, dofs=1, sensors=1, limits=lim)
Traceback (most recent call last):
...
vbident.errors.BudgetError: simulation: about 2.94 TiB of memory ...
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
from dataclasses import dataclass, fields
from pathlib import Path

from vbident.errors import BudgetError

ENV_PREFIX = "VBIDENT_LIMIT_"
"""A limit ``key`` is overridden by the environment variable ``VBIDENT_LIMIT_<KEY>``."""

DEFAULT_STEPS = 50_000_000
DEFAULT_MODES = 5_000
DEFAULT_FE_NODES = 10_000
DEFAULT_FE_SECONDS = 600.0
DEFAULT_ROAD_HARMONICS = 100_000
DEFAULT_EVENT_SECONDS = 600.0
MEMORY_SHARE = 0.5
"""The default memory limit is this share of the machine's memory (physical, or the control
group's limit when lower)."""


def machine_memory_bytes() -> int:
    """The memory this process may use: physical memory, or the cgroup (container) limit when
    that is lower; 8 GiB when neither can be read."""
    total = None
    with contextlib.suppress(AttributeError, ValueError, OSError):
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        with contextlib.suppress(OSError, ValueError):
            text = Path(path).read_text().strip()
            if text and text != "max":
                cap = int(text)
                if 0 < cap < (total or cap + 1):
                    total = cap
    return int(total) if total and total > 0 else 8 * 2**30


def default_memory_gib() -> float:
    """``MEMORY_SHARE`` of :func:`machine_memory_bytes`, in GiB."""
    return MEMORY_SHARE * machine_memory_bytes() / 2**30


@dataclass(frozen=True)
class Limits:
    """The limits of one run (see the module docstring for where each comes from).

    memory_gib : memory of one simulation batch's arrays (GiB; default half the machine's).
    steps : internal time steps of one simulation (output steps x substeps).
    modes : modes of a bridge (checked before its modes are computed).
    fe_nodes : deck nodes of a finite-element (slab or girder) mesh.
    fe_seconds : wall-clock time of one finite-element build (s); the build is stopped after it.
    road_harmonics : harmonics of an ISO 8608 road (each road sample sums them all).
    event_seconds : record length of one monitor event, samples / sample rate (s).
    """

    memory_gib: float = -1.0                 # -1: the machine's default, filled in __post_init__
    steps: float = DEFAULT_STEPS
    modes: float = DEFAULT_MODES
    fe_nodes: float = DEFAULT_FE_NODES
    fe_seconds: float = DEFAULT_FE_SECONDS
    road_harmonics: float = DEFAULT_ROAD_HARMONICS
    event_seconds: float = DEFAULT_EVENT_SECONDS

    def __post_init__(self) -> None:
        if self.memory_gib == -1.0:
            object.__setattr__(self, "memory_gib", default_memory_gib())
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or v <= 0:
                raise BudgetError(f"limits.{f.name}: {v!r} is not allowed (a number > 0; inf: no limit)")

    @property
    def memory_bytes(self) -> float:
        return self.memory_gib * 2**30


KEYS = tuple(f.name for f in fields(Limits))
"""The limit keys: the ``[limits]`` table's keys and, upper-cased after ``VBIDENT_LIMIT_``, the
environment variables'."""


def env_var(key: str) -> str:
    return ENV_PREFIX + key.upper()


def limits(table: dict | None = None) -> Limits:
    """The limits in force: the defaults, then ``table`` (a scenario's ``[limits]``: key ->
    value, None values ignored), then the ``VBIDENT_LIMIT_<KEY>`` environment variables."""
    values = {k: float(v) for k, v in (table or {}).items() if v is not None}
    unknown = sorted(set(values) - set(KEYS))
    if unknown:
        raise BudgetError(f"limits.{unknown[0]}: unknown limit (allowed: {', '.join(KEYS)})")
    for key in KEYS:
        text = os.environ.get(env_var(key))
        if text is None or not text.strip():
            continue
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if math.isnan(value) or value <= 0:
            raise BudgetError(f"environment variable {env_var(key)}: {text[:40]!r} is not allowed "
                              "(a number > 0; inf: no limit)")
        values[key] = value
    return Limits(**values)


_ACTIVE: contextvars.ContextVar[Limits | None] = contextvars.ContextVar("vbident_limits", default=None)


def current() -> Limits:
    """The limits of the enclosing :func:`using` block, else :func:`limits` ()."""
    active = _ACTIVE.get()
    return active if active is not None else limits()


@contextlib.contextmanager
def using(lim: Limits | dict | None):
    """Make ``lim`` (a :class:`Limits`, or a ``[limits]`` table for :func:`limits`) the limits
    of the work inside the block (a scenario's bridge and road builds)."""
    token = _ACTIVE.set(lim if isinstance(lim, Limits) else limits(lim))
    try:
        yield
    finally:
        _ACTIVE.reset(token)


# ---------------------------------------------------------------------------- messages
def _size(nbytes: float) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes / 2**10:.3g} KiB"


def _count(n: float) -> str:
    return f"{n:,.0f}" if n < 1e12 else f"{n:.3g}"


def _limit_text(key: str, value: float) -> str:
    return f"{value:.3g} GiB" if key == "memory_gib" else (f"{value:g} s" if key.endswith("seconds") else _count(value))


def _suggest(key: str, needed: float) -> str:
    """A round value above ``needed`` for the limit ``key``."""
    if not math.isfinite(needed) or needed <= 0:
        return "inf"
    exp = 10 ** math.floor(math.log10(needed))
    value = math.ceil(needed * 1.1 / exp) * exp
    return f"{value:g}" if value < 1e6 else f"{value:.2g}"


def refuse(what: str, estimate: str, key: str, lim: Limits, needed: float, advice: str) -> None:
    """Raise the one form of :class:`BudgetError`: ``<what>: <estimate>, more than the limit
    <key> = <limit>; <advice>, or raise the limit: [limits] <key> = <v> in the scenario, or
    VBIDENT_LIMIT_<KEY>=<v>``."""
    v = _suggest(key, needed)
    raise BudgetError(f"{what}: {estimate}, more than the limit {key} = {_limit_text(key, getattr(lim, key))}; "
                      f"{advice}, or raise the limit: [limits] {key} = {v} in the scenario, or the "
                      f"environment variable {env_var(key)}={v}")


# ---------------------------------------------------------------------------- simulation
def simulation_bytes(*, modes: int, samples: int, wheels: int, dofs: int, sensors: int, substeps: int = 1,
                     batch: int = 1, geometries: int = 1, rk4: bool = False, record_states: bool = True,
                     precompute: bool | None = None) -> dict:
    """Estimated peak bytes of one :meth:`Crossing.simulate` call, by part: ``geometry`` (the
    shapes and slopes under every wheel at every internal step, with their temporaries, and
    the wheels' positions, speeds and road), ``products`` (the exact kernel's precomputed
    contact products, when the batch is large enough for them), ``outputs`` (responses, contact
    forces, vehicle states) and ``members`` (per-member matrices and modal states)."""
    n_int = max(int(samples) - 1, 0) * int(substeps)
    t_geo = n_int * (2 if rk4 else 1) + 1
    points = float(geometries) * t_geo * wheels
    if precompute is None:
        precompute = batch >= 4 * geometries
    nv2 = (2 * dofs) ** 2
    return {
        "geometry": 8.0 * (points * modes * 4 + points * 8 + float(geometries) * t_geo * dofs + t_geo),
        "products": 8.0 * 3 * points * wheels if precompute else 0.0,
        "outputs": 8.0 * batch * samples * (sensors + wheels + (2 * dofs if record_states else 0)),
        "members": 8.0 * batch * (8 * modes + 10 * nv2 + 6 * wheels * (modes + dofs + wheels))
                   + 8.0 * (14 * modes + 3 * sensors * modes),
    }


def check_simulation(*, modes: int, samples: int, wheels: int, dofs: int, sensors: int, substeps: int = 1,
                     substeps_from: str = "", batch: int = 1, geometries: int = 1, rk4: bool = False,
                     record_states: bool = True, precompute: bool | None = None,
                     limits: Limits | None = None) -> None:
    """Refuse a simulation whose internal steps exceed ``steps`` or whose arrays
    (:func:`simulation_bytes`) exceed ``memory_gib``. ``substeps_from`` says where the substeps
    came from (for the message: given, or chosen by the integrator)."""
    lim = limits if limits is not None else current()
    steps = max(int(samples) - 1, 0) * int(substeps)
    sub = f" x substeps {_count(substeps)}{f' ({substeps_from})' if substeps_from else ''}" if substeps > 1 else ""
    if steps > lim.steps:
        refuse("simulation", f"{_count(steps)} internal time steps ({_count(samples - 1)} output steps{sub})",
               "steps", lim, steps,
               "use a larger dt, a shorter duration or fewer substeps"
               + ("; integrator = \"exact\" has no stability limit on the step" if rk4 else ""))
    parts = simulation_bytes(modes=modes, samples=samples, wheels=wheels, dofs=dofs, sensors=sensors,
                             substeps=substeps, batch=batch, geometries=geometries, rk4=rk4,
                             record_states=record_states, precompute=precompute)
    total = sum(parts.values())
    if total > lim.memory_bytes:
        biggest = max(parts, key=parts.get)
        refuse("simulation",
               f"about {_size(total)} of memory ({biggest} {_size(parts[biggest])}: bridge modes = {_count(modes)}, "
               f"{_count(samples)} time samples{sub}, {wheels} wheel(s), {geometries} distinct kinematics, "
               f"batch of {_count(batch)}, {sensors} sensor(s))", "memory_gib", lim, total / 2**30,
               "use fewer modes, a shorter duration, a larger dt, fewer substeps or a smaller batch")


# ---------------------------------------------------------------------------- bridge, road, FE, events
def check_modes(modes: int, limits: Limits | None = None) -> None:
    """Refuse a bridge of more than ``modes`` modes, before they are computed (a continuous
    beam finds each by a root search, about 5 ms a mode; every simulation array grows with them)."""
    lim = limits if limits is not None else current()
    if modes > lim.modes:
        refuse(f"bridge.modes = {_count(modes)}", "that many modes to compute and simulate", "modes", lim, modes,
               "use fewer modes (the paper's slab uses 50; modes above a few hundred Hz do not change "
               "displacement or strain)")


ROAD_EVALUATION_BYTES = 2**25
"""A harmonic road is evaluated in blocks of samples whose (samples x harmonics) work array
has at most this many bytes (:class:`vbident.road.HarmonicRoad`)."""


def road_block(harmonics: int) -> int:
    """Samples per block when a road of ``harmonics`` harmonics is evaluated (>= 1, <= 4096)."""
    return int(max(1, min(4096, ROAD_EVALUATION_BYTES // (8 * max(1, int(harmonics))))))


def check_road_harmonics(harmonics: int, limits: Limits | None = None) -> None:
    """Refuse an ISO 8608 road of more than ``road_harmonics`` harmonics (each sample of the
    road sums all of them; the default 1000 resolves the band to 0.004 cycle/m), or whose
    arrays would not fit ``memory_gib``."""
    lim = limits if limits is not None else current()
    if harmonics > lim.road_harmonics:
        refuse(f"harmonics = {_count(harmonics)}", "every road sample sums that many cosines "
               f"(about {_count(harmonics * 8000)} for a 20 m crossing's table)", "road_harmonics", lim,
               harmonics, "use fewer harmonics (the default 1000 is a 0.004 cycle/m band)")
    need = 8.0 * 8 * harmonics + ROAD_EVALUATION_BYTES * 2
    if need > lim.memory_bytes:
        refuse(f"harmonics = {_count(harmonics)}", f"about {_size(need)} of memory", "memory_gib", lim,
               need / 2**30, "use fewer harmonics")


def check_fe_nodes(kind: str, nodes: int, mesh, limits: Limits | None = None) -> None:
    """Refuse a finite-element deck of more than ``fe_nodes`` nodes (before OpenSees starts:
    the build's time grows faster than the node count, 1,617 nodes take 3.5 s and 6,305 take
    24 s for a slab, and large girder meshes crash OpenSees)."""
    lim = limits if limits is not None else current()
    if nodes > lim.fe_nodes:
        refuse(f"mesh = {list(mesh)}", f"a {kind} deck of {_count(nodes)} nodes", "fe_nodes", lim, nodes,
               "use a coarser mesh (the default slab is 48 x 32, 1,617 nodes, 3.5 s; 96 x 64, 6,305 nodes, 24 s)")


def check_event(samples: int, sample_rate_hz: float, dt: float, where: str, limits: Limits | None = None) -> None:
    """Refuse a monitor event whose record, ``samples`` at ``sample_rate_hz``, is longer than
    ``event_seconds`` (the identification simulates the whole record hundreds of times)."""
    lim = limits if limits is not None else current()
    seconds = (max(int(samples), 1) - 1) / float(sample_rate_hz)
    if seconds > lim.event_seconds:
        refuse(f"{where}: sample_rate_hz = {sample_rate_hz:g}",
               f"{_count(samples)} samples make a record of {seconds:,.4g} s ({_count(seconds / dt)} simulation "
               f"steps at dt = {dt:g} s, simulated for every candidate of the identification)",
               "event_seconds", lim, seconds, "cut the record to the crossing")


__all__ = ["Limits", "KEYS", "limits", "current", "using", "check_simulation", "simulation_bytes", "check_modes",
           "check_road_harmonics", "check_fe_nodes", "check_event", "road_block", "machine_memory_bytes",
           "refuse", "env_var"]
