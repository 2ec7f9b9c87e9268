"""mjassist: assisted reach-to-grasp teleoperation of a planar gripper in MuJoCo.

The public API is re-exported here (see docs/api.md for a tour). Names load on first use, so
``import mjassist`` (and the command line's ``--help``) costs nothing until a stage is needed;
``from mjassist import Scene`` and ``mjassist.Scene`` work as usual.
"""

from __future__ import annotations

import importlib
import os
from typing import TYPE_CHECKING

from mjassist._version import __version__

# Offscreen rendering must be chosen before mujoco is first imported; respect a user's choice.
os.environ.setdefault("MUJOCO_GL", "egl")

# Which module defines each public name.
_MODULES: dict[str, tuple[str, ...]] = {
    "mjassist.antipodal": ("antipodal_grasps",),
    "mjassist.assist": (
        "Assistant",
        "Command",
        "Mode",
        "StepInfo",
        "UserInput",
    ),
    "mjassist.contact_model": (
        "ContactModel",
        "LinkContacts",
    ),
    "mjassist.demo": (
        "Demonstration",
        "available_demos",
        "load_demo",
    ),
    "mjassist.errors": (
        "DataFileError",
        "InvalidArgumentError",
        "InvalidTypeError",
        "MjassistError",
        "SceneError",
        "SceneFileError",
        "SimulationError",
    ),
    "mjassist.features": (
        "SurfaceFeatures",
        "estimate_features",
        "scan",
    ),
    "mjassist.generate": ("generate_grasps",),
    "mjassist.grasps": (
        "CollisionChecker",
        "GraspCandidate",
        "Method",
        "Outcome",
        "Verification",
    ),
    "mjassist.gripper": ("GripperIndex",),
    "mjassist.intent": (
        "IntentEstimate",
        "IntentEstimator",
        "IntentMode",
        "SelectionCost",
    ),
    "mjassist.kde": ("PoseKDE",),
    "mjassist.lqr": (
        "CostSchedule",
        "GainTable",
        "PAPER_SCHEDULE",
        "solve_gains",
    ),
    "mjassist.metrics": (
        "TrialMetrics",
        "metrics",
    ),
    "mjassist.objects": (
        "ObjectInfo",
        "ShapeKind",
    ),
    "mjassist.operators": (
        "GoalSwitchingOperator",
        "KeyInput",
        "LaggyPilot",
        "NoisyPilot",
        "Observation",
        "Operator",
        "ParticipantParams",
        "ScriptedOperator",
        "SimulatedParticipant",
    ),
    "mjassist.plan": (
        "AssistancePlan",
        "plan_assistance",
    ),
    "mjassist.query": ("QueryDensity",),
    "mjassist.recording": (
        "TrialRecording",
        "record_trial",
    ),
    "mjassist.scene": (
        "MAX_OBJECTS",
        "Scene",
    ),
    "mjassist.select": ("GraspSet",),
    "mjassist.sensing": (
        "RangeScan",
        "range_scan",
    ),
    "mjassist.study": (
        "StudyConfig",
        "run_study",
    ),
    "mjassist.trajectory": (
        "TrajectoryBank",
        "plan_trajectories",
    ),
    "mjassist.trial": (
        "TrialSetup",
        "run_trial",
    ),
    "mjassist.trial_log": (
        "Event",
        "TrialLog",
    ),
    "mjassist.verify": (
        "verify_grasp",
        "verify_grasps",
    ),
    "mjassist.video": (
        "TrialRenderer",
        "render_trial",
        "trial_frames",
    ),
}
_EXPORTS = {name: module for module, names in _MODULES.items() for name in names}
_SUBMODULES = ("se2", "tasks")

if TYPE_CHECKING:
    from mjassist import se2  # mjassist.tasks ships from tasks/ and loads on first use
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
    from mjassist.recording import TrialRecording, record_trial
    from mjassist.scene import MAX_OBJECTS, Scene
    from mjassist.select import GraspSet
    from mjassist.sensing import RangeScan, range_scan
    from mjassist.study import StudyConfig, run_study
    from mjassist.trajectory import TrajectoryBank, plan_trajectories
    from mjassist.trial import TrialSetup, run_trial
    from mjassist.trial_log import Event, TrialLog
    from mjassist.verify import verify_grasp, verify_grasps
    from mjassist.video import TrialRenderer, render_trial, trial_frames


def __getattr__(name: str) -> object:
    if name in _SUBMODULES:
        return importlib.import_module(f"mjassist.{name}")
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value  # later look-ups are plain attribute reads
        return value
    raise AttributeError(f"module 'mjassist' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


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
    "tasks",
    "trial_frames",
    "verify_grasp",
    "verify_grasps",
]
