"""Finite-horizon LTV-LQR gains for reach trajectories (the paper's section II-C).

State x = (x, z, theta), control u = (xdot, zdot): a single integrator x' = B u with
B = [[1, 0], [0, 1], [0, 0]], linearised about each trajectory (it is already linear). theta is
not controllable by u (the system sets it from the trajectory), so its column of K is zero.

Costs depend on the *time to go* tau (s, counted back from the trajectory's end; tau = 0 is the
terminal weight): Q(tau) = diag(q_pos e^(-lambda tau), q_pos e^(-lambda tau), q_theta) and
R(tau) = diag(r_vel e^(-lambda tau), r_vel e^(-lambda tau)); the paper's schedule is q_pos =
q_theta = r_vel = 1, lambda = 1 per second. Because the costs depend on tau alone, every
trajectory shares one gain table indexed by steps to go: the whole bank is solved at once.

With P = diag(p, p, p_theta) the Riccati equation dP/dtau = Q - P B R^-1 B^T P splits per axis into
dp/dtau = q(tau) - p^2 / r(tau), and K = p / r. For the exponential schedule y = p e^(lambda tau)
obeys dy/dtau = q_pos + lambda y - y^2 / r_vel, which has a closed form (``closed_form_gain``):
for the paper's numbers K rises from 1 at the goal to the golden ratio 1.618 far from it.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.errors import InvalidArgumentError, InvalidTypeError, NumericalError

MAX_GAIN_STEPS = 100_000  # gain table length: 4000 s at 25 Hz (reaches are a few hundred steps)


def _real(name: str, value: object) -> float:
    """``value`` as a float; InvalidTypeError for non-numbers and bools (range checked by callers)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InvalidTypeError(
            f"{name} must be a real number; got {_brief(value)} of type {type(value).__name__}"
        )
    try:
        return float(value)
    except OverflowError:  # an int beyond float range
        return np.inf


def _times(name: str, tau_s: ArrayLike) -> FloatArray:
    """Times to go as a float64 array of real numbers, none NaN or negative."""
    try:
        given = np.asarray(tau_s)
    except (TypeError, ValueError) as err:
        raise InvalidTypeError(
            f"{name} must be an array of real times to go (s); got {_brief(tau_s)}"
        ) from err
    if given.dtype.kind not in "iuf":
        raise InvalidTypeError(f"{name} must be real times to go (s); got dtype {given.dtype}")
    taus = given.astype(np.float64, copy=False)
    if np.any(np.isnan(taus)) or np.any(taus < 0.0):
        raise InvalidArgumentError(f"{name} must be times to go >= 0 s (not NaN); got {_brief(tau_s)}")
    return taus


def _check_schedule(schedule: object) -> None:
    if not isinstance(schedule, CostSchedule):
        raise InvalidTypeError(f"schedule must be a CostSchedule; got {type(schedule).__name__}")


def _check_dt(dt_s: object) -> float:
    dt = _real("dt_s", dt_s)
    if not (np.isfinite(dt) and 0.0 < dt <= 1.0):
        raise InvalidArgumentError(f"dt_s must be in (0, 1] s; got {_brief(dt_s)}")
    return dt


def _check_steps(n_steps: object, lo: int) -> int:
    if isinstance(n_steps, bool | np.bool_) or not isinstance(n_steps, int | np.integer):
        raise InvalidTypeError(
            f"n_steps must be an int; got {_brief(n_steps)} of type {type(n_steps).__name__}"
        )
    if not lo <= n_steps <= MAX_GAIN_STEPS:
        raise InvalidArgumentError(f"n_steps must be in [{lo}, {MAX_GAIN_STEPS}]; got {_brief(n_steps)}")
    return int(n_steps)


@dataclass(frozen=True)
class CostSchedule:
    """Q(tau), R(tau) as above; ``decay_per_s`` is lambda (1/s, tau in seconds); ``terminal_pos``
    the terminal position weight (default q_pos, the paper's Q(0))."""

    q_pos: float = 1.0
    q_theta: float = 1.0
    r_vel: float = 1.0
    decay_per_s: float = 1.0
    terminal_pos: float | None = None

    def __post_init__(self) -> None:
        for name in ("q_pos", "r_vel"):
            v = _real(name, getattr(self, name))
            if not (np.isfinite(v) and v > 0.0):
                raise InvalidArgumentError(
                    f"{name} must be finite and > 0; got {_brief(getattr(self, name))}"
                )
        for name in ("q_theta", "decay_per_s"):
            v = _real(name, getattr(self, name))
            if not (np.isfinite(v) and v >= 0.0):
                raise InvalidArgumentError(
                    f"{name} must be finite and >= 0; got {_brief(getattr(self, name))}"
                )
        if self.terminal_pos is not None:
            v = _real("terminal_pos", self.terminal_pos)
            if not (np.isfinite(v) and v >= 0):
                raise InvalidArgumentError(
                    f"terminal_pos must be finite and >= 0 (or None); got {_brief(self.terminal_pos)}"
                )

    @property
    def p_final(self) -> float:
        return self.q_pos if self.terminal_pos is None else float(self.terminal_pos)

    def Q(self, tau_s: ArrayLike) -> FloatArray:
        """(..., 3) diagonal of Q at time to go ``tau_s``."""
        tau = np.asarray(tau_s, float)
        q = self.q_pos * np.exp(-self.decay_per_s * tau)
        return np.stack([q, q, np.full_like(q, self.q_theta)], -1)

    def R(self, tau_s: ArrayLike) -> FloatArray:
        """(..., 2) diagonal of R at time to go ``tau_s``."""
        r = self.r_vel * np.exp(-self.decay_per_s * np.asarray(tau_s, float))
        return np.stack([r, r], -1)


PAPER_SCHEDULE = CostSchedule()


def closed_form_gain(schedule: CostSchedule, tau_s: ArrayLike) -> FloatArray:
    """K(tau) (...,) of the continuous Riccati equation for the exponential schedule, exactly, at
    times to go ``tau_s`` >= 0 (inf gives the limit). NumericalError if the schedule's numbers
    overflow."""
    _check_schedule(schedule)
    taus = _times("tau_s", tau_s)
    q, r, lam, y0 = schedule.q_pos, schedule.r_vel, schedule.decay_per_s, schedule.p_final
    # numbers large enough to overflow here are reported below as a NumericalError, not a warning
    with np.errstate(over="ignore", invalid="ignore"):
        disc = np.sqrt(lam * lam * r * r + 4.0 * q * r)
        a, b = (lam * r + disc) / 2.0, (lam * r - disc) / 2.0  # roots of y^2 - lam r y - q r = 0
        w = (y0 - a) / (y0 - b) * np.exp(-(a - b) / r * taus)
        k = (a - b * w) / (1.0 - w) / r
    if not np.all(np.isfinite(k)):
        raise NumericalError(f"the closed-form gain is not finite for schedule {schedule}")
    return k


def riccati_continuous(schedule: CostSchedule, tau_s: ArrayLike) -> FloatArray:
    """K(tau) (n,) at the given times to go (s, increasing from 0), from scipy's ODE solver on
    dp/dtau = q(tau) - p^2 / r(tau): an independent check of the closed form."""
    _check_schedule(schedule)
    taus = _times("tau_s", tau_s)
    if (
        taus.ndim != 1
        or len(taus) == 0
        or taus[0] != 0.0
        or np.any(np.diff(taus) <= 0)
        or not np.isfinite(taus[-1])
    ):
        raise InvalidArgumentError(
            f"tau_s must be finite, increasing times to go starting at 0; got {_brief(tau_s)}"
        )

    def rhs(tau: float, p: FloatArray) -> FloatArray:
        return schedule.Q(tau)[:1] - p**2 / schedule.R(tau)[:1]

    sol = solve_ivp(rhs, (0.0, taus[-1]), [schedule.p_final], t_eval=taus, rtol=1e-12, atol=1e-14)
    if not sol.success:
        raise NumericalError(f"Riccati integration failed: {sol.message}")
    return sol.y[0] / schedule.R(taus)[:, 0]


def riccati_discrete(schedule: CostSchedule, dt_s: float, n_steps: int) -> FloatArray:
    """Gains K_k (n_steps,) for k = 0 .. n_steps - 1 steps to go of the sampled system
    x+ = x + B dt u with stage costs Q dt and R dt and terminal cost Q(0): the control applied k
    steps before the end sees cost to go P_(k-1). K_0 (at the goal) repeats K_1.
    ``dt_s`` in (0, 1] s, ``n_steps`` in [1, ``MAX_GAIN_STEPS``]."""
    _check_schedule(schedule)
    _check_dt(dt_s)
    _check_steps(n_steps, 1)
    taus = np.arange(n_steps) * dt_s
    q, r = schedule.Q(taus)[:, 0], schedule.R(taus)[:, 0]
    k = np.empty(n_steps)
    p = schedule.p_final
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # solve_gains checks
        for i in range(1, n_steps):
            # Scalar per axis: B_d = dt, K = (r dt + dt^2 p)^-1 dt p, P = q dt + p - K dt p.
            gain = p / (r[i] + dt_s * p)
            p = q[i] * dt_s + p - gain * dt_s * p
            k[i] = gain
    k[0] = k[1] if n_steps > 1 else schedule.p_final / (r[0] + dt_s * schedule.p_final)
    return k


@dataclass(frozen=True)
class GainTable:
    """Gains by steps to go: ``k_pos`` (N,) the x and z gain (1/s); ``K`` (N, 2, 3) the full
    matrices, zero theta column. u = u_g - K(x - x_g) drives the error e to e+ = (1 - K dt) e."""

    k_pos: FloatArray
    dt_s: float
    schedule: CostSchedule

    def __post_init__(self) -> None:
        try:
            k = np.asarray(self.k_pos)
        except (TypeError, ValueError) as err:
            raise InvalidTypeError(
                f"k_pos must be an array of gains (1/s); got {_brief(self.k_pos)}"
            ) from err
        if k.dtype.kind not in "iuf":
            raise InvalidTypeError(f"k_pos must be an array of real gains (1/s); got dtype {k.dtype}")
        if k.ndim != 1 or len(k) == 0:
            raise InvalidArgumentError(f"k_pos must have shape (N,) with N >= 1; got {k.shape}")
        if not (np.all(np.isfinite(k)) and np.all(k >= 0.0)):
            raise InvalidArgumentError("k_pos must be finite gains >= 0 (1/s)")
        object.__setattr__(self, "k_pos", k.astype(np.float64, copy=False))
        _check_dt(self.dt_s)
        _check_schedule(self.schedule)

    @property
    def K(self) -> FloatArray:
        out = np.zeros((len(self.k_pos), 2, 3))
        out[:, 0, 0] = out[:, 1, 1] = self.k_pos
        return out

    def __len__(self) -> int:
        return len(self.k_pos)

    def gain(self, steps_to_go: ArrayLike) -> FloatArray:
        """Position gains (...,) for integer steps to go (clipped to the table)."""
        return self.k_pos[np.minimum(np.maximum(steps_to_go, 0), len(self.k_pos) - 1)]


def solve_gains(schedule: CostSchedule, dt_s: float, n_steps: int) -> GainTable:
    """The bank's gain table for ``n_steps`` in [0, ``MAX_GAIN_STEPS``] (at least 2 are solved).
    Raises NumericalError on non-finite or destabilising gains."""
    _check_schedule(schedule)
    k = riccati_discrete(schedule, dt_s, max(2, _check_steps(n_steps, 0)))
    # The sampled Riccati recursion keeps 0 <= K dt < 1 whenever its numbers are finite, so these
    # guard against overflow and underflow in extreme schedules (a zero terminal weight with
    # R(tau) underflowing to 0 gives 0/0).
    if not np.all(np.isfinite(k)):
        raise NumericalError(f"LQR gains are not finite (schedule {schedule}, dt {dt_s} s)")
    if np.any(k < 0.0) or np.any(np.abs(1.0 - k * dt_s) >= 1.0):
        raise NumericalError(
            f"LQR gains {k.min():.3g}..{k.max():.3g} 1/s do not stabilise the sampled loop at dt {dt_s} s "
            f"(need 0 <= K dt < 2)"
        )
    return GainTable(k, float(dt_s), schedule)
