"""Figures. matplotlib is imported lazily and drawn off-screen (Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

UNITS = {"displacement": "m", "acceleration": "m/s²", "strain": "–"}


def _save(fig, path: str | Path, title: str = "") -> Path:
    """Title, lay out, write (PNG, 110 dpi) and close a figure."""
    import matplotlib.pyplot as plt
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_responses(path: str | Path, time: np.ndarray, channels: list[tuple[str, str, np.ndarray]],
                   title: str = "") -> Path:
    """One panel per channel; ``channels`` is [(name, kind, values (T,)), ...]."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(channels)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for ax, (name, kind, values) in zip(axes[:, 0], channels):
        ax.plot(time, values, lw=1.0)
        ax.set_ylabel(f"{name}\n[{UNITS.get(kind, '')}]")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, path, title)


def plot_mode_shapes(path: str | Path, bridge, descriptions: list[str], n: int = 6) -> Path:
    """The first ``n`` vertical mode shapes: contour maps on a plate deck, curves on a line."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = min(n, bridge.n_modes)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.0 * cols, 2.8 * rows), squeeze=False)
    xs = np.linspace(bridge.x_start, bridge.x_end, 121)
    f = bridge.frequencies_hz
    for k in range(rows * cols):
        ax = axes.flat[k]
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
        ax.set_title(f"mode {k + 1}: {f[k]:.2f} Hz, {descriptions[k]}", fontsize=9)
    return _save(fig, path)


def plot_identification(path: str | Path, time: np.ndarray, channels: list[tuple[str, str, np.ndarray, np.ndarray]],
                        history: list[float], title: str = "") -> Path:
    """Measured versus reconstructed responses (the paper's Fig. 13), one panel per channel
    [(name, kind, measured, reconstructed)], and the convergence history of the objective."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(channels)
    fig, axes = plt.subplots(n + 1, 1, figsize=(8, 2.3 * (n + 1) + 0.4), squeeze=False)
    for ax, (name, kind, meas, rec) in zip(axes[:n, 0], channels):
        ax.plot(time, meas, lw=0.9, color="0.55", label="measured")
        ax.plot(time, rec, lw=1.1, ls="--", color="C3", label="reconstructed")
        ax.set_ylabel(f"{name}\n[{UNITS.get(kind, '')}]")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    ax = axes[n, 0]
    h = np.maximum(np.asarray(history, dtype=float), 1e-300)
    ax.semilogy(np.arange(1, h.size + 1), h, lw=1.2)
    ax.set_xlabel("generation / polish iteration")
    ax.set_ylabel("best objective J")
    ax.grid(True, alpha=0.3, which="both")
    return _save(fig, path, title)
