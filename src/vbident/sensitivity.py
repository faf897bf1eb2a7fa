"""Sensitivity of the bridge responses to the vehicle parameters (paper Section 4.8, Figs. 5-7).

Deng & Cai raise each of M, K and C of the SDOF vehicle by 10 % in turn and compare the
deflection, acceleration and strain time histories with the nominal ones: the mass changes
every response clearly, the stiffness visibly, the damping hardly at all -- which is why the
identified damping is the parameter that noise spoils (Table 10). :func:`sensitivity` makes
that comparison quantitative with one batched simulation (the nominal set plus one member per
parameter raised by ``step``), and :func:`plot_sensitivity` draws it like Figs. 5-7.

>>> from vbident import BeamBridge, Vehicle, Sensor, Crossing
>>> from vbident.sensitivity import sensitivity
>>> bridge = BeamBridge(length=12.0, youngs_modulus=210e9, second_moment=0.018,
...                     mass_per_length=5520.0, modes=5, bottom_fibre=0.15)
>>> car = Vehicle("sdof", {"mass": 5000.0, "stiffness": 1e6, "damping": 500.0}, speed=10.0)
>>> crossing = Crossing(bridge, [car], [Sensor("mid", "displacement", 6.0)], dt=0.001)
>>> result = sensitivity(crossing, [(0, "mass"), (0, "stiffness"), (0, "damping")])
>>> result.perturbed.shape                 # (parameters, sensors, steps)
(3, 1, 1201)
>>> rel = result.relative_change           # ||r_p - r_0|| / ||r_0||, (parameters, sensors)
>>> bool(rel[2, 0] < rel[1, 0] < rel[0, 0])   # damping matters least, mass most
True

Zero nominal values. The step is relative, ``p -> p (1 + step)``, and the normalised
sensitivity is a derivative with respect to ``ln p``; neither means anything for a parameter
whose nominal value is 0 (an SDOF damping of 0, ``x0 = 0``, ``y = 0``, ``acceleration = 0``).
Such a parameter is refused with a :class:`ValueError` naming it, rather than raised by an
absolute amount whose size would be arbitrary (and unit dependent): give it a non-zero nominal
value, or leave it out (:func:`default_parameters` leaves them out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from vbident.errors import InputError

__all__ = ["SensitivityResult", "sensitivity", "plot_sensitivity", "default_parameters"]


@dataclass(frozen=True)
class SensitivityResult:
    """Nominal responses and the responses with each parameter raised by ``step``.

    Attributes
    ----------
    time : (T,) output times (s).
    sensor_names, sensor_kinds : the S sensors (axis 1 of ``perturbed``, axis 0 of ``nominal``).
    parameters : ((vehicle, name), ...) the P parameters, in the order of axis 0 of ``perturbed``.
    values : (P,) their nominal values; member p was simulated with ``values[p] * (1 + step)``.
    step : the relative raise (0.10 = 10 %).
    nominal : (S, T) responses of the nominal vehicles r_0.
    perturbed : (P, S, T) responses r_p with parameter p raised (the others nominal).
    labels : (P,) display names: the parameter name, prefixed by the vehicle when the
        parameters come from more than one vehicle.
    """

    time: np.ndarray
    sensor_names: tuple[str, ...]
    sensor_kinds: tuple[str, ...]
    parameters: tuple[tuple[int, str], ...]
    values: np.ndarray
    step: float
    nominal: np.ndarray
    perturbed: np.ndarray
    labels: tuple[str, ...]

    @property
    def difference(self) -> np.ndarray:
        """(P, S, T) r_p - r_0."""
        return self.perturbed - self.nominal[None]

    @property
    def relative_change(self) -> np.ndarray:
        """(P, S) ``||r_p - r_0|| / ||r_0||`` (2-norms over time): how much raising parameter p
        by ``step`` changes the reading of sensor s, as a fraction of that reading. NaN where
        the nominal reading is identically zero (e.g. a sensor on a support)."""
        num = np.linalg.norm(self.difference, axis=-1)
        den = np.linalg.norm(self.nominal, axis=-1)[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)

    @property
    def normalised(self) -> np.ndarray:
        """(P, S, T) the normalised sensitivity ``d r / d ln p`` estimated by the finite
        difference ``(r_p - r_0) / ln(1 + step)`` (in the sensor's units): the response change
        per relative change of the parameter, comparable across parameters of different units."""
        return self.difference / math.log1p(self.step)

    def response(self, sensor: str, parameter: tuple[int, str] | None = None) -> np.ndarray:
        """(T,) the nominal reading of ``sensor``, or the reading with ``parameter`` raised."""
        try:
            s = self.sensor_names.index(sensor)
        except ValueError:
            raise KeyError(f"no sensor {sensor!r} (sensors: {', '.join(self.sensor_names)})") from None
        if parameter is None:
            return self.nominal[s]
        key = (int(parameter[0]), str(parameter[1]))
        try:
            p = self.parameters.index(key)
        except ValueError:
            raise KeyError(f"parameter {key} was not varied (parameters: {self.parameters})") from None
        return self.perturbed[p, s]

    def table(self) -> str:
        """The relative changes as a text table (percent), one row per parameter."""
        rel = self.relative_change
        w = max(9, *(len(lab) for lab in self.labels))
        cols = [max(10, len(n)) for n in self.sensor_names]
        head = f"{'parameter':<{w}}  " + "  ".join(f"{n:>{c}}" for n, c in zip(self.sensor_names, cols))
        lines = [f"relative change ||r_p - r_0|| / ||r_0|| (%) with each parameter {_percent(self.step)}",
                 head]
        for p, lab in enumerate(self.labels):
            lines.append(f"{lab:<{w}}  " + "  ".join(f"{100 * rel[p, s]:>{c}.4g}" for s, c in enumerate(cols)))
        return "\n".join(lines)


def _percent(step: float) -> str:
    return f"{100 * step:+.4g} %"


def _labels(parameters: Sequence[tuple[int, str]], vehicles) -> tuple[str, ...]:
    if len({i for i, _ in parameters}) <= 1:
        return tuple(n for _, n in parameters)
    return tuple(f"{vehicles[i].label or f'v{i}'}.{n}" for i, n in parameters)


def sensitivity(crossing, parameters: Sequence[tuple[int, str]], step: float = 0.10) -> SensitivityResult:
    """Raise each parameter in turn by ``step`` (relative) and record every sensor's response.

    One batched call of ``crossing.simulate``: member 0 is the nominal parameter set, member
    p + 1 has ``parameters[p]`` multiplied by ``1 + step`` and the others nominal.

    Parameters
    ----------
    crossing : a :class:`~vbident.simulate.Crossing`.
    parameters : ``[(vehicle index, parameter name), ...]``, e.g. ``[(0, "mass")]``; any
        parameter a batch may vary (``crossing.parameter_names``), each at most once.
    step : relative change, finite, non-zero and > -1 (default 0.10, the paper's 10 %).

    Raises
    ------
    ValueError : no parameters, a repeated or unknown parameter, a bad ``step``, or a parameter
        whose nominal value is 0 (a relative raise would leave it at 0; see the module notes).
    """
    step = float(step)
    if not (math.isfinite(step) and step > -1.0 and step != 0.0):
        raise InputError(f"step must be a finite, non-zero relative change > -1 (0.10 is 10 %), got {step!r}")
    keys = []
    for item in parameters:
        try:
            i, name = item
        except (TypeError, ValueError):
            raise InputError(f"a parameter is a (vehicle index, name) pair, got {item!r}") from None
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise InputError(f"vehicle index must be an integer, got {i!r} in {item!r}")
        keys.append((int(i), str(name)))
    if not keys:
        raise InputError("no parameters to vary")
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise InputError(f"parameter {dup} is given more than once")
    vehicles = crossing.vehicles
    values = []
    for i, name in keys:
        if not 0 <= i < len(vehicles):
            raise InputError(f"parameter {(i, name)}: there is no vehicle {i} "
                             f"(vehicles: 0..{len(vehicles) - 1})")
        if name not in vehicles[i].parameter_names:
            raise InputError(f"parameter {(i, name)}: vehicle {i} has no parameter {name!r} "
                             f"(allowed: {', '.join(vehicles[i].parameter_names)})")
        v = float(vehicles[i].value(name))
        if v == 0.0:
            raise InputError(f"parameter {(i, name)} has nominal value 0: a relative step leaves it at 0 "
                             "and d r / d ln p is undefined; give it a non-zero nominal value or leave it out")
        values.append(v)
    nominal_values = np.array(values)
    P = len(keys)
    batch = np.tile(nominal_values, (P + 1, 1))
    batch[1 + np.arange(P), np.arange(P)] *= 1.0 + step
    sim = crossing.simulate(batch, names=keys, record_states=False)
    return SensitivityResult(
        time=sim.time, sensor_names=sim.sensor_names,
        sensor_kinds=tuple(s.kind for s in crossing.sensors), parameters=tuple(keys),
        values=nominal_values, step=step, nominal=sim.responses[0], perturbed=sim.responses[1:],
        labels=_labels(keys, vehicles))


def plot_sensitivity(path: str | Path, result: SensitivityResult, title: str = "") -> Path:
    """Write Figs. 5-7 of ``result`` to the PNG ``path`` and return the path: a panel per sensor
    with the nominal response and the response with each parameter raised, and a bar chart of
    the relative changes; ``title``: the figure's title (default: the step).
    :func:`vbident.plots.plot_sensitivity` draws the same figure into
    axes of your own (and returns the figure); this is its save-to-file shorthand."""
    from vbident.plots import plot_sensitivity as draw

    draw(result, title=title, path=path)
    return Path(path)


def default_parameters(built_scenario) -> list[tuple[int, str]]:
    """The parameters a sensitivity study of a scenario varies by default: the
    ``[identify].parameters`` (vehicle, name) if the scenario has an ``[identify]`` table, else
    every model parameter of vehicle 0 -- not the kinematic ones (speed, x0, y, acceleration)
    -- whose nominal value is non-zero."""
    identify = built_scenario.identification
    if identify is not None:
        return [(p.vehicle, p.name) for p in identify.parameter_list()]
    vehicle = built_scenario.vehicles[0]
    return [(0, name) for name in vehicle.definition.parameters if vehicle.value(name) != 0.0]
