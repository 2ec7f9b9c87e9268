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
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from mjassist.errors import InvalidArgumentError
from mjassist.trajectory import TrajectoryBank

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

PHASE_WINDOW = 4  # waypoints searched either side of the last phase (the user moves ~1 per step)
IDLE_SPEED_M_S = 1e-3


class IntentMode(StrEnum):
    PAPER = "paper"
    GREEDY = "greedy"
    BAYES = "bayes"


@dataclass(frozen=True)
class SelectionCost:
    """Weights of the selection cost: position ``q_pos`` (1/m^2), velocity ``r_vel`` (s^2/m^2),
    ``theta_weight`` (1/rad^2), and whether both are discounted by e^(-decay tau)."""

    q_pos: float = 1.0
    r_vel: float = 1.0
    theta_weight: float = 0.0
    discount: bool = False
    decay_per_s: float = 1.0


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
    ``offset`` (m,) that displacement itself, prediction minus waypoint, as x + i z (m)."""

    costs: FloatArray
    belief: FloatArray
    selected: int
    phase: IntArray
    steps_to_go: IntArray
    distance_m: FloatArray
    offset: NDArray[np.complex128]


class IntentEstimator:
    """Stateful estimator over one ``TrajectoryBank``; call ``reset`` at the start of a reach."""

    def __init__(
        self,
        bank: TrajectoryBank,
        mode: IntentMode | str = IntentMode.GREEDY,
        *,
        cost: SelectionCost | None = None,
        beta: float = 400.0,
        cap: float = 0.99,
        idle_relax: float = 0.02,
        hysteresis: float = 0.2,
    ) -> None:
        try:
            self.mode = IntentMode(mode)
        except ValueError:
            raise InvalidArgumentError(
                f"unknown intent mode {mode!r}; choose one of {[m.value for m in IntentMode]}"
            ) from None
        for name, v, lo, hi in (
            ("beta", beta, 0.0, np.inf),
            ("cap", cap, 0.0, 1.0),
            ("idle_relax", idle_relax, 0.0, 1.0),
            ("hysteresis", hysteresis, 0.0, 1.0),
        ):
            if not (np.isfinite(v) and lo <= v <= hi):
                raise InvalidArgumentError(f"{name} must be in [{lo}, {hi}]; got {v}")
        self.bank = bank
        self.cost = (
            cost if cost is not None else (PAPER_COST if self.mode is IntentMode.PAPER else CORRECTED_COST)
        )
        self.beta, self.cap, self.idle_relax, self.hysteresis = beta, cap, idle_relax, hysteresis
        m = len(bank)
        self._rows = np.arange(m)
        self._xz = np.ascontiguousarray(bank.states[..., :2])
        self._last = np.maximum(bank.lengths - 1, 0)
        self._offsets = np.arange(-PHASE_WINDOW, PHASE_WINDOW + 1)
        t = bank.states.shape[1]
        self._base = self._rows * t
        self._theta = bank.states[..., 2].ravel().copy()
        # Positions and velocities as complex x + i z, padded by PAD copies of each end (the bank
        # already repeats a trajectory's last waypoint after its end), flattened: a window around
        # the phase is then one gather with no clipping, and this runs every control step.
        pad = PHASE_WINDOW + 1
        xz = bank.states[..., 0] + 1j * bank.states[..., 1]
        uv = bank.velocities[..., 0] + 1j * bank.velocities[..., 1]
        self._p = np.pad(xz, ((0, 0), (pad, pad)), mode="edge").ravel()
        self._v = np.pad(uv, ((0, 0), (pad, pad)), mode="edge").ravel()
        start = self._rows * (t + 2 * pad) + pad  # flat index of each trajectory's waypoint 0
        self._window = start[:, None] + self._offsets  # (m, 2W + 1) around phase 0
        self._corner = start[:, None] + np.array([-1, 0, 1])
        self._one_hot = np.eye(m)
        self._one_hot.setflags(write=False)
        self.phase = np.zeros(m, np.int64)
        self.belief = np.full(m, 1.0 / m) if m else np.zeros(0)
        self.selected = -1

    def reset(self, pose: FloatArray) -> None:
        """Full search of every waypoint for the phases; uniform belief; nothing selected."""
        m = len(self.bank)
        self.selected = -1
        self.belief = np.full(m, 1.0 / m) if m else np.zeros(0)
        if m:
            d2 = np.sum((self._xz - np.asarray(pose, float)[:2]) ** 2, axis=-1)
            d2[~self.bank.valid] = np.inf
            self.phase = np.argmin(d2, axis=1)

    def update(self, pose: FloatArray, user_velocity: FloatArray) -> IntentEstimate:
        """Advance one control step from gripper ``pose`` (3,) and the user's (2,) m/s."""
        bank = self.bank
        if len(bank) == 0:
            empty = np.zeros(0)
            none = np.zeros(0, np.int64)
            return IntentEstimate(empty, empty, -1, none, none, empty, np.zeros(0, np.complex128))
        predicted = complex(pose[0] + user_velocity[0] * bank.dt_s, pose[1] + user_velocity[1] * bank.dt_s)
        d = self._p[self._window + self.phase[:, None]] - predicted
        d2 = np.square(d.real) + np.square(d.imag)
        best = d2.argmin(axis=1)
        dist2 = d2[self._rows, best]
        # Ties with the padding before waypoint 0 resolve to the padding: clip to 0 (the padding
        # after the end ties with the real end, which argmin finds first).
        self.phase = np.maximum(self.phase + self._offsets[best], 0)
        # A user turns a corner (onto the approach) a step early or late: compare the input with
        # the trajectory's velocity at the phase and its two neighbours and keep the closest.
        dv = self._v[self._corner + self.phase[:, None]] - complex(user_velocity[0], user_velocity[1])
        vel2 = np.square(dv.real) + np.square(dv.imag)
        steps = self._last - self.phase
        c = self.cost
        pos = c.q_pos * dist2
        vel = c.r_vel * vel2.min(axis=1)
        if c.discount:
            scale = np.exp(-c.decay_per_s * steps * bank.dt_s)
            pos, vel = pos * scale, vel * scale
        costs = pos + vel
        if c.theta_weight:
            dtheta = np.angle(np.exp(1j * (pose[2] - self._theta[self.phase + self._base])))
            costs = costs + c.theta_weight * dtheta * dtheta
        if self.mode is IntentMode.BAYES:
            self._update_belief(costs, float(np.hypot(*user_velocity)) < IDLE_SPEED_M_S)
        else:
            self.selected = int(costs.argmin())
            self.belief = self._one_hot[self.selected]  # read-only rows: no copy per step
        offset = -d[self._rows, best]
        return IntentEstimate(costs, self.belief, self.selected, self.phase, steps, np.sqrt(dist2), offset)

    def select(self, k: int) -> None:
        """Override the selection (the assistant does when the hand rests on candidate k's grasp)."""
        if not 0 <= k < len(self.bank):
            raise InvalidArgumentError(f"candidate {k} is not in the bank of {len(self.bank)}")
        self.selected = int(k)
        if self.mode is not IntentMode.BAYES:
            self.belief = self._one_hot[k]

    def _update_belief(self, costs: FloatArray, idle: bool) -> None:
        m = len(costs)
        if idle:  # no evidence: drift back toward not knowing
            b = (1.0 - self.idle_relax) * self.belief + self.idle_relax / m
        else:
            logb = np.log(np.maximum(self.belief, 1e-300)) - self.beta * (costs - costs.min())
            b = np.exp(logb - logb.max())
        self.belief = _cap(b / b.sum(), self.cap) if m > 1 else np.ones(1)
        self.belief.setflags(write=False)  # handed out in estimates without a copy
        top = int(np.argmax(self.belief))
        s = self.selected
        if s < 0 or (top != s and self.belief[top] > self.belief[s] + self.hysteresis):
            self.selected = top


def _cap(b: FloatArray, cap: float) -> FloatArray:
    """Clip the largest belief at ``cap`` and give the excess to the others pro rata."""
    i = int(np.argmax(b))
    if b[i] <= cap:
        return b
    rest = 1.0 - b[i]
    out = b * ((1.0 - cap) / rest) if rest > 0 else np.full_like(b, (1.0 - cap) / (len(b) - 1))
    out[i] = cap
    return out
