"""One reach-to-grasp trial in physics: an operator at the keypad, the assistant in one mode.

Physics runs at the model's timestep, the operator and the assistant at the control rate. When
the fingers have closed (the assistant closes them in assisted modes, the user's ``0`` key in
manual mode) the system grips, lifts the hand ``LIFT_M`` and holds it (``phases``, with
``TRIAL_PHASES``); the trial succeeds when the target rose with both fingertips on it. Everything
is logged in a ``TrialLog``; ``metrics`` reads only the log. ``TrialSetup`` is also the task
suite's episode setup (``mjassist.tasks``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.assistance.assist import Assistant, Mode, UserInput
from mjassist.assistance.plan import AssistancePlan, sense_and_plan
from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.experiment.operators import KEYPAD_TURN_RAD_S, STOP, KeyInput, Observation, Operator
from mjassist.experiment.phases import TRIAL_PHASES, Phase, PhaseMachine, Verdict
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.grasping.contact_model import ContactModel
from mjassist.perception.features import SurfaceFeatures
from mjassist.scene.physics import check_health
from mjassist.scene.scene import Scene

log = logging.getLogger(__name__)

DEFAULT_TIMEOUT_S = 20.0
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
        verify: bool = True,
        scene: Scene | None = None,
    ) -> TrialSetup:
        """Scene from ``seed`` (or the next seeds, if a scene offers no plannable grasp), grasps
        from the pinch model (with ``verify``, only those that held in physics), trajectories;
        the target drawn from the objects that have a planned grasp (or ``target``), the
        intended grasp its best-ranked candidate. With ``scene`` (e.g. ``Scene.from_mjcf``),
        that scene is used instead, ``seed`` seeding the grasp sampler and the target draw."""
        t0 = time.perf_counter()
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
                setup = cls.from_plan(generated, features, plan, scene_seed, target=target)
                return replace(setup, setup_time_s=time.perf_counter() - t0)
        raise SceneError(f"no scene from seed {seed} had a plannable grasp in {SETUP_ATTEMPTS} tries")

    @classmethod
    def from_plan(
        cls,
        scene: Scene,
        features: SurfaceFeatures,
        plan: AssistancePlan,
        seed: int,
        *,
        target: int | None = None,
    ) -> TrialSetup:
        """The setup on a planned scene: ``target`` (an object with a planned grasp) or one drawn
        from them with ``seed``; the intended grasp its best-ranked candidate."""
        objects = plan.objects
        if target is not None:
            if target not in objects:
                raise InvalidArgumentError(f"object {target} has no planned grasp; choose one of {objects}")
            objects = [target]
        if not objects:
            raise SceneError(f"{scene.source}: no object has a grasp that could be planned")
        rng = np.random.default_rng(seed)
        chosen = int(objects[int(rng.integers(len(objects)))])
        return cls(scene, features, plan, chosen, plan.best_candidate_of(chosen), seed)

    @classmethod
    def untargeted(
        cls, scene: Scene, features: SurfaceFeatures, plan: AssistancePlan, seed: int
    ) -> TrialSetup:
        """The setup on a planned scene where any object counts (no target, no intended grasp)."""
        if not plan.objects:
            raise SceneError(f"{scene.source}: no object has a grasp that could be planned")
        return cls(scene, features, plan, -1, -1, seed)


class TrialStepper:
    """One trial's control steps on ``data``: the operator's keys through ``self.assistant`` while
    reaching, then the grip, the automatic lift and hold and the verdict (``phases``, a
    ``PhaseMachine`` with ``TRIAL_PHASES``; ``phase`` and ``verdict`` are its). ``tick`` computes
    and records one control step; ``step_physics`` applies its command. Shared by ``run_trial``
    and the viewer's teleop."""

    def __init__(self, setup: TrialSetup, data: mujoco.MjData, assistant: Assistant) -> None:
        if not setup.targeted:
            raise InvalidArgumentError("a trial needs a target object: this setup has none (untargeted)")
        scene, self.setup, self.data = setup.scene, setup, data
        self.model, self.grip = scene.model, scene.gripper
        self.dt = setup.plan.bank.dt_s
        self.n_sub = max(1, round(self.dt / self.model.opt.timestep))
        self._assistant = assistant
        self._tips = list(scene.hand.fingertip_geom_ids)
        self._target_geoms = set(scene.objects[setup.target_object].geom_ids)
        self._body = scene.objects[setup.target_object].body_id
        self.rec = Recorder()
        self.phases = PhaseMachine(self.dt, TRIAL_PHASES)
        self.ticks = 0
        self.selected, self.weight, self.user = -1, 0.0, np.zeros(2)
        self.ctrl = data.ctrl[self.grip.actuator_ids].copy()
        self._z0: float | None = None  # the target's height when the lift began, m

    @property
    def assistant(self) -> Assistant:
        return self._assistant

    @property
    def phase(self) -> Phase:
        return self.phases.phase

    @property
    def verdict(self) -> Verdict | None:
        """SUCCESS or FAILED once judged, None before."""
        return self.phases.verdict

    def tick(self, keys: KeyInput, velocity: ArrayLike | None = None) -> bool:
        """One control step with ``keys`` held (``velocity`` overrides the keys' velocity, for a
        continuous operator). Returns False once the verdict is in (nothing recorded then)."""
        phases = self.phases
        if phases.phase is Phase.DONE:
            return False
        t, rec, data = self.ticks * self.dt, self.rec, self.data
        tcp, aperture = self.grip.tcp_pose(data), self.grip.aperture(data)
        key, user = STOP, np.zeros(2)
        if phases.phase is Phase.REACH:
            key, user = keys.key, keys.velocity if velocity is None else np.asarray(velocity, float)
            command, info = self.assistant.step(
                tcp, UserInput(user, keys.turn * KEYPAD_TURN_RAD_S, keys.close, keys.open)
            )
            for e in info.events:
                rec.event(t, e)
            ctrl = command.targets
            self.selected, self.weight = info.selected, info.weight
            rec.step_info(info.selected, info.weight, info.costs, info.belief)
            if command.closing:
                phases.close(tcp, t)
        else:
            ctrl = self.ctrl.copy()
            entered = phases.advance(tcp, t)
            if Phase.LIFT in entered:
                self._z0 = float(data.xpos[self._body, 2])
                if both_tips_on(data, self._tips, self._target_geoms):
                    rec.event(t, "contact", "both fingertips on the target")
            if phases.phase is Phase.DONE:
                self.judge()
                return False
            ctrl[:2] = phases.velocity(tcp)
            self.weight = 0.0
            rec.step_info(rec.selected[-1], 0.0, rec.costs[-1], rec.belief[-1])
        rec.step(t, data.qpos, tcp, aperture, key, user, ctrl)
        self.ctrl, self.user = ctrl, user
        self.ticks += 1
        return True

    def step_physics(self, nstep: int) -> None:
        """Apply the last command and step the physics ``nstep`` times."""
        self.data.ctrl[self.grip.actuator_ids] = self.ctrl
        mujoco.mj_step(self.model, self.data, nstep=nstep)

    def timeout(self, timeout_s: float) -> None:
        self.rec.event(self.ticks * self.dt, "timeout", f"no grasp within {timeout_s:.0f} s")

    def judge(self) -> None:
        """The verdict (``PhaseSettings.verdict``): the target rose ``MIN_RISE * LIFT_M`` since
        the lift began, with both fingertips on it."""
        rise = float(self.data.xpos[self._body, 2]) - self._z0 if self._z0 is not None else 0.0
        held = both_tips_on(self.data, self._tips, self._target_geoms)
        t_end = self.rec.time[-1]
        if self.phases.judge(rise, held) is Verdict.SUCCESS:
            self.rec.event(t_end, "grasp", f"target rose {rise * 1e3:.1f} mm")
            self.rec.event(t_end, "success")
        else:
            self.rec.event(t_end, "grasp", f"failed: target rose {rise * 1e3:.1f} mm, held {held}")
        self.user = np.zeros(2)
        self.ctrl[:2] = self.phases.velocity(self.grip.tcp_pose(self.data))

    def trial_log(self, mode: Mode, operator: str) -> TrialLog:
        return self.rec.log(self.setup, mode, operator, self.dt, len(self.setup.plan.bank))


def run_trial(
    setup: TrialSetup,
    mode: Mode | str,
    operator: Operator,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    **assistant_options: float,
) -> TrialLog:
    """Run one trial; returns its log (``metrics(log)`` for the numbers)."""
    mode = Mode.parse(mode)
    if not (math.isfinite(timeout_s) and 0.0 < timeout_s <= 600.0):
        raise InvalidArgumentError(f"timeout_s must be in (0, 600] s; got {timeout_s}")
    data = setup.scene.new_data()
    grip = setup.scene.gripper
    assistant = setup.plan.assistant(mode, **assistant_options)
    assistant.reset(grip.tcp_pose(data), grip.aperture(data))
    operator.reset(setup.intended_pose)
    trial = TrialStepper(setup, data, assistant)
    steps = math.ceil(timeout_s / trial.dt)
    for i in range(steps + math.ceil(TRIAL_PHASES.after_close_s / trial.dt)):
        keys = KeyInput()
        if trial.phase is Phase.REACH:
            if i >= steps:
                trial.timeout(timeout_s)
                break
            keys = operator.act(Observation(i * trial.dt, grip.tcp_pose(data), grip.aperture(data)))
        if not trial.tick(keys, getattr(operator, "velocity", None)):  # a continuous operator's
            break
        trial.step_physics(trial.n_sub)
        check_health(trial.model, data)
    if trial.phase in (Phase.GRIP, Phase.LIFT, Phase.HOLD):  # the steps ran out before the hold ended
        trial.judge()
    return trial.trial_log(mode, operator.name)


def both_tips_on(data: mujoco.MjData, tips: list[int], geoms: set[int]) -> bool:
    on = [False, False]
    for c in data.contact[: data.ncon]:
        for j, tip in enumerate(tips):
            if (c.geom1 == tip and c.geom2 in geoms) or (c.geom2 == tip and c.geom1 in geoms):
                on[j] = True
    return all(on)


class Recorder:
    """Per-step lists, turned into a TrialLog at the end."""

    def __init__(self) -> None:
        self.time: list[float] = []
        self.qpos: list[np.ndarray] = []
        self.tcp: list[np.ndarray] = []
        self.aperture: list[float] = []
        self.key: list[int] = []
        self.user: list[np.ndarray] = []
        self.command: list[np.ndarray] = []
        self.selected: list[int] = []
        self.weight: list[float] = []
        self.costs: list[np.ndarray] = []
        self.belief: list[np.ndarray] = []
        self.events: list[Event] = []

    def event(self, t: float, kind: str, detail: str = "") -> None:
        self.events.append(Event(float(t), kind, detail))

    def step_info(self, selected: int, weight: float, costs: np.ndarray, belief: np.ndarray) -> None:
        self.selected.append(int(selected))
        self.weight.append(float(weight))
        self.costs.append(np.asarray(costs, float).copy())
        self.belief.append(np.asarray(belief, float).copy())

    def step(
        self,
        t: float,
        qpos: FloatArray,
        tcp: ArrayLike,
        aperture: float,
        key: int,
        user: ArrayLike,
        ctrl: ArrayLike,
    ) -> None:
        """One control step at ``t`` (s): the state, the keys and velocity the operator gave and
        the command applied."""
        self.time.append(float(t))
        self.qpos.append(qpos.copy())
        self.tcp.append(np.asarray(tcp, float).copy())
        self.aperture.append(float(aperture))
        self.key.append(int(key))
        self.user.append(np.asarray(user, float).copy())
        self.command.append(np.asarray(ctrl, float).copy())

    def log(self, setup: TrialSetup, mode: Mode, operator: str, dt: float, m: int) -> TrialLog:
        def arr(x: list[FloatArray], shape: tuple[int, ...]) -> FloatArray:
            return np.array(x, float).reshape(len(x), *shape)

        return TrialLog(
            scene=setup.scene,
            features=setup.features,
            plan=setup.plan,
            mode=mode.value,
            operator=operator,
            target_object=setup.target_object,
            intended=setup.intended,
            intended_pose=setup.intended_pose.copy(),
            dt_s=dt,
            time_s=np.array(self.time),
            qpos=arr(self.qpos, (setup.scene.model.nq,)),
            tcp_pose=arr(self.tcp, (3,)),
            aperture_m=np.array(self.aperture),
            key=np.array(self.key, np.int64),
            user_velocity=arr(self.user, (2,)),
            command=arr(self.command, (4,)),
            selected=np.array(self.selected, np.int64),
            weight=np.array(self.weight),
            costs=arr(self.costs, (m,)),
            belief=arr(self.belief, (m,)),
            events=tuple(self.events),
        )
