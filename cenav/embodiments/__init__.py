"""Robot embodiments: profiles, the controller plant, and the tracking-error protocol.

The MuJoCo robots (mujoco_plant.py, go2_mujoco.py, hummingbird.py) are imported on first use
of `MujocoPlant`, `make_mujoco_plant` or `mujoco_robots`, so that `import cenav` does not load
MuJoCo.
"""

from typing import Any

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

_MUJOCO = ("MujocoPlant", "make_mujoco_plant", "mujoco_robots")


def __getattr__(name: str) -> Any:
    """The MuJoCo names, imported on first use (module docstring)."""
    if name in _MUJOCO:
        from cenav.embodiments import mujoco_plant

        return getattr(mujoco_plant, name)
    raise AttributeError(f"module 'cenav.embodiments' has no attribute {name!r}")
