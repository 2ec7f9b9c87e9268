"""The ``planar_grasp`` domain: reach-to-grasp in procedurally generated clutter.

Every episode draws a new clutter scene from the task's ``random`` state (``random``: an int
seed, a numpy ``RandomState`` or ``Generator``, or None for fresh entropy; each episode draws an
int seed for ``Scene.generate``), senses it, generates candidate grasps from the shipped pinch
model and plans the assistance (``plan_assistance``) at the environment's control timestep; the
physics is then reloaded with that scene's compiled model at its settled state. A scene without
any planned grasp is replaced by the next draw. Tasks:

- ``manual``: the action is the gripper's own controls (vx, vz m/s; theta rad; aperture m), bounded
  by the actuators' ``ctrlrange``.
- ``assisted``: the action is the user's velocity (vx, vz), each in [-0.1, 0.1] m/s (the keypad's
  speed: at most 5.7 mm per 40 ms step, which the assistant is tuned for; its servos take
  0.5 m/s). An ``Assistant`` (``mode``, default ``bayes``) turns it into the controls each step,
  sets theta and the fingers and closes on arrival; the system then grips, lifts ``LIFT_M`` and
  holds the hand there (the agent's actions are ignored from the close on): the sequence of
  ``run_trial``, one ``PhaseMachine`` (``mjassist.experiment.phases``, ``TASK_PHASES``: the hold
  servos the hand to where the lift ended, since the absorbing success holds the object to the
  time limit).
- ``grasp_target``: ``assisted`` with a designated target object (drawn among those with a planned
  grasp) and its intended grasp (its best-ranked candidate) in the observation.

Actions outside the spec are clipped to it; non-finite actions raise ``InvalidArgumentError``
before anything is changed. Observations are float64 and fixed in shape: the candidates are
padded to ``MAX_CANDIDATES`` with ``candidate_mask`` 0 (and zeros). ``candidate_*``,
``target_grasp`` and ``target_candidate`` are the plan's and static within an episode;
``fingertip_touch`` (1 where a fingertip touches an object) is rarely non-zero under random actions;
``succeeded`` is 1 from the step of success on. In renders (``physics.render``) the target of
``grasp_target`` is coloured ``TARGET_RGBA`` (magenta, as in trial videos).

Reward, per step in [0, 1] (dm_control's range). Success is absorbing: from the step an object
(the target, in ``grasp_target``) has risen ``MIN_RISE * LIFT_M`` = 4 cm above its settled height
with both fingertips on it, every step pays 1 until the time limit, and the agent's actions are
ignored (the system holds the object still; ``succeeded`` is 1). Until then the shaped reward
``0.5 reach (0.5 + 0.5 aligned) + 0.25 touching`` in [0, ``MAX_SHAPED_REWARD`` = 0.75], where
``reach`` = ``tolerance`` of the TCP's distance to the reference grasp (1 within 5 mm, 0.1 at
30 cm beyond), ``aligned`` the same of its orientation error (1 within 5 degrees, 0.1 at 90; a
grasp and its turn by pi are the same grasp), ``touching`` the share of fingertips on the grasp's
object. The reference grasp moves with its object; it is the nearest candidate (``manual``), the
assistant's selected one (``assisted``, nearest while none is) or the intended one
(``grasp_target``). So a success pays out the rest of the horizon at the highest per-step reward
and anything short of it at most 0.75 a step: from any state, succeeding now is worth more than
any way of going on without succeeding, and sooner more than later, for any time limit and any
discount. Dawdling cannot farm the shaping: it earns at most 0.75 a step (uniformly random
actions earn under 0.1 on average at the defaults, a scripted policy that succeeds about 0.9).

Episodes end at the time limit (discount 1), in the assisted tasks also when the lift and hold
end without a success (a failed grasp: discount 0, nothing more to earn). Task and environment
settings are checked when the environment is made: ``time_limit`` > 0 (``inf`` for none),
``control_timestep`` a positive multiple of the physics timestep (2 ms) or ``n_sub_steps`` >= 1
(not both); bad ones raise ``InvalidArgumentError`` / ``InvalidTypeError`` naming what is valid.
"""

from __future__ import annotations

import collections
from typing import Any

import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.utils import containers
from dm_env import specs

from mjassist.arrays import FloatArray
from mjassist.assistance.assist import Assistant, Mode
from mjassist.assistance.command import StepInfo
from mjassist.errors import InvalidArgumentError
from mjassist.experiment.operators import KEYPAD_SPEED_M_S
from mjassist.experiment.phases import SUCCESS_RISE_M, TASK_PHASES, Phase, PhaseMachine
from mjassist.experiment.setup import TrialSetup
from mjassist.geometry.space import SE2
from mjassist.grasping.generate import DEFAULT_SAMPLES
from mjassist.resources import PLANAR_SCENE, model_file

from .grasp_task import MAX_CANDIDATES, MAX_SHAPED_REWARD, GraspTask
from .planar_physics import TARGET_RGBA, Physics
from .policies import RandomPolicy, ScriptedPolicy
from .settings import environment_settings

__all__ = [
    "MAX_CANDIDATES",
    "MAX_SHAPED_REWARD",
    "SUCCESS_RISE_M",
    "SUITE",
    "TARGET_RGBA",
    "Assisted",
    "Episode",
    "GraspTarget",
    "GraspTask",
    "Manual",
    "Physics",
    "RandomPolicy",
    "ScriptedPolicy",
    "assisted",
    "grasp_target",
    "manual",
]

SUITE = containers.TaggedTasks()

# An episode's setup is a trial's: one type (the name is kept for code written against the tasks).
Episode = TrialSetup

DEFAULT_TIME_LIMIT_S = 20.0  # as run_trial's timeout
DEFAULT_OBJECTS = 5
USER_SPEED_M_S = KEYPAD_SPEED_M_S  # the assisted tasks' action bound per axis


class Manual(GraspTask):
    """The agent drives the gripper's actuators directly; any object counts."""

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        spec = mujoco.action_spec(physics)
        names = "\t".join(physics.model.id2name(i, "actuator") for i in range(physics.model.nu))
        return specs.BoundedArray(spec.shape, spec.dtype, spec.minimum, spec.maximum, name=names)

    def before_step(self, action: Any, physics: Physics) -> None:
        ctrl = self._checked(action, self.action_spec(physics))
        if self._succeeded:  # the absorbing state: the system holds the hand, theta and fingers
            ctrl = self._hold.copy()
            now = SE2.translation(physics.tcp_pose())
            hold = TASK_PHASES.hold_velocity(self._hold_at, now, self.control_timestep)
            ctrl[list(physics.hand.actuator_ids[:2])] = hold
        physics.set_control(ctrl)

    def _on_success(self, physics: Physics) -> None:
        self._hold = np.array(physics.data.ctrl, dtype=np.float64)
        self._hold_at = SE2.translation(physics.tcp_pose())


class Assisted(GraspTask):
    """The agent is the user: its velocity goes through the assistant; any object counts."""

    def __init__(self, *, mode: Mode | str = Mode.BAYES, **kwargs: Any) -> None:
        try:
            self.mode = Mode(mode)
        except ValueError:
            raise InvalidArgumentError(
                f"unknown mode {mode!r}; choose one of {[m.value for m in Mode if m is not Mode.MANUAL]}"
            ) from None
        if self.mode is Mode.MANUAL:
            raise InvalidArgumentError(
                "mode 'manual' passes the input through: use the 'manual' task instead"
            )
        super().__init__(**kwargs)
        self.phases = PhaseMachine(self.control_timestep, TASK_PHASES)  # until the first episode's

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        return specs.BoundedArray((2,), np.float64, -USER_SPEED_M_S, USER_SPEED_M_S, name="user_vx\tuser_vz")

    def _start(self, physics: Physics) -> None:
        assert self._episode is not None
        self.assistant: Assistant = self._episode.plan.assistant(self.mode)
        self.assistant.reset(physics.tcp_pose(), physics.aperture())
        self.step_info: StepInfo | None = None
        self.phases = PhaseMachine(self.control_timestep, TASK_PHASES)
        self._ctrl = np.array(physics.data.ctrl, dtype=np.float64)

    @property
    def phase(self) -> Phase:
        """Where the episode's grasp is in the sequence (``phases``)."""
        return self.phases.phase

    def before_step(self, action: Any, physics: Physics) -> None:
        user = self._checked(action, self.action_spec(physics))
        tcp, phases = physics.tcp_pose(), self.phases
        if phases.phase is Phase.REACH:
            command, self.step_info = self.assistant.step(tcp, user)
            self._ctrl = command.ctrl
            if command.closing:
                phases.close(tcp)
        else:  # the system grips, lifts and holds; the agent's actions are ignored
            phases.advance(tcp)
            self._ctrl[list(physics.hand.actuator_ids[:2])] = phases.velocity(tcp)
        physics.set_control(self._ctrl)

    def failed(self) -> bool:
        """The lift and hold ended without a success (a failed grasp)."""
        return self._episode is not None and self.phase is Phase.DONE and not self._succeeded

    def reference_grasp(self, physics: Physics, grasps: FloatArray) -> int:
        selected = self.step_info.selected if self.step_info is not None else -1
        return selected if selected >= 0 else super().reference_grasp(physics, grasps)

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        k = (MAX_CANDIDATES,)
        return {
            **super().observation_shapes(),
            "candidate_costs": k,
            "candidate_belief": k,
            "selected": k,
            "assistance_weight": (),
        }

    def get_observation(self, physics: Physics) -> collections.OrderedDict[str, Any]:
        obs = super().get_observation(physics)
        if self._episode is None:
            return obs
        m = len(self._episode.plan.bank)
        costs, belief, selected = np.zeros(MAX_CANDIDATES), np.zeros(MAX_CANDIDATES), np.zeros(MAX_CANDIDATES)
        info = self.step_info
        if info is not None:
            costs[:m], belief[:m] = info.costs, info.belief
            if info.selected >= 0:
                selected[info.selected] = 1.0
        elif self.assistant.estimator is not None:
            belief[:m] = self.assistant.estimator.belief
        obs["candidate_costs"], obs["candidate_belief"], obs["selected"] = costs, belief, selected
        obs["assistance_weight"] = np.float64(info.weight if info is not None else 0.0)
        return obs


class GraspTarget(Assisted):
    """``Assisted`` with a designated target: only grasping it counts."""

    targeted = True

    def _static_observations(self, ep: TrialSetup) -> dict[str, FloatArray]:
        obs = super()._static_observations(ep)
        obs["target_grasp"] = self._grasp_pose[ep.intended].copy()
        obs["target_candidate"] = np.zeros(MAX_CANDIDATES)
        obs["target_candidate"][ep.intended] = 1.0
        return obs

    def reference_grasp(self, physics: Physics, grasps: FloatArray) -> int:
        assert self._episode is not None
        return self._episode.intended

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        shapes = super().observation_shapes()
        return {**shapes, "target_pose": (3,), "target_grasp": (3,), "target_candidate": (MAX_CANDIDATES,)}

    def get_observation(self, physics: Physics) -> collections.OrderedDict[str, Any]:
        obs = super().get_observation(physics)
        if self._episode is not None:
            target = self._episode.object_names[self._episode.target_object]
            obs["target_pose"] = physics.object_poses([target])[0]
            obs.move_to_end("target_grasp")
            obs.move_to_end("target_candidate")
        return obs


# -- the task factories ------------------------------------------------------------------------------


def _make(
    task_type: type[GraspTask],
    time_limit: float,
    environment_kwargs: dict[str, Any] | None,
    **task_kwargs: Any,
) -> control.Environment:
    """The environment of a ``task_type`` task on an empty scene (the first reset loads the first
    clutter), its settings checked first (``_environment_settings``); the task plans at the
    environment's control timestep."""
    physics = Physics.from_xml_path(str(model_file(PLANAR_SCENE)))
    settings = environment_settings(time_limit, environment_kwargs, physics.timestep())
    task = task_type(**task_kwargs)
    env = control.Environment(physics, task, **settings)
    task.control_timestep = env.control_timestep()
    return env


@SUITE.add("hard")
def manual(
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    random: int | np.random.RandomState | np.random.Generator | None = None,
    n_objects: int = DEFAULT_OBJECTS,
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """Grasp and lift any object, driving the gripper's actuators directly."""
    return _make(
        Manual,
        time_limit,
        environment_kwargs,
        n_objects=n_objects,
        verify=verify,
        n_samples=n_samples,
        random=random,
    )


@SUITE.add("easy", "assisted")
def assisted(
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    random: int | np.random.RandomState | np.random.Generator | None = None,
    n_objects: int = DEFAULT_OBJECTS,
    mode: str = "bayes",
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """Grasp and lift any object as the user of the assistant (``mode``)."""
    return _make(
        Assisted,
        time_limit,
        environment_kwargs,
        mode=mode,
        n_objects=n_objects,
        verify=verify,
        n_samples=n_samples,
        random=random,
    )


@SUITE.add("benchmarking", "assisted")
def grasp_target(
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    random: int | np.random.RandomState | np.random.Generator | None = None,
    n_objects: int = DEFAULT_OBJECTS,
    mode: str = "bayes",
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """Grasp and lift the designated target object as the user of the assistant (``mode``)."""
    return _make(
        GraspTarget,
        time_limit,
        environment_kwargs,
        mode=mode,
        n_objects=n_objects,
        verify=verify,
        n_samples=n_samples,
        random=random,
    )
