"""mjassist: assisted reach-to-grasp teleoperation of a planar gripper in MuJoCo.

The public API is re-exported here (see docs/api.md for a tour). Names load on first use, so
``import mjassist`` (and the command line's ``--help``) costs nothing until a stage is needed;
``from mjassist import Scene`` and ``mjassist.Scene`` work as usual.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from mjassist._version import __version__

# Which module defines each public name.
_MODULES: dict[str, tuple[str, ...]] = {
    "mjassist.grasping.antipodal": ("antipodal_grasps",),
    "mjassist.assistance.assist": ("Assistant",),
    "mjassist.assistance.command": (
        "Command",
        "StepInfo",
        "UserInput",
    ),
    "mjassist.names": ("Mode",),
    "mjassist.grasping.contact_model": (
        "ContactModel",
        "LinkContacts",
    ),
    "mjassist.grasping.demo": (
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
    "mjassist.perception.features": (
        "SurfaceFeatures",
        "estimate_features",
        "scan",
    ),
    "mjassist.grasping.generate": ("generate_grasps",),
    "mjassist.grasping.grasps": (
        "CollisionChecker",
        "GraspCandidate",
        "Method",
        "Outcome",
        "Verification",
    ),
    "mjassist.hands.gripper": ("GripperIndex",),
    "mjassist.assistance.intent": (
        "IntentEstimate",
        "IntentEstimator",
        "IntentMode",
        "SelectionCost",
    ),
    "mjassist.grasping.kde": ("PoseKDE",),
    "mjassist.assistance.lqr": (
        "CostSchedule",
        "GainTable",
        "PAPER_SCHEDULE",
        "solve_gains",
    ),
    "mjassist.experiment.metrics": (
        "TrialMetrics",
        "metrics",
    ),
    "mjassist.scene.objects": (
        "ObjectInfo",
        "ShapeKind",
    ),
    "mjassist.experiment.operators": (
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
    "mjassist.assistance.plan": (
        "AssistancePlan",
        "merge_near_duplicates",
        "plan_assistance",
    ),
    "mjassist.grasping.query": ("QueryDensity",),
    "mjassist.viz.recording": (
        "TrialRecording",
        "record_trial",
    ),
    "mjassist.scene.scene": (
        "MAX_OBJECTS",
        "Scene",
    ),
    "mjassist.grasping.select": ("GraspSet",),
    "mjassist.perception.sensing": (
        "RangeScan",
        "range_scan",
    ),
    "mjassist.experiment.study": (
        "StudyConfig",
        "run_study",
    ),
    "mjassist.assistance.trajectory": (
        "TrajectoryBank",
        "plan_trajectories",
    ),
    "mjassist.experiment.setup": ("TrialSetup",),
    "mjassist.experiment.evaluation": ("EvaluationConfig", "run_evaluation"),
    "mjassist.experiment.strict": ("StrictMetrics", "strict_metrics"),
    "mjassist.experiment.planner_operator": ("PathPlanningOperator", "PlannerParams"),
    "mjassist.experiment.emg_operator": ("EmgOperator", "EmgParams"),
    "mjassist.experiment.trial": ("run_trial",),
    "mjassist.experiment.trial_log": (
        "Event",
        "TrialLog",
    ),
    "mjassist.grasping.verify": (
        "verify_grasp",
        "verify_grasps",
    ),
    "mjassist.viz.video": (
        "TrialRenderer",
        "render_trial",
        "trial_frames",
    ),
}
_EXPORTS = {name: module for module, names in _MODULES.items() for name in names}
_SUBMODULES = {"se2": "mjassist.geometry.se2", "tasks": "mjassist.tasks"}

if TYPE_CHECKING:
    from mjassist.assistance.assist import Assistant
    from mjassist.assistance.command import Command, StepInfo, UserInput
    from mjassist.assistance.intent import IntentEstimate, IntentEstimator, IntentMode, SelectionCost
    from mjassist.assistance.lqr import PAPER_SCHEDULE, CostSchedule, GainTable, solve_gains
    from mjassist.assistance.plan import AssistancePlan, merge_near_duplicates, plan_assistance
    from mjassist.assistance.trajectory import TrajectoryBank, plan_trajectories
    from mjassist.errors import (
        DataFileError,
        InvalidArgumentError,
        InvalidTypeError,
        MjassistError,
        SceneError,
        SceneFileError,
        SimulationError,
    )
    from mjassist.experiment.emg_operator import EmgOperator, EmgParams
    from mjassist.experiment.evaluation import EvaluationConfig, run_evaluation
    from mjassist.experiment.metrics import TrialMetrics, metrics
    from mjassist.experiment.operators import (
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
    from mjassist.experiment.planner_operator import PathPlanningOperator, PlannerParams
    from mjassist.experiment.setup import TrialSetup
    from mjassist.experiment.strict import StrictMetrics, strict_metrics
    from mjassist.experiment.study import StudyConfig, run_study
    from mjassist.experiment.trial import run_trial
    from mjassist.experiment.trial_log import Event, TrialLog
    from mjassist.geometry import se2  # mjassist.tasks ships from tasks/ and loads on first use
    from mjassist.grasping.antipodal import antipodal_grasps
    from mjassist.grasping.contact_model import ContactModel, LinkContacts
    from mjassist.grasping.demo import Demonstration, available_demos, load_demo
    from mjassist.grasping.generate import generate_grasps
    from mjassist.grasping.grasps import CollisionChecker, GraspCandidate, Method, Outcome, Verification
    from mjassist.grasping.kde import PoseKDE
    from mjassist.grasping.query import QueryDensity
    from mjassist.grasping.select import GraspSet
    from mjassist.grasping.verify import verify_grasp, verify_grasps
    from mjassist.hands.gripper import GripperIndex
    from mjassist.names import Mode
    from mjassist.perception.features import SurfaceFeatures, estimate_features, scan
    from mjassist.perception.sensing import RangeScan, range_scan
    from mjassist.scene.objects import ObjectInfo, ShapeKind
    from mjassist.scene.scene import MAX_OBJECTS, Scene
    from mjassist.viz.recording import TrialRecording, record_trial
    from mjassist.viz.video import TrialRenderer, render_trial, trial_frames


def __getattr__(name: str) -> object:
    if name in _SUBMODULES:
        return importlib.import_module(_SUBMODULES[name])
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
    "EmgOperator",
    "EmgParams",
    "EvaluationConfig",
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
    "PathPlanningOperator",
    "PlannerParams",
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
    "StrictMetrics",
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
    "merge_near_duplicates",
    "metrics",
    "plan_assistance",
    "plan_trajectories",
    "range_scan",
    "record_trial",
    "render_trial",
    "run_evaluation",
    "run_study",
    "run_trial",
    "scan",
    "se2",
    "solve_gains",
    "strict_metrics",
    "tasks",
    "trial_frames",
    "verify_grasp",
    "verify_grasps",
]
