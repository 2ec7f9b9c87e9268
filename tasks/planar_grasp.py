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
  sets theta and the fingers and closes on arrival; the system then lifts ``LIFT_M`` and holds
  the hand there (the agent's actions are ignored from the close on), as in ``run_trial``.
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
import collections.abc
import enum
import logging
import math
import numbers
import time
from typing import Any

import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers, rewards
from dm_env import specs
from numpy.typing import NDArray

from mjassist.assistance.assist import Assistant, Mode, StepInfo
from mjassist.assistance.plan import sense_and_plan
from mjassist.assistance.trajectory import CONTROL_DT_S
from mjassist.errors import InvalidArgumentError, InvalidTypeError, SceneError
from mjassist.experiment.operators import KEYPAD_SPEED_M_S
from mjassist.experiment.trial import HOLD_S, LIFT_M, LIFT_SPEED_M_S, MIN_RISE, SETTLE_GRIP_S
from mjassist.geometry import se2
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.generate import DEFAULT_SAMPLES
from mjassist.resources import PLANAR_SCENE, model_file
from mjassist.scene.scene import MAX_OBJECTS, Scene

from .planar_physics import TARGET_RGBA, Episode, Physics
from .policies import RandomPolicy, ScriptedPolicy
from .settings import check_random, environment_settings

__all__ = [
    "MAX_SHAPED_REWARD",
    "SUITE",
    "TARGET_RGBA",
    "Assisted",
    "Episode",
    "GraspTarget",
    "Manual",
    "Physics",
    "RandomPolicy",
    "ScriptedPolicy",
    "assisted",
    "grasp_target",
    "manual",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

SUITE = containers.TaggedTasks()

DEFAULT_TIME_LIMIT_S = 20.0  # as run_trial's timeout
DEFAULT_OBJECTS = 5
MAX_CANDIDATES = 16
USER_SPEED_M_S = KEYPAD_SPEED_M_S  # the assisted tasks' action bound per axis
CLOSE_M = 0.005  # reach is 1 within this of the grasp (the assistant's close tolerance)
CLOSE_RAD = math.radians(5.0)
REACH_MARGIN_M = 0.3  # reach is 0.1 this far beyond CLOSE_M: the start pose is ~0.27 m above the table
ALIGN_MARGIN_RAD = math.pi / 2.0
SUCCESS_RISE_M = MIN_RISE * LIFT_M
SETUP_ATTEMPTS = 10
HOLD_GAIN_PER_S = 5.0  # holding the lifted object: position error -> velocity command (0.2 s lag)
MAX_SHAPED_REWARD = 0.75  # the shaped reward's most (0.5 reach + 0.25 touching); success pays 1
class _Stage(enum.Enum):
    REACH = "reach"
    GRIP = "grip"  # fingers closing onto the object
    LIFT = "lift"
    HOLD = "hold"
    DONE = "done"  # lifted and held without success: a failed grasp


class _GraspTask(base.Task):
    """What every planar_grasp task shares: the per-episode scene and plan, observations of the
    gripper, objects and candidates, the shaped reward and the (absorbing) success."""

    targeted = False

    def __init__(
        self,
        *,
        n_objects: int,
        verify: bool,
        n_samples: int,
        random: int | np.random.RandomState | np.random.Generator | None,
    ) -> None:
        for name, v, lo, hi in (
            ("n_objects", n_objects, 1, MAX_OBJECTS),
            ("n_samples", n_samples, 1, 100_000),
        ):
            if isinstance(v, bool) or not isinstance(v, numbers.Integral):
                raise InvalidTypeError(f"{name} must be an integer; got {v!r}")
            if not lo <= v <= hi:
                raise InvalidArgumentError(f"{name} must be in [{lo}, {hi}]; got {v}")
        if not isinstance(verify, bool):
            raise InvalidTypeError(f"verify must be a bool; got {verify!r}")
        self.n_objects, self.verify, self.n_samples = int(n_objects), verify, int(n_samples)
        self.control_timestep = CONTROL_DT_S  # the environment sets its own (see _make)
        self._contact = ContactModel.from_demo("pinch")
        self._episode: Episode | None = None
        self._succeeded = False
        super().__init__(random=check_random(random))

    @property
    def episode(self) -> Episode | None:
        """The current episode's setup (None before the first reset)."""
        return self._episode

    @property
    def succeeded(self) -> bool:
        """Whether the current episode has succeeded (it stays so: success is absorbing)."""
        return self._succeeded

    # -- episode setup ------------------------------------------------------------------------

    def initialize_episode(self, physics: Physics) -> None:
        self._episode = ep = self._prepare()
        physics.load_scene(ep.scene)
        grasps = ep.plan.bank.grasps
        self._poses0 = physics.object_poses(ep.object_names)
        self._heights0 = physics.object_heights(ep.object_names)
        self._grasp_pose = np.array([g.pose for g in grasps])  # (m, 3) as planned
        self._grasp_object = np.array([g.object_id for g in grasps], dtype=np.int64)
        owner = np.where(self._grasp_object >= 0, self._grasp_object, 0)
        self._grasp_in_object = se2.between(self._poses0[owner], self._grasp_pose)
        self._static = self._static_observations(ep)
        self._succeeded = False
        if self.targeted:
            physics.paint_object(ep.object_names[ep.target_object], TARGET_RGBA)
        self._start(physics)
        super().initialize_episode(physics)

    def _prepare(self) -> Episode:
        t0 = time.perf_counter()
        for _ in range(SETUP_ATTEMPTS):
            seed = int(self.random.randint(0, 2**31 - 1))
            try:
                scene = Scene.generate(seed, self.n_objects)
            except SceneError as err:
                log.debug("scene seed %d rejected: %s", seed, err)
                continue
            features, plan = sense_and_plan(
                scene,
                self._contact,
                seed=seed,
                verify=self.verify,
                n_samples=self.n_samples,
                max_candidates=MAX_CANDIDATES,
                dt_s=self.control_timestep,
            )
            objects = plan.objects
            if not objects:
                log.debug("scene seed %d has no planned grasp on an object", seed)
                continue
            target, intended = -1, -1
            if self.targeted:
                target = int(objects[self.random.randint(len(objects))])
                intended = plan.best_candidate_of(target)
            return Episode(scene, features, plan, target, intended, seed, time.perf_counter() - t0)
        raise SceneError(
            f"no scene of {self.n_objects} objects had a planned grasp in {SETUP_ATTEMPTS} draws; "
            "use more objects"
        )

    def _start(self, physics: Physics) -> None:
        """Per-episode state of a subclass, after the physics holds the new scene."""

    def _on_success(self, physics: Physics) -> None:
        """What a subclass does on the step the episode succeeds."""

    # -- observations ---------------------------------------------------------------------------

    def _static_observations(self, ep: Episode) -> dict[str, FloatArray]:
        m, k = len(ep.plan.bank), MAX_CANDIDATES
        obs = {
            "candidate_poses": np.zeros((k, 3)),
            "candidate_apertures": np.zeros(k),
            "candidate_mask": np.zeros(k),
        }
        obs["candidate_poses"][:m] = self._grasp_pose
        obs["candidate_apertures"][:m] = [g.aperture_m for g in ep.plan.bank.grasps]
        obs["candidate_mask"][:m] = 1.0
        return obs

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        """Name -> shape of every observation (all float64), in order."""
        return {
            "tcp_pose": (3,),
            "tcp_velocity": (3,),
            "aperture": (),
            "fingertip_touch": (2,),
            "succeeded": (),
            "object_poses": (self.n_objects, 3),
            "candidate_poses": (MAX_CANDIDATES, 3),
            "candidate_apertures": (MAX_CANDIDATES,),
            "candidate_mask": (MAX_CANDIDATES,),
        }

    def get_observation(self, physics: Physics) -> collections.OrderedDict[str, Any]:
        """Fresh arrays every call; zeros before the first episode (so specs can be inferred)."""
        obs: collections.OrderedDict[str, Any] = collections.OrderedDict()
        if self._episode is None:
            for name, shape in self.observation_shapes().items():
                obs[name] = np.zeros(shape)
            return obs
        names = self._episode.object_names
        obs["tcp_pose"] = physics.tcp_pose()
        obs["tcp_velocity"] = physics.tcp_velocity()
        obs["aperture"] = np.float64(physics.aperture())
        obs["fingertip_touch"] = np.any(physics.fingertip_contacts(names), axis=1).astype(np.float64)
        obs["succeeded"] = np.float64(self._succeeded)
        obs["object_poses"] = physics.object_poses(names)
        for name, value in self._static.items():
            obs[name] = value.copy()
        return obs

    # -- reward and termination -------------------------------------------------------------------

    def grasp_poses(self, physics: Physics) -> FloatArray:
        """(m, 3) the planned grasps moved with their objects since the episode began."""
        assert self._episode is not None
        now = physics.object_poses(self._episode.object_names)
        owner = np.where(self._grasp_object >= 0, self._grasp_object, 0)
        moved = se2.compose(now[owner], self._grasp_in_object)
        return np.where((self._grasp_object >= 0)[:, None], moved, self._grasp_pose)

    def reference_grasp(self, physics: Physics, grasps: FloatArray) -> int:
        """The candidate the shaped reward measures against (here: the nearest)."""
        return int(np.argmin(np.hypot(*(grasps[:, :2] - physics.tcp_pose()[:2]).T)))

    def lifted(self, physics: Physics) -> bool:
        """Whether an eligible object is now SUCCESS_RISE_M above its settled height with both
        fingertips on it (the success test; ``succeeded`` keeps it once true)."""
        ep = self._episode
        if ep is None:
            return False
        names = ep.object_names
        risen = physics.object_heights(names) - self._heights0 >= SUCCESS_RISE_M
        held = risen & physics.grasping(names)
        return bool(held[ep.target_object] if self.targeted else held.any())

    def failed(self) -> bool:
        return False

    def get_reward(self, physics: Physics) -> float:
        """1 once succeeded, else the shaped reward in [0, MAX_SHAPED_REWARD] (module docstring)."""
        if self._episode is None:
            return 0.0
        if self._succeeded:
            return 1.0
        grasps = self.grasp_poses(physics)
        k = self.reference_grasp(physics, grasps)
        tcp = physics.tcp_pose()
        reach = rewards.tolerance(float(np.hypot(*(tcp[:2] - grasps[k, :2]))), (0.0, CLOSE_M), REACH_MARGIN_M)
        turn = abs(float(se2.wrap_angle(tcp[2] - grasps[k, 2])))
        turn = min(turn, math.pi - turn)  # the fingers are identical: theta + pi is the same grasp
        aligned = rewards.tolerance(turn, (0.0, CLOSE_RAD), ALIGN_MARGIN_RAD)
        obj = int(self._grasp_object[k])
        touching = (
            float(physics.fingertip_contacts([self._episode.object_names[obj]]).mean()) if obj >= 0 else 0.0
        )
        return float(0.5 * reach * (0.5 + 0.5 * aligned) + 0.25 * touching)

    def get_termination(self, physics: Physics) -> float | None:
        return 0.0 if self.failed() else None

    def after_step(self, physics: Physics) -> None:
        if self._episode is not None and not self._succeeded and self.lifted(physics):
            self._succeeded = True
            self._on_success(physics)
        if self.visualize_reward:
            physics.show_reward(self.get_reward(physics))

    def _holding_velocity(self, physics: Physics, xz: FloatArray) -> FloatArray:
        """(2,) the velocity command (m/s) that holds the TCP at world ``xz`` (2,): the velocity
        servos alone let a hand that carries an object sink ~2.5 mm/s."""
        gain = min(HOLD_GAIN_PER_S, 0.5 / self.control_timestep)  # stable at any control step
        error = xz - physics.tcp_pose()[:2]
        return np.asarray(np.clip(gain * error, -LIFT_SPEED_M_S, LIFT_SPEED_M_S), dtype=np.float64)

    def _checked(self, action: Any, spec: specs.BoundedArray) -> FloatArray:
        """``action`` as float64 of the spec's shape, clipped to its bounds; raises on NaN/inf."""
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise InvalidTypeError(f"action must be {spec.shape} numbers; got {action!r}") from err
        if a.shape != spec.shape:
            raise InvalidArgumentError(f"action must have shape {spec.shape} ({spec.name}); got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise InvalidArgumentError(
                f"action must be finite; got {a} ({spec.name}, bounds {spec.minimum} to {spec.maximum})"
            )
        return np.clip(a, spec.minimum, spec.maximum)


class Manual(_GraspTask):
    """The agent drives the gripper's actuators directly; any object counts."""

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        spec = mujoco.action_spec(physics)
        names = "\t".join(physics.model.id2name(i, "actuator") for i in range(physics.model.nu))
        return specs.BoundedArray(spec.shape, spec.dtype, spec.minimum, spec.maximum, name=names)

    def before_step(self, action: Any, physics: Physics) -> None:
        ctrl = self._checked(action, self.action_spec(physics))
        if self._succeeded:  # the absorbing state: the system holds the hand, theta and fingers
            ctrl = self._hold.copy()
            ctrl[:2] = self._holding_velocity(physics, self._hold_xz)
        physics.set_control(ctrl)

    def _on_success(self, physics: Physics) -> None:
        self._hold = np.array(physics.data.ctrl, dtype=np.float64)
        self._hold_xz = physics.tcp_pose()[:2]


class Assisted(_GraspTask):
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

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        return specs.BoundedArray((2,), np.float64, -USER_SPEED_M_S, USER_SPEED_M_S, name="user_vx\tuser_vz")

    def _start(self, physics: Physics) -> None:
        assert self._episode is not None
        self.assistant: Assistant = self._episode.plan.assistant(self.mode)
        self.assistant.reset(physics.tcp_pose(), physics.aperture())
        self.step_info: StepInfo | None = None
        self._stage, self._stage_s, self._z_closed = _Stage.REACH, 0.0, 0.0
        self._ctrl = np.array(physics.data.ctrl, dtype=np.float64)

    def before_step(self, action: Any, physics: Physics) -> None:
        user = self._checked(action, self.action_spec(physics))
        tcp = physics.tcp_pose()
        if self._stage is _Stage.REACH:
            command, self.step_info = self.assistant.step(tcp, user)
            self._ctrl = command.ctrl
            if command.closing:
                self._stage, self._stage_s, self._z_closed = _Stage.GRIP, 0.0, float(tcp[1])
        else:  # the system grips, lifts and holds; the agent's actions are ignored
            self._ctrl[:2] = 0.0
            self._stage_s += self.control_timestep
            if self._stage is _Stage.GRIP and self._stage_s >= SETTLE_GRIP_S:
                self._stage, self._stage_s = _Stage.LIFT, 0.0
            if self._stage is _Stage.LIFT:
                if tcp[1] < self._z_closed + LIFT_M:
                    self._ctrl[1] = LIFT_SPEED_M_S
                else:
                    self._stage, self._stage_s, self._hold_xz = _Stage.HOLD, 0.0, tcp[:2].copy()
            if self._stage in (_Stage.HOLD, _Stage.DONE):
                self._ctrl[:2] = self._holding_velocity(physics, self._hold_xz)
            if self._stage is _Stage.HOLD and self._stage_s >= HOLD_S:
                self._stage = _Stage.DONE
        physics.set_control(self._ctrl)

    def failed(self) -> bool:
        """The lift and hold ended without a success (a failed grasp)."""
        return self._episode is not None and self._stage is _Stage.DONE and not self._succeeded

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

    def _static_observations(self, ep: Episode) -> dict[str, FloatArray]:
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
    task_type: type[_GraspTask],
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
