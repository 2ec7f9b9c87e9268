"""One reach-to-grasp trial in the spatial world: the planar ``trial``'s sequence in SE(3).

The operator holds keys of the 3D keypad (``spatial_keys``); the ``SpatialAssistant`` turns them
into the gripper's targets (a TCP velocity, the orientation, the aperture), applied through the
gripper's command law once per control step; after the close the system grips, lifts ``LIFT_M``
and holds (``phases``, written once for both worlds, on SE(3) poses and the steps' clock), the
verdict is the planar one (the target rose with both pads on it), and the log goes on for
``OBSERVE_S`` so the strict metrics see the 1 s hold. Everything is recorded in a ``TrialLog``
(poses (7,), velocities (3,), commands (8,): ``SpatialCommand.targets``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.assistance.spatial_assist import SpatialAssistant
from mjassist.assistance.spatial_command import SpatialUserInput, apply_targets
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.phases import TRIAL_PHASES, Clock, Phase, PhaseMachine, Verdict
from mjassist.experiment.spatial_keys import SpatialKeyInput, SpatialObservation, SpatialOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.trial import DEFAULT_TIMEOUT_S, OBSERVE_S, Recorder, both_tips_on
from mjassist.experiment.trial_log import TrialLog
from mjassist.geometry.space import SE3
from mjassist.names import Mode
from mjassist.scene.physics import check_health
from mjassist.scene.spatial_scene import SpatialScene

# New callers of the phase machine use the steps' clock (``phases.Clock``).
SPATIAL_TRIAL_PHASES = dataclasses.replace(TRIAL_PHASES, clock=Clock.STEPS)


class SpatialTrialStepper:
    """One spatial trial's control steps on ``data`` (the planar ``TrialStepper``'s interface:
    ``tick`` computes and records one control step, ``step_physics`` applies it)."""

    def __init__(self, setup: SpatialTrialSetup, data: mujoco.MjData, assistant: SpatialAssistant) -> None:
        if not isinstance(setup, SpatialTrialSetup):
            raise InvalidTypeError(f"setup must be a SpatialTrialSetup; got {type(setup).__name__}")
        if not setup.targeted:
            raise InvalidArgumentError("a trial needs a target object: this setup has none (untargeted)")
        scene: SpatialScene = setup.scene  # type: ignore[assignment]  # a SpatialTrialSetup's
        self.setup, self.data = setup, data
        self.model, self.grip = scene.model, scene.gripper
        self.dt = setup.plan.bank.dt_s
        self.n_sub = max(1, round(self.dt / self.model.opt.timestep))
        self.assistant = assistant
        self._tips = [int(g) for g in self.grip.pad_geom_ids]
        self._target_geoms = set(int(g) for g in scene.objects[setup.target_object].geom_ids)
        self._body = scene.objects[setup.target_object].body_id
        self.rec = Recorder()
        self.phases = PhaseMachine(self.dt, SPATIAL_TRIAL_PHASES, space=SE3)
        self.ticks = 0
        self.selected, self.weight, self.user = -1, 0.0, np.zeros(3)
        tcp = self.grip.tcp_pose(data)
        self.ctrl = np.concatenate([np.zeros(3), tcp[3:], [self.grip.aperture(data)]])
        self._z0: float | None = None
        self._observe_until = math.inf
        self.reachable = True

    @property
    def phase(self) -> Phase:
        return self.phases.phase

    @property
    def verdict(self) -> Verdict | None:
        return self.phases.verdict

    @property
    def finished(self) -> bool:
        return self.phases.phase is Phase.DONE and self.ticks * self.dt > self._observe_until

    def tick(self, keys: SpatialKeyInput, velocity: ArrayLike | None = None) -> bool:
        """One control step with ``keys`` held (``velocity`` (3,) overrides the keys', for a
        continuous operator). Returns False once the trial is over."""
        if self.finished:
            return False
        phases, rec, data = self.phases, self.rec, self.data
        t = self.ticks * self.dt
        tcp, aperture = self.grip.tcp_pose(data), self.grip.aperture(data)
        key, user = 5, np.zeros(3)
        if phases.phase is Phase.REACH:
            key = keys.code
            user = keys.velocity if velocity is None else np.asarray(velocity, dtype=np.float64)
            command, info = self.assistant.step(
                tcp, SpatialUserInput(user, keys.turn_rad_s, keys.close, keys.open)
            )
            rec.assist_events(t, info.events, self.selected, info.selected)
            ctrl = command.targets
            self.selected, self.weight = info.selected, info.weight
            rec.step_info(info.selected, info.weight, info.costs, info.belief)
            if command.closing:
                phases.close(tcp, t)
        else:
            ctrl = self.ctrl.copy()
            if phases.phase is not Phase.DONE:
                entered = phases.advance(tcp, t)
                if Phase.LIFT in entered:
                    self._z0 = float(data.xpos[self._body, 2])
                    if both_tips_on(data, self._tips, self._target_geoms):
                        rec.event(t, "contact", "both pads on the target")
                if phases.phase is Phase.DONE:
                    self.judge()
                    return not self.finished
            ctrl[:3] = phases.velocity(tcp)
            self.weight = 0.0
            rec.step_info(rec.selected[-1], 0.0, rec.costs[-1], rec.belief[-1])
        rec.step(t, data.qpos, tcp, aperture, key, user, ctrl, self.setup.scene.object_poses(data))
        rec.mode.append(self.assistant.mode.value)
        rec.phase.append(self.phase.value)
        self.ctrl, self.user = ctrl, user
        self.ticks += 1
        return True

    def step_physics(self, nstep: int) -> None:
        """Apply the last targets (the gripper's command law) and step the physics ``nstep`` times."""
        self.apply_targets(nstep * self.model.opt.timestep)
        mujoco.mj_step(self.model, self.data, nstep=nstep)

    def apply_targets(self, dt_s: float) -> None:
        """The last targets through the embodiment's command law for ``dt_s``; an arm's shortfall
        (or its end) is logged as an ``unreachable`` (``reachable``) event."""
        reached = apply_targets(self.grip, self.model, self.data, self.ctrl, dt_s)
        if reached != self.reachable:
            t = max(0, self.ticks - 1) * self.dt
            pose = self.grip.target_pose(self.data)[:3]
            where = f"target ({pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:.3f}) m"
            self.rec.event(t, "reachable" if reached else "unreachable", where)
            self.reachable = reached

    def timeout(self, timeout_s: float) -> None:
        self.rec.event(self.ticks * self.dt, "timeout", f"no grasp within {timeout_s:.0f} s")

    def judge(self) -> None:
        """The verdict: the target rose ``MIN_RISE * LIFT_M`` since the lift began, both pads on it."""
        rise = float(self.data.xpos[self._body, 2]) - self._z0 if self._z0 is not None else 0.0
        held = both_tips_on(self.data, self._tips, self._target_geoms)
        t_end = self.rec.time[-1]
        if self.phases.judge(rise, held) is Verdict.SUCCESS:
            self.rec.event(t_end, "grasp", f"target rose {rise * 1e3:.1f} mm")
            self.rec.event(t_end, "success")
        else:
            self.rec.event(t_end, "grasp", f"failed: target rose {rise * 1e3:.1f} mm, held {held}")
        self.user = np.zeros(3)
        self.ctrl[:3] = self.phases.velocity(self.grip.tcp_pose(self.data))
        self._observe_until = t_end + OBSERVE_S

    def trial_log(self, mode: Mode, operator: str, timeout_s: float = math.nan) -> TrialLog:
        return self.rec.log(self.setup, mode, operator, self.dt, len(self.setup.plan.bank), timeout_s)


def run_spatial_trial(
    setup: SpatialTrialSetup,
    mode: Mode | str,
    operator: SpatialOperator,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    **assistant_options: Any,
) -> TrialLog:
    """Run one spatial trial; returns its log (``strict_metrics(log)`` for the numbers)."""
    mode = Mode.parse(mode)
    trial = grasp_stage(setup, mode, operator, timeout_s=timeout_s, **assistant_options)
    return trial.trial_log(mode, operator.name, timeout_s)


def grasp_stage(
    setup: SpatialTrialSetup,
    mode: Mode,
    operator: SpatialOperator,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    **assistant_options: Any,
) -> SpatialTrialStepper:
    """The reach, grasp, lift, hold and observation of one trial on a fresh ``MjData``, judged;
    the stepper holds the data and the record (``run_spatial_trial`` logs it, the pick-and-place
    trial goes on from it)."""
    if not isinstance(setup, SpatialTrialSetup):
        raise InvalidTypeError(f"setup must be a SpatialTrialSetup; got {type(setup).__name__}")
    if not (math.isfinite(timeout_s) and 0.0 < timeout_s <= 600.0):
        raise InvalidArgumentError(f"timeout_s must be in (0, 600] s; got {timeout_s}")
    scene: SpatialScene = setup.scene  # type: ignore[assignment]  # a SpatialTrialSetup's
    data = scene.new_data()
    grip = scene.gripper
    assistant: SpatialAssistant = setup.plan.assistant(mode, **assistant_options)  # type: ignore[assignment]
    assistant.reset(grip.tcp_pose(data), grip.aperture(data))
    operator.reset(setup.intended_pose)
    trial = SpatialTrialStepper(setup, data, assistant)
    steps = math.ceil(timeout_s / trial.dt)
    for i in range(steps + math.ceil((SPATIAL_TRIAL_PHASES.after_close_s + OBSERVE_S) / trial.dt) + 1):
        keys = SpatialKeyInput()
        if trial.phase is Phase.REACH:
            if i >= steps:
                trial.timeout(timeout_s)
                break
            keys = operator.act(SpatialObservation(i * trial.dt, grip.tcp_pose(data), grip.aperture(data)))
        if not trial.tick(keys, getattr(operator, "velocity", None)):
            break
        trial.step_physics(trial.n_sub)
        check_health(trial.model, data)
    if trial.phase in (Phase.GRIP, Phase.LIFT, Phase.HOLD):
        trial.judge()
    return trial
