"""What the assistant takes and gives each control step: the user's input (``UserInput``), the
actuator targets (``Command``, placed in ``MjData.ctrl`` by the ``Hand``) and what it did
(``StepInfo``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from mjassist.arrays import FloatArray, IntArray
from mjassist.assistance.intent import checked_velocity
from mjassist.checks import flag as _flag
from mjassist.checks import real as _real
from mjassist.hands.hand import Hand, shipped_hand
from mjassist.names import Mode


@dataclass(frozen=True)
class UserInput:
    """What the user commands: ``velocity`` (2,) m/s in world (x, z); in manual mode also a
    turn rate ``rotate_rad_s`` and ``close`` / ``open`` of the fingers."""

    velocity: FloatArray
    rotate_rad_s: float = 0.0
    close: bool = False
    open: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", checked_velocity(self.velocity))
        object.__setattr__(self, "rotate_rad_s", _real("rotate_rad_s", self.rotate_rad_s, lo=-math.inf))
        object.__setattr__(self, "close", _flag("close", self.close))
        object.__setattr__(self, "open", _flag("open", self.open))

    @classmethod
    def coerce(cls, value: UserInput | ArrayLike) -> UserInput:
        """``value`` as a checked UserInput; a bare (2,) array is a velocity."""
        if isinstance(value, UserInput):  # checked again: its velocity array may have changed since
            return cls(value.velocity, value.rotate_rad_s, value.close, value.open)
        return cls(value)  # type: ignore[arg-type]  # checked in __post_init__


@dataclass(frozen=True)
class Command:
    """Actuator targets: ``velocity`` (2,) m/s for vx, vz; ``theta_rad`` and ``aperture_m`` for
    the position servos; ``closing`` once the fingers were told to close. All finite. ``hand``
    says where each target goes in ``MjData.ctrl`` (the shipped gripper's by default)."""

    velocity: FloatArray
    theta_rad: float
    aperture_m: float
    closing: bool
    hand: Hand = field(default_factory=shipped_hand, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", checked_velocity(self.velocity, "velocity"))
        _real("theta_rad", self.theta_rad, lo=-math.inf)
        _real("aperture_m", self.aperture_m, lo=-math.inf)
        _flag("closing", self.closing)

    @classmethod
    def _checked(
        cls, velocity: FloatArray, theta_rad: float, aperture_m: float, closing: bool, hand: Hand
    ) -> Command:
        """A Command of values already as ``__post_init__`` leaves them (a fresh finite (2,) float64
        array, finite floats, a bool): the assistant's every step, without checking them twice."""
        command = object.__new__(cls)
        command.__dict__.update(
            velocity=velocity, theta_rad=theta_rad, aperture_m=aperture_m, closing=closing, hand=hand
        )
        return command

    @property
    def targets(self) -> FloatArray:
        """(4,) the targets in the hand's actuator order (vx, vz, theta, aperture)."""
        return np.array([self.velocity[0], self.velocity[1], self.theta_rad, self.aperture_m])

    @property
    def ctrl(self) -> FloatArray:
        """(nu,) a whole ``MjData.ctrl`` vector: each target at its actuator's id (``hand``)."""
        return self.hand.ctrl(self.velocity[0], self.velocity[1], self.theta_rad, self.aperture_m)


@dataclass(frozen=True)
class StepInfo:
    """What the assistant did this step: ``selected`` candidate (-1 none), ``costs``/``belief``/
    ``phase`` per candidate (m,), ``weight`` the assistance weight applied, ``events``
    (``switch``, ``engage``, ``release``, ``close``, ``no_candidates``)."""

    mode: Mode
    selected: int
    costs: FloatArray
    belief: FloatArray
    phase: IntArray
    weight: float
    events: tuple[str, ...]

    @classmethod
    def _of(
        cls,
        mode: Mode,
        selected: int,
        costs: FloatArray,
        belief: FloatArray,
        phase: IntArray,
        weight: float,
        events: tuple[str, ...],
    ) -> StepInfo:
        """The assistant's every step: the frozen dataclass without its per-field setattr calls."""
        info = object.__new__(cls)
        info.__dict__.update(
            mode=mode,
            selected=selected,
            costs=costs,
            belief=belief,
            phase=phase,
            weight=weight,
            events=events,
        )
        return info
