"""Modal files: the ``.npz`` layout of docs/scenario.md, a CSV layout, and ANSYS MAPDL modal results.

* :func:`read_modal_npz` / :func:`write_modal_npz`: the ``.npz`` file below (SI).
* :func:`read_modal_csv` / :func:`write_modal_csv`: ``nodes.csv``, ``modes.csv``, ``shapes.csv``
  and optionally ``quads.csv``, in any of :data:`LENGTH_UNITS` / :data:`MASS_UNITS`
  (docs/modal-files.md).
* :func:`read_ansys_rst`: the modes of an ANSYS modal analysis (``.rst``) on the deck surface,
  through the optional extra ``vbident[ansys]`` (ansys-mapdl-reader).

| key              | shape  | meaning                                                          |
|------------------|--------|------------------------------------------------------------------|
| frequencies_hz   | (m,)   | natural frequencies, ascending (Hz)                              |
| damping_ratios   | (m,)   | modal damping ratios                                             |
| x, y             | (n,)   | deck-surface node coordinates (m)                                |
| shapes           | (n, m) | vertical displacement of each mass-normalised mode               |
| strain_shapes    | (n, m) | optional: bottom longitudinal strain of each mode at the nodes   |
| quads            | (k, 4) | optional: deck elements, node indices counter-clockwise          |

Files are read with ``allow_pickle=False``: nothing in a modal file is executed.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from vbident.bridge.modal import ModalBridge
from vbident.errors import DataFileError, decoded_text, read_input_file, shown, shown_path

REQUIRED = ("frequencies_hz", "damping_ratios", "x", "y", "shapes")
OPTIONAL = ("strain_shapes", "quads")


def write_modal_npz(path: str | Path, bridge) -> Path:
    """Write a bridge's modes to ``path`` (.npz). A :class:`BeamBridge` is sampled first
    with :meth:`BeamBridge.to_modal`."""
    if not isinstance(bridge, ModalBridge):
        bridge = bridge.to_modal()
    arrays = {k: getattr(bridge, k) for k in REQUIRED}
    for k in OPTIONAL:
        if getattr(bridge, k) is not None:
            arrays[k] = getattr(bridge, k)
    path = Path(path)
    np.savez(path, **arrays)
    return path


def read_modal_npz(path: str | Path, *, bottom_fibre: float | None = None) -> ModalBridge:
    """Read the modal file at ``path`` (the ``.npz`` layout of docs/modal-files.md); every
    problem is a :class:`DataFileError` naming the file and key. ``bottom_fibre`` (m): for a
    line deck without ``strain_shapes``, the distance from the neutral axis to the bottom fibre
    (strain = bottom_fibre x curvature; :class:`ModalBridge`); None: no strain from curvature."""
    path = Path(path)
    name = f"modal file {shown_path(path)}"
    raw = read_input_file(path, "modal file", MAX_MODAL_BYTES)
    if raw[:4] != b"PK\x03\x04":
        raise DataFileError(f"{name} is not a .npz file (a .npz is a zip archive "
                            "of arrays, as written by numpy.savez or vbident.write_modal_npz)")
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except Exception as exc:  # noqa: BLE001 - a corrupt zip or member: zipfile, zlib, numpy errors
        raise DataFileError(f"{name} is not a readable .npz file ({type(exc).__name__}: "
                            f"{str(exc)[:200]})") from None
    del raw
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise DataFileError(f"{name} lacks the key(s) {', '.join(missing)} "
                            f"(required: {', '.join(REQUIRED)}; optional: {', '.join(OPTIONAL)})")
    unknown = sorted(set(arrays) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        raise DataFileError(f"{name} has unknown key(s) {', '.join(shown(k, 40) for k in unknown[:10])} "
                            f"(allowed: {', '.join(REQUIRED + OPTIONAL)})")
    for key, a in arrays.items():
        kinds = "iu" if key == "quads" else "iuf"
        if a.dtype.kind not in kinds:
            allowed = "integers" if key == "quads" else "real numbers (float or integer)"
            raise DataFileError(f"{name}: {key} has dtype {a.dtype} (allowed: {allowed})")
        if key != "quads" and not np.all(np.isfinite(a)):
            raise DataFileError(f"{name}: {key} contains NaN or infinite values")
    return _checked_bridge(name, arrays["frequencies_hz"], arrays["damping_ratios"], arrays["x"], arrays["y"],
                           arrays["shapes"], arrays.get("strain_shapes"), arrays.get("quads"), bottom_fibre)


MAX_COORDINATE = 1e7
"""Largest node coordinate of a modal file (m): farther is a unit mistake."""
MAX_MODAL_BYTES = 4_000_000_000
"""A modal file larger than this is refused before it is read."""


def _checked_bridge(name: str, freq, damp, x, y, shapes, strain, quads, bottom_fibre) -> ModalBridge:
    """The :class:`ModalBridge` of a file's arrays, or a DataFileError naming the file: its
    checks, and the interpolation of the shapes (splines on a line deck, elements on a plate)
    evaluated once at the nodes, which must give finite values (a file of 1e300 shapes, or nodes
    1e-300 m apart, would otherwise give NaN in the simulation)."""
    for key, v in (("x", x), ("y", y)):
        v = np.asarray(v)
        if v.size and v.dtype.kind in "iuf" and np.nanmax(np.abs(v)) > MAX_COORDINATE:
            raise DataFileError(f"{name}: {key} has a node at {shown(float(np.nanmax(np.abs(v))))} m from the origin "
                                f"(allowed: |{key}| <= {MAX_COORDINATE:g} m; check the length unit)")
    if bottom_fibre is not None:
        bf = float(bottom_fibre)
        if not (np.isfinite(bf) and bf > 0):
            raise DataFileError(f"{name}: bottom_fibre = {shown(bottom_fibre)} (allowed: a finite number > 0, m)")
    try:
        bridge = ModalBridge(freq, damp, x, y, shapes, strain, quads, bottom_fibre)
        with np.errstate(all="ignore"):
            if bridge.is_line:
                px = np.asarray(bridge.x, dtype=float)
                py = np.zeros_like(px)
            else:
                q = bridge.quads
                px, py = bridge.x[q].mean(axis=1), bridge.y[q].mean(axis=1)
            probes = [("the shapes", bridge.shapes_at(px, py)), ("their slopes", bridge.slopes_at(px, py))]
            if bridge.has_strain:
                probes.append(("the strain shapes", bridge.strains_at(px, py)))
            probes.append(("the circular frequencies squared", np.asarray(bridge.omega, dtype=float) ** 2))
    except (ValueError, TypeError, IndexError, ArithmeticError) as exc:
        if "finite" in str(exc):                       # scipy's spline: "`dydx` must contain only finite values"
            probes = [("the shapes", np.array(np.nan))]
        else:
            raise DataFileError(f"{name}: {str(exc)[:300]}") from None
    for what, values in probes:
        if not np.all(np.isfinite(values)):
            raise DataFileError(f"{name}: {what} interpolated between the nodes are not finite (values "
                                "or node spacings beyond the range of a float: check the units)")
    return bridge


# =====================================================================================  units
#: Length units of a modal file, in metres.
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "um": 1e-6, "in": 0.0254, "ft": 0.3048}
_LBF = 0.45359237 * 9.80665  # N in one pound-force (exact by definition)
#: Mass units of a modal file, in kilograms ("t" is the tonne = Mg; "lbf_s2_per_in" is the
#: mass unit of the consistent inch-pound-second system, "slug" = lbf s^2/ft that of feet).
MASS_UNITS = {"kg": 1.0, "t": 1000.0, "g": 1e-3, "slug": _LBF / 0.3048, "lbf_s2_per_in": _LBF / 0.0254}


def _unit_factors(where: str, length_unit: str, mass_unit: str) -> tuple[float, float]:
    """(metres per length unit, kilograms per mass unit)."""
    if not isinstance(length_unit, str) or length_unit not in LENGTH_UNITS:
        raise DataFileError(f"{where}: length_unit = {shown(length_unit)} is not allowed "
                            f"(allowed: {', '.join(LENGTH_UNITS)})")
    if not isinstance(mass_unit, str) or mass_unit not in MASS_UNITS:
        raise DataFileError(f"{where}: mass_unit = {shown(mass_unit)} is not allowed "
                            f"(allowed: {', '.join(MASS_UNITS)})")
    return LENGTH_UNITS[length_unit], MASS_UNITS[mass_unit]


def _to_si(shapes: np.ndarray, strain: np.ndarray | None, metres: float, kilograms: float):
    """Mass-normalised shapes from file units to SI.

    A mass-normalised mode (Phi^T M Phi = 1) has the modal coordinate q carry the units:
    the kinetic energy q'^2 / 2 is in mass * length^2 / s^2, so q is in sqrt(mass) * length and
    the displacement Phi q in length: Phi is in 1/sqrt(mass) -- the length unit cancels. Hence
    Phi_SI = Phi_file / sqrt(kg per mass unit), and a strain shape (strain per unit q) is in
    1 / (sqrt(mass) * length): eps_SI = eps_file / (sqrt(kg per mass unit) * m per length unit).
    """
    s = shapes / np.sqrt(kilograms)
    e = None if strain is None else strain / (np.sqrt(kilograms) * metres)
    return s, e


# =====================================================================================  CSV
NODES_COLUMNS = ("node", "x", "y")
MODES_COLUMNS = ("mode", "frequency_hz", "damping_ratio")
SHAPES_COLUMNS = ("node", "mode", "uz")
SHAPES_OPTIONAL = ("strain",)
QUADS_COLUMNS = ("n1", "n2", "n3", "n4")


class _Table:
    """The columns of one CSV file as text, with the line number of every row."""

    def __init__(self, path, what: str, required: tuple[str, ...], optional: tuple[str, ...] = ()):
        self.path = Path(path)
        self.what = what
        self.name = f"{what} file {shown_path(self.path)}"
        raw = read_input_file(self.path, f"{what} file", MAX_MODAL_BYTES)
        text = decoded_text(raw, self.name, f"a CSV text file with the header {','.join(required)}")
        del raw
        reader = csv.reader(io.StringIO(text))
        header = None
        rows, lines = [], []
        try:
            for row in reader:
                cells = [c.strip() for c in row]
                if not any(cells):
                    continue
                if header is None:
                    header = [c.lower() for c in cells]
                    header_line = reader.line_num
                    continue
                rows.append(cells)
                lines.append(reader.line_num)
        except csv.Error as exc:
            raise DataFileError(f"{self.name}, line {reader.line_num}: not valid CSV ({exc})") from None
        allowed = ", ".join(required + optional)
        if header is None:
            raise DataFileError(f"{self.name} is empty: it needs the header {','.join(required)}")
        dup = sorted({c for c in header if header.count(c) > 1})
        if dup:
            raise DataFileError(f"{self.name}: column(s) {', '.join(c[:40] for c in dup[:10])} appear more than once "
                                f"in the header (line {header_line})")
        missing = [c for c in required if c not in header]
        if missing:
            raise DataFileError(f"{self.name} lacks the column(s) {', '.join(missing)} "
                                f"(header found: {shown(','.join(header))}; required: {', '.join(required)}"
                                + (f"; optional: {', '.join(optional)}" if optional else "") + ")")
        unknown = [c for c in header if c not in required + optional]
        if unknown:
            raise DataFileError(f"{self.name} has unknown column(s) {', '.join(c[:40] for c in unknown[:10])} "
                                f"(allowed: {allowed})")
        if not rows:
            raise DataFileError(f"{self.name} has a header but no data rows")
        for cells, line in zip(rows, lines):
            if len(cells) != len(header):
                raise DataFileError(f"{self.name}, line {line}: {len(cells)} values for the "
                                    f"{len(header)} columns of the header {shown(','.join(header))}")
        self.header = header
        self.lines = np.asarray(lines, dtype=np.int64)
        self._cols = {c: [r[i] for r in rows] for i, c in enumerate(header)}

    def __contains__(self, column: str) -> bool:
        return column in self._cols

    def where(self, column: str, row: int) -> str:
        return f"{self.name}, column {column!r}, line {self.lines[row]}"

    def floats(self, column: str) -> np.ndarray:
        out = np.empty(len(self.lines))
        for i, raw in enumerate(self._cols[column]):
            try:
                v = float(raw) if "_" not in raw else None
            except ValueError:
                v = None
            if v is None:
                raise DataFileError(f"{self.where(column, i)}: {shown(raw)} is not a number") from None
            if not np.isfinite(v):
                raise DataFileError(f"{self.where(column, i)}: {shown(raw)} is not allowed "
                                    "(values must be finite numbers, not NaN or infinite)")
            out[i] = v
        return out

    def integers(self, column: str) -> np.ndarray:
        out = np.empty(len(self.lines), dtype=np.int64)
        for i, raw in enumerate(self._cols[column]):
            try:
                v = int(raw) if "_" not in raw and len(raw) <= 18 else None
            except ValueError:
                v = None
            if v is None:
                try:
                    f = float(raw) if "_" not in raw else None
                except ValueError:
                    f = None
                if f is None or not np.isfinite(f) or not f.is_integer() or abs(f) >= 2**62:
                    raise DataFileError(f"{self.where(column, i)}: {shown(raw)} is not an integer "
                                        f"(allowed: |n| < 2**62)") from None
                v = int(f)
            out[i] = v
        return out


def _node_rows(table: _Table, column: str, index: dict[int, int], nodes_name: str) -> np.ndarray:
    """Node ids of a column mapped to rows of the nodes file."""
    ids = table.integers(column)
    out = np.empty(ids.size, dtype=np.int64)
    for i, n in enumerate(ids):
        r = index.get(int(n))
        if r is None:
            raise DataFileError(f"{table.where(column, i)}: node {n} is not in the {nodes_name}")
        out[i] = r
    return out


def _normalise_with_mass(where: str, shapes: np.ndarray, mass_matrix, n: int) -> np.ndarray:
    """The generalised masses g_k = Phi_k^T M Phi_k of shapes (n, m) with a deck mass matrix
    (n, n), or its diagonal (n,)."""
    try:
        M = np.asarray(mass_matrix, dtype=float)
    except (TypeError, ValueError):
        raise DataFileError(f"{where}: mass_matrix is not an array of numbers (got {shown(mass_matrix)}); "
                            f"it must be ({n}, {n}) or its diagonal ({n},)") from None
    if M.shape == (n,):
        g = np.einsum("nm,n,nm->m", shapes, M, shapes)
    elif M.shape == (n, n):
        g = np.einsum("nm,nk,km->m", shapes, M, shapes)
    else:
        raise DataFileError(f"{where}: mass_matrix has shape {M.shape}; it must be ({n}, {n}) "
                            f"or its diagonal ({n},), over the vertical DOFs of the nodes in file order")
    if not np.all(np.isfinite(M)):
        raise DataFileError(f"{where}: mass_matrix contains NaN or infinite values")
    return g


def read_modal_csv(nodes: str | Path, modes: str | Path, shapes: str | Path,
                   quads: str | Path | None = None, *, length_unit: str = "m",
                   mass_unit: str = "kg", normalised: bool = True, mass_matrix=None,
                   bottom_fibre: float | None = None) -> ModalBridge:
    """Read a modal bridge from the CSV layout of docs/modal-files.md.

    ``nodes`` (``node,x,y``), ``modes`` (``mode,frequency_hz,damping_ratio``), ``shapes``
    (``node,mode,uz[,strain]``, one row per node and mode) and, for a plate deck, ``quads``
    (``n1,n2,n3,n4``: node ids counter-clockwise seen from above).

    ``length_unit`` is the unit of the coordinates (and of ``bottom_fibre``), ``mass_unit`` the
    mass unit of the model in which the shapes were mass-normalised. Coordinates become metres;
    mass-normalised displacement shapes scale by ``1/sqrt(kg per mass_unit)`` only (the length unit
    cancels), strain shapes by ``1/(sqrt(kg per mass_unit) * m per length_unit)``.

    ``normalised=False`` declares shapes of arbitrary scale; ``mass_matrix`` must then give the
    mass matrix (``mass_unit``) over the vertical DOFs of the nodes in the order of the nodes file,
    (n, n) or its diagonal (n,), and every mode is scaled to ``Phi^T M Phi = 1``.

    Every problem is a :class:`DataFileError` naming the file, the column and the value.
    """
    nt = _Table(nodes, "nodes", NODES_COLUMNS)
    metres, kilograms = _unit_factors(nt.name, length_unit, mass_unit)
    ids = nt.integers("node")
    index: dict[int, int] = {}
    for i, n in enumerate(ids):
        if int(n) in index:
            raise DataFileError(f"{nt.where('node', i)}: node id {n} appears twice "
                                f"(first on line {nt.lines[index[int(n)]]}); node ids must be unique")
        index[int(n)] = i
    x, y = nt.floats("x"), nt.floats("y")
    n = ids.size

    mt = _Table(modes, "modes", MODES_COLUMNS)
    numbers = mt.integers("mode")
    m = numbers.size
    seen: dict[int, int] = {}
    for i, k in enumerate(numbers):
        if not 1 <= k <= m:
            raise DataFileError(f"{mt.where('mode', i)}: mode {k} is outside 1..{m} "
                                f"(the {m} modes must be numbered 1..{m})")
        if int(k) in seen:
            raise DataFileError(f"{mt.where('mode', i)}: mode {k} appears twice "
                                f"(first on line {mt.lines[seen[int(k)]]})")
        seen[int(k)] = i
    order = np.argsort(numbers)
    freq, damp = mt.floats("frequency_hz"), mt.floats("damping_ratio")
    for j, i in enumerate(order):
        if freq[i] <= 0:
            raise DataFileError(f"{mt.where('frequency_hz', i)}: {float(freq[i])!r} Hz for mode {j + 1}; "
                                "frequencies must be > 0")
        if j > 0 and freq[i] < freq[order[j - 1]]:
            raise DataFileError(f"{mt.where('frequency_hz', i)}: mode {j + 1} has {float(freq[i])!r} Hz, "
                                f"below mode {j}'s {float(freq[order[j - 1]])!r} Hz; frequencies must be "
                                "ascending with the mode number")
        if damp[i] < 0:
            raise DataFileError(f"{mt.where('damping_ratio', i)}: {float(damp[i])!r} for mode {j + 1}; "
                                "damping ratios must be >= 0")
    freq, damp = freq[order], damp[order]

    st = _Table(shapes, "shapes", SHAPES_COLUMNS, SHAPES_OPTIONAL)
    rows = _node_rows(st, "node", index, nt.name)
    kmode = st.integers("mode")
    for i, k in enumerate(kmode):
        if not 1 <= k <= m:
            raise DataFileError(f"{st.where('mode', i)}: mode {k} is not in the {mt.name} "
                                f"(modes 1..{m})")
    uz = st.floats("uz")
    has_strain = "strain" in st
    eps = st.floats("strain") if has_strain else None
    filled = np.full((n, m), -1, dtype=np.int64)
    for i, (r, k) in enumerate(zip(rows, kmode)):
        if filled[r, k - 1] >= 0:
            raise DataFileError(f"{st.where('node', i)}: node {ids[r]}, mode {k} appears twice "
                                f"(first on line {st.lines[filled[r, k - 1]]})")
        filled[r, k - 1] = i
    if np.any(filled < 0):
        missing = np.argwhere(filled < 0)
        r, k = missing[0]
        more = f" and {len(missing) - 1} more pair(s)" if len(missing) > 1 else ""
        raise DataFileError(f"{st.name}, columns 'node','mode': no row for node {ids[r]}, mode {k + 1}"
                            f"{more}; one row per node of the nodes file and mode is required")
    phi = uz[filled]
    strain = eps[filled] if has_strain else None

    if normalised:
        if mass_matrix is not None:
            raise DataFileError(f"{st.name}: mass_matrix is only used with normalised=False "
                                "(shapes of arbitrary scale); these shapes are declared mass-normalised")
    else:
        if mass_matrix is None:
            raise DataFileError(f"{st.name}: normalised=False declares shapes of arbitrary scale, which "
                                "need the mass matrix to be mass-normalised: give mass_matrix= (the "
                                f"({n}, {n}) deck mass matrix in {mass_unit}, or its diagonal) or "
                                "normalise the modes in the FE program")
        g = _normalise_with_mass(st.name, phi, mass_matrix, n)
        bad = np.flatnonzero(~(g > 0))
        if bad.size:
            raise DataFileError(f"{st.name}: mode {bad[0] + 1} has generalised mass Phi^T M Phi = "
                                f"{float(g[bad[0]])!r} with the given mass_matrix; it must be > 0")
        phi = phi / np.sqrt(g)
        if strain is not None:
            strain = strain / np.sqrt(g)
    phi, strain = _to_si(phi, strain, metres, kilograms)

    q = None
    if quads is not None:
        qt = _Table(quads, "quads", QUADS_COLUMNS)
        q = np.column_stack([_node_rows(qt, c, index, nt.name) for c in QUADS_COLUMNS])
        for i, e in enumerate(q):
            if len(set(e.tolist())) != 4:
                raise DataFileError(f"{qt.where('n1', i)}: the quad {', '.join(str(ids[j]) for j in e)} "
                                    "repeats a node; a quad has 4 distinct nodes")
            xe, ye = x[e], y[e]
            area = 0.5 * np.sum(xe * np.roll(ye, -1) - np.roll(xe, -1) * ye)
            if not area > 0:
                raise DataFileError(f"{qt.where('n1', i)}: the quad {', '.join(str(ids[j]) for j in e)} "
                                    f"has signed area {area:.6g} (clockwise or degenerate); list its "
                                    "nodes counter-clockwise seen from above (+z)")
    elif np.ptp(y) != 0.0:
        raise DataFileError(f"{nt.where('y', int(np.argmax(y != y[0])))}: y = {float(y[y != y[0]][0])!r} "
                            f"differs from {float(y[0])!r}, so the deck is a plate and needs its elements: "
                            "give quads (a quads.csv with header n1,n2,n3,n4)")
    if bottom_fibre is not None:
        try:
            bottom_fibre = float(bottom_fibre) * metres
        except (TypeError, ValueError):
            raise DataFileError(f"{nt.name}: bottom_fibre = {shown(bottom_fibre)} (allowed: a number > 0, "
                                f"in {length_unit})") from None
    return _checked_bridge(f"modal CSV files ({nt.name}, ...)", freq, damp, x * metres, y * metres, phi,
                           strain, q, bottom_fibre)


def write_modal_csv(folder: str | Path, bridge) -> dict[str, Path]:
    """Write a bridge's modes (SI) as ``nodes.csv``, ``modes.csv``, ``shapes.csv`` and, for a
    plate deck, ``quads.csv`` in ``folder`` (created if needed). Node ids are 1..n in node
    order. Values are written with 17 significant digits, so reading them back gives the same
    arrays. Returns the paths by the argument names of :func:`read_modal_csv`."""
    if not isinstance(bridge, ModalBridge):
        bridge = bridge.to_modal()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    n, m = bridge.shapes.shape
    ids = np.arange(1, n + 1)
    paths = {"nodes": folder / "nodes.csv", "modes": folder / "modes.csv",
             "shapes": folder / "shapes.csv"}
    g = "%.17g"
    np.savetxt(paths["nodes"], np.column_stack([ids, bridge.x, bridge.y]), delimiter=",",
               header="node,x,y", comments="", fmt=["%d", g, g])
    np.savetxt(paths["modes"], np.column_stack([np.arange(1, m + 1), bridge.frequencies_hz,
                                                bridge.damping_ratios]),
               delimiter=",", header="mode,frequency_hz,damping_ratio", comments="", fmt=["%d", g, g])
    cols = [np.repeat(ids, m), np.tile(np.arange(1, m + 1), n), bridge.shapes.ravel()]
    header, fmt = "node,mode,uz", ["%d", "%d", g]
    if bridge.strain_shapes is not None:
        cols.append(bridge.strain_shapes.ravel())
        header, fmt = header + ",strain", fmt + [g]
    np.savetxt(paths["shapes"], np.column_stack(cols), delimiter=",", header=header, comments="",
               fmt=fmt)
    if bridge.quads is not None:
        paths["quads"] = folder / "quads.csv"
        np.savetxt(paths["quads"], bridge.quads + 1, delimiter=",", header="n1,n2,n3,n4",
                   comments="", fmt="%d")
    return paths


# =====================================================================================  ANSYS
#: ANSYS /UNITS systems (as ansys-mapdl-reader names them) -> (length unit, mass unit).
ANSYS_UNIT_SYSTEMS = {
    "SI": ("m", "kg"), "MKS": ("m", "kg"), "uMKS": ("um", "kg"), "CSG": ("cm", "g"),
    "MPA": ("mm", "t"), "U.S. Customary units (feet)": ("ft", "slug"),
    "U.S. Customary units (inches)": ("in", "lbf_s2_per_in"),
}
_ANALYSIS_TYPES = {0: "static", 1: "buckling", 2: "modal", 3: "harmonic", 4: "transient",
                   7: "substructuring", 8: "spectrum"}


def _mapdl_reader(where: str):
    try:
        from ansys.mapdl import reader
    except ImportError as exc:
        raise DataFileError(f"reading the {where} needs the optional package ansys-mapdl-reader, "
                            f"which is not installed ({exc}): pip install 'vbident[ansys]'") from None
    return reader


def _cluster(v: np.ndarray, tol: float) -> tuple[np.ndarray, int]:
    """Index of the group of equal values (within tol) of each entry, groups ascending."""
    order = np.argsort(v, kind="stable")
    group = np.concatenate([[0], np.cumsum(np.diff(v[order]) > tol)])
    out = np.empty(v.size, dtype=np.int64)
    out[order] = group
    return out, int(group[-1]) + 1 if v.size else 0


def _grid_quads(xy: np.ndarray, tol: float) -> np.ndarray | None:
    """Quads (node indices, counter-clockwise) of nodes forming a full regular grid in x and y
    (every x of the grid with every y, once), or None."""
    ix, nx = _cluster(xy[:, 0], tol)
    iy, ny = _cluster(xy[:, 1], tol)
    n = xy.shape[0]
    if nx < 2 or ny < 2 or nx * ny != n or np.unique(ix * ny + iy).size != n:
        return None
    grid = np.empty((nx, ny), dtype=np.int64)
    grid[ix, iy] = np.arange(n)
    a = grid[:-1, :-1].ravel()
    return np.column_stack([a, grid[1:, :-1].ravel(), grid[1:, 1:].ravel(), grid[:-1, 1:].ravel()])


def _face_quads(elements, deck: dict[int, tuple[float, float]], tol: float):
    """The 4-corner faces of elements lying on the deck.

    ``elements`` is a sequence of node-number arrays (0 = no node), ``deck`` maps the node
    numbers of deck nodes to (x, y). For each element the deck nodes are ordered by angle about
    their centre; nodes on the straight line between their neighbours (mid-side nodes of
    quadratic elements) are dropped, and 4 remaining corners make a counter-clockwise quad.
    Elements touching the deck with an edge or a node are skipped. Returns (quads as node
    numbers (k, 4), number of triangular faces, number of other faces)."""
    quads: dict[frozenset, tuple[int, ...]] = {}
    triangles = others = 0
    for element in elements:
        ids = [int(v) for v in dict.fromkeys(np.asarray(element).tolist()) if v > 0 and int(v) in deck]
        if len(ids) < 3:
            continue
        pts = np.array([deck[i] for i in ids])
        c = pts.mean(axis=0)
        order = np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))
        pts = pts[order]
        ids = [ids[i] for i in order]
        k = len(ids)
        corners = []
        for i in range(k):
            a, b, d = pts[i - 1], pts[i], pts[(i + 1) % k]
            ad = d - a
            cross = (b - a)[0] * ad[1] - (b - a)[1] * ad[0]
            if abs(cross) > tol * max(np.hypot(*ad), tol):
                corners.append(ids[i])
        if len(corners) == 4:
            quads.setdefault(frozenset(corners), tuple(corners))
        elif len(corners) == 3:
            triangles += 1
        elif len(corners) > 4:
            others += 1
    return np.array(list(quads.values()), dtype=np.int64).reshape(-1, 4), triangles, others


def _ansys_mass(where: str, reader, mass_matrix):
    """(dof_ref (ndof, 2) of node number and DOF index, M (ndof, ndof)) from a .full file or a
    (dof_ref, M) pair."""
    if isinstance(mass_matrix, (str, Path)):
        full_path = Path(mass_matrix)
        if not full_path.is_file():
            raise DataFileError(f"{where}: the mass_matrix file {str(full_path)!r} does not exist")
        try:
            full = reader.read_binary(str(full_path))
            dof_ref, _, M = full.load_km(sort=True)
        except Exception as exc:
            raise DataFileError(f"{where}: the mass_matrix file {str(full_path)!r} is not a readable "
                                f"MAPDL .full file ({exc})") from None
    else:
        try:
            dof_ref, M = mass_matrix
        except (TypeError, ValueError):
            raise DataFileError(f"{where}: mass_matrix must be the path of the model's .full file or "
                                "a pair (dof_ref, M) as from FullFile.load_km(sort=True)") from None
    dof_ref = np.asarray(dof_ref, dtype=np.int64)
    if dof_ref.ndim != 2 or dof_ref.shape[1] != 2 or getattr(M, "shape", None) != (len(dof_ref),) * 2:
        raise DataFileError(f"{where}: mass_matrix: dof_ref must have shape (ndof, 2) and M "
                            f"(ndof, ndof); got {dof_ref.shape} and {getattr(M, 'shape', None)}")
    return dof_ref, M


def read_ansys_rst(path: str | Path, *, deck_z: float | None = None, tolerance: float | None = None,
                   length_unit: str | None = None, mass_unit: str | None = None, modes=None,
                   damping_ratio=0.0, normalised: bool = True, mass_matrix=None) -> ModalBridge:
    """Read the modes of an ANSYS MAPDL modal analysis (``.rst``) on the deck surface.

    Needs the optional extra (``pip install 'vbident[ansys]'``, i.e. ansys-mapdl-reader).

    * Frequencies: the result sets' frequencies (Hz), ``modes`` = None (all), N (the first N)
      or a sequence of 1-based mode numbers.
    * Deck: the nodes with results whose z is the largest (or ``deck_z``), within ``tolerance``
      (default 1e-6 of the model's size); both in the file's length unit. z must be vertical.
    * Shapes: the global UZ of each mode on the deck nodes. ANSYS mass-normalises modes by
      default (MODOPT, ..., NRMKEY = OFF: to the mass matrix); ``normalised=False`` declares
      shapes normalised otherwise (NRMKEY = ON, to unity) and then needs ``mass_matrix``: the path
      of the model's ``.full`` file or a pair (dof_ref, M) as from
      ``FullFile.load_km(sort=True)``; each mode is scaled to Phi^T M Phi = 1 over all DOFs.
    * Elements: the 4-corner element faces on the deck (shells, or solids' top faces; the
      mid-side nodes of quadratic elements are dropped); failing that, a full regular x-y grid of
      deck nodes; a deck whose nodes share one y is a line (beam). Otherwise an error.
    * Units: ``length_unit`` / ``mass_unit`` default to the file's /UNITS system; a file with
      user-defined units needs both. Coordinates become metres, shapes 1/sqrt(kg).
    * ``damping_ratio``: the .rst holds no modal damping; a scalar or one value per mode.
    """
    path = Path(path)
    where = f"ANSYS result file {str(path)!r}"
    reader = _mapdl_reader(where)
    if not path.is_file():
        raise DataFileError(f"{where} does not exist")
    try:
        result = reader.read_binary(str(path))
    except Exception as exc:
        raise DataFileError(f"{where} is not a readable MAPDL binary file ({exc})") from None
    from ansys.mapdl.reader.rst import Result
    if not isinstance(result, Result):
        raise DataFileError(f"{where} is a MAPDL {type(result).__name__} file, not a result file (.rst)")
    header = getattr(result, "_resultheader", {})
    kan = int(header.get("kan", 2))
    if kan != 2:
        raise DataFileError(f"{where}: analysis type {kan} ({_ANALYSIS_TYPES.get(kan, 'unknown')}) "
                            "is not a modal analysis (ANTYPE,MODAL, analysis type 2)")
    if getattr(result, "n_sector", 1) > 1:
        raise DataFileError(f"{where}: cyclic-symmetry results ({result.n_sector} sectors) are not "
                            "supported; expand the model to the full bridge")
    if int(header.get("cpxrst", 0) or 0):
        raise DataFileError(f"{where}: complex (damped) mode shapes are not supported; use an "
                            "undamped modal analysis (MODOPT,LANB or SUBSP) and give damping_ratio")

    units = str(header.get("units", "User Defined"))
    file_units = ANSYS_UNIT_SYSTEMS.get(units)
    if file_units is None:
        if length_unit is None or mass_unit is None:
            raise DataFileError(f"{where}: the unit system is {units!r} (/UNITS not set), so the file "
                                f"does not say its units: give length_unit= ({', '.join(LENGTH_UNITS)}) "
                                f"and mass_unit= ({', '.join(MASS_UNITS)}) of the model")
    else:
        for name, given, own in (("length_unit", length_unit, file_units[0]),
                                 ("mass_unit", mass_unit, file_units[1])):
            if given is not None and given != own:
                raise DataFileError(f"{where}: {name} = {given!r} contradicts the file's unit system "
                                    f"{units!r} ({name} {own!r}); leave {name} out or correct it")
        length_unit, mass_unit = file_units
    metres, kilograms = _unit_factors(where, length_unit, mass_unit)

    n_sets = int(result.n_results)
    if n_sets == 0:
        raise DataFileError(f"{where} has no result sets (no modes)")
    if modes is None:
        sel = np.arange(n_sets)
    elif isinstance(modes, (int, np.integer)):
        if not 1 <= modes <= n_sets:
            raise DataFileError(f"{where}: modes = {modes}: the file has {n_sets} modes (1..{n_sets})")
        sel = np.arange(int(modes))
    else:
        sel = np.unique(np.asarray(modes, dtype=np.int64)) - 1
        if sel.size == 0 or sel.min() < 0 or sel.max() >= n_sets:
            raise DataFileError(f"{where}: modes = {list(modes)!r}: mode numbers must be in 1..{n_sets}")
    freq = np.asarray(result.time_values, dtype=float)[sel]
    for k, f in zip(sel, freq):
        if not (np.isfinite(f) and f > 0):
            raise DataFileError(f"{where}: mode {k + 1} has frequency {float(f)!r} Hz; frequencies must be "
                                "> 0 (rigid-body modes of a free model?): choose modes with modes=[...]")
    damp = np.broadcast_to(np.asarray(damping_ratio, dtype=float), freq.shape) \
        if np.ndim(damping_ratio) == 0 or np.size(damping_ratio) == freq.size else None
    if damp is None:
        raise DataFileError(f"{where}: damping_ratio must be one value or one per mode ({freq.size})")

    nnum_sol, first = result.nodal_solution(int(sel[0]))
    dofs = list(result.result_dof(int(sel[0])))
    if "UZ" not in dofs:
        raise DataFileError(f"{where}: the results have no UZ displacement (DOFs: {', '.join(dofs)})")
    uz_col = dofs.index("UZ")
    mesh = result.mesh
    mesh_nnum = np.asarray(mesh.nnum)
    order = np.argsort(mesh_nnum)
    pos = order[np.searchsorted(mesh_nnum, nnum_sol, sorter=order)]
    xyz = np.asarray(mesh.nodes, dtype=float)[pos]          # coordinates of nodes with results
    size = float(np.ptp(xyz, axis=0).max()) or 1.0
    tol = 1e-6 * size if tolerance is None else float(tolerance)
    if not (np.isfinite(tol) and tol >= 0):
        raise DataFileError(f"{where}: tolerance = {tolerance!r} must be a finite number >= 0")
    z0 = float(xyz[:, 2].max()) if deck_z is None else float(deck_z)
    on = np.flatnonzero(np.abs(xyz[:, 2] - z0) <= tol)
    if on.size < 2:
        raise DataFileError(f"{where}: {on.size} node(s) lie at deck z = {z0!r} (within {tol:.3g}); "
                            f"the nodes' z runs from {float(xyz[:, 2].min())!r} to {float(xyz[:, 2].max())!r} "
                            f"({length_unit}); a deck needs at least 2 nodes: give deck_z= or tolerance=")
    on = on[np.argsort(nnum_sol[on], kind="stable")]        # deck nodes by node number
    deck_ids = nnum_sol[on]
    deck_xy = xyz[on, :2]

    line = bool(np.ptp(deck_xy[:, 1]) <= tol)
    quads = None
    if not line:
        elements = [np.asarray(e)[10:] for e in mesh.elem]
        faces, triangles, others = _face_quads(elements, dict(zip(deck_ids.tolist(), map(tuple, deck_xy))), tol)
        if faces.size and triangles == 0 and others == 0:
            keep_ids = np.unique(faces)
            keep = np.searchsorted(deck_ids, keep_ids)            # deck_ids is ascending
            quads = np.searchsorted(keep_ids, faces)
            deck_ids, deck_xy, on = keep_ids, deck_xy[keep], on[keep]
        else:
            quads = _grid_quads(deck_xy, tol)
            if quads is None:
                found = (f"{len(faces)} quadrilateral, {triangles} triangular and {others} other "
                         "element faces" if len(faces) + triangles + others else "no element faces")
                raise DataFileError(f"{where}: the deck surface at z = {z0!r} ({deck_ids.size} nodes) "
                                    f"has {found} and its nodes are not a regular x-y grid; vbident "
                                    "needs a deck of 4-node quadrilaterals: mesh the deck with "
                                    "quadrilateral shells or hexahedral solids")
    x = deck_xy[:, 0] * metres
    y = np.full(x.size, float(deck_xy[:, 1].mean()) * metres) if line else deck_xy[:, 1] * metres

    rows_of = {int(v): i for i, v in enumerate(nnum_sol)}
    deck_rows = np.array([rows_of[int(v)] for v in deck_ids])
    phi = np.empty((deck_ids.size, sel.size))
    if normalised:
        if mass_matrix is not None:
            raise DataFileError(f"{where}: mass_matrix is only used with normalised=False")
    else:
        if mass_matrix is None:
            raise DataFileError(f"{where}: normalised=False declares mode shapes that are not "
                                "mass-normalised (MODOPT,...,NRMKEY=ON); they need the mass matrix: "
                                "give mass_matrix= (the model's .full file, or (dof_ref, M)), or "
                                "re-run the modal analysis with the default normalisation to the mass "
                                "matrix (NRMKEY=OFF)")
        dof_ref, M = _ansys_mass(where, reader, mass_matrix)
        missing = [int(v) for v in dof_ref[:, 0] if int(v) not in rows_of][:1]
        if missing or dof_ref[:, 1].min() < 0 or dof_ref[:, 1].max() >= len(dofs):
            raise DataFileError(f"{where}: mass_matrix's DOFs do not match the result file's nodes "
                                f"and DOFs ({', '.join(dofs)}); is it from the same model?")
        full_rows = np.array([rows_of[int(v)] for v in dof_ref[:, 0]])
    for j, k in enumerate(sel):
        nn, d = (nnum_sol, first) if j == 0 else result.nodal_solution(int(k))
        if nn.shape != nnum_sol.shape or np.any(nn != nnum_sol):
            raise DataFileError(f"{where}: mode {k + 1} has results on other nodes than mode {sel[0] + 1}")
        phi[:, j] = d[deck_rows, uz_col]
        if not normalised:
            v = d[full_rows, dof_ref[:, 1]]
            g = float(v @ (M @ v))
            if not g > 0:
                raise DataFileError(f"{where}: mode {k + 1} has generalised mass Phi^T M Phi = {g!r} "
                                    "with the given mass_matrix; it must be > 0")
            phi[:, j] /= np.sqrt(g)
    phi, _ = _to_si(phi, None, metres, kilograms)
    try:
        return ModalBridge(freq, damp, x, y, phi, None, quads)
    except (ValueError, TypeError) as exc:
        raise DataFileError(f"{where}: {exc}") from None
