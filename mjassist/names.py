"""The names and limits a user chooses from, importable without numpy or MuJoCo.

The command line builds its parser (and answers ``--help``) from these alone; the stages that
act on a choice import them from here, so the parser and the library cannot disagree.
"""

from __future__ import annotations

from enum import StrEnum
from typing import TypeVar

from mjassist.errors import InvalidArgumentError

_Choice = TypeVar("_Choice", bound=StrEnum)


def _parse(kind: type[_Choice], value: object, what: str) -> _Choice:
    """``value`` as one of ``kind``; InvalidArgumentError listing the valid otherwise."""
    try:
        return kind(value)  # type: ignore[arg-type]  # any value: a bad one is the error below
    except ValueError:
        raise InvalidArgumentError(
            f"unknown {what} {value!r:.80}; choose one of {[c.value for c in kind]}"
        ) from None


class Mode(StrEnum):
    """How the assistant arbitrates between the user and the selected trajectory."""

    MANUAL = "manual"
    PAPER = "paper"
    GREEDY = "greedy"
    BAYES = "bayes"
    BLEND = "blend"
    HINDSIGHT = "hindsight"

    @classmethod
    def parse(cls, value: object) -> Mode:
        """``value`` as a Mode; an unknown one raises InvalidArgumentError listing the valid."""
        return _parse(cls, value, "mode")


class Bank(StrEnum):
    """Which candidates the assistant plans for: every generated one (collision-checked, as a
    real system has them), or only those that held when executed in physics (an oracle)."""

    GENERATED = "generated"
    VERIFIED = "verified"


def parse_bank(value: object) -> Bank:
    """``value`` as a Bank; InvalidArgumentError naming the choices otherwise."""
    try:
        return Bank(value)  # type: ignore[arg-type]  # any value: a bad one is the error below
    except ValueError:
        raise InvalidArgumentError(
            f"unknown bank {value!r:.80}; choose one of {[b.value for b in Bank]}"
        ) from None


class World(StrEnum):
    """Which world a scene lives in: the paper's x-z plane, or SE(3) over a table."""

    PLANAR = "planar"
    SPATIAL = "spatial"

    @classmethod
    def parse(cls, value: object) -> World:
        """``value`` as a World; an unknown one raises InvalidArgumentError listing the valid."""
        return _parse(cls, value, "world")


class Robot(StrEnum):
    """What carries the spatial gripper: nothing (free-floating, driven through a mocap weld) or
    the Kinova Jaco arm shipped with dm_control (driven through inverse kinematics)."""

    FLOATING = "floating"
    JACO = "jaco"

    @classmethod
    def parse(cls, value: object) -> Robot:
        """``value`` as a Robot; an unknown one raises InvalidArgumentError listing the valid."""
        return _parse(cls, value, "robot")


def check_robot(world: World | str, robot: Robot | str) -> Robot:
    """``robot`` parsed, and refused in a world that has no room for it (the arm is spatial)."""
    kind, carrier = World.parse(world), Robot.parse(robot)
    if kind is World.PLANAR and carrier is not Robot.FLOATING:
        raise InvalidArgumentError(
            f"robot {carrier.value!r} needs the spatial world (--world spatial); the planar world has "
            "only its own gripper"
        )
    return carrier


WORLDS = tuple(w.value for w in World)
ROBOTS = tuple(r.value for r in Robot)
MODES = tuple(m.value for m in Mode)
OPERATORS = ("participant", "scripted", "noisy", "laggy", "switching")
DEFAULT_MODES = ("manual", "paper", "bayes")  # bayes: the best assisted mode in the study
GRASP_METHODS = ("kde", "antipodal")
BANKS = tuple(b.value for b in Bank)
SPLITS = ("test", "dev")  # experiment.seeds: held-out test scenes, development scenes
EVAL_OPERATORS = ("participant", "planner", "emg", "noisy", "laggy")
DEFAULT_EVAL_OPERATORS = ("participant", "planner", "emg")  # the structurally different models
DEFAULT_EVAL_MODES = ("manual", "paper", "greedy", "bayes", "blend", "hindsight")
ABLATION_NAMES = ("pull0", "nohome", "noguide", "noclear", "verified")
MAX_OBJECTS = 12  # a 0.6 m wide floor takes about 12 props of up to 7 cm, counting stacks

# What ``mjassist sweep`` varies: name -> (default, low, high, unit, meaning). The defaults are
# the Assistant's and the drawn operators' own (a test holds them to it); low/high bound a value.
SWEEP_PARAMETERS: dict[str, tuple[float, float, float, str, str]] = {
    "pull": (1.0, 0.0, 100.0, "", "LQR pull strength (0: only theta and the fingers are automated)"),
    "basin_m": (0.03, 1e-4, 1.0, "m", "width of the basin in which the pull acts"),
    "decay_per_s": (1.0, 0.0, 100.0, "1/s", "the cost schedule's lambda: Q, R ~ exp(-lambda tau)"),
    "cap": (0.99, 0.0, 1.0, "", "the belief cap of bayes and hindsight"),
    "theta_rate_rad_s": (2.0, 1e-3, 100.0, "rad/s", "how fast the system turns the hand"),
    "noise_scale": (1.0, 0.0, 10.0, "x", "operators' perception noise, times their drawn value"),
    "delay_scale": (1.0, 0.0, 10.0, "x", "operators' perception delay, times their drawn value"),
}
SWEEP_DESIGNS = ("grid", "random")
