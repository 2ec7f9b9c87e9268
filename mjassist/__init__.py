"""mjassist: assisted reach-to-grasp teleoperation of a planar gripper in MuJoCo.

The public API is re-exported here; see the README for a tour.
"""

import os

# Offscreen rendering must be chosen before mujoco is first imported; respect a user's choice.
os.environ.setdefault("MUJOCO_GL", "egl")

from mjassist import se2
from mjassist.antipodal import antipodal_grasps
from mjassist.assist import Assistant, Command, Mode, StepInfo, UserInput
from mjassist.contact_model import ContactModel, LinkContacts
from mjassist.demo import Demonstration, available_demos, load_demo
from mjassist.errors import (
    DataFileError,
    InvalidArgumentError,
    InvalidTypeError,
    MjassistError,
    SceneError,
    SceneFileError,
    SimulationError,
)
from mjassist.features import SurfaceFeatures, estimate_features, scan
from mjassist.generate import generate_grasps
from mjassist.grasps import CollisionChecker, GraspCandidate, Method, Outcome, Verification
from mjassist.gripper import GripperIndex
from mjassist.intent import IntentEstimate, IntentEstimator, IntentMode, SelectionCost
from mjassist.kde import PoseKDE
from mjassist.lqr import PAPER_SCHEDULE, CostSchedule, GainTable, solve_gains
from mjassist.objects import ObjectInfo, ShapeKind
from mjassist.plan import AssistancePlan, plan_assistance
from mjassist.query import QueryDensity
from mjassist.scene import MAX_OBJECTS, Scene
from mjassist.select import GraspSet
from mjassist.sensing import RangeScan, range_scan
from mjassist.trajectory import TrajectoryBank, plan_trajectories
from mjassist.verify import verify_grasp, verify_grasps

__version__ = "0.1.0"

__all__ = [
    "MAX_OBJECTS",
    "PAPER_SCHEDULE",
    "AssistancePlan",
    "Assistant",
    "CollisionChecker",
    "Command",
    "ContactModel",
    "CostSchedule",
    "DataFileError",
    "Demonstration",
    "GainTable",
    "GraspCandidate",
    "GraspSet",
    "GripperIndex",
    "IntentEstimate",
    "IntentEstimator",
    "IntentMode",
    "InvalidArgumentError",
    "InvalidTypeError",
    "LinkContacts",
    "Method",
    "MjassistError",
    "Mode",
    "ObjectInfo",
    "Outcome",
    "PoseKDE",
    "QueryDensity",
    "RangeScan",
    "Scene",
    "SceneError",
    "SceneFileError",
    "SelectionCost",
    "ShapeKind",
    "SimulationError",
    "StepInfo",
    "SurfaceFeatures",
    "TrajectoryBank",
    "UserInput",
    "Verification",
    "__version__",
    "antipodal_grasps",
    "available_demos",
    "estimate_features",
    "generate_grasps",
    "load_demo",
    "plan_assistance",
    "plan_trajectories",
    "range_scan",
    "scan",
    "se2",
    "solve_gains",
    "verify_grasp",
    "verify_grasps",
]
