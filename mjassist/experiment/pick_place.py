"""Pick-and-place trials in the spatial world: the reach-to-grasp trial, then carry and release.

The grasp is ``run_spatial_trial``'s, step for step (the same log up to the place stage, so its
strict metrics are the grasp trial's). A held object (the grasp's verdict a success, after the
1 s hold the strict metrics need) starts the place stage (``Phase``-like names in the log's
``step_phase``: ``carry``, ``release``, ``retreat``, ``settle``):

- ``carry``: the operator is told the intended region's place pose (``plan_place``) and drives
  the hand there; a second ``SpatialAssistant`` in the trial's mode, on the bank of place
  trajectories (one per region), guides it and infers the region meant; the fingers keep their
  grip. The user's close key (0) or the assistant's own close ends the carry: the release;
- ``release``: the hand still, the fingers open for ``RELEASE_S``;
- ``retreat``: up ``RETREAT_M`` at the lift speed;
- ``settle``: ``OBSERVE_S`` more, then the verdict on where the object came to rest.

The carry has its own time limit (``place_timeout_s``). ``pick_place_metrics`` reads the numbers.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from mjassist.arrays import FloatArray, IntArray
from mjassist.assistance.spatial_assist import SpatialAssistant
from mjassist.assistance.spatial_command import SpatialUserInput
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.operators import STOP
from mjassist.experiment.phases import LIFT_SPEED_M_S, Verdict
from mjassist.experiment.place import PlacePlan, PlaceRegion, place_regions, placed_on, plan_place
from mjassist.experiment.spatial_keys import SpatialKeyInput, SpatialObservation, SpatialOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.spatial_trial import SpatialTrialStepper, grasp_stage
from mjassist.experiment.strict import StrictMetrics, strict_metrics
from mjassist.experiment.trial import DEFAULT_TIMEOUT_S, OBSERVE_S
from mjassist.experiment.trial_log import TrialLog
from mjassist.names import Mode
from mjassist.scene.physics import check_health
from mjassist.scene.spatial_scene import SpatialScene

RELEASE_S = 0.4  # the fingers open (91 rad/s servo: open well within it), the hand still
RETREAT_M = 0.05
PLACE_TIMEOUT_S = 20.0
REST_SPEED_M_S = 0.01  # an object moving slower than this at the end has come to rest
PLACE_PHASES = ("carry", "release", "retreat", "settle")
PER_STEP = (
    "time_s", "qpos", "tcp_pose", "aperture_m", "key", "user_velocity", "command", "selected",
    "weight", "costs", "belief", "object_pose", "step_mode", "step_phase",
)  # fmt: skip


@dataclass(frozen=True)
class PickPlaceLog:
    """A pick-and-place trial: the whole ``trial`` log (the grasp, then the place stage from step
    ``place_start``; ``place_start == len(trial)`` if the grasp failed), the ``regions``, the
    ``intended_region``, the place ``plan``; per place step ``place_selected`` (p,) the region
    the place assistant selected (-1 none) and ``place_belief`` (p, r') over the plan's bank."""

    trial: TrialLog
    place_start: int
    regions: tuple[PlaceRegion, ...]
    intended_region: int
    plan: PlacePlan | None
    place_selected: IntArray
    place_belief: FloatArray

    def grasp_log(self) -> TrialLog:
        """The trial's log up to the place stage: the grasp trial's, as ``run_spatial_trial``
        would have logged it."""
        return truncated(self.trial, self.place_start)


def truncated(log: TrialLog, n: int) -> TrialLog:
    """``log``'s first ``n`` steps and the events before the n-th step."""
    if n >= len(log):
        return log
    t_end = float(log.time_s[n])
    fields: dict[str, Any] = {name: getattr(log, name)[:n] for name in PER_STEP if len(getattr(log, name))}
    fields["events"] = tuple(e for e in log.events if e.time_s < t_end - 1e-9)
    return dataclasses.replace(log, **fields)


class GlobalPhase:
    """An intent estimator whose phase on each trajectory is its waypoint nearest the predicted
    position over the whole trajectory, not only near the last phase: a user carrying an object
    heads for the region by a path of their own (low and straight, where the trajectory rises to
    clear the clutter), and the windowed search of the reach would stay at a nearer point of the
    rise (a local minimum of the distance) and never reach the place. Wraps the assistant's."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        bank = inner.bank
        self._positions = bank.positions
        self._invalid = ~bank.valid
        self._dt = bank.dt_s

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def update_checked(self, pose: FloatArray, user_velocity: FloatArray) -> Any:
        ahead = pose[:3] + user_velocity * self._dt
        d2 = np.sum((self._positions - ahead) ** 2, axis=-1)
        d2[self._invalid] = np.inf
        self._inner.phase = np.argmin(d2, axis=1)
        return self._inner.update_checked(pose, user_velocity)


def place_assistant(plan: PlacePlan, mode: Mode, **options: Any) -> SpatialAssistant:
    """The carry's ``SpatialAssistant`` in ``mode`` on ``plan``'s bank, its intent estimator's
    phase searched over the whole trajectory (``GlobalPhase``)."""
    assistant = SpatialAssistant(plan.bank, mode, gains=plan.gains, **options)
    if assistant.estimator is not None:
        assistant.estimator = GlobalPhase(assistant.estimator)  # type: ignore[assignment]
    return assistant


class SetDown:
    """What follows the release, written once for the trials and the tasks: the hand still and the
    fingers open for ``RELEASE_S``, up ``RETREAT_M`` at the lift speed, then still for ``OBSERVE_S``
    (``phase``: release, retreat, settle)."""

    def __init__(self) -> None:
        self.phase = "release"
        self.elapsed_s = 0.0
        self.release_z = math.nan

    def step(self, targets: FloatArray, tcp_z: float, dt_s: float, open_aperture_m: float) -> bool:
        """Set the (8,) ``targets`` in place for one control step with the TCP at height ``tcp_z``
        (m); False once the settle is over."""
        targets[:3] = 0.0
        targets[7] = open_aperture_m
        self.elapsed_s += dt_s
        if self.phase == "release" and self.elapsed_s >= RELEASE_S:
            self.release_z = tcp_z
            self._enter("retreat")
        if self.phase == "retreat":
            if tcp_z < self.release_z + RETREAT_M:
                targets[2] = LIFT_SPEED_M_S
            else:
                self._enter("settle")
        return not (self.phase == "settle" and self.elapsed_s >= OBSERVE_S)

    def _enter(self, phase: str) -> None:
        self.phase, self.elapsed_s = phase, 0.0


class _PlaceStage:
    """The place stage on the grasp stepper's data and recorder."""

    def __init__(
        self, trial: SpatialTrialStepper, mode: Mode, regions: tuple[PlaceRegion, ...], **options: Any
    ):
        self.trial, self.data, self.rec = trial, trial.data, trial.rec
        scene: SpatialScene = trial.setup.scene  # type: ignore[assignment]  # a spatial setup's
        self.scene = scene
        grip = scene.gripper
        self.tcp0 = grip.tcp_pose(self.data)
        self.grip_aperture = float(trial.ctrl[7])
        self.open_aperture = float(scene.hand.aperture_range_m[1])
        self.plan = plan_place(
            scene,
            self.data,
            regions,
            trial.setup.target_object,
            tcp_pose=self.tcp0,
            grip_aperture_m=scene.hand.clip_aperture(self.grip_aperture),
            dt_s=trial.dt,
        )
        self.assistant = place_assistant(self.plan, mode, **options)
        self.assistant.reset(self.tcp0, self.grip_aperture)
        self.set_down: SetDown | None = None  # from the release on
        self.selected: list[int] = []
        self.belief: list[FloatArray] = []
        self.start_t = trial.ticks * trial.dt

    def choose_region(self, seed: int) -> int:
        """The region the operator means, drawn with ``seed`` from those planned (for an arm, those
        it can take the object to: a person places where the robot reaches); -1 if none."""
        planned = sorted({self.plan.region_of(k) for k in range(len(self.plan.bank))})
        if not planned:
            return -1
        return planned[int(np.random.default_rng([seed, 8]).integers(len(planned)))]

    def goal(self, region: int) -> FloatArray:
        """The place pose (7,) of ``region`` (the plan's for a planned one, else its centre's)."""
        for k in range(len(self.plan.bank)):
            if self.plan.region_of(k) == region:
                return self.plan.bank.grasps[k].pose
        return np.concatenate([self.plan.regions[region].centre_m, [self.tcp0[2]], self.tcp0[3:]])

    def tick(self, keys: SpatialKeyInput, velocity: FloatArray | None) -> bool:
        """One control step of the place stage; False once it is over."""
        trial, rec, data = self.trial, self.rec, self.data
        t = trial.ticks * trial.dt
        grip = self.scene.gripper
        tcp, aperture = grip.tcp_pose(data), grip.aperture(data)
        ctrl = trial.ctrl.copy()
        user = np.zeros(3)
        key = 5
        if self.phase == "carry":
            key = keys.code
            user = keys.velocity if velocity is None else np.asarray(velocity, dtype=np.float64)
            command, info = self.assistant.step(
                tcp, SpatialUserInput(user, keys.turn_rad_s, keys.close, keys.open)
            )
            rec.assist_events(t, tuple(e for e in info.events if e == "switch"), self._sel(), info.selected)
            ctrl = command.targets
            ctrl[7] = self.grip_aperture  # the grip holds until the release
            self.selected.append(info.selected)
            self.belief.append(np.asarray(info.belief, float).copy())
            if command.closing:
                rec.event(t, "set_down", f"after {t - self.start_t:.2f} s of carry")
                self.set_down = SetDown()
                ctrl[:3] = 0.0
                ctrl[7] = self.open_aperture
        else:
            assert self.set_down is not None
            self.selected.append(self._sel())
            self.belief.append(self.belief[-1] if self.belief else np.zeros(len(self.plan.bank)))
            if not self.set_down.step(ctrl, float(tcp[2]), trial.dt, self.open_aperture):
                return False
        rec.step_info(rec.selected[-1], 0.0, rec.costs[-1], rec.belief[-1])
        rec.step(t, data.qpos, tcp, aperture, key, user, ctrl, self.scene.object_poses(data))
        rec.mode.append(trial.assistant.mode.value)
        rec.phase.append(self.phase)
        trial.ctrl, trial.user = ctrl, user
        trial.ticks += 1
        return True

    @property
    def phase(self) -> str:
        """carry, or the set-down's phase (release, retreat, settle)."""
        return "carry" if self.set_down is None else self.set_down.phase

    def _sel(self) -> int:
        return self.selected[-1] if self.selected else -1


def run_pick_place_trial(
    setup: SpatialTrialSetup,
    mode: Mode | str,
    operator: SpatialOperator,
    *,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    place_timeout_s: float = PLACE_TIMEOUT_S,
    intended_region: int | None = None,
    **assistant_options: Any,
) -> PickPlaceLog:
    """One pick-and-place trial on ``setup``: the grasp as ``run_spatial_trial``, then (if it
    held) the carry to ``intended_region`` (default drawn with the setup's seed from the
    regions planned, ``_PlaceStage.choose_region``) and the release. ``assistant_options`` go to
    both stages' assistants."""
    mode = Mode.parse(mode)
    if not isinstance(setup, SpatialTrialSetup):
        raise InvalidTypeError(f"setup must be a SpatialTrialSetup; got {type(setup).__name__}")
    for name, value in (("timeout_s", timeout_s), ("place_timeout_s", place_timeout_s)):
        if not (math.isfinite(value) and 0.0 < value <= 600.0):
            raise InvalidArgumentError(f"{name} must be in (0, 600] s; got {value}")
    scene: SpatialScene = setup.scene  # type: ignore[assignment]  # a SpatialTrialSetup's
    regions = place_regions(scene, setup.seed)
    if intended_region is not None and not 0 <= intended_region < len(regions):
        raise InvalidArgumentError(f"intended_region must be in 0..{len(regions) - 1}; got {intended_region}")
    trial = grasp_stage(setup, mode, operator, timeout_s=timeout_s, **assistant_options)
    data, grip = trial.data, scene.gripper

    def observe(i: int) -> SpatialKeyInput:
        return operator.act(SpatialObservation(i * trial.dt, grip.tcp_pose(data), grip.aperture(data)))

    place_start = len(trial.rec.time)
    stage: _PlaceStage | None = None
    if trial.verdict is Verdict.SUCCESS:
        stage = _PlaceStage(trial, mode, regions, **assistant_options)
        if intended_region is None:
            intended_region = stage.choose_region(setup.seed)
        if intended_region < 0:  # an arm that can take the object to no region: over here
            trial.rec.event(place_start * trial.dt, "misplaced", "no region within the arm's reach")
            log = _with_regions(trial.trial_log(mode, operator.name, timeout_s), regions, -1)
            return PickPlaceLog(
                log, place_start, regions, -1, stage.plan, np.zeros(0, np.int64), np.zeros((0, 0))
            )
        operator.reset(stage.goal(intended_region))
        trial.rec.event(place_start * trial.dt, "carry", f"to region {intended_region}")
        limit = math.ceil(place_timeout_s / trial.dt)
        tail = math.ceil((RELEASE_S + 2.0 * RETREAT_M / LIFT_SPEED_M_S + OBSERVE_S) / trial.dt) + 1
        for j in range(limit + tail):
            keys = SpatialKeyInput()
            if stage.phase == "carry":
                if j >= limit:
                    trial.rec.event(
                        trial.ticks * trial.dt, "timeout", f"no release within {place_timeout_s:.0f} s"
                    )
                    break
                keys = observe(trial.ticks)
            if not stage.tick(keys, getattr(operator, "velocity", None)):
                break
            trial.step_physics(trial.n_sub)
            check_health(trial.model, data)
        _judge_place(trial, stage, regions, intended_region)
    log = _with_regions(trial.trial_log(mode, operator.name, timeout_s), regions, intended_region)
    if stage is None:
        return PickPlaceLog(log, place_start, regions, -1, None, np.zeros(0, np.int64), np.zeros((0, 0)))
    assert intended_region is not None  # chosen when the place stage began
    r = len(stage.plan.bank)
    belief = np.array(stage.belief, float).reshape(len(stage.belief), r)
    return PickPlaceLog(
        log, place_start, regions, intended_region, stage.plan, np.array(stage.selected, np.int64), belief
    )


def _with_regions(log: TrialLog, regions: tuple[PlaceRegion, ...], intended: int | None) -> TrialLog:
    """``log`` with the regions and the intended one recorded (drawn in its video)."""
    table = np.array([[*r.centre_m, r.half_size_m] for r in regions], dtype=np.float64).reshape(-1, 3)
    return dataclasses.replace(log, place_regions=table, intended_region=-1 if intended is None else intended)


def _judge_place(
    trial: SpatialTrialStepper, stage: _PlaceStage, regions: tuple[PlaceRegion, ...], intended: int
) -> None:
    obj = trial.setup.scene.objects[trial.setup.target_object]
    xy = trial.data.xpos[obj.body_id, :2]
    t = trial.ticks * trial.dt
    if stage.phase == "carry":
        return  # never released (a timeout, recorded)
    where = placed_on(regions, xy)
    speed = float(np.linalg.norm(_body_velocity(trial, obj.body_id)))
    off_mm = regions[intended].distance_m(xy) * 1e3
    detail = f"object at ({xy[0]:.3f}, {xy[1]:.3f}) m, {off_mm:.1f} mm from region {intended}'s centre"
    if where == intended and speed < REST_SPEED_M_S:
        trial.rec.event(t, "placed", detail)
    else:
        elsewhere = f"in region {where}" if where >= 0 else "outside every region"
        why = "moving" if speed >= REST_SPEED_M_S else elsewhere
        trial.rec.event(t, "misplaced", f"{why}: {detail}")


def _body_velocity(trial: SpatialTrialStepper, body: int) -> FloatArray:
    out = np.zeros(6)
    mujoco.mj_objectVelocity(trial.model, trial.data, mujoco.mjtObj.mjOBJ_BODY, body, out, 0)
    return out[3:]


@dataclass(frozen=True)
class PickPlaceMetrics:
    """A pick-and-place trial's numbers: ``grasp`` (the strict metrics of its grasp stage);
    ``released`` (the carry ended in a release), ``place_success`` (at rest inside the intended
    region), ``place_region`` (the region the object rests in, -1 none), ``place_error_mm``
    (the object's centre to the intended region's centre, horizontally, NaN if never released),
    ``place_time_s`` (carry start to release; the place timeout if never released, NaN if the
    grasp failed), ``total_time_s`` (first input to the release, NaN if never released),
    ``place_key_presses`` and ``place_switches`` (during the carry), ``success`` (grasp success
    and place success)."""

    grasp: StrictMetrics
    released: bool
    place_success: bool
    place_region: int
    place_error_mm: float
    place_time_s: float
    total_time_s: float
    place_key_presses: int
    place_switches: int

    @property
    def success(self) -> bool:
        return self.grasp.grasp_success and self.place_success

    def as_dict(self) -> dict[str, object]:
        d = self.grasp.as_dict()
        d.update({k: getattr(self, k) for k in (
            "released", "place_success", "place_region", "place_error_mm", "place_time_s", "total_time_s",
            "place_key_presses", "place_switches",
        )})  # fmt: skip
        d["success"] = self.success
        return d


def pick_place_metrics(log: PickPlaceLog, place_timeout_s: float = PLACE_TIMEOUT_S) -> PickPlaceMetrics:
    """The numbers of ``log`` (see ``PickPlaceMetrics``)."""
    if not isinstance(log, PickPlaceLog):
        raise InvalidTypeError(f"log must be a PickPlaceLog; got {type(log).__name__}")
    grasp = strict_metrics(log.grasp_log())
    trial = log.trial
    start_t = float(trial.time_s[log.place_start]) if log.place_start < len(trial) else math.nan
    # "set_down", not "release": the assistant's own "release" (its weight back to 0) is another event
    release = [e for e in trial.events_of("set_down") if e.time_s >= start_t - 1e-9] if log.plan else []
    placed = trial.events_of("placed")
    obj = trial.target_object
    final_xy = trial.object_pose[-1, obj, :2] if len(trial) else np.zeros(2)
    released = bool(release) and log.intended_region >= 0
    if log.plan is None:
        place_time = math.nan
    else:
        place_time = release[0].time_s - start_t if released else place_timeout_s
    keys = trial.key[log.place_start :]
    presses = int(np.sum((keys != STOP) & (keys != np.r_[STOP, keys[:-1]])))
    first_input = float(trial.time_s[int(np.argmax(trial.key != STOP))]) if np.any(trial.key != STOP) else 0.0
    return PickPlaceMetrics(
        grasp=grasp,
        released=released,
        place_success=bool(placed),
        place_region=placed_on(log.regions, final_xy) if released else -1,
        place_error_mm=log.regions[log.intended_region].distance_m(final_xy) * 1e3 if released else math.nan,
        place_time_s=float(place_time),
        total_time_s=float(release[0].time_s - first_input) if released else math.nan,
        place_key_presses=presses,
        place_switches=sum(1 for e in trial.events if e.kind == "switch" and e.time_s >= start_t),
    )
