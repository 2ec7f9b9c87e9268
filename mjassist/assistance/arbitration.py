"""Arbitration: how each mode combines the user's velocity with the assistance, behind one method.

Each step the ``Assistant`` validates the input, runs the intent estimator the mode asks for
(``Arbitration.intent``) and calls ``Arbitration.arbitrate`` for the velocity to command and the
assistance weight; what every assisted mode shares (the system setting theta and the fingers,
homing and closing at the grasp) stays in the assistant. A new mode is a new subclass and an entry
in ``ARBITRATIONS``, not a new branch.

- ``ManualArbitration``: no estimate; the input passes through (the user also turns and closes).
- ``PaperArbitration``, ``GreedyArbitration``: the LTV-LQR filter of ``LqrFilterArbitration`` on
  the paper's selection rule as written or on the corrected one.
- ``BayesArbitration``: every candidate's feedback, weighted by the belief over candidates.
- ``BlendArbitration``: Dragan and Srinivasa's predict-then-blend toward the top candidate.
- ``HindsightArbitration``: Javdani et al.'s hindsight optimisation, the belief-weighted action
  toward the goals.

The feedback is -K(tau) (x_hat - x_g): the predicted deviation (``IntentEstimate.offset``), since
the phase waypoint is where the user's input leads within one step. Its weight is ``pull`` times
a Gaussian basin in the distance to the trajectory, exactly 0 beyond ``BASIN_CUTOFF`` widths, so
a user who leaves is let go and another candidate can take over (the paper's recovery).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.intent import IntentEstimate, IntentMode
from mjassist.assistance.lqr import GainTable
from mjassist.assistance.spatial_trajectory import SpatialTrajectoryBank
from mjassist.assistance.trajectory import TrajectoryBank
from mjassist.checks import brief as _brief
from mjassist.checks import real as _real
from mjassist.errors import InvalidTypeError
from mjassist.names import Mode

BASIN_CUTOFF = 3.0  # basin widths beyond which the weight is exactly 0
MAX_PULL = 100.0  # beyond this the feedback saturates the servos anyway (K ~ 1-1.6 1/s)


@dataclass(frozen=True)
class ArbitrationSetup:
    """What an arbitration reads, fixed for an assistant's life: the ``bank`` (m candidates), its
    ``gains``, ``pull`` in [0, MAX_PULL] (assistance strength), ``basin_m`` > 0 (m, the basin's
    width) and ``blend_margin`` >= 0 (the lead ``blend`` needs before it acts)."""

    bank: TrajectoryBank | SpatialTrajectoryBank
    gains: GainTable
    pull: float = 1.0
    basin_m: float = 0.03
    blend_margin: float = 0.3

    def __post_init__(self) -> None:
        if not isinstance(self.bank, TrajectoryBank | SpatialTrajectoryBank):
            raise InvalidTypeError(
                f"bank must be a TrajectoryBank or SpatialTrajectoryBank; got {type(self.bank).__name__}"
            )
        if not isinstance(self.gains, GainTable):
            raise InvalidTypeError(f"gains must be a GainTable; got {type(self.gains).__name__}")
        object.__setattr__(self, "pull", _real("pull", self.pull, lo=0.0, hi=MAX_PULL))
        object.__setattr__(self, "basin_m", _real("basin_m", self.basin_m, lo=0.0, lo_open=True))
        object.__setattr__(self, "blend_margin", _real("blend_margin", self.blend_margin, lo=0.0))


class Arbitration(ABC):
    """One mode's rule. Subclasses set ``intent``: the estimate they read (None: they need none,
    and the user drives the hand, theta and fingers included, as in manual mode)."""

    intent: ClassVar[IntentMode | None]

    def __init__(self, setup: ArbitrationSetup) -> None:
        self.setup = setup

    @abstractmethod
    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        """The (2,) velocity to command (m/s, before the servos' clip) and the assistance weight
        (>= 0; 0 lets go) from the user's (2,) ``velocity`` (m/s), this step's estimate (None iff
        ``intent`` is None) and the ``selected`` candidate (-1 for none; the assistant may have
        overridden ``est.selected``). Called once per step; must not change its inputs."""


class ManualArbitration(Arbitration):
    """Pass-through: the user's velocity, no assistance."""

    intent = None

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        return velocity, 0.0


class LqrFilterArbitration(Arbitration):
    """Only the selected candidate acts: the user's velocity plus its LQR feedback, weighted by
    ``pull`` times its basin. Subclasses choose the selection rule (``intent``)."""

    def __init__(self, setup: ArbitrationSetup) -> None:
        super().__init__(setup)
        # Read once here, not per step: the hot path uses scalars, not the whole bank.
        self._k_pos, self._k_last = setup.gains.k_pos, len(setup.gains) - 1
        self._pull, self._basin_m = setup.pull, setup.basin_m

    def _feedback(self, est: IntentEstimate, selected: int) -> tuple[float, float, float]:
        """Candidate ``selected``'s feedback -K (x_hat - x_g) (m/s, x and z) and basin weight in [0, 1]."""
        steps = int(est.steps_to_go[selected])
        gain = -float(self._k_pos[min(max(steps, 0), self._k_last)])
        ex, ez = est.offset[selected].tolist()
        d = float(est.distance_m[selected]) / self._basin_m
        basin = math.exp(-0.5 * d * d) if d < BASIN_CUTOFF else 0.0
        return gain * ex, gain * ez, basin

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        assert est is not None  # intent is set: the assistant always passes one
        fx, fz, basin = self._feedback(est, selected)
        weight = self._pull * basin
        ux, uz = velocity.tolist()
        return np.array([ux + weight * fx, uz + weight * fz]), weight


class PaperArbitration(LqrFilterArbitration):
    """The LQR filter on the paper's selection rule as written (kept for comparison)."""

    intent = IntentMode.PAPER


class GreedyArbitration(LqrFilterArbitration):
    """The LQR filter on the corrected greedy selection."""

    intent = IntentMode.GREEDY


class BlendArbitration(LqrFilterArbitration):
    """Predict-then-blend: (1 - alpha) user + alpha robot, robot = the selected trajectory's
    velocity plus its feedback; alpha = min(1, pull lead) basin once the top candidate leads the
    runner-up by ``blend_margin`` (lead = 1 - c1 / c2), else 0 (pass-through)."""

    intent = IntentMode.GREEDY

    def __init__(self, setup: ArbitrationSetup) -> None:
        super().__init__(setup)
        self._velocities, self._margin = setup.bank.velocities, setup.blend_margin

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        assert est is not None  # intent is set: the assistant always passes one
        fx, fz, basin = self._feedback(est, selected)
        lead = _lead(est.costs)
        alpha = min(1.0, self._pull * lead) * basin
        alpha = alpha if lead >= self._margin else 0.0
        gx, gz = self._velocities[selected, int(est.phase[selected])].tolist()
        ux, uz = velocity.tolist()
        keep = 1.0 - alpha
        return np.array([keep * ux + alpha * (gx + fx), keep * uz + alpha * (gz + fz)]), alpha


class BayesArbitration(Arbitration):
    """Every candidate's feedback at once, each weighted by pull x belief x basin; the weight is
    their sum (up to ``pull``)."""

    intent = IntentMode.BAYES

    def __init__(self, setup: ArbitrationSetup) -> None:
        super().__init__(setup)
        self._k_pos, self._k_last = setup.gains.k_pos, len(setup.gains) - 1
        self._pull, self._basin_m = setup.pull, setup.basin_m
        # Gains at least as long as the bank (as the assistant solves them): steps to go never
        # pass the table's end, and np.minimum(steps, k_last) would change nothing.
        self._clip_steps = self._k_last < setup.bank.apertures.shape[1] - 1

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        assert est is not None  # intent is set: the assistant always passes one
        d = est.distance_m / self._basin_m
        # basin = exp(-d^2 / 2), exactly 0 from BASIN_CUTOFF on: (-0.5 d) d, as written out once.
        basin = np.multiply(d, -0.5)
        basin *= d
        np.exp(basin, out=basin)
        basin *= d < BASIN_CUTOFF
        # pull x belief x basin; a pull of 1 multiplies nothing (1.0 * x is x, bit for bit).
        w = est.belief * basin if self._pull == 1.0 else self._pull * est.belief * basin
        weight = float(w.sum())
        steps = est.steps_to_go
        w *= self._k_pos[np.minimum(steps, self._k_last) if self._clip_steps else steps]
        # sum_k w_k K_k (x_hat_k - x_g,k). Taken as one complex dot product (x + i z), as v0.2
        # did: a real (m,) @ (m, 2) sums in another order and moves results in the last bit.
        pull = complex(w @ est.offset.view(np.complex128)[:, 0])
        ux, uz = velocity.tolist()
        return np.array([ux - pull.real, uz - pull.imag]), weight


class HindsightArbitration(Arbitration):
    """Javdani et al.'s hindsight optimisation as a peer baseline: the belief-weighted action
    toward the goals, sum_g b_g u*_g with u*_g = u_g(phase) - K(tau) (x_hat - x_g) (each goal's
    trajectory velocity plus its LQR feedback), blended with the user's velocity by
    alpha = pull x confidence, confidence = (b_max - 1/m) / (1 - 1/m): the user drives while the
    belief is uniform, the assistance acts as it concentrates (alpha is the weight)."""

    intent = IntentMode.HINDSIGHT

    def __init__(self, setup: ArbitrationSetup) -> None:
        super().__init__(setup)
        self._k_pos, self._k_last = setup.gains.k_pos, len(setup.gains) - 1
        self._velocities, self._pull = setup.bank.velocities, setup.pull
        self._rows = np.arange(len(setup.bank))

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        assert est is not None  # intent is set: the assistant always passes one
        m = len(est.belief)
        gain = self._k_pos[np.minimum(est.steps_to_go, self._k_last)]  # (m,) 1/s
        goal_velocity = self._velocities[self._rows, est.phase] - gain[:, None] * est.offset  # (m, 2)
        robot = est.belief @ goal_velocity
        confidence = (float(est.belief.max()) - 1.0 / m) / (1.0 - 1.0 / m) if m > 1 else 1.0
        alpha = min(1.0, self._pull * max(0.0, confidence))
        return (1.0 - alpha) * velocity + alpha * robot, alpha


ARBITRATIONS: dict[Mode, type[Arbitration]] = {
    Mode.MANUAL: ManualArbitration,
    Mode.PAPER: PaperArbitration,
    Mode.GREEDY: GreedyArbitration,
    Mode.BAYES: BayesArbitration,
    Mode.BLEND: BlendArbitration,
    Mode.HINDSIGHT: HindsightArbitration,
}


def checked_arbitration(arbitration: object) -> type[Arbitration]:
    """``arbitration`` if it is an Arbitration subclass whose ``intent`` is an IntentMode or None;
    InvalidTypeError otherwise."""
    if not (isinstance(arbitration, type) and issubclass(arbitration, Arbitration)):
        raise InvalidTypeError(
            f"arbitration must be an Arbitration subclass or None; got {_brief(arbitration)}"
        )
    intent = getattr(arbitration, "intent", "missing")
    if not (intent is None or isinstance(intent, IntentMode)):
        raise InvalidTypeError(
            f"{arbitration.__name__}.intent must be an IntentMode or None (no estimate); got {_brief(intent)}"
        )
    return arbitration


def _lead(costs: FloatArray) -> float:
    """How far the cheapest candidate leads the runner-up: 1 - c1 / c2 in [0, 1]."""
    if len(costs) < 2:
        return 1.0
    c1, c2 = np.partition(costs, 1)[:2]
    return float(1.0 - c1 / c2) if c2 > 0 else 0.0
