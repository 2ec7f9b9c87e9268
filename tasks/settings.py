"""The task suite's settings, checked when an environment is loaded: the task's ``random``,
its ``time_limit``, and ``control.Environment``'s keyword arguments."""

from __future__ import annotations

import collections.abc
import math
import numbers
from typing import Any

import numpy as np

from mjassist.assistance.trajectory import CONTROL_DT_S
from mjassist.errors import InvalidArgumentError, InvalidTypeError

# control.Environment's keyword arguments (its physics and task are the factory's).
ENVIRONMENT_KWARGS = ("time_limit", "control_timestep", "n_sub_steps", "flat_observation", "legacy_step")


def check_random(random: object) -> int | np.random.RandomState | None:
    """The task's ``random`` as dm_control's ``base.Task`` takes it (a Generator's bit generator is
    shared, not copied)."""
    if random is None or isinstance(random, np.random.RandomState):
        return random
    if isinstance(random, np.random.Generator):
        return np.random.RandomState(random.bit_generator)
    if isinstance(random, bool) or not isinstance(random, numbers.Integral):
        raise InvalidTypeError(
            f"random must be an int seed, a numpy RandomState or Generator, or None; got {random!r}"
        )
    if not 0 <= int(random) < 2**32:
        raise InvalidArgumentError(f"random must be a seed in [0, 2**32 - 1]; got {random}")
    return int(random)


def check_time_limit(time_limit: object, where: str) -> float:
    if isinstance(time_limit, bool) or not isinstance(time_limit, numbers.Real):
        raise InvalidTypeError(f"{where} time_limit must be a number of seconds; got {time_limit!r}")
    if not float(time_limit) > 0.0:  # also catches NaN
        raise InvalidArgumentError(f"{where} time_limit must be > 0 s (inf for no limit); got {time_limit!r}")
    return float(time_limit)


def environment_settings(
    time_limit: object, environment_kwargs: object, physics_timestep: float
) -> dict[str, Any]:
    """``control.Environment``'s keyword arguments, checked: the task's ``time_limit``, then
    ``environment_kwargs`` over it; a control timestep of ``CONTROL_DT_S`` unless
    ``control_timestep`` or ``n_sub_steps`` is given."""
    if environment_kwargs is not None and not isinstance(environment_kwargs, collections.abc.Mapping):
        raise InvalidTypeError(f"environment_kwargs must be a dict or None; got {environment_kwargs!r}")
    given = dict(environment_kwargs or {})
    unknown = sorted(set(given) - set(ENVIRONMENT_KWARGS), key=str)
    if unknown:
        raise InvalidArgumentError(
            f"unknown environment_kwargs {unknown}; accepted: {list(ENVIRONMENT_KWARGS)} "
            "(task settings go in task_kwargs)"
        )
    settings: dict[str, Any] = {"time_limit": check_time_limit(time_limit, "task")}
    if "time_limit" in given:
        settings["time_limit"] = check_time_limit(given["time_limit"], "environment")
    for name in ("flat_observation", "legacy_step"):
        if name in given:
            if not isinstance(given[name], bool):
                raise InvalidTypeError(f"{name} must be a bool; got {given[name]!r}")
            settings[name] = given[name]
    step, subs = given.get("control_timestep"), given.get("n_sub_steps")
    if step is not None and subs is not None:
        raise InvalidArgumentError(
            f"give control_timestep or n_sub_steps, not both; got control_timestep={step!r}, "
            f"n_sub_steps={subs!r}"
        )
    if subs is not None:
        if isinstance(subs, bool) or not isinstance(subs, numbers.Integral):
            raise InvalidTypeError(f"n_sub_steps must be an integer >= 1; got {subs!r}")
        if int(subs) < 1:
            raise InvalidArgumentError(
                f"n_sub_steps must be >= 1 (physics steps of {physics_timestep} s per control step); "
                f"got {subs}"
            )
        settings["n_sub_steps"] = int(subs)
        return settings
    if step is None:
        step = CONTROL_DT_S
    if isinstance(step, bool) or not isinstance(step, numbers.Real):
        raise InvalidTypeError(f"control_timestep must be a number of seconds; got {step!r}")
    ratio = float(step) / physics_timestep
    if not (math.isfinite(ratio) and ratio >= 1.0 - 1e-8 and abs(ratio - round(ratio)) <= 1e-8):
        raise InvalidArgumentError(
            f"control_timestep must be a positive multiple of the physics timestep {physics_timestep} s "
            f"(default {CONTROL_DT_S}); got {step!r}"
        )
    settings["control_timestep"] = float(step)
    return settings
