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

from mjassist.assist import Mode, UserInput
from mjassist.contact_model import ContactModel
from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.features import SurfaceFeatures, scan
from mjassist.generate import generate_grasps
from mjassist.gripper import FINGERTIP_GEOMS
from mjassist.operators import KEYPAD_TURN_RAD_S, STOP, Observation, Operator
from mjassist.physics import check_health
from mjassist.plan import AssistancePlan, plan_assistance
from mjassist.scene import Scene
from mjassist.trial_log import Event, TrialLog

log = logging.getLogger(__name__)

LIFT_M = 0.05
LIFT_SPEED_M_S = 0.2
SETTLE_GRIP_S = 0.2  # after the close, the fingers come to rest on the object
MIN_RISE = 0.8  # the target must rise this share of the lift
HOLD_S = 0.1  # held still after the lift before the verdict, so a slipping object shows it
DEFAULT_TIMEOUT_S = 20.0
SETUP_ATTEMPTS = 10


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

    def best_candidate_of(self, object_id: int) -> int:
        """Index in the bank of the best-ranked candidate on ``object_id`` (-1 if none)."""
        for k, g in enumerate(self.plan.bank.grasps):
            if g.object_id == object_id:
                return k
        return -1

    @classmethod
    def prepare(
        cls,
        seed: int,
        n_objects: int = 8,
        *,
        contact: ContactModel | None = None,
        target: int | None = None,
        verify: bool = True,
    ) -> TrialSetup:
        """Scene from ``seed`` (or the next seeds, if a scene offers no plannable grasp), grasps
        from the pinch model (with ``verify``, only those that held in physics), trajectories;
        the target drawn from the objects that have a planned grasp (or ``target``), the
        intended grasp its best-ranked candidate."""
        contact = contact if contact is not None else ContactModel.from_demo("pinch")
        for attempt in range(SETUP_ATTEMPTS):
            scene_seed = seed + 100_003 * attempt
            scene = Scene.generate(scene_seed, n_objects)
            features = scan(scene)
            grasps = generate_grasps(scene, features, contact, seed=scene_seed, verify=verify)
            usable = [g for g in grasps if not verify or (g.verification is not None and g.verification.ok)]
            plan = plan_assistance(scene, usable)
            objects = sorted({g.object_id for g in plan.bank.grasps} - {-1})
            if target is not None:
                if target not in objects:
                    raise InvalidArgumentError(
                        f"object {target} has no planned grasp; choose one of {objects}"
                    )
                objects = [target]
            if objects:
                rng = np.random.default_rng(scene_seed)
                chosen = int(objects[int(rng.integers(len(objects)))])
                setup = cls(scene, features, plan, chosen, -1, scene_seed)
                return cls(scene, features, plan, chosen, setup.best_candidate_of(chosen), scene_seed)
        raise SceneError(f"no scene from seed {seed} had a plannable grasp in {SETUP_ATTEMPTS} tries")


def run_trial(
    setup: TrialSetup,
    mode: Mode | str,
    operator: Operator,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    **assistant_options: float,
) -> TrialLog:
    """Run one trial; returns its log (``metrics(log)`` for the numbers)."""
    try:
        mode = Mode(mode)
    except ValueError:
        raise InvalidArgumentError(
            f"unknown mode {mode!r}; choose one of {[m.value for m in Mode]}"
        ) from None
    if not (math.isfinite(timeout_s) and 0.0 < timeout_s <= 600.0):
        raise InvalidArgumentError(f"timeout_s must be in (0, 600] s; got {timeout_s}")
    scene, plan = setup.scene, setup.plan
    model, data, grip = scene.model, scene.new_data(), scene.gripper
    dt = plan.bank.dt_s
    n_sub = max(1, round(dt / model.opt.timestep))
    assistant = plan.assistant(mode, **assistant_options)
    assistant.reset(grip.tcp_pose(data), grip.aperture(data))
    operator.reset(setup.intended_pose)
    target_geoms = set(scene.objects[setup.target_object].geom_ids)
    tips = [model.geom(n).id for n in FINGERTIP_GEOMS]
    rec = _Recorder()
    phase, t_closed, z0, z_tcp_closed = "reach", 0.0, 0.0, 0.0
    t_lifted: float | None = None
    body = scene.objects[setup.target_object].body_id
    steps = math.ceil(timeout_s / dt)
    for i in range(steps + math.ceil((SETTLE_GRIP_S + 2.0 * LIFT_M / LIFT_SPEED_M_S + HOLD_S) / dt)):
        t = i * dt
        tcp, aperture = grip.tcp_pose(data), grip.aperture(data)
        key = STOP
        user = np.zeros(2)
        if phase == "reach":
            if i >= steps:
                rec.event(t, "timeout", f"no grasp within {timeout_s:.0f} s")
                break
            keys = operator.act(Observation(t, tcp, aperture))
            key, user = keys.key, keys.velocity
            velocity = getattr(operator, "velocity", None)
            if velocity is not None:  # a continuous scripted operator
                user = np.asarray(velocity, float)
            command, info = assistant.step(
                tcp, UserInput(user, keys.turn * KEYPAD_TURN_RAD_S, keys.close, keys.open)
            )
            for e in info.events:
                rec.event(t, e)
            ctrl = command.ctrl
            rec.step_info(info.selected, info.weight, info.costs, info.belief)
            if command.closing:
                phase, t_closed, z_tcp_closed = "grip", t, float(tcp[1])
        else:
            ctrl = rec.command[-1].copy()
            ctrl[:2] = 0.0
            if phase == "grip" and t - t_closed >= SETTLE_GRIP_S:
                phase, z0 = "lift", float(data.xpos[body, 2])
                if _both_tips_on(data, tips, target_geoms):
                    rec.event(t, "contact", "both fingertips on the target")
            if phase == "lift":
                ctrl[1] = LIFT_SPEED_M_S if tcp[1] < z_tcp_closed + LIFT_M else 0.0
                if ctrl[1] == 0.0 and t_lifted is None:
                    t_lifted = t
                if t_lifted is not None and t - t_lifted >= HOLD_S:
                    break
            rec.step_info(rec.selected[-1], 0.0, rec.costs[-1], rec.belief[-1])
        rec.step(t, data.qpos, tcp, aperture, key, user, ctrl)
        data.ctrl[grip.actuator_ids] = ctrl
        mujoco.mj_step(model, data, nstep=n_sub)
        check_health(model, data)
    if phase != "reach":
        rise = float(data.xpos[body, 2]) - z0 if phase == "lift" else 0.0
        held = _both_tips_on(data, tips, target_geoms)
        t_end = rec.time[-1]
        if held and rise >= MIN_RISE * LIFT_M:
            rec.event(t_end, "grasp", f"target rose {rise * 1e3:.1f} mm")
            rec.event(t_end, "success")
        else:
            rec.event(t_end, "grasp", f"failed: target rose {rise * 1e3:.1f} mm, held {held}")
    return rec.log(setup, mode, operator.name, dt, len(plan.bank))


def _both_tips_on(data: mujoco.MjData, tips: list[int], geoms: set[int]) -> bool:
    on = [False, False]
    for c in data.contact[: data.ncon]:
        for j, tip in enumerate(tips):
            if (c.geom1 == tip and c.geom2 in geoms) or (c.geom2 == tip and c.geom1 in geoms):
                on[j] = True
    return all(on)


class _Recorder:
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
