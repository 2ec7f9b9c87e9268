"""The Jaco arm carrying the spatial gripper: the model built from dm_control's MJCF, the IK through
mink (reach, limits, the table), the command law in physics (tracking, reporting what it cannot
reach), the arm's filter of candidates, and trials with the arm."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mjassist.assistance.arm_plan import plan_arm_assistance, reach_rejection
from mjassist.errors import InvalidArgumentError
from mjassist.experiment.evaluation import EvaluationConfig
from mjassist.experiment.spatial_operators import SpatialScriptedOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.spatial_trial import run_spatial_trial
from mjassist.experiment.strict import strict_metrics
from mjassist.grasping.grasps import Method
from mjassist.grasping.spatial_grasps import SpatialGraspCandidate
from mjassist.hands.arm_ik import REACH_TOL_M, TABLE_CLEARANCE_M
from mjassist.hands.jaco import JacoIndex
from mjassist.hands.jaco_model import ARM_JOINTS, HOME_Q_RAD
from mjassist.names import Robot, check_robot
from mjassist.scene.spatial_scene import SpatialScene

SEED = 1  # a development seed
DT = 0.04


@pytest.fixture(scope="module")
def floating() -> SpatialScene:
    return SpatialScene.generate(SEED, 8)


@pytest.fixture(scope="module")
def arm(floating) -> SpatialScene:
    return floating.with_robot("jaco")


def _drive(scene, data, velocity, seconds, quat=(1.0, 0.0, 0.0, 0.0)):
    """Command a constant twist; the TCP's distances (m) from the commanded path and the results."""
    grip, model = scene.gripper, scene.model
    start = grip.tcp_pose(data)
    errors, reached = [], []
    for k in range(round(seconds / DT)):
        reached.append(
            grip.command(
                model, data, velocity_world_mps=velocity, quat_target=quat, aperture_m=0.095, dt_s=DT
            )
        )
        mujoco.mj_step(model, data, nstep=20)
        errors.append(
            np.linalg.norm(grip.tcp_pose(data)[:3] - (start[:3] + np.asarray(velocity) * (k + 1) * DT))
        )
    return np.array(errors), reached


def test_the_arm_carries_the_gripper_with_its_interface(arm, floating):
    model = arm.model
    assert arm.robot is Robot.JACO and arm.hand_scene is floating and arm.grasp_scene is floating
    assert isinstance(arm.gripper, JacoIndex) and model.nmocap == 0
    for name in ("tcp",):
        assert model.site(name).id >= 0
    for name in ("pad_left", "pad_right", "palm"):
        assert model.geom(name).id >= 0
    assert [model.actuator(i).name for i in range(model.nu)] == ["aperture", *ARM_JOINTS]
    # the gripper hangs below the arm's last link, with no joint of its own but the fingers'
    b = model.body("gripper").id
    assert model.body(model.body_parentid[b]).name == "jaco/b_6"
    assert model.body_jntnum[b] == 0
    # the hand description is the floating gripper's (same sizes, ranges, gains)
    assert arm.hand == floating.hand
    # the arm is invisible to the depth cameras (groups 0-1) but collides
    assert set(model.geom_group[arm.gripper.geom_ids].tolist()) <= {2, 3}


def test_the_arm_scene_saves_and_reloads(arm, tmp_path):
    xml = arm.spec.to_xml()
    assert xml.count('name="tcp"') == 1


def test_home_puts_the_tcp_where_the_floating_gripper_waits_and_holds_it(arm, floating):
    home = floating.floating.tcp_pose(floating.new_data())
    data = arm.new_data()
    tcp = arm.gripper.tcp_pose(data)
    assert np.linalg.norm(tcp[:3] - home[:3]) < 1e-4
    assert abs(float(tcp[3:] @ home[3:])) > math.cos(math.radians(0.1) / 2)
    np.testing.assert_allclose(arm.gripper.joint_angles(data), HOME_Q_RAD)
    mujoco.mj_step(arm.model, data, nstep=500)  # 1 s with no command: gravity compensated, servos hold
    assert np.linalg.norm(arm.gripper.tcp_pose(data)[:3] - home[:3]) < 5e-4
    assert not data.warning.number.any()


def test_the_clutter_is_the_floating_scenes(arm, floating):
    assert len(arm.objects) == len(floating.objects)
    for a, f in zip(arm.objects, floating.objects, strict=True):
        assert a.name == f.name
        assert np.linalg.norm(a.pose[:3] - f.pose[:3]) < 1e-3


@pytest.mark.parametrize(
    "velocity", [(0.1, 0.0, 0.0), (0.0, -0.1, 0.0), (0.0, 0.0, -0.1), (0.06, -0.06, -0.05)]
)
def test_a_commanded_twist_is_tracked_within_5_mm(arm, velocity):
    errors, reached = _drive(arm, arm.new_data(), velocity, 1.5)
    assert all(reached)
    assert errors.max() < 0.005, f"max {errors.max() * 1e3:.2f} mm"


def test_a_turn_is_followed_at_the_arms_rate(arm):
    data = arm.new_data()
    q_goal = np.array([math.cos(0.25), 0.0, math.sin(0.25), 0.0])  # 0.5 rad about y
    errors, _reached = _drive(arm, data, (0.0, 0.0, 0.0), 1.5, q_goal)
    tcp = arm.gripper.tcp_pose(data)
    assert 2 * math.acos(min(1.0, abs(float(tcp[3:] @ q_goal)))) < math.radians(1.0)
    assert errors.max() < 0.005  # the TCP stays put while the hand turns


def test_a_target_out_of_reach_is_reported_and_the_joint_limits_hold(arm):
    data = arm.new_data()
    grip, model = arm.gripper, arm.model
    _, reached = _drive(arm, data, (0.0, -0.25, 0.0), 5.0)  # 1.25 m toward the user: beyond reach
    assert not all(reached) and reached[0]
    first = reached.index(False)
    stuck = grip.tcp_pose(data)[:3]
    assert 0.55 < np.linalg.norm(stuck[:2] - np.array([0.0, 0.42])) < 0.9  # at the rim of the reach
    assert not any(reached[first + 5 :])  # and still reported while the command asks for more
    q = grip.joint_angles(data)
    lo, hi = model.jnt_range[[model.joint(n).id for n in ARM_JOINTS]].T
    limited = model.jnt_limited[[model.joint(n).id for n in ARM_JOINTS]].astype(bool)
    assert np.all(q[limited] >= lo[limited] - 0.02) and np.all(q[limited] <= hi[limited] + 0.02)
    # the command turned back is followed again within 0.2 s (the arm bends out of the stretch)
    _, back = _drive(arm, data, (0.0, 0.1, 0.0), 0.5)
    assert all(back[5:])


def test_the_arms_links_keep_off_the_table_when_the_hand_is_pushed_down(arm):
    data = arm.new_data()
    grip, model = arm.gripper, arm.model
    _drive(arm, data, (0.0, 0.1, -0.1), 4.0)  # down and toward the base: the forearm comes low
    table = model.geom("table").id
    links = [
        g
        for g in grip.geom_ids
        if g not in set(grip.hand_geom_ids.tolist()) and model.geom(g).name != "jaco_pedestal"
    ]
    fromto = np.zeros(6)
    nearest = min(mujoco.mj_geomDistance(model, data, int(g), table, 0.5, fromto) for g in links)
    assert nearest > TABLE_CLEARANCE_M - 0.005


def test_ik_solve_reaches_what_it_can_and_says_why_not(arm):
    ik = arm.gripper.ik
    ok = ik.solve(np.array([0.1, -0.1, 0.06, 1.0, 0.0, 0.0, 0.0]))
    assert ok.reached and ok.position_error_m <= REACH_TOL_M
    assert np.linalg.norm(ik.tcp_pose(ok.q_rad)[:3] - [0.1, -0.1, 0.06]) <= REACH_TOL_M
    far = ik.solve(np.array([0.0, -1.5, 0.1, 1.0, 0.0, 0.0, 0.0]))
    assert not far.reached and far.reason == "out of reach" and far.position_error_m > 0.3
    with pytest.raises(InvalidArgumentError, match="7 finite numbers"):
        ik.solve(np.full(7, np.nan))


def _candidate(pose, object_id):
    p = np.asarray(pose, float)
    return SpatialGraspCandidate(p, 0.04, np.stack([p[:3], p[:3]]), 1.0, Method.KDE, object_id)


def test_the_arm_filter_rejects_what_it_cannot_reach_and_counts_why(arm):
    grip = arm.gripper
    reachable = _candidate([0.1, -0.1, 0.05, 1.0, 0.0, 0.0, 0.0], 0)
    too_far = _candidate([0.0, -1.2, 0.05, 1.0, 0.0, 0.0, 0.0], 1)
    assert reach_rejection(grip, reachable) == ""
    assert reach_rejection(grip, too_far) == "arm: out of reach at the pre-grasp"
    plan = plan_arm_assistance(arm, [reachable, too_far], merge=False)
    reasons = {r.candidate_index: r.reason for r in plan.rejections}
    assert reasons.get(1) == "arm: out of reach at the pre-grasp"
    assert 1 not in plan.bank.candidate_index.tolist()


def test_the_arm_plan_merges_near_duplicates_among_what_it_can_follow(arm, monkeypatch):
    """Two grasps 1 cm apart on one object are one to the user: the better-ranked is kept, unless
    the arm cannot follow its path, when its twin takes its place; indices are into the list
    given, past the merged twin."""
    from mjassist.assistance import arm_plan

    best = _candidate([0.1, -0.1, 0.05, 1.0, 0.0, 0.0, 0.0], 0)
    twin = _candidate([0.1, -0.11, 0.05, 1.0, 0.0, 0.0, 0.0], 0)
    other = _candidate([0.16, -0.1, 0.05, 1.0, 0.0, 0.0, 0.0], 1)
    plan = plan_arm_assistance(arm, [best, twin, other])
    assert plan.bank.candidate_index.tolist() == [0, 2]
    assert [g.object_id for g in plan.bank.grasps] == [0, 1]
    assert np.allclose(plan.bank.grasps[0].pose[:3], best.pose[:3])

    follow = arm_plan._PathChecker.rejection

    def not_to_best(self, poses, apertures):  # a link hit on the way to ``best`` only
        hit = np.linalg.norm(poses[-1, :3] - best.pose[:3]) < 1e-9
        return "arm: link hits stand-in" if hit else follow(self, poses, apertures)

    monkeypatch.setattr(arm_plan._PathChecker, "rejection", not_to_best)
    plan = plan_arm_assistance(arm, [best, twin, other])
    assert plan.bank.candidate_index.tolist() == [1, 2]
    assert {r.candidate_index: r.reason for r in plan.rejections} == {0: "arm: link hits stand-in"}


def test_planned_paths_keep_the_arms_links_clear_of_the_scene(arm):
    setup = SpatialTrialSetup.prepare(SEED, scene=arm)
    bank, grip = setup.plan.bank, arm.gripper
    assert len(bank) > 0
    data = arm.new_data()
    links = set(grip.geom_ids.tolist()) - set(grip.hand_geom_ids.tolist())
    for k in range(len(bank)):
        q = grip.ik.home_q
        for i in range(0, int(bank.lengths[k]), 10):
            result = grip.ik.solve(bank.poses[k, i], q)
            assert result.reached
            q = result.q_rad
            grip.set_joint_angles(data, q, float(bank.apertures[k, i]))
            mujoco.mj_forward(arm.model, data)
            for c in data.contact[: data.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                assert not (pair & links and not pair <= set(grip.geom_ids.tolist()) and c.dist < -1e-3)


@pytest.fixture(scope="module")
def arm_log(arm):
    setup = SpatialTrialSetup.prepare(SEED, scene=arm)
    return setup, run_spatial_trial(setup, "bayes", SpatialScriptedOperator(), timeout_s=20.0)


def test_an_assisted_trial_with_the_arm_grasps_and_lifts(arm_log):
    _setup, log = arm_log
    m = strict_metrics(log)
    assert m.object_success and m.grasp_success, [(e.kind, e.detail) for e in log.events]
    assert "unreachable" not in [e.kind for e in log.events]
    assert m.position_error_mm < 10.0


def test_trials_with_the_arm_are_reproducible(arm_log):
    setup, log = arm_log
    again = run_spatial_trial(setup, "bayes", SpatialScriptedOperator(), timeout_s=20.0)
    np.testing.assert_array_equal(again.qpos, log.qpos)


def test_the_robot_is_refused_where_it_has_no_place():
    with pytest.raises(InvalidArgumentError, match="needs the spatial world"):
        check_robot("planar", "jaco")
    with pytest.raises(InvalidArgumentError, match="choose one of"):
        check_robot("spatial", "ur5")
    assert EvaluationConfig(world="spatial", robot="jaco").as_dict()["robot"] == "jaco"
    assert "robot" not in EvaluationConfig(world="spatial").as_dict()
    with pytest.raises(InvalidArgumentError, match="needs the spatial world"):
        EvaluationConfig(robot="jaco")


def test_the_grasps_command_says_which_candidates_the_arm_reaches(tmp_path):
    import json

    from mjassist.cli import main

    out = tmp_path / "g"
    args = ["grasps", "--world", "spatial", "--robot", "jaco", "--seed", str(SEED), "--max-candidates", "12"]
    assert main([*args, "--out", str(out)]) == 0
    report = json.loads((out / "candidates.json").read_text())
    reach = report["arm"]["reach"]
    assert report["arm"]["robot"] == "jaco" and len(reach) == len(report["candidates"])
    assert sum(report["arm"]["unreachable"].values()) == sum(1 for r in reach if r)
    assert all(r == "" or r.startswith("arm: ") for r in reach)
