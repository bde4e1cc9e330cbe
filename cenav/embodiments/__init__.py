"""Robot embodiments: profiles, the controller plant, and the tracking-error protocol."""

from cenav.embodiments.controller import ControllerPlant, make_plant
from cenav.embodiments.ideal import DWA_LIMITS, IdealPlant
from cenav.embodiments.plant import AXIS_NAMES, Plant, PlantOutput, VelocityLimits
from cenav.embodiments.profiles import builtin_profiles, get_profile, load_profile
from cenav.embodiments.robot import Axes, ControllerParams, RobotProfile, TiltAxes
from cenav.embodiments.tracking import (
    PAPER_TRACKING_ERROR,
    TrackingProtocol,
    TrackingResult,
    tracking_error,
)

__all__ = [
    "AXIS_NAMES",
    "DWA_LIMITS",
    "PAPER_TRACKING_ERROR",
    "Axes",
    "ControllerParams",
    "ControllerPlant",
    "IdealPlant",
    "Plant",
    "PlantOutput",
    "RobotProfile",
    "TiltAxes",
    "TrackingProtocol",
    "TrackingResult",
    "VelocityLimits",
    "builtin_profiles",
    "get_profile",
    "load_profile",
    "make_plant",
    "tracking_error",
]
