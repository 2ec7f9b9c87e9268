"""The ``spatial_grasp`` domain (mjassist.tasks): dm_env conformance, the specs, determinism, no
memory shared between environments, non-finite actions rejected, a scripted policy that succeeds
(the success-dominant reward is reachable), a failed grasp ending the episode, and renders. The
suite checks run on every task of the domain (the floating ones, their ``arm_*`` variants on the
Jaco arm, and the pick-and-place tasks, whose own checks are in test_spatial_pick_place_task.py).

Setting an episode up costs about 2 s (depth sensing, grasp generation, planning; about 1 s more
on the arm), so the checks that are not about the setup itself reuse plans: ``cached_plans``
memoises ``plan_scene`` (a pure function of the scene seed, the settings and the robot; the
determinism tests run without it). Scenes are small (3 objects), episodes short (0.4 s, 10 steps)
except the scripted ones (6 s).
"""

from __future__ import annotations

import functools
import inspect
import math
import unittest
from collections.abc import Callable, Iterator
from typing import Any
from unittest import mock

import dm_env
import numpy as np
import pytest
from dm_control.rl import control
from dm_env import test_utils

import mjassist as mja
from mjassist import tasks
from mjassist.experiment.phases import Phase
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.hands.jaco import JacoIndex
from mjassist.names import Robot

spatial_grasp = tasks.spatial_grasp
spatial_physics = tasks.spatial_physics
MAX_CANDIDATES = spatial_grasp.MAX_CANDIDATES
RandomPolicy, ScriptedPolicy = spatial_grasp.RandomPolicy, spatial_grasp.ScriptedPolicy

DOMAIN = "spatial_grasp"
GRASP_TASKS = ("manual", "assisted", "grasp_target")
ARM_TASKS = tuple(f"arm_{t}" for t in GRASP_TASKS)
PICK_PLACE_TASKS = ("pick_place", "arm_pick_place")
TASK_NAMES = GRASP_TASKS + ARM_TASKS + PICK_PLACE_TASKS  # in the registry's order
SMALL = {"n_objects": 3}
SHORT_S = 0.4  # 10 control steps
SCRIPTED: dict[str, Any] = {
    "random": 1,
    "time_limit": 6.0,
    **SMALL,
}  # a dev scene where every task's script succeeds

_cached_plan = functools.cache(spatial_grasp.plan_scene)


@pytest.fixture
def cached_plans(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(spatial_grasp, "plan_scene", _cached_plan)


def on_arm(task: str) -> bool:
    return task.startswith("arm_")


def kind(task: str) -> str:
    """The floating task of ``task``: ``arm_assisted`` -> ``assisted``."""
    return task.removeprefix("arm_")


def make(task: str, seed: int | None = 0, time_limit: float = SHORT_S, **kwargs: Any) -> control.Environment:
    env_kwargs = kwargs.pop("environment_kwargs", None)
    visualize = kwargs.pop("visualize_reward", False)
    task_kwargs = {"random": seed, "time_limit": time_limit, **SMALL, **kwargs}
    return tasks.load(
        DOMAIN, task, task_kwargs=task_kwargs, environment_kwargs=env_kwargs, visualize_reward=visualize
    )


def run(
    env: control.Environment, policy: Callable[[dm_env.TimeStep], np.ndarray], episodes: int = 1
) -> Iterator[dm_env.TimeStep]:
    for _ in range(episodes):
        time_step = env.reset()
        yield time_step
        while not time_step.last():
            time_step = env.step(policy(time_step))
            yield time_step


# -- dm_env's conformance mixin, once per task (on cached plans) -------------------------------------


def _conformance_case(task: str) -> type:
    class Conformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def setUp(self) -> None:
            patcher = mock.patch.object(spatial_grasp, "plan_scene", _cached_plan)
            patcher.start()
            self.addCleanup(patcher.stop)
            super().setUp()

        def make_object_under_test(self) -> control.Environment:
            return make(task)

        def make_action_sequence(self) -> Iterator[np.ndarray]:
            policy = RandomPolicy(self.environment.action_spec(), seed=0)
            for _ in range(math.ceil(SHORT_S / 0.04) + 2):  # past the time limit: LAST, then FIRST
                yield policy(None)

        def test_sequence_reaches_the_end(self) -> None:
            self.environment.reset()
            steps = [self.environment.step(a) for a in self.make_action_sequence()]
            assert any(s.last() for s in steps) and steps[-1].first() is False

    Conformance.__name__ = Conformance.__qualname__ = f"TestSpatialConformance_{task}"
    return Conformance


for _task in TASK_NAMES:
    globals()[f"TestSpatialConformance_{_task}"] = _conformance_case(_task)


# -- the registry, settings and specs --------------------------------------------------------------------


def test_the_domain_is_registered_beside_the_planar_one() -> None:
    assert spatial_grasp.__name__ == "mjassist.tasks.spatial_grasp"
    assert tasks.TASKS_BY_DOMAIN[DOMAIN] == TASK_NAMES
    assert {(DOMAIN, t) for t in TASK_NAMES} <= set(tasks.ALL_TASKS)
    assert {(DOMAIN, "manual"), (DOMAIN, "arm_manual")} == {p for p in tasks.HARD if p[0] == DOMAIN}
    assert {(DOMAIN, "assisted"), (DOMAIN, "arm_assisted")} == {p for p in tasks.EASY if p[0] == DOMAIN}
    assert {(DOMAIN, t) for t in ("grasp_target", "arm_grasp_target", *PICK_PLACE_TASKS)} == {
        p for p in tasks.BENCHMARKING if p[0] == DOMAIN
    }
    assert {(DOMAIN, t) for t in TASK_NAMES if kind(t) != "manual"} == {
        p for p in tasks.ASSISTED if p[0] == DOMAIN
    }
    assert set(spatial_grasp.SUITE.tagged("pick_place")) == set(PICK_PLACE_TASKS)
    for task in ARM_TASKS:  # the floating task's settings, the robot fixed
        arm, floating = (inspect.signature(spatial_grasp.SUITE[t]).parameters for t in (task, kind(task)))
        assert list(arm) == list(floating) and "robot" not in arm
    with pytest.raises(mja.InvalidArgumentError, match=r"unknown task 'reach'.*'manual', 'assisted'"):
        tasks.load(DOMAIN, "reach")
    with pytest.raises(mja.InvalidArgumentError, match="choose one of"):
        make("assisted", mode="telepathy")
    with pytest.raises(mja.InvalidArgumentError, match="use the 'manual' task"):
        make("grasp_target", mode="manual")
    with pytest.raises(mja.InvalidArgumentError, match=r"n_objects must be in \[1, 12\]; got 0"):
        make("manual", n_objects=0)
    with pytest.raises(mja.InvalidArgumentError, match=r"task time_limit must be > 0 s.*got nan"):
        make("manual", time_limit=float("nan"))
    with pytest.raises(mja.InvalidArgumentError, match="control_timestep must be a positive multiple"):
        make("assisted", environment_kwargs={"control_timestep": 0.005})


def _expected_shapes(task: str) -> dict[str, tuple[int, ...]]:
    k, n = MAX_CANDIDATES, SMALL["n_objects"]
    shapes = {
        "tcp_pose": (7,),
        "tcp_velocity": (6,),
        "aperture": (),
        "fingertip_touch": (2,),
        "succeeded": (),
        "object_poses": (n, 7),
        "candidate_poses": (k, 7),
        "candidate_apertures": (k,),
        "candidate_mask": (k,),
        "reachable": (),
    }
    if kind(task) != "manual":
        shapes |= {
            "candidate_costs": (k,),
            "candidate_belief": (k,),
            "selected": (k,),
            "assistance_weight": (),
        }
    if kind(task) == "grasp_target":
        shapes |= {"target_pose": (7,), "target_grasp": (7,), "target_candidate": (k,)}
    if kind(task) == "pick_place":
        r = tasks.spatial_pick_place.N_REGIONS
        shapes |= {"region_centres": (r, 2), "intended_region": (r,), "carrying": (), "place_belief": (r,)}
    return shapes


@pytest.mark.usefixtures("cached_plans")
@pytest.mark.parametrize("task", TASK_NAMES)
def test_specs_observations_and_the_episode_setup(task: str) -> None:
    env = make(task)
    spec = env.observation_spec()
    assert {name: s.shape for name, s in spec.items()} == _expected_shapes(task)
    assert list(spec) == list(_expected_shapes(task))  # in the documented order
    action = env.action_spec()
    assert isinstance(action, dm_env.specs.BoundedArray) and action.dtype == np.float64
    grip = env.physics.gripper  # before the first episode: the empty scene's, its embodiment's
    assert isinstance(grip, JacoIndex) == on_arm(task)
    if kind(task) == "manual":
        v, w = grip.max_speed_mps, grip.max_angular_speed_radps
        assert (v, w) == (0.25, 1.0 if on_arm(task) else 2.0)
        np.testing.assert_array_equal(action.maximum, [v, v, v, w, w, w, 1.0])
        np.testing.assert_array_equal(action.minimum, [-v, -v, -v, -w, -w, -w, 0.0])
    else:
        assert action.shape == (3,) and np.all(action.maximum == 0.1) and np.all(action.minimum == -0.1)
    for time_step in run(env, RandomPolicy(action, seed=1)):
        obs = dict(time_step.observation)
        for name, s in spec.items():
            value = obs.pop(name)
            assert value.shape == s.shape and value.dtype == np.float64 and np.all(np.isfinite(value)), name
        assert not obs, f"observations not in the spec: {sorted(obs)}"
        if not time_step.first():
            assert isinstance(time_step.reward, float) and 0.0 <= time_step.reward <= 1.0
        np.testing.assert_allclose(np.linalg.norm(time_step.observation["tcp_pose"][3:]), 1.0, atol=1e-9)
        assert time_step.observation["reachable"] in (0.0, 1.0)
    ep = env.task.episode
    assert isinstance(ep, SpatialTrialSetup) and ep.setup_time_s > 0.0 and ep.seed < 10**9  # dev seeds only
    # the cached plan is the robot's own: the cache's key holds the robot
    assert ep.scene.robot is (Robot.JACO if on_arm(task) else Robot.FLOATING)  # type: ignore[attr-defined]
    assert env.physics.gripper is ep.scene.gripper and env.action_spec() == action
    m = len(ep.plan.bank)
    np.testing.assert_array_equal(time_step.observation["candidate_mask"], np.arange(MAX_CANDIDATES) < m)
    np.testing.assert_array_equal(
        time_step.observation["candidate_poses"][:m], [g.pose for g in ep.plan.bank.grasps]
    )
    if kind(task) == "grasp_target":
        assert ep.targeted and ep.plan.bank.grasps[ep.intended].object_id == ep.target_object
        assert np.argmax(time_step.observation["target_candidate"]) == ep.intended
    else:
        assert not ep.targeted


# -- no shared memory, actions ------------------------------------------------------------------------------


@pytest.mark.usefixtures("cached_plans")
@pytest.mark.parametrize("task", TASK_NAMES)
def test_two_environments_and_consecutive_steps_share_no_memory(task: str) -> None:
    """Even on one (cached) scene: the physics holds a copy of the scene's model."""
    a, b = make(task), make(task)
    first_a, first_b = a.reset(), b.reset()
    assert a.task.episode.scene is b.task.episode.scene  # the same cached plan
    arrays = lambda p: (p.data.qpos, p.data.qvel, p.data.ctrl, p.data.mocap_pos, p.model.geom_rgba)  # noqa: E731
    for x, y in zip(arrays(a.physics), arrays(b.physics), strict=True):
        assert not np.may_share_memory(x, y)
    second_a = a.step(np.zeros(a.action_spec().shape))
    for name, array in first_a.observation.items():
        assert not np.may_share_memory(array, first_b.observation[name]), name
        assert not np.may_share_memory(array, second_a.observation[name]), name
        np.testing.assert_array_equal(array, first_b.observation[name], err_msg=name)
    scene = a.task.episode.scene
    a.physics.model.geom_rgba[:] = 0.0
    a.physics.data.qpos[:3] += 1.0
    assert np.any(b.physics.model.geom_rgba != 0.0) and np.any(scene.model.geom_rgba != 0.0)
    np.testing.assert_array_equal(b.physics.data.qpos, scene.qpos)


@pytest.mark.usefixtures("cached_plans")
@pytest.mark.parametrize("task", TASK_NAMES)
def test_non_finite_actions_raise_one_line_and_change_nothing(task: str) -> None:
    env = make(task)
    env.reset()
    shape = env.action_spec().shape
    env.step(np.full(shape, 0.05))
    data = env.physics.data
    before = (data.qpos.copy(), data.ctrl.copy(), data.mocap_pos.copy(), data.userdata.copy(), data.time)
    for bad_value in (np.nan, np.inf, -np.inf):
        for index in (0, shape[0] - 1):
            bad = np.zeros(shape)
            bad[index] = bad_value
            with pytest.raises(mja.InvalidArgumentError, match="action must be finite") as info:
                env.step(bad)
            assert "\n" not in str(info.value)
    with pytest.raises(mja.InvalidArgumentError, match="shape") as info:
        env.step(np.zeros(8))
    assert "\n" not in str(info.value)
    after = (data.qpos, data.ctrl, data.mocap_pos, data.userdata, data.time)
    for x, y in zip(before, after, strict=True):
        np.testing.assert_array_equal(x, y)
    assert env.step(np.zeros(shape)).mid()  # still usable within the episode
    assert env.reset().first() and env.step(np.zeros(shape)).mid()


@pytest.mark.usefixtures("cached_plans")
@pytest.mark.parametrize("task", TASK_NAMES)
def test_out_of_range_actions_are_clipped_to_the_spec(task: str) -> None:
    spec = make(task).action_spec()
    rng = np.random.default_rng(0)
    wild = [
        rng.choice([-10.0, 10.0], size=spec.shape) * np.maximum(np.abs(spec.maximum), 1.0) for _ in range(5)
    ]
    a, b = make(task), make(task)
    a.reset(), b.reset()
    for action in wild:
        sa, sb = a.step(action), b.step(np.clip(action, spec.minimum, spec.maximum))
        assert sa.reward == sb.reward
        for name in sa.observation:
            np.testing.assert_array_equal(sa.observation[name], sb.observation[name], err_msg=name)


# -- determinism and the scripted policies (no cache: the whole setup is under test) -----------------------


@pytest.mark.parametrize("task", GRASP_TASKS + ARM_TASKS)
def test_the_same_random_gives_the_same_episode_and_the_script_succeeds(task: str) -> None:
    """Two environments of one ``random`` run the scripted policy bit for bit alike (scenes, plans,
    physics, observations, rewards); it succeeds, and the success is absorbing: 1 a step to the
    time limit after shaped rewards of at most MAX_SHAPED_REWARD. ``grasp_target`` runs one of the
    two with ``visualize_reward``, which changes the colours only. On the arm, every step's
    command was followed (``reachable``)."""
    visualize = task == "grasp_target"
    envs = [make(task, visualize_reward=visualize and i == 0, **SCRIPTED) for i in range(2)]
    runs = [list(run(env, ScriptedPolicy(env))) for env in envs]
    assert len(runs[0]) == len(runs[1]) == 1 + round(SCRIPTED["time_limit"] / 0.04)
    for a, b in zip(*runs, strict=True):
        assert (a.step_type, a.reward, a.discount) == (b.step_type, b.reward, b.discount)
        for name in a.observation:
            np.testing.assert_array_equal(a.observation[name], b.observation[name], err_msg=name)
    env, steps = envs[0], runs[0][1:]
    ep = env.task.episode
    assert env.task.succeeded and steps[-1].discount == 1.0, f"no success (scene seed {ep.seed})"
    succeeded = [s.observation["succeeded"] for s in steps]
    rewards = [s.reward for s in steps]
    k = succeeded.index(1.0)
    assert all(succeeded[k:]) and rewards[k:] == [1.0] * (len(rewards) - k) and len(rewards) - k >= 10
    assert max(rewards[:k]) <= spatial_grasp.MAX_SHAPED_REWARD and rewards[k - 1] > 0.5
    names = ep.object_names
    risen = env.physics.object_heights(names) - np.array([o.pose[2] for o in ep.scene.objects])
    held = env.physics.grasping(names) & (risen >= spatial_grasp.SUCCESS_RISE_M)
    assert held[ep.target_object] if ep.targeted else held.any()  # still held at the time limit
    assert ep.scene.robot is (Robot.JACO if on_arm(task) else Robot.FLOATING)
    assert all(s.observation["reachable"] == 1.0 for s in steps)
    if visualize:
        pads = [e.physics.named.model.mat_rgba[spatial_physics.PAD_MATERIAL] for e in envs]
        np.testing.assert_allclose(pads[0], spatial_physics.TIP_SUCCESS_RGBA)
        assert not np.allclose(pads[1], spatial_physics.TIP_SUCCESS_RGBA)


@pytest.mark.usefixtures("cached_plans")
@pytest.mark.parametrize("task", ["assisted", "arm_assisted"])
def test_a_failed_grasp_ends_the_assisted_episode(task: str) -> None:
    env = make(task, **SCRIPTED)
    policy, time_step = ScriptedPolicy(env), env.reset()
    while env.task.phase is Phase.REACH:
        time_step = env.step(policy(time_step))
    k = int(np.argmax(time_step.observation["selected"]))
    name = env.task.episode.object_names[env.task.episode.plan.bank.grasps[k].object_id]
    qpos = env.physics.named.data.qpos
    pose = np.array(qpos[f"{name}_free"])
    pose[0] += 3.0  # whisk the object away before the fingers close
    qpos[f"{name}_free"] = pose
    env.physics.forward()
    while not time_step.last():
        time_step = env.step(np.zeros(3))
    assert env.task.failed() and time_step.discount == 0.0 and time_step.reward < 1.0
    assert len(env.task.episode.object_names) == SMALL["n_objects"]


# -- rendering ----------------------------------------------------------------------------------------------


def magenta(pixels: np.ndarray) -> np.ndarray:
    """(h, w) where a render shows TARGET_RGBA (magenta), lit or in shade."""
    r, g, b = (pixels[..., i].astype(int) for i in range(3))
    return (r > 120) & (b > 120) & (g < 0.5 * np.minimum(r, b))


@pytest.mark.usefixtures("cached_plans")
def test_physics_renders_offscreen_with_the_target_marked() -> None:
    env = make("grasp_target")
    env.reset()
    physics, ep = env.physics, env.task.episode
    pixels = physics.render(120, 160, camera_id=spatial_grasp.DEFAULT_CAMERA)
    assert pixels.shape == (120, 160, 3) and pixels.dtype == np.uint8 and pixels.std() > 5.0
    target = physics.model.body_rootid[physics.model.geom_bodyid] == physics.model.name2id(
        ep.object_names[ep.target_object], "body"
    )
    np.testing.assert_array_equal(physics.model.geom_rgba[target], [spatial_grasp.TARGET_RGBA] * target.sum())
    others = (ep.scene.geom_object >= 0) & ~target
    np.testing.assert_array_equal(physics.model.geom_rgba[others], ep.scene.model.geom_rgba[others])
    assert magenta(physics.render(240, 320, camera_id=spatial_grasp.DEFAULT_CAMERA)).sum() > 20, (
        "no magenta target"
    )
    physics.model.geom_rgba[target] = ep.scene.model.geom_rgba[target]  # unmarked: no magenta
    assert not magenta(physics.render(240, 320, camera_id=spatial_grasp.DEFAULT_CAMERA)).any()
