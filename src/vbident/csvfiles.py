"""Response files (CSV): header ``time,<sensor>,...``; time in s, one column per sensor in SI."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_responses_csv(path: str | Path, time: np.ndarray, names, values: np.ndarray,
                        extra: dict[str, np.ndarray] | None = None) -> Path:
    """Write ``values`` (S, T) with their ``names`` beside ``time`` (T,); ``extra`` adds columns."""
    cols = [np.asarray(time, dtype=float)] + [np.asarray(v, dtype=float) for v in values]
    header = ["time"] + list(names)
    for k, v in (extra or {}).items():
        header.append(k)
        cols.append(np.asarray(v, dtype=float))
    path = Path(path)
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(header), comments="",
               fmt="%.10e")
    return path
