"""Pick-and-place in the spatial world: the place regions, the place plan, a trial in physics (the
object carried and released inside its region), its metrics, and the evaluation's rows."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from mjassist.cli import main
from mjassist.errors import InvalidArgumentError
from mjassist.experiment.evaluation import PICK_PLACE_COLUMNS, EvaluationConfig, run_evaluation
from mjassist.experiment.pick_place import pick_place_metrics, run_pick_place_trial, truncated
from mjassist.experiment.place import (
    PLACE_CLEARANCE_M,
    REGION_HALF_M,
    PlaceRegion,
    place_regions,
    placed_on,
)
from mjassist.experiment.spatial_operators import SpatialScriptedOperator
from mjassist.experiment.spatial_setup import SpatialTrialSetup
from mjassist.experiment.spatial_trial import run_spatial_trial

SEED = 1  # a development seed


@pytest.fixture(scope="module")
def setup() -> SpatialTrialSetup:
    return SpatialTrialSetup.prepare(SEED)


@pytest.fixture(scope="module")
def bayes(setup):
    return run_pick_place_trial(setup, "bayes", SpatialScriptedOperator())


def test_regions_lie_on_the_table_beside_the_clutter_and_follow_the_seed(setup):
    regions = place_regions(setup.scene, 3)
    again = place_regions(setup.scene, 3)
    assert len(regions) == 2
    assert all(np.array_equal(a.centre_m, b.centre_m) for a, b in zip(regions, again, strict=True))
    for r in regions:
        assert abs(r.centre_m[0]) - r.half_size_m > 0.25 and abs(r.centre_m[0]) + r.half_size_m < 0.4
        assert abs(r.centre_m[1]) + r.half_size_m < 0.3
    other = place_regions(setup.scene, 4)
    assert not np.array_equal(regions[0].centre_m, other[0].centre_m)


def test_a_region_contains_what_lies_inside_it():
    r = PlaceRegion(np.array([0.3, 0.1]), 0.05)
    assert r.contains(np.array([0.34, 0.06])) and not r.contains(np.array([0.36, 0.1]))
    assert r.distance_m(np.array([0.33, 0.14])) == pytest.approx(0.05)
    assert placed_on((PlaceRegion(np.array([-0.3, 0.0])), r), np.array([0.3, 0.1])) == 1
    assert placed_on((r,), np.array([0.0, 0.0])) == -1


def test_the_place_plan_ends_at_each_regions_place_and_clears_the_clutter(bayes, setup):
    plan = bayes.plan
    assert plan is not None and len(plan.bank) == 2 and not plan.rejections
    scene, obj = setup.scene, setup.scene.objects[setup.target_object]
    start = bayes.trial.tcp_pose[bayes.place_start]
    held = bayes.trial.object_pose[bayes.place_start, setup.target_object]
    for k in range(2):
        n = int(plan.bank.lengths[k])
        end = plan.bank.poses[k, n - 1]
        region = plan.regions[plan.region_of(k)]
        # the object, carried as it is held, comes down on the region's centre, just above its height
        object_at_end = end[:2] - (start[:2] - held[:2])
        assert np.linalg.norm(object_at_end - region.centre_m) < 0.005
        assert end[2] - (start[2] - (held[2] - obj.pose[2])) == pytest.approx(PLACE_CLEARANCE_M, abs=0.003)
        np.testing.assert_allclose(plan.bank.quaternions[k, :n], np.repeat(start[None, 3:], n, 0), atol=1e-2)
        assert plan.bank.positions[k, :n, 2].max() > max(o.pose[2] for o in scene.objects)


def test_a_pick_and_place_trial_sets_the_object_down_inside_its_region(bayes, setup):
    m = pick_place_metrics(bayes)
    kinds = [e.kind for e in bayes.trial.events]
    assert m.grasp.grasp_success and m.released and m.place_success, bayes.trial.events
    assert kinds.index("success") < kinds.index("carry") < kinds.index("set_down") < kinds.index("placed")
    region = bayes.regions[bayes.intended_region]
    final = bayes.trial.object_pose[-1, setup.target_object]
    assert region.contains(final[:2]) and m.place_region == bayes.intended_region
    assert m.place_error_mm == pytest.approx(region.distance_m(final[:2]) * 1e3)
    assert m.place_error_mm < 0.5 * REGION_HALF_M * 1e3
    # the object rests on the table again, upright as it stood
    obj = setup.scene.objects[setup.target_object]
    assert abs(final[2] - obj.pose[2]) < 0.005
    assert abs(float(final[3:] @ obj.pose[3:])) > math.cos(math.radians(10) / 2)
    assert set(bayes.trial.phases[bayes.place_start :]) == {"carry", "release", "retreat", "settle"}
    assert 0.0 < m.place_time_s < 20.0 and m.total_time_s > m.place_time_s
    assert m.success


def test_the_grasp_stage_is_the_grasp_trial_step_for_step(bayes, setup):
    grasp = run_spatial_trial(setup, "bayes", SpatialScriptedOperator())
    part = bayes.grasp_log()
    assert len(part) == len(grasp)
    np.testing.assert_array_equal(part.qpos, grasp.qpos)
    assert [e.kind for e in part.events] == [e.kind for e in grasp.events]
    assert truncated(grasp, len(grasp)) is grasp


def test_place_times_come_from_the_set_down_not_the_assistants_release():
    # on development seed 3 blend's grasp-stage assistant lets go ("release" events) long before
    # the carry (on seed 1, since the merge of grasps approached from any angle, it never does)
    log = run_pick_place_trial(SpatialTrialSetup.prepare(3), "blend", SpatialScriptedOperator())
    m = pick_place_metrics(log)
    start = float(log.trial.time_s[log.place_start])
    set_down = [e.time_s for e in log.trial.events if e.kind == "set_down"]
    assert any(e.kind == "release" and e.time_s < start for e in log.trial.events)
    assert m.released and len(set_down) == 1 and set_down[0] > start
    assert m.place_time_s == pytest.approx(set_down[0] - start)
    assert m.total_time_s > m.place_time_s > 0.0


def test_a_failed_grasp_places_nothing(setup):
    class Idle(SpatialScriptedOperator):
        name = "idle"

        def act(self, obs):
            from mjassist.experiment.spatial_keys import SpatialKeyInput

            return SpatialKeyInput()

    log = run_pick_place_trial(setup, "manual", Idle(), timeout_s=1.0)
    m = pick_place_metrics(log)
    assert log.plan is None and log.place_start == len(log.trial)
    assert not m.released and not m.place_success and math.isnan(m.place_time_s)
    with pytest.raises(InvalidArgumentError, match="intended_region"):
        run_pick_place_trial(setup, "bayes", SpatialScriptedOperator(), intended_region=5)


def test_the_pick_and_place_evaluation_writes_place_columns_and_tables(tmp_path):
    config = EvaluationConfig(
        scenes=1,
        split="dev",
        modes=("manual", "bayes"),
        operators=("participant",),
        world="spatial",
        task="pick-place",
    )
    summary = run_evaluation(config, tmp_path, progress=False)
    with open(tmp_path / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == PICK_PLACE_COLUMNS and len(rows) == 2
    assert set(summary["place"]["participant"]) == {"manual", "bayes"}
    assert "## The place stage" in (tmp_path / "report.md").read_text()
    assert json.loads((tmp_path / "evaluation.json").read_text())["config"]["task"] == "pick-place"
    with pytest.raises(InvalidArgumentError, match="spatial world"):
        EvaluationConfig(task="pick-place")


def test_the_cli_runs_a_pick_and_place_trial_and_refuses_it_in_the_plane(tmp_path, capsys):
    assert (
        main(["trial", "--world", "spatial", "--task", "pick-place", "--seed", "1", "--out", str(tmp_path)])
        == 0
    )
    report = json.loads((tmp_path / "trial.json").read_text())
    assert {"place_success", "intended_region", "regions"} <= set(report["place"])
    assert main(["trial", "--task", "pick-place", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--world spatial" in err[0]


def test_the_log_records_the_regions_and_the_video_draws_them(bayes):
    import dataclasses

    from mjassist.viz.spatial_video import SpatialTrialRenderer

    log = bayes.trial
    assert log.place_regions.shape == (2, 3) and log.intended_region == bayes.intended_region
    np.testing.assert_allclose(log.place_regions[:, :2], [r.centre_m for r in bayes.regions])
    bare = dataclasses.replace(log, place_regions=np.zeros((0, 3)))
    with (
        SpatialTrialRenderer(log, width=160, height=120) as a,
        SpatialTrialRenderer(bare, width=160, height=120) as b,
    ):
        drawn, plain = a.frame(0).astype(int), b.frame(0).astype(int)
    changed = np.any(drawn != plain, axis=-1)
    assert changed.sum() > 20  # the two regions' boxes
    # where they differ the regions' colours lift green or blue over the table's brown
    delta = (drawn - plain)[changed].mean(axis=0)
    assert delta[1] > 0 or delta[2] > 0
