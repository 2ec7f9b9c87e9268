"""One reach-to-grasp trial in physics: an operator at the keypad, the assistant in one mode.

Physics runs at the model's timestep, the operator and the assistant at the control rate. When
the fingers have closed (the assistant closes them in assisted modes, the user's ``0`` key in
manual mode) the system lifts the hand ``LIFT_M``; the trial succeeds when the target rose with
both fingertips on it. Everything is logged in a ``TrialLog``; ``metrics`` reads only the log.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mjassist.assistance.assist import Assistant, Mode, UserInput
from mjassist.assistance.plan import AssistancePlan, sense_and_plan
from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.experiment.operators import KEYPAD_TURN_RAD_S, STOP, KeyInput, Observation, Operator
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.grasping.contact_model import ContactModel
from mjassist.hands.gripper import FINGERTIP_GEOMS
from mjassist.perception.features import SurfaceFeatures
from mjassist.scene.physics import check_health
from mjassist.scene.scene import Scene

log = logging.getLogger(__name__)

LIFT_M = 0.05
LIFT_SPEED_M_S = 0.2
SETTLE_GRIP_S = 0.2  # after the close, the fingers come to rest on the object
MIN_RISE = 0.8  # the target must rise this share of the lift
HOLD_S = 0.1  # held still after the lift before the verdict, so a slipping object shows it
DEFAULT_TIMEOUT_S = 20.0
SETUP_ATTEMPTS = 10
# A scene without a plannable grasp is replaced by the one RESEED_STRIDE seeds on. The prime
# is historical (results depend on it); in a study of 100 or more participants a replacement
# can coincide with another trial's scene.
RESEED_STRIDE = 100_003


@dataclass(frozen=True, eq=False)
class TrialSetup:
    """What trials in every mode share (paired): the scene, its features, the plan, the target
    object and the operator's intended grasp (``intended``: its index in ``plan.bank``)."""

    scene: Scene
    features: SurfaceFeatures
    plan: AssistancePlan
    target_object: int
    intended: int
    seed: int

    @property
    def intended_pose(self) -> np.ndarray:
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
        contact = contact if contact is not None else ContactModel.from_demo("pinch")
        if scene is not None:
            features, plan = sense_and_plan(scene, contact, seed=seed, verify=verify)
            if not plan.objects:
                raise SceneError(f"{scene.source}: no object has a grasp that could be planned")
            return cls.from_plan(scene, features, plan, seed, target=target)
        for attempt in range(SETUP_ATTEMPTS):
            scene_seed = seed + RESEED_STRIDE * attempt
            generated = Scene.generate(scene_seed, n_objects)
            features, plan = sense_and_plan(generated, contact, seed=scene_seed, verify=verify)
            if target is not None and target not in plan.objects:
                raise InvalidArgumentError(
                    f"object {target} has no planned grasp; choose one of {plan.objects}"
                )
            if plan.objects:
                return cls.from_plan(generated, features, plan, scene_seed, target=target)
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


class TrialStepper:
    """One trial's control steps on ``data``: the operator's keys through ``self.assistant`` while
    reaching, then the close, the automatic lift and the verdict (``phase``: reach, grip, lift,
    done; ``verdict``: success or failed). ``tick`` computes and records one control step;
    ``step_physics`` applies its command. Shared by ``run_trial`` and the viewer's teleop."""

    def __init__(self, setup: TrialSetup, data: mujoco.MjData, assistant: Assistant) -> None:
        scene, self.setup, self.data = setup.scene, setup, data
        self.model, self.grip = scene.model, scene.gripper
        self.dt = setup.plan.bank.dt_s
        self.n_sub = max(1, round(self.dt / self.model.opt.timestep))
        self._assistant = assistant
        self._tips = [self.model.geom(n).id for n in FINGERTIP_GEOMS]
        self._target_geoms = set(scene.objects[setup.target_object].geom_ids)
        self._body = scene.objects[setup.target_object].body_id
        self.rec = Recorder()
        self.ticks, self.phase, self.verdict = 0, "reach", ""
        self.selected, self.weight, self.user = -1, 0.0, np.zeros(2)
        self.ctrl = data.ctrl[self.grip.actuator_ids].copy()
        self._t_closed = self._z0 = self._z_closed = 0.0
        self._t_lifted: float | None = None

    @property
    def assistant(self) -> Assistant:
        return self._assistant

    def tick(self, keys: KeyInput, velocity: np.ndarray | None = None) -> bool:
        """One control step with ``keys`` held (``velocity`` overrides the keys' velocity, for a
        continuous operator). Returns False once the verdict is in (nothing recorded then)."""
        if self.phase == "done":
            return False
        t, rec, data = self.ticks * self.dt, self.rec, self.data
        tcp, aperture = self.grip.tcp_pose(data), self.grip.aperture(data)
        key, user = STOP, np.zeros(2)
        if self.phase == "reach":
            key, user = keys.key, keys.velocity if velocity is None else np.asarray(velocity, float)
            command, info = self.assistant.step(
                tcp, UserInput(user, keys.turn * KEYPAD_TURN_RAD_S, keys.close, keys.open)
            )
            for e in info.events:
                rec.event(t, e)
            ctrl = command.ctrl
            self.selected, self.weight = info.selected, info.weight
            rec.step_info(info.selected, info.weight, info.costs, info.belief)
            if command.closing:
                self.phase, self._t_closed, self._z_closed = "grip", t, float(tcp[1])
        else:
            ctrl = self.ctrl.copy()
            ctrl[:2] = 0.0
            if self.phase == "grip" and t - self._t_closed >= SETTLE_GRIP_S:
                self.phase, self._z0 = "lift", float(data.xpos[self._body, 2])
                if both_tips_on(data, self._tips, self._target_geoms):
                    rec.event(t, "contact", "both fingertips on the target")
            if self.phase == "lift":
                ctrl[1] = LIFT_SPEED_M_S if tcp[1] < self._z_closed + LIFT_M else 0.0
                if ctrl[1] == 0.0 and self._t_lifted is None:
                    self._t_lifted = t
                if self._t_lifted is not None and t - self._t_lifted >= HOLD_S:
                    self.judge()
                    return False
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
        """The verdict: the target rose ``MIN_RISE * LIFT_M`` with both fingertips on it."""
        lifting = self.phase == "lift"
        rise = float(self.data.xpos[self._body, 2]) - self._z0 if lifting else 0.0
        held = both_tips_on(self.data, self._tips, self._target_geoms)
        t_end = self.rec.time[-1]
        if held and rise >= MIN_RISE * LIFT_M:
            self.rec.event(t_end, "grasp", f"target rose {rise * 1e3:.1f} mm")
            self.rec.event(t_end, "success")
            self.verdict = "success"
        else:
            self.rec.event(t_end, "grasp", f"failed: target rose {rise * 1e3:.1f} mm, held {held}")
            self.verdict = "failed"
        self.phase, self.user = "done", np.zeros(2)
        self.ctrl[:2] = 0.0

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
    for i in range(steps + math.ceil((SETTLE_GRIP_S + 2.0 * LIFT_M / LIFT_SPEED_M_S + HOLD_S) / trial.dt)):
        keys = KeyInput()
        if trial.phase == "reach":
            if i >= steps:
                trial.timeout(timeout_s)
                break
            keys = operator.act(Observation(i * trial.dt, grip.tcp_pose(data), grip.aperture(data)))
        if not trial.tick(keys, getattr(operator, "velocity", None)):  # a continuous operator's
            break
        trial.step_physics(trial.n_sub)
        check_health(trial.model, data)
    if trial.phase in ("grip", "lift"):  # the steps ran out before the hold ended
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

    def step(self, t, qpos, tcp, aperture, key, user, ctrl) -> None:
        self.time.append(float(t))
        self.qpos.append(qpos.copy())
        self.tcp.append(np.asarray(tcp, float).copy())
        self.aperture.append(float(aperture))
        self.key.append(int(key))
        self.user.append(np.asarray(user, float).copy())
        self.command.append(np.asarray(ctrl, float).copy())

    def log(self, setup: TrialSetup, mode: Mode, operator: str, dt: float, m: int) -> TrialLog:
        def arr(x: list, shape: tuple[int, ...]) -> np.ndarray:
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
