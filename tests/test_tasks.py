"""The dm_control task suite (mjassist.tasks): dm_env conformance and dm_control's suite checks on
every registered task, settings and action handling, the reward (scripted policies succeed and
earn far more than random or dawdling ones) and the target shown in renders.

Scenes are small (2-3 objects) and episodes short (time limits of 0.4-1 s, 10-25 steps, and 5 s
for the 20-episode return comparisons) to keep the run time modest; episode setup (scene, scan,
grasps, plan) is about 0.2 s.
"""

from __future__ import annotations

import math
import unittest

import dm_env
import numpy as np
import pytest
from dm_control.rl import control
from dm_env import test_utils

import mjassist as mja
from mjassist import tasks
from mjassist.experiment.phases import Phase
from mjassist.experiment.setup import TrialSetup

planar_grasp = tasks.planar_grasp
planar_physics = tasks.planar_physics
MAX_CANDIDATES = planar_grasp.MAX_CANDIDATES
RandomPolicy, ScriptedPolicy = planar_grasp.RandomPolicy, planar_grasp.ScriptedPolicy

SMALL = {"n_objects": 3, "n_samples": 200}  # fewer grasp samples: setup ~0.25 s, not ~0.6 s
SHORT_S = 0.4  # 10 control steps
# The planar domain's pairs (spatial_grasp has its own checks: tests/test_spatial_tasks.py).
PLANAR_TASKS = tuple(("planar_grasp", t) for t in tasks.TASKS_BY_DOMAIN["planar_grasp"])
TASKS = [pytest.param(d, t, id=f"{d}-{t}") for d, t in PLANAR_TASKS]

# Observations that are the plan's, constant within an episode: they must change between episodes.
STATIC = {"candidate_poses", "candidate_apertures", "target_grasp"}
# Indices into the plan, constant within an episode: checked against the episode's plan instead.
PLAN_INDICES = {"candidate_mask", "target_candidate"}
# Rarely non-zero under random actions (as dm_control's suite test exempts touch sensors).
RARE = {"fingertip_touch", "succeeded"}
# One-hot: only the array as a whole must change (a slot may never be selected).
ONE_HOT = {"selected"}
# Per-candidate arrays whose padding slots (candidate_mask 0) are exactly 0 and may stay so.
PADDED = {"candidate_costs", "candidate_belief"}


def make(task: str, seed: int | None = 0, time_limit: float = SHORT_S, **kwargs) -> control.Environment:
    env_kwargs = kwargs.pop("environment_kwargs", None)
    task_kwargs = {"random": seed, "time_limit": time_limit, **SMALL, **kwargs}
    return tasks.load("planar_grasp", task, task_kwargs=task_kwargs, environment_kwargs=env_kwargs)


def run(env: control.Environment, policy, episodes: int = 2, max_steps: int = 1000):
    """Time steps of ``episodes`` episodes (each at most ``max_steps`` long)."""
    for _ in range(episodes):
        time_step = env.reset()
        yield time_step
        for _ in range(max_steps):
            if time_step.last():
                break
            time_step = env.step(policy(time_step))
            yield time_step


# -- dm_env's conformance mixin, once per task ------------------------------------------------------


def _conformance_case(task: str) -> type:
    class Conformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
        def make_object_under_test(self):
            return make(task)

        def make_action_sequence(self):
            policy = RandomPolicy(self.environment.action_spec(), seed=0)
            for _ in range(math.ceil(SHORT_S / 0.04) + 2):  # past the time limit: LAST, then FIRST
                yield policy(None)

        def test_sequence_reaches_the_end(self):
            self.environment.reset()
            steps = [self.environment.step(a) for a in self.make_action_sequence()]
            assert any(s.last() for s in steps) and steps[-1].first() is False

    Conformance.__name__ = Conformance.__qualname__ = f"TestConformance_{task}"
    return Conformance


for _domain, _task in PLANAR_TASKS:
    globals()[f"TestConformance_{_task}"] = _conformance_case(_task)


# -- the suite's registry and loader ----------------------------------------------------------------


def test_registry_is_importable_from_the_package() -> None:
    assert tasks.__name__ == "mjassist.tasks" and planar_grasp.__name__ == "mjassist.tasks.planar_grasp"
    names = ("manual", "assisted", "grasp_target")
    spatial = (*names, *(f"arm_{t}" for t in names), "pick_place", "arm_pick_place")
    assert tuple(("planar_grasp", t) for t in names) == PLANAR_TASKS
    assert PLANAR_TASKS + tuple(("spatial_grasp", t) for t in spatial) == tasks.ALL_TASKS
    assert sum(len(t) for t in tasks.TASKS_BY_DOMAIN.values()) == len(tasks.ALL_TASKS)
    assert set(tasks.BENCHMARKING) | set(tasks.EASY) | set(tasks.HARD) == set(tasks.ALL_TASKS)
    assisted = {("planar_grasp", t) for t in names[1:]} | {
        ("spatial_grasp", t) for t in spatial if "manual" not in t
    }
    assert set(tasks.ASSISTED) == assisted


def test_unknown_names_raise_listing_the_valid_ones() -> None:
    with pytest.raises(mja.InvalidArgumentError, match=r"unknown domain 'cartpole'.*planar_grasp"):
        tasks.load("cartpole", "balance")
    with pytest.raises(mja.InvalidArgumentError, match=r"unknown task 'reach'.*'manual', 'assisted'"):
        tasks.load("planar_grasp", "reach")
    with pytest.raises(mja.InvalidArgumentError, match=r"unknown task_kwargs \['objects'\].*n_objects"):
        tasks.load("planar_grasp", "assisted", task_kwargs={"objects": 3})
    with pytest.raises(mja.InvalidArgumentError, match="choose one of"):
        make("assisted", mode="telepathy")
    with pytest.raises(mja.InvalidArgumentError, match="use the 'manual' task"):
        make("grasp_target", mode="manual")
    with pytest.raises(mja.InvalidArgumentError, match="n_objects"):
        make("manual", n_objects=0)


NAN, INF = float("nan"), float("inf")
BAD_SETTINGS = [
    # (task_kwargs, environment_kwargs, error, what the message must say)
    ({"time_limit": NAN}, None, mja.InvalidArgumentError, r"task time_limit must be > 0 s.*got nan"),
    (
        {"time_limit": 0.0},
        None,
        mja.InvalidArgumentError,
        r"time_limit must be > 0 s \(inf for no limit\); got 0.0",
    ),
    ({"time_limit": -1}, None, mja.InvalidArgumentError, r"time_limit .*got -1"),
    ({"time_limit": "5"}, None, mja.InvalidTypeError, r"time_limit must be a number of seconds; got '5'"),
    ({"time_limit": True}, None, mja.InvalidTypeError, r"time_limit .*got True"),
    ({}, {"time_limit": NAN}, mja.InvalidArgumentError, r"environment time_limit must be > 0 s.*got nan"),
    ({}, {"time_limit": -INF}, mja.InvalidArgumentError, r"environment time_limit .*got -inf"),
    ({}, {"n_sub_steps": 0}, mja.InvalidArgumentError, r"n_sub_steps must be >= 1 .*got 0"),
    ({}, {"n_sub_steps": -3}, mja.InvalidArgumentError, r"n_sub_steps must be >= 1 .*got -3"),
    ({}, {"n_sub_steps": 2.5}, mja.InvalidTypeError, r"n_sub_steps must be an integer >= 1; got 2.5"),
    ({}, {"n_sub_steps": True}, mja.InvalidTypeError, r"n_sub_steps .*got True"),
    (
        {},
        {"control_timestep": NAN},
        mja.InvalidArgumentError,
        r"control_timestep must be a positive multiple of the physics timestep 0.002 s .*got nan",
    ),
    ({}, {"control_timestep": INF}, mja.InvalidArgumentError, r"control_timestep .*got inf"),
    ({}, {"control_timestep": 0.0}, mja.InvalidArgumentError, r"control_timestep .*got 0.0"),
    ({}, {"control_timestep": -0.04}, mja.InvalidArgumentError, r"control_timestep .*got -0.04"),
    ({}, {"control_timestep": 0.001}, mja.InvalidArgumentError, r"control_timestep .*got 0.001"),
    ({}, {"control_timestep": 0.005}, mja.InvalidArgumentError, r"control_timestep .*got 0.005"),
    (
        {},
        {"control_timestep": "0.04"},
        mja.InvalidTypeError,
        r"control_timestep must be a number of seconds; got '0.04'",
    ),
    ({}, {"control_timestep": 0.04, "n_sub_steps": 20}, mja.InvalidArgumentError, r"not both"),
    (
        {},
        {"timelimit": 5.0},
        mja.InvalidArgumentError,
        r"unknown environment_kwargs \['timelimit'\]; accepted: .*'time_limit'",
    ),
    ({}, {"flat_observation": "yes"}, mja.InvalidTypeError, r"flat_observation must be a bool; got 'yes'"),
    ({}, [("time_limit", 1.0)], mja.InvalidTypeError, r"environment_kwargs must be a dict or None"),
    ({"random": -1}, None, mja.InvalidArgumentError, r"random must be a seed in \[0, 2\*\*32 - 1\]; got -1"),
    ({"random": 2**32}, None, mja.InvalidArgumentError, r"random must be a seed .*got 4294967296"),
    (
        {"random": 1.5},
        None,
        mja.InvalidTypeError,
        r"random must be an int seed, a numpy RandomState or Generator, or None; got 1.5",
    ),
    ({"random": "0"}, None, mja.InvalidTypeError, r"random must be .*got '0'"),
    ({"n_objects": 13}, None, mja.InvalidArgumentError, r"n_objects must be in \[1, 12\]; got 13"),
    ({"n_objects": 2.0}, None, mja.InvalidTypeError, r"n_objects must be an integer; got 2.0"),
    ({"n_samples": 0}, None, mja.InvalidArgumentError, r"n_samples must be in \[1, 100000\]; got 0"),
    ({"verify": "yes"}, None, mja.InvalidTypeError, r"verify must be a bool; got 'yes'"),
]


@pytest.mark.parametrize(
    ("task_kwargs", "environment_kwargs", "error", "message"),
    BAD_SETTINGS,
    ids=[repr(t or e) for t, e, *_ in BAD_SETTINGS],
)
def test_bad_settings_raise_the_library_errors_when_loading(
    task_kwargs, environment_kwargs, error, message
) -> None:
    for task in ("manual", "grasp_target"):
        with pytest.raises(error, match=message) as info:
            tasks.load("planar_grasp", task, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)
        assert isinstance(info.value, mja.MjassistError) and "\n" not in str(info.value)


def test_bad_task_kwargs_and_flags_raise_the_library_errors() -> None:
    with pytest.raises(mja.InvalidTypeError, match="task_kwargs must be a dict or None"):
        tasks.load("planar_grasp", "manual", task_kwargs=[("random", 0)])
    with pytest.raises(mja.InvalidTypeError, match="visualize_reward must be a bool; got 1"):
        tasks.load("planar_grasp", "manual", visualize_reward=1)
    with pytest.raises(mja.InvalidArgumentError, match="choose one of"):
        tasks.load("planar_grasp", "assisted", task_kwargs={"mode": None})


def test_good_settings_are_accepted() -> None:
    env = make("manual", time_limit=INF, environment_kwargs={"control_timestep": 0.06, "legacy_step": False})
    assert env.control_timestep() == pytest.approx(0.06)
    env = make("assisted", time_limit=1, environment_kwargs={"time_limit": 0.4, "n_sub_steps": np.int64(10)})
    assert env.control_timestep() == pytest.approx(0.02)
    # A numpy Generator is taken as the task's random state: the same seed, the same scenes.
    poses = []
    for _ in range(2):
        env = make("manual", seed=np.random.default_rng(7))
        poses.append(env.reset().observation["object_poses"])
    np.testing.assert_array_equal(*poses)


# -- dm_control's suite checks, on every task --------------------------------------------------------


@pytest.mark.parametrize(("domain", "task"), TASKS)
def test_observations_rewards_and_discounts_match_the_specs(domain: str, task: str) -> None:
    env = make(task)
    spec = env.observation_spec()
    assert len(spec) == len(env.task.observation_shapes())
    for time_step in run(env, RandomPolicy(env.action_spec(), seed=1)):
        obs = dict(time_step.observation)
        for name, s in spec.items():
            value = obs.pop(name)
            assert value.shape == s.shape and value.dtype == s.dtype == np.float64, name
            assert np.all(np.isfinite(value)), name
        assert not obs, f"observations not in the spec: {sorted(obs)}"
        if time_step.first():
            assert time_step.reward is None and time_step.discount is None
        else:
            assert isinstance(time_step.reward, float) and 0.0 <= time_step.reward <= 1.0
            assert isinstance(time_step.discount, float) and 0.0 <= time_step.discount <= 1.0


@pytest.mark.parametrize(("domain", "task"), TASKS)
def test_the_same_seed_gives_the_same_trajectory(domain: str, task: str) -> None:
    runs = []
    for _ in range(2):
        env = make(task, seed=0)
        runs.append(list(run(env, RandomPolicy(env.action_spec(), seed=0))))
    assert len(runs[0]) == len(runs[1])
    for a, b in zip(*runs, strict=True):
        assert (a.step_type, a.reward, a.discount) == (b.step_type, b.reward, b.discount)
        for name in a.observation:
            np.testing.assert_array_equal(a.observation[name], b.observation[name], err_msg=name)


@pytest.mark.parametrize(("domain", "task"), TASKS)
def test_consecutive_observations_share_no_memory(domain: str, task: str) -> None:
    env = make(task)
    first = env.reset()
    second = env.step(np.zeros(env.action_spec().shape))
    for name, array in first.observation.items():
        assert not np.may_share_memory(array, second.observation[name]), name


@pytest.mark.parametrize(("domain", "task"), TASKS)
def test_observations_are_not_constant(domain: str, task: str) -> None:
    """dm_control's rule (no element constant over two random episodes), adapted to the plan's
    observations: see STATIC, PLAN_INDICES, RARE, ONE_HOT and PADDED above."""
    env = make(task, seed=0, time_limit=1.0)
    episodes: list[list[dict[str, np.ndarray]]] = []
    for time_step in run(env, RandomPolicy(env.action_spec(), seed=0)):
        if time_step.first():
            episodes.append([])
            ep = env.task.episode
            m = len(ep.plan.bank)
            mask = time_step.observation["candidate_mask"]
            np.testing.assert_array_equal(mask, np.arange(MAX_CANDIDATES) < m)
            if "target_candidate" in time_step.observation:
                assert np.argmax(time_step.observation["target_candidate"]) == ep.intended
        episodes[-1].append(time_step.observation)
    assert len(episodes) == 2
    failures = []
    for name in env.observation_spec():
        per_episode = [np.array([o[name] for o in steps]) for steps in episodes]
        stacked = np.concatenate(per_episode)
        if name in STATIC | PLAN_INDICES:
            assert all(np.all(e == e[0]) for e in per_episode), f"{name} changed within an episode"
            if name in STATIC and np.array_equal(per_episode[0][0], per_episode[1][0]):
                failures.append(name)
            continue
        if name in RARE:
            continue
        constant = np.all(stacked == stacked[0], axis=0)
        if name in ONE_HOT:
            constant = np.all(constant)
        elif name in PADDED:
            masks = np.concatenate([np.array([o["candidate_mask"] for o in steps]) for steps in episodes])
            constant &= np.any(masks, axis=0)
        if np.any(constant):
            failures.append(name)
    assert not failures, f"constant observation elements: {failures}"


@pytest.mark.parametrize(("domain", "task"), TASKS)
def test_initial_states_are_randomised(domain: str, task: str) -> None:
    env = make(task, seed=42)
    first, second = env.reset().observation, env.reset().observation
    assert not all(np.array_equal(first[k], second[k]) for k in first)
    assert not np.array_equal(first["object_poses"], second["object_poses"])


@pytest.mark.parametrize(("domain", "task"), TASKS)
def test_environment_kwargs_are_honoured(domain: str, task: str) -> None:
    env = make(task, environment_kwargs={"time_limit": 0.2})  # overrides the task's 0.4 s
    steps = list(run(env, lambda ts: np.zeros(env.action_spec().shape), episodes=1))
    assert len(steps) == 1 + 5 and steps[-1].last() and steps[-1].discount == 1.0

    env = make(task, environment_kwargs={"control_timestep": 0.08})
    assert env.control_timestep() == pytest.approx(0.08) and env.task.control_timestep == pytest.approx(0.08)
    env.reset()
    assert env.task.episode.plan.bank.dt_s == pytest.approx(0.08)
    assert len(list(run(env, lambda ts: np.zeros(env.action_spec().shape), episodes=1))) == 1 + 5

    env = make(task, environment_kwargs={"n_sub_steps": 10})
    assert env.control_timestep() == pytest.approx(0.02)

    env = make(task, environment_kwargs={"flat_observation": True})
    assert set(env.observation_spec()) == {control.FLAT_OBSERVATION_KEY}
    size = sum(math.prod(s) for s in env.task.observation_shapes().values())
    assert env.reset().observation[control.FLAT_OBSERVATION_KEY].shape == (size,)


# -- actions -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("domain", "task"), TASKS)
def test_out_of_range_actions_are_clipped_to_the_spec(domain: str, task: str) -> None:
    spec = make(task).action_spec()
    assert isinstance(spec, dm_env.specs.BoundedArray)
    rng = np.random.default_rng(0)
    wild = [
        rng.choice([-10.0, 10.0], size=spec.shape) * np.maximum(np.abs(spec.maximum), 1.0) for _ in range(8)
    ]
    a, b = make(task), make(task)
    a.reset(), b.reset()
    for action in wild:
        sa, sb = a.step(action), b.step(np.clip(action, spec.minimum, spec.maximum))
        assert sa.reward == sb.reward
        for name in sa.observation:
            np.testing.assert_array_equal(sa.observation[name], sb.observation[name], err_msg=name)


@pytest.mark.parametrize(("domain", "task"), TASKS)
def test_nan_actions_raise_and_leave_the_environment_usable(domain: str, task: str) -> None:
    env = make(task)
    env.reset()
    shape = env.action_spec().shape
    bad = np.zeros(shape)
    bad[0] = np.nan
    with pytest.raises(mja.InvalidArgumentError, match="action must be finite"):
        env.step(bad)
    with pytest.raises(mja.InvalidArgumentError, match="shape"):
        env.step(np.zeros(7))
    assert env.step(np.zeros(shape)).mid()  # still usable within the episode
    assert env.reset().first()
    assert env.step(np.zeros(shape)).mid()


# -- scripted policies, rewards, rendering --------------------------------------------------------------


@pytest.mark.parametrize("task", ["assisted", "grasp_target", "manual"])
def test_a_scripted_policy_succeeds_and_success_is_absorbing(task: str) -> None:
    """5-object clutter; success pays 1 a step to the time limit while the system holds the object."""
    env = tasks.load("planar_grasp", task, task_kwargs={"random": 1, "time_limit": 7.0})
    policy = ScriptedPolicy(env)
    for _ in range(2):
        time_step, rewards, succeeded = env.reset(), [], []
        ep = env.task.episode
        while not time_step.last():
            time_step = env.step(policy(time_step))
            rewards.append(time_step.reward)
            succeeded.append(time_step.observation["succeeded"])
        assert env.task.succeeded and time_step.discount == 1.0, f"no success (seed {ep.seed})"
        k = succeeded.index(1.0)  # the step of success
        assert all(succeeded[k:]) and rewards[k:] == [1.0] * (len(rewards) - k)
        assert len(rewards) - k >= 10  # absorbing for a while, not only at the last step
        assert max(rewards[:k]) <= planar_grasp.MAX_SHAPED_REWARD and rewards[k - 1] > 0.5  # shaped, then 1
        names = ep.object_names
        risen = env.physics.object_heights(names) - np.array([o.pose[1] for o in ep.scene.objects])
        held = env.physics.grasping(names) & (risen >= planar_grasp.SUCCESS_RISE_M)
        assert held[ep.target_object] if task == "grasp_target" else held.any()  # still held at the end


RETURN_EPISODES = 20
RETURN_TASK_KWARGS = {"random": 0, "n_objects": 2, "n_samples": 100, "time_limit": 5.0}  # 125 steps


def episode_return(env: control.Environment, policy) -> tuple[float, bool]:
    """The undiscounted return of one episode of ``policy`` and whether it succeeded."""
    time_step, total = env.reset(), 0.0
    while not time_step.last():
        time_step = env.step(policy(time_step))
        assert 0.0 <= time_step.reward <= 1.0
        total += time_step.reward
    return total, env.task.succeeded


class Dawdler(ScriptedPolicy):
    """``manual``: the scripted approach, then it hovers at the grasp with open fingers forever,
    as near the shaped reward's most as a policy that never succeeds can stay."""

    def __call__(self, time_step) -> np.ndarray:
        action = super().__call__(time_step)
        action[3] = self._aperture  # never close
        if self.phases.phase is not Phase.REACH:
            action[:2] = 0.0  # nor lift
        return action


@pytest.mark.parametrize("task", ["manual", "assisted", "grasp_target"])
def test_success_is_worth_far_more_than_random_or_dawdling(task: str) -> None:
    """Over 20 paired episodes (the same seed gives the same scenes), the scripted policy succeeds
    in most and its mean return is at least 5x the random policy's; in ``manual`` it also beats,
    scene by scene, a policy that reaches the grasp and hovers there (the most a policy that never
    succeeds can farm from the shaping, whatever the time limit)."""
    env = tasks.load("planar_grasp", task, task_kwargs=RETURN_TASK_KWARGS)
    scripted = [episode_return(env, ScriptedPolicy(env)) for _ in range(RETURN_EPISODES)]
    env = tasks.load("planar_grasp", task, task_kwargs=RETURN_TASK_KWARGS)
    random_policy = RandomPolicy(env.action_spec(), seed=0)
    random = [episode_return(env, random_policy) for _ in range(RETURN_EPISODES)]
    scripted_mean = np.mean([r for r, _ in scripted])
    random_mean = np.mean([r for r, _ in random])
    assert np.mean([s for _, s in scripted]) >= 0.8 and not any(s for _, s in random)
    # Measured (seeds 0 and 1): 65-70 against 7-9.5, 7-9x. Under the former reward (1 at the
    # success, which ended the episode) the scripted policy earned ~32 here, ~3.5x, and the
    # dawdler below beat it; at the default 20 s random actions out-earned it.
    assert scripted_mean >= 5.0 * random_mean, (scripted_mean, random_mean)
    if task == "manual":
        env = tasks.load("planar_grasp", task, task_kwargs=RETURN_TASK_KWARGS)
        dawdler = Dawdler(env)
        for succeeding, ok in scripted[:5]:  # the same 5 scenes
            dawdling, dawdled_ok = episode_return(env, dawdler)
            assert ok and not dawdled_ok and succeeding > dawdling, (succeeding, dawdling)


def test_a_failed_grasp_ends_the_assisted_episode() -> None:
    env = tasks.load("planar_grasp", "assisted", task_kwargs={"random": 1, "time_limit": 15.0})
    policy, time_step = ScriptedPolicy(env), env.reset()
    while env.task.phase is Phase.REACH:
        time_step = env.step(policy(time_step))
    k = int(np.argmax(time_step.observation["selected"]))
    name = env.task.episode.object_names[env.task.episode.plan.bank.grasps[k].object_id]
    env.physics.named.data.qpos[f"{name}_x"] += 3.0  # whisk the object away before the fingers close
    env.physics.forward()
    while not time_step.last():
        time_step = env.step(np.zeros(2))
    assert env.task.failed() and time_step.discount == 0.0 and time_step.reward < 1.0


@pytest.mark.parametrize("task", ["manual", "assisted", "grasp_target"])
def test_an_episode_is_set_up_as_a_trial(task: str) -> None:
    """One setup type: an episode's setup is a ``TrialSetup``, untargeted (any object counts)
    unless the task has a target; the targeted one is what a trial on that scene and target is."""
    assert planar_grasp.Episode is TrialSetup
    env = make(task, seed=0)
    env.reset()
    ep = env.task.episode
    assert isinstance(ep, TrialSetup) and ep.setup_time_s > 0.0
    assert ep.object_names == [o.name for o in ep.scene.objects]
    if task == "grasp_target":
        assert ep.targeted and ep.plan.bank.grasps[ep.intended].object_id == ep.target_object
        same = TrialSetup.from_plan(ep.scene, ep.features, ep.plan, ep.seed, target=ep.target_object)
        assert (same.target_object, same.intended) == (ep.target_object, ep.intended)
        np.testing.assert_array_equal(ep.intended_pose, ep.plan.bank.grasps[ep.intended].pose)
    else:
        assert not ep.targeted and (ep.target_object, ep.intended) == (-1, -1)
        with pytest.raises(mja.InvalidArgumentError, match="no target"):
            _ = ep.intended_pose


def test_rendering_and_reward_visualisation() -> None:
    env = tasks.load(
        "planar_grasp",
        "grasp_target",
        task_kwargs={"random": 0, "time_limit": 5.0, **SMALL},
        visualize_reward=True,
    )
    time_step = env.reset()
    pixels = env.physics.render(120, 160, camera_id="front")
    assert pixels.shape == (120, 160, 3) and pixels.dtype == np.uint8 and pixels.std() > 5.0
    before = env.physics.named.model.mat_rgba["tip_mat"].copy()
    policy = ScriptedPolicy(env)
    while not time_step.last():
        time_step = env.step(policy(time_step))
    np.testing.assert_allclose(env.physics.named.model.mat_rgba["tip_mat"], planar_physics.TIP_SUCCESS_RGBA)
    assert not np.allclose(before, planar_physics.TIP_SUCCESS_RGBA)


def project(physics, point: np.ndarray, camera: str, height: int, width: int) -> np.ndarray:
    """(2,) the pixel (column, row) of world ``point`` in a ``height`` x ``width`` render."""
    eye = physics.named.data.cam_xpos[camera]
    R_world_cam = physics.named.data.cam_xmat[camera].reshape(3, 3)
    p_cam = R_world_cam.T @ (point - eye)  # the camera looks along its -z, x right, y up
    f = 0.5 * height / math.tan(math.radians(physics.named.model.cam_fovy[camera]) / 2.0)
    return np.array([width / 2.0 + f * p_cam[0] / -p_cam[2], height / 2.0 - f * p_cam[1] / -p_cam[2]])


def magenta(pixels: np.ndarray) -> np.ndarray:
    """(h, w) where a render shows TARGET_RGBA (magenta), lit or in shade."""
    r, g, b = (pixels[..., i].astype(int) for i in range(3))
    return (r > 120) & (b > 120) & (g < 0.5 * np.minimum(r, b))


def test_the_target_is_marked_in_renders() -> None:
    env = make("grasp_target", seed=3)
    h, w = 240, 320
    for _ in range(2):
        env.reset()
        physics, ep = env.physics, env.task.episode
        marked = physics.render(h, w, camera_id="front")
        target = physics.model.body_rootid[physics.model.geom_bodyid] == physics.model.name2id(
            ep.object_names[ep.target_object], "body"
        )
        np.testing.assert_array_equal(
            physics.model.geom_rgba[target], [planar_grasp.TARGET_RGBA] * target.sum()
        )
        others = (ep.scene.geom_object >= 0) & ~target
        np.testing.assert_array_equal(physics.model.geom_rgba[others], ep.scene.model.geom_rgba[others])
        mask = magenta(marked)
        assert mask.sum() > 20, "no magenta target in the render"
        rows, cols = np.nonzero(mask)
        centre = physics.data.geom_xpos[target].mean(axis=0)
        col, row = project(physics, centre, "front", h, w)
        assert abs(np.mean(cols) - col) < 8 and abs(np.mean(rows) - row) < 8, (
            (np.mean(cols), np.mean(rows)),
            (col, row),
        )
        physics.model.geom_rgba[target] = ep.scene.model.geom_rgba[target]  # unmarked: no magenta
        assert not magenta(physics.render(h, w, camera_id="front")).any()
