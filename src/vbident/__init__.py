"""vbident: identify the parameters of vehicles crossing a bridge from the bridge's responses.

The method is Deng & Cai, "Identification of parameters of vehicles moving on bridges",
Engineering Structures 31 (2009): a modal bridge coupled with linear multibody vehicles through
the contact points, solved in time, and an optimiser over the vehicle parameters.
"""

import importlib

_LAZY = {
    "vbident.bridge": ("BeamBridge", "Bridge", "ContinuousBeamBridge", "ModalBridge", "read_modal_npz",
                       "write_modal_npz"),
    "vbident.errors": ("DataFileError", "ScenarioError", "VbidentError"),
    "vbident.road": ("FeatureRoad", "HarmonicRoad", "ProfileRoad", "RoadFeature", "SmoothRoad", "iso8608_road"),
    "vbident.sensors": ("Sensor", "add_noise"),
    "vbident.simulate": ("Crossing", "SimulationResult"),
    "vbident.vehicles": ("GRAVITY", "MODELS", "Vehicle"),
}
_WHERE = {name: module for module, names in _LAZY.items() for name in names}


def __getattr__(name: str):
    """The public names, imported on first use (PEP 562): ``import vbident`` and the command
    line's ``--help`` stay fast; ``from vbident import Crossing`` imports the simulator."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'vbident' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + list(_WHERE))


__version__ = "0.1.0"

__all__ = [
    "BeamBridge", "Bridge", "ContinuousBeamBridge", "ModalBridge", "read_modal_npz", "write_modal_npz",
    "DataFileError", "ScenarioError", "VbidentError",
    "FeatureRoad", "HarmonicRoad", "ProfileRoad", "RoadFeature", "SmoothRoad", "iso8608_road",
    "Sensor", "add_noise", "Crossing", "SimulationResult",
    "GRAVITY", "MODELS", "Vehicle", "__version__",
]
