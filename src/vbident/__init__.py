"""vbident: identify the parameters of vehicles crossing a bridge from the bridge's responses.

The method is Deng & Cai, "Identification of parameters of vehicles moving on bridges",
Engineering Structures 31 (2009): a modal bridge coupled with linear multibody vehicles through
the contact points, solved in time, and an optimiser over the vehicle parameters.
"""

from vbident.bridge import BeamBridge, Bridge, ContinuousBeamBridge, ModalBridge, read_modal_npz, write_modal_npz
from vbident.errors import DataFileError, ScenarioError, VbidentError
from vbident.road import FeatureRoad, HarmonicRoad, ProfileRoad, RoadFeature, SmoothRoad, iso8608_road
from vbident.sensors import Sensor, add_noise
from vbident.simulate import Crossing, SimulationResult
from vbident.vehicles import GRAVITY, MODELS, Vehicle

__version__ = "0.1.0"

__all__ = [
    "BeamBridge", "Bridge", "ContinuousBeamBridge", "ModalBridge", "read_modal_npz", "write_modal_npz",
    "DataFileError", "ScenarioError", "VbidentError",
    "FeatureRoad", "HarmonicRoad", "ProfileRoad", "RoadFeature", "SmoothRoad", "iso8608_road",
    "Sensor", "add_noise", "Crossing", "SimulationResult",
    "GRAVITY", "MODELS", "Vehicle", "__version__",
]
