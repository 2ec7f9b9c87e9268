"""Intention detection over a bank of SE(3) reach trajectories: the planar ``intent`` rules in 3D.

The state is the TCP position (3,); the user's input a linear velocity (3,). Every control step
the position is predicted one step ahead, phi = p + u dt; each trajectory's phase is its waypoint
nearest phi (searched in a window around the last phase); its cost is
|phi - p_g(phase)|^2 q_pos + min over the phase and its neighbours |u - u_g|^2 r_vel, with the
paper's discount and orientation term for ``paper`` (the orientation term is the squared angle
between the hand's and the phase waypoint's rotation). The modes, the belief, its cap, idle
relaxation and hysteresis, and the hindsight posterior are the planar estimator's (inherited:
``IntentEstimator``'s belief updates are written once).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray, IntArray
from mjassist.assistance.intent import (
    BELIEF_BETA,
    CORRECTED_COST,
    HINDSIGHT_BETA_PER_M,
    IDLE_SPEED_M_S,
    MAX_ABS_POSITION_M,
    MAX_ABS_SPEED_M_S,
    PAPER_COST,
    PHASE_WINDOW,
    IntentEstimate,
    IntentEstimator,
    IntentMode,
    SelectionCost,
    check_options,
)
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.checks import brief as _brief
from mjassist.checks import real as _real
from mjassist.checks import real_array
from mjassist.errors import InvalidArgumentError, InvalidTypeError


def checked_spatial_tcp(pose: ArrayLike, name: str = "pose") -> FloatArray:
    """``pose`` as a (7,) float array (x, y, z, qw, qx, qy, qz), finite, |x|, |y|, |z| <=
    MAX_ABS_POSITION_M, the quaternion normalised (it must be within 1e-6 of unit length)."""
    arr = real_array(pose, name, (7,), "7 finite numbers (x, y, z, qw, qx, qy, qz)")
    x, y, z, qw, qx, qy, qz = arr.tolist()  # scalar math: this runs every control step
    if not (
        all(map(math.isfinite, (x, y, z, qw, qx, qy, qz)))
        and max(abs(x), abs(y), abs(z)) <= MAX_ABS_POSITION_M
    ):
        raise InvalidArgumentError(
            f"{name} must be 7 finite numbers (x, y, z, qw, qx, qy, qz) with |x|, |y|, |z| <= "
            f"{MAX_ABS_POSITION_M:g} m; got {_brief(pose)}"
        )
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    if abs(norm - 1.0) > 1e-6:
        raise InvalidArgumentError(f"{name}'s quaternion must have unit length; got norm {norm:.6g}")
    if norm != 1.0:
        arr = arr.copy()
        arr[3:] /= norm
    return arr


def checked_velocity3(velocity: ArrayLike, name: str = "user velocity") -> FloatArray:
    """``velocity`` as a (3,) float array (m/s), finite, each component within MAX_ABS_SPEED_M_S."""
    arr = real_array(velocity, name, (3,), "3 finite numbers (m/s)")
    vx, vy, vz = arr.tolist()
    if not (all(map(math.isfinite, (vx, vy, vz))) and max(abs(vx), abs(vy), abs(vz)) <= MAX_ABS_SPEED_M_S):
        raise InvalidArgumentError(
            f"{name} must be 3 finite numbers (m/s) within +-{MAX_ABS_SPEED_M_S:g}; got {_brief(velocity)}"
        )
    return arr


def idle3(velocity: FloatArray) -> bool:
    """Whether the (3,) input's speed is below IDLE_SPEED_M_S (keys released)."""
    vx, vy, vz = velocity.tolist()
    return math.sqrt(vx * vx + vy * vy + vz * vz) < IDLE_SPEED_M_S


def quat_angle_rad(q: FloatArray, q_ref: FloatArray) -> FloatArray:
    """(...,) rotation angle between unit quaternions ``q`` (4,) and ``q_ref`` (..., 4), q = -q."""
    c = np.minimum(np.abs(q_ref @ q), 1.0)
    return 2.0 * np.arccos(c)


class SpatialIntentEstimator(IntentEstimator):
    """The planar estimator's rules over a ``SpatialTrajectoryBank``; ``reset`` before a reach.
    ``update`` takes the TCP pose (7,) and the user's velocity (3,); estimates carry ``offset``
    (m, 3), prediction minus phase waypoint, m."""

    def __init__(
        self,
        bank: SpatialTrajectoryBank,
        mode: IntentMode | str = IntentMode.GREEDY,
        *,
        cost: SelectionCost | None = None,
        beta: float = BELIEF_BETA,
        cap: float = 0.99,
        idle_relax: float = 0.02,
        hysteresis: float = 0.2,
        hindsight_beta_per_m: float = HINDSIGHT_BETA_PER_M,
    ) -> None:
        try:
            self.mode = IntentMode(mode)
        except ValueError:
            raise InvalidArgumentError(
                f"unknown intent mode {_brief(mode)}; choose one of {[m.value for m in IntentMode]}"
            ) from None
        if not isinstance(bank, SpatialTrajectoryBank):
            raise InvalidTypeError(f"bank must be a SpatialTrajectoryBank; got {type(bank).__name__}")
        check_options(cost=cost, beta=beta, cap=cap, idle_relax=idle_relax, hysteresis=hysteresis)
        self.hindsight_beta = _real("hindsight_beta_per_m", hindsight_beta_per_m, 0.0, math.inf)
        self.bank = bank  # type: ignore[assignment]  # the spatial bank: this class's own reads
        self.cost = (
            cost if cost is not None else (PAPER_COST if self.mode is IntentMode.PAPER else CORRECTED_COST)
        )
        self.beta, self.cap, self.idle_relax, self.hysteresis = beta, cap, idle_relax, hysteresis
        m, t = len(bank), bank.poses.shape[1]
        self._m = m
        self._rows = np.arange(m)
        pad = PHASE_WINDOW + 1
        # Per axis, padded by ``pad`` waypoints at each end and flattened, so that a window around
        # any phase is one gather per axis without clipping (this runs every control step): after
        # the end copies of the last waypoint (argmin finds the real end first), before the start
        # positions at infinity (never nearest) and copies of the first velocity.
        p = np.pad(bank.positions, ((0, 0), (pad, pad), (0, 0)), mode="edge")
        p[:, :pad] = math.inf
        v = np.pad(bank.velocities, ((0, 0), (pad, pad), (0, 0)), mode="edge")
        self._p3 = np.ascontiguousarray(np.moveaxis(p, -1, 0).reshape(3, -1))  # (3, m (T + 2 pad))
        self._v3 = np.ascontiguousarray(np.moveaxis(v, -1, 0).reshape(3, -1))
        self._q = np.ascontiguousarray(bank.quaternions).reshape(-1, 4)  # (m T, 4)
        self._base = self._rows * t
        start = self._rows * (t + 2 * pad) + pad  # flat index of each trajectory's waypoint 0
        self._start = start
        self._window = start[:, None] + np.arange(-PHASE_WINDOW, PHASE_WINDOW + 1)  # (m, 2W + 1)
        self._corner = start[:, None] + np.array([-1, 0, 1])
        self._last = np.maximum(bank.lengths - 1, 0)
        c = self.cost
        self._discount = np.exp(-c.decay_per_s * np.arange(1 - t, t) * bank.dt_s) if c.discount else None
        self._discount_at = t - 1
        self._one_hot = np.eye(m)
        self._one_hot.setflags(write=False)
        self._user_progress_m = np.zeros(m)
        self.phase = np.zeros(m, np.int64)
        self.belief = np.full(m, 1.0 / m) if m else np.zeros(0)
        self.selected = -1

    def reset(self, pose: ArrayLike) -> None:
        """Full search of every waypoint for the phases; uniform belief; nothing selected."""
        pose = checked_spatial_tcp(pose)
        bank: SpatialTrajectoryBank = self.bank  # type: ignore[assignment]
        m = len(bank)
        self.selected = -1
        self.belief = np.full(m, 1.0 / m) if m else np.zeros(0)
        if m:
            d2 = np.sum((bank.positions - pose[:3]) ** 2, axis=-1)
            d2[~bank.valid] = np.inf
            self.phase = np.argmin(d2, axis=1)
        self._user_progress_m = np.zeros(m)

    def update(self, pose: ArrayLike, user_velocity: ArrayLike) -> IntentEstimate:
        """Advance one control step from the TCP ``pose`` (7,) and the user's (3,) m/s."""
        return self.update_checked(checked_spatial_tcp(pose), checked_velocity3(user_velocity))

    def update_checked(self, pose: FloatArray, user_velocity: FloatArray) -> IntentEstimate:
        """``update`` for a caller that has checked its (7,) pose and (3,) velocity."""
        if self._m == 0:
            empty, none = np.zeros(0), np.zeros(0, np.int64)
            return IntentEstimate._of(empty, empty, -1, none, none, empty, np.zeros((0, 3)))
        dt = self.bank.dt_s
        x, y, z = pose[0], pose[1], pose[2]
        ux, uy, uz = user_velocity[0], user_velocity[1], user_velocity[2]
        phi = np.array([[[x + ux * dt]], [[y + uy * dt]], [[z + uz * dt]]])  # (3, 1, 1)
        # (3, m, 2W + 1) waypoints about each phase minus the prediction: one gather for all axes
        d = self._p3.take(self._window + self.phase[:, None], axis=1)
        d -= phi
        sq = d * d
        d2 = sq[0] + sq[1]
        d2 += sq[2]
        best = d2.argmin(axis=1)
        rows = self._rows
        dist2 = d2[rows, best]
        phase = self.phase + best
        phase -= PHASE_WINDOW
        self.phase = phase
        steps = self._last - phase
        distance = np.sqrt(dist2)
        if self.mode is IntentMode.HINDSIGHT:
            # Its belief is the user's progress toward each goal alone: no selection cost.
            w = self._p3.take(self._start + phase, axis=1)  # (3, m) each phase's waypoint
            w -= pose[:3, None]
            w *= w
            here = w[0] + w[1]
            here += w[2]
            np.sqrt(here, out=here)
            self._user_progress_m = self._user_progress_m + (distance - here)
            costs = self._user_progress_m
            self._hindsight_belief(costs)
        else:
            costs = self._selection_costs(pose, user_velocity, phase, steps, dist2)
            if self.mode is IntentMode.BAYES:
                self._update_belief(costs, idle3(user_velocity))
            else:
                self.selected = int(costs.argmin())
                self.belief = self._one_hot[self.selected]
        offset = np.empty((self._m, 3))  # prediction minus phase waypoint, C order for the sums
        np.negative(d[:, rows, best].T, out=offset)
        return IntentEstimate._of(costs, self.belief, self.selected, phase, steps, distance, offset)

    def _selection_costs(
        self, pose: FloatArray, user_velocity: FloatArray, phase: IntArray, steps: IntArray, dist2: FloatArray
    ) -> FloatArray:
        """(m,) the selection cost at the new ``phase`` (m,) from the squared distances ``dist2``
        (m,) of the prediction to it, ``steps`` (m,) to go."""
        # A user turns a corner a step early or late: the closest of the trajectory's velocities
        # at the phase and its two neighbours.
        e = self._v3.take(self._corner + phase[:, None], axis=1)  # (3, m, 3)
        e -= user_velocity[:, None, None]
        e *= e
        vel2 = e[0] + e[1]
        vel2 += e[2]
        vel = vel2.min(axis=1)
        c = self.cost
        pos = dist2 if c.q_pos == 1.0 else c.q_pos * dist2
        if c.r_vel != 1.0:
            vel = vel * c.r_vel
        if self._discount is not None:
            scale = self._discount[steps + self._discount_at]
            pos, vel = pos * scale, vel * scale
        costs = pos + vel
        if c.theta_weight:
            angle = quat_angle_rad(pose[3:], self._q[self._base + phase])
            costs = costs + c.theta_weight * angle * angle
        return costs
