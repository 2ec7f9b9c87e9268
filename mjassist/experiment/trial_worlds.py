"""Trials in either world behind one interface: what the study, the evaluation, the sweep and the
command line call, so that they are written once.

``trial_world(world)`` gives a ``TrialWorld``: how a setup is prepared (from a seed or a user's
scene), how the operators are built by name, and how a trial runs. The planar world's entries
are the functions its results were produced with; the spatial world's are its SE(3) restatements
(``spatial_setup``, ``spatial_trial``, ``spatial_operators``, ``spatial_planner_operator``,
``spatial_emg_operator``). The spatial modules are imported only when the spatial world is used.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial_log import TrialLog
from mjassist.names import World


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


def _spatial() -> TrialWorld:
    from mjassist.experiment.spatial_setup import SpatialTrialSetup
    from mjassist.experiment.spatial_trial import run_spatial_trial
    from mjassist.scene.spatial_scene import SpatialScene

    return TrialWorld(
        World.SPATIAL,
        SpatialTrialSetup.prepare,
        SpatialTrialSetup.from_plan,
        SpatialScene.from_mjcf,
        run_spatial_trial,
        _spatial_operator,
    )


def trial_world(world: World | str) -> TrialWorld:
    """The trial stages of ``world`` ("planar" or "spatial")."""
    return _planar() if World.parse(world) is World.PLANAR else _spatial()


def _second_target(setup: TrialSetup) -> np.ndarray:
    """A goal-switching operator's second goal: the best candidate on another object."""
    others = [k for k, g in enumerate(setup.plan.bank.grasps) if g.object_id != setup.target_object]
    return setup.plan.bank.grasps[others[0]].pose if others else setup.intended_pose


def _planar_operator(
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
    from mjassist.experiment import operators as ops

    if name in ("participant", "noisy", "laggy", "switching"):
        drawn = params if params is not None else ops.ParticipantParams.draw(params_rng)
        person = ops.SimulatedParticipant(ops.scaled(drawn, noise=noise, delay=delay), rng, manual=manual)
        if name == "noisy":
            return ops.NoisyPilot(person, rng)
        if name == "laggy":
            return ops.LaggyPilot(person, rng)
        if name == "switching":
            assert setup is not None
            return ops.GoalSwitchingOperator(person, _second_target(setup), switch_at_s=1.0)
        return person
    if name == "scripted":
        return ops.ScriptedOperator()
    if name == "planner":
        from mjassist.experiment.planner_operator import PathPlanningOperator, PlannerParams

        return PathPlanningOperator(
            ops.scaled(PlannerParams.draw(params_rng), noise=noise, delay=delay), rng, manual=manual
        )
    if name == "emg":
        from mjassist.experiment.emg_operator import EmgOperator, EmgParams

        return EmgOperator(
            ops.scaled(EmgParams.draw(params_rng), noise=noise, delay=delay), rng, manual=manual
        )
    raise InvalidArgumentError(f"unknown operator {name!r}; choose one of {list(OPERATOR_NAMES)}")


def _spatial_operator(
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
    from mjassist.experiment import operators as ops
    from mjassist.experiment import spatial_operators as sops

    if name in ("participant", "noisy", "laggy", "switching"):
        drawn = params if params is not None else ops.ParticipantParams.draw(params_rng)
        person = sops.SpatialParticipant(ops.scaled(drawn, noise=noise, delay=delay), rng, manual=manual)
        if name == "noisy":
            return sops.SpatialNoisyPilot(person, rng)
        if name == "laggy":
            return sops.SpatialLaggyPilot(person, rng)
        if name == "switching":
            assert setup is not None
            return sops.SpatialGoalSwitchingOperator(person, _second_target(setup), switch_at_s=1.0)
        return person
    if name == "scripted":
        return sops.SpatialScriptedOperator(manual=manual)
    if name == "planner":
        from mjassist.experiment.planner_operator import PlannerParams
        from mjassist.experiment.spatial_planner_operator import SpatialPathPlanningOperator

        drawn = ops.scaled(PlannerParams.draw(params_rng), noise=noise, delay=delay)
        return SpatialPathPlanningOperator(drawn, rng, manual=manual)
    if name == "emg":
        from mjassist.experiment.emg_operator import EmgParams
        from mjassist.experiment.spatial_emg_operator import SpatialEmgOperator

        return SpatialEmgOperator(
            ops.scaled(EmgParams.draw(params_rng), noise=noise, delay=delay), rng, manual=manual
        )
    raise InvalidArgumentError(f"unknown operator {name!r}; choose one of {list(OPERATOR_NAMES)}")


OPERATOR_NAMES = ("participant", "scripted", "noisy", "laggy", "switching", "planner", "emg")
