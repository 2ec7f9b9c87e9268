"""LTV-LQR gains against the closed-form solution of the scalar Riccati equation."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from mjassist.assistance.lqr import (
    PAPER_SCHEDULE,
    CostSchedule,
    closed_form_gain,
    riccati_continuous,
    riccati_discrete,
    solve_gains,
)
from mjassist.errors import InvalidArgumentError, NumericalError

SCHEDULES = [PAPER_SCHEDULE, CostSchedule(q_pos=2.0, r_vel=0.5, decay_per_s=0.5, terminal_pos=3.0)]


@pytest.mark.parametrize("schedule", SCHEDULES)
def test_continuous_riccati_matches_the_closed_form(schedule: CostSchedule) -> None:
    taus = np.linspace(0.0, 8.0, 161)
    np.testing.assert_allclose(
        riccati_continuous(schedule, taus), closed_form_gain(schedule, taus), atol=1e-6
    )


def test_paper_gain_rises_from_one_to_the_golden_ratio() -> None:
    k = closed_form_gain(PAPER_SCHEDULE, np.array([0.0, 1.0, 20.0]))
    assert k[0] == pytest.approx(1.0)
    assert 1.0 < k[1] < k[2]
    assert k[2] == pytest.approx((1.0 + np.sqrt(5.0)) / 2.0, abs=1e-9)
    # The closed form satisfies dK/dtau = 1 + K - K^2 (y = p e^tau, K = y for q = r = e^-tau).
    tau = np.linspace(0.1, 3.0, 30)
    h = 1e-6
    dk = (closed_form_gain(PAPER_SCHEDULE, tau + h) - closed_form_gain(PAPER_SCHEDULE, tau - h)) / (2 * h)
    kk = closed_form_gain(PAPER_SCHEDULE, tau)
    np.testing.assert_allclose(dk, 1.0 + kk - kk**2, atol=1e-6)


@pytest.mark.parametrize("schedule", SCHEDULES)
def test_discrete_recursion_converges_at_first_order(schedule: CostSchedule) -> None:
    horizon = 4.0
    errors = []
    for dt in (0.04, 0.02, 0.01, 0.005):
        n = round(horizon / dt) + 1
        k = riccati_discrete(schedule, dt, n)
        tau = np.arange(n) * dt
        errors.append(np.max(np.abs(k[1:] - closed_form_gain(schedule, tau[1:]))))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 2.0, rtol=0.1)
    assert errors[-1] < 0.02


def test_gain_table_is_diagonal_in_x_and_z_with_a_zero_theta_column() -> None:
    table = solve_gains(PAPER_SCHEDULE, 0.04, 200)
    K = table.K
    assert K.shape == (200, 2, 3)
    np.testing.assert_array_equal(K[:, :, 2], 0.0)
    np.testing.assert_array_equal(K[:, 0, 1], 0.0)
    np.testing.assert_array_equal(K[:, 1, 0], 0.0)
    np.testing.assert_array_equal(K[:, 0, 0], K[:, 1, 1])
    assert np.all((table.k_pos >= 0.95) & (table.k_pos <= 1.62))
    # Indexing by steps to go, clipped to the table.
    assert table.gain(500) == table.k_pos[-1] and table.gain(-3) == table.k_pos[0]


def test_sampled_closed_loop_converges_to_the_trajectory() -> None:
    """e+ = (1 - K dt) e along a 4 s reach from a 2 cm error: contracts every step."""
    dt, n = 0.04, 101
    table = solve_gains(PAPER_SCHEDULE, dt, n)
    e = np.array([0.02, -0.01])
    norms = []
    for steps_to_go in range(n - 1, -1, -1):
        e = e - dt * table.gain(steps_to_go) * e
        norms.append(np.linalg.norm(e))
    assert np.all(np.diff(norms) < 0) and norms[-1] < 0.02 * 0.01


def test_unstable_or_bad_schedules_raise() -> None:
    with pytest.raises(NumericalError, match="not finite"):
        solve_gains(CostSchedule(terminal_pos=0.0, decay_per_s=1e5), 0.04, 50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an error, not a RuntimeWarning as well
        with pytest.raises(NumericalError, match="closed-form gain is not finite"):
            closed_form_gain(CostSchedule(q_pos=1e300, r_vel=1e300, decay_per_s=1e10), [0.0, 1.0])
    with pytest.raises(InvalidArgumentError, match="r_vel"):
        CostSchedule(r_vel=0.0)
    with pytest.raises(InvalidArgumentError, match="q_pos"):
        CostSchedule(q_pos=float("nan"))
    with pytest.raises(InvalidArgumentError, match="dt_s"):
        riccati_discrete(PAPER_SCHEDULE, 0.0, 10)
