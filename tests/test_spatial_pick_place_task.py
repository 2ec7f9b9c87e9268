"""The pick-and-place tasks of the ``spatial_grasp`` domain (``pick_place``, ``arm_pick_place``):
the scripted policy sets the object down inside its region (read back from the physics), bit for
bit alike from one ``random``; the grasp is ``assisted``'s step for step; the reward's stages; and
the failures that end an episode with discount 0 (a release at the wrong region, a dropped object,
no region the arm can reach). The suite's generic checks (conformance, specs, no shared memory,
action checks) run on these tasks in test_spatial_tasks.py, whose helpers and plan cache this
file shares."""

from __future__ import annotations

import itertools
from typing import Any

import dm_env
import numpy as np
import pytest
from test_spatial_tasks import SMALL, ScriptedPolicy, cached_plans, make, run  # noqa: F401 (a fixture)

from mjassist import tasks
from mjassist.experiment.phases import SUCCESS_RISE_M
from mjassist.experiment.pick_place import REST_SPEED_M_S
from mjassist.experiment.place import PlaceRegion, place_regions
from mjassist.names import Robot

spatial_pick_place = tasks.spatial_pick_place
PickPlaceScriptedPolicy, Stage = spatial_pick_place.PickPlaceScriptedPolicy, spatial_pick_place.Stage
MAX_SHAPED_REWARD = tasks.spatial_grasp.MAX_SHAPED_REWARD
TIME_LIMIT_S = 12.0  # the script places by about 9.5 s on this scene, either embodiment
SCRIPTED: dict[str, Any] = {
    "random": 1,
    "time_limit": TIME_LIMIT_S,
    **SMALL,
}  # a dev scene where the script places


def stages_in_order(stages: list[str]) -> list[str]:
    return [s for s, _ in itertools.groupby(stages)]


@pytest.mark.parametrize("task", ["pick_place", "arm_pick_place"])
def test_the_same_random_gives_the_same_episode_and_the_script_places_the_object(task: str) -> None:
    """No plan cache: the whole setup is under test. The scripted policy grasps, carries and
    releases; the object comes to rest inside the intended region (the physics says so), the
    success is absorbing, and the observations follow the stages."""
    envs = [make(task, **SCRIPTED) for _ in range(2)]
    runs, stages = [], []
    for env in envs:
        steps, seen = [], []
        for time_step in run(env, PickPlaceScriptedPolicy(env)):
            steps.append(time_step)
            seen.append(env.task.stage.value)
        runs.append(steps)
        stages.append(seen)
    assert len(runs[0]) == len(runs[1]) == 1 + round(TIME_LIMIT_S / 0.04)
    for a, b in zip(*runs, strict=True):
        assert (a.step_type, a.reward, a.discount) == (b.step_type, b.reward, b.discount)
        for name in a.observation:
            np.testing.assert_array_equal(a.observation[name], b.observation[name], err_msg=name)
    assert stages[0] == stages[1]
    env, steps, stage = envs[0], runs[0][1:], stages[0][1:]
    t, ep, physics = env.task, env.task.episode, env.physics
    assert ep.scene.robot is (Robot.JACO if task.startswith("arm_") else Robot.FLOATING)
    assert t.succeeded and t.failure is None and steps[-1].discount == 1.0, f"{t.failure} (seed {ep.seed})"
    assert stages_in_order(stage) == ["grasp", "carry", "release", "retreat", "settle"]

    # the physics outcome: the held object at rest on the table inside the intended region
    name = ep.object_names[t.held_object]
    region = t.regions[t.intended_region]
    xy = physics.object_poses([name])[0, :2]
    assert region.contains(xy) and region.distance_m(xy) < 0.02, xy
    assert np.linalg.norm(physics.object_velocities([name])[0]) < REST_SPEED_M_S
    rise = physics.object_heights([name])[0] - ep.scene.objects[t.held_object].pose[2]
    assert abs(rise) < 0.01 and not physics.fingertip_contacts([name]).any()
    assert t.intended_region in {t.place_plan.region_of(k) for k in range(len(t.place_plan.bank))}

    # the reward: shaped grasp, the hold, the carry's progress, then 1 to the time limit
    rewards = [s.reward for s in steps]
    k = [s.observation["succeeded"] for s in steps].index(1.0)
    assert rewards[k:] == [1.0] * (len(rewards) - k) and len(rewards) - k >= 10
    assert all(s == "settle" for s in stage[k:]) and max(rewards[:k]) < 1.0
    carry = [i for i, s in enumerate(stage) if s == "carry"]
    assert max(rewards[: carry[0]]) <= MAX_SHAPED_REWARD < min(rewards[carry[0] : k])
    assert rewards[carry[-1]] > rewards[carry[0]] + 0.2  # the carry brought the object nearer

    # the observations of the place
    obs = [s.observation for s in steps]
    centres = np.array([r.centre_m for r in place_regions(ep.scene, ep.seed)])
    assert all(np.array_equal(o["region_centres"], centres) for o in obs)
    assert [o["carrying"] for o in obs] == [float(s == "carry") for s in stage]
    one_hot = np.eye(spatial_pick_place.N_REGIONS)[t.intended_region]
    assert all(not o["intended_region"].any() and not o["place_belief"].any() for o in obs[: carry[0]])
    assert all(np.array_equal(o["intended_region"], one_hot) for o in obs[carry[0] :])
    belief = obs[carry[-1] + 1]["place_belief"]  # the release step's: the carry's last update
    assert belief.sum() == pytest.approx(1.0) and int(np.argmax(belief)) == t.intended_region
    assert all(np.array_equal(o["place_belief"], belief) for o in obs[carry[-1] + 1 :])  # held since


@pytest.mark.usefixtures("cached_plans")
def test_the_grasp_is_the_assisted_tasks_step_for_step() -> None:
    """Until the object is held aloft, ``pick_place`` is ``assisted``: the same scene, actions,
    physics and rewards; from then on ``assisted`` pays its success, ``pick_place`` the hold."""
    a, b = make("assisted", **SCRIPTED), make("pick_place", **SCRIPTED)
    sa, sb = a.reset(), b.reset()
    pa, pb = ScriptedPolicy(a), PickPlaceScriptedPolicy(b)
    while not sa.observation["succeeded"]:
        assert b.task.held_object < 0
        for name in sa.observation:
            np.testing.assert_array_equal(sa.observation[name], sb.observation[name], err_msg=name)
        assert sa.reward == sb.reward
        sa, sb = a.step(pa(sa)), b.step(pb(sb))
    assert sa.reward == 1.0 and sb.reward == MAX_SHAPED_REWARD and not sb.observation["succeeded"]
    assert b.task.held_object >= 0 and b.task.stage is Stage.GRASP
    held = b.physics.object_heights(b.task.episode.object_names) - b.task._heights0
    assert held[b.task.held_object] >= SUCCESS_RISE_M


def _to_the_carry(env: Any, policy: Any) -> dm_env.TimeStep:
    time_step = env.reset()
    while env.task.stage is Stage.GRASP:
        assert not time_step.last(), env.task.failure
        time_step = env.step(policy(time_step))
    return time_step


@pytest.mark.usefixtures("cached_plans")
def test_a_release_at_the_other_region_ends_the_episode_with_discount_0() -> None:
    """The user heads for the region not intended; the assistant follows them there and releases:
    the release is outside the intended region, so the episode ends."""
    env = make("pick_place", **SCRIPTED)
    policy = PickPlaceScriptedPolicy(env)
    time_step = _to_the_carry(env, policy)
    other = 1 - env.task.intended_region
    wrong = dict(time_step.observation, intended_region=np.eye(2)[other])
    time_step = env.step(policy(time_step._replace(observation=wrong)))  # the policy aims there
    while not time_step.last():
        time_step = env.step(policy(time_step))
    t = env.task
    assert time_step.discount == 0.0 and time_step.reward < 1.0 and not t.succeeded
    assert t.stage is Stage.RELEASE and "outside the intended region" in t.failure
    xy = env.physics.object_poses([t.episode.object_names[t.held_object]])[0, :2]
    assert t.regions[other].distance_m(xy) < 0.02 and not t.regions[t.intended_region].contains(xy)
    assert int(np.argmax(time_step.observation["place_belief"])) == other


@pytest.mark.usefixtures("cached_plans")
def test_a_dropped_object_ends_the_carry_with_discount_0() -> None:
    env = make("pick_place", **SCRIPTED)
    policy = PickPlaceScriptedPolicy(env)
    time_step = _to_the_carry(env, policy)
    t = env.task
    qpos = env.physics.named.data.qpos
    joint = f"{t.episode.object_names[t.held_object]}_free"
    pose = np.array(qpos[joint])
    pose[0] += 3.0  # whisked out of the fingers
    qpos[joint] = pose
    env.physics.forward()
    time_step = env.step(policy(time_step))
    assert time_step.last() and time_step.discount == 0.0 and t.failure == "the carried object was dropped"


@pytest.mark.usefixtures("cached_plans")
def test_an_arm_that_reaches_no_region_ends_the_episode_at_the_carry(monkeypatch: pytest.MonkeyPatch) -> None:
    """Regions 1.5 m beside the table: the arm's IK reaches neither, so no place can be planned."""
    far = (PlaceRegion(np.array([-1.5, 0.0])), PlaceRegion(np.array([1.5, 0.0])))
    monkeypatch.setattr(spatial_pick_place, "place_regions", lambda scene, seed: far)
    env = make("arm_pick_place", **SCRIPTED)
    policy = PickPlaceScriptedPolicy(env)
    time_step = env.reset()
    np.testing.assert_array_equal(time_step.observation["region_centres"], [[-1.5, 0.0], [1.5, 0.0]])
    while not time_step.last():
        time_step = env.step(policy(time_step))
    t = env.task
    assert time_step.discount == 0.0 and t.held_object >= 0 and t.intended_region == -1
    assert t.failure.startswith("no place region could be planned (arm:")
    assert len(t.place_plan.bank) == 0 and len(t.place_plan.rejections) == 2
    assert not time_step.observation["intended_region"].any() and time_step.reward == MAX_SHAPED_REWARD
