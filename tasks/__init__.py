"""The mjassist dm_control task suite (shipped inside the package as ``mjassist.tasks``).

Loaded like dm_control's own suite (whose ``suite.load`` only knows its own domains). As with
dm_control, choose the GL backend before the first import (``MUJOCO_GL=egl`` renders offscreen
without a display; importing mjassist changes no environment)::

    import os; os.environ.setdefault("MUJOCO_GL", "egl")
    from mjassist import tasks
    env = tasks.load("planar_grasp", "assisted", task_kwargs={"random": 0})
    time_step = env.reset()
    pixels = env.physics.render(240, 320, camera_id="front")

Domains: ``planar_grasp`` and ``spatial_grasp`` (its SE(3) counterpart), each with tasks
``manual``, ``assisted``, ``grasp_target`` (see their modules); ``spatial_grasp`` also has them on
the Jaco arm (``arm_manual``, ``arm_assisted``, ``arm_grasp_target``) and the pick-and-place
tasks ``pick_place`` and ``arm_pick_place`` (module ``spatial_pick_place``).
``ALL_TASKS`` holds every (domain, task) pair; ``BENCHMARKING``, ``EASY``, ``HARD`` and
``ASSISTED`` the pairs with that tag; ``TASKS_BY_DOMAIN`` maps a domain to its task names.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from types import ModuleType
from typing import Any

from mjassist.errors import InvalidArgumentError, InvalidTypeError

from . import planar_grasp, spatial_grasp, spatial_pick_place  # the last adds to spatial_grasp's SUITE

_DOMAINS: dict[str, ModuleType] = {"planar_grasp": planar_grasp, "spatial_grasp": spatial_grasp}


def _get_tasks(tag: str | None) -> tuple[tuple[str, str], ...]:
    """(domain, task) pairs, all of them or those with ``tag``."""
    pairs: list[tuple[str, str]] = []
    for domain_name in sorted(_DOMAINS):
        suite = _DOMAINS[domain_name].SUITE
        names = suite.keys() if tag is None else suite.tagged(tag).keys()
        pairs.extend((domain_name, task_name) for task_name in suite if task_name in names)
    return tuple(pairs)


ALL_TASKS = _get_tasks(None)
BENCHMARKING = _get_tasks("benchmarking")
EASY = _get_tasks("easy")
HARD = _get_tasks("hard")
ASSISTED = _get_tasks("assisted")
TASKS_BY_DOMAIN = {d: tuple(t for dd, t in ALL_TASKS if dd == d) for d in sorted(_DOMAINS)}


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict[str, Any] | None = None,
    environment_kwargs: dict[str, Any] | None = None,
    visualize_reward: bool = False,
) -> Any:
    """An environment (a ``dm_control.rl.control.Environment``) by domain and task name.

    ``task_kwargs`` go to the task's factory (``random``, ``time_limit``, ``n_objects``, ...; an
    unknown name raises and lists the accepted ones); ``environment_kwargs`` to the environment
    (``time_limit``, ``control_timestep`` or ``n_sub_steps``, ``flat_observation``,
    ``legacy_step``). Both are checked here, before any episode: a bad value raises
    ``InvalidArgumentError`` or ``InvalidTypeError`` naming it and what is valid.
    ``visualize_reward`` tints the fingertips green as the reward rises.
    """
    for what, name in (("domain_name", domain_name), ("task_name", task_name)):
        if not isinstance(name, str):
            raise InvalidTypeError(f"{what} must be a str; got {name!r}")
    if domain_name not in _DOMAINS:
        raise InvalidArgumentError(f"unknown domain {domain_name!r}; valid domains: {sorted(_DOMAINS)}")
    suite = _DOMAINS[domain_name].SUITE
    if task_name not in suite:
        raise InvalidArgumentError(
            f"unknown task {task_name!r} in domain {domain_name!r}; valid tasks: {list(suite)} "
            f"(all (domain, task) pairs: {list(ALL_TASKS)})"
        )
    factory = suite[task_name]
    if not isinstance(visualize_reward, bool):
        raise InvalidTypeError(f"visualize_reward must be a bool; got {visualize_reward!r}")
    if task_kwargs is not None and not isinstance(task_kwargs, Mapping):
        raise InvalidTypeError(f"task_kwargs must be a dict or None; got {task_kwargs!r}")
    kwargs = dict(task_kwargs or {})
    accepted = [p for p in inspect.signature(factory).parameters if p != "environment_kwargs"]
    unknown = sorted(set(kwargs) - set(accepted), key=str)
    if unknown:
        raise InvalidArgumentError(
            f"unknown task_kwargs {unknown} for {domain_name}/{task_name}; accepted: {accepted} "
            "(environment settings go in environment_kwargs)"
        )
    env = factory(**kwargs, environment_kwargs=environment_kwargs)
    env.task.visualize_reward = visualize_reward
    return env


__all__ = [
    "ALL_TASKS",
    "ASSISTED",
    "BENCHMARKING",
    "EASY",
    "HARD",
    "TASKS_BY_DOMAIN",
    "load",
    "planar_grasp",
    "spatial_grasp",
    "spatial_pick_place",
]
