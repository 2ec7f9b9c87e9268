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
from mjassist.metrics import TrialMetrics, metrics
from mjassist.objects import ObjectInfo, ShapeKind
from mjassist.operators import (
    GoalSwitchingOperator,
    KeyInput,
    LaggyPilot,
    NoisyPilot,
    Observation,
    Operator,
    ParticipantParams,
    ScriptedOperator,
    SimulatedParticipant,
)
from mjassist.plan import AssistancePlan, plan_assistance
from mjassist.query import QueryDensity
from mjassist.scene import MAX_OBJECTS, Scene
from mjassist.select import GraspSet
from mjassist.sensing import RangeScan, range_scan
from mjassist.study import StudyConfig, run_study
from mjassist.trajectory import TrajectoryBank, plan_trajectories
from mjassist.trial import TrialSetup, run_trial
from mjassist.trial_log import Event, TrialLog
from mjassist.verify import verify_grasp, verify_grasps

__version__ = "0.1.0"


_LAZY = {
    # rerun (0.3 s to import) and dm_control (a second) load only when asked for.
    "record_trial": "mjassist.recording",
    "TrialRecording": "mjassist.recording",
    "render_trial": "mjassist.video",
    "trial_frames": "mjassist.video",
    "TrialRenderer": "mjassist.video",
}


def __getattr__(name: str) -> object:
    import importlib

    if name == "tasks":
        return importlib.import_module("mjassist.tasks")
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mjassist' has no attribute {name!r}")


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
    "Event",
    "GainTable",
    "GoalSwitchingOperator",
    "GraspCandidate",
    "GraspSet",
    "GripperIndex",
    "IntentEstimate",
    "IntentEstimator",
    "IntentMode",
    "InvalidArgumentError",
    "InvalidTypeError",
    "KeyInput",
    "LaggyPilot",
    "LinkContacts",
    "Method",
    "MjassistError",
    "Mode",
    "NoisyPilot",
    "ObjectInfo",
    "Observation",
    "Operator",
    "Outcome",
    "ParticipantParams",
    "PoseKDE",
    "QueryDensity",
    "RangeScan",
    "Scene",
    "SceneError",
    "SceneFileError",
    "ScriptedOperator",
    "SelectionCost",
    "ShapeKind",
    "SimulatedParticipant",
    "SimulationError",
    "StepInfo",
    "StudyConfig",
    "SurfaceFeatures",
    "TrajectoryBank",
    "TrialLog",
    "TrialMetrics",
    "TrialRecording",
    "TrialRenderer",
    "TrialSetup",
    "UserInput",
    "Verification",
    "__version__",
    "antipodal_grasps",
    "available_demos",
    "estimate_features",
    "generate_grasps",
    "load_demo",
    "metrics",
    "plan_assistance",
    "plan_trajectories",
    "range_scan",
    "record_trial",
    "render_trial",
    "run_study",
    "run_trial",
    "scan",
    "se2",
    "solve_gains",
    "trial_frames",
    "verify_grasp",
    "verify_grasps",
]
