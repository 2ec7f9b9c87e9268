"""Arbitration in 3D: the planar rules (``arbitration``) on (3,) velocities and (m, 3) offsets.

The rules and their meaning are the planar module's: ``manual`` passes the input through, the
LQR filter (``paper``, ``greedy``) adds the selected candidate's feedback -K(tau) x_hat weighted
by pull x basin, ``blend`` is predict-then-blend, ``bayes`` sums every candidate's feedback
weighted by the belief, ``hindsight`` is the belief-weighted action toward the goals. Manual and
hindsight are written dimension-free in the planar module and used as they are; the other three
are written there for (x, z) in complex arithmetic (bit-for-bit with the study's results), so
they are restated here on real vectors.
"""

from __future__ import annotations

import math

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.assistance.arbitration import (
    BASIN_CUTOFF,
    Arbitration,
    ArbitrationSetup,
    HindsightArbitration,
    ManualArbitration,
    _lead,
)
from mjassist.assistance.intent import IntentEstimate, IntentMode
from mjassist.names import Mode


def basin_weight(distance_m: float, basin_m: float) -> float:
    """exp(-d^2 / 2 w^2), exactly 0 from ``BASIN_CUTOFF`` widths on."""
    d = distance_m / basin_m
    return math.exp(-0.5 * d * d) if d < BASIN_CUTOFF else 0.0


class SpatialLqrFilter(Arbitration):
    """Only the selected candidate acts: the user's velocity plus its LQR feedback, weighted by
    ``pull`` times its basin."""

    def __init__(self, setup: ArbitrationSetup) -> None:
        super().__init__(setup)
        self._k_pos, self._k_last = setup.gains.k_pos, len(setup.gains) - 1
        self._pull, self._basin_m = setup.pull, setup.basin_m

    def _feedback(self, est: IntentEstimate, selected: int) -> tuple[FloatArray, float]:
        """Candidate ``selected``'s feedback -K x_hat (3,) m/s and its basin weight in [0, 1]."""
        steps = int(est.steps_to_go[selected])
        gain = float(self._k_pos[min(max(steps, 0), self._k_last)])
        basin = basin_weight(float(est.distance_m[selected]), self._basin_m)
        return -gain * est.offset[selected], basin

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        assert est is not None  # intent is set: the assistant always passes one
        feedback, basin = self._feedback(est, selected)
        weight = self._pull * basin
        return velocity + weight * feedback, weight


class SpatialPaperArbitration(SpatialLqrFilter):
    """The LQR filter on the paper's selection rule as written (kept for comparison)."""

    intent = IntentMode.PAPER


class SpatialGreedyArbitration(SpatialLqrFilter):
    """The LQR filter on the corrected greedy selection."""

    intent = IntentMode.GREEDY


class SpatialBlendArbitration(SpatialLqrFilter):
    """Predict-then-blend: (1 - alpha) user + alpha robot, robot = the selected trajectory's
    velocity plus its feedback; alpha = min(1, pull lead) basin once the top candidate leads the
    runner-up by ``blend_margin``, else 0."""

    intent = IntentMode.GREEDY

    def __init__(self, setup: ArbitrationSetup) -> None:
        super().__init__(setup)
        self._velocities, self._margin = setup.bank.velocities, setup.blend_margin

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        assert est is not None  # intent is set: the assistant always passes one
        feedback, basin = self._feedback(est, selected)
        lead = _lead(est.costs)
        alpha = min(1.0, self._pull * lead) * basin if lead >= self._margin else 0.0
        robot = self._velocities[selected, int(est.phase[selected])] + feedback
        return (1.0 - alpha) * velocity + alpha * robot, alpha


class SpatialBayesArbitration(Arbitration):
    """Every candidate's feedback at once, each weighted by pull x belief x basin; the weight is
    their sum (up to ``pull``)."""

    intent = IntentMode.BAYES

    def __init__(self, setup: ArbitrationSetup) -> None:
        super().__init__(setup)
        self._k_pos, self._k_last = setup.gains.k_pos, len(setup.gains) - 1
        self._pull, self._basin_m = setup.pull, setup.basin_m

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        assert est is not None  # intent is set: the assistant always passes one
        d = est.distance_m / self._basin_m
        basin = np.exp(-0.5 * d * d) * (d < BASIN_CUTOFF)
        w = self._pull * est.belief * basin
        weight = float(w.sum())
        w = w * self._k_pos[np.minimum(est.steps_to_go, self._k_last)]
        return velocity - w @ est.offset, weight


SPATIAL_ARBITRATIONS: dict[Mode, type[Arbitration]] = {
    Mode.MANUAL: ManualArbitration,
    Mode.PAPER: SpatialPaperArbitration,
    Mode.GREEDY: SpatialGreedyArbitration,
    Mode.BAYES: SpatialBayesArbitration,
    Mode.BLEND: SpatialBlendArbitration,
    Mode.HINDSIGHT: HindsightArbitration,
}
