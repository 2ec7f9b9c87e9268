"""The planar clearance guard: the hand's geometry against points with known answers, the guard
climbing over a sensed wall, the assistant still closing on every candidate with it, and the
development scene where a participant's straight path knocked a neighbour over without it."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import generated

from mjassist.assistance.clearance import ClearanceGuard
from mjassist.assistance.plan import sense_and_plan
from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment.evaluation import EvaluationConfig, make_eval_operator
from mjassist.experiment.strict import strict_metrics
from mjassist.experiment.trial_worlds import trial_world
from mjassist.grasping.contact_model import ContactModel
from mjassist.grasping.grasps import fingertip_centres
from mjassist.hands.hand import shipped_hand
from mjassist.names import EVAL_OPERATORS

DT = 0.04


@pytest.fixture(scope="module")
def hand():
    return shipped_hand()


def test_points_inside_the_fingertips_rods_and_palm_are_counted_at_any_orientation(hand) -> None:
    aperture = 0.06
    r, rod = hand.fingertip_radius_m, hand.finger_rod_radius_m
    for theta in (0.0, 0.7, -2.0):
        pose = np.array([0.1, 0.2, theta])
        tips = fingertip_centres(pose, aperture)  # (2, 2) world, the module's own geometry
        guard = ClearanceGuard(np.vstack([tips, tips]), hand, margin_m=0.0)
        assert guard.count(pose, aperture) == 4
        c, s = np.cos(theta), np.sin(theta)
        to_world = np.array([[c, -s], [s, c]])

        def at(local, guard_margin=0.0, pose=pose, to_world=to_world):
            point = pose[:2] + to_world @ np.asarray(local, float)
            return ClearanceGuard(point[None], hand, margin_m=guard_margin)

        half = aperture / 2
        assert at([half + 0.99 * r, 0.0]).count(pose, aperture) == 1  # just inside a fingertip
        assert at([half + 1.01 * r, 0.0]).count(pose, aperture) == 0  # just outside it
        assert at([half + 1.01 * r, 0.0], 0.02 * r).count(pose, aperture) == 1  # inside with a margin
        assert at([-half, 0.5 * hand.finger_rod_length_m]).count(pose, aperture) == 1  # on a rod
        assert at([-half + 1.5 * rod, 0.5 * hand.finger_rod_length_m]).count(pose, aperture) == 0
        assert at([0.0, 0.5 * (hand.palm_bottom_m + hand.palm_top_m)]).count(pose, aperture) == 1  # palm
        assert at([0.0, 0.5 * hand.palm_bottom_m]).count(pose, aperture) == 0  # between the fingers


def test_the_guard_climbs_over_a_sensed_wall_and_never_holds_back_a_free_move(hand) -> None:
    # a sensed wall: the line x = 0.1 between z 0 and 0.1, every 3 mm
    z = np.arange(0.0, 0.1, 0.003)
    wall = np.column_stack([np.full(z.size, 0.1), z])
    guard = ClearanceGuard(wall, hand, margin_m=0.003)
    aperture = hand.max_aperture_m
    pose = np.array([0.0, 0.05, 0.0])  # the open hand beside the wall, level with it
    assert guard.count(pose, aperture) == 0
    away = np.array([-0.1, 0.0])
    assert guard.filter(pose, away, 0.0, aperture, DT) is away
    toward = np.array([0.1, 0.0])
    p = pose.copy()
    for _ in range(150):
        v = guard.filter(p, toward, 0.0, aperture, DT)
        assert guard.count(p + np.array([*(v * DT), 0.0]), aperture) == 0
        assert np.hypot(*v) <= 0.1 + 1e-12  # never faster than asked
        p[:2] += v * DT
    assert p[1] - hand.fingertip_radius_m > 0.1  # it climbed over the wall's top
    assert p[0] > 0.1  # and went on past it


def test_bad_inputs_are_refused(hand) -> None:
    with pytest.raises(InvalidArgumentError, match="points_xz"):
        ClearanceGuard(np.zeros((3, 3)), hand)
    with pytest.raises(InvalidArgumentError, match="points_xz"):
        ClearanceGuard(np.array([[0.0, np.nan]]), hand)
    with pytest.raises(InvalidTypeError, match="Hand"):
        ClearanceGuard(np.zeros((1, 2)), "hand")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="margin_m"):
        ClearanceGuard(np.zeros((1, 2)), hand, margin_m=-1.0)
    assert ClearanceGuard(np.zeros((0, 2)), hand).count(np.zeros(3), 0.05) == 0


@pytest.mark.parametrize("mode", ["greedy", "bayes"])
def test_with_the_guard_a_user_heading_for_any_candidate_still_closes_on_it(mode: str) -> None:
    """In the selected grasp's corridor the fingers go in among the target's sensed points: the
    guard leaves that to the approach guide (a kinematic closed loop, as test_assist's)."""
    scene = generated(0)
    _, plan = sense_and_plan(scene, ContactModel.from_demo("pinch"), seed=0)
    assert plan.clearance is not None and len(plan.clearance.points) > 100
    bank = plan.bank
    for k in range(len(bank)):
        assistant = plan.assistant(mode)
        pose = np.array(bank.states[0, 0], float)
        assistant.reset(pose, 0.1)
        grasp, reached, command = bank.grasps[k], False, None
        for _ in range(300):
            pre = grasp.pregrasp_pose(0.05)
            if not reached and np.hypot(*(pose[:2] - pre[:2])) < 0.004:
                reached = True
            d = (grasp.pose if reached else pre)[:2] - pose[:2]
            n = float(np.hypot(*d))
            user = np.zeros(2) if n < 1e-3 else d / n * min(0.1, n / bank.dt_s)
            command, _ = assistant.step(pose, user)
            pose = np.array([*(pose[:2] + command.velocity * bank.dt_s), command.theta_rad])
            if command.closing:
                break
        assert command is not None and command.closing, k
        assert np.hypot(*(pose[:2] - grasp.pose[:2])) <= 0.005


def test_the_guard_keeps_a_participants_path_off_the_neighbour_it_knocked_over() -> None:
    """Development scene 7: the participant's straight path to its grasp runs the open hand
    through the box beside it; without the guard the box is knocked over and the trial times out."""
    config = EvaluationConfig(scenes=8, split="dev")
    world = trial_world(config.world, config.robot)
    setup = world.prepare(config.seeds[7], config.n_objects)
    index = EVAL_OPERATORS.index("participant")
    runs = {}
    for clearance in (True, False):
        operator = make_eval_operator("participant", 7, index, config, False)
        runs[clearance] = strict_metrics(world.run(setup, "bayes", operator, clearance=clearance))
    assert runs[False].max_displacement_mm > 10.0 and not runs[False].grasp_success
    assert runs[True].grasp_success and runs[True].max_displacement_mm < 1.0
