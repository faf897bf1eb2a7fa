"""Modal files: the ``.npz`` layout of DESIGN.md.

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

from pathlib import Path

import numpy as np

from vbident.bridge.modal import ModalBridge
from vbident.errors import DataFileError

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
    """Read a modal file; every problem is a :class:`DataFileError` naming the file and key."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"modal file {str(path)!r} does not exist")
    with open(path, "rb") as fh:
        if fh.read(4) != b"PK\x03\x04":
            raise DataFileError(f"modal file {str(path)!r} is not a .npz file (a .npz is a zip archive "
                                "of arrays, as written by numpy.savez or vbident.write_modal_npz)")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except Exception as exc:  # a corrupt or non-npz file
        raise DataFileError(f"modal file {str(path)!r} is not a readable .npz file ({exc})") from None
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise DataFileError(f"modal file {str(path)!r} lacks the key(s) {', '.join(missing)} "
                            f"(required: {', '.join(REQUIRED)}; optional: {', '.join(OPTIONAL)})")
    unknown = sorted(set(arrays) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        raise DataFileError(f"modal file {str(path)!r} has unknown key(s) {', '.join(unknown)} "
                            f"(allowed: {', '.join(REQUIRED + OPTIONAL)})")
    try:
        return ModalBridge(arrays["frequencies_hz"], arrays["damping_ratios"], arrays["x"], arrays["y"],
                           arrays["shapes"], arrays.get("strain_shapes"), arrays.get("quads"),
                           bottom_fibre)
    except (ValueError, TypeError) as exc:
        raise DataFileError(f"modal file {str(path)!r}: {exc}") from None
