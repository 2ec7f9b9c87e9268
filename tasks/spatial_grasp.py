"""The ``spatial_grasp`` domain: reach-to-grasp in SE(3) clutter, the ``planar_grasp`` domain in 3D.

Every episode draws a spatial clutter scene from the task's ``random`` state (as ``planar_grasp``:
an int seed per episode for ``SpatialScene.generate``, development seeds only), senses it with the
depth cameras, generates SE(3) candidates from the shipped 3D pinch model and plans the assistance
(``sense_and_plan_spatial``, at most ``MAX_CANDIDATES``) at the environment's control timestep; the
physics is reloaded with that scene's compiled model at its settled state. A scene without a
planned grasp is replaced by the next draw. The setup is a ``SpatialTrialSetup``, as trials use.
Setting an episode up takes about 2-4 s (depth sensing, grasp generation, planning), about 1 s
more on the arm.

Two embodiments carry the gripper (the task's ``robot``). The ``arm_*`` tasks are the floating
tasks with the scene carried by the Kinova Jaco arm (``SpatialScene.with_robot("jaco")``, then
``sense_and_plan_spatial``, whose plan keeps the candidates the arm can reach along paths its
links can take), the same tags, specs and observations; the gripper's command law is then the
arm's (``JacoIndex.command``: inverse kinematics at the control rate, the hand turning at 1 rad/s).

The floating gripper moves through its mocap command law (``SpatialGripperIndex.command``: a TCP
velocity, an orientation target, an aperture), applied once per control step, as in
``run_spatial_trial``; the arm's takes the same targets. Tasks:

- ``manual``: the action is (vx, vy, vz) m/s of the TCP, each within the command law's
  ``max_speed_mps`` (0.25; the law caps the speed too), (wx, wy, wz) rad/s of world angular
  velocity, each within ``max_angular_speed_radps`` (2 floating, 1 on the arm; the rate is capped
  to it), and ``close`` in [0, 1]: above 0.5 the fingers are commanded shut, else open to the
  episode's start aperture.
- ``assisted``: the action is the user's velocity (vx, vy, vz), each in [-0.1, 0.1] m/s (the
  keypad's speed). A ``SpatialAssistant`` (``mode``, default ``bayes``) turns it into the targets,
  sets the orientation and the fingers and closes on arrival; the system then grips, lifts and
  holds (``PhaseMachine(dt, TASK_PHASES, space=SE3)``, as in ``planar_grasp``); the agent's
  actions are ignored from the close on. Any object counts.
- ``grasp_target``: ``assisted`` with a designated target (drawn among the objects with a planned
  grasp), its pose, its intended grasp (its best-ranked candidate) and that candidate in the
  observation; only it counts. In renders (``physics.render``, e.g. camera ``DEFAULT_CAMERA``) it
  is coloured ``TARGET_RGBA`` (magenta).
- ``arm_manual``, ``arm_assisted``, ``arm_grasp_target``: the same on the arm.
- ``pick_place`` and ``arm_pick_place`` (``spatial_pick_place``): ``assisted``, then carry the
  object to a place region and set it down there.

Observations are float64, fixed in shape, the planar ones in 3D: ``tcp_pose`` (7,),
``tcp_velocity`` (6,) (linear m/s and angular rad/s, world frame), ``aperture``,
``fingertip_touch`` (2,) (the pads), ``succeeded``, ``object_poses`` (n_objects, 7),
``candidate_poses`` (MAX_CANDIDATES, 7), ``candidate_apertures``, ``candidate_mask``,
``reachable`` (1.0 if the last control step's command law followed its targets, 0.0 where the arm
fell short: reach, joint limits, the table; in every task, always 1.0 for the floating gripper, so
that both embodiments have one spec per task); the assisted tasks add ``candidate_costs``,
``candidate_belief``, ``selected`` and ``assistance_weight``; ``grasp_target`` adds
``target_pose`` (7,), ``target_grasp`` (7,) and ``target_candidate``.

Reward and termination are ``planar_grasp``'s (see its docstring): success (an eligible object
``SUCCESS_RISE_M`` = 4 cm above its settled height with both pads on it) is absorbing and pays 1 a
step to the time limit while the system holds the object; until then ``0.5 reach (0.5 + 0.5
aligned) + 0.25 touching`` <= ``MAX_SHAPED_REWARD`` = 0.75, ``reach`` of the TCP's distance to the
reference grasp (moved with its object), ``aligned`` of its rotation angle to it under the pads'
symmetry (a grasp turned by pi about its approach axis is the same grasp), ``touching`` the share
of pads on the grasp's object. Assisted episodes also end when the lift and hold end without a
success (discount 0). Actions outside the spec are clipped to it; non-finite ones raise
``InvalidArgumentError`` before anything changes. Settings are checked as in ``planar_grasp``.
"""

from __future__ import annotations

import collections
import functools
import logging
import time
from dataclasses import replace
from typing import Any

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers, rewards
from dm_env import specs

from mjassist.arrays import FloatArray
from mjassist.assistance.command import StepInfo
from mjassist.assistance.spatial_assist import SpatialAssistant
from mjassist.assistance.spatial_command import integrate_world_rate
from mjassist.assistance.spatial_plan import SpatialAssistancePlan
from mjassist.errors import SceneError
from mjassist.experiment.operators import KEYPAD_SPEED_M_S
from mjassist.experiment.phases import SUCCESS_RISE_M, TASK_PHASES, Phase, PhaseMachine
from mjassist.experiment.seeds import DEV
from mjassist.experiment.setup import SETUP_ATTEMPTS, TrialSetup
from mjassist.experiment.spatial_keys import SpatialObservation
from mjassist.experiment.spatial_operators import SpatialScriptedOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup, sense_and_plan_spatial
from mjassist.geometry import se3
from mjassist.geometry.space import SE3
from mjassist.grasping.spatial_contact_model import SpatialContactModel
from mjassist.grasping.spatial_filters import symmetric_rotation_distance
from mjassist.grasping.spatial_generate import DEFAULT_SAMPLES
from mjassist.names import Robot
from mjassist.perception.surface3d import SpatialFeatures
from mjassist.scene.spatial_scene import SpatialScene

from . import planar_grasp
from .grasp_task import (
    ALIGN_MARGIN_RAD,
    CLOSE_M,
    CLOSE_RAD,
    MAX_CANDIDATES,
    MAX_SHAPED_REWARD,
    REACH_MARGIN_M,
    GraspTask,
)
from .policies import RandomPolicy
from .settings import environment_settings
from .spatial_physics import TARGET_RGBA, Physics

__all__ = [
    "DEFAULT_CAMERA",
    "MAX_CANDIDATES",
    "MAX_SHAPED_REWARD",
    "SUCCESS_RISE_M",
    "SUITE",
    "TARGET_RGBA",
    "Assisted",
    "GraspTarget",
    "Manual",
    "Physics",
    "RandomPolicy",
    "ScriptedPolicy",
    "SpatialGraspTask",
    "arm_assisted",
    "arm_grasp_target",
    "arm_manual",
    "assisted",
    "grasp_target",
    "manual",
    "plan_scene",
]

log = logging.getLogger(__name__)

SUITE = containers.TaggedTasks()

DEFAULT_TIME_LIMIT_S = 20.0  # as run_spatial_trial's timeout
DEFAULT_OBJECTS = 5  # as planar_grasp's
DEFAULT_CAMERA = "overview"  # the scene's viewing camera (planar_grasp's is "front")
USER_SPEED_M_S = KEYPAD_SPEED_M_S  # the assisted tasks' action bound per axis
CLOSE_THRESHOLD = 0.5  # manual: a close command above this shuts the fingers
_POSES = ("tcp_pose", "object_poses", "candidate_poses", "target_pose", "target_grasp")


@functools.cache
def shipped_contact_model() -> SpatialContactModel:
    """The shipped 3D pinch model, learnt once per process (~1.5 s: it senses the demonstration);
    read-only, as ``shipped_spatial_hand``."""
    return SpatialContactModel.from_demo("pinch")


def plan_scene(
    seed: int,
    n_objects: int,
    *,
    verify: bool,
    n_samples: int,
    dt_s: float,
    robot: Robot = Robot.FLOATING,
) -> tuple[SpatialScene, SpatialFeatures, SpatialAssistancePlan]:
    """The scene of ``seed`` with its gripper carried by ``robot``, sensed and planned (at most
    ``MAX_CANDIDATES``): a pure function of its arguments. SceneError if the seed gives no settled
    scene (or the arm's scene does not settle)."""
    scene = SpatialScene.generate(seed, n_objects).with_robot(robot)
    features, plan = sense_and_plan_spatial(
        scene,
        shipped_contact_model(),
        seed=seed,
        verify=verify,
        n_samples=n_samples,
        max_candidates=MAX_CANDIDATES,
        dt_s=dt_s,
    )
    return scene, features, plan


def _after(items: dict[str, Any], key: str, name: str, value: Any) -> Any:
    """``items`` (a dict or OrderedDict, of the same type) with ``name: value`` inserted after ``key``."""
    out = type(items)()
    for k, v in items.items():
        out[k] = v
        if k == key:
            out[name] = value
    return out


def _spatial(shapes: dict[str, tuple[int, ...]]) -> dict[str, tuple[int, ...]]:
    """The planar observation shapes with poses (7,) and the TCP's velocity (6,), in order."""
    out = {name: (*shape[:-1], SE3.dim) if name in _POSES else shape for name, shape in shapes.items()}
    if "tcp_velocity" in out:
        out["tcp_velocity"] = (6,)
    return out


class SpatialGraspTask(GraspTask):
    """``GraspTask`` in SE(3): the spatial episode, observations of 7-number poses, the reward's
    distances in space. What is world-agnostic (settings, observations, the success test, the
    absorbing success, the action checks) is ``GraspTask``'s. ``robot`` carries the gripper."""

    def __init__(self, *, robot: Robot | str = Robot.FLOATING, **kwargs: Any) -> None:
        self.robot = Robot.parse(robot)
        self._reachable = True
        super().__init__(**kwargs)

    @property
    def spatial_episode(self) -> SpatialTrialSetup:
        assert isinstance(self._episode, SpatialTrialSetup), "no episode yet: reset the environment"
        return self._episode

    def initialize_episode(self, physics: Physics) -> None:  # type: ignore[override]
        self._episode = ep = self._prepare()
        assert isinstance(ep.scene, SpatialScene)
        physics.load_scene(ep.scene)
        grasps = ep.plan.bank.grasps
        self._poses0 = physics.object_poses(ep.object_names)
        self._heights0 = physics.object_heights(ep.object_names)
        self._grasp_pose = np.array([g.pose for g in grasps])  # (m, 7) as planned
        self._grasp_object = np.array([g.object_id for g in grasps], dtype=np.int64)
        owner = np.where(self._grasp_object >= 0, self._grasp_object, 0)
        self._grasp_in_object = se3.between(self._poses0[owner], self._grasp_pose)
        self._static = self._static_observations(ep)
        self._succeeded = False
        self._reachable = True
        if self.targeted:
            physics.paint_object(ep.object_names[ep.target_object], TARGET_RGBA)
        self._start(physics)  # type: ignore[arg-type]
        base.Task.initialize_episode(self, physics)

    def _prepare(self) -> SpatialTrialSetup:  # type: ignore[override]
        t0 = time.perf_counter()
        for _ in range(SETUP_ATTEMPTS):
            seed = int(self.random.randint(0, DEV.end))  # development scenes: the test split is held out
            try:
                scene, features, plan = plan_scene(
                    seed,
                    self.n_objects,
                    verify=self.verify,
                    n_samples=self.n_samples,
                    dt_s=self.control_timestep,
                    robot=self.robot,
                )
            except SceneError as err:
                log.debug("spatial scene seed %d rejected: %s", seed, err)
                continue
            objects = plan.objects
            if not objects:
                log.debug("spatial scene seed %d has no planned grasp on an object", seed)
                continue
            if self.targeted:  # drawn from the task's random state; the intended: its best candidate
                target = int(objects[self.random.randint(len(objects))])
                setup: TrialSetup = SpatialTrialSetup.from_plan(
                    scene, features, plan, seed, target=target, knows_what_holds=False
                )
            else:
                setup = SpatialTrialSetup.untargeted(scene, features, plan, seed)  # type: ignore[arg-type]
            assert isinstance(setup, SpatialTrialSetup)
            return replace(setup, setup_time_s=time.perf_counter() - t0)
        raise SceneError(
            f"no spatial scene of {self.n_objects} objects had a planned grasp in {SETUP_ATTEMPTS} draws; "
            "use more objects"
        )

    def _static_observations(self, ep: TrialSetup) -> dict[str, FloatArray]:
        m, k = len(ep.plan.bank), MAX_CANDIDATES
        obs = {
            "candidate_poses": np.zeros((k, SE3.dim)),
            "candidate_apertures": np.zeros(k),
            "candidate_mask": np.zeros(k),
        }
        obs["candidate_poses"][:m] = self._grasp_pose
        obs["candidate_apertures"][:m] = [g.aperture_m for g in ep.plan.bank.grasps]
        obs["candidate_mask"][:m] = 1.0
        return obs

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        shapes = _spatial(super().observation_shapes())
        return _after(shapes, "candidate_mask", "reachable", ())

    def get_observation(self, physics: Physics) -> collections.OrderedDict[str, Any]:  # type: ignore[override]
        obs = super().get_observation(physics)  # type: ignore[arg-type]
        if self._episode is not None and "reachable" not in obs:  # GraspTask's block ends at the mask
            obs = _after(obs, "candidate_mask", "reachable", np.float64(self._reachable))
        return obs

    def apply_targets(self, physics: Physics, targets: FloatArray) -> None:
        """``targets`` (8,) through the gripper's command law for one control step; ``reachable``
        keeps whether the law followed them."""
        self._reachable = physics.apply_targets(targets, self.control_timestep)

    def grasp_poses(self, physics: Physics) -> FloatArray:  # type: ignore[override]
        """(m, 7) the planned grasps moved with their objects since the episode began."""
        now = physics.object_poses(self.spatial_episode.object_names)
        owner = np.where(self._grasp_object >= 0, self._grasp_object, 0)
        moved = se3.compose(now[owner], self._grasp_in_object)
        return np.where((self._grasp_object >= 0)[:, None], moved, self._grasp_pose)

    def reference_grasp(self, physics: Physics, grasps: FloatArray) -> int:  # type: ignore[override]
        """The candidate the shaped reward measures against (here: the nearest)."""
        return int(np.argmin(SE3.translation_distance(grasps, physics.tcp_pose())))

    def get_reward(self, physics: Physics) -> float:  # type: ignore[override]
        """1 once succeeded, else the shaped reward in [0, MAX_SHAPED_REWARD] (``planar_grasp``'s)."""
        if self._episode is None:
            return 0.0
        if self._succeeded:
            return 1.0
        grasps = self.grasp_poses(physics)
        k = self.reference_grasp(physics, grasps)
        tcp = physics.tcp_pose()
        reach = rewards.tolerance(
            float(SE3.translation_distance(tcp, grasps[k])), (0.0, CLOSE_M), REACH_MARGIN_M
        )
        turn = float(symmetric_rotation_distance(tcp, grasps[k]))  # the pads are identical
        aligned = rewards.tolerance(turn, (0.0, CLOSE_RAD), ALIGN_MARGIN_RAD)
        obj = int(self._grasp_object[k])
        touching = (
            float(physics.fingertip_contacts([self._episode.object_names[obj]]).mean()) if obj >= 0 else 0.0
        )
        return float(0.5 * reach * (0.5 + 0.5 * aligned) + 0.25 * touching)


class Manual(SpatialGraspTask):
    """The agent drives the gripper's command law: velocity, angular velocity, close; any object counts."""

    def action_spec(self, physics: Physics) -> specs.BoundedArray:  # type: ignore[override]
        grip = physics.gripper
        v, w = grip.max_speed_mps, grip.max_angular_speed_radps
        return specs.BoundedArray(
            (7,),
            np.float64,
            np.array([-v, -v, -v, -w, -w, -w, 0.0]),
            np.array([v, v, v, w, w, w, 1.0]),
            name="vx\tvy\tvz\twx\twy\twz\tclose",
        )

    def _start(self, physics: Physics) -> None:  # type: ignore[override]
        self._open_m = float(physics.data.ctrl[physics.gripper.aperture_actuator])

    def before_step(self, action: Any, physics: Physics) -> None:  # type: ignore[override]
        a = self._checked(action, self.action_spec(physics))
        if self._succeeded:  # the absorbing state: the system holds the hand where it was
            velocity = TASK_PHASES.hold_velocity(self._hold_at, physics.tcp_pose()[:3], self.control_timestep)
            targets = np.concatenate([velocity, self._hold_q, [self._hold_aperture]])
        else:
            rate, cap = a[3:6], physics.gripper.max_angular_speed_radps
            speed = float(np.linalg.norm(rate))
            if speed > cap:
                rate = rate * (cap / speed)
            # From the mocap target's own orientation: a blocked turn does not wind up.
            quat = integrate_world_rate(physics.target_quaternion(), rate, self.control_timestep)
            aperture = physics.hand.min_aperture_m if a[6] > CLOSE_THRESHOLD else self._open_m
            targets = np.concatenate([a[:3], quat, [aperture]])
        self.apply_targets(physics, targets)

    def _on_success(self, physics: Physics) -> None:  # type: ignore[override]
        self._hold_at = physics.tcp_pose()[:3]
        self._hold_q = physics.target_quaternion()
        self._hold_aperture = float(physics.data.ctrl[physics.gripper.aperture_actuator])


class Assisted(planar_grasp.Assisted, SpatialGraspTask):
    """The agent is the user: its velocity (3,) goes through the ``SpatialAssistant``; any object
    counts. The mode check, the assistant's observations, the failure and the reference grasp are
    the planar ``Assisted``'s; the episode, poses and reward ``SpatialGraspTask``'s."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.phases = PhaseMachine(self.control_timestep, TASK_PHASES, space=SE3)

    def action_spec(self, physics: Physics) -> specs.BoundedArray:  # type: ignore[override]
        return specs.BoundedArray(
            (3,), np.float64, -USER_SPEED_M_S, USER_SPEED_M_S, name="user_vx\tuser_vy\tuser_vz"
        )

    def _start(self, physics: Physics) -> None:  # type: ignore[override]
        self.assistant: SpatialAssistant = self.spatial_episode.plan.assistant(self.mode)  # type: ignore[assignment]
        self.assistant.reset(physics.tcp_pose(), physics.aperture())
        self.step_info: StepInfo | None = None
        self.phases = PhaseMachine(self.control_timestep, TASK_PHASES, space=SE3)
        aperture = physics.data.ctrl[physics.gripper.aperture_actuator]
        self._targets = np.concatenate([np.zeros(3), physics.target_quaternion(), [aperture]])

    def before_step(self, action: Any, physics: Physics) -> None:  # type: ignore[override]
        user = self._checked(action, self.action_spec(physics))
        tcp, phases = physics.tcp_pose(), self.phases
        if phases.phase is Phase.REACH:
            command, self.step_info = self.assistant.step(tcp, user)
            self._targets = command.targets
            if command.closing:
                phases.close(tcp)
        else:  # the system grips, lifts and holds; the agent's actions are ignored
            phases.advance(tcp)
            self._targets[:3] = phases.velocity(tcp)
        self.apply_targets(physics, self._targets)


class GraspTarget(planar_grasp.GraspTarget, Assisted):
    """``Assisted`` with a designated target: only grasping it counts (the planar ``GraspTarget``'s
    observations of it, in 3D)."""

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        return _spatial(super().observation_shapes())


class ScriptedPolicy:
    """The planar ``ScriptedPolicy`` in 3D: heads for the intended grasp if the observation shows
    one, else the best-ranked candidate (``SpatialScriptedOperator``, continuous, 0.1 m/s: to the
    pre-grasp point, then along the approach). In the assisted tasks that velocity is the action.
    In ``manual`` the policy also turns the hand (1 rad/s) to the grasp, closes once there and
    aligned, then steps the tasks' own ``PhaseMachine`` (grip, lift, hold) on the observed TCP."""

    def __init__(self, env: control.Environment) -> None:
        self.env, self.spec, self.dt = env, env.action_spec(), env.control_timestep()
        self.manual = self.spec.shape == (7,)
        self.operator = SpatialScriptedOperator(continuous=True, manual=self.manual)
        self.phases = PhaseMachine(self.dt, TASK_PHASES, space=SE3)
        self._t = 0.0

    def __call__(self, time_step: Any) -> FloatArray:
        obs = time_step.observation
        if time_step.first():
            k = int(np.argmax(obs["target_candidate"])) if "target_candidate" in obs else 0
            self.operator.reset(obs["candidate_poses"][k])
            self.phases = PhaseMachine(self.dt, TASK_PHASES, space=SE3)
            self._t = 0.0
        self._t += self.dt
        tcp = obs["tcp_pose"]
        keys = self.operator.act(SpatialObservation(self._t, tcp, float(obs["aperture"])))
        velocity = self.operator.velocity if self.operator.velocity is not None else keys.velocity
        if not self.manual:
            return np.clip(velocity, self.spec.minimum, self.spec.maximum)
        phases, turn, close = self.phases, keys.turn_rad_s, 0.0
        if phases.phase is Phase.REACH and keys.close:
            phases.close(tcp)
        elif phases.phase is not Phase.REACH:
            phases.advance(tcp)
        if phases.phase is not Phase.REACH:
            velocity, turn, close = phases.velocity(tcp), np.zeros(3), 1.0
        action = np.concatenate([velocity, turn, [close]])
        return np.clip(action, self.spec.minimum, self.spec.maximum)


# -- the task factories ------------------------------------------------------------------------------


def _make(
    task_type: type[SpatialGraspTask],
    time_limit: float,
    environment_kwargs: dict[str, Any] | None,
    *,
    robot: Robot = Robot.FLOATING,
    **task_kwargs: Any,
) -> control.Environment:
    """The environment of a ``task_type`` task on the empty spatial scene with ``robot`` (the first
    reset loads the first clutter), its settings checked first; the task plans at the
    environment's control timestep."""
    physics = Physics.empty(robot)
    settings = environment_settings(time_limit, environment_kwargs, physics.timestep())
    task = task_type(robot=robot, **task_kwargs)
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
    """Grasp and lift any object in space, driving the gripper's command law directly."""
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
    """Grasp and lift any object in space as the user of the spatial assistant (``mode``)."""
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
    """Grasp and lift the designated target object in space as the user of the spatial assistant."""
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


@SUITE.add("hard")
def arm_manual(
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    random: int | np.random.RandomState | np.random.Generator | None = None,
    n_objects: int = DEFAULT_OBJECTS,
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """``manual`` with the gripper on the Jaco arm (the hand turns at up to 1 rad/s)."""
    return _make(
        Manual,
        time_limit,
        environment_kwargs,
        robot=Robot.JACO,
        n_objects=n_objects,
        verify=verify,
        n_samples=n_samples,
        random=random,
    )


@SUITE.add("easy", "assisted")
def arm_assisted(
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    random: int | np.random.RandomState | np.random.Generator | None = None,
    n_objects: int = DEFAULT_OBJECTS,
    mode: str = "bayes",
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """``assisted`` with the gripper on the Jaco arm."""
    return _make(
        Assisted,
        time_limit,
        environment_kwargs,
        robot=Robot.JACO,
        mode=mode,
        n_objects=n_objects,
        verify=verify,
        n_samples=n_samples,
        random=random,
    )


@SUITE.add("benchmarking", "assisted")
def arm_grasp_target(
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    random: int | np.random.RandomState | np.random.Generator | None = None,
    n_objects: int = DEFAULT_OBJECTS,
    mode: str = "bayes",
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """``grasp_target`` with the gripper on the Jaco arm."""
    return _make(
        GraspTarget,
        time_limit,
        environment_kwargs,
        robot=Robot.JACO,
        mode=mode,
        n_objects=n_objects,
        verify=verify,
        n_samples=n_samples,
        random=random,
    )
