"""What every ``planar_grasp`` task shares (``GraspTask``): the episode's setup (a ``TrialSetup``,
the one type trials use too), observations of the gripper, objects and candidates, the shaped
reward and the absorbing success. The domain, its tasks and their contract are documented in
``planar_grasp``; the success test and the hold are ``mjassist.experiment.phases``'.
"""

from __future__ import annotations

import collections
import logging
import math
import numbers
import time
from dataclasses import replace
from typing import Any

import numpy as np
from dm_control.suite import base
from dm_control.utils import rewards
from dm_env import specs

from mjassist.arrays import FloatArray
from mjassist.assistance.plan import sense_and_plan
from mjassist.assistance.trajectory import CONTROL_DT_S
from mjassist.errors import InvalidArgumentError, InvalidTypeError, SceneError
from mjassist.experiment.phases import TASK_PHASES
from mjassist.experiment.seeds import DEV
from mjassist.experiment.setup import SETUP_ATTEMPTS, TrialSetup
from mjassist.geometry import se2
from mjassist.geometry.space import SE2
from mjassist.grasping.contact_model import ContactModel
from mjassist.scene.scene import MAX_OBJECTS, Scene

from .planar_physics import TARGET_RGBA, Physics
from .settings import check_random

log = logging.getLogger(__name__)

MAX_CANDIDATES = 16
CLOSE_M = 0.005  # reach is 1 within this of the grasp (the assistant's close tolerance)
CLOSE_RAD = math.radians(5.0)
REACH_MARGIN_M = 0.3  # reach is 0.1 this far beyond CLOSE_M: the start pose is ~0.27 m above the table
ALIGN_MARGIN_RAD = math.pi / 2.0
MAX_SHAPED_REWARD = 0.75  # the shaped reward's most (0.5 reach + 0.25 touching); success pays 1


class GraspTask(base.Task):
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
        self._episode: TrialSetup | None = None
        self._succeeded = False
        super().__init__(random=check_random(random))

    @property
    def episode(self) -> TrialSetup | None:
        """The current episode's setup (None before the first reset); untargeted unless the task is
        ``targeted``."""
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

    def _prepare(self) -> TrialSetup:
        t0 = time.perf_counter()
        for _ in range(SETUP_ATTEMPTS):
            seed = int(self.random.randint(0, DEV.end))  # development scenes: the test split is held out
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
            if self.targeted:  # drawn from the task's random state; the intended: its best candidate
                target = int(objects[self.random.randint(len(objects))])
                setup = TrialSetup.from_plan(
                    scene, features, plan, seed, target=target, knows_what_holds=False
                )
            else:
                setup = TrialSetup.untargeted(scene, features, plan, seed)
            return replace(setup, setup_time_s=time.perf_counter() - t0)
        raise SceneError(
            f"no scene of {self.n_objects} objects had a planned grasp in {SETUP_ATTEMPTS} draws; "
            "use more objects"
        )

    def _start(self, physics: Physics) -> None:
        """Per-episode state of a subclass, after the physics holds the new scene."""

    def _on_success(self, physics: Physics) -> None:
        """What a subclass does on the step the episode succeeds."""

    # -- observations ---------------------------------------------------------------------------

    def _static_observations(self, ep: TrialSetup) -> dict[str, FloatArray]:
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
        return int(np.argmin(np.hypot(*(SE2.translation(grasps) - SE2.translation(physics.tcp_pose())).T)))

    def lifted(self, physics: Physics) -> bool:
        """Whether an eligible object is now SUCCESS_RISE_M above its settled height with both
        fingertips on it (the success test, ``PhaseSettings.held_aloft``; ``succeeded`` keeps it
        once true)."""
        ep = self._episode
        if ep is None:
            return False
        names = ep.object_names
        held = TASK_PHASES.held_aloft(physics.object_heights(names) - self._heights0, physics.grasping(names))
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
        reach = rewards.tolerance(
            float(SE2.translation_distance(tcp, grasps[k])), (0.0, CLOSE_M), REACH_MARGIN_M
        )
        turn = abs(float(se2.wrap_angle(SE2.angle(tcp) - SE2.angle(grasps[k]))))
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
