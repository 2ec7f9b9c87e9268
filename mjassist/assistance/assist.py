"""The assistant: from the user's input and the gripper's pose, the gripper's actuator commands.

One interface for every arbitration mode:

- ``manual``: pass-through; the user also turns the hand and opens or closes the fingers.
- ``paper``: the paper's selection rule as written, then the LTV-LQR filter.
- ``greedy``: the corrected greedy selection, then the LTV-LQR filter.
- ``bayes``: a belief over candidates on the corrected cost; belief-weighted feedback.
- ``blend``: Dragan and Srinivasa's predict-then-blend: act (blend toward the top candidate's
  trajectory) only when it leads the runner-up by a margin, otherwise pass the input through.

The filter adds the selected trajectory's LQR feedback -K(tau) (x - x_g) to the user's velocity,
scaled by the assistance weight: ``pull`` times a Gaussian basin in the distance to that
trajectory, exactly 0 beyond three basin widths, so a user who leaves is let go and another
candidate can take over (the paper's recovery). The system sets theta (rate-limited) and the
aperture from the selected trajectory, and closes once the grasp pose is reached within
tolerance, theta is aligned and the user has released the keys: the feedback then homes the
hand onto the grasp (for at most ``settle_s``) and the fingers close within ``close_precision_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjassist.assistance.intent import (
    IDLE_SPEED_M_S,
    IntentEstimator,
    IntentMode,
    check_options,
    checked_pose,
    checked_velocity,
)
from mjassist.assistance.lqr import PAPER_SCHEDULE, CostSchedule, GainTable, solve_gains
from mjassist.assistance.trajectory import TrajectoryBank
from mjassist.checks import brief as _brief
from mjassist.checks import real as _real
from mjassist.errors import InvalidArgumentError, InvalidTypeError, NumericalError
from mjassist.grasping.grasps import MAX_APERTURE_M, MIN_APERTURE_M

FloatArray = NDArray[np.float64]

MAX_SPEED_M_S = 0.5  # the vx, vz servos' range
BASIN_CUTOFF = 3.0  # basin widths beyond which the weight is exactly 0
HOME_GAIN_PER_S = 8.0  # homing onto the grasp once the keys are released: 5 mm -> 1.5 mm in 0.15 s
MAX_PULL = 100.0  # beyond this the feedback saturates the servos anyway (K ~ 1-1.6 1/s)
INTENT_OPTIONS = ("cost", "beta", "cap", "idle_relax", "hysteresis")


def _flag(name: str, value: object) -> bool:
    if value is True or value is False:
        return value
    if not isinstance(value, np.bool_):
        raise InvalidTypeError(f"{name} must be a bool; got {_brief(value)} of type {type(value).__name__}")
    return bool(value)


class Mode(StrEnum):
    MANUAL = "manual"
    PAPER = "paper"
    GREEDY = "greedy"
    BAYES = "bayes"
    BLEND = "blend"

    @classmethod
    def parse(cls, value: object) -> Mode:
        """``value`` as a Mode; an unknown one raises InvalidArgumentError listing the valid."""
        try:
            return cls(value)  # type: ignore[arg-type]  # any value: a bad one is the error below
        except ValueError:
            raise InvalidArgumentError(
                f"unknown mode {_brief(value)}; choose one of {[m.value for m in cls]}"
            ) from None


_INTENT = {Mode.PAPER: IntentMode.PAPER, Mode.GREEDY: IntentMode.GREEDY, Mode.BAYES: IntentMode.BAYES}
_INTENT[Mode.BLEND] = IntentMode.GREEDY


@dataclass(frozen=True)
class UserInput:
    """What the user commands: ``velocity`` (2,) m/s in world (x, z); in manual mode also a
    turn rate ``rotate_rad_s`` and ``close`` / ``open`` of the fingers."""

    velocity: FloatArray
    rotate_rad_s: float = 0.0
    close: bool = False
    open: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", checked_velocity(self.velocity))
        object.__setattr__(self, "rotate_rad_s", _real("rotate_rad_s", self.rotate_rad_s, lo=-math.inf))
        object.__setattr__(self, "close", _flag("close", self.close))
        object.__setattr__(self, "open", _flag("open", self.open))

    @classmethod
    def coerce(cls, value: UserInput | ArrayLike) -> UserInput:
        """``value`` as a checked UserInput; a bare (2,) array is a velocity."""
        if isinstance(value, UserInput):  # checked again: its velocity array may have changed since
            return cls(value.velocity, value.rotate_rad_s, value.close, value.open)
        return cls(value)  # type: ignore[arg-type]  # checked in __post_init__


@dataclass(frozen=True)
class Command:
    """Actuator targets: ``velocity`` (2,) m/s for vx, vz; ``theta_rad`` and ``aperture_m`` for
    the position servos; ``closing`` once the fingers were told to close. All finite."""

    velocity: FloatArray
    theta_rad: float
    aperture_m: float
    closing: bool

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", checked_velocity(self.velocity, "velocity"))
        _real("theta_rad", self.theta_rad, lo=-math.inf)
        _real("aperture_m", self.aperture_m, lo=-math.inf)
        _flag("closing", self.closing)

    @property
    def ctrl(self) -> FloatArray:
        """(4,) MjData.ctrl values for the actuators (vx, vz, theta, aperture)."""
        return np.array([self.velocity[0], self.velocity[1], self.theta_rad, self.aperture_m])


@dataclass(frozen=True)
class StepInfo:
    """What the assistant did this step: ``selected`` candidate (-1 none), ``costs``/``belief``/
    ``phase`` per candidate (m,), ``weight`` the assistance weight applied, ``events``
    (``switch``, ``engage``, ``release``, ``close``, ``no_candidates``)."""

    mode: Mode
    selected: int
    costs: FloatArray
    belief: FloatArray
    phase: NDArray[np.int64]
    weight: float
    events: tuple[str, ...]


class Assistant:
    """Stateful shared controller over one trajectory bank; ``reset`` before each reach."""

    def __init__(
        self,
        bank: TrajectoryBank,
        mode: Mode | str = Mode.GREEDY,
        *,
        gains: GainTable | None = None,
        schedule: CostSchedule = PAPER_SCHEDULE,
        pull: float = 1.0,
        basin_m: float = 0.03,
        theta_rate_rad_s: float = 2.0,
        close_tolerance_m: float = 0.005,
        close_precision_m: float = 0.0015,
        settle_s: float = 0.3,
        close_tolerance_rad: float = np.deg2rad(5.0),
        blend_margin: float = 0.3,
        **intent_options: Any,
    ) -> None:
        self.mode = Mode.parse(mode)
        if not isinstance(bank, TrajectoryBank):
            raise InvalidTypeError(f"bank must be a TrajectoryBank; got {type(bank).__name__}")
        if not isinstance(schedule, CostSchedule):
            raise InvalidTypeError(f"schedule must be a CostSchedule; got {type(schedule).__name__}")
        if gains is not None:
            if not isinstance(gains, GainTable):
                raise InvalidTypeError(f"gains must be a GainTable or None; got {type(gains).__name__}")
            if not math.isclose(gains.dt_s, bank.dt_s):
                raise InvalidArgumentError(
                    f"gains are for a {gains.dt_s} s control step but the bank's is {bank.dt_s} s"
                )
        unknown = sorted(set(intent_options) - set(INTENT_OPTIONS))
        if unknown:
            raise InvalidTypeError(
                f"unknown Assistant option(s) {unknown}; choose from {list(INTENT_OPTIONS)}"
            )
        check_options(**intent_options)
        pull = _real("pull", pull, lo=0.0, hi=MAX_PULL)
        blend_margin = _real("blend_margin", blend_margin, lo=0.0)
        basin_m = _real("basin_m", basin_m, lo=0.0, lo_open=True)
        theta_rate_rad_s = _real("theta_rate_rad_s", theta_rate_rad_s, lo=0.0, lo_open=True)
        close_tolerance_m = _real("close_tolerance_m", close_tolerance_m, lo=0.0, lo_open=True)
        close_precision_m = _real("close_precision_m", close_precision_m, lo=0.0, lo_open=True)
        settle_s = _real("settle_s", settle_s, lo=0.0, lo_open=True)
        close_tolerance_rad = _real("close_tolerance_rad", close_tolerance_rad, lo=0.0, lo_open=True)
        self.bank, self.dt_s = bank, bank.dt_s
        self.gains = gains if gains is not None else solve_gains(schedule, bank.dt_s, bank.states.shape[1])
        self.pull, self.basin_m, self.theta_rate = pull, basin_m, theta_rate_rad_s
        self.close_precision_m, self.settle_s = close_precision_m, settle_s
        self.close_tol_m, self.close_tol_rad, self.blend_margin = (
            close_tolerance_m,
            close_tolerance_rad,
            blend_margin,
        )
        self.fallback = len(bank) == 0 and self.mode is not Mode.MANUAL
        self._grasp_xz = np.array([g.pose[:2] for g in bank.grasps]).reshape(-1, 2)
        self._rows = np.arange(len(bank))
        self.estimator = (
            IntentEstimator(bank, _INTENT[self.mode], **intent_options)
            if self.mode is not Mode.MANUAL and not self.fallback
            else None
        )
        self.reset(np.zeros(3), MAX_APERTURE_M)

    def reset(self, pose: ArrayLike, aperture_m: float) -> None:
        """Start a reach from gripper ``pose`` (3,) (finite, |x|, |z| <= ``MAX_ABS_POSITION_M``)
        with the fingers at ``aperture_m`` (finite; clipped to the actuator's range)."""
        pose = checked_pose(pose)
        _real("aperture_m", aperture_m, lo=-math.inf)
        self._theta = float(pose[2])
        self._aperture = float(np.clip(aperture_m, MIN_APERTURE_M, MAX_APERTURE_M))
        self._closing = False
        self._settling = 0
        self._weight = 0.0
        self._selected = -1
        self._first = True
        if self.estimator is not None:
            self.estimator.reset(pose)

    def step(self, pose: ArrayLike, user: UserInput | ArrayLike) -> tuple[Command, StepInfo]:
        """One control step from the gripper's ``pose`` (3,) and the user's input (a UserInput or
        a (2,) velocity, m/s). Bad input raises InvalidArgumentError / InvalidTypeError and leaves
        the assistant as it was; a non-finite command (a numerical failure) raises NumericalError."""
        pose = checked_pose(pose)
        user = UserInput.coerce(user)
        events: list[str] = []
        if self._first and self.fallback:
            events.append("no_candidates")
        self._first = False
        if self.estimator is None:
            return self._manual(user, events)
        est = self.estimator.update(pose, user.velocity)
        sel = est.selected
        resting = self._resting_on(pose, est.steps_to_go, user)
        if resting >= 0 and resting != sel and not self._closing:
            # The user stopped on another candidate's grasp: the strongest evidence there is
            # (a belief with hysteresis would otherwise hold on to a near neighbour).
            self.estimator.select(resting)
            sel = resting
        if sel != self._selected and self._selected >= 0:
            events.append("switch")
        # The phase waypoint is where the user's input leads within one step, so the deviation to
        # correct is the predicted one (the x_hat of the selection cost), not the current one.
        velocity = user.velocity
        if self.mode is Mode.BAYES:
            w = self.pull * est.belief * self._basin(est.distance_m)
            gain = self.gains.k_pos[np.minimum(est.steps_to_go, len(self.gains) - 1)]
            weight = float(w.sum())
            pull = (w * gain) @ est.offset
            velocity = velocity - np.array([pull.real, pull.imag])
        else:  # only the selected candidate acts: scalars, not the whole bank
            phase = int(est.phase[sel])
            e = est.offset[sel]
            feedback = -float(self.gains.gain(int(est.steps_to_go[sel]))) * np.array([e.real, e.imag])
            d = float(est.distance_m[sel]) / self.basin_m
            basin = math.exp(-0.5 * d * d) if d < BASIN_CUTOFF else 0.0
            if self.mode is Mode.BLEND:
                alpha = min(1.0, self.pull * _lead(est.costs)) * basin
                alpha = alpha if _lead(est.costs) >= self.blend_margin else 0.0
                robot = self.bank.velocities[sel, phase] + feedback
                velocity = (1.0 - alpha) * velocity + alpha * robot
                weight = alpha
            else:
                weight = self.pull * basin
                velocity = velocity + weight * feedback
        if weight > 0.0 and self._weight == 0.0:
            events.append("engage")
        elif weight == 0.0 and self._weight > 0.0:
            events.append("release")
        self._weight, self._selected = weight, sel
        if weight > 0.0 and not self._closing:
            self._turn_toward(float(self.bank.states[sel, est.phase[sel], 2]))
            self._aperture = float(self.bank.apertures[sel, est.phase[sel]])
        if not self._closing and self._at_grasp(pose, sel, est.steps_to_go[sel], user):
            # Keys released at the grasp: the feedback homes the hand onto the grasp pose for up
            # to ``settle_s``, and the fingers close once it is within ``close_precision_m``.
            self._settling += 1
            offset = pose[:2] - self.bank.grasps[sel].pose[:2]
            d = float(np.hypot(*offset))
            if d <= self.close_precision_m or self._settling * self.dt_s >= self.settle_s or self.pull == 0.0:
                self._closing = True
                events.append("close")
            else:  # the trajectory's own gain (~1 /s) would take a second for the last millimetres
                velocity = -min(self.pull, 1.0) * HOME_GAIN_PER_S * offset
        else:
            self._settling = 0
        if self._closing:
            velocity = user.velocity  # closed: the hand is the user's again (to lift)
        info = StepInfo(self.mode, sel, est.costs, est.belief, est.phase, weight, tuple(events))
        return self._command(velocity), info

    def _basin(self, distance_m: FloatArray | float) -> FloatArray:
        """Gaussian basin weight in [0, 1], exactly 0 beyond ``BASIN_CUTOFF`` widths."""
        d = np.asarray(distance_m) / self.basin_m
        return np.where(d < BASIN_CUTOFF, np.exp(-0.5 * d * d), 0.0)

    def _resting_on(self, pose: FloatArray, steps_to_go: NDArray[np.int64], user: UserInput) -> int:
        """The candidate whose grasp the idle hand rests on (nearest within tolerance), or -1."""
        if np.hypot(*user.velocity) >= IDLE_SPEED_M_S:
            return -1
        d = np.hypot(*(self._grasp_xz - pose[:2]).T)
        d[steps_to_go > 1] = np.inf
        k = int(np.argmin(d))
        return k if d[k] <= self.close_tol_m else -1

    def _at_grasp(self, pose: FloatArray, sel: int, steps_to_go: int, user: UserInput) -> bool:
        """At the end of the selected trajectory, within tolerance, theta aligned, keys released."""
        if sel < 0 or steps_to_go > 1 or np.hypot(*user.velocity) >= IDLE_SPEED_M_S:
            return False
        grasp = self.bank.grasps[sel].pose
        near = float(np.hypot(*(pose[:2] - grasp[:2]))) <= self.close_tol_m
        aligned = abs(float(np.angle(np.exp(1j * (pose[2] - grasp[2]))))) <= self.close_tol_rad
        return near and aligned and abs(float(np.angle(np.exp(1j * (self._theta - grasp[2]))))) <= 1e-6

    def _turn_toward(self, theta_ref: float) -> None:
        step = math.remainder(theta_ref - self._theta, 2.0 * math.pi)  # wrapped to [-pi, pi]
        limit = self.theta_rate * self.dt_s
        self._theta = min(math.pi, max(-math.pi, self._theta + min(limit, max(-limit, step))))

    def _manual(self, user: UserInput, events: list[str]) -> tuple[Command, StepInfo]:
        self._theta = float(np.clip(self._theta + user.rotate_rad_s * self.dt_s, -np.pi, np.pi))
        if user.close and not self._closing:
            self._closing = True
            events.append("close")
        elif user.open:
            self._closing = False
        m = len(self.bank)
        empty = np.zeros(m)
        info = StepInfo(Mode.MANUAL, -1, empty, empty, np.zeros(m, np.int64), 0.0, tuple(events))
        return self._command(user.velocity), info

    def _command(self, velocity: FloatArray) -> Command:
        aperture = MIN_APERTURE_M if self._closing else self._aperture
        v = np.minimum(np.maximum(velocity, -MAX_SPEED_M_S), MAX_SPEED_M_S)
        if not (math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(self._theta)):
            raise NumericalError(
                f"the assistant computed a non-finite command: velocity {v}, theta {self._theta}"
            )
        return Command(v, self._theta, aperture, self._closing)


def _lead(costs: FloatArray) -> float:
    """How far the cheapest candidate leads the runner-up: 1 - c1 / c2 in [0, 1]."""
    if len(costs) < 2:
        return 1.0
    c1, c2 = np.partition(costs, 1)[:2]
    return float(1.0 - c1 / c2) if c2 > 0 else 0.0
