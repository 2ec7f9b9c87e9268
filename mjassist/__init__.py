"""mjassist: assisted reach-to-grasp teleoperation of a planar gripper in MuJoCo.

The public API is re-exported here; see the README for a tour.
"""

import os

# Offscreen rendering must be chosen before mujoco is first imported; respect a user's choice.
os.environ.setdefault("MUJOCO_GL", "egl")

from mjassist import se2
from mjassist.errors import (
    InvalidArgumentError,
    InvalidTypeError,
    MjassistError,
    SceneError,
    SceneFileError,
    SimulationError,
)
from mjassist.features import SurfaceFeatures, estimate_features, scan
from mjassist.gripper import GripperIndex
from mjassist.objects import ObjectInfo, ShapeKind
from mjassist.scene import MAX_OBJECTS, Scene
from mjassist.sensing import RangeScan, range_scan

__version__ = "0.1.0"

__all__ = [
    "MAX_OBJECTS",
    "GripperIndex",
    "InvalidArgumentError",
    "InvalidTypeError",
    "MjassistError",
    "ObjectInfo",
    "RangeScan",
    "Scene",
    "SceneError",
    "SceneFileError",
    "ShapeKind",
    "SimulationError",
    "SurfaceFeatures",
    "__version__",
    "estimate_features",
    "range_scan",
    "scan",
    "se2",
]
