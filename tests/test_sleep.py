"""MuJoCo's sleeping in the planar world: props at rest sleep, the gripper never does, a touch
wakes them, and a trial with sleeping props is the trial with every body awake."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import generated

from mjassist.experiment.metrics import metrics
from mjassist.experiment.operators import ScriptedOperator
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.strict import strict_metrics
from mjassist.experiment.trial import run_trial
from mjassist.scene.physics import SETTLE_VEL_TOL, full_dynamics

SLEEP = int(mujoco.mjtEnableBit.mjENBL_SLEEP)


def _object_trees(scene) -> list[int]:
    return [int(scene.model.body_treeid[o.body_id]) for o in scene.objects]


def test_the_planar_model_sleeps_at_the_settle_tolerance() -> None:
    model = generated(0).model
    assert model.opt.enableflags & SLEEP
    assert model.opt.sleep_tolerance == pytest.approx(SETTLE_VEL_TOL)


def test_props_at_rest_fall_asleep_and_the_gripper_stays_awake() -> None:
    scene = generated(0)
    data = scene.new_data()
    gripper_tree = int(scene.model.body_treeid[scene.model.body("gripper").id])
    mujoco.mj_step(scene.model, data, nstep=50)  # 0.1 s holding the home pose
    assert all(data.tree_awake[t] == 0 for t in _object_trees(scene))
    assert data.tree_awake[gripper_tree] == 1
    # Asleep means frozen exactly where the scene settled.
    before = data.qpos.copy()
    mujoco.mj_step(scene.model, data, nstep=500)
    dofs = [
        scene.model.jnt_qposadr[j]
        for j in range(scene.model.njnt)
        if scene.model.body_treeid[scene.model.jnt_bodyid[j]] in _object_trees(scene)
    ]
    assert len(dofs) == 3 * len(scene.objects)
    np.testing.assert_array_equal(data.qpos[dofs], before[dofs])


def test_full_dynamics_turns_sleep_off_inside_and_restores_the_flags_even_on_error() -> None:
    model = generated(0).model
    flags = model.opt.enableflags
    with pytest.raises(RuntimeError), full_dynamics(model):
        assert not model.opt.enableflags & SLEEP
        data = mujoco.MjData(model)
        mujoco.mj_step(model, data, nstep=100)
        assert data.nbody_awake == model.nbody  # every body simulated
        raise RuntimeError("out of the block")
    assert model.opt.enableflags == flags


@pytest.mark.parametrize("seed", [0, 3])
def test_a_trial_with_sleeping_props_is_the_trial_with_every_body_awake(seed: int) -> None:
    """The hand wakes what it touches: the grasp, the lift and the neighbours' motion agree with
    full dynamics (an independent reference: the same trial with sleep off)."""
    setup = TrialSetup.prepare(seed, 8)
    asleep = run_trial(setup, "bayes", ScriptedOperator(continuous=True))
    with full_dynamics(setup.scene.model):
        awake = run_trial(setup, "bayes", ScriptedOperator(continuous=True))
    a, b = strict_metrics(asleep), strict_metrics(awake)
    assert metrics(asleep).success and metrics(awake).success
    assert (a.object_success, a.grasp_success, a.closed) == (b.object_success, b.grasp_success, b.closed)
    assert abs(len(asleep) - len(awake)) <= 2  # control steps
    assert a.position_error_mm == pytest.approx(b.position_error_mm, abs=0.5)
    assert a.max_displacement_mm == pytest.approx(b.max_displacement_mm, abs=1.0)
    # The target was woken and lifted with the hand in both.
    lift = [
        log.object_pose[-1, setup.target_object, 1] - log.object_pose[0, setup.target_object, 1]
        for log in (asleep, awake)
    ]
    assert lift[0] > 0.02 and lift[0] == pytest.approx(lift[1], abs=1e-3)
