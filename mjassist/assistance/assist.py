"""The assistant: from the user's input and the gripper's pose, the gripper's actuator commands.

Modes (``Mode``): ``manual``, ``paper``, ``greedy``, ``bayes``, ``blend``, each one ``Arbitration``
class (``arbitration``). Each step the assistant checks the input, updates the intent estimate the
mode reads and lets its arbitration choose the velocity and the assistance weight. What the
assisted modes share stays here: while it assists, the system sets theta (rate-limited) and the
aperture from the selected trajectory; on its approach leg the approach guide (``guide``) keeps
the hand on the approach axis and stops it at the grasp; it closes once the grasp pose is reached
within tolerance, theta is aligned and the user has released the keys (or presses on along the
approach): the feedback then homes the hand onto the grasp (for at most ``settle_s``) and the
fingers close within ``close_precision_m``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray, IntArray
from mjassist.assistance.arbitration import (
    ARBITRATIONS,
    BASIN_CUTOFF,
    MAX_PULL,
    Arbitration,
    ArbitrationSetup,
    ManualArbitration,
    Mode,
    checked_arbitration,
)
from mjassist.assistance.clearance import ClearanceGuard
from mjassist.assistance.command import Command, StepInfo, UserInput
from mjassist.assistance.guide import GUIDE_RADIUS_M, ApproachGuide
from mjassist.assistance.intent import (
    IntentEstimate,
    IntentEstimator,
    check_options,
    checked_pose,
    checked_velocity,
    idle_input,
)
from mjassist.assistance.lqr import PAPER_SCHEDULE, CostSchedule, GainTable, solve_gains
from mjassist.assistance.trajectory import TrajectoryBank
from mjassist.checks import flag as _flag
from mjassist.checks import real as _real
from mjassist.errors import InvalidArgumentError, InvalidTypeError, NumericalError
from mjassist.geometry import se2
from mjassist.geometry.space import SE2

MAX_SPEED_M_S = 0.5  # the vx, vz servos' range
# Every mode's top speed of the hand: the keypad's. Time gained by assistance then comes from
# understanding the user (straighter paths, no waiting), never from a faster hand.
TOP_SPEED_M_S = 0.1
PUSH_COS = math.cos(math.pi / 4) - 1e-12  # a keypad diagonal on a straight approach still confirms
HOME_GAIN_PER_S = 8.0  # homing onto the grasp once the keys are released: 5 mm -> 1.5 mm in 0.15 s
INTENT_OPTIONS = ("cost", "beta", "cap", "idle_relax", "hysteresis", "hindsight_beta_per_m")


def check_assistant_inputs(
    owner: str, bank_dt_s: float, schedule: object, gains: object, intent_options: dict[str, Any]
) -> None:
    """What both worlds' assistants check alike (``owner`` names the class): ``schedule`` a
    CostSchedule, ``gains`` None or a GainTable for the bank's control step ``bank_dt_s``,
    ``intent_options`` among ``INTENT_OPTIONS`` and valid (``intent.check_options``)."""
    if not isinstance(schedule, CostSchedule):
        raise InvalidTypeError(f"schedule must be a CostSchedule; got {type(schedule).__name__}")
    if gains is not None:
        if not isinstance(gains, GainTable):
            raise InvalidTypeError(f"gains must be a GainTable or None; got {type(gains).__name__}")
        if not math.isclose(gains.dt_s, bank_dt_s):
            raise InvalidArgumentError(
                f"gains are for a {gains.dt_s} s control step but the bank's is {bank_dt_s} s"
            )
    unknown = sorted(set(intent_options) - set(INTENT_OPTIONS))
    if unknown:
        raise InvalidTypeError(f"unknown {owner} option(s) {unknown}; choose from {list(INTENT_OPTIONS)}")
    check_options(**intent_options)


class Assistant:
    """Stateful shared controller over one trajectory bank; ``reset`` before each reach.

    ``mode`` labels the steps (``StepInfo.mode``) and picks the arbitration registered for it in
    ``ARBITRATIONS``; ``arbitration`` (an ``Arbitration`` subclass) replaces that class, to try a
    new rule under an existing label. With no candidates an assisted mode falls back to manual."""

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
        top_speed_m_s: float = TOP_SPEED_M_S,
        home: bool = True,
        guide: bool = True,
        guide_radius_m: float = GUIDE_RADIUS_M,
        arbitration: type[Arbitration] | None = None,
        clearance: ClearanceGuard | None = None,
        **intent_options: Any,
    ) -> None:
        self.mode = Mode.parse(mode)
        if clearance is not None and not isinstance(clearance, ClearanceGuard):
            raise InvalidTypeError(
                f"clearance must be a ClearanceGuard or None; got {type(clearance).__name__}"
            )
        self.clearance = clearance
        if not isinstance(bank, TrajectoryBank):
            raise InvalidTypeError(f"bank must be a TrajectoryBank; got {type(bank).__name__}")
        check_assistant_inputs("Assistant", bank.dt_s, schedule, gains, intent_options)
        pull = _real("pull", pull, lo=0.0, hi=MAX_PULL)
        blend_margin = _real("blend_margin", blend_margin, lo=0.0)
        basin_m = _real("basin_m", basin_m, lo=0.0, lo_open=True)
        theta_rate_rad_s = _real("theta_rate_rad_s", theta_rate_rad_s, lo=0.0, lo_open=True)
        close_tolerance_m = _real("close_tolerance_m", close_tolerance_m, lo=0.0, lo_open=True)
        close_precision_m = _real("close_precision_m", close_precision_m, lo=0.0, lo_open=True)
        settle_s = _real("settle_s", settle_s, lo=0.0, lo_open=True)
        close_tolerance_rad = _real("close_tolerance_rad", close_tolerance_rad, lo=0.0, lo_open=True)
        self.top_speed = _real("top_speed_m_s", top_speed_m_s, lo=0.0, hi=MAX_SPEED_M_S, lo_open=True)
        self.home = _flag("home", home)
        self.guide = _flag("guide", guide)
        # Every candidate's grasp and approach axis: the guide's corridors, the resting and the
        # pressing-on checks read them.
        self.approach = ApproachGuide.from_bank(bank, radius_m=guide_radius_m)
        self._line_goes_on = self.approach.line_goes_on()
        rule = ARBITRATIONS[self.mode] if arbitration is None else checked_arbitration(arbitration)
        self.bank, self.dt_s = bank, bank.dt_s
        self.gains = gains if gains is not None else solve_gains(schedule, bank.dt_s, bank.states.shape[1])
        self.pull, self.basin_m, self.theta_rate = pull, basin_m, theta_rate_rad_s
        self.close_precision_m, self.settle_s = close_precision_m, settle_s
        self.close_tol_m, self.close_tol_rad = close_tolerance_m, close_tolerance_rad
        self.blend_margin = blend_margin
        self.fallback = len(bank) == 0 and rule.intent is not None
        if self.fallback:
            rule = ManualArbitration
        self.arbitration = rule(ArbitrationSetup(bank, self.gains, pull, basin_m, blend_margin))
        self.estimator = (
            IntentEstimator(bank, rule.intent, **intent_options) if rule.intent is not None else None
        )
        self._theta_ref, self._apertures = SE2.angle(bank.states), bank.apertures  # (m, T) each
        self.hand = bank.hand
        self.reset(np.zeros(3), self.hand.max_aperture_m)

    def reset(self, pose: ArrayLike, aperture_m: float) -> None:
        """Start a reach from gripper ``pose`` (3,) (finite, |x|, |z| <= ``MAX_ABS_POSITION_M``)
        with the fingers at ``aperture_m`` (finite; clipped to the actuator's range)."""
        pose = checked_pose(pose)
        _real("aperture_m", aperture_m, lo=-math.inf)
        self._theta = float(SE2.angle(pose))
        self._aperture = self.hand.clip_aperture(aperture_m)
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
        keys: UserInput | None = None
        if isinstance(user, UserInput):
            keys = UserInput.coerce(user)
            user_velocity = keys.velocity
        else:  # a bare velocity, as trials pass it: checked as UserInput checks it, none built
            user_velocity = checked_velocity(user)
        events: list[str] = ["no_candidates"] if self._first and self.fallback else []
        self._first = False
        if self.estimator is None:
            return self._unassisted(user_velocity, keys, events)
        est = self.estimator.update_checked(pose, user_velocity)
        sel, idle = est.selected, idle_input(*user_velocity.tolist())
        if idle and not self._closing:
            resting = self._resting_on(pose, est.steps_to_go)
            if resting >= 0 and resting != sel:
                # The user stopped on another candidate's grasp: the strongest evidence there is
                # (a belief with hysteresis would otherwise hold on to a near neighbour).
                self.estimator.select(resting)
                sel = resting
        velocity, weight = self.arbitration.arbitrate(user_velocity, est, sel)
        velocity = self._assisted_hand(pose, est, sel, weight, idle, user_velocity, velocity, events)
        if keys is not None:  # the user may close (0) and open (.) in every mode: a way out
            if keys.close and not self._closing:
                self._closing = True
                events.append("close")
            elif keys.open and self._closing:
                self._closing = False
        if self._closing:
            velocity = user_velocity  # closed: the hand is the user's again (to lift)
        elif self.clearance is not None and not (sel >= 0 and self.approach.in_corridor(pose, sel)):
            # In the selected grasp's corridor the fingers are meant to go in among the target's
            # sensed points: the approach guide and the grasp's own collision check rule there.
            velocity = self.clearance.filter(pose, velocity, self._theta, self._aperture, self.dt_s)
        info = StepInfo._of(self.mode, sel, est.costs, est.belief, est.phase, weight, tuple(events))
        return self._command(velocity), info

    def _assisted_hand(
        self,
        pose: FloatArray,
        est: IntentEstimate,
        sel: int,
        weight: float,
        idle: bool,
        user_velocity: FloatArray,
        velocity: FloatArray,
        events: list[str],
    ) -> FloatArray:
        """What every assisted mode shares after its arbitration: the switch, engage and release
        events; while assisting, theta turned toward and the aperture set from the selected
        trajectory; homing and closing at its grasp. The (2,) velocity, replaced while homing."""
        if sel != self._selected and self._selected >= 0:
            events.append("switch")
        if weight > 0.0 and self._weight == 0.0:
            events.append("engage")
        elif weight == 0.0 and self._weight > 0.0:
            events.append("release")
        self._weight, self._selected = weight, sel
        if self._closing:
            self._settling = 0
            return velocity
        if weight > 0.0 or (self.pull == 0.0 and self._in_basin(est, sel)):
            # (with no pull, the ablation that automates theta and the fingers only, the system
            # still sets them whenever the hand is in the selected candidate's basin)
            phase = int(est.phase[sel])
            self._turn_toward(float(self._theta_ref[sel, phase]))
            self._aperture = float(self._apertures[sel, phase])
        if self.guide and weight > 0.0:
            velocity = self.approach.apply(pose, velocity, sel, weight)
        # Pressing on along the approach at the grasp confirms it as releasing the keys does (a
        # continuous input is seldom exactly still, and blend's robot action ignores the push),
        # unless another grasp lies further in on the same line: the push may mean that one.
        at_grasp = self._at_grasp(pose, sel, int(est.steps_to_go[sel]))
        pushing_on = not self._line_goes_on[sel] and self._pushing_in(user_velocity, sel)
        if not (at_grasp and (idle or pushing_on)):
            self._settling = 0
            return velocity
        if not self.home:  # the ablation without homing: close where the hand is
            self._closing = True
            events.append("close")
            return velocity
        # Keys released at the grasp: the feedback homes the hand onto the grasp pose for up to
        # ``settle_s``, and the fingers close once it is within ``close_precision_m``.
        self._settling += 1
        offset = SE2.translation(pose) - SE2.translation(self.bank.grasps[sel].pose)
        d = float(np.hypot(*offset))
        if d <= self.close_precision_m or self._settling * self.dt_s >= self.settle_s or self.pull == 0.0:
            self._closing = True
            events.append("close")
            return velocity
        # The trajectory's own gain (~1 /s) would take a second for the last millimetres.
        return -min(self.pull, 1.0) * HOME_GAIN_PER_S * offset

    def _unassisted(
        self, user_velocity: FloatArray, keys: UserInput | None, events: list[str]
    ) -> tuple[Command, StepInfo]:
        """No estimate (manual mode, or no candidates): the user also turns the hand and closes or
        opens the fingers (``keys``; None for a bare velocity: no turn, no key)."""
        velocity, _ = self.arbitration.arbitrate(user_velocity, None, -1)
        theta = self._theta + (0.0 if keys is None else keys.rotate_rad_s) * self.dt_s
        # np.clip(theta, -pi, pi) on a float: the same result at a tenth of the cost, NaN kept
        self._theta = math.pi if theta > math.pi else (-math.pi if theta < -math.pi else theta)
        if keys is not None and keys.close and not self._closing:
            self._closing = True
            events.append("close")
        elif keys is not None and keys.open:
            self._closing = False
        m = len(self.bank)
        empty = np.zeros(m)
        info = StepInfo(Mode.MANUAL, -1, empty, empty, np.zeros(m, np.int64), 0.0, tuple(events))
        return self._command(velocity), info

    def _pushing_in(self, user_velocity: FloatArray, sel: int) -> bool:
        """Whether the user's (2,) velocity points within 45 degrees of candidate ``sel``'s
        approach axis (into its grasp)."""
        ux, uz = user_velocity.tolist()
        ax, az = self.approach.axis[sel].tolist()
        return ux * ax + uz * az >= PUSH_COS * math.hypot(ux, uz) > 0.0

    def _in_basin(self, est: IntentEstimate, sel: int) -> bool:
        return sel >= 0 and float(est.distance_m[sel]) < BASIN_CUTOFF * self.basin_m

    def _resting_on(self, pose: FloatArray, steps_to_go: IntArray) -> int:
        """The candidate whose grasp the idle hand rests on (nearest within tolerance), or -1."""
        d = np.hypot(*(self.approach.grasp_xz - SE2.translation(pose)).T)
        d[steps_to_go > 1] = np.inf
        k = int(np.argmin(d))
        return k if d[k] <= self.close_tol_m else -1

    def _at_grasp(self, pose: FloatArray, sel: int, steps_to_go: int) -> bool:
        """At the end of the selected trajectory, within tolerance, theta aligned (keys released:
        the caller checks)."""
        if sel < 0 or steps_to_go > 1:
            return False
        grasp = self.bank.grasps[sel].pose
        near = float(SE2.translation_distance(pose, grasp)) <= self.close_tol_m
        aligned = float(SE2.rotation_distance(pose, grasp)) <= self.close_tol_rad
        return near and aligned and abs(float(SE2.angle_difference(self._theta, SE2.angle(grasp)))) <= 1e-6

    def _turn_toward(self, theta_ref: float) -> None:
        step = se2.wrap_angle_scalar(theta_ref - self._theta)
        limit = self.theta_rate * self.dt_s
        self._theta = min(math.pi, max(-math.pi, self._theta + min(limit, max(-limit, step))))

    def _command(self, velocity: FloatArray) -> Command:
        """The servos' targets from ``velocity`` (2,) m/s, its speed capped at ``top_speed_m_s``
        (direction kept), and the hand's theta and aperture; NumericalError if the velocity or
        theta is not finite."""
        aperture = self.hand.min_aperture_m if self._closing else self._aperture
        vx, vz = velocity.tolist()
        speed = math.hypot(vx, vz)
        # A keypad diagonal is the top speed give or take an ulp: left as it is.
        if speed > self.top_speed * (1.0 + 1e-12):
            scale = self.top_speed / speed  # NaN stays NaN, an infinite speed becomes NaN: refused
            vx, vz = vx * scale, vz * scale
        v = np.array([vx, vz], np.float64)
        if not (math.isfinite(vx) and math.isfinite(vz) and math.isfinite(self._theta)):
            raise NumericalError(
                f"the assistant computed a non-finite command: velocity {v}, theta {self._theta}"
            )
        if math.isfinite(aperture):  # as Command would check it: the bank's apertures are not
            return Command._checked(v, self._theta, aperture, self._closing, self.hand)
        return Command(v, self._theta, aperture, self._closing, self.hand)
