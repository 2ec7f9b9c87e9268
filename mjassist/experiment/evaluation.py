"""The evaluation protocol: held-out scenes, every mode and every operator model, paired and strict.

Scene k of an evaluation is ``seeds.evaluation_seeds(split, scenes)[k]`` (the held-out test split
by default). It is set up once (``TrialSetup.prepare``: a generated, not verified, bank; the
operator's intended grasp one that holds) and every operator model runs it in every condition:
the modes, then the ablations (``bayes+pull0``: the LQR pull off, only theta and the fingers
automated; ``bayes+nohome``: no homing before the close; ``bayes+noguide``: no approach guide;
``bayes+noclear``: no clearance guard;
``bayes+verified``: a bank of verified candidates only, an oracle). An operator's parameters and
random stream are seeded by (seed, scene, operator), the same in every condition. Rows (``strict``
metrics) are appended to ``trials.csv`` as each scene ends and fsynced; ``resume`` skips the trials
already there; scenes run serially, in local processes or on Dask with identical rows. ``report`` files come
from ``eval_report``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError, StudyFileError
from mjassist.experiment import results_file
from mjassist.experiment.executors import Executor, worker_versions
from mjassist.experiment.operators import (
    Operator,
)
from mjassist.experiment.seeds import evaluation_seeds, parse_split
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.strict import StrictMetrics, strict_metrics
from mjassist.experiment.trial_worlds import trial_world
from mjassist.names import (
    ABLATION_NAMES,
    DEFAULT_EVAL_MODES,
    DEFAULT_EVAL_OPERATORS,
    EVAL_OPERATORS,
    MAX_OBJECTS,
    MODES,
    Bank,
    Mode,
    Robot,
    World,
    check_robot,
)

CONFIG_FILE = "evaluation.json"
CONFIG_FORMAT = "mjassist-evaluation"
ABLATIONS: dict[str, tuple[dict[str, Any], Bank]] = {  # name -> (Assistant options, bank)
    "pull0": ({"pull": 0.0}, Bank.GENERATED),
    "nohome": ({"home": False}, Bank.GENERATED),
    "noguide": ({"guide": False}, Bank.GENERATED),
    "noclear": ({"clearance": False}, Bank.GENERATED),
    "verified": ({}, Bank.VERIFIED),
}
assert tuple(ABLATIONS) == ABLATION_NAMES
MAX_SCENES = 100_000
KEY_COLUMNS = ["scene", "operator", "mode"]
COLUMNS = [
    *KEY_COLUMNS,
    "split",
    "seed",
    "target_object",
    "intended",
    "candidates",
    *(f.name for f in dataclasses.fields(StrictMetrics)),
    "timeout_s",
    "versions",  # the worker's result-moving versions: a mixed cluster shows here
]


FILES = results_file.RunFiles(CONFIG_FILE, CONFIG_FORMAT, "evaluation", COLUMNS)
TASKS = ("grasp", "pick-place")
# A pick-and-place trial's row: the grasp stage's columns (its strict metrics, as a grasp trial's),
# then the place stage's (``pick_place.PickPlaceMetrics``).
PLACE_COLUMNS = [
    "intended_region",
    "released",
    "place_success",
    "place_region",
    "place_error_mm",
    "place_time_s",
    "total_time_s",
    "place_key_presses",
    "place_switches",
    "success",
]
PICK_PLACE_COLUMNS = [*COLUMNS[:-2], *PLACE_COLUMNS, *COLUMNS[-2:]]


def columns_for(task: str) -> list[str]:
    """The trials.csv header of an evaluation of ``task``."""
    return PICK_PLACE_COLUMNS if task == "pick-place" else COLUMNS


def files_for(task: str) -> results_file.RunFiles:
    return (
        FILES
        if task != "pick-place"
        else results_file.RunFiles(CONFIG_FILE, CONFIG_FORMAT, "evaluation", PICK_PLACE_COLUMNS)
    )


@dataclass(frozen=True)
class EvaluationConfig:
    """``scenes`` scenes of ``n_objects`` objects from the ``split`` ("test": held out, or "dev"),
    each run by every one of ``operators`` in every one of ``modes`` and then the ``ablations``
    (names of ``ABLATIONS``, applied to ``ablation_mode``); trials given up after ``timeout_s``;
    ``seed`` seeds the operators."""

    scenes: int = 200
    split: str = "test"
    modes: tuple[str, ...] = DEFAULT_EVAL_MODES
    operators: tuple[str, ...] = DEFAULT_EVAL_OPERATORS
    ablations: tuple[str, ...] = ()
    ablation_mode: str = Mode.BAYES.value
    n_objects: int = 8
    timeout_s: float = 20.0
    seed: int = 0
    world: str = World.PLANAR.value
    robot: str = Robot.FLOATING.value
    task: str = "grasp"

    def __post_init__(self) -> None:
        object.__setattr__(self, "world", World.parse(self.world).value)
        object.__setattr__(self, "robot", check_robot(self.world, self.robot).value)
        if self.task not in TASKS:
            raise InvalidArgumentError(f"unknown task {self.task!r:.80}; choose one of {list(TASKS)}")
        if self.task == "pick-place" and self.world != World.SPATIAL.value:
            raise InvalidArgumentError("task 'pick-place' needs the spatial world (world='spatial')")
        if self.task == "pick-place" and self.ablations:
            raise InvalidArgumentError("task 'pick-place' runs no ablations; leave ablations empty")
        _int("scenes", self.scenes, 1, MAX_SCENES)
        _int("n_objects", self.n_objects, 1, MAX_OBJECTS)
        _int("seed", self.seed, 0, 2**31 - 1)
        object.__setattr__(self, "split", parse_split(self.split).value)
        object.__setattr__(self, "modes", _choices("modes", self.modes, MODES))
        object.__setattr__(self, "operators", _choices("operators", self.operators, EVAL_OPERATORS))
        object.__setattr__(
            self, "ablations", _choices("ablations", self.ablations, tuple(ABLATIONS), empty=True)
        )
        if self.ablation_mode not in MODES or self.ablation_mode == Mode.MANUAL.value:
            raise InvalidArgumentError(
                f"ablation_mode must be an assisted mode of {[m for m in MODES if m != 'manual']}; "
                f"got {self.ablation_mode!r}"
            )
        t = self.timeout_s
        if isinstance(t, bool) or not isinstance(t, int | float) or not 0 < t <= 600:
            raise InvalidArgumentError(f"timeout_s must be in (0, 600] seconds; got {t!r}")

    @property
    def conditions(self) -> tuple[str, ...]:
        """The modes, then each ablation as ``<ablation_mode>+<ablation>``."""
        return (*self.modes, *(f"{self.ablation_mode}+{a}" for a in self.ablations))

    @property
    def seeds(self) -> list[int]:
        return evaluation_seeds(self.split, self.scenes)

    def as_dict(self) -> dict[str, object]:
        d = dataclasses.asdict(self)
        for k in ("modes", "operators", "ablations"):
            d[k] = list(d[k])
        if self.world == World.PLANAR.value:  # planar runs' files stay as they were written
            del d["world"]
        if self.robot == Robot.FLOATING.value:  # and the floating gripper's as before the arm
            del d["robot"]
        if self.task == "grasp":  # and grasp evaluations' as before pick-and-place
            del d["task"]
        return d


def make_eval_operator(
    name: str,
    scene: int,
    index: int,
    config: EvaluationConfig,
    manual: bool,
    *,
    noise: float = 1.0,
    delay: float = 1.0,
) -> Operator:
    """Operator model ``name`` for one trial of scene ``scene``: its parameters and random stream
    seeded by (config.seed, scene, index of the model), the same in every condition; its
    perception noise and delay scaled by ``noise`` and ``delay`` (``operators.scaled``)."""
    params_rng = np.random.default_rng([config.seed, scene, index])
    rng = np.random.default_rng([config.seed, scene, index, 1])
    if name not in EVAL_OPERATORS:
        raise InvalidArgumentError(f"unknown operator {name!r}; choose one of {list(EVAL_OPERATORS)}")
    return trial_world(config.world, config.robot).operator(
        name, params_rng, rng, manual, noise=noise, delay=delay
    )  # type: ignore[no-any-return]


def _condition(config: EvaluationConfig, condition: str) -> tuple[str, dict[str, Any], Bank]:
    """(mode, Assistant options, bank) of a condition label."""
    mode, _, ablation = condition.partition("+")
    if not ablation:
        return mode, {}, Bank.GENERATED
    options, bank = ABLATIONS[ablation]
    return mode, dict(options), bank


def _verified_setup(setup: TrialSetup) -> TrialSetup:
    """The same scene, target and intended grasp with a bank of verified candidates only."""
    from mjassist.experiment.spatial_setup import SpatialTrialSetup

    if isinstance(setup, SpatialTrialSetup):
        from mjassist.experiment.spatial_setup import sense_and_plan_spatial
        from mjassist.grasping.spatial_contact_model import SpatialContactModel

        contact = SpatialContactModel.from_demo("pinch")
        _, plan = sense_and_plan_spatial(setup.scene, contact, seed=setup.seed, verify=True)  # type: ignore[arg-type]
    else:
        from mjassist.assistance.plan import sense_and_plan
        from mjassist.grasping.contact_model import ContactModel

        _, plan = sense_and_plan(setup.scene, ContactModel.from_demo("pinch"), seed=setup.seed, verify=True)  # type: ignore[assignment]
    want = setup.intended_pose
    intended = next(
        (k for k, g in enumerate(plan.bank.grasps) if np.array_equal(g.pose, want)),
        -1,
    )
    if intended < 0:  # the operator's grasp held when it was chosen: it is verified here too
        raise StudyFileError(f"scene seed {setup.seed}: the intended grasp is missing from the verified bank")
    return type(setup)(setup.scene, setup.features, plan, setup.target_object, intended, setup.seed)  # type: ignore[arg-type]


def run_scene(
    config: EvaluationConfig,
    scene: int,
    todo: Sequence[tuple[str, str]],
    *,
    setup: TrialSetup | None = None,
    options: Mapping[str, Any] | None = None,
    noise: float = 1.0,
    delay: float = 1.0,
) -> list[dict[str, object]]:
    """Rows of scene ``scene`` for the (operator, condition) pairs ``todo``, on one shared setup
    (``setup`` if given: it must be ``TrialSetup.prepare`` of the scene's seed). A sweep adds
    Assistant ``options`` to every condition's and scales the operators' ``noise`` and ``delay``."""
    seed = config.seeds[scene]
    world = trial_world(config.world, config.robot)
    if setup is None:
        setup = world.prepare(seed, config.n_objects)
    verified: TrialSetup | None = None
    rows = []
    for name, condition in todo:
        mode, condition_options, bank = _condition(config, condition)
        trial_setup = setup
        if bank is Bank.VERIFIED:
            verified = verified if verified is not None else _verified_setup(setup)
            trial_setup = verified
        index = EVAL_OPERATORS.index(name)
        manual = mode == Mode.MANUAL.value
        operator = make_eval_operator(name, scene, index, config, manual, noise=noise, delay=delay)
        assistant_options = {**(options or {}), **condition_options}
        place: dict[str, object] = {}
        if config.task == "pick-place":
            from mjassist.experiment.pick_place import pick_place_metrics, run_pick_place_trial

            pp = run_pick_place_trial(
                trial_setup,  # type: ignore[arg-type]  # a spatial world's setup
                mode,
                operator,  # type: ignore[arg-type]  # and its operators
                timeout_s=config.timeout_s,
                **assistant_options,
            )
            pm = pick_place_metrics(pp)
            metrics_row, place = pm.grasp.as_dict(), pm.as_dict()
            place["intended_region"] = pp.intended_region
        else:
            log_ = world.run(trial_setup, mode, operator, timeout_s=config.timeout_s, **assistant_options)
            metrics_row = strict_metrics(log_).as_dict()
        rows.append(
            {
                "scene": scene,
                "operator": name,
                "mode": condition,
                "split": config.split,
                "seed": trial_setup.seed,
                "target_object": trial_setup.target_object,
                "intended": trial_setup.intended,
                "candidates": len(trial_setup.plan.bank),
                **metrics_row,
                **{k: place[k] for k in PLACE_COLUMNS if place},
                "timeout_s": config.timeout_s,
                "versions": worker_versions(),
            }
        )
    return rows


def _scene_job(args: tuple[EvaluationConfig, int, tuple[tuple[str, str], ...]]) -> list[dict[str, object]]:
    return run_scene(*args)


def read_rows(path: Path, config: EvaluationConfig | None = None) -> list[dict[str, str]]:
    """The rows of an evaluation's trials.csv (none if it does not exist); a header or row that
    does not belong raises StudyFileError; an unterminated last line is ignored (``repair``)."""
    conditions = set(config.conditions) if config is not None else set()

    def belongs(row: Mapping[str, str]) -> bool:
        return config is None or (
            row["scene"].isdigit()
            and int(row["scene"]) < config.scenes
            and row["operator"] in config.operators
            and row["mode"] in conditions
        )

    columns = columns_for(config.task if config is not None else "grasp")
    return results_file.read_keyed_rows(path, columns, KEY_COLUMNS, belongs, "an evaluation's")


def run_evaluation(
    config: EvaluationConfig,
    out: str | Path,
    *,
    workers: int = 1,
    executor: Executor | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or continue) the evaluation into ``out``; returns the summary (``summary.json``),
    with ``report.md`` and the plots beside it. Scenes run on ``executor`` (``executors``) or
    else on ``workers`` local processes, with identical rows. ``out`` gets ``evaluation.json``
    (config and versions) before any trial runs; ``resume`` refuses other configs or versions."""

    def plan(
        rows: list[dict[str, str]],
    ) -> tuple[list[tuple[EvaluationConfig, int, tuple[tuple[str, str], ...]]], int]:
        done = {(int(r["scene"]), r["operator"], r["mode"]) for r in rows}
        jobs = []
        for k in range(config.scenes):
            todo = tuple((o, c) for o in config.operators for c in config.conditions if (k, o, c) not in done)
            if todo:
                jobs.append((config, k, todo))
        return jobs, config.scenes * len(config.operators) * len(config.conditions)

    out = Path(out)
    rows = results_file.run_jobs(
        out,
        files_for(config.task),
        config.as_dict(),
        lambda path: read_rows(path, config),
        plan,
        _scene_job,
        executor=executor,
        workers=workers,
        resume=resume,
        progress=progress,
        renders=config.world == World.SPATIAL.value,  # depth cameras: spawn, never fork
    )
    return write_outputs(rows, out)


def write_outputs(rows: list[dict[str, str]], out: Path) -> dict[str, Any]:
    """summary.json, report.md and the plots of an evaluation's rows, in ``out``."""
    from mjassist.experiment.eval_plots import plot
    from mjassist.experiment.eval_report import write_report
    from mjassist.experiment.eval_summary import summarize
    from mjassist.outputs import write_json

    summary = summarize(rows)
    if rows and "place_success" in rows[0]:
        from mjassist.experiment.place_summary import place_summary

        summary["place"] = place_summary(rows)
    write_json(out / "summary.json", summary)
    write_report(summary, out)
    plot(rows, summary, out)
    return summary


def _int(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise InvalidArgumentError(f"{name} must be an integer in [{lo}, {hi}]; got {value!r}")
    return value


def _choices(name: str, value: object, valid: tuple[str, ...], empty: bool = False) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, tuple | list):
        raise InvalidTypeError(f"{name} must be a tuple of names; got {value!r}")
    chosen = tuple(value)
    if any(v not in valid for v in chosen) or (not chosen and not empty) or len(set(chosen)) != len(chosen):
        raise InvalidArgumentError(f"{name} must be distinct choices of {list(valid)}; got {list(chosen)}")
    return chosen
