"""One reach-to-grasp trial in physics: an operator at the keypad, the assistant in one mode.

Physics runs at the model's timestep, the operator and the assistant at the control rate. When
the fingers have closed (the assistant closes them in assisted modes, the user's ``0`` key in
manual mode) the system grips, lifts the hand ``LIFT_M`` and holds it (``phases``, with
``TRIAL_PHASES``); the trial succeeds when the target rose with both fingertips on it. Everything
is logged in a ``TrialLog``; ``metrics`` reads only the log. Trials start from a ``TrialSetup``
(``setup``).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.assistance.assist import Assistant, Mode
from mjassist.assistance.command import UserInput
from mjassist.errors import InvalidArgumentError
from mjassist.experiment.operators import KEYPAD_TURN_RAD_S, STOP, KeyInput, Observation, Operator
from mjassist.experiment.phases import TRIAL_PHASES, Phase, PhaseMachine, Verdict
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial_log import Event, TrialLog
from mjassist.scene.physics import check_health

log = logging.getLogger(__name__)

DEFAULT_TIMEOUT_S = 20.0
# After the verdict the trial goes on recording, the hand held where the lift ended, so that the
# log shows whether the object stays aloft for the strict metrics' 1 s hold (``strict``).
OBSERVE_S = 1.0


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
        self._observe_until = math.inf  # the last tick recorded after the verdict, s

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

    @property
    def finished(self) -> bool:
        """Whether the trial is over: judged, and ``OBSERVE_S`` recorded after the verdict."""
        return self.phases.phase is Phase.DONE and self.ticks * self.dt > self._observe_until

    def tick(self, keys: KeyInput, velocity: ArrayLike | None = None) -> bool:
        """One control step with ``keys`` held (``velocity`` overrides the keys' velocity, for a
        continuous operator). Returns False once the verdict is in (nothing recorded then)."""
        phases = self.phases
        if self.finished:
            return False
        t, rec, data = self.ticks * self.dt, self.rec, self.data
        tcp, aperture = self.grip.tcp_pose(data), self.grip.aperture(data)
        key, user = STOP, np.zeros(2)
        if phases.phase is Phase.REACH:
            key, user = keys.key, keys.velocity if velocity is None else np.asarray(velocity, float)
            command, info = self.assistant.step(
                tcp, UserInput(user, keys.turn * KEYPAD_TURN_RAD_S, keys.close, keys.open)
            )
            rec.assist_events(t, info.events, self.selected, info.selected)
            ctrl = command.targets
            self.selected, self.weight = info.selected, info.weight
            rec.step_info(info.selected, info.weight, info.costs, info.belief)
            if command.closing:
                phases.close(tcp, t)
        elif phases.phase is Phase.DONE:  # observing after the verdict: the hand held still
            ctrl = self.ctrl.copy()
            ctrl[:2] = 0.0
            self.weight = 0.0
            rec.step_info(rec.selected[-1], 0.0, rec.costs[-1], rec.belief[-1])
        else:
            ctrl = self.ctrl.copy()
            entered = phases.advance(tcp, t)
            if Phase.LIFT in entered:
                self._z0 = float(data.xpos[self._body, 2])
                if both_tips_on(data, self._tips, self._target_geoms):
                    rec.event(t, "contact", "both fingertips on the target")
            if phases.phase is Phase.DONE:
                self.judge()
                return not self.finished
            ctrl[:2] = phases.velocity(tcp)
            self.weight = 0.0
            rec.step_info(rec.selected[-1], 0.0, rec.costs[-1], rec.belief[-1])
        rec.step(t, data.qpos, tcp, aperture, key, user, ctrl, self.setup.scene.object_poses(data))
        rec.mode.append(self.assistant.mode.value)
        rec.phase.append(self.phase.value)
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
        self._observe_until = t_end + OBSERVE_S

    def trial_log(self, mode: Mode, operator: str, timeout_s: float = math.nan) -> TrialLog:
        return self.rec.log(self.setup, mode, operator, self.dt, len(self.setup.plan.bank), timeout_s)


def run_trial(
    setup: TrialSetup,
    mode: Mode | str,
    operator: Operator,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    **assistant_options: Any,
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
    for i in range(steps + math.ceil((TRIAL_PHASES.after_close_s + OBSERVE_S) / trial.dt) + 1):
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
    return trial.trial_log(mode, operator.name, timeout_s)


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
        self.object_pose: list[np.ndarray] = []
        self.mode: list[str] = []  # the mode that acted at each step
        self.phase: list[str] = []  # the phase each step ended in
        self.events: list[Event] = []

    def event(self, t: float, kind: str, detail: str = "") -> None:
        self.events.append(Event(float(t), kind, detail))

    def assist_events(self, t: float, kinds: tuple[str, ...], before: int, after: int) -> None:
        """The assistant's events of one step; a switch says from which candidate to which."""
        for kind in kinds:
            self.event(t, kind, f"{before} -> {after}" if kind == "switch" else "")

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
        object_pose: FloatArray,
    ) -> None:
        """One control step at ``t`` (s): the state, the keys and velocity the operator gave, the
        command applied and the objects' poses (k, 3)."""
        self.time.append(float(t))
        self.qpos.append(qpos.copy())
        self.tcp.append(np.asarray(tcp, float).copy())
        self.aperture.append(float(aperture))
        self.key.append(int(key))
        self.user.append(np.asarray(user, float).copy())
        self.command.append(np.asarray(ctrl, float).copy())
        self.object_pose.append(np.array(object_pose, float))

    def log(
        self, setup: TrialSetup, mode: Mode, operator: str, dt: float, m: int, timeout_s: float = math.nan
    ) -> TrialLog:
        def arr(x: list[FloatArray], shape: tuple[int, ...]) -> FloatArray:
            return np.array(x, float).reshape(len(x), *shape)

        # A pose of the setup's world: (x, z, theta) in the plane, (x, y, z, q) in space; the
        # input is a velocity of its translation, the command adds the orientation and aperture.
        pose_w = len(setup.intended_pose)
        user_w, command_w = (2, 4) if pose_w == 3 else (3, 8)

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
            tcp_pose=arr(self.tcp, (pose_w,)),
            aperture_m=np.array(self.aperture),
            key=np.array(self.key, np.int64),
            user_velocity=arr(self.user, (user_w,)),
            command=arr(self.command, (command_w,)),
            selected=np.array(self.selected, np.int64),
            weight=np.array(self.weight),
            costs=arr(self.costs, (m,)),
            belief=arr(self.belief, (m,)),
            events=tuple(self.events),
            object_pose=arr(self.object_pose, (len(setup.scene.objects), pose_w)),
            timeout_s=float(timeout_s),
            step_mode=np.array(self.mode, "<U9"),
            step_phase=np.array(self.phase, "<U7"),
        )
