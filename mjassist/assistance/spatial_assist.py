"""The spatial assistant: the planar ``Assistant`` in SE(3). The user drives only the TCP's
position (a (3,) velocity); in the assisted modes the system sets the orientation (turned toward
the selected trajectory's at ``turn_rate_rad_s``) and the fingers, guides the approach, homes the
hand onto the grasp and closes, as in the plane; unlike the plane, a release on the approach's
last ``FINISH_M``, lined up, also homes and closes (``_finishing``). In manual mode the user also
turns the hand (world angular velocity) and closes it.

Modes are the planar ones (``Mode``), each one arbitration class (``SPATIAL_ARBITRATIONS``); the
intent estimate is ``SpatialIntentEstimator``'s, the steps are reported as ``StepInfo``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray, IntArray
from mjassist.assistance.arbitration import (
    BASIN_CUTOFF,
    MAX_PULL,
    Arbitration,
    ArbitrationSetup,
    ManualArbitration,
    checked_arbitration,
)
from mjassist.assistance.assist import (
    HOME_GAIN_PER_S,
    MAX_SPEED_M_S,
    PUSH_COS,
    TOP_SPEED_M_S,
    check_assistant_inputs,
)
from mjassist.assistance.command import StepInfo
from mjassist.assistance.guide import FULL_GUIDE_M, GUIDE_RADIUS_M
from mjassist.assistance.intent import IntentEstimate
from mjassist.assistance.lqr import PAPER_SCHEDULE, CostSchedule, GainTable, solve_gains
from mjassist.assistance.spatial_arbitration import SPATIAL_ARBITRATIONS
from mjassist.assistance.spatial_clearance import ClearanceGuard
from mjassist.assistance.spatial_command import SpatialCommand, SpatialUserInput, integrate_world_rate
from mjassist.assistance.spatial_guide import SpatialApproachGuide
from mjassist.assistance.spatial_intent import (
    SpatialIntentEstimator,
    checked_spatial_tcp,
    checked_velocity3,
    idle3,
    quat_angle_rad,
)
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.checks import flag as _flag
from mjassist.checks import real as _real
from mjassist.errors import InvalidTypeError, NumericalError
from mjassist.hands.spatial import turn_toward
from mjassist.names import Mode

ALIGNED_RAD = 1e-6  # the commanded orientation is the grasp's (the turn has finished)
# Released this near the grasp on its approach line (where the guide holds the hand on the line
# in full, the fingers among the neighbours), the user has come to grasp it.
FINISH_M = FULL_GUIDE_M


class SpatialAssistant:
    """Stateful shared controller over one ``SpatialTrajectoryBank``; ``reset`` before each reach.

    Options as the planar ``Assistant``'s (``turn_rate_rad_s`` for its ``theta_rate_rad_s``,
    ``close_tolerance_rad`` the orientation tolerance of the close); ``clearance``, a
    ``ClearanceGuard`` on the sensed points, keeps the assisted hand from driving into them
    (``spatial_clearance``; None: no guard). With no candidates an assisted mode falls back to
    manual."""

    def __init__(
        self,
        bank: SpatialTrajectoryBank,
        mode: Mode | str = Mode.GREEDY,
        *,
        gains: GainTable | None = None,
        schedule: CostSchedule = PAPER_SCHEDULE,
        pull: float = 1.0,
        basin_m: float = 0.03,
        turn_rate_rad_s: float = 2.0,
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
        if not isinstance(bank, SpatialTrajectoryBank):
            raise InvalidTypeError(f"bank must be a SpatialTrajectoryBank; got {type(bank).__name__}")
        check_assistant_inputs("SpatialAssistant", bank.dt_s, schedule, gains, intent_options)
        self.pull = _real("pull", pull, lo=0.0, hi=MAX_PULL)
        self.blend_margin = _real("blend_margin", blend_margin, lo=0.0)
        self.basin_m = _real("basin_m", basin_m, lo=0.0, lo_open=True)
        self.turn_rate = _real("turn_rate_rad_s", turn_rate_rad_s, lo=0.0, lo_open=True)
        self.close_tol_m = _real("close_tolerance_m", close_tolerance_m, lo=0.0, lo_open=True)
        self.close_precision_m = _real("close_precision_m", close_precision_m, lo=0.0, lo_open=True)
        self.settle_s = _real("settle_s", settle_s, lo=0.0, lo_open=True)
        self.close_tol_rad = _real("close_tolerance_rad", close_tolerance_rad, lo=0.0, lo_open=True)
        self.top_speed = _real("top_speed_m_s", top_speed_m_s, lo=0.0, hi=MAX_SPEED_M_S, lo_open=True)
        self.home = _flag("home", home)
        self.guide = _flag("guide", guide)
        self.approach = SpatialApproachGuide.from_bank(bank, radius_m=guide_radius_m)
        rule = SPATIAL_ARBITRATIONS[self.mode] if arbitration is None else checked_arbitration(arbitration)
        self.bank, self.dt_s, self.hand = bank, bank.dt_s, bank.hand
        self.gains = gains if gains is not None else solve_gains(schedule, bank.dt_s, bank.poses.shape[1])
        self.fallback = len(bank) == 0 and rule.intent is not None
        if self.fallback:
            rule = ManualArbitration
        setup = ArbitrationSetup(bank, self.gains, self.pull, self.basin_m, self.blend_margin)
        self.arbitration = rule(setup)
        self.estimator = (
            SpatialIntentEstimator(bank, rule.intent, **intent_options) if rule.intent is not None else None
        )
        self._grasp_p = self.approach.grasp_m  # (m, 3)
        self._grasp_q = self.approach.quaternion  # (m, 4)
        self.reset(np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), self.hand.max_aperture_m)

    def reset(self, pose: ArrayLike, aperture_m: float) -> None:
        """Start a reach from the TCP ``pose`` (7,) with the fingers at ``aperture_m`` (clipped)."""
        pose = checked_spatial_tcp(pose)
        _real("aperture_m", aperture_m, lo=-math.inf)
        self._quat = pose[3:].copy()
        self._aperture = self.hand.clip_aperture(aperture_m)
        self._closing = False
        self._settling = 0
        self._weight = 0.0
        self._selected = -1
        self._first = True
        if self.estimator is not None:
            self.estimator.reset(pose)

    @property
    def quaternion(self) -> FloatArray:
        """(4,) the orientation the assistant commands now."""
        return self._quat.copy()

    def step(self, pose: ArrayLike, user: SpatialUserInput | ArrayLike) -> tuple[SpatialCommand, StepInfo]:
        """One control step from the TCP ``pose`` (7,) and the user's input (a SpatialUserInput
        or a (3,) velocity, m/s). Bad input raises and leaves the assistant as it was; a
        non-finite command raises NumericalError."""
        pose = checked_spatial_tcp(pose)
        keys: SpatialUserInput | None = None
        if isinstance(user, SpatialUserInput):
            keys = SpatialUserInput(user.velocity, user.turn_rad_s, user.close, user.open)
            user_velocity = keys.velocity
        else:
            user_velocity = checked_velocity3(user)
        events: list[str] = ["no_candidates"] if self._first and self.fallback else []
        self._first = False
        if self.estimator is None:
            return self._unassisted(user_velocity, keys, events)
        est = self.estimator.update_checked(pose, user_velocity)
        sel, idle = est.selected, idle3(user_velocity)
        if idle and not self._closing:
            resting = self._resting_on(pose, est.steps_to_go)
            if resting >= 0 and resting != sel:
                self.estimator.select(resting)
                sel = resting
        velocity, weight = self.arbitration.arbitrate(user_velocity, est, sel)
        velocity = self._assisted_hand(pose, est, sel, weight, idle, user_velocity, velocity, events)
        if keys is not None:
            if keys.close and not self._closing:
                self._closing = True
                events.append("close")
            elif keys.open and self._closing:
                self._closing = False
        if self._closing:
            velocity = user_velocity
        elif self.clearance is not None and not (sel >= 0 and self.approach.in_corridor(pose, sel)):
            # In the selected grasp's corridor the fingers are meant to go in among the target's
            # sensed points: the approach guide and the grasp's own collision check rule there.
            velocity = self.clearance.filter(pose, velocity, self._quat, self._aperture, self.dt_s)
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
        """The planar assistant's shared part, in 3D: events; orientation and aperture from the
        selected trajectory while assisting; the approach guide; homing and closing."""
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
            phase = int(est.phase[sel])
            self._quat = turn_toward(
                self._quat, self.bank.quaternions[sel, phase], self.turn_rate * self.dt_s
            )
            self._aperture = float(self.bank.apertures[sel, phase])
        if self.guide and weight > 0.0:
            velocity = self.approach.apply(pose, velocity, sel, weight)
        at_grasp = self._at_grasp(pose, sel, int(est.steps_to_go[sel])) or (
            idle and self.home and self._finishing(pose, sel)
        )
        if not (at_grasp and (idle or self._pushing_in(user_velocity, sel))):
            self._settling = 0
            return velocity
        if not self.home:
            self._closing = True
            events.append("close")
            return velocity
        self._settling += 1
        offset = pose[:3] - self._grasp_p[sel]
        d = float(np.linalg.norm(offset))
        if d <= self.close_precision_m or self._settling * self.dt_s >= self.settle_s or self.pull == 0.0:
            self._closing = True
            events.append("close")
            return velocity
        return -min(self.pull, 1.0) * HOME_GAIN_PER_S * offset

    def _unassisted(
        self, user_velocity: FloatArray, keys: SpatialUserInput | None, events: list[str]
    ) -> tuple[SpatialCommand, StepInfo]:
        """Manual mode (or no candidates): the user also turns the hand and closes or opens it."""
        velocity, _ = self.arbitration.arbitrate(user_velocity, None, -1)
        if keys is not None:
            self._quat = integrate_world_rate(self._quat, keys.turn_rad_s, self.dt_s)
            if keys.close and not self._closing:
                self._closing = True
                events.append("close")
            elif keys.open:
                self._closing = False
        m = len(self.bank)
        empty = np.zeros(m)
        info = StepInfo(Mode.MANUAL, -1, empty, empty, np.zeros(m, np.int64), 0.0, tuple(events))
        return self._command(velocity), info

    def _pushing_in(self, user_velocity: FloatArray, sel: int) -> bool:
        """Whether the user's velocity points within 45 degrees of candidate ``sel``'s approach."""
        speed = float(np.linalg.norm(user_velocity))
        return float(user_velocity @ self.approach.axis[sel]) >= PUSH_COS * speed > 0.0

    def _in_basin(self, est: IntentEstimate, sel: int) -> bool:
        return sel >= 0 and float(est.distance_m[sel]) < BASIN_CUTOFF * self.basin_m

    def _resting_on(self, pose: FloatArray, steps_to_go: IntArray) -> int:
        """The candidate whose grasp the idle hand rests on (nearest within tolerance), or -1."""
        if not len(self._grasp_p):
            return -1
        d = np.linalg.norm(self._grasp_p - pose[:3], axis=1)
        d[steps_to_go > 1] = np.inf
        k = int(np.argmin(d))
        return k if d[k] <= self.close_tol_m else -1

    def _finishing(self, pose: FloatArray, sel: int) -> bool:
        """Released on the selected approach's last ``FINISH_M``, lined up and turned to the grasp:
        the release confirms the grasp, and homing takes the hand the rest of the way (the LQR
        holds an idle hand at its phase waypoint, which on a 4 mm waypoint spacing can be 6 mm
        out, past the close tolerance: the hand would rest there, open, until the timeout)."""
        return sel >= 0 and self.approach.lined_up(pose, sel, FINISH_M) and self._turned_to(pose, sel)

    def _at_grasp(self, pose: FloatArray, sel: int, steps_to_go: int) -> bool:
        """At the end of the selected trajectory within tolerance, turned to the grasp."""
        if sel < 0 or steps_to_go > 1:
            return False
        offset = pose[:3] - self._grasp_p[sel]
        near = math.sqrt(float(offset @ offset)) <= self.close_tol_m  # np.linalg.norm's formula
        return near and self._turned_to(pose, sel)

    def _turned_to(self, pose: FloatArray, sel: int) -> bool:
        """The hand within the close's orientation tolerance of grasp ``sel``'s, and the turn
        commanded toward it finished."""
        q = self._grasp_q[sel]
        aligned = float(quat_angle_rad(pose[3:], q)) <= self.close_tol_rad
        return aligned and float(quat_angle_rad(self._quat, q)) <= ALIGNED_RAD

    def _command(self, velocity: FloatArray) -> SpatialCommand:
        """The targets from ``velocity`` (3,) m/s, its speed capped at ``top_speed_m_s``."""
        aperture = self.hand.min_aperture_m if self._closing else self._aperture
        vx, vy, vz = velocity.tolist()  # scalar math: this runs every control step
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed > self.top_speed * (1.0 + 1e-12):
            scale = self.top_speed / speed  # NaN stays NaN, an infinite speed becomes NaN: refused
            vx, vy, vz = vx * scale, vy * scale, vz * scale
        q = self._quat.tolist()
        if not all(map(math.isfinite, (vx, vy, vz, *q, aperture))):
            raise NumericalError(
                f"the spatial assistant computed a non-finite command: velocity {(vx, vy, vz)}, "
                f"orientation {q}"
            )
        v = np.array([vx, vy, vz])
        return SpatialCommand(v, np.array(q), float(aperture), self._closing, self.hand)
