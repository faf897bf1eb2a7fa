"""Measured bridge responses (CSV): read, check and resample onto the simulation's time base.

The layout is the one ``vbident simulate`` writes (docs/scenario.md, "Response files (CSV)"): a
header ``time,<channel>,...``, then one row per sample; ``time`` in s from the scenario's
t = 0, every channel in SI units (m, m/s^2, strain). Columns the caller does not ask for are
allowed and ignored (they are not even parsed). Spaces after commas, a trailing newline, blank
lines, a UTF-8 byte-order mark and CRLF line ends are accepted. The file is read with the
``csv`` module; nothing is evaluated or unpickled.

Every problem with the file raises :class:`vbident.errors.DataFileError` with a message that
names the file, the column (and row, where there is one), the value found and what is allowed.
Rows are counted as lines of the file, the header being line 1.

Resampling
    Each wanted channel is interpolated linearly (:func:`numpy.interp`) onto the simulation's
    output times. The file's time range must cover the simulated one, with a tolerance of half
    of the file's (median) sample interval at each end; inside that tolerance the end values
    are held. There is **no anti-alias filter**: when the file is sampled more finely than the
    simulation, the samples are simply interpolated at the simulation times (content above
    the simulation's Nyquist frequency is not removed; the simulation does not resolve it
    either). When the file's sample interval is more than 1.5 times the simulation's dt, a
    :class:`MeasuredDataWarning` says that the data is coarser than the simulation, so that
    accelerations and peaks in the interpolated data are smoothed.

Units sanity check (when ``kinds`` are given)
    The RMS of each resampled channel is compared with plausible magnitudes for a road bridge
    under traffic:

    ============  ==================  =======
    kind          plausible RMS       unit
    ============  ==================  =======
    displacement  1e-6 .. 0.2         m
    acceleration  1e-4 .. 50          m/s^2
    strain        1e-8 .. 5e-3        (m/m)
    ============  ==================  =======

    An RMS outside its range by a factor of more than 30 (``UNIT_ERROR_FACTOR``) is an error,
    naming the likely unit mistake when one fits (displacement in millimetres or micrometres,
    acceleration in mm/s^2, strain in microstrain or percent); an RMS outside its range by
    less than that gives a :class:`MeasuredDataWarning`.

A channel that is zero everywhere (in the file, or over the simulated duration) is refused:
it carries no information and cannot be fitted.
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vbident.errors import DataFileError, shown, shown_path
from vbident.sensors import SENSOR_KINDS

__all__ = ["Measured", "MeasuredDataWarning", "read_measured_csv", "PLAUSIBLE_RMS",
           "UNIT_ERROR_FACTOR", "COARSE_FACTOR"]

#: Plausible RMS of each kind of channel for a road bridge under traffic, (low, high), SI units.
PLAUSIBLE_RMS: dict[str, tuple[float, float]] = {
    "displacement": (1e-6, 0.2),
    "acceleration": (1e-4, 50.0),
    "strain": (1e-8, 5e-3),
}
#: An RMS outside ``PLAUSIBLE_RMS`` by more than this factor is an error (less: a warning).
UNIT_ERROR_FACTOR = 30.0
#: A file sample interval more than this many simulation dt gives a coarse-data warning.
COARSE_FACTOR = 1.5

_SI_UNIT = {"displacement": "m", "acceleration": "m/s^2", "strain": "m/m"}
# likely unit mistakes when the values are too large: (description, advice, factor to SI)
_LIKELY_MISTAKES = {
    "displacement": [("millimetres", "convert to metres (multiply by 1e-3)", 1e-3),
                     ("micrometres", "convert to metres (multiply by 1e-6)", 1e-6)],
    "acceleration": [("mm/s^2", "convert to m/s^2 (multiply by 1e-3)", 1e-3)],
    "strain": [("microstrain", "multiply by 1e-6", 1e-6),
               ("percent", "multiply by 1e-2", 1e-2)],
}


class MeasuredDataWarning(UserWarning):
    """Measured data that can be used but looks doubtful (coarse sampling, odd magnitudes)."""


@dataclass(frozen=True)
class Measured:
    """Measured responses resampled onto the simulation's output times."""

    time: np.ndarray            # (T,) the simulation's output times the data was resampled to
    names: tuple[str, ...]      # channel names, in the order asked for
    values: np.ndarray          # (S, T)
    source: str                 # file path, for messages
    original_dt: float          # the file's median sample interval


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _check_time_base(time) -> np.ndarray:
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"time must be a 1-D array of at least 2 output times, "
                         f"got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("time must be finite and strictly increasing")
    return t


def _check_kinds(names: tuple[str, ...], kinds) -> tuple[str, ...] | None:
    if kinds is None:
        return None
    kinds = tuple(kinds)
    if len(kinds) != len(names):
        raise ValueError(f"kinds has {len(kinds)} entries but names has {len(names)}")
    for k in kinds:
        if k not in SENSOR_KINDS:
            raise ValueError(f"kind {k!r} is not one of {', '.join(SENSOR_KINDS)}")
    return kinds


MAX_MEASURED_BYTES = 2_000_000_000
"""A measured-responses file larger than this is refused before it is read."""


def _read_text(path: Path, where: str) -> str:
    from vbident.errors import decoded_text, read_input_file
    raw = read_input_file(path, "measured responses file", MAX_MEASURED_BYTES)
    return decoded_text(raw, where, "a CSV text file 'time,<channel>,...'")


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _parse_header(header: list[str], where: str) -> list[str]:
    cols = [h.strip() for h in header]
    if all(_is_number(c) for c in cols if c):
        raise DataFileError(
            f"{where}: has no header: the first line is {shown(','.join(cols))}; the first line must be "
            f"the header 'time,<channel>,...'")
    if not cols or cols[0] != "time":
        first = cols[0] if cols else ""
        hint = ""
        if first.lstrip("#").strip() == "time":
            hint = " (remove the leading '#')"
        elif first.lower() == "time" or first.lower().startswith("time"):
            hint = " (the first column must be named exactly 'time', in s)"
        raise DataFileError(
            f"{where}: the first column of the header must be 'time', got {shown(first)}{hint}; "
            f"the header must be 'time,<channel>,...'")
    for i, c in enumerate(cols):
        if c == "":
            raise DataFileError(f"{where}: header column {i + 1} has an empty name; "
                                f"every column needs a name")
    seen: dict[str, int] = {}
    for i, c in enumerate(cols):
        if c in seen:
            raise DataFileError(
                f"{where}: column name {shown(c)} appears twice in the header (columns {seen[c] + 1} "
                f"and {i + 1}); column names must be unique")
        seen[c] = i
    return cols


def _missing_channel(name: str, cols: list[str], where: str) -> DataFileError:
    present = ", ".join(shown(c, 40) for c in cols[:20]) + (f", ... ({len(cols)} columns)" if len(cols) > 20 else "")
    close = difflib.get_close_matches(name, cols[1:], n=1) if len(name) <= 100 else []
    hint = f"; did you mean {shown(close[0])}?" if close else ""
    return DataFileError(f"{where}: no column {shown(name)} (a sensor of the scenario); the columns "
                         f"are {present}{hint}")


def _to_float_column(cells: list[str], lines: list[int], col: str, where: str) -> np.ndarray:
    values = np.empty(len(cells))
    try:
        if any("_" in c for c in cells):
            raise ValueError("an underscore")            # float() takes 1_000; a CSV number does not
        values[:] = np.array(cells, dtype=float)
    except ValueError:
        for i, (cell, line) in enumerate(zip(cells, lines)):
            try:
                if "_" in cell:
                    raise ValueError(cell)
                values[i] = float(cell)
            except (TypeError, ValueError):
                what = shown(cell) if cell else "an empty cell"
                raise DataFileError(
                    f"{where}: line {line}, column {shown(col)}: {what} is not a number; every "
                    f"cell of 'time' and of the wanted channels must be a number") from None
    bad = ~np.isfinite(values)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise DataFileError(
            f"{where}: line {lines[i]}, column {shown(col)}: value {shown(cells[i])} is not finite; NaN and "
            f"inf are not allowed in 'time' or in a wanted channel, nor values beyond 1.8e308 (fill or cut the gap)")
    return values


def _check_units(name: str, kind: str, rms: float, where: str) -> None:
    lo, hi = PLAUSIBLE_RMS[kind]
    unit = _SI_UNIT[kind]
    if lo <= rms <= hi:
        return
    rng = f"{_fmt(lo)} .. {_fmt(hi)} {unit}"
    with np.errstate(divide="ignore", over="ignore"):
        factor = float(np.float64(lo) / rms) if rms < lo else float(np.float64(rms) / hi)   # rms may be 0 or 1e-200
    mistake = None
    if rms > hi:
        for desc, advice, to_si in _LIKELY_MISTAKES[kind]:
            if lo <= rms * to_si <= hi:
                mistake = desc, advice
                break
    if factor <= UNIT_ERROR_FACTOR:
        maybe = f" (if the values are in {mistake[0]}: {mistake[1]})" if mistake else ""
        warnings.warn(
            f"{where}: column {shown(name)} ({kind}) has RMS {_fmt(rms)}, outside the plausible range "
            f"{rng} for a road bridge under traffic; check that it is in {unit}{maybe}",
            MeasuredDataWarning, stacklevel=3)
        return
    if rms > hi:
        if mistake:
            desc, advice = mistake
            raise DataFileError(
                f"{where}: column {shown(name)} ({kind}) has RMS {_fmt(rms)}, far above the "
                f"plausible range {rng}: values look like {desc}: {advice}")
        raise DataFileError(
            f"{where}: column {shown(name)} ({kind}) has RMS {_fmt(rms)}, far above the plausible "
            f"range {rng}; the values must be in {unit} (check the units and the sensor kind)")
    raise DataFileError(
        f"{where}: column {shown(name)} ({kind}) has RMS {_fmt(rms)}, far below the plausible range "
        f"{rng}; the values must be in {unit} (check the units, the sensor kind, and that the "
        f"channel is not just noise)")


def measured_time_span(path) -> tuple[float, float]:
    """First and last time (s) of a measured-responses CSV (the same checks of the file and its
    'time' column as :func:`read_measured_csv`)."""
    path = Path(path)
    where = f"measured responses {shown_path(path)}"
    text = _read_text(path, where)
    reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
    try:
        rows = [(reader.line_num, row) for row in reader if row and any(c.strip() for c in row)]
    except csv.Error as exc:
        raise DataFileError(f"{where}: line {reader.line_num}: not valid CSV ({exc})") from None
    if not rows:
        raise DataFileError(f"{where}: the file is empty; expected a header 'time,<channel>,...' and at least 3 rows")
    cols = _parse_header(rows[0][1], where)
    i = cols.index("time")
    body = [(n, r) for n, r in rows[1:] if len(r) > i]
    t = _to_float_column([r[i].strip() for _, r in body], [n for n, _ in body], "time", where)
    if t.size < 3:
        raise DataFileError(f"{where}: has {t.size} data rows; at least 3 are needed")
    return float(t[0]), float(t[-1])


def read_measured_csv(path, names: Sequence[str], time: np.ndarray, *,
                      kinds: Sequence[str] | None = None) -> Measured:
    """Read measured responses from a CSV file and resample channels onto the simulation's times.

    Parameters
    ----------
    path : str or Path
        The CSV file: a header ``time,<channel>,...`` and one row per sample (SI units).
    names : sequence of str
        The wanted channels (the sensor names of a scenario), returned in that order; other
        columns of the file are ignored.
    time : ndarray, shape (T,)
        The simulation's output time base (equally spaced, from 0).
    kinds : sequence of str, optional
        ``"displacement"``, ``"acceleration"`` or ``"strain"`` per name: enables the units
        sanity check described in the module docstring.

    Returns
    -------
    Measured
        ``values`` (S, T) on ``time``, the channel ``names``, the file's sample interval.

    Resampling is linear interpolation (:func:`numpy.interp`) with no anti-alias filter: data
    finer than the simulation is interpolated at the simulation times as it is; data more than
    1.5 times coarser gives a :class:`MeasuredDataWarning` (accelerations and peaks are
    smoothed). Problems with the file raise :class:`~vbident.errors.DataFileError`; a bad
    ``time``, ``names`` or ``kinds`` argument raises :class:`ValueError`.
    """
    path = Path(path)
    names = tuple(str(n) for n in names)
    t_sim = _check_time_base(time)
    kinds = _check_kinds(names, kinds)
    where = f"measured responses {shown_path(path)}"

    text = _read_text(path, where)
    if not text.strip():
        raise DataFileError(f"{where}: the file is empty; expected a header 'time,<channel>,...' "
                            f"and at least 3 rows")

    reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
    header = None
    header_line = 0
    try:
        for row in reader:
            if row and any(c.strip() for c in row):
                header, header_line = row, reader.line_num
                break
        if header is None:                          # only separators and blank cells
            raise DataFileError(f"{where}: has no header and no values (only commas and blanks); "
                                f"expected a header 'time,<channel>,...' and at least 3 rows")
        cols = _parse_header(header, where)
        index = {c: i for i, c in enumerate(cols)}
        for n in names:
            if n not in index:
                raise _missing_channel(n, cols, where)
        wanted = ["time"] + [n for n in dict.fromkeys(names)]
        cells: dict[str, list[str]] = {c: [] for c in wanted}
        lines: list[int] = []
        for row in reader:
            if not row or not any(c.strip() for c in row):
                continue
            if len(row) != len(cols):
                raise DataFileError(
                    f"{where}: line {reader.line_num} has {len(row)} cells but the header "
                    f"(line {header_line}) has {len(cols)} columns; every row needs one cell "
                    f"per column")
            lines.append(reader.line_num)
            for c in wanted:
                cells[c].append(row[index[c]].strip())
    except csv.Error as exc:
        raise DataFileError(f"{where}: line {reader.line_num}: not valid CSV ({exc})") from None

    data = {c: _to_float_column(cells[c], lines, c, where) for c in wanted}
    t_file = data["time"]
    if t_file.size < 3:
        raise DataFileError(f"{where}: has {t_file.size} data rows; at least 3 are needed")
    dt_steps = np.diff(t_file)
    if np.any(dt_steps <= 0):
        i = int(np.argmax(dt_steps <= 0)) + 1
        raise DataFileError(
            f"{where}: line {lines[i]}, column 'time': {_fmt(t_file[i])} s does not come after "
            f"{_fmt(t_file[i - 1])} s (line {lines[i - 1]}); time must be strictly increasing")
    dt_file = float(np.median(dt_steps))

    tol = 0.5 * dt_file
    if t_file[0] > t_sim[0] + tol or t_file[-1] < t_sim[-1] - tol:
        raise DataFileError(
            f"{where}: column 'time' covers {_fmt(t_file[0])} .. {_fmt(t_file[-1])} s but the "
            f"simulation needs {_fmt(t_sim[0])} .. {_fmt(t_sim[-1])} s; the file must cover the "
            f"simulated duration (tolerance half its sample interval, {_fmt(tol)} s, at each end)")

    dt_sim = float(np.median(np.diff(t_sim)))
    if dt_file > COARSE_FACTOR * dt_sim:
        warnings.warn(
            f"{where}: sample interval {_fmt(dt_file)} s is {dt_file / dt_sim:.3g} times the "
            f"simulation's dt {_fmt(dt_sim)} s: the data is coarser than the simulation, so "
            f"linear interpolation smooths it and accelerations and peaks may be underestimated",
            MeasuredDataWarning, stacklevel=2)

    values = np.empty((len(names), t_sim.size))
    for s, n in enumerate(names):
        col = data[n]
        if not np.any(col):
            raise DataFileError(
                f"{where}: column {shown(n)} is zero in every row; a constant-zero channel carries no "
                f"information and cannot be fitted (remove the sensor or fix the channel)")
        with np.errstate(all="ignore"):
            values[s] = np.interp(t_sim, t_file, col)
        if not np.all(np.isfinite(values[s])):
            raise DataFileError(
                f"{where}: column {shown(n)} has values of up to {_fmt(float(np.max(np.abs(col))))}, too large to "
                f"interpolate in floating point (a channel is in SI units: m, m/s^2 or m/m)")
        if not np.any(values[s]):
            raise DataFileError(
                f"{where}: column {shown(n)} is zero over the simulated duration {_fmt(t_sim[0])} .. "
                f"{_fmt(t_sim[-1])} s; a constant-zero channel cannot be fitted")
        if kinds is not None:
            rms = math.sqrt(float(np.mean(values[s] ** 2)))
            _check_units(n, kinds[s], rms, where)

    return Measured(time=t_sim.copy(), names=names, values=values, source=str(path),
                    original_dt=dt_file)
