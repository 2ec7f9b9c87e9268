"""Trials in either world behind one interface: what the study, the evaluation, the sweep and the
command line call, so that they are written once.

``trial_world(world)`` gives a ``TrialWorld``: how a setup is prepared (from a seed or a user's
scene), how the operators are built by name, and how a trial runs. The planar world's entries
are the functions its results were produced with; the spatial world's are its SE(3) restatements
(``spatial_setup``, ``spatial_trial``, ``spatial_operators``, ``spatial_planner_operator``,
``spatial_emg_operator``). The spatial modules are imported only when the spatial world is used.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial_log import TrialLog
from mjassist.names import Robot, World, check_robot


@dataclass(frozen=True)
class TrialWorld:
    """One world's trial stages: ``prepare(seed, n_objects, *, bank, scene, target)`` a setup,
    ``from_plan(scene, features, plan, seed)`` a setup on a planned scene, ``load_scene(path)``
    a user's MJCF scene, ``run(setup, mode, operator, *, timeout_s, **options)`` a TrialLog, and
    ``operator(name, params_rng, rng, manual, noise, delay, setup)`` one of the operator models
    (the evaluation's and the study's names)."""

    world: World
    prepare: Callable[..., TrialSetup]
    from_plan: Callable[..., TrialSetup]
    load_scene: Callable[[str], Any]
    run: Callable[..., TrialLog]
    operator: Callable[..., Any]


def _planar() -> TrialWorld:
    from mjassist.experiment.trial import run_trial
    from mjassist.scene.scene import Scene

    return TrialWorld(
        World.PLANAR, TrialSetup.prepare, TrialSetup.from_plan, Scene.from_mjcf, run_trial, _planar_operator
    )


def _spatial(robot: Robot) -> TrialWorld:
    from mjassist.experiment.spatial_setup import SpatialTrialSetup
    from mjassist.experiment.spatial_trial import run_spatial_trial
    from mjassist.scene.spatial_scene import SpatialScene

    def load(path: str) -> SpatialScene:
        return SpatialScene.from_mjcf(path).with_robot(robot)

    return TrialWorld(
        World.SPATIAL,
        functools.partial(SpatialTrialSetup.prepare, robot=robot),
        SpatialTrialSetup.from_plan,
        load,
        run_spatial_trial,
        _spatial_operator,
    )


def trial_world(world: World | str, robot: Robot | str = Robot.FLOATING) -> TrialWorld:
    """The trial stages of ``world`` ("planar" or "spatial"), the spatial gripper carried by
    ``robot`` ("floating" or "jaco"; the planar world has only its own gripper)."""
    carrier = check_robot(world, robot)
    return _planar() if World.parse(world) is World.PLANAR else _spatial(carrier)


def _second_target(setup: TrialSetup) -> np.ndarray:
    """A goal-switching operator's second goal: the best candidate on another object."""
    others = [k for k, g in enumerate(setup.plan.bank.grasps) if g.object_id != setup.target_object]
    return setup.plan.bank.grasps[others[0]].pose if others else setup.intended_pose


@dataclass(frozen=True)
class _OperatorKinds:
    """One world's operator classes, by role (each takes the planar models' parameters)."""

    participant: Callable[..., Any]
    noisy: Callable[..., Any]
    laggy: Callable[..., Any]
    switching: Callable[..., Any]
    scripted: Callable[..., Any]
    planner: Callable[..., Any]
    emg: Callable[..., Any]


def _planar_kinds() -> _OperatorKinds:
    from mjassist.experiment import operators as ops
    from mjassist.experiment.emg_operator import EmgOperator
    from mjassist.experiment.planner_operator import PathPlanningOperator

    return _OperatorKinds(
        ops.SimulatedParticipant,
        ops.NoisyPilot,
        ops.LaggyPilot,
        ops.GoalSwitchingOperator,
        lambda manual: ops.ScriptedOperator(),  # the planar scripted operator never turns
        PathPlanningOperator,
        EmgOperator,
    )


def _spatial_kinds() -> _OperatorKinds:
    from mjassist.experiment import spatial_operators as sops
    from mjassist.experiment.spatial_emg_operator import SpatialEmgOperator
    from mjassist.experiment.spatial_planner_operator import SpatialPathPlanningOperator

    return _OperatorKinds(
        sops.SpatialParticipant,
        sops.SpatialNoisyPilot,
        sops.SpatialLaggyPilot,
        sops.SpatialGoalSwitchingOperator,
        lambda manual: sops.SpatialScriptedOperator(manual=manual),
        SpatialPathPlanningOperator,
        SpatialEmgOperator,
    )


def _make_operator(
    kinds: Callable[[], _OperatorKinds],
    name: str,
    params_rng: np.random.Generator,
    rng: np.random.Generator,
    manual: bool,
    *,
    noise: float = 1.0,
    delay: float = 1.0,
    setup: TrialSetup | None = None,
    params: Any = None,
) -> Any:
    """Operator model ``name`` of a world: its parameters drawn from ``params_rng`` (or
    ``params``, a participant's), scaled by ``noise`` and ``delay``, its stream ``rng``."""
    from mjassist.experiment.emg_operator import EmgParams
    from mjassist.experiment.operators import ParticipantParams, scaled
    from mjassist.experiment.planner_operator import PlannerParams

    if name not in OPERATOR_NAMES:
        raise InvalidArgumentError(f"unknown operator {name!r}; choose one of {list(OPERATOR_NAMES)}")
    k = kinds()
    if name in ("participant", "noisy", "laggy", "switching"):
        drawn = params if params is not None else ParticipantParams.draw(params_rng)
        person = k.participant(scaled(drawn, noise=noise, delay=delay), rng, manual=manual)
        if name == "switching":
            assert setup is not None
            return k.switching(person, _second_target(setup), switch_at_s=1.0)
        return {"noisy": k.noisy, "laggy": k.laggy}[name](person, rng) if name != "participant" else person
    if name == "scripted":
        return k.scripted(manual)
    if name == "planner":
        return k.planner(scaled(PlannerParams.draw(params_rng), noise=noise, delay=delay), rng, manual=manual)
    return k.emg(scaled(EmgParams.draw(params_rng), noise=noise, delay=delay), rng, manual=manual)


def _planar_operator(*args: Any, **kwargs: Any) -> Any:
    return _make_operator(_planar_kinds, *args, **kwargs)


def _spatial_operator(*args: Any, **kwargs: Any) -> Any:
    return _make_operator(_spatial_kinds, *args, **kwargs)


OPERATOR_NAMES = ("participant", "scripted", "noisy", "laggy", "switching", "planner", "emg")
