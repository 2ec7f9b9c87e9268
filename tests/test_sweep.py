"""Sweeps on development scenes: a point at the defaults is the evaluation itself, a swept parameter
moves exactly the trials it should, designs are what they say, the files read back, resume loses
nothing, and the command line refuses bad designs in one line."""

from __future__ import annotations

import csv
import inspect
import json
import math

import numpy as np
import pytest
from scipy.stats import binomtest

from mjassist.assistance.assist import Assistant
from mjassist.assistance.intent import IntentEstimator
from mjassist.assistance.lqr import CostSchedule, solve_gains
from mjassist.cli import main
from mjassist.errors import InvalidArgumentError, StudyFileError
from mjassist.experiment.evaluation import EvaluationConfig, run_evaluation
from mjassist.experiment.evaluation import read_rows as read_evaluation
from mjassist.experiment.operators import ParticipantParams, scaled
from mjassist.experiment.planner_operator import PlannerParams
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.sweep import COLUMNS, PARAMETERS, Axis, SweepConfig, read_rows, run_sweep
from mjassist.experiment.sweep_report import wilson
from mjassist.names import SWEEP_PARAMETERS

BASE = dict(scenes=2, split="dev", modes=("manual", "greedy"), operators=("participant",))
PULL = SweepConfig(axes=(Axis("pull", values=(1.0, 0.0)),), **BASE)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def pull_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    summary = run_sweep(PULL, out, progress=False)
    return out, summary, read_rows(out / "trials.csv", PULL)


def test_the_defaults_are_the_assistants_and_the_operators_own() -> None:
    assistant = inspect.signature(Assistant).parameters
    for name in ("pull", "basin_m", "theta_rate_rad_s"):
        assert SWEEP_PARAMETERS[name][0] == assistant[name].default
    assert SWEEP_PARAMETERS["cap"][0] == inspect.signature(IntentEstimator).parameters["cap"].default
    assert SWEEP_PARAMETERS["decay_per_s"][0] == CostSchedule().decay_per_s
    assert SWEEP_PARAMETERS["noise_scale"][0] == SWEEP_PARAMETERS["delay_scale"][0] == 1.0


def test_a_point_at_the_defaults_is_the_evaluation(pull_sweep, tmp_path) -> None:
    _, _, rows = pull_sweep
    evaluation = EvaluationConfig(**BASE)  # type: ignore[arg-type]
    run_evaluation(evaluation, tmp_path, progress=False)
    expected = read_evaluation(tmp_path / "trials.csv", evaluation)
    at_default = [
        {k: v for k, v in r.items() if k not in ("setting", *PARAMETERS)} for r in rows if r["setting"] == "0"
    ]
    assert at_default == expected
    assert all(float(r["pull"]) == 1.0 and float(r["cap"]) == 0.99 for r in rows if r["setting"] == "0")


def test_the_swept_parameter_moves_only_what_it_acts_on(pull_sweep) -> None:
    _, _, rows = pull_sweep
    by = {(r["scene"], r["setting"], r["mode"]): r for r in rows}
    metrics = ("grasp_success", "time_to_success_s", "position_error_mm", "key_presses", "input_effort_m")
    for scene in ("0", "1"):  # pull does not act in manual mode: the same trial at both points
        assert all(by[(scene, "0", "manual")][m] == by[(scene, "1", "manual")][m] for m in metrics)
    moved = [any(by[(s, "0", "greedy")][m] != by[(s, "1", "greedy")][m] for m in metrics) for s in ("0", "1")]
    assert any(moved)  # with the pull off, greedy trials run otherwise


def test_rows_are_scene_major_in_key_order_and_the_files_read_back(pull_sweep) -> None:
    out, summary, rows = pull_sweep
    keys = [(int(r["scene"]), int(r["setting"]), r["operator"], r["mode"]) for r in rows]
    assert keys == sorted(
        keys, key=lambda k: (k[0], k[1], PULL.operators.index(k[2]), PULL.modes.index(k[3]))
    )
    assert len(rows) == 2 * 2 * 2
    with (out / "trials.csv").open() as f:
        assert next(csv.reader(f)) == COLUMNS
    assert summary["n_points"] == 2 and summary["parameters"] == ["pull"]
    written = json.loads((out / "summary.json").read_text())
    cell = written["points"][1]["groups"]["all"]["greedy"]
    assert cell["n"] == 2 and cell["grasp_successes"] == sum(
        r["grasp_success"] == "True" for r in rows if r["setting"] == "1" and r["mode"] == "greedy"
    )
    with (out / "points.csv").open() as f:
        points = list(csv.DictReader(f))
    assert len(points) == 2 * 2 * 2  # points x groups (participant, all) x modes
    assert {p["pull"] for p in points} == {"1.0", "0.0"}
    assert "| 1 | 0 | greedy |" in (out / "report.md").read_text()
    for ext in ("png", "pdf"):
        assert (out / f"sweep_pull.{ext}").stat().st_size > 1000
    record = json.loads((out / "sweep.json").read_text())
    assert record["config"]["settings"][1]["pull"] == 0.0


def test_resume_after_an_interruption_loses_nothing(pull_sweep, tmp_path) -> None:
    out, _, _ = pull_sweep
    full = (out / "trials.csv").read_bytes()
    lines = full.splitlines(keepends=True)
    (tmp_path / "sweep.json").write_bytes((out / "sweep.json").read_bytes())
    (tmp_path / "trials.csv").write_bytes(b"".join(lines[:4]) + lines[4][:30])
    run_sweep(PULL, tmp_path, resume=True, progress=False)
    assert (tmp_path / "trials.csv").read_bytes() == full
    other = SweepConfig(axes=(Axis("pull", values=(1.0, 0.5)),), **BASE)  # type: ignore[arg-type]
    with pytest.raises(StudyFileError, match="different configuration"):
        run_sweep(other, tmp_path, resume=True, progress=False)


def test_grid_and_random_designs() -> None:
    grid = SweepConfig(axes=(Axis("pull", values=(0.0, 1.0)), Axis("cap", values=(0.9, 0.99, 1.0))), **BASE)
    assert [(s["pull"], s["cap"]) for s in grid.settings] == [
        (p, c) for p in (0.0, 1.0) for c in (0.9, 0.99, 1.0)
    ]
    assert all(s["basin_m"] == 0.03 and s["delay_scale"] == 1.0 for s in grid.settings)
    axes = (Axis("noise_scale", low=0.5, high=2.0), Axis("pull", values=(0.0, 0.5, 1.0)))
    rand = SweepConfig(axes=axes, samples=12, design_seed=3, **BASE)  # type: ignore[arg-type]
    noise = np.array([s["noise_scale"] for s in rand.settings])
    strata = np.floor((noise - 0.5) / 1.5 * 12).astype(int)
    assert sorted(strata) == list(range(12))  # a Latin hypercube: one sample in each twelfth
    assert {s["pull"] for s in rand.settings} == {0.0, 0.5, 1.0}
    again = SweepConfig(axes=axes, samples=12, design_seed=3, **BASE)  # type: ignore[arg-type]
    other = SweepConfig(axes=axes, samples=12, design_seed=4, **BASE)  # type: ignore[arg-type]
    assert again.settings == rand.settings and other.settings != rand.settings


@pytest.mark.parametrize(
    ("make", "says"),
    [
        (lambda: Axis("gain", values=(1.0,)), "unknown sweep parameter"),
        (lambda: Axis("pull", values=(-1.0,)), "out of range"),
        (lambda: Axis("cap", values=(math.nan,)), "out of range"),
        (lambda: Axis("pull", values=(1.0, 1.0)), "distinct"),
        (lambda: Axis("pull", low=2.0, high=1.0), "low < high"),
        (lambda: Axis.parse("pull"), "NAME=V1"),
        (lambda: Axis.parse("pull=a,b"), "not numbers"),
        (lambda: SweepConfig(axes=(Axis("pull", low=0.0, high=1.0),), **BASE), "--samples"),  # type: ignore[arg-type]
        (lambda: SweepConfig(axes=(), **BASE), "at least one"),  # type: ignore[arg-type]
        (lambda: SweepConfig(axes=(Axis("pull", values=(1.0,)),) * 2, **BASE), "once"),  # type: ignore[arg-type]
    ],
)
def test_bad_designs_are_refused(make, says) -> None:
    with pytest.raises(InvalidArgumentError, match=says):
        make()


def test_operator_scaling_multiplies_noise_and_delay_only() -> None:
    p = ParticipantParams.draw(np.random.default_rng(0))
    assert scaled(p) is p
    q = scaled(p, noise=2.0, delay=0.5)
    assert q.noise_base_m == 2 * p.noise_base_m and q.noise_frac == 2 * p.noise_frac
    assert q.reaction_s == 0.5 * p.reaction_s and q.dwell_s == p.dwell_s and q.slip_p == p.slip_p
    planner = PlannerParams.draw(np.random.default_rng(1))
    moved = scaled(planner, noise=3.0, delay=2.0)
    assert moved.noise_m == 3 * planner.noise_m and moved.delay_s == 2 * planner.delay_s
    assert moved.clearance_m == planner.clearance_m
    with pytest.raises(InvalidArgumentError):
        scaled(p, noise=-1.0)


def test_another_cost_schedule_gets_its_own_gains() -> None:
    setup = TrialSetup.prepare(0, 5)
    plan = setup.plan
    assert plan.assistant("greedy").gains is plan.gains
    assert plan.assistant("greedy", schedule=CostSchedule()).gains is plan.gains
    other = plan.assistant("greedy", schedule=CostSchedule(decay_per_s=3.0)).gains
    expected = solve_gains(CostSchedule(decay_per_s=3.0), plan.bank.dt_s, plan.bank.states.shape[1])
    np.testing.assert_array_equal(other.k_pos, expected.k_pos)
    assert not np.array_equal(other.k_pos[: len(expected.k_pos)], plan.gains.k_pos[: len(expected.k_pos)])


def test_wilson_interval_is_scipys() -> None:
    lo, hi = wilson(7, 20)
    ci = binomtest(7, 20).proportion_ci(method="wilson")
    assert (lo, hi) == (ci.low, ci.high) and lo < 7 / 20 < hi
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_the_command_line_sweeps_and_refuses(tmp_path, capsys) -> None:
    out = tmp_path / "cli"
    args = ["sweep", "--split", "dev", "--scenes", "1", "--modes", "greedy", "--operators", "emg"]
    assert main([*args, "--param", "delay_scale=1,2", "--out", str(out)]) == 0
    assert "2 trials at 2 points on 1 dev scenes" in capsys.readouterr().out
    assert (out / "sweep_delay_scale.png").is_file()
    for bad, says in (
        (["--param", "speed=1"], "unknown sweep parameter"),
        (["--param", "pull=0:1"], "--samples"),
        (["--param", "pull=1", "--samples", "0"], "--samples"),
        (["--param", "cap=2"], "out of range"),
        (["--param", "pull=1", "--workers", "2", "--cluster", "local:2"], "not allowed"),
    ):
        assert main(["sweep", *bad, "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert main([*args, "--param", "delay_scale=1,2", "--out", str(out)]) == 2  # exists, no --resume
    assert "--resume" in capsys.readouterr().err
