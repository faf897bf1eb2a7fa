"""Figures: every plot of vbident, drawn with matplotlib's object API.

Each ``plot_*`` function draws into the axes it is given (``ax=`` for a one-panel plot,
``axes=`` -- a sequence or array of Axes -- for a plot of several panels, ``fig=`` for the
corner plot) or, without them, into a new :class:`matplotlib.figure.Figure`; it returns the
figure and writes it as a PNG only when ``path`` is given. None of them selects a matplotlib
backend or needs pyplot: a new figure is not registered with pyplot (nothing to close, nothing
shown), a notebook displays the returned figure, and the functions are safe in a Dask worker
or a GUI application. The command line picks the off-screen backend itself. matplotlib is
imported on the first plot, not with this module.

>>> import numpy as np
>>> from matplotlib.figure import Figure
>>> from vbident.plots import plot_responses
>>> t = np.linspace(0.0, 1.0, 11)
>>> fig = Figure()
>>> ax = fig.subplots()
>>> plot_responses(t, [("mid", "displacement", t ** 2)], axes=[ax]) is fig
True
>>> ax.get_ylabel()
'mid\\n[m]'

When the caller gives the axes, the layout is the caller's: the functions lay out (tight
layout) only the figures they create.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["UNITS", "plot_responses", "plot_mode_shapes", "plot_identification", "plot_sensitivity",
           "plot_corner", "plot_reproduction_table", "plot_gross_weights", "plot_weight_errors"]

UNITS = {"displacement": "m", "acceleration": "m/s²", "strain": "–"}

# Figs. 5-7 draw the nominal response solid and the perturbed ones dashed, dotted, dash-dotted
_STYLES = ["--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)), (0, (8, 2)), (0, (3, 1, 1, 1))]


def _percent(step: float) -> str:
    return f"{100 * step:+.4g} %"                       # as vbident.sensitivity prints it


def _new_figure(figsize):
    from matplotlib.figure import Figure
    return Figure(figsize=figsize)


def _panels(axes, n: int, figsize, what: str, at_least: bool = False, **subplots_kw):
    """(figure, list of n Axes, whether the figure is new): the caller's ``axes`` (a sequence or
    array of Axes, n of them, or at least n with ``at_least``) or a new figure with a column of n
    panels (``subplots_kw`` may give nrows/ncols for a grid)."""
    if axes is None:
        fig = _new_figure(figsize)
        rows, cols = subplots_kw.pop("nrows", n), subplots_kw.pop("ncols", 1)
        grid = fig.subplots(rows, cols, squeeze=False, **subplots_kw)
        return fig, list(grid.flat), True
    flat = list(np.ravel(np.asarray(axes, dtype=object)))
    if len(flat) < n or (len(flat) > n and not at_least):
        raise ValueError(f"axes: {len(flat)} given, {'at least ' if at_least else ''}{n} needed ({what})")
    return flat[0].figure, flat, False


def _one_panel(ax, figsize):
    if ax is None:
        fig = _new_figure(figsize)
        return fig, fig.subplots(), True
    return ax.figure, ax, False


def _plain(text) -> str:
    """A user's name or label as plain text in a figure: its dollar signs escaped, so that
    matplotlib does not parse it as mathtext (``$\\frac{x$`` as a sensor name would stop the
    drawing with a ParseSyntaxException)."""
    return str(text).replace("$", r"\$")


def _finish(fig, path, title: str | None = "", owned: bool = True, dpi: int = 110, **title_kw):
    """Title, lay out (a figure made here), write (PNG, when ``path`` is given) and return it."""
    if title:
        fig.suptitle(_plain(title), **title_kw)
    if owned:
        fig.tight_layout()
    if path is not None:
        root = getattr(fig, "figure", None) or fig          # a SubFigure saves through its figure
        root.savefig(Path(path), dpi=dpi)
    return fig


def plot_responses(time: np.ndarray, channels: Sequence[tuple[str, str, np.ndarray]], *, axes=None,
                   title: str = "", path: str | Path | None = None):
    """One panel per channel against ``time`` (T,) s; ``channels`` is [(name, kind, values (T,)),
    ...]. ``axes``: one Axes per channel (default: a new figure, a column sharing the time axis);
    ``title``: the figure's title; ``path``: write the figure there (PNG, 110 dpi)."""
    n = len(channels)
    fig, panels, owned = _panels(axes, n, (8, 2.2 * n + 0.6), "one per channel", sharex=True)
    for ax, (name, kind, values) in zip(panels, channels):
        ax.plot(time, values, lw=1.0)
        ax.set_ylabel(f"{_plain(name)}\n[{UNITS.get(kind, '')}]")
        ax.grid(True, alpha=0.3)
    panels[-1].set_xlabel("time [s]")
    return _finish(fig, path, title, owned)


def plot_mode_shapes(bridge, descriptions: Sequence[str] | None = None, n: int = 6, *, axes=None,
                     title: str = "", path: str | Path | None = None):
    """The first ``n`` vertical mode shapes: contour maps on a plate deck, curves on a line.
    ``bridge``: a bridge model; ``descriptions``: a text per mode for the panel titles, e.g.
    :func:`vbident.bridge.modal.describe_modes` (default: the frequencies only). ``axes``: at least ``min(n, modes)`` Axes
    (the ones left over are switched off; default: a new figure, two columns); ``title``: the
    figure's title; ``path``: write the figure there (PNG, 110 dpi)."""
    n = min(n, bridge.n_modes)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, panels, owned = _panels(axes, n, (6.0 * cols, 2.8 * rows), "one per mode", at_least=True,
                                 nrows=rows, ncols=cols)
    xs = np.linspace(bridge.x_start, bridge.x_end, 121)
    f = bridge.frequencies_hz
    for k, ax in enumerate(panels):
        if k >= n:
            ax.axis("off")
            continue
        if bridge.y_range is None:
            ax.plot(xs, bridge.shapes_at(xs, 0 * xs)[:, k], lw=1.2)
            ax.axhline(0, color="0.6", lw=0.6)
            ax.set_xlabel("x [m]")
        else:
            ys = np.linspace(*bridge.y_range, 61)
            X, Y = np.meshgrid(xs, ys, indexing="ij")
            Z = bridge.shapes_at(X.ravel(), Y.ravel())[:, k].reshape(X.shape)
            lim = np.abs(Z).max() or 1.0
            ax.contourf(X, Y, Z, levels=np.linspace(-lim, lim, 21), cmap="RdBu_r")
            ax.contour(X, Y, Z, levels=[0.0], colors="k", linewidths=0.6)
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
        text = f"mode {k + 1}: {f[k]:.2f} Hz" + (f", {descriptions[k]}" if descriptions is not None else "")
        ax.set_title(text, fontsize=9)
    return _finish(fig, path, title, owned)


def plot_identification(time: np.ndarray, channels: Sequence[tuple[str, str, np.ndarray, np.ndarray]],
                        history: Sequence[float] | None = None, *, axes=None, title: str = "",
                        path: str | Path | None = None):
    """Measured versus reconstructed responses (the paper's Fig. 13) against ``time`` (T,) s, one
    panel per channel of ``channels`` [(name, kind, measured, reconstructed)], and the
    convergence ``history`` of the objective (the best J per generation / polish iteration;
    empty: an empty panel). ``axes``: one Axes per channel plus one for the history;
    ``title``: the figure's title; ``path``: write the figure there (PNG, 110 dpi)."""
    n = len(channels)
    fig, panels, owned = _panels(axes, n + 1, (8, 2.3 * (n + 1) + 0.4), "one per channel and one for the history")
    for ax, (name, kind, meas, rec) in zip(panels[:n], channels):
        ax.plot(time, meas, lw=0.9, color="0.55", label="measured")
        ax.plot(time, rec, lw=1.1, ls="--", color="C3", label="reconstructed")
        ax.set_ylabel(f"{_plain(name)}\n[{UNITS.get(kind, '')}]")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    ax = panels[n]
    h = np.maximum(np.asarray(history if history is not None else [], dtype=float), 1e-300)
    ax.semilogy(np.arange(1, h.size + 1), h, lw=1.2)
    ax.set_xlabel("generation / polish iteration")
    ax.set_ylabel("best objective J")
    ax.grid(True, alpha=0.3, which="both")
    return _finish(fig, path, title, owned)


def plot_sensitivity(result, *, axes=None, title: str = "", path: str | Path | None = None):
    """Figs. 5-7 of a :class:`vbident.sensitivity.SensitivityResult` in one figure: a panel per
    sensor with the nominal response (solid, black) and the response with each parameter raised
    (legend ``"<name> +10 %"``), and a bar chart of the relative changes
    ``||r_p - r_0|| / ||r_0||`` (percent, log scale) per sensor and parameter of ``result``.
    ``axes``: one Axes per sensor plus one for the bars; ``title``: the figure's title (on a new
    figure it defaults to the step); ``path``: write the figure there (PNG, 110 dpi)."""
    from matplotlib import rcParams

    S, P = len(result.sensor_names), len(result.parameters)
    if S == 0:
        raise ValueError("the sensitivity result has no sensors to plot")
    colours = rcParams["axes.prop_cycle"].by_key().get("color", ["C0", "C1", "C2", "C3"])
    fig, panels, owned = _panels(axes, S + 1, (8, 2.2 * S + 3.0), "one per sensor and one for the bars",
                                 gridspec_kw={"height_ratios": [1.0] * S + [1.1]})
    t = result.time
    for s, ax in enumerate(panels[:S]):
        ax.plot(t, result.nominal[s], color="k", lw=1.2, ls="-", label="nominal")
        for p, lab in enumerate(result.labels):
            ax.plot(t, result.perturbed[p, s], color=colours[p % len(colours)], lw=1.0,
                    ls=_STYLES[p % len(_STYLES)], label=f"{_plain(lab)} {_percent(result.step)}")
        kind = result.sensor_kinds[s]
        ax.set_ylabel(f"{_plain(result.sensor_names[s])} ({kind})\n[{UNITS.get(kind, '')}]", fontsize=9)
        ax.grid(True, alpha=0.3)
        if s == 0:
            ax.legend(fontsize=8, ncol=min(P + 1, 4), loc="best")
        elif owned:
            ax.sharex(panels[0])
        if s < S - 1 and owned:
            ax.tick_params(labelbottom=False)
    panels[S - 1].set_xlabel("time [s]")

    bar = panels[S]
    rel = 100.0 * result.relative_change
    width = 0.8 / max(P, 1)
    xs = np.arange(S)
    finite = rel[np.isfinite(rel) & (rel > 0)]
    for p, lab in enumerate(result.labels):
        heights = np.where(np.isfinite(rel[p]), rel[p], 0.0)
        pos = xs - 0.4 + width * (p + 0.5)
        bar.bar(pos, heights, width=width, color=colours[p % len(colours)], label=_plain(lab))
        for x, h in zip(pos, rel[p]):
            if np.isfinite(h):
                bar.annotate(f"{h:.2g}", (x, h if h > 0 else 0.0), ha="center", va="bottom", fontsize=7,
                             xytext=(0, 1), textcoords="offset points")
    if finite.size and finite.max() / finite.min() > 20:
        bar.set_yscale("log")
        bar.set_ylim(finite.min() / 3, finite.max() * 10 ** (0.35 * np.log10(finite.max() / finite.min())))
    elif finite.size:
        bar.set_ylim(0.0, finite.max() * 1.45)       # room for the legend above the bars
    bar.set_xticks(xs, [f"{_plain(n)}\n({k})" for n, k in zip(result.sensor_names, result.sensor_kinds)], fontsize=8)
    bar.set_ylabel(r"$\|r_p - r_0\| / \|r_0\|$ [%]", fontsize=9)
    bar.set_title(f"relative change of each response with the parameter {_percent(result.step)}", fontsize=9)
    bar.grid(True, axis="y", alpha=0.3)
    bar.legend(fontsize=8, ncol=min(P, 4), loc="upper right")
    if owned:
        title = title or f"sensitivity: each parameter {_percent(result.step)}, the others nominal"
    return _finish(fig, path, title, owned)


def _corner_size(K: int) -> float:
    """The side (inches) of the figure corner.corner makes for K parameters (its layout)."""
    factor, lbdim, trdim, whspace = 2.0, 1.0, 0.4, 0.05
    return lbdim + factor * K + factor * (K - 1.0) * whspace + trdim


def plot_corner(posterior, truths: Sequence[float | None] | None = None, *, fig=None, title: str | None = None,
                path: str | Path | None = None):
    """Pairwise marginals of a :class:`vbident.identify.posterior.Posterior` (the corner package)
    ``posterior`` with the 95 % interval; ``truths`` (one per parameter) marked when every one
    is known. ``fig``: an empty figure or one with K x K axes for K parameters (default: a new
    figure of corner's size); ``title``: the figure's title; ``path``: write the figure there
    (PNG, 80 dpi). At most 20,000 samples are drawn (evenly thinned)."""
    import corner

    labels = [_plain(f"v{v}.{n}") for v, n in posterior.names]
    samples = posterior.samples
    if samples.shape[0] > 20000:
        samples = samples[np.linspace(0, samples.shape[0] - 1, 20000).astype(int)]
    if fig is None:
        side = _corner_size(samples.shape[1])
        fig = _new_figure((side, side))
    fig = corner.corner(samples, fig=fig, labels=labels, quantiles=[0.025, 0.5, 0.975],
                        truths=truths if truths and all(t is not None for t in truths) else None,
                        label_kwargs={"fontsize": 8}, title_kwargs={"fontsize": 7}, show_titles=True,
                        title_fmt=".4g")
    return _finish(fig, path, title, owned=False, dpi=80, fontsize=9)


def _param_label(row: dict, table: str) -> str:
    return f"v{row['vehicle']}.{row['parameter']}" if table in ("6", "7") else row["parameter"]


def plot_reproduction_table(rows: Sequence[dict], table: str, *, ax=None, path: str | Path | None = None):
    """One table of ``vbident reproduce``: identified / true per case and response (bars, one
    per parameter; vehicle-prefixed for Tables 6 and 7). ``rows``: the rows of results.json
    (the rows of other tables than ``table`` are skipped); ``ax``: the Axes to draw into
    (default: a new figure); ``path``: write the figure there (PNG, 100 dpi)."""
    sub = [r for r in rows if r["table"] == table and r["true"]]
    labels = list(dict.fromkeys((r["case"], r["response"]) for r in sub))      # in order of appearance
    params = list(dict.fromkeys(_param_label(r, table) for r in sub))
    fig, ax, owned = _one_panel(ax, (max(6, 0.5 * len(labels) * len(params) / 2 + 3), 3.6))
    width = 0.8 / max(len(params), 1)
    for j, p in enumerate(params):
        ratio = []
        for lab in labels:
            hit = [r for r in sub if (r["case"], r["response"]) == lab and _param_label(r, table) == p]
            ratio.append(hit[0]["identified"] / hit[0]["true"] if hit else np.nan)
        ax.bar(np.arange(len(labels)) + j * width, ratio, width, label=p)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(np.arange(len(labels)) + 0.4 - width / 2)
    ax.set_xticklabels([f"{c}\n{r}" for c, r in labels], fontsize=7)
    ax.set_ylabel("identified / true")
    ax.set_title(f"Table {table}", fontsize=10)
    ax.legend(fontsize=6, ncol=min(len(params), 5))
    return _finish(fig, path, "", owned, dpi=100)


def plot_gross_weights(weights_N: Sequence[float], *, ax=None, path: str | Path | None = None):
    """Histogram of the identified gross vehicle weights ``weights_N`` (N, drawn in kN; the
    ``vbident report`` figure). ``ax``: the Axes to draw into (default: a new figure);
    ``path``: write the figure there (PNG, 110 dpi)."""
    fig, ax, owned = _one_panel(ax, (6, 3))
    ax.hist([w / 1e3 for w in weights_N], bins=20, color="C0", alpha=0.8)
    ax.set_xlabel("identified gross vehicle weight [kN]")
    ax.set_ylabel("vehicles")
    return _finish(fig, path, "", owned)


def plot_weight_errors(errors_pct: Sequence[float], bwim_errors_pct: Sequence[float] = (),
                       bwim_label: str = "B-WIM", *, ax=None, path: str | Path | None = None):
    """Histograms of the gross-weight errors (%) of vbident, ``errors_pct``, and, when given, of
    the B-WIM estimate, ``bwim_errors_pct`` (legend ``bwim_label``; the ``vbident report``
    figure). ``ax``: the Axes to draw into (default: a new figure); ``path``: write the figure
    there (PNG, 110 dpi)."""
    fig, ax, owned = _one_panel(ax, (6, 3))
    ax.hist(list(errors_pct), bins=20, alpha=0.7, label="vbident")
    if len(bwim_errors_pct):
        ax.hist(list(bwim_errors_pct), bins=20, alpha=0.5, label=bwim_label)
    ax.set_xlabel("gross weight error [%]")
    ax.legend()
    return _finish(fig, path, "", owned)
