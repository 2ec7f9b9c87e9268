"""What trials in the spatial world start from: a ``SpatialTrialSetup`` (the planar
``TrialSetup``'s fields and checks, with a spatial scene, its sensed features and a
``SpatialAssistancePlan``).

The assistant's candidates come only from what was sensed (the depth cameras' point cloud and its
features, then the 3D contact model's query density); the operator's intended grasp is the
best-ranked planned candidate on the target that holds when executed in physics (a person knows
what holds); the assistant never sees that verification.
"""

from __future__ import annotations

import dataclasses
import logging
import time

import numpy as np

from mjassist.assistance.spatial_plan import SpatialAssistancePlan, plan_spatial_assistance
from mjassist.assistance.trajectory import CONTROL_DT_S
from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.experiment.setup import RESEED_STRIDE, SETUP_ATTEMPTS, TrialSetup
from mjassist.grasping.spatial_contact_model import SpatialContactModel
from mjassist.grasping.spatial_generate import (
    DEFAULT_MAX_CANDIDATES,
    DEFAULT_SAMPLES,
    generate_spatial_grasps,
    verify_set,
)
from mjassist.grasping.spatial_verify import verify_spatial_grasp
from mjassist.names import Bank, Robot, parse_bank
from mjassist.perception.sense import spatial_point_cloud
from mjassist.perception.surface3d import SpatialFeatures, estimate_spatial_features
from mjassist.scene.spatial_scene import SpatialScene

log = logging.getLogger(__name__)

DEFAULT_SPATIAL_OBJECTS = 8


def sense_and_plan_spatial(
    scene: SpatialScene,
    contact: SpatialContactModel,
    *,
    seed: int,
    verify: bool = False,
    n_samples: int = DEFAULT_SAMPLES,
    max_candidates: int = DEFAULT_MAX_CANDIDATES,
    dt_s: float = CONTROL_DT_S,
) -> tuple[SpatialFeatures, SpatialAssistancePlan]:
    """Sense ``scene`` with its depth cameras, generate SE(3) grasps from ``contact`` (with
    ``verify``, keep only those that held in physics: an oracle, for ablations) and plan the
    assistance to them."""
    cloud = spatial_point_cloud(scene)
    features = estimate_spatial_features(cloud)
    hand_scene = scene.grasp_scene  # with an arm, the hand's own checks run on its floating twin
    grasps = generate_spatial_grasps(
        hand_scene, features, contact, cloud, seed=seed, n_samples=n_samples, max_candidates=max_candidates
    )
    if verify:
        grasps = verify_set(hand_scene, grasps)
    usable = [g for g in grasps if not verify or (g.verification is not None and g.verification.ok)]
    if scene.robot is not Robot.FLOATING:
        from mjassist.assistance.arm_plan import plan_arm_assistance  # mink only for an arm

        return features, plan_arm_assistance(scene, usable, dt_s=dt_s, obstacles_m=features.points)
    return features, plan_spatial_assistance(scene, usable, dt_s=dt_s, obstacles_m=features.points)


@dataclasses.dataclass(frozen=True, eq=False)
class SpatialTrialSetup(TrialSetup):
    """The planar ``TrialSetup`` in the spatial world: ``scene`` a SpatialScene, ``features``
    its SpatialFeatures, ``plan`` a SpatialAssistancePlan; ``intended_pose`` is (7,)."""

    @classmethod
    def prepare(  # type: ignore[override]  # the spatial world's models and scenes
        cls,
        seed: int,
        n_objects: int = DEFAULT_SPATIAL_OBJECTS,
        *,
        contact: SpatialContactModel | None = None,
        target: int | None = None,
        bank: Bank | str = Bank.GENERATED,
        scene: SpatialScene | None = None,
        robot: Robot | str | None = None,
    ) -> SpatialTrialSetup:
        """As ``TrialSetup.prepare``, in the spatial world: a scene from ``seed`` (or the next
        seeds, ``RESEED_STRIDE`` apart, if a scene offers no target that holds), or ``scene``;
        ``robot`` carries the gripper ("floating" or "jaco": the same clutter, see
        ``SpatialScene.with_robot``; default: ``scene``'s, or floating)."""
        if robot is not None:
            robot = Robot.parse(robot)
        t0 = time.perf_counter()
        verify = parse_bank(bank) is Bank.VERIFIED
        contact = contact if contact is not None else SpatialContactModel.from_demo("pinch")
        if scene is not None:
            scene = scene if robot is None else scene.with_robot(robot)
            features, plan = sense_and_plan_spatial(scene, contact, seed=seed, verify=verify)
            setup = cls.from_plan(scene, features, plan, seed, target=target)
            return dataclasses.replace(setup, setup_time_s=time.perf_counter() - t0)
        for attempt in range(SETUP_ATTEMPTS):
            scene_seed = seed + RESEED_STRIDE * attempt
            try:
                generated = SpatialScene.generate(scene_seed, n_objects).with_robot(robot or Robot.FLOATING)
            except SceneError as err:  # the arm's scene did not settle as the floating one did
                log.debug("spatial scene seed %d: %s", scene_seed, err)
                continue
            features, plan = sense_and_plan_spatial(generated, contact, seed=scene_seed, verify=verify)
            if target is not None and target not in plan.objects:
                raise InvalidArgumentError(
                    f"object {target} has no planned grasp; choose one of {plan.objects}"
                )
            if not plan.objects:
                continue
            try:
                setup = cls.from_plan(generated, features, plan, scene_seed, target=target)
            except SceneError as err:
                log.debug("spatial scene seed %d: %s", scene_seed, err)
                continue
            return dataclasses.replace(setup, setup_time_s=time.perf_counter() - t0)
        raise SceneError(
            f"no spatial scene from seed {seed} had a grasp that holds in {SETUP_ATTEMPTS} tries"
        )

    @classmethod
    def from_plan(  # type: ignore[override]  # the spatial world's models and scenes
        cls,
        scene: SpatialScene,
        features: SpatialFeatures,
        plan: SpatialAssistancePlan,
        seed: int,
        *,
        target: int | None = None,
        knows_what_holds: bool = True,
    ) -> SpatialTrialSetup:
        """As ``TrialSetup.from_plan``: ``target`` or one drawn with ``seed`` from the objects with
        a planned grasp; the intended grasp its best-ranked candidate that holds in physics
        (``verify_spatial_grasp``) when the operator ``knows_what_holds``."""
        objects = list(plan.objects)
        if target is not None:
            if target not in objects:
                raise InvalidArgumentError(f"object {target} has no planned grasp; choose one of {objects}")
            objects = [target]
        if not objects:
            raise SceneError(f"{scene.source}: no object has a grasp that could be planned")
        rng = np.random.default_rng(seed)
        while objects:
            chosen = int(objects.pop(int(rng.integers(len(objects)))))
            intended = _intended(scene, plan, chosen) if knows_what_holds else plan.best_candidate_of(chosen)
            if intended >= 0:
                return cls(scene, features, plan, chosen, intended, seed)  # type: ignore[arg-type]
        what = f"object {target}" if target is not None else "any object"
        raise SceneError(f"{scene.source}: no planned grasp on {what} holds in physics")


def _intended(scene: SpatialScene, plan: SpatialAssistancePlan, object_id: int) -> int:
    """The bank index of the best-ranked candidate on ``object_id`` that holds in physics."""
    for k, grasp in enumerate(plan.bank.grasps):
        if grasp.object_id != object_id:
            continue
        verification = (
            grasp.verification
            if grasp.verification is not None
            else verify_spatial_grasp(scene.grasp_scene, grasp)
        )
        if verification.ok:
            return k
    return -1
