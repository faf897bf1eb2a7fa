"""Response files (CSV): header ``time,<sensor>,...``; time in s, one column per sensor in SI."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vbident.errors import DataFileError, InputError


def write_responses_csv(path: str | Path, time: np.ndarray, names, values: np.ndarray,
                        extra: dict[str, np.ndarray] | None = None) -> Path:
    """Write ``values`` (S, T) with their ``names`` beside ``time`` (T,); ``extra`` adds columns.

    Refused, and nothing written (:class:`~vbident.errors.InputError`): a column name that would
    break the header (a comma, a quote or a line break), and a column with non-finite values --
    a simulation whose inputs overflow must not leave a file of NaN behind."""
    cols = [np.asarray(time, dtype=float)] + [np.asarray(v, dtype=float) for v in values]
    header = ["time"] + [str(n) for n in names]
    for k, v in (extra or {}).items():
        header.append(str(k))
        cols.append(np.asarray(v, dtype=float))
    path = Path(path)
    for name in header:
        if any(c in name for c in ',"\r\n') or not name.isprintable():
            raise InputError(f"{path}: column name {name[:80]!r} is not allowed in a CSV header "
                             f"(no commas, quotes, line breaks or control characters)")
    for name, col in zip(header, cols):
        if not np.all(np.isfinite(col)):
            raise InputError(f"{path}: column {name[:80]!r} has non-finite values (NaN or inf): the "
                             f"simulation overflowed -- check the magnitudes of the inputs (SI units); "
                             f"nothing was written")
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(header), comments="",
               fmt="%.10e")
    return path


def read_two_columns(path: str | Path, columns: tuple[str, str], what: str, min_rows: int = 2):
    """Read a two-column numeric CSV with exactly the header ``columns``; the first column must
    be strictly increasing and every value finite. Returns the two columns; every problem is a
    DataFileError naming ``what``, the file and the column."""
    path = Path(path)
    label = f"{what} {str(path)!r}"
    if not path.is_file():
        raise DataFileError(f"{label} does not exist")
    with open(path, newline="") as fh:
        header = [h.strip() for h in fh.readline().strip().split(",")]
    if header != list(columns):
        raise DataFileError(f"{label}: header must be '{','.join(columns)}', got {','.join(header)!r}")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise DataFileError(f"{label}: {exc}") from None
    if data.shape[1] != 2 or data.shape[0] < min_rows:
        raise DataFileError(f"{label}: needs at least {min_rows} rows of {','.join(columns)}")
    a, b = data[:, 0], data[:, 1]
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise DataFileError(f"{label}: {columns[0]} and {columns[1]} must be finite numbers")
    if np.any(np.diff(a) <= 0):
        raise DataFileError(f"{label}: column {columns[0]!r} must be strictly increasing")
    return a, b
