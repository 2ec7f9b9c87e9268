"""Arbitration behind one interface: the registry gives each mode its class, a new class plugs in
without a new branch, and each rule does what it says on hand-made estimates (known truth);
closed-loop behaviour of the modes is tests/test_assist.py's."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from test_api_validation import BANK, START

from mjassist.arrays import FloatArray
from mjassist.assistance.arbitration import (
    ARBITRATIONS,
    BASIN_CUTOFF,
    Arbitration,
    ArbitrationSetup,
    BayesArbitration,
    BlendArbitration,
    GreedyArbitration,
    HindsightArbitration,
    LqrFilterArbitration,
    ManualArbitration,
    PaperArbitration,
    _lead,
)
from mjassist.assistance.assist import Assistant, Mode
from mjassist.assistance.command import UserInput
from mjassist.assistance.intent import IntentEstimate, IntentMode
from mjassist.assistance.lqr import PAPER_SCHEDULE, solve_gains
from mjassist.assistance.trajectory import TrajectoryBank
from mjassist.errors import InvalidArgumentError, InvalidTypeError

U = np.array([0.06, -0.08])  # m/s, the user's velocity in the hand-made steps


@functools.cache
def setup(pull: float = 1.0, basin_m: float = 0.03, blend_margin: float = 0.3) -> ArbitrationSetup:
    gains = solve_gains(PAPER_SCHEDULE, BANK.dt_s, BANK.states.shape[1])
    return ArbitrationSetup(BANK, gains, pull, basin_m, blend_margin)


def estimate(
    costs: list[float],
    *,
    distance_m: list[float] | None = None,
    offset: list[complex] | None = None,  # (x, z) of each candidate's offset, written as x + i z
    steps: list[int] | None = None,
    phase: list[int] | None = None,
    belief: list[float] | None = None,
) -> IntentEstimate:
    """A hand-made estimate over the three candidates of BANK, candidate 0 selected."""
    m = len(costs)
    return IntentEstimate(
        costs=np.array(costs),
        belief=np.array(belief if belief is not None else np.eye(m)[0]),
        selected=0,
        phase=np.array(phase if phase is not None else [5] * m),
        steps_to_go=np.array(steps if steps is not None else [20] * m),
        distance_m=np.array(distance_m if distance_m is not None else [0.0] * m),
        offset=np.array([[z.real, z.imag] for z in (offset if offset is not None else [0j] * m)]),
    )


def test_the_registry_gives_every_mode_its_class_and_the_assistant_uses_it() -> None:
    expected = {
        Mode.MANUAL: (ManualArbitration, None),
        Mode.PAPER: (PaperArbitration, IntentMode.PAPER),
        Mode.GREEDY: (GreedyArbitration, IntentMode.GREEDY),
        Mode.BAYES: (BayesArbitration, IntentMode.BAYES),
        Mode.BLEND: (BlendArbitration, IntentMode.GREEDY),
        Mode.HINDSIGHT: (HindsightArbitration, IntentMode.HINDSIGHT),
    }
    assert set(ARBITRATIONS) == set(Mode)
    for mode, (cls, intent) in expected.items():
        assert ARBITRATIONS[mode] is cls and cls.intent is intent
        assistant = Assistant(BANK, mode.value)
        assert type(assistant.arbitration) is cls
        estimator = assistant.estimator
        assert estimator is None if intent is None else (estimator is not None and estimator.mode is intent)
    # Paper and greedy are one filter on two selection rules.
    assert issubclass(PaperArbitration, LqrFilterArbitration)
    assert issubclass(GreedyArbitration, LqrFilterArbitration)
    # No candidates: every assisted mode falls back to the manual class.
    assert type(Assistant(TrajectoryBank.empty(), "bayes").arbitration) is ManualArbitration


class Halt(Arbitration):
    """A test rule: stop the hand whatever the user does, at half weight, recording its calls."""

    intent = IntentMode.GREEDY
    calls: list[tuple[IntentEstimate | None, int]]

    def __init__(self, setup: ArbitrationSetup) -> None:
        super().__init__(setup)
        self.calls = []

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        self.calls.append((est, selected))
        return np.zeros(2), 0.5


def test_a_new_rule_is_a_new_class_plugged_in_without_a_branch() -> None:
    assistant = Assistant(BANK, "greedy", arbitration=Halt)
    rule = assistant.arbitration
    assert isinstance(rule, Halt) and rule.setup.bank is BANK
    assistant.reset(START, 0.1)
    theta = [START[2]]
    for i in range(5):
        command, info = assistant.step(START, BANK.velocities[2, i])
        est, selected = rule.calls[-1]
        assert est is not None and est.costs is info.costs and selected == info.selected == 2
        np.testing.assert_array_equal(command.velocity, 0.0)
        assert info.weight == 0.5 and info.mode is Mode.GREEDY
        assert ("engage" in info.events) == (i == 0)
        theta.append(command.theta_rad)
    assert len(rule.calls) == 5
    # What every assisted mode shares still applies: while it assists, the system sets theta to
    # the selected trajectory's at the phase (candidate 2 turns toward -0.4 rad).
    assert theta[-1] == BANK.states[2, info.phase[2], 2] < 0.0


def test_the_registry_can_be_extended(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(ARBITRATIONS, Mode.BLEND, Halt)
    assistant = Assistant(BANK, "blend")
    assert isinstance(assistant.arbitration, Halt)
    command, info = assistant.step(START, U)
    assert info.weight == 0.5 and np.all(command.velocity == 0.0) and info.events == ("engage",)


def test_a_rule_without_an_estimate_leaves_the_hand_to_the_user() -> None:
    class Slow(Arbitration):
        intent = None

        def arbitrate(
            self, velocity: FloatArray, est: IntentEstimate | None, selected: int
        ) -> tuple[FloatArray, float]:
            assert est is None and selected == -1
            return 0.5 * velocity, 0.0

    assistant = Assistant(BANK, "manual", arbitration=Slow)
    assert assistant.estimator is None
    assistant.reset(START, 0.1)
    command, info = assistant.step(START, UserInput(U, rotate_rad_s=1.0, close=True))
    np.testing.assert_array_equal(command.velocity, 0.5 * U)
    assert command.theta_rad == pytest.approx(BANK.dt_s) and command.closing and info.events == ("close",)


def test_a_bad_arbitration_is_refused_naming_it() -> None:
    class NoIntent(LqrFilterArbitration):  # the filter without a selection rule
        pass

    for bad, match in [
        (GreedyArbitration(setup()), "must be an Arbitration subclass"),
        (dict, "must be an Arbitration subclass"),
        ("greedy", "must be an Arbitration subclass"),
        (NoIntent, "NoIntent.intent must be an IntentMode or None"),
    ]:
        with pytest.raises(InvalidTypeError, match=match):
            Assistant(BANK, "greedy", arbitration=bad)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="abstract"):
        Arbitration(setup())  # type: ignore[abstract]
    with pytest.raises(InvalidArgumentError, match="pull must be in"):
        ArbitrationSetup(BANK, setup().gains, pull=-1.0)
    with pytest.raises(InvalidTypeError, match="gains must be a GainTable"):
        ArbitrationSetup(BANK, None)  # type: ignore[arg-type]


def test_manual_passes_the_input_through() -> None:
    velocity, weight = ManualArbitration(setup()).arbitrate(U, None, -1)
    assert velocity is U and weight == 0.0


@pytest.mark.parametrize("cls", [PaperArbitration, GreedyArbitration])
def test_the_filter_adds_the_selected_candidates_feedback_weighted_by_its_basin(cls: type) -> None:
    s = setup(pull=0.7)
    k = s.gains.k_pos
    offset = [0.004 - 0.003j, 0.02 + 0.0j, -0.01j]
    rule = cls(s)
    # On the trajectory (no deviation): the input passes, the weight is the whole pull.
    velocity, weight = rule.arbitrate(U, estimate([1.0, 2.0, 3.0]), 0)
    np.testing.assert_array_equal(velocity, U)
    assert weight == pytest.approx(0.7)
    # 5 mm off: u - pull exp(-d^2 / 2 basin^2) K(steps) e, only candidate 1's (the selected).
    est = estimate([2.0, 1.0, 3.0], distance_m=[0.0, 0.005, 0.0], offset=offset, steps=[20, 12, 20])
    velocity, weight = rule.arbitrate(U, est, 1)
    w = 0.7 * math.exp(-0.5 * (0.005 / 0.03) ** 2)
    np.testing.assert_allclose(velocity, U - w * k[12] * np.array([0.02, 0.0]), rtol=1e-12)
    assert weight == pytest.approx(w, rel=1e-12)
    # Steps to go beyond the table use its last gain.
    far_steps = estimate([1.0, 2.0, 3.0], offset=offset, steps=[10**6, 0, 0])
    np.testing.assert_allclose(
        rule.arbitrate(U, far_steps, 0)[0], U - 0.7 * k[-1] * np.array([0.004, -0.003]), rtol=1e-12
    )
    # Beyond BASIN_CUTOFF widths the user is let go: weight exactly 0, the input exactly passes.
    gone = estimate([1.0, 2.0, 3.0], distance_m=[BASIN_CUTOFF * 0.03, 0.0, 0.0], offset=offset)
    velocity, weight = rule.arbitrate(U, gone, 0)
    assert weight == 0.0
    np.testing.assert_array_equal(velocity, U)


class Spy(GreedyArbitration):
    """The greedy rule, remembering what it was given."""

    def arbitrate(
        self, velocity: FloatArray, est: IntentEstimate | None, selected: int
    ) -> tuple[FloatArray, float]:
        self.seen = (velocity, est, selected)
        return super().arbitrate(velocity, est, selected)


def test_greedy_acts_on_the_lowest_cost_candidate_alone() -> None:
    """In the loop every step's selection is the argmin of its costs, and what the rule commands
    depends on that candidate only: scrambling the others' deviations changes nothing."""
    assistant = Assistant(BANK, "greedy", arbitration=Spy)
    rule = assistant.arbitration
    assert isinstance(rule, Spy)
    pose = START.copy()
    assistant.reset(pose, 0.1)
    rng = np.random.default_rng(0)
    for i in range(30):
        command, info = assistant.step(pose, BANK.velocities[i // 10, 2] + rng.normal(0.0, 0.02, 2))
        velocity, est, selected = rule.seen
        assert est is not None and selected == info.selected == int(np.argmin(info.costs))
        others = np.arange(len(BANK)) != selected
        offset, distance = est.offset.copy(), est.distance_m.copy()
        offset[others], distance[others] = [0.05, 0.05], 0.0
        scrambled = dataclasses.replace(est, offset=offset, distance_m=distance)
        np.testing.assert_array_equal(
            rule.arbitrate(velocity, scrambled, selected)[0], rule.arbitrate(velocity, est, selected)[0]
        )
        pose = np.array([*(pose[:2] + command.velocity * BANK.dt_s), command.theta_rad])
    assert len(set(assistant.estimator.phase)) > 1  # type: ignore[union-attr]  # it moved on


def test_bayes_weights_every_candidates_feedback_by_its_belief() -> None:
    s = setup(pull=0.5)
    k = s.gains.k_pos
    rule = BayesArbitration(s)
    offset = [0.004 - 0.003j, 0.002 + 0.001j, -0.01j]
    distance = [0.005, 0.0022, 0.01]
    belief = [0.6, 0.3, 0.1]
    est = estimate([1.0, 2.0, 3.0], distance_m=distance, offset=offset, steps=[20, 12, 5], belief=belief)
    velocity, weight = rule.arbitrate(U, est, 0)
    w = 0.5 * np.array(belief) * np.exp(-0.5 * (np.array(distance) / 0.03) ** 2)
    pull = (w * k[[20, 12, 5]]) @ np.array(offset)
    np.testing.assert_allclose(velocity, U - [pull.real, pull.imag], rtol=1e-12)
    assert weight == pytest.approx(w.sum(), rel=1e-12) and weight <= 0.5
    # A certain belief is the greedy filter on that candidate.
    one_hot = estimate([1.0, 2.0, 3.0], distance_m=distance, offset=offset, steps=[20, 12, 5])
    greedy = GreedyArbitration(s).arbitrate(U, one_hot, 0)
    np.testing.assert_allclose(rule.arbitrate(U, one_hot, 0)[0], greedy[0], rtol=1e-12)
    assert rule.arbitrate(U, one_hot, 0)[1] == pytest.approx(greedy[1])


def test_blend_passes_the_input_through_until_one_candidate_leads_by_the_margin() -> None:
    rule = BlendArbitration(setup(pull=1.0, blend_margin=0.3))
    u_g = BANK.velocities[0, 5]
    # Lead 1 - 1/1.2 = 0.17 < 0.3: pass-through, exactly.
    velocity, alpha = rule.arbitrate(U, estimate([1.0, 1.2, 5.0]), 0)
    assert alpha == 0.0
    np.testing.assert_array_equal(velocity, U)
    # Lead 1 - 1/2 = 0.5 >= 0.3: alpha = min(1, pull lead) basin = 0.5 on the trajectory, and the
    # command is (1 - alpha) user + alpha (u_g + feedback), feedback 0 on the trajectory.
    velocity, alpha = rule.arbitrate(U, estimate([2.0, 1.0, 4.0]), 0)
    assert alpha == pytest.approx(0.5)
    np.testing.assert_allclose(velocity, 0.5 * U + 0.5 * u_g, rtol=1e-12)
    # A strong pull saturates alpha at the basin: the robot's velocity alone.
    strong = BlendArbitration(setup(pull=10.0, blend_margin=0.3))
    velocity, alpha = strong.arbitrate(U, estimate([1.0, 4.0, 5.0]), 0)
    assert alpha == 1.0
    np.testing.assert_allclose(velocity, u_g, rtol=1e-12)


def test_lead_of_the_cheapest_candidate() -> None:
    assert _lead(np.array([3.0, 1.0, 2.0])) == pytest.approx(0.5)
    assert _lead(np.array([1.0, 1.0])) == 0.0
    assert _lead(np.array([0.0, 0.0, 1.0])) == 0.0  # no runner-up cost: no lead
    assert _lead(np.array([7.0])) == 1.0  # a single candidate leads by definition
