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
        raise ValueError(f"step must be a finite, non-zero relative change > -1 (0.10 is 10 %), got {step!r}")
    keys = []
    for item in parameters:
        try:
            i, name = item
        except (TypeError, ValueError):
            raise ValueError(f"a parameter is a (vehicle index, name) pair, got {item!r}") from None
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise ValueError(f"vehicle index must be an integer, got {i!r} in {item!r}")
        keys.append((int(i), str(name)))
    if not keys:
        raise ValueError("no parameters to vary")
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ValueError(f"parameter {dup} is given more than once")
    vehicles = crossing.vehicles
    values = []
    for i, name in keys:
        if not 0 <= i < len(vehicles):
            raise ValueError(f"parameter {(i, name)}: there is no vehicle {i} "
                             f"(vehicles: 0..{len(vehicles) - 1})")
        if name not in vehicles[i].parameter_names:
            raise ValueError(f"parameter {(i, name)}: vehicle {i} has no parameter {name!r} "
                             f"(allowed: {', '.join(vehicles[i].parameter_names)})")
        v = float(vehicles[i].value(name))
        if v == 0.0:
            raise ValueError(f"parameter {(i, name)} has nominal value 0: a relative step leaves it at 0 "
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


# Fig. 5-7 draw the nominal response solid and the perturbed ones dashed, dotted, dash-dotted
_STYLES = ["--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)), (0, (8, 2)), (0, (3, 1, 1, 1))]


def plot_sensitivity(path: str | Path, result: SensitivityResult, title: str = "") -> Path:
    """Figs. 5-7 in one figure: a panel per sensor with the nominal response (solid, black) and
    the response with each parameter raised (legend ``"<name> +10 %"``), and a bar chart of
    the relative changes ``||r_p - r_0|| / ||r_0||`` (percent, log scale) per sensor and
    parameter. Written as PNG with matplotlib's Agg backend; returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vbident.plots import UNITS

    S, P = len(result.sensor_names), len(result.parameters)
    if S == 0:
        raise ValueError("the sensitivity result has no sensors to plot")
    colours = plt.rcParams["axes.prop_cycle"].by_key().get("color", ["C0", "C1", "C2", "C3"])
    fig, axes = plt.subplots(S + 1, 1, figsize=(8, 2.2 * S + 3.0), squeeze=False,
                             gridspec_kw={"height_ratios": [1.0] * S + [1.1]})
    axes = axes[:, 0]
    t = result.time
    for s, ax in enumerate(axes[:S]):
        ax.plot(t, result.nominal[s], color="k", lw=1.2, ls="-", label="nominal")
        for p, lab in enumerate(result.labels):
            ax.plot(t, result.perturbed[p, s], color=colours[p % len(colours)], lw=1.0,
                    ls=_STYLES[p % len(_STYLES)], label=f"{lab} {_percent(result.step)}")
        kind = result.sensor_kinds[s]
        ax.set_ylabel(f"{result.sensor_names[s]} ({kind})\n[{UNITS.get(kind, '')}]", fontsize=9)
        ax.grid(True, alpha=0.3)
        if s == 0:
            ax.legend(fontsize=8, ncol=min(P + 1, 4), loc="best")
        else:
            ax.sharex(axes[0])
        if s < S - 1:
            ax.tick_params(labelbottom=False)
    axes[S - 1].set_xlabel("time [s]")

    bar = axes[S]
    rel = 100.0 * result.relative_change
    width = 0.8 / max(P, 1)
    xs = np.arange(S)
    finite = rel[np.isfinite(rel) & (rel > 0)]
    for p, lab in enumerate(result.labels):
        heights = np.where(np.isfinite(rel[p]), rel[p], 0.0)
        pos = xs - 0.4 + width * (p + 0.5)
        bar.bar(pos, heights, width=width, color=colours[p % len(colours)], label=lab)
        for x, h in zip(pos, rel[p]):
            if np.isfinite(h):
                bar.annotate(f"{h:.2g}", (x, h if h > 0 else 0.0), ha="center", va="bottom", fontsize=7,
                             xytext=(0, 1), textcoords="offset points")
    if finite.size and finite.max() / finite.min() > 20:
        bar.set_yscale("log")
        bar.set_ylim(finite.min() / 3, finite.max() * 10 ** (0.35 * np.log10(finite.max() / finite.min())))
    elif finite.size:
        bar.set_ylim(0.0, finite.max() * 1.45)       # room for the legend above the bars
    bar.set_xticks(xs, [f"{n}\n({k})" for n, k in zip(result.sensor_names, result.sensor_kinds)], fontsize=8)
    bar.set_ylabel(r"$\|r_p - r_0\| / \|r_0\|$ [%]", fontsize=9)
    bar.set_title(f"relative change of each response with the parameter {_percent(result.step)}", fontsize=9)
    bar.grid(True, axis="y", alpha=0.3)
    bar.legend(fontsize=8, ncol=min(P, 4), loc="upper right")
    fig.suptitle(title or f"sensitivity: each parameter {_percent(result.step)}, the others nominal")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def default_parameters(built_scenario) -> list[tuple[int, str]]:
    """The parameters a sensitivity study of a scenario varies by default: the
    ``[identify].parameters`` (vehicle, name) if the scenario has an ``[identify]`` table, else
    every model parameter of vehicle 0 -- not the kinematic ones (speed, x0, y, acceleration)
    -- whose nominal value is non-zero."""
    identify = built_scenario.spec.identify
    if identify is not None:
        return [(int(p.vehicle), str(p.name)) for p in identify.parameters]
    vehicle = built_scenario.vehicles[0]
    return [(0, name) for name in vehicle.spec.parameters if vehicle.value(name) != 0.0]
