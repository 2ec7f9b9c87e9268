"""What the spatial assistant takes and gives each control step: the user's input
(``SpatialUserInput``) and the gripper's targets (``SpatialCommand``, applied through
``SpatialGripperIndex.command``). What it did is the planar ``StepInfo``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray
from mjassist.assistance.spatial_intent import checked_velocity3
from mjassist.checks import flag as _flag
from mjassist.checks import real_array
from mjassist.errors import InvalidArgumentError
from mjassist.hands.spatial import SpatialGripperIndex
from mjassist.hands.spatial_hand import SpatialHand, shipped_spatial_hand

if TYPE_CHECKING:
    from mjassist.hands.jaco import JacoIndex

MAX_TURN_RATE_RAD_S = 100.0


@dataclass(frozen=True)
class SpatialUserInput:
    """What the user commands: ``velocity`` (3,) m/s in the world; in manual mode also a world
    angular velocity ``turn_rad_s`` (3,) and ``close`` / ``open`` of the fingers."""

    velocity: FloatArray
    turn_rad_s: FloatArray = field(default_factory=lambda: np.zeros(3))
    close: bool = False
    open: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", checked_velocity3(self.velocity))
        turn = real_array(self.turn_rad_s, "turn_rad_s", (3,), "3 finite numbers (rad/s)")
        if not np.all(np.isfinite(turn)) or np.abs(turn).max() > MAX_TURN_RATE_RAD_S:
            raise InvalidArgumentError(
                f"turn_rad_s must be 3 finite numbers within +-{MAX_TURN_RATE_RAD_S:g} rad/s; got {turn}"
            )
        object.__setattr__(self, "turn_rad_s", turn)
        object.__setattr__(self, "close", _flag("close", self.close))
        object.__setattr__(self, "open", _flag("open", self.open))


@dataclass(frozen=True)
class SpatialCommand:
    """The gripper's targets for one control step: ``velocity`` (3,) m/s of the TCP,
    ``quaternion`` (4,) the orientation to turn toward, ``aperture_m``, and ``closing`` once the
    fingers were told to close. All finite."""

    velocity: FloatArray
    quaternion: FloatArray
    aperture_m: float
    closing: bool
    hand: SpatialHand = field(default_factory=shipped_spatial_hand, repr=False, compare=False)

    @property
    def targets(self) -> FloatArray:
        """(8,) (vx, vy, vz, qw, qx, qy, qz, aperture): one row of a trial log's ``command``."""
        return np.concatenate([self.velocity, self.quaternion, [self.aperture_m]])

    def apply(
        self, index: SpatialGripperIndex | JacoIndex, model: mujoco.MjModel, data: mujoco.MjData, dt_s: float
    ) -> bool:
        """Set the embodiment's targets (the floating gripper's mocap target, or the arm's joint
        servos) and the aperture ctrl for the next ``dt_s`` s; False if an arm fell short."""
        return apply_targets(index, model, data, self.targets, dt_s)


def apply_targets(
    index: SpatialGripperIndex | JacoIndex,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    targets: ArrayLike,
    dt_s: float,
) -> bool:
    """``SpatialCommand.apply`` from a (8,) targets row (as logs and replays hold them), through
    either embodiment's command law; False if an arm could not follow (``JacoIndex.command``)."""
    t = np.asarray(targets, dtype=np.float64)
    if t.shape != (8,) or not np.all(np.isfinite(t)):
        raise InvalidArgumentError(f"targets must be 8 finite numbers (v (3), q (4), aperture); got {t}")
    reached = index.command(
        model, data, velocity_world_mps=t[:3], quat_target=t[3:7], aperture_m=float(t[7]), dt_s=dt_s
    )
    return bool(reached)


def integrate_world_rate(q: FloatArray, rate_rad_s: FloatArray, dt_s: float) -> FloatArray:
    """(4,) ``q`` turned by the world-frame angular velocity ``rate_rad_s`` (3,) for ``dt_s``."""
    if not np.any(rate_rad_s):
        return q
    body = np.zeros(3)
    conj = np.zeros(4)
    mujoco.mju_negQuat(conj, q)
    mujoco.mju_rotVecQuat(body, np.asarray(rate_rad_s, dtype=np.float64), conj)
    out = np.array(q, dtype=np.float64)
    mujoco.mju_quatIntegrate(out, body, dt_s)
    mujoco.mju_normalize4(out)
    return out if out[0] >= 0.0 else -out
