"""What trials in every mode share and what a task's episode is set up with: the scene, its
features, the plan, the target object and the operator's intended grasp (``TrialSetup``).

Takes a seed (procedural clutter) or a user's ``Scene``; gives the paired setup that ``run_trial``,
the study, the viewer's teleop and the task suite (``mjassist.tasks``) start from.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.plan import AssistancePlan, sense_and_plan
from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.verify import verify_grasp
from mjassist.names import Bank, parse_bank
from mjassist.perception.features import SurfaceFeatures
from mjassist.scene.scene import Scene

log = logging.getLogger(__name__)

SETUP_ATTEMPTS = 10
# A scene without a plannable grasp is replaced by the one RESEED_STRIDE seeds on. The prime
# is historical (results depend on it); in a study of 100 or more participants a replacement
# can coincide with another trial's scene.
RESEED_STRIDE = 100_003


@dataclass(frozen=True, eq=False)
class TrialSetup:
    """What trials in every mode share (paired), and what one episode of a task is set up with:
    the scene, its features, the plan, the target object (its id in ``scene.objects``) and the
    operator's intended grasp (``intended``: its index in ``plan.bank``), the seed the scene (or,
    on a user's scene, the grasp sampler) was drawn with, and the wall time the setup took
    (``setup_time_s``, s; informational only). An untargeted setup (``untargeted``: any object
    counts, as in the tasks ``manual`` and ``assisted``) has ``target_object = intended = -1``."""

    scene: Scene
    features: SurfaceFeatures
    plan: AssistancePlan
    target_object: int
    intended: int
    seed: int
    setup_time_s: float = field(default=0.0, compare=False)

    def __post_init__(self) -> None:
        n_objects, m = len(self.scene.objects), len(self.plan.bank)
        if not -1 <= self.target_object < n_objects:
            raise InvalidArgumentError(
                f"target_object must be an object id in [0, {n_objects}) or -1 (none); "
                f"got {self.target_object}"
            )
        if not -1 <= self.intended < m:
            raise InvalidArgumentError(
                f"intended must be a candidate in [0, {m}) or -1 (none); got {self.intended}"
            )
        if (self.target_object < 0) != (self.intended < 0):
            raise InvalidArgumentError(
                f"a target needs an intended grasp and vice versa; got target_object {self.target_object}, "
                f"intended {self.intended}"
            )
        if self.targeted and self.plan.bank.grasps[self.intended].object_id != self.target_object:
            raise InvalidArgumentError(
                f"intended candidate {self.intended} is on object "
                f"{self.plan.bank.grasps[self.intended].object_id}, not the target {self.target_object}"
            )

    @property
    def targeted(self) -> bool:
        """Whether there is a target object (else any object counts)."""
        return self.target_object >= 0

    @property
    def object_names(self) -> list[str]:
        """The scene's object (top-level body) names, by object id."""
        return [o.name for o in self.scene.objects]

    @property
    def intended_pose(self) -> FloatArray:
        """(3,) the intended grasp's pose as planned; raises on an untargeted setup."""
        if not self.targeted:
            raise InvalidArgumentError("this setup has no target (any object counts): no intended grasp")
        return self.plan.bank.grasps[self.intended].pose

    @classmethod
    def prepare(
        cls,
        seed: int,
        n_objects: int = 8,
        *,
        contact: ContactModel | None = None,
        target: int | None = None,
        bank: Bank | str = Bank.GENERATED,
        scene: Scene | None = None,
    ) -> TrialSetup:
        """Scene from ``seed`` (or the next seeds, if a scene offers no target), grasps from the
        pinch model and trajectories to them: all of them (``bank="generated"``, what a real
        system has) or only those that held in physics (``"verified"``, an oracle: an ablation).
        The target is drawn from the objects with a planned grasp that holds (or ``target``),
        the intended grasp its best-ranked candidate that holds (``from_plan``). With ``scene``
        (e.g. ``Scene.from_mjcf``), that scene is used instead, ``seed`` seeding the grasp sampler
        and the target draw."""
        t0 = time.perf_counter()
        bank = parse_bank(bank)
        verify = bank is Bank.VERIFIED
        contact = contact if contact is not None else ContactModel.from_demo("pinch")
        if scene is not None:
            features, plan = sense_and_plan(scene, contact, seed=seed, verify=verify)
            if not plan.objects:
                raise SceneError(f"{scene.source}: no object has a grasp that could be planned")
            return replace(
                cls.from_plan(scene, features, plan, seed, target=target),
                setup_time_s=time.perf_counter() - t0,
            )
        for attempt in range(SETUP_ATTEMPTS):
            scene_seed = seed + RESEED_STRIDE * attempt
            generated = Scene.generate(scene_seed, n_objects)
            features, plan = sense_and_plan(generated, contact, seed=scene_seed, verify=verify)
            if target is not None and target not in plan.objects:
                raise InvalidArgumentError(
                    f"object {target} has no planned grasp; choose one of {plan.objects}"
                )
            if plan.objects:
                try:
                    setup = cls.from_plan(generated, features, plan, scene_seed, target=target)
                except SceneError as err:  # no planned grasp holds: the next scene
                    log.debug("scene seed %d: %s", scene_seed, err)
                    continue
                return replace(setup, setup_time_s=time.perf_counter() - t0)
        raise SceneError(f"no scene from seed {seed} had a grasp that holds in {SETUP_ATTEMPTS} tries")

    @classmethod
    def from_plan(
        cls,
        scene: Scene,
        features: SurfaceFeatures,
        plan: AssistancePlan,
        seed: int,
        *,
        target: int | None = None,
        knows_what_holds: bool = True,
    ) -> TrialSetup:
        """The setup on a planned scene: ``target`` (an object with a planned grasp) or one drawn
        from them with ``seed``; the intended grasp its best-ranked candidate. The operator
        ``knows_what_holds`` (a person does): the intended grasp is then the best-ranked one that
        holds in physics (``verify_grasp``, run for candidates the plan did not verify), and a
        drawn target without one is replaced by another draw; SceneError if none holds. The
        assistant never sees what was verified here."""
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
                return cls(scene, features, plan, chosen, intended, seed)
        what = f"object {target}" if target is not None else "any object"
        raise SceneError(f"{scene.source}: no planned grasp on {what} holds in physics")

    @classmethod
    def untargeted(
        cls, scene: Scene, features: SurfaceFeatures, plan: AssistancePlan, seed: int
    ) -> TrialSetup:
        """The setup on a planned scene where any object counts (no target, no intended grasp)."""
        if not plan.objects:
            raise SceneError(f"{scene.source}: no object has a grasp that could be planned")
        return cls(scene, features, plan, -1, -1, seed)


def _intended(scene: Scene, plan: AssistancePlan, object_id: int) -> int:
    """The bank index of the best-ranked candidate on ``object_id`` that holds in physics (its
    own verification if it has one, else ``verify_grasp``), -1 if none does."""
    for k, grasp in enumerate(plan.bank.grasps):
        if grasp.object_id != object_id:
            continue
        verification = grasp.verification if grasp.verification is not None else verify_grasp(scene, grasp)
        if verification.ok:
            return k
    return -1
