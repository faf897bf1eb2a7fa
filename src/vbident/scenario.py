"""Scenario files (TOML): validation with pydantic, errors that name the key, and the objects
they describe. The reference of every key is ``docs/scenario.md``.

>>> from vbident.scenario import load_scenario
>>> built = load_scenario("examples/yang_yau.toml")      # doctest: +SKIP
>>> result = built.crossing().simulate()                  # doctest: +SKIP

Every problem -- invalid TOML, a wrong type, a missing or unknown key (with a did-you-mean), a
value out of range, a sensor or route off the deck, a file that cannot be read -- raises
:class:`~vbident.errors.ScenarioError` with one line per problem of the form
``<file>: <key>: <what is wrong> (got <value>)``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import (BaseModel, ConfigDict, Field, ValidationError, field_validator,
                      model_validator)

from vbident import budget
from vbident.bridge import BeamBridge, ContinuousBeamBridge, read_modal_npz
from vbident.errors import DataFileError, ScenarioError, did_you_mean, joined_problems, shown, shown_path
from vbident.errors import shown as _shown          # VehicleSpec has a local name 'shown'
from vbident.road import (ISO_N0, ProfileRoad, RoadFeature, SmoothRoad, iso8608_road, roughness_of_class,
                          with_features)
from vbident.sensors import Sensor
from vbident.interaction import Motion
from vbident.simulate import QUASI_STATIC_ABOVE, Crossing, time_to_leave
from vbident.vehicles import (FAMILIES, KINEMATIC_PARAMETERS, MODEL_NAMES, Vehicle, resolve_model,
                              speed_profile_problem)

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
PosInt = Annotated[int, Field(ge=1)]


class _Section(BaseModel):
    """A scenario table: unknown keys are errors with a did-you-mean suggestion."""

    # strict: a TOML string "25" or a boolean is not a number, 3.0 is not an integer
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, strict=True)

    @model_validator(mode="before")
    @classmethod
    def _unknown_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            allowed = {f.alias or n for n, f in cls.model_fields.items()}
            for key in data:
                if key not in allowed:
                    raise ValueError(f"unknown key {shown(key)}{did_you_mean(str(key), allowed)} "
                                     f"(allowed: {', '.join(sorted(allowed))})")
        return data


# ---------------------------------------------------------------------------- bridge
class _Damped(_Section):
    """The damping keys of every bridge kind: ``damping = "modal"`` (default: ``damping_ratio``
    is one value for every mode or one per mode) or ``"rayleigh"`` (``C = alpha M + beta K``
    with ``damping_ratio`` -- one value, or one per mode -- on the two ``rayleigh_modes``)."""

    damping: Literal["modal", "rayleigh"] = "modal"
    rayleigh_modes: Annotated[list[PosInt], Field(min_length=2, max_length=2)] | None = None

    @model_validator(mode="after")
    def _rayleigh_keys(self):
        z = getattr(self, "damping_ratio", None)
        if self.damping == "modal" and self.rayleigh_modes is not None:
            raise ValueError("@rayleigh_modes: goes with damping = \"rayleigh\" (damping = \"modal\" takes "
                             "damping_ratio per mode)")
        if self.damping == "rayleigh":
            if z is None:
                raise ValueError("@damping_ratio: missing (damping = \"rayleigh\" needs the ratio on the two "
                                 "rayleigh_modes)")
            if isinstance(z, list) and len(z) != 2:
                raise ValueError(f"@damping_ratio: with damping = \"rayleigh\" give one value or two (one per "
                                 f"rayleigh_modes), got {len(z)}")
            modes = self.rayleigh_modes or [1, 2]
            if modes[0] == modes[1]:
                raise ValueError(f"@rayleigh_modes: two different modes are needed, got {modes}")
        return self

    def rayleigh(self, bridge):
        """The bridge with this table's damping applied when it is Rayleigh (else unchanged)."""
        if self.damping != "rayleigh":
            return bridge
        from vbident.bridge.modal import omega_of, rayleigh_damping
        z = self.damping_ratio
        zeta, _, _ = rayleigh_damping(omega_of(bridge), tuple(z) if isinstance(z, list) else z,
                                      tuple(self.rayleigh_modes or (1, 2)))
        if hasattr(bridge, "with_damping"):
            return bridge.with_damping(zeta)
        return dataclasses.replace(bridge, damping_ratio=tuple(float(x) for x in zeta))


SpringValue = Annotated[float, Field(ge=0, allow_inf_nan=True)]   # inf: rigid (or clamped)


MAX_SPAN = 1e5
"""Longest span of a continuous beam (m)."""
MAX_SPAN_RATIO = 1e4
"""Longest over shortest span of a continuous beam."""
MAX_SPRING_RATIO = 1e15
"""A finite vertical support spring may be at most this many EI/L^3 (L the shortest span): the
root search of the modes slows without bound above (1e30 N/m on the example took minutes); a
stiffer support is rigid, ``inf``."""


class BeamSpec(_Damped):
    """``kind = "beam"``: a uniform Euler-Bernoulli beam; ``length`` for one simply supported
    span (closed-form modes), or ``spans`` for a beam continuous over several (exact modes),
    optionally on vertical and rotational support springs."""

    kind: Literal["beam"]
    length: PosFloat | None = None
    spans: Annotated[list[PosFloat], Field(min_length=1)] | None = None
    youngs_modulus: PosFloat
    second_moment: PosFloat
    mass_per_length: PosFloat
    bottom_fibre: PosFloat | None = None
    damping_ratio: NonNegFloat | list[NonNegFloat] = 0.0
    modes: PosInt = 10
    support_stiffness: SpringValue | list[SpringValue] | None = None
    support_rotational_stiffness: SpringValue | list[SpringValue] | None = None

    @model_validator(mode="after")
    def _damping_per_mode(self):
        if self.length is None and self.spans is None:
            raise ValueError("@length: missing (a beam needs 'length', m: one simply supported span, or 'spans', "
                             "m, a list: a beam continuous over them, pinned at every support)")
        if self.length is not None and self.spans is not None:
            raise ValueError("@spans: give either 'length' (one simply supported span) or 'spans' (a continuous "
                             "beam), not both")
        n_supports = len(self.spans or [0.0]) + 1
        if self.spans is not None and (max(self.spans) > MAX_SPAN or max(self.spans) > MAX_SPAN_RATIO * min(self.spans)):
            raise ValueError(f"@spans: {_shown(self.spans)} (allowed: spans of at most {MAX_SPAN:g} m, the shortest at "
                             f"least 1/{MAX_SPAN_RATIO:g} of the longest; the modes' root search needs them)")
        v = self.support_stiffness
        with np.errstate(all="ignore"):                # float64: no OverflowError, 0 or inf at the extremes
            shortest = np.float64(min(self.spans or [self.length or 1.0]))
            stiff = float(MAX_SPRING_RATIO * np.float64(self.youngs_modulus) * self.second_moment / shortest**3)
        for x in (v if isinstance(v, list) else [v]):
            if x is not None and math.isfinite(x) and x > stiff:
                raise ValueError(f"@support_stiffness: {x!r} N/m is more than {MAX_SPRING_RATIO:g} EI/L^3 = {stiff:.3g} "
                                 "N/m (L the shortest span): a support that stiff is rigid -- give inf")
        for key in ("support_stiffness", "support_rotational_stiffness"):
            v = getattr(self, key)
            if isinstance(v, list) and len(v) != n_supports:
                raise ValueError(f"@{key}: {len(v)} values, but there are {n_supports} supports "
                                 "(one value for all, or one per support from x = 0)")
            for x in (v if isinstance(v, list) else [v]):
                if x is not None and math.isnan(x):
                    raise ValueError(f"@{key}: must be a number >= 0 (inf: rigid), got nan")
        if self.damping == "modal" and isinstance(self.damping_ratio, list) and len(self.damping_ratio) != self.modes:
            raise ValueError(f"@damping_ratio: {len(self.damping_ratio)} values but modes = {self.modes}")
        return self

    @property
    def continuous(self) -> bool:
        """True when the modes come from :class:`ContinuousBeamBridge` (several spans, or springs)."""
        return (self.spans is not None or self.support_stiffness is not None
                or self.support_rotational_stiffness is not None)


class ModalSpec(_Damped):
    kind: Literal["modal"]
    file: str
    modes: PosInt | None = None
    damping_ratio: NonNegFloat | list[NonNegFloat] | None = None
    bottom_fibre: PosFloat | None = None


Mesh = Annotated[list[Annotated[int, Field(ge=1)]], Field(min_length=2, max_length=2)]


class SlabSpec(_Damped):
    """The paper's slab bridge, built with OpenSees; keys left out take the defaults of
    vbident.bridge.fe.SlabModel (the paper's slab)."""

    kind: Literal["slab"]
    length: PosFloat | None = None
    width: PosFloat | None = None
    thickness: PosFloat | None = None
    youngs_modulus: PosFloat | None = None
    density: PosFloat | None = None
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] | None = None
    damping_ratio: NonNegFloat | None = None
    modes: PosInt | None = None
    mesh: Mesh | None = None


class GirderSpec(_Damped):
    """A girder-deck bridge built with OpenSees; keys left out take the defaults of
    vbident.bridge.fe.GirderModel (the Cypress Bayou span, strain-updated materials)."""

    kind: Literal["girder"]
    span: PosFloat | None = None
    girders: Annotated[int, Field(ge=2)] | None = None
    girder_spacing: PosFloat | None = None
    overhang: NonNegFloat | None = None
    deck_thickness: PosFloat | None = None
    haunch: NonNegFloat | None = None
    deck_modulus: PosFloat | None = None
    girder_modulus: PosFloat | None = None
    diaphragm_modulus: PosFloat | None = None
    deck_density: PosFloat | None = None
    girder_density: PosFloat | None = None
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] | None = None
    bearing_modulus: PosFloat | None = None
    bearing_area: PosFloat | None = None
    bearing_thickness: PosFloat | None = None
    bearing_shear_modulus: PosFloat | None = None
    girder_depth: PosFloat | None = None
    girder_area: PosFloat | None = None
    girder_inertia: PosFloat | None = None
    girder_centroid: PosFloat | None = None
    girder_lateral_inertia: PosFloat | None = None
    girder_torsion: PosFloat | None = None
    diaphragm_width: PosFloat | None = None
    diaphragm_depth: PosFloat | None = None
    damping_ratio: NonNegFloat | None = None
    modes: PosInt | None = None
    mesh: Mesh | None = None


BridgeSpec = Annotated[Union[BeamSpec, ModalSpec, SlabSpec, GirderSpec], Field(discriminator="kind")]


# ---------------------------------------------------------------------------- vehicles
class VehicleSpec(BaseModel):
    """``[[vehicles]]``: ``model`` plus that model's parameters, and the kinematics."""

    model_config = ConfigDict(extra="allow", frozen=True, strict=True)

    model: str
    speed: PosFloat | None = None
    x0: FiniteFloat = 0.0
    y: FiniteFloat = 0.0
    label: str | None = None
    acceleration: FiniteFloat = 0.0
    speed_profile: str | None = None

    @field_validator("label")
    @classmethod
    def _usable_label(cls, v: str | None) -> str | None:
        # a label reaches CSV headers (force_<label>.<wheel>), reports and plots
        if v is not None and (len(v) > 100 or not v.isprintable() or any(ch in v for ch in ',"')):
            raise ValueError(f"{v[:60]!r} is not a usable label (at most 100 printable characters, "
                             "no commas or quotes: it names columns of the output files)")
        return v

    @model_validator(mode="after")
    def _speed_or_profile(self):
        if (self.speed is None) == (self.speed_profile is None):
            raise ValueError("give exactly one of 'speed' (m/s, with optional 'acceleration') and "
                             "'speed_profile' (a CSV file with header time,speed)")
        if self.speed_profile is not None and self.acceleration != 0.0:
            raise ValueError("'acceleration' goes with 'speed'; a speed_profile already sets the speed")
        return self

    @model_validator(mode="before")
    @classmethod
    def _check_model_and_parameters(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        model = data.get("model")
        if model is None:
            return data                      # pydantic reports the missing key
        if not isinstance(model, str) or model not in MODEL_NAMES:
            raise ValueError(f"model: {_shown(model)} is not a vehicle model{did_you_mean(str(model)[:100], MODEL_NAMES)} "
                             f"(allowed: {', '.join(MODEL_NAMES)})")
        common = {"model", "label", "speed_profile"} | set(KINEMATIC_PARAMETERS)
        given = {k: v for k, v in data.items() if k not in common}
        family = FAMILIES.get(model)
        errors = []
        if family is not None:
            for key, value in given.items():       # per-axle lists: numbers only, then the layout
                if isinstance(value, list) and key in family.arrays:
                    bad = [x for x in value if isinstance(x, bool) or not isinstance(x, (int, float))]
                    if bad:
                        errors.append(f"{key}: must be a list of numbers (one per axle, front first), got {_shown(value)}")
            if errors:
                raise ValueError("; ".join(errors))
        vmodel, flat = resolve_model(model, given)
        shown = list(family.scalars) + list(family.arrays) if family is not None else list(vmodel.parameters)
        allowed = set(vmodel.parameters)
        for key, value in flat.items():
            if key not in allowed:
                errors.append(f"unknown key {_shown(key)}{did_you_mean(str(key), set(shown) | common)} "
                              f"(a {model!r} vehicle takes: {', '.join(shown + sorted(common))})")
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                errors.append(f"{key}: must be a number, got {_shown(value)}")
        if not errors:
            # the given values and the defaults (the geometry rules run only when nothing is missing)
            known = {k: float(flat[k]) if k in flat else d for k, d in vmodel.parameters.items()
                     if k in flat or d is not None}
            errors.extend(vmodel.problems(known))
            missing = dict.fromkeys(k.split("[")[0] for k in vmodel.parameters if k not in known)
            axles = len(vmodel.wheels)
            errors.extend(f"{key}: missing (a {model!r} vehicle needs {key!r}"
                          + (f", one value per axle: {axles})" if family is not None and key in family.arrays else ")")
                          for key in missing)
        if errors:
            raise ValueError("; ".join(errors[:10]) + (f"; ... and {len(errors) - 10} more" if len(errors) > 10 else ""))
        return data

    @property
    def parameters(self) -> dict[str, float]:
        """The vehicle's parameters, per-axle lists flattened to ``name[i]`` keys (1-based)."""
        return {k: float(v) for k, v in resolve_model(self.model, dict(self.model_extra or {}))[1].items()}


# ---------------------------------------------------------------------------- road
class FeatureSpec(_Section):
    """``[[road.features]]``: a deterministic ramp, step (joint) or bump added to the road."""

    kind: Literal["ramp", "step", "bump"]
    x: FiniteFloat
    height: FiniteFloat
    length: PosFloat


class _RoadSection(_Section):
    features: list[FeatureSpec] = []


class SmoothSpec(_RoadSection):
    kind: Literal["smooth"]


class IsoSpec(_RoadSection):
    kind: Literal["iso8608"]
    road_class: str | None = Field(default=None, alias="class")
    roughness: PosFloat | None = None
    n0: PosFloat = ISO_N0
    n_min: PosFloat = 0.01
    n_max: PosFloat = 4.0
    harmonics: PosInt = 1000
    seed: Annotated[int, Field(ge=0)]

    @field_validator("road_class")
    @classmethod
    def _known_class(cls, v: str | None) -> str | None:
        if v is not None:
            roughness_of_class(v)                    # raises ValueError naming the allowed values
        return v

    @model_validator(mode="after")
    def _one_of(self):
        if (self.road_class is None) == (self.roughness is None):
            given = (f"class = {self.road_class!r} and roughness = {self.roughness!r}"
                     if self.road_class is not None else "neither")
            raise ValueError("give exactly one of 'class' (A..H, or good/average/poor...) and "
                             f"'roughness' (Gd(n0) in m^3); got {given}")
        if not self.n_min < self.n_max:
            raise ValueError(f"n_min = {self.n_min} must be < n_max = {self.n_max}")
        return self


class ProfileSpec(_RoadSection):
    kind: Literal["profile"]
    file: str


RoadSpec = Annotated[Union[SmoothSpec, IsoSpec, ProfileSpec], Field(discriminator="kind")]


# ---------------------------------------------------------------------------- sensors etc.
class SensorSpec(_Section):
    name: str
    kind: Literal["displacement", "acceleration", "strain"]
    x: FiniteFloat
    y: FiniteFloat = 0.0
    gain: PosFloat = 1.0

    @field_validator("name")
    @classmethod
    def _column_name(cls, v: str) -> str:
        if (not v or v != v.strip() or any(ch in v for ch in ',"\n\r') or v == "time"
                or len(v) > 100 or not v.isprintable()):
            raise ValueError(f"{v[:60]!r} is not a usable column name (non-empty, at most 100 "
                             "printable characters, no commas, quotes or surrounding spaces, not 'time')")
        return v


class SimulationSpec(_Section):
    dt: PosFloat
    duration: PosFloat | None = None
    integrator: Literal["exact", "newmark", "rk4"] = "exact"
    substeps: PosInt | None = None
    quasi_static_above: Annotated[float, Field(gt=0, allow_inf_nan=True)] = QUASI_STATIC_ABOVE  # inf: none


class IdentifyParameterSpec(_Section):
    vehicle: Annotated[int, Field(ge=0)]
    name: str
    lower: FiniteFloat
    upper: FiniteFloat
    initial: FiniteFloat | None = None
    true: FiniteFloat | None = None
    log: bool | None = None

    @model_validator(mode="after")
    def _bounds(self):
        if not self.lower < self.upper:
            raise ValueError(f"lower = {self.lower} must be < upper = {self.upper}")
        if self.initial is not None and not self.lower <= self.initial <= self.upper:
            raise ValueError(f"initial = {self.initial} is outside [lower, upper] = [{self.lower}, {self.upper}]")
        return self


class IdentifySpec(_Section):
    """``[identify]``; settings left out take the defaults of vbident.identify.Settings."""

    sensors: list[str] = Field(min_length=1)
    optimizer: Literal["ga", "de"] | None = None
    seed: Annotated[int, Field(ge=0)] | None = None
    population: Annotated[int, Field(ge=4)] | None = None
    generations: PosInt | None = None
    stages: PosInt | None = None
    stage_tolerance: NonNegFloat | None = None
    target: NonNegFloat | None = None
    polish: bool | None = None
    polish_iterations: PosInt | None = None
    polish_tolerance: Annotated[float, Field(gt=0, lt=1)] | None = None
    polish_stall: Annotated[int, Field(ge=0)] | None = None
    initial_spread: Annotated[float, Field(gt=0, allow_inf_nan=True)] | None = None   # inf: Latin hypercube
    restarts: PosInt | None = None
    restart_tolerance: NonNegFloat | None = None
    local_start: bool | None = None
    noise_target: NonNegFloat | None = None
    continuation: list[PosFloat] | None = None
    lowpass: PosFloat | None = None
    posterior: bool = False
    posterior_steps: Annotated[int, Field(ge=10)] | None = None
    posterior_walkers: Annotated[int, Field(ge=4)] | None = None
    posterior_burn: Annotated[int, Field(ge=0)] | None = None
    parameters: list[IdentifyParameterSpec] = Field(min_length=1)

    _POSTERIOR_KEYS = ("posterior", "posterior_steps", "posterior_walkers", "posterior_burn")

    def settings(self, **overrides):
        from vbident.identify import Settings
        given = self.model_dump(exclude={"sensors", "parameters", *self._POSTERIOR_KEYS}, exclude_none=True)
        given.update({k: v for k, v in overrides.items() if v is not None})
        return Settings(**given)

    def posterior_settings(self, enabled: bool | None = None, seed: int | None = None):
        """PosteriorSettings when the posterior is asked for (``posterior = true`` or the
        command line's ``--posterior``), else None."""
        from vbident.identify import PosteriorSettings
        if not (self.posterior if enabled is None else enabled):
            return None
        given = {k: getattr(self, f"posterior_{k}") for k in ("steps", "walkers", "burn")
                 if getattr(self, f"posterior_{k}") is not None}
        return PosteriorSettings(seed=seed if seed is not None else (self.seed or 1), **given)

    def parameter_list(self):
        from vbident.identify import Parameter
        return [Parameter(p.vehicle, p.name, p.lower, p.upper, p.initial, p.true, p.log) for p in self.parameters]


class CalibrateRunSpec(_Section):
    """``[[calibrate.runs]]``: one crossing of the calibration vehicle(s)."""

    measured: str
    speed: PosFloat
    x0: FiniteFloat | None = None
    y: FiniteFloat | None = None
    duration: PosFloat | None = None


class CalibrateSpec(_Section):
    """``[calibrate]``: what to update and the runs (vbident.calibrate)."""

    update: list[str] = []
    update_modes: PosInt | None = None
    prior_std: PosFloat = 0.3
    gain_prior_std: PosFloat = 0.05
    sensors: list[str] | None = None
    max_iterations: PosInt = 100
    road: bool = False
    road_class: str | None = None
    road_spacing: PosFloat = 0.1
    road_rounds: PosInt = 8
    influence_spacing: PosFloat = 0.25
    continuation: list[PosFloat] | None = None
    runs: list[CalibrateRunSpec] = Field(min_length=1)

    @field_validator("continuation")
    @classmethod
    def _ascending(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and v != sorted(set(v)):
            raise ValueError(f"cut-offs must be strictly ascending (Hz), got {v}")
        return v

    @field_validator("update")
    @classmethod
    def _known_items(cls, v: list[str]) -> list[str]:
        from vbident.calibrate import UPDATE_ITEMS
        for item in v:
            if item not in UPDATE_ITEMS and not item.startswith("fe:"):
                raise ValueError(f"{item!r} is not an update item{did_you_mean(item, UPDATE_ITEMS)} (allowed: "
                                 f"{', '.join(UPDATE_ITEMS)}, or fe:<input> of a slab or girder model)")
        return v

    @field_validator("road_class")
    @classmethod
    def _known_road_class(cls, v: str | None) -> str | None:
        if v is not None:
            roughness_of_class(v)
        return v

    @model_validator(mode="after")
    def _something_to_do(self):
        if not self.update and not self.road:
            raise ValueError("nothing to calibrate: give update = [...] (stiffness, frequencies, mass, damping, "
                             "damping_per_mode, gain) and/or road = true")
        return self


class BwimSpec(_Section):
    """``[bwim]``: the monitor's B-WIM baseline. ``influence_lines``: a file of calibrated lines
    (``vbident calibrate`` writes ``<output>_influence.csv``), relative to the scenario; without
    it the monitor computes only the model's lines."""

    influence_lines: str | None = None


class LimitsSpec(_Section):
    """``[limits]``: the work budgets of this scenario's runs (:mod:`vbident.budget`; a
    ``VBIDENT_LIMIT_<KEY>`` environment variable overrides a key; ``inf``: no limit)."""

    memory_gib: Annotated[float, Field(gt=0)] | None = None
    steps: Annotated[float, Field(gt=0)] | None = None
    modes: Annotated[float, Field(gt=0)] | None = None
    fe_nodes: Annotated[float, Field(gt=0)] | None = None
    fe_seconds: Annotated[float, Field(gt=0)] | None = None
    road_harmonics: Annotated[float, Field(gt=0)] | None = None
    event_seconds: Annotated[float, Field(gt=0)] | None = None


def _limits_of(table: LimitsSpec | None) -> budget.Limits:
    return budget.limits(None if table is None else table.model_dump(exclude_none=True))


class ScenarioSpec(_Section):
    bridge: BridgeSpec
    vehicles: list[VehicleSpec] = Field(min_length=1)
    road: RoadSpec = SmoothSpec(kind="smooth")
    sensors: list[SensorSpec] = Field(min_length=1)
    simulation: SimulationSpec
    identify: IdentifySpec | None = None
    calibrate: CalibrateSpec | None = None
    bwim: BwimSpec | None = None
    limits: LimitsSpec | None = None


# ---------------------------------------------------------------------------- errors
_TAGGED = {"bridge": ("beam", "modal", "slab", "girder"), "road": ("smooth", "iso8608", "profile")}


def _loc(loc: tuple) -> str:
    parts: list[str] = []
    prev = None
    for item in loc:
        if isinstance(item, int):
            parts[-1] = f"{parts[-1]}[{item}]" if parts else f"[{item}]"
        elif prev in _TAGGED and item in _TAGGED[prev]:
            pass                               # the union's tag, not a key of the file
        elif item in ("function-after", "function-before") or str(item).startswith("function-"):
            pass
        else:
            parts.append(str(item))
        prev = item
    return ".".join(parts) or "(top level)"


def _format_error(err: dict) -> str:
    loc = _loc(err["loc"])
    typ = err["type"]
    if typ == "union_tag_invalid":
        ctx = err.get("ctx", {})
        tags = [t.strip(" '") for t in str(ctx.get("expected_tags", "")).split(",")]
        return (f"{loc}.{ctx.get('discriminator', 'kind').strip(chr(39))}: {shown(ctx.get('tag'))} is not allowed"
                f"{did_you_mean(str(ctx.get('tag'))[:100], tags)} (allowed: {', '.join(tags)})")
    if typ == "union_tag_not_found":
        return f"{loc}.kind: missing (say which kind, e.g. kind = \"beam\")"
    if typ == "missing":
        return f"{loc}: missing"
    msg = err["msg"]
    if msg.startswith("Value error, @"):           # "@key: ..." from a table's validator: loc.key
        key, _, rest = msg[len("Value error, @"):].partition(": ")
        return f"{loc}.{key}: {rest}"
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
        return f"{loc}: {msg}"
    if msg.startswith("Assertion failed, "):
        msg = msg[len("Assertion failed, "):]
    return f"{loc}: {msg} (got {shown(err.get('input'))})"


def validate_scenario(data: dict, source: str = "scenario") -> ScenarioSpec:
    """Validate a scenario given as a dict (as read from TOML)."""
    try:
        return ScenarioSpec.model_validate(data)
    except ValidationError as exc:
        lines = [f"{source}: {_format_error(e)}" for e in exc.errors()]
        raise ScenarioError(joined_problems(lines)) from None


# ---------------------------------------------------------------------------- built objects
@dataclass(frozen=True)
class Identification:
    """A scenario's ``[identify]`` table as its users need it (the command line, the monitor):
    the channels, the parameters, the settings; the pydantic table stays in this module."""

    _table: IdentifySpec
    source: str = "scenario"

    @property
    def sensors(self) -> list[str]:
        """The channels (sensor names) identified from, in the table's order."""
        return list(self._table.sensors)

    def parameter_list(self) -> list:
        """The parameters as :class:`vbident.identify.Parameter` (vehicle index, name, bounds...)."""
        return self._table.parameter_list()

    def settings(self, **overrides):
        """:class:`vbident.identify.Settings` from the table; ``overrides`` that are not None
        replace its keys (the command line's ``--optimizer``, ``--seed``). Settings that do not
        go together are a :class:`~vbident.errors.ScenarioError` naming the file and table."""
        try:
            return self._table.settings(**overrides)
        except ValueError as exc:
            raise ScenarioError(f"{self.source}: identify: {exc}") from None

    def posterior_settings(self, enabled: bool | None = None, seed: int | None = None):
        """:class:`vbident.identify.PosteriorSettings` when the posterior is asked for, else None
        (``enabled``, ``seed``: the command line's overrides, see :meth:`IdentifySpec.posterior_settings`);
        bad values are a :class:`~vbident.errors.ScenarioError` as for :meth:`settings`."""
        try:
            return self._table.posterior_settings(enabled=enabled, seed=seed)
        except ValueError as exc:
            raise ScenarioError(f"{self.source}: identify: {exc}") from None

    @property
    def keys_given(self) -> frozenset[str]:
        """The keys the scenario's ``[identify]`` table sets itself (the others take defaults)."""
        return frozenset(self._table.model_fields_set)


@dataclass(frozen=True)
class BuiltScenario:
    """The objects a scenario describes."""

    spec: ScenarioSpec
    source: str
    base_dir: Path
    bridge: Any
    vehicles: tuple[Vehicle, ...]
    road: Any
    sensors: tuple[Sensor, ...]
    influence_lines: Any = None
    """Calibrated B-WIM influence lines (``[bwim] influence_lines``), or None."""

    def integration(self) -> dict:
        """The scenario's ``[simulation]`` choices of integrator, as ``Crossing`` keywords (every
        crossing built from the scenario, also by the monitor and the traffic generator)."""
        sim = self.spec.simulation
        return dict(integrator=sim.integrator, substeps=sim.substeps, quasi_static_above=sim.quasi_static_above)

    @property
    def dt(self) -> float:
        """The output sample interval ``[simulation] dt`` (s): every crossing built from the
        scenario (its own, the monitor's, the traffic generator's) samples at it."""
        return self.spec.simulation.dt

    @property
    def identification(self) -> Identification | None:
        """The ``[identify]`` table (:class:`Identification`), or None when the scenario has none."""
        return None if self.spec.identify is None else Identification(self.spec.identify, self.source)

    @property
    def road_class(self) -> str:
        """What the ``[road]`` table says of the surface: its ISO 8608 class (``"Gd=<roughness>"``
        when given by roughness) for an ISO road, else its kind (smooth, profile)."""
        road = self.spec.road
        if road.kind == "iso8608":
            return road.road_class or f"Gd={road.roughness:g}"
        return road.kind

    @property
    def limits(self) -> budget.Limits:
        """The work budgets of the scenario's runs: ``[limits]`` over the defaults, the
        ``VBIDENT_LIMIT_<KEY>`` environment variables over both (:func:`vbident.budget.limits`)."""
        return _limits_of(self.spec.limits)

    def crossing(self) -> Crossing:
        sim = self.spec.simulation
        try:
            return Crossing(self.bridge, self.vehicles, self.sensors, self.road, dt=self.dt,
                            duration=sim.duration, limits=self.limits, **self.integration())
        except (ValueError, DataFileError) as exc:
            raise ScenarioError(f"{self.source}: {exc}") from None


MAX_OUTPUT_STEPS = 10_000_000
"""A scenario asking for more output samples than this is refused (bounded memory)."""


def _check_crossing(built: BuiltScenario) -> list[str]:
    """Checks that need the whole scenario: every vehicle reaches the bridge, the duration holds
    a useful number of samples, a measured profile covers every wheel path."""
    src, spec = built.source, built.spec
    problems = []
    x_end = built.bridge.x_end
    rear = [v.x0 + float(v.wheel_offsets()[0].min()) for v in built.vehicles]
    front = [v.x0 + float(v.wheel_offsets()[0].max()) for v in built.vehicles]
    for i, v in enumerate(built.vehicles):
        if rear[i] >= x_end:
            problems.append(f"{src}: vehicles[{i}].x0: {v.x0!r} puts the vehicle past the end of the "
                            f"bridge (x = {x_end:g} m); it never crosses (allowed: x0 < {x_end - (rear[i] - v.x0):g})")
    if problems:
        return problems
    sim = spec.simulation
    motions = [Motion(v.x0, v.speed, v.acceleration, v.speed_profile) for v in built.vehicles]
    if sim.duration is not None:
        duration = sim.duration
    else:
        leave = []
        for i, v in enumerate(built.vehicles):
            try:
                leave.append(time_to_leave(v, x_end))
            except (OverflowError, ZeroDivisionError):      # e.g. speed = 1.7e308 with an acceleration
                problems.append(f"{src}: vehicles[{i}]: speed = {v.speed!r} m/s, acceleration = {v.acceleration!r} "
                                "m/s^2 and x0: the time to cross the bridge is beyond what a float can hold "
                                "(check the magnitudes and the units, SI)")
                leave.append(0.0)
        if problems:
            return problems
        for i, t in enumerate(leave):
            if not np.isfinite(t):
                problems.append(f"{src}: vehicles[{i}]: the vehicle stops (or its speed profile ends) before "
                                "it has left the bridge: give simulation.duration")
        if problems:
            return problems
        duration = max(leave)
    for i, (m, v) in enumerate(zip(motions, built.vehicles)):
        if v.speed_profile is not None:
            tp = v.speed_profile[0]
            if tp[-1] < duration - 1e-12:
                problems.append(f"{src}: vehicles[{i}].speed_profile: covers t = {tp[0]:g} .. {tp[-1]:g} s "
                                f"but the simulation runs to {duration:g} s")
    if problems:
        return problems
    steps = duration / sim.dt
    if steps < 2:
        problems.append(f"{src}: simulation.dt: {sim.dt!r} s leaves fewer than 3 samples in the "
                        f"{duration:.4g} s simulated (allowed: dt <= {duration / 2:.4g} s)")
    elif steps > MAX_OUTPUT_STEPS:
        problems.append(f"{src}: simulation: {duration:.4g} s at dt = {sim.dt!r} s is {steps:.3g} samples "
                        f"(allowed: at most {MAX_OUTPUT_STEPS:,}); check duration, dt and the vehicles' x0")
    profile = getattr(built.road, "base", built.road)          # a FeatureRoad's base road
    if not problems and isinstance(profile, ProfileRoad):
        lo = min(rear)
        hi = max(f - v.x0 + float(m.at(np.array([duration]))[0][0])
                 for f, v, m in zip(front, built.vehicles, motions))
        if lo < profile.x[0] - 1e-9 or hi > profile.x[-1] + 1e-9:
            problems.append(f"{src}: road.file: the wheels travel over x = {lo:.3f} .. {hi:.3f} m but "
                            f"{spec.road.file!r} covers only x = {profile.x[0]:.3f} .. {profile.x[-1]:.3f} m")
    return problems


def fe_model_of(spec):
    """The finite-element model (vbident.bridge.fe.SlabModel or GirderModel) a ``[bridge]`` of
    kind slab or girder describes, or None for the other kinds."""
    if not isinstance(spec, (SlabSpec, GirderSpec)):
        return None
    from vbident.bridge import fe
    fields = spec.model_dump(exclude={"kind", "damping", "rayleigh_modes"}, exclude_none=True)
    if spec.damping == "rayleigh":
        fields.pop("damping_ratio", None)          # applied to the modes after the build
    if "mesh" in fields:
        fields["mesh"] = tuple(fields["mesh"])
    return fe.SlabModel(**fields) if isinstance(spec, SlabSpec) else fe.GirderModel(**fields)


def _build_bridge(spec, base_dir: Path, source: str):
    bridge = _build_undamped_or_modal(spec, base_dir, source)
    try:
        bridge = spec.rayleigh(bridge)
    except ValueError as exc:
        raise ScenarioError(f"{source}: bridge.{exc}") from None
    return _finite_modes(bridge, spec, source)


MAX_FREQUENCY_HZ = 1e9
"""Highest natural frequency of a bridge mode or a vehicle (Hz) a scenario may have: real ones
are below a few kHz (1,000 modes of a 25 m beam reach 5 MHz); far above it the exact step's
coefficients lose every digit (NaN from about 1e18 Hz) -- such values are unit mistakes."""


def _finite_modes(bridge, spec, source: str):
    """The bridge, if its modes are usable: at least one, every frequency finite and > 0, every
    damping ratio finite, the shapes finite along the deck. Values whose products overflow a
    float (``youngs_modulus = second_moment = 1e300``, a ``mass_per_length`` of 1e-300) would
    otherwise simulate to NaN; the message names the bridge's keys."""
    with np.errstate(all="ignore"):
        f = np.asarray(bridge.frequencies_hz, dtype=float)
        problem = None
        if f.size == 0:
            problem = "the bridge has no modes"
        elif not np.all(np.isfinite(f) & (f > 0)) or not np.all(np.isfinite((2 * np.pi * f) ** 2)):
            bad = f[~(np.isfinite(f) & (f > 0))]
            problem = (f"the natural frequencies are not finite numbers > 0 (e.g. {float(bad[0]) if bad.size else float(f.max())!r} Hz)")
        elif f.max() > MAX_FREQUENCY_HZ:
            problem = (f"mode {int(np.argmax(f > MAX_FREQUENCY_HZ)) + 1} has {float(f.max()):.4g} Hz (allowed: at most "
                       f"{MAX_FREQUENCY_HZ:g} Hz)")
        elif not np.all(np.isfinite(np.asarray(bridge.damping_ratios, dtype=float))):
            problem = "the damping ratios are not finite"
        else:
            x = np.linspace(bridge.x_start, bridge.x_end, 7)
            yr = bridge.y_range
            y = np.full(x.size, 0.5 * (yr[0] + yr[1]) if yr is not None else 0.0)
            try:
                ok = np.all(np.isfinite(bridge.shapes_at(x, y))) and np.all(np.isfinite(bridge.slopes_at(x, y)))
            except ValueError:                         # a plate deck with holes: found where a wheel is
                ok = True
            if not ok:
                problem = "the mode shapes are not finite"
    if problem is None:
        return bridge
    keys = {"beam": "youngs_modulus, second_moment, mass_per_length, length/spans, support springs",
            "modal": "the modal file's values"}.get(getattr(spec, "kind", ""), "the bridge's values")
    raise ScenarioError(f"{source}: bridge: {problem}: {keys} are beyond what a float can hold "
                        "together (check the magnitudes and the units, SI)")


def _build_undamped_or_modal(spec, base_dir: Path, source: str):
    if isinstance(spec, (SlabSpec, GirderSpec)):
        from vbident.bridge import fe
        try:
            model = fe_model_of(spec)
            return fe.slab_bridge(model) if isinstance(spec, SlabSpec) else fe.girder_bridge(model)
        except ValueError as exc:
            raise ScenarioError(f"{source}: bridge: {exc}") from None
        except RuntimeError as exc:
            raise ScenarioError(f"{source}: bridge: the finite-element build failed: {exc}") from None
    if isinstance(spec, BeamSpec):
        damping = tuple(spec.damping_ratio) if isinstance(spec.damping_ratio, list) else spec.damping_ratio
        if spec.damping == "rayleigh":
            damping = 0.0
        if not spec.continuous:
            try:
                return BeamBridge(spec.length, spec.youngs_modulus, spec.second_moment, spec.mass_per_length,
                                  modes=spec.modes, damping_ratio=damping, bottom_fibre=spec.bottom_fibre)
            except ValueError as exc:                  # e.g. the modes budget: the message names the key
                raise ScenarioError(f"{source}: {exc}") from None
        springs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in
                   (("support_stiffness", spec.support_stiffness),
                    ("support_rotational_stiffness", spec.support_rotational_stiffness))}
        try:
            return ContinuousBeamBridge(tuple(spec.spans or [spec.length]), spec.youngs_modulus, spec.second_moment,
                                        spec.mass_per_length, modes=spec.modes, damping_ratio=damping,
                                        bottom_fibre=spec.bottom_fibre, **springs)
        except ValueError as exc:
            raise ScenarioError(f"{source}: bridge: {exc}") from None
        except ArithmeticError:                        # e.g. spans of 1e308 m: the dynamic stiffness overflows
            raise ScenarioError(f"{source}: bridge: the continuous beam's modes cannot be computed in floating point "
                                "(spans, youngs_modulus, second_moment, mass_per_length or the springs are beyond "
                                "what a float can hold together: check the magnitudes and the units, SI)") from None
    path = (base_dir / spec.file)
    try:
        bridge = read_modal_npz(path, bottom_fibre=spec.bottom_fibre)
    except DataFileError as exc:
        raise ScenarioError(f"{source}: bridge.file: {exc}") from None
    if spec.modes is not None:
        if spec.modes > bridge.n_modes:
            raise ScenarioError(f"{source}: bridge.modes: {spec.modes} requested but {spec.file!r} "
                                f"has {bridge.n_modes} modes (allowed: 1..{bridge.n_modes})")
        bridge = bridge.truncated(spec.modes)
    if spec.damping_ratio is not None and spec.damping == "modal":
        z = spec.damping_ratio
        if isinstance(z, list) and len(z) != bridge.n_modes:
            raise ScenarioError(f"{source}: bridge.damping_ratio: {len(z)} values for {bridge.n_modes} modes")
        bridge = bridge.with_damping(z)
    return bridge


def _build_road(spec, base_dir: Path, source: str):
    features = [RoadFeature(f.kind, f.x, f.height, f.length) for f in spec.features]
    road = with_features(_build_base_road(spec, base_dir, source), features)
    base = getattr(road, "base", road)
    x = np.array([0.0] + [f.x + 0.5 * f.length for f in spec.features])
    if hasattr(base, "x"):                                      # a measured profile: inside it
        x = np.clip(x, base.x[0], base.x[-1])
    with np.errstate(all="ignore"):
        ok = np.all(np.isfinite(road.elevation(x))) and np.all(np.isfinite(road.slope(x)))
    if not ok:
        raise ScenarioError(f"{source}: road: the elevation or slope is not finite (roughness, a feature's "
                            "height / length or the profile's values are beyond what a float can hold: "
                            "check the magnitudes and the units, SI)")
    return road


def _build_base_road(spec, base_dir: Path, source: str):
    if isinstance(spec, SmoothSpec):
        return SmoothRoad()
    if isinstance(spec, IsoSpec):
        rough = spec.roughness if spec.roughness is not None else roughness_of_class(spec.road_class)
        n0 = spec.n0 if spec.roughness is not None else ISO_N0   # a class is defined at 0.1 cycle/m
        try:
            return iso8608_road(rough, seed=spec.seed, n0=n0, n_min=spec.n_min, n_max=spec.n_max,
                                harmonics=spec.harmonics)
        except ValueError as exc:                          # values that overflow a float together
            raise ScenarioError(f"{source}: road: {exc}") from None
    try:
        return ProfileRoad.from_csv(base_dir / spec.file)
    except DataFileError as exc:
        raise ScenarioError(f"{source}: road.file: {exc}") from None


def read_speed_profile(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A speed history: CSV with header ``time,speed`` (s, m/s), time strictly increasing from
    t <= 0, speeds >= 0."""
    from vbident.csvfiles import read_two_columns
    t, v = read_two_columns(path, ("time", "speed"), "speed profile")
    problem = speed_profile_problem(t, v)        # the file's pairs, finite, increasing: read_two_columns
    if problem is not None:
        rule, value = problem
        what = {"speed": f"column 'speed' must be >= 0, got {shown(value)}",
                "start": f"must start at time <= 0, starts at {shown(value)}"}.get(rule, rule)
        raise DataFileError(f"speed profile {shown_path(path)}: {what}")
    return t, v


def _vehicle_overflow(vehicle) -> str | None:
    """Why a vehicle's parameters cannot be simulated in floating point (its matrices, weight or
    natural frequencies overflow: a mass of 5e-324 kg, a stiffness of 1e300 N/m), or None."""
    from scipy.linalg import LinAlgError
    with np.errstate(all="ignore"):
        try:
            m = vehicle.matrices()
            finite = all(np.all(np.isfinite(a)) for a in (m.M, m.C, m.K, m.gravity, m.k_tyre, m.c_tyre))
            w = np.asarray(vehicle.natural_frequencies(), dtype=float)
            finite = finite and bool(np.all(np.isfinite(w))) and bool(np.all(np.isfinite((2 * np.pi * w) ** 2)))
            finite = finite and bool(np.all(w <= MAX_FREQUENCY_HZ))
        except (ValueError, LinAlgError, ArithmeticError):
            finite = False
    if finite:
        return None
    return ("its masses, stiffnesses and dampings give matrices beyond what a float can hold or natural "
            f"frequencies above {MAX_FREQUENCY_HZ:g} Hz (parameters {_shown(dict(vehicle.params), 200)}); check the magnitudes and the units, SI")


def _check_on_deck(bridge, source: str, key: str, x: float | None, y: float | None) -> list[str]:
    problems = []
    if x is not None and not bridge.x_start <= x <= bridge.x_end:
        problems.append(f"{source}: {key}.x: {x!r} is off the bridge (allowed: "
                        f"{bridge.x_start:g} <= x <= {bridge.x_end:g})")
    yr = bridge.y_range
    if y is not None and yr is not None and not yr[0] <= y <= yr[1]:
        problems.append(f"{source}: {key}.y: {y!r} is off the deck (allowed: {yr[0]:g} <= y <= {yr[1]:g})")
    return problems


def build_scenario(spec: ScenarioSpec, base_dir: Path, source: str = "scenario") -> BuiltScenario:
    """Turn a validated scenario into bridge, vehicle, road and sensor objects, with the checks
    that need them (sensors and routes on the deck, strain available, names unique)."""
    with budget.using(_limits_of(spec.limits)):         # the bridge's and road's work budgets
        bridge = _build_bridge(spec.bridge, base_dir, source)
        road = _build_road(spec.road, base_dir, source)
    problems: list[str] = []
    vehicles = []
    for i, v in enumerate(spec.vehicles):
        profile = None
        speed = v.speed
        if v.speed_profile is not None:
            try:
                profile = read_speed_profile(base_dir / v.speed_profile)
            except DataFileError as exc:
                problems.append(f"{source}: vehicles[{i}].speed_profile: {exc}")
                continue
            speed = float(np.interp(0.0, *profile))
        try:
            vehicles.append(Vehicle(v.model, v.parameters, speed=speed, x0=v.x0, y=v.y,
                                    label=v.label or f"v{i}", acceleration=v.acceleration,
                                    speed_profile=profile))
        except ValueError as exc:
            problems.append(f"{source}: vehicles[{i}]: {exc}")
            continue
        problem = _vehicle_overflow(vehicles[-1])
        if problem is not None:
            problems.append(f"{source}: vehicles[{i}]: {problem}")
            continue
        dy = vehicles[-1].wheel_offsets()[1]
        for j, wheel in enumerate(vehicles[-1].definition.wheels):
            wy = v.y + float(dy[j])
            for p in _check_on_deck(bridge, source, f"vehicles[{i}]", None, wy):
                problems.append(p + (f" for wheel {wheel!r}" if len(vehicles[-1].definition.wheels) > 1 else ""))
    names = set()
    sensors = []
    for s, sen in enumerate(spec.sensors):
        if sen.name in names:
            problems.append(f"{source}: sensors[{s}].name: {sen.name!r} is used twice (names must be unique)")
        names.add(sen.name)
        problems += _check_on_deck(bridge, source, f"sensors[{s}]", sen.x, sen.y)
        if sen.kind == "strain" and not bridge.has_strain:
            what = ("bridge.bottom_fibre" if isinstance(spec.bridge, BeamSpec)
                    else "strain_shapes in the modal file (or bridge.bottom_fibre for a line deck)")
            problems.append(f"{source}: sensors[{s}].kind: 'strain' needs {what}")
        sensors.append(Sensor(sen.name, sen.kind, sen.x, sen.y, sen.gain))
    if spec.identify is not None:
        for k, name in enumerate(spec.identify.sensors):
            if name not in names:
                problems.append(f"{source}: identify.sensors[{k}]: {name!r} is not a sensor"
                                f"{did_you_mean(name, names)} (sensors: {', '.join(sorted(names))})")
        for k, p in enumerate(spec.identify.parameters):
            if p.vehicle >= len(spec.vehicles):
                problems.append(f"{source}: identify.parameters[{k}].vehicle: {p.vehicle} but there "
                                f"are {len(spec.vehicles)} vehicles (allowed: 0..{len(spec.vehicles) - 1})")
            elif p.vehicle < len(vehicles):
                allowed = vehicles[p.vehicle].parameter_names
                if p.name not in allowed:
                    problems.append(f"{source}: identify.parameters[{k}].name: {p.name!r} is not a "
                                    f"parameter of vehicle {p.vehicle}{did_you_mean(p.name, allowed)} "
                                    f"(allowed: {', '.join(allowed)})")
    if spec.identify is not None and not problems:
        try:
            spec.identify.parameter_list()
            spec.identify.settings()
            spec.identify.posterior_settings()
        except ValueError as exc:
            problems.append(f"{source}: identify: {exc}")
    lines = None
    if spec.bwim is not None and spec.bwim.influence_lines is not None:
        from vbident.monitor.bwim import InfluenceLines
        from vbident.errors import read_input_file
        try:
            read_input_file(base_dir / spec.bwim.influence_lines, "influence lines")   # not a FIFO, folder...
            lines = InfluenceLines.from_csv(base_dir / spec.bwim.influence_lines)
        except DataFileError as exc:
            problems.append(f"{source}: bwim.influence_lines: {exc}")
        else:
            unknown = [n for n in lines.sensors if n not in names]
            if unknown:
                problems.append(f"{source}: bwim.influence_lines: channel {unknown[0]!r} of the file is not a sensor "
                                f"(sensors: {', '.join(sorted(names))})")
    if problems:
        raise ScenarioError(joined_problems(problems))
    built = BuiltScenario(spec, source, base_dir, bridge, tuple(vehicles), road, tuple(sensors), lines)
    problems = _check_crossing(built)
    if problems:
        raise ScenarioError(joined_problems(problems))
    return built


MAX_SCENARIO_BYTES = 10_000_000
"""A scenario file larger than this is refused before it is read (a scenario is a few kB; its
profiles and modal data live in files of their own)."""


def _shown_path(path: Path) -> str:
    """The path for a message, cut to a readable length."""
    text = str(path)
    return text if len(text) <= 200 else f"{text[:120]}...{text[-60:]} ({len(text)} characters)"


def _read_toml(path: Path) -> dict:
    """The parsed scenario file; every way a file can fail to be one -- missing, a folder or
    another non-regular file, unreadable, too large, not UTF-8 (a byte-order mark is accepted),
    not TOML, nested beyond the parser's depth, an integer too long to parse or too large for a
    float -- is one ScenarioError naming the file (and the key)."""
    source = _shown_path(path)
    try:
        if path.is_dir():
            raise ScenarioError(f"{source}: is a folder, not a scenario file")
        if not path.exists():
            raise ScenarioError(f"{source}: the scenario file does not exist")
        if not path.is_file():
            raise ScenarioError(f"{source}: is not a regular file (a scenario is a TOML text file)")
        size = path.stat().st_size
        if size > MAX_SCENARIO_BYTES:
            raise ScenarioError(f"{source}: is {size:,} bytes; a scenario file may have at most "
                                f"{MAX_SCENARIO_BYTES:,} (profiles and modal data go into files of their own)")
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{source}: not a UTF-8 text file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: not valid TOML here: arrays or tables nested too deeply") from None
    except ValueError as exc:                       # e.g. an integer of more than 4300 digits
        raise ScenarioError(f"{source}: not valid TOML here: {str(exc)[:200]}") from None
    where = _too_large_for_a_float(data)
    if where is not None:
        key, digits = where
        raise ScenarioError(f"{source}: {key}: an integer of {digits} digits is not allowed "
                            f"(a number must fit a float, |x| < {sys.float_info.max:.3g})")
    return data


def _too_large_for_a_float(data, key: str = "") -> tuple[str, int] | None:
    """(key, digits) of the first integer in ``data`` too large to convert to a float, or None."""
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, list):
        items = ((f"[{i}]", v) for i, v in enumerate(data))
    else:
        if isinstance(data, int) and not isinstance(data, bool) and abs(data) > sys.float_info.max:
            return key, len(str(abs(data)))
        return None
    for k, v in items:
        sub = f"{key}{k}" if str(k).startswith("[") else (f"{key}.{k}" if key else str(k))
        found = _too_large_for_a_float(v, sub)
        if found is not None:
            return found
    return None


def load_bridge(path: str | Path):
    """Read a scenario file's ``[bridge]`` table only (validated) and build the bridge."""
    path = Path(path)
    data = _read_toml(path)
    if "bridge" not in data:
        raise ScenarioError(f"{path}: bridge: missing")

    class _BridgeOnly(_Section):
        bridge: BridgeSpec
        limits: LimitsSpec | None = None

    try:
        spec = _BridgeOnly.model_validate({k: data[k] for k in ("bridge", "limits") if k in data})
    except ValidationError as exc:
        raise ScenarioError("\n".join(f"{path}: {_format_error(e)}" for e in exc.errors())) from None
    with budget.using(_limits_of(spec.limits)):
        return _build_bridge(spec.bridge, path.parent, str(path))


def load_scenario(path: str | Path) -> BuiltScenario:
    """Read, validate and build the scenario file at ``path`` (TOML, docs/scenario.md); every
    problem is a :class:`~vbident.errors.ScenarioError` naming the key."""
    path = Path(path)
    source = str(path)
    data = _read_toml(path)
    spec = validate_scenario(data, source)
    return build_scenario(spec, path.parent, source)
