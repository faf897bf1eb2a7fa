"""Bridge models reduced to modes.

Every bridge is a value with the same small interface (see :class:`~vbident.bridge.modal.Bridge`):
natural frequencies, modal damping ratios, and the mass-normalised vertical mode shapes, their
x-derivatives and bottom strain shapes evaluated at any point of the deck (Eq. 5-8, 12-17).
"""

from vbident.bridge.beam import BeamBridge
from vbident.bridge.continuous import ContinuousBeamBridge
from vbident.bridge.modal import Bridge, ModalBridge
from vbident.bridge.files import (read_ansys_rst, read_modal_csv, read_modal_npz, write_modal_csv,
                                  write_modal_npz)

__all__ = ["Bridge", "BeamBridge", "ContinuousBeamBridge", "ModalBridge", "read_modal_npz", "write_modal_npz", "read_modal_csv",
           "write_modal_csv", "read_ansys_rst"]
