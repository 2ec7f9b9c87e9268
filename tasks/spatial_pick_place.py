"""Pick-and-place tasks of the ``spatial_grasp`` domain: ``pick_place`` and ``arm_pick_place``.

An episode is ``assisted``'s grasp (any object; the floating gripper, or on the Jaco arm for
``arm_pick_place``), then, instead of ending at its success, the place stage of
``mjassist.experiment.pick_place`` (``_PlaceStage``), step for step:

- ``grasp``: ``assisted`` (the assistant, then grip, lift and hold). When the hold is over with
  the object still held aloft (the trial's grasp verdict) the place is planned from there
  (``plan_place``: one trajectory per ``place_regions`` region the hand can take the object to)
  and the intended region drawn from the task's random state among the planned ones;
- ``carry``: the action is the user's velocity as in ``assisted``; a second ``SpatialAssistant``
  in the task's mode on the place bank (its intent estimator wrapped in ``GlobalPhase``) guides
  it, the fingers keep their grip, and the assistant's close is the release;
- ``release``: the hand still, the fingers open for ``RELEASE_S``; ``retreat``: up ``RETREAT_M``;
  ``settle``: the hand still for up to ``OBSERVE_S``. The agent's actions are ignored from the
  release on.

Success (absorbing: reward 1 a step to the time limit, the hand still) is the object at rest
(slower than ``REST_SPEED_M_S``), untouched by the pads, inside the intended region during the
settle. The episode ends with discount 0 when the grasp fails (as ``assisted``), when no region
can be planned (an arm that reaches none), when the carried object is dropped (neither pad on it),
when the release comes with the object's centre outside the intended region, or when the settle
ends without a success. Reward: the grasp task's shaped reward (at most ``MAX_SHAPED_REWARD``)
until the object is held aloft; then ``MAX_SHAPED_REWARD`` until the carry begins, and from then
``0.75 + 0.25 tolerance(d)`` with ``d`` the object's horizontal distance to the intended region's
centre (a Gaussian of margin ``PLACE_MARGIN_M``, 1 only at d = 0, so below the success's 1).

Observations: ``assisted``'s (``succeeded`` is the place's success) and ``region_centres``
(N_REGIONS, 2) (x, y) m, ``intended_region`` (N_REGIONS,) one-hot (zeros until the carry
begins), ``carrying`` (1.0 in the carry), ``place_belief`` (N_REGIONS,) the place assistant's
belief over the regions (zeros before the carry; its last value after the release).
``PickPlaceScriptedPolicy`` extends ``ScriptedPolicy`` to the carry.
"""

from __future__ import annotations

import collections
import logging
from enum import StrEnum
from typing import Any

import numpy as np
from dm_control.rl import control
from dm_control.utils import rewards
from numpy.typing import NDArray

from mjassist.arrays import FloatArray
from mjassist.assistance.command import StepInfo
from mjassist.experiment.phases import TASK_PHASES, Phase
from mjassist.experiment.pick_place import REST_SPEED_M_S, SetDown, place_assistant
from mjassist.experiment.place import (
    N_REGIONS,
    PLACE_CLEARANCE_M,
    PlacePlan,
    PlaceRegion,
    place_regions,
    plan_place,
)
from mjassist.grasping.spatial_generate import DEFAULT_SAMPLES
from mjassist.names import Robot

from .spatial_grasp import (
    DEFAULT_OBJECTS,
    MAX_SHAPED_REWARD,
    SUITE,
    Assisted,
    ScriptedPolicy,
    _make,
)
from .spatial_physics import Physics

__all__ = [
    "DEFAULT_TIME_LIMIT_S",
    "N_REGIONS",
    "PLACE_MARGIN_M",
    "PickPlace",
    "PickPlaceScriptedPolicy",
    "Stage",
    "arm_pick_place",
    "pick_place",
]

log = logging.getLogger(__name__)

DEFAULT_TIME_LIMIT_S = 40.0  # the grasp's 20 s and the place trial's 20 s carry
# The carry's progress is 0.1 this far from the region's centre: about the distance from the
# clutter's middle to a region (0.33 m), so the whole carry is shaped.
PLACE_MARGIN_M = 0.35


class Stage(StrEnum):
    """Where a pick-and-place episode is (``_PlaceStage``'s phases after the grasp)."""

    GRASP = "grasp"
    CARRY = "carry"
    RELEASE = "release"
    RETREAT = "retreat"
    SETTLE = "settle"


class PickPlace(Assisted):
    """``Assisted``'s grasp, then carry, release and retreat to set the object down in the intended
    region (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.regions: tuple[PlaceRegion, ...] = ()  # the episode's place regions
        self._restart()

    def _start(self, physics: Physics) -> None:  # type: ignore[override]
        super()._start(physics)
        ep = self.spatial_episode
        self.regions = place_regions(ep.scene, ep.seed)  # type: ignore[arg-type]  # a spatial setup's
        self._centres = np.array([r.centre_m for r in self.regions])  # (N_REGIONS, 2)
        self._open_m = float(physics.hand.aperture_range_m[1])
        self._restart()

    def _restart(self) -> None:
        """The place stage's per-episode state, before the grasp."""
        self.stage = Stage.GRASP
        self.failure: str | None = None  # why the episode failed, once it has
        self.held_object = -1  # the object held aloft at the grasp
        self.intended_region = -1
        self.place_plan: PlacePlan | None = None
        self.place_info: StepInfo | None = None
        self._place_belief = np.zeros(N_REGIONS)
        self._grip_m = 0.0
        self._set_down: SetDown | None = None

    # -- control --------------------------------------------------------------------------------

    def before_step(self, action: Any, physics: Physics) -> None:  # type: ignore[override]
        user = self._checked(action, self.action_spec(physics))
        if self.stage is Stage.GRASP and self.phases.phase is Phase.DONE and self.failure is None:
            if self.held_object >= 0 and self._held_aloft(physics)[self.held_object]:
                self._begin_carry(physics)
            else:
                self.failure = "the grasp did not hold"
        if self.stage is Stage.GRASP:
            super().before_step(user, physics)
            return
        tcp, targets = physics.tcp_pose(), self._targets.copy()
        if self.stage is Stage.CARRY:
            command, self.place_info = self._place_assistant.step(tcp, user)
            targets = command.targets.copy()
            targets[7] = self._grip_m  # the grip holds until the release
            plan = self.place_plan
            assert plan is not None
            self._place_belief = np.zeros(N_REGIONS)
            for k, b in enumerate(self.place_info.belief):
                self._place_belief[plan.region_of(k)] = b
            if command.closing:
                self._set_down = SetDown()
                self.stage = Stage.RELEASE
                targets[:3], targets[7] = 0.0, self._open_m
                xy = self._object_xy(physics)
                if not self.regions[self.intended_region].contains(xy):
                    self.failure = f"released at ({xy[0]:.3f}, {xy[1]:.3f}) m, outside the intended region"
        else:  # the trials' sequence after the release (SetDown)
            assert self._set_down is not None
            going = self._set_down.step(targets, float(tcp[2]), self.control_timestep, self._open_m)
            self.stage = Stage(self._set_down.phase)
            if not going and not self._succeeded:
                self.failure = "the object did not come to rest inside the intended region"
        self._targets = targets
        self.apply_targets(physics, targets)

    def _begin_carry(self, physics: Physics) -> None:
        """Plan the place from the hand holding the object aloft, draw the intended region."""
        ep = self.spatial_episode
        self._grip_m = float(self._targets[7])
        tcp = physics.tcp_pose()
        plan = plan_place(
            ep.scene,  # type: ignore[arg-type]  # a spatial setup's
            physics.data.ptr,
            self.regions,
            self.held_object,
            tcp_pose=tcp,
            grip_aperture_m=physics.hand.clip_aperture(self._grip_m),
            dt_s=self.control_timestep,
        )
        planned = sorted({plan.region_of(k) for k in range(len(plan.bank))})
        self.place_plan = plan
        if not planned:
            why = "; ".join(r.reason for r in plan.rejections)
            self.failure = f"no place region could be planned ({why})"
            log.info("scene seed %d: %s", ep.seed, self.failure)
            return
        self.intended_region = planned[int(self.random.randint(len(planned)))]
        assistant = place_assistant(plan, self.mode)
        assistant.reset(tcp, self._grip_m)
        self._place_assistant = assistant
        self.stage = Stage.CARRY

    # -- state, termination and reward ----------------------------------------------------------

    def _held_aloft(self, physics: Physics) -> NDArray[np.bool_]:
        """(n,) which objects are held aloft (the grasp's success test)."""
        names = self.spatial_episode.object_names
        return TASK_PHASES.held_aloft(physics.object_heights(names) - self._heights0, physics.grasping(names))

    def _object_xy(self, physics: Physics) -> FloatArray:
        name = self.spatial_episode.object_names[self.held_object]
        return physics.object_poses([name])[0, :2]

    def _placed(self, physics: Physics) -> bool:
        """The held object at rest inside the intended region, no pad on it."""
        name = self.spatial_episode.object_names[self.held_object]
        speed = float(np.linalg.norm(physics.object_velocities([name])[0]))
        return (
            speed < REST_SPEED_M_S
            and not physics.fingertip_contacts([name]).any()
            and self.regions[self.intended_region].contains(self._object_xy(physics))
        )

    def after_step(self, physics: Physics) -> None:  # type: ignore[override]
        if self._episode is not None and self.failure is None:
            if self.stage is Stage.GRASP and self.held_object < 0:
                held = self._held_aloft(physics)
                if held.any():
                    self.held_object = int(np.flatnonzero(held)[0])
            elif self.stage is Stage.CARRY:
                name = self.spatial_episode.object_names[self.held_object]
                if not physics.fingertip_contacts([name]).any():
                    self.failure = "the carried object was dropped"
            elif self.stage is Stage.SETTLE and not self._succeeded and self._placed(physics):
                self._succeeded = True
        if self.visualize_reward:
            physics.show_reward(self.get_reward(physics))

    def failed(self) -> bool:
        """The grasp or the place failed (``failure`` says how)."""
        return self._episode is not None and self.failure is not None

    def get_reward(self, physics: Physics) -> float:  # type: ignore[override]
        """1 once placed; the grasp's shaped reward until held aloft; then the carry's (module docstring)."""
        if self._episode is None:
            return 0.0
        if self._succeeded:
            return 1.0
        if self.held_object < 0:
            return super().get_reward(physics)
        if self.intended_region < 0:
            return MAX_SHAPED_REWARD
        d = self.regions[self.intended_region].distance_m(self._object_xy(physics))
        progress = float(rewards.tolerance(d, (0.0, 0.0), PLACE_MARGIN_M))
        return MAX_SHAPED_REWARD + (1.0 - MAX_SHAPED_REWARD) * progress

    # -- observations ---------------------------------------------------------------------------

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        return {
            **super().observation_shapes(),
            "region_centres": (N_REGIONS, 2),
            "intended_region": (N_REGIONS,),
            "carrying": (),
            "place_belief": (N_REGIONS,),
        }

    def get_observation(self, physics: Physics) -> collections.OrderedDict[str, Any]:  # type: ignore[override]
        obs = super().get_observation(physics)
        if self._episode is None:
            return obs
        intended = np.zeros(N_REGIONS)
        if self.intended_region >= 0:
            intended[self.intended_region] = 1.0
        obs["region_centres"] = self._centres.copy()
        obs["intended_region"] = intended
        obs["carrying"] = np.float64(self.stage is Stage.CARRY)
        obs["place_belief"] = self._place_belief.copy()
        return obs


class PickPlaceScriptedPolicy(ScriptedPolicy):
    """``ScriptedPolicy`` for the grasp, then, once ``carrying``, the same operator aimed at the
    intended region's place pose, worked out from the observations as ``plan_place`` does: the
    held object (the one nearest the TCP) set down on the region's centre ``PLACE_CLEARANCE_M``
    above where it stood at the start, the hand's orientation kept."""

    def __init__(self, env: control.Environment) -> None:
        super().__init__(env)
        self._z0 = np.zeros(0)
        self._carrying = False

    def __call__(self, time_step: Any) -> FloatArray:
        obs = time_step.observation
        if time_step.first():
            self._z0, self._carrying = obs["object_poses"][:, 2].copy(), False
        elif obs["carrying"] and not self._carrying:
            self._carrying = True
            self.operator.reset(self.place_pose(obs))
        return super().__call__(time_step)

    def place_pose(self, obs: Any) -> FloatArray:
        """(7,) the TCP pose that sets the held object down on the intended region's centre."""
        tcp, objects = obs["tcp_pose"], obs["object_poses"]
        held = int(np.argmin(np.linalg.norm(objects[:, :3] - tcp[:3], axis=1)))
        centre = obs["region_centres"][int(np.argmax(obs["intended_region"]))]
        xy = centre + tcp[:2] - objects[held, :2]
        z = tcp[2] - (objects[held, 2] - self._z0[held]) + PLACE_CLEARANCE_M
        return np.concatenate([xy, [z], tcp[3:]])


# -- the task factories ------------------------------------------------------------------------------


@SUITE.add("benchmarking", "assisted", "pick_place")
def pick_place(
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    random: int | np.random.RandomState | np.random.Generator | None = None,
    n_objects: int = DEFAULT_OBJECTS,
    mode: str = "bayes",
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """Grasp any object as the user of the spatial assistant, then carry it to the intended place
    region and set it down there."""
    return _make(
        PickPlace,
        time_limit,
        environment_kwargs,
        mode=mode,
        n_objects=n_objects,
        verify=verify,
        n_samples=n_samples,
        random=random,
    )


@SUITE.add("benchmarking", "assisted", "pick_place")
def arm_pick_place(
    time_limit: float = DEFAULT_TIME_LIMIT_S,
    random: int | np.random.RandomState | np.random.Generator | None = None,
    n_objects: int = DEFAULT_OBJECTS,
    mode: str = "bayes",
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    environment_kwargs: dict[str, Any] | None = None,
) -> control.Environment:
    """``pick_place`` with the gripper on the Jaco arm."""
    return _make(
        PickPlace,
        time_limit,
        environment_kwargs,
        robot=Robot.JACO,
        mode=mode,
        n_objects=n_objects,
        verify=verify,
        n_samples=n_samples,
        random=random,
    )
