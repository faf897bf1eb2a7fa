"""Figures. matplotlib is imported lazily and drawn off-screen (Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

UNITS = {"displacement": "m", "acceleration": "m/s²", "strain": "–"}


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
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
