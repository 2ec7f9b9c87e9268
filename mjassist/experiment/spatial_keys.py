"""The keypad in 3D and what a spatial operator sees: ``SpatialKeyInput``, ``SpatialObservation``.

The map (the numeric keypad seen from above the table, the user facing +y):

- ``8`` away (+y), ``2`` toward the user (-y), ``4`` left (-x), ``6`` right (+x), ``7``/``9``/
  ``1``/``3`` the diagonals, ``5`` (or nothing) no horizontal motion: the planar keypad's eight
  directions, laid in the horizontal plane;
- ``+`` up (+z), ``-`` down (-z), alone or held with a direction key;
- whatever is held moves the hand at ``KEYPAD_SPEED_M_S`` (0.1 m/s) along the sum of the held
  directions (a direction key with ``+`` goes up at 45 degrees);
- manual mode only: roll, pitch and yaw about world x, y and z at ``KEYPAD_TURN_RAD_S``
  (positive and negative each; in the viewer, ``teleop.spatial_trial``, the digit row's 7/6, 9/8
  and Pause/Scroll Lock, since the viewer keeps the letters), ``0`` closes the fingers, ``.``
  opens them. In the assisted modes the system sets the orientation and the fingers.

A log records the held keys as one code per step (``SpatialKeyInput.code``): the direction digit
plus 10 for ``+`` or 20 for ``-``; 5 is nothing held. A change of code while something is held
is a key press (``strict``'s count).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.checks import flag as _flag
from mjassist.checks import real as _real
from mjassist.checks import real_array
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.operators import KEYPAD_SPEED_M_S, KEYPAD_TURN_RAD_S, STOP

HORIZONTAL = {  # keypad digit -> unit direction in world (x, y)
    8: (0.0, 1.0),
    2: (0.0, -1.0),
    4: (-1.0, 0.0),
    6: (1.0, 0.0),
    7: (-math.sqrt(0.5), math.sqrt(0.5)),
    9: (math.sqrt(0.5), math.sqrt(0.5)),
    1: (-math.sqrt(0.5), -math.sqrt(0.5)),
    3: (math.sqrt(0.5), -math.sqrt(0.5)),
}
SPATIAL_KEYS = (*sorted(HORIZONTAL), STOP)
UP_CODE, DOWN_CODE = 10, 20  # added to the digit in ``SpatialKeyInput.code``
MAX_ABS_POSITION_M = 1e3


def _signs(value: object, name: str, n: int) -> tuple[int, ...]:
    """``value`` as ``n`` ints each -1, 0 or +1 (a single int when ``n`` is 1)."""
    items = (value,) if n == 1 else value
    try:
        out: tuple[object, ...] = tuple(items)  # type: ignore[arg-type]  # any iterable; bad: below
    except TypeError:
        raise InvalidArgumentError(f"{name} must be {n} of -1, 0, +1; got {_brief(value)}") from None
    if len(out) != n or any(
        isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer) or v not in (-1, 0, 1)
        for v in out
    ):
        raise InvalidArgumentError(f"{name} must be {n} of -1, 0, +1; got {_brief(value)}")
    return tuple(int(v) for v in out)  # type: ignore[call-overload]  # checked ints above


@dataclass(frozen=True)
class SpatialKeyInput:
    """Keys held this step: ``key`` a direction digit (5 = none), ``vertical`` +1 (``+``, up),
    -1 (``-``, down) or 0; ``turn`` (roll, pitch, yaw) each -1/0/+1 (manual mode's turn keys,
    about world x, y, z); ``close``/``open`` the fingers (``0``/``.``)."""

    key: int = STOP
    vertical: int = 0
    turn: tuple[int, int, int] = (0, 0, 0)
    close: bool = False
    open: bool = False

    def __post_init__(self) -> None:
        key = self.key
        if (
            isinstance(key, bool | np.bool_)
            or not isinstance(key, int | np.integer)
            or key not in SPATIAL_KEYS
        ):
            raise InvalidArgumentError(
                f"key must be a keypad digit in {list(SPATIAL_KEYS)} (5 = none); got {_brief(key)}"
            )
        object.__setattr__(self, "key", int(key))
        object.__setattr__(self, "vertical", _signs(self.vertical, "vertical", 1)[0])
        object.__setattr__(self, "turn", _signs(self.turn, "turn", 3))
        object.__setattr__(self, "close", _flag("close", self.close))
        object.__setattr__(self, "open", _flag("open", self.open))

    @property
    def direction(self) -> FloatArray:
        """(3,) the sum of the held directions (not normalised; zero when nothing is held)."""
        dx, dy = HORIZONTAL.get(self.key, (0.0, 0.0))
        return np.array([dx, dy, float(self.vertical)])

    @property
    def velocity(self) -> FloatArray:
        """(3,) m/s: ``KEYPAD_SPEED_M_S`` along the held directions, zero when none is held."""
        d = self.direction
        n = float(np.linalg.norm(d))
        return d * (KEYPAD_SPEED_M_S / n) if n > 0.0 else d

    @property
    def turn_rad_s(self) -> FloatArray:
        """(3,) world angular velocity (rad/s) the turn keys command (manual mode)."""
        return KEYPAD_TURN_RAD_S * np.asarray(self.turn, dtype=np.float64)

    @property
    def code(self) -> int:
        """One int per step for the log: the digit, plus ``UP_CODE`` or ``DOWN_CODE``."""
        return self.key + (UP_CODE if self.vertical > 0 else DOWN_CODE if self.vertical < 0 else 0)

    @property
    def moving(self) -> bool:
        return self.key != STOP or self.vertical != 0


def best_spatial_key(delta: FloatArray, *, vertical_ratio: float = 0.4142) -> SpatialKeyInput:
    """The keys best aligned with ``delta`` (3,) m: the direction digit nearest its horizontal
    part, and ``+``/``-`` when the vertical part is at least ``vertical_ratio`` of the horizontal
    (tan 22.5 degrees by default: the same half-sector rule as between two neighbouring digits);
    the horizontal key is dropped when the vertical dominates likewise. Nothing for a zero delta."""
    d = real_array(delta, "delta", (3,), "3 finite numbers (x, y, z)")
    if not np.all(np.isfinite(d)):
        raise InvalidArgumentError(f"delta must be 3 finite numbers (x, y, z); got {_brief(delta)}")
    h = float(math.hypot(d[0], d[1]))
    v = float(d[2])
    key = STOP
    if h > 0.0 and abs(v) <= h / vertical_ratio:
        key = max(HORIZONTAL, key=lambda k: HORIZONTAL[k][0] * d[0] + HORIZONTAL[k][1] * d[1])
    vertical = 0
    if v != 0.0 and abs(v) >= vertical_ratio * h:
        vertical = 1 if v > 0.0 else -1
    return SpatialKeyInput(key, vertical)


@dataclass(frozen=True)
class SpatialObservation:
    """What a spatial operator sees each step: ``time_s``, the gripper's ``tcp_pose`` (7,)
    (x, y, z m, qw, qx, qy, qz) and ``aperture_m``. Its own target it was told in ``reset``."""

    time_s: float
    tcp_pose: FloatArray
    aperture_m: float

    def __post_init__(self) -> None:
        _real("time_s", self.time_s, -math.inf, math.inf)
        object.__setattr__(self, "tcp_pose", checked_spatial_pose("tcp_pose", self.tcp_pose))
        _real("aperture_m", self.aperture_m, -math.inf, math.inf)


def checked_spatial_pose(name: str, value: object) -> FloatArray:
    """``value`` as a (7,) finite pose with |x|, |y|, |z| <= MAX_ABS_POSITION_M and a unit
    quaternion (normalised if within 1e-6 of unit length)."""
    arr = real_array(value, name, (7,), "7 finite numbers (x, y, z, qw, qx, qy, qz)")
    if not np.all(np.isfinite(arr)) or np.abs(arr[:3]).max() > MAX_ABS_POSITION_M:
        raise InvalidArgumentError(
            f"{name} must be 7 finite numbers (x, y, z, qw, qx, qy, qz), |x|, |y|, |z| <= "
            f"{MAX_ABS_POSITION_M:g} m; got {_brief(value)}"
        )
    norm = float(np.linalg.norm(arr[3:]))
    if abs(norm - 1.0) > 1e-6:
        raise InvalidArgumentError(f"{name}'s quaternion must be unit length; got norm {norm:.6g}")
    arr = arr.copy()
    arr[3:] /= norm
    return arr


class SpatialOperator:
    """Interface of every spatial operator: ``reset(target)`` with the intended grasp's TCP pose
    (7,) before a trial, ``act(observation)`` each control step. A continuous operator also sets
    ``velocity`` (3,) m/s each step, which overrides its keys' velocity (None otherwise)."""

    name = "operator"
    velocity: FloatArray | None = None

    def reset(self, target: FloatArray) -> None:
        raise NotImplementedError

    def act(self, obs: SpatialObservation) -> SpatialKeyInput:
        raise NotImplementedError

    def retarget(self, target: FloatArray) -> None:
        """A new target mid-trial (goal switching)."""
        self.reset(target)


def checked_spatial_observation(obs: object) -> SpatialObservation:
    if not isinstance(obs, SpatialObservation):
        raise InvalidTypeError(f"act takes a SpatialObservation; got {type(obs).__name__}")
    return obs
