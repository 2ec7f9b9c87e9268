"""Which candidate does the user mean? Intention detection over a bank of reach trajectories.

Every control step the state is predicted one step ahead from the user's input,
phi = x + B u dt; each trajectory's phase is its waypoint nearest phi (searched in a window
around the last phase: the user sets the pace, not the clock); its cost is
x_hat^T Q x_hat + u_hat^T R u_hat with x_hat = phi - x_g(phase), u_hat = u - u_g(phase).

- ``paper``: the rule as written: Q, R discounted by each candidate's own e^-tau and an
  undiscounted theta term; greedy argmin. (As the theta term confirms whatever is selected and the
  discount favours far candidates near the goal, it is kept for comparison, not for use.)
- ``greedy``: the corrected rule: no theta term, no discount; argmin.
- ``bayes``: beyond the paper, a belief over candidates with a MaxEnt likelihood exp(-beta cost)
  of the same corrected costs (Javdani et al., shared autonomy via hindsight optimisation), capped
  below certainty, relaxing toward uniform while the user is idle, with hysteresis on selection.
- ``hindsight``: Javdani et al.'s belief (hindsight optimisation): the MaxEnt posterior
  p(g | inputs) proportional to exp(-beta_h sum_t [V_g(x_t + u_t dt) - V_g(x_t)]), the progress
  the user's own inputs u_t made toward each goal's soft-min cost to go V_g (m: the path left
  along its trajectory from the phase plus the distance to it), capped below certainty; the costs
  are that sum. (Summed over the user's inputs, not the assisted motion: once the assistance
  carried the hand to one goal, the hand's own path would keep confirming it.) Hysteresis on
  selection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray, IntArray
from mjassist.assistance.trajectory import TrajectoryBank
from mjassist.checks import brief as _brief
from mjassist.checks import real as _real
from mjassist.checks import real_array
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.geometry.space import SE2

PHASE_WINDOW = 4  # waypoints searched either side of the last phase (the user moves ~1 per step)
IDLE_SPEED_M_S = 1e-3
# Bounds on what the estimator and the assistant take in, far beyond any gripper and keypad, that
# keep squared distances and costs finite: |x|, |z| of a pose (m) and each velocity component (m/s).
MAX_ABS_POSITION_M = 1e3
MAX_ABS_SPEED_M_S = 1e3
MAX_COST_WEIGHT = 1e6  # SelectionCost weights (q_pos, r_vel, theta_weight) are in [0, 1e6]


def checked_pose(pose: ArrayLike, name: str = "pose") -> FloatArray:
    """``pose`` as a (3,) float array (x, z, theta): finite, |x|, |z| <= MAX_ABS_POSITION_M.
    InvalidTypeError unless it holds real numbers, InvalidArgumentError for a bad shape or value."""
    arr = real_array(pose, name, (3,), "3 finite numbers (x, z, theta)")
    x, z, theta = float(arr[0]), float(arr[1]), float(arr[2])
    if not (math.isfinite(x) and math.isfinite(z) and math.isfinite(theta)):
        raise InvalidArgumentError(f"{name} must be 3 finite numbers (x, z, theta); got {_brief(pose)}")
    if abs(x) > MAX_ABS_POSITION_M or abs(z) > MAX_ABS_POSITION_M:
        raise InvalidArgumentError(
            f"{name} must be 3 finite numbers (x, z, theta) with |x|, |z| <= {MAX_ABS_POSITION_M:g} m; "
            f"got {_brief(pose)}"
        )
    return arr


def checked_velocity(velocity: ArrayLike, name: str = "user velocity") -> FloatArray:
    """``velocity`` as a (2,) float array (m/s), finite, each component within MAX_ABS_SPEED_M_S."""
    arr = real_array(velocity, name, (2,), "2 finite numbers (m/s)")
    vx, vz = float(arr[0]), float(arr[1])
    if not (math.isfinite(vx) and math.isfinite(vz)):
        raise InvalidArgumentError(f"{name} must be 2 finite numbers (m/s); got {_brief(velocity)}")
    if abs(vx) > MAX_ABS_SPEED_M_S or abs(vz) > MAX_ABS_SPEED_M_S:
        raise InvalidArgumentError(
            f"{name} must be 2 finite numbers (m/s) within +-{MAX_ABS_SPEED_M_S:g}; got {_brief(velocity)}"
        )
    return arr


def idle_input(vx: float, vz: float) -> bool:
    """Whether np.hypot(vx, vz) < IDLE_SPEED_M_S (keys released). math.hypot decides it at a
    tenth of the cost: both are within a few ulps of the exact speed, so they agree unless it is
    within 1e-9 (relative) of the threshold, where np.hypot's own result decides as it always did."""
    speed = math.hypot(vx, vz)
    if abs(speed - IDLE_SPEED_M_S) > 1e-9 * IDLE_SPEED_M_S:
        return speed < IDLE_SPEED_M_S
    return bool(np.hypot(vx, vz) < IDLE_SPEED_M_S)


# The bayes likelihood exp(-beta cost) per control step. The cost is dominated by the squared
# velocity mismatch (m/s)^2 with R = 1: a candidate whose velocity differs from the user's by
# 0.05 m/s (half the keypad's 0.1 m/s) costs 0.0025 and loses a factor e of belief each step.
BELIEF_BETA = 400.0
# The hindsight posterior per metre of progress: a goal the hand has come 1 cm less close to,
# relative to where it started, than another is e^-1 as likely.
HINDSIGHT_BETA_PER_M = 100.0


class IntentMode(StrEnum):
    PAPER = "paper"
    GREEDY = "greedy"
    BAYES = "bayes"
    HINDSIGHT = "hindsight"


@dataclass(frozen=True)
class SelectionCost:
    """Weights of the selection cost: position ``q_pos`` (1/m^2), velocity ``r_vel`` (s^2/m^2),
    ``theta_weight`` (1/rad^2), and whether both are discounted by e^(-decay tau)."""

    q_pos: float = 1.0
    r_vel: float = 1.0
    theta_weight: float = 0.0
    discount: bool = False
    decay_per_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("q_pos", "r_vel", "theta_weight"):
            object.__setattr__(self, name, _real(name, getattr(self, name), 0.0, MAX_COST_WEIGHT))
        object.__setattr__(self, "decay_per_s", _real("decay_per_s", self.decay_per_s, 0.0, math.inf))
        if not isinstance(self.discount, bool | np.bool_):
            raise InvalidTypeError(f"discount must be a bool; got {_brief(self.discount)}")
        object.__setattr__(self, "discount", bool(self.discount))


PAPER_COST = SelectionCost(theta_weight=1.0, discount=True)
# Q = R = I in SI units: 1 cm of position error weighs like 1 cm/s of velocity error, so the
# user's direction dominates. A heavier position weight confirms whatever is selected, as the
# paper's theta term does: the assistance pulls the hand onto the selected path.
CORRECTED_COST = SelectionCost()


@dataclass(frozen=True)
class IntentEstimate:
    """One step's estimate over m candidates: ``costs`` (m,), ``belief`` (m,) (one-hot of the
    selection for the greedy modes), ``selected`` (-1 for none), ``phase`` (m,) waypoint index,
    ``steps_to_go`` (m,), ``distance_m`` (m,) from the prediction to each phase waypoint and
    ``offset`` (m, 2) that displacement itself, prediction minus waypoint, (x, z) in m."""

    costs: FloatArray
    belief: FloatArray
    selected: int
    phase: IntArray
    steps_to_go: IntArray
    distance_m: FloatArray
    offset: FloatArray

    @classmethod
    def _of(
        cls,
        costs: FloatArray,
        belief: FloatArray,
        selected: int,
        phase: IntArray,
        steps_to_go: IntArray,
        distance_m: FloatArray,
        offset: FloatArray,
    ) -> IntentEstimate:
        """The estimator's every step: the frozen dataclass without its per-field setattr calls."""
        est = object.__new__(cls)
        est.__dict__.update(
            costs=costs,
            belief=belief,
            selected=selected,
            phase=phase,
            steps_to_go=steps_to_go,
            distance_m=distance_m,
            offset=offset,
        )
        return est


class IntentEstimator:
    """Stateful estimator over one ``TrajectoryBank``; call ``reset`` at the start of a reach."""

    def __init__(
        self,
        bank: TrajectoryBank,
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
        if not isinstance(bank, TrajectoryBank):
            raise InvalidTypeError(f"bank must be a TrajectoryBank; got {type(bank).__name__}")
        check_options(cost=cost, beta=beta, cap=cap, idle_relax=idle_relax, hysteresis=hysteresis)
        self.hindsight_beta = _real("hindsight_beta_per_m", hindsight_beta_per_m, 0.0, math.inf)
        self.bank = bank
        self.cost = (
            cost if cost is not None else (PAPER_COST if self.mode is IntentMode.PAPER else CORRECTED_COST)
        )
        self.beta, self.cap, self.idle_relax, self.hysteresis = beta, cap, idle_relax, hysteresis
        m = len(bank)
        self._rows = np.arange(m)
        self._xz = np.ascontiguousarray(SE2.translation(bank.states))
        self._last = np.maximum(bank.lengths - 1, 0)
        self._offsets = np.arange(-PHASE_WINDOW, PHASE_WINDOW + 1)
        t = bank.states.shape[1]
        self._base = self._rows * t
        self._theta = SE2.angle(bank.states).ravel()
        # Positions and velocities as complex x + i z, padded by PAD entries at each end and
        # flattened: a window around the phase is then one gather with no clipping, and this runs
        # every control step. After the end, copies of the last waypoint (the bank already repeats
        # it): argmin finds the real end first. Before the start, positions at infinity, never
        # nearest, so the phase cannot fall below 0; velocities there are copies of the first.
        pad = PHASE_WINDOW + 1
        xz = bank.states[..., 0] + 1j * bank.states[..., 1]
        uv = bank.velocities[..., 0] + 1j * bank.velocities[..., 1]
        p = np.pad(xz, ((0, 0), (pad, pad)), mode="edge")
        p[:, :pad] = complex(math.inf, math.inf)
        self._p = p.ravel()
        self._v = np.pad(uv, ((0, 0), (pad, pad)), mode="edge").ravel()
        self._m = m
        self._user_progress_m = np.zeros(m)
        start = self._rows * (t + 2 * pad) + pad  # flat index of each trajectory's waypoint 0
        self._start = start
        self._window = start[:, None] + self._offsets  # (m, 2W + 1) around phase 0
        self._corner = start[:, None] + np.array([-1, 0, 1])
        # The discount e^(-decay tau) per steps to go, from -(T - 1) to T - 1 (index steps + T - 1):
        # the same exp of the same numbers as computing it each step, looked up instead.
        c = self.cost
        self._discount = np.exp(-c.decay_per_s * np.arange(1 - t, t) * bank.dt_s) if c.discount else None
        self._discount_at = t - 1
        self._one_hot = np.eye(m)
        self._one_hot.setflags(write=False)
        self.phase = np.zeros(m, np.int64)
        self.belief = np.full(m, 1.0 / m) if m else np.zeros(0)
        self.selected = -1

    def reset(self, pose: ArrayLike) -> None:
        """Full search of every waypoint for the phases; uniform belief; nothing selected.
        ``pose`` (3,) as ``checked_pose`` takes it."""
        pose = checked_pose(pose)
        m = len(self.bank)
        self.selected = -1
        self.belief = np.full(m, 1.0 / m) if m else np.zeros(0)
        if m:
            d2 = np.sum((self._xz - SE2.translation(pose)) ** 2, axis=-1)
            d2[~self.bank.valid] = np.inf
            self.phase = np.argmin(d2, axis=1)
        self._user_progress_m = np.zeros(m)

    def update(self, pose: ArrayLike, user_velocity: ArrayLike) -> IntentEstimate:
        """Advance one control step from gripper ``pose`` (3,) and the user's (2,) m/s (as
        ``checked_pose`` and ``checked_velocity`` take them)."""
        return self.update_checked(checked_pose(pose), checked_velocity(user_velocity))

    def update_checked(self, pose: FloatArray, user_velocity: FloatArray) -> IntentEstimate:
        """``update`` for a caller that has already checked its ``pose`` (3,) and velocity (2,)
        with ``checked_pose`` / ``checked_velocity`` (the assistant does, every step)."""
        bank = self.bank
        if self._m == 0:
            empty = np.zeros(0)
            none = np.zeros(0, np.int64)
            return IntentEstimate(empty, empty, -1, none, none, empty, np.zeros((0, 2)))
        x, z = pose[0], pose[1]
        ux, uz = user_velocity[0], user_velocity[1]
        predicted = complex(x + ux * bank.dt_s, z + uz * bank.dt_s)
        d = self._p[self._window + self.phase[:, None]] - predicted
        d2 = np.square(d.real)
        d2 += np.square(d.imag)
        best = d2.argmin(axis=1)
        dist2 = d2[self._rows, best]
        phase = self.phase + best
        phase -= PHASE_WINDOW
        self.phase = phase
        # A user turns a corner (onto the approach) a step early or late: compare the input with
        # the trajectory's velocity at the phase and its two neighbours and keep the closest.
        dv = self._v[self._corner + phase[:, None]] - complex(ux, uz)
        vel2 = np.square(dv.real)
        vel2 += np.square(dv.imag)
        # Pairwise minima: the same numbers as vel2.min(axis=1), at half its cost on (m, 3).
        vel = np.minimum(vel2[:, 0], vel2[:, 1])
        np.minimum(vel, vel2[:, 2], out=vel)
        steps = self._last - phase
        c = self.cost
        # A weight of 1 (the corrected rule's) multiplies nothing: x * 1.0 is x, bit for bit.
        pos = dist2 if c.q_pos == 1.0 else c.q_pos * dist2
        if c.r_vel != 1.0:
            vel *= c.r_vel
        if self._discount is not None:
            scale = self._discount[steps + self._discount_at]
            pos, vel = pos * scale, vel * scale
        costs = pos + vel
        if c.theta_weight:
            dtheta = SE2.angle_difference(SE2.angle(pose), self._theta[phase + self._base])
            costs += c.theta_weight * dtheta * dtheta
        if self.mode is IntentMode.HINDSIGHT:
            # V_g where the input leads minus V_g where the hand is, both from this phase: the path
            # left from it cancels, the distances to its waypoint remain.
            here = np.abs(self._p[self._start + phase] - complex(x, z))
            self._user_progress_m = self._user_progress_m + (np.sqrt(dist2) - here)
            costs = self._user_progress_m
            self._hindsight_belief(costs)
        elif self.mode is IntentMode.BAYES:
            self._update_belief(costs, idle_input(float(ux), float(uz)))
        else:
            self.selected = int(costs.argmin())
            self.belief = self._one_hot[self.selected]  # read-only rows: no copy per step
        # The waypoints are searched as complex x + i z (one gather per window); what leaves the
        # estimator is real: (m, 2) rows of (x, z), a view of the same numbers, not a copy.
        offset = d[self._rows, best]
        np.negative(offset, out=offset)
        return IntentEstimate._of(
            costs,
            self.belief,
            self.selected,
            phase,
            steps,
            np.sqrt(dist2),
            offset.view(np.float64).reshape(-1, 2),
        )

    def select(self, k: int) -> None:
        """Override the selection (the assistant does when the hand rests on candidate k's grasp)."""
        if isinstance(k, bool | np.bool_) or not isinstance(k, int | np.integer):
            raise InvalidTypeError(f"candidate must be an int index; got {_brief(k)}")
        if not 0 <= k < len(self.bank):
            raise InvalidArgumentError(f"candidate {k} is not in the bank of {len(self.bank)}")
        self.selected = int(k)
        if self.mode not in (IntentMode.BAYES, IntentMode.HINDSIGHT):
            self.belief = self._one_hot[k]

    def _hindsight_belief(self, progress_m: FloatArray) -> None:
        """The hindsight posterior from the user's summed progress (m,), uniform prior; capped."""
        m = len(progress_m)
        logb = -self.hindsight_beta * progress_m
        logb -= logb[logb.argmax()]
        b = np.exp(logb, out=logb)
        if m > 1:
            b /= b.sum()
            top = _cap(b, self.cap)
        else:
            b, top = np.ones(1), 0
        b.setflags(write=False)
        self.belief = b
        s = self.selected
        if s < 0 or (top != s and b[top] > b[s] + self.hysteresis):
            self.selected = top

    def _update_belief(self, costs: FloatArray, idle: bool) -> None:
        m = len(costs)
        if idle:  # no evidence: drift back toward not knowing
            b = (1.0 - self.idle_relax) * self.belief + self.idle_relax / m
        else:
            # x[x.argmin()] is x.min() (NaN included: both take the first), at a third of the cost.
            evidence = costs - costs[costs.argmin()]
            evidence *= self.beta
            logb = np.maximum(self.belief, 1e-300)
            np.log(logb, out=logb)
            logb -= evidence
            logb -= logb[logb.argmax()]
            b = np.exp(logb, out=logb)
        if m > 1:
            b /= b.sum()
            top = _cap(b, self.cap)
        else:
            b, top = np.ones(1), 0
        b.setflags(write=False)  # handed out in estimates without a copy
        self.belief = b
        s = self.selected
        if s < 0 or (top != s and b[top] > b[s] + self.hysteresis):
            self.selected = top


def check_options(
    *,
    cost: SelectionCost | None = None,
    beta: float = BELIEF_BETA,
    cap: float = 0.99,
    idle_relax: float = 0.02,
    hysteresis: float = 0.2,
    hindsight_beta_per_m: float = HINDSIGHT_BETA_PER_M,
) -> None:
    """Check ``IntentEstimator``'s options (the assistant checks them in every mode): ``cost`` a
    SelectionCost or None, ``beta`` and ``hindsight_beta_per_m`` finite >= 0, ``cap``,
    ``idle_relax``, ``hysteresis`` in [0, 1]."""
    if cost is not None and not isinstance(cost, SelectionCost):
        raise InvalidTypeError(f"cost must be a SelectionCost or None; got {type(cost).__name__}")
    for name, v, lo, hi in (
        ("beta", beta, 0.0, math.inf),
        ("hindsight_beta_per_m", hindsight_beta_per_m, 0.0, math.inf),
        ("cap", cap, 0.0, 1.0),
        ("idle_relax", idle_relax, 0.0, 1.0),
        ("hysteresis", hysteresis, 0.0, 1.0),
    ):
        _real(name, v, lo, hi)


def _cap(b: FloatArray, cap: float) -> int:
    """Clip the largest belief in ``b`` (in place) at ``cap`` and give the excess to the others pro
    rata; the index of the largest belief afterwards (first of ties, as argmax)."""
    i = int(b.argmax())
    top = b[i]
    if top <= cap:
        return i
    rest = 1.0 - top
    if rest > 0:
        b *= (1.0 - cap) / rest
    else:
        b[:] = (1.0 - cap) / (len(b) - 1)
    b[i] = cap
    # The others now hold at most 1 - cap: below cap when cap > 1/2, else argmax decides again.
    return i if cap > 0.5 else int(b.argmax())
