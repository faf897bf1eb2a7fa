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


MAX_PROFILE_BYTES = 200_000_000
"""A two-column profile file larger than this is refused before it is read."""


def read_two_columns(path: str | Path, columns: tuple[str, str], what: str, min_rows: int = 2):
    """Read a two-column numeric CSV with exactly the header ``columns``; the first column must
    be strictly increasing and every value finite. Returns the two columns; every problem is a
    DataFileError naming ``what``, the file, the line and column and the value found (cut).

    The file is UTF-8 (a byte-order mark is accepted), at most :data:`MAX_PROFILE_BYTES`; blank
    lines, spaces around cells and CRLF line ends are accepted. A missing file, a folder, a FIFO
    or device, an unreadable file, a file that is not UTF-8 text, a wrong header, a row of other
    than two cells and a cell that is not a plain finite number (``nan``, ``inf``, ``1e999``,
    ``1_000``) are refused."""
    from vbident.errors import decoded_text, read_input_file, shown, shown_path
    path = Path(path)
    label = f"{what} {shown_path(path)}"
    raw = read_input_file(path, what, MAX_PROFILE_BYTES)
    text = decoded_text(raw, label, f"a CSV text file with the header {','.join(columns)}")
    del raw
    lines = text.splitlines()
    rows = [(i + 1, line) for i, line in enumerate(lines) if line.strip()]
    if not rows:
        raise DataFileError(f"{label}: the file is empty; the header must be '{','.join(columns)}'")
    header_line, first = rows[0]
    header = [h.strip() for h in first.split(",")]
    if header != list(columns):
        raise DataFileError(f"{label}: header must be '{','.join(columns)}', got {shown(first.strip())}")
    a = np.empty(len(rows) - 1)
    b = np.empty(len(rows) - 1)
    for k, (n, line) in enumerate(rows[1:]):
        cells = line.split(",")
        if len(cells) != 2:
            raise DataFileError(f"{label}: line {n} has {len(cells)} cells, not 2 ({','.join(columns)})")
        for col, cell, out in ((columns[0], cells[0], a), (columns[1], cells[1], b)):
            c = cell.strip()
            try:
                v = float(c) if "_" not in c else None
            except ValueError:
                v = None
            if v is None:
                raise DataFileError(f"{label}: line {n}, column {col!r}: {shown(c) if c else 'an empty cell'} "
                                    f"is not a number")
            if not np.isfinite(v):
                raise DataFileError(f"{label}: line {n}, column {col!r}: {shown(c)} is not a finite number "
                                    f"(NaN, inf and values beyond 1.8e308 are not allowed)")
            out[k] = v
    if a.size < min_rows:
        raise DataFileError(f"{label}: needs at least {min_rows} rows of {','.join(columns)}, has {a.size}")
    bad = np.flatnonzero(np.diff(a) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise DataFileError(f"{label}: line {rows[i + 1][0]}, column {columns[0]!r}: {float(a[i])!r} does not "
                            f"come after {float(a[i - 1])!r}; column {columns[0]!r} must be strictly increasing")
    return a, b
