"""The evaluation protocol: held-out scenes, every mode and every operator model, paired and strict.

Scene k of an evaluation is ``seeds.evaluation_seeds(split, scenes)[k]`` (the held-out test split
by default). It is set up once (``TrialSetup.prepare``: a generated, not verified, bank; the
operator's intended grasp one that holds) and every operator model runs it in every condition:
the modes, then the ablations (``bayes+pull0``: the LQR pull off, only theta and the fingers
automated; ``bayes+nohome``: no homing before the close; ``bayes+noguide``: no approach guide;
``bayes+verified``: a bank of verified candidates only, an oracle). An operator's parameters and
random stream are seeded by (seed, scene, operator), the same in every condition. Rows (``strict``
metrics) are appended to ``trials.csv`` as each scene ends and fsynced; ``resume`` skips the trials
already there; ``workers`` > 1 runs scenes in processes with identical rows. ``report`` files come
from ``eval_report``.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError, StudyFileError
from mjassist.experiment import results_file
from mjassist.experiment.operators import (
    LaggyPilot,
    NoisyPilot,
    Operator,
    ParticipantParams,
    SimulatedParticipant,
)
from mjassist.experiment.results_file import max_workers
from mjassist.experiment.seeds import evaluation_seeds, parse_split
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.strict import StrictMetrics, strict_metrics
from mjassist.experiment.trial import run_trial
from mjassist.names import (
    ABLATION_NAMES,
    DEFAULT_EVAL_MODES,
    DEFAULT_EVAL_OPERATORS,
    EVAL_OPERATORS,
    MAX_OBJECTS,
    MODES,
    Bank,
    Mode,
)

log = logging.getLogger(__name__)

CONFIG_FILE = "evaluation.json"
CONFIG_FORMAT = "mjassist-evaluation"
ABLATIONS: dict[str, tuple[dict[str, Any], Bank]] = {  # name -> (Assistant options, bank)
    "pull0": ({"pull": 0.0}, Bank.GENERATED),
    "nohome": ({"home": False}, Bank.GENERATED),
    "noguide": ({"guide": False}, Bank.GENERATED),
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
]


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

    def __post_init__(self) -> None:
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
        return d


def make_eval_operator(name: str, scene: int, index: int, config: EvaluationConfig, manual: bool) -> Operator:
    """Operator model ``name`` for one trial of scene ``scene``: its parameters and random stream
    seeded by (config.seed, scene, index of the model), the same in every condition."""
    params_rng = np.random.default_rng([config.seed, scene, index])
    rng = np.random.default_rng([config.seed, scene, index, 1])
    if name in ("participant", "noisy", "laggy"):
        person = SimulatedParticipant(ParticipantParams.draw(params_rng), rng, manual=manual)
        if name == "noisy":
            return NoisyPilot(person, rng)
        return LaggyPilot(person, rng) if name == "laggy" else person
    if name == "planner":
        from mjassist.experiment.planner_operator import PathPlanningOperator, PlannerParams

        return PathPlanningOperator(PlannerParams.draw(params_rng), rng, manual=manual)
    if name == "emg":
        from mjassist.experiment.emg_operator import EmgOperator, EmgParams

        return EmgOperator(EmgParams.draw(params_rng), rng, manual=manual)
    raise InvalidArgumentError(f"unknown operator {name!r}; choose one of {list(EVAL_OPERATORS)}")


def _condition(config: EvaluationConfig, condition: str) -> tuple[str, dict[str, Any], Bank]:
    """(mode, Assistant options, bank) of a condition label."""
    mode, _, ablation = condition.partition("+")
    if not ablation:
        return mode, {}, Bank.GENERATED
    options, bank = ABLATIONS[ablation]
    return mode, dict(options), bank


def _verified_setup(setup: TrialSetup) -> TrialSetup:
    """The same scene, target and intended grasp with a bank of verified candidates only."""
    from mjassist.assistance.plan import sense_and_plan
    from mjassist.grasping.contact_model import ContactModel

    _, plan = sense_and_plan(setup.scene, ContactModel.from_demo("pinch"), seed=setup.seed, verify=True)
    want = setup.intended_pose
    intended = next(
        (k for k, g in enumerate(plan.bank.grasps) if np.array_equal(g.pose, want)),
        -1,
    )
    if intended < 0:  # the operator's grasp held when it was chosen: it is verified here too
        raise StudyFileError(f"scene seed {setup.seed}: the intended grasp is missing from the verified bank")
    return TrialSetup(setup.scene, setup.features, plan, setup.target_object, intended, setup.seed)


def run_scene(
    config: EvaluationConfig, scene: int, todo: Sequence[tuple[str, str]]
) -> list[dict[str, object]]:
    """Rows of scene ``scene`` for the (operator, condition) pairs ``todo``, on one shared setup."""
    seed = config.seeds[scene]
    setup = TrialSetup.prepare(seed, config.n_objects)
    verified: TrialSetup | None = None
    rows = []
    for name, condition in todo:
        mode, options, bank = _condition(config, condition)
        trial_setup = setup
        if bank is Bank.VERIFIED:
            verified = verified if verified is not None else _verified_setup(setup)
            trial_setup = verified
        index = EVAL_OPERATORS.index(name)
        operator = make_eval_operator(name, scene, index, config, manual=mode == Mode.MANUAL.value)
        log_ = run_trial(trial_setup, mode, operator, timeout_s=config.timeout_s, **options)
        m = strict_metrics(log_)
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
                **m.as_dict(),
                "timeout_s": config.timeout_s,
            }
        )
    return rows


def _scene_job(args: tuple[EvaluationConfig, int, tuple[tuple[str, str], ...]]) -> list[dict[str, object]]:
    return run_scene(*args)


def read_rows(path: Path, config: EvaluationConfig | None = None) -> list[dict[str, str]]:
    """The rows of an evaluation's trials.csv (none if it does not exist); a header or row that
    does not belong raises StudyFileError; an unterminated last line is ignored (``repair``)."""
    if not path.is_file():
        return []
    lines = path.read_text().splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]
    records = list(csv.reader(lines))
    if not records or records[0] != COLUMNS:
        raise StudyFileError(f"{path} is not an evaluation's trials.csv (header differs); use another --out")
    rows, seen = [], set()
    conditions = set(config.conditions) if config is not None else None
    for n, rec in enumerate(records[1:], start=2):
        if len(rec) != len(COLUMNS):
            raise StudyFileError(
                f"{path} line {n} has {len(rec)} fields, not {len(COLUMNS)}; the file is corrupt"
            )
        row = dict(zip(COLUMNS, rec, strict=True))
        key = (row["scene"], row["operator"], row["mode"])
        if key in seen:
            raise StudyFileError(f"{path} line {n}: trial {key} appears twice")
        if config is not None and (
            not row["scene"].isdigit()
            or int(row["scene"]) >= config.scenes
            or row["operator"] not in config.operators
            or row["mode"] not in (conditions or ())
        ):
            raise StudyFileError(f"{path} line {n}: {key} is not a trial of this evaluation's config")
        seen.add(key)
        rows.append(row)
    return rows


def run_evaluation(
    config: EvaluationConfig,
    out: str | Path,
    *,
    workers: int = 1,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or continue) the evaluation into ``out``; returns the summary (``summary.json``),
    with ``report.md`` and the plots beside it. ``out`` gets ``evaluation.json`` (config and
    versions) before any trial runs; ``resume`` refuses other configs or versions."""
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= max_workers():
        raise InvalidArgumentError(f"workers must be between 1 and {max_workers()}; got {workers!r}")
    out = Path(out)
    path = out / "trials.csv"
    if path.exists() and not resume:
        raise InvalidArgumentError(
            f"{path} exists: pass resume=True (--resume) to continue it, or another --out"
        )
    if path.exists():
        results_file.check_resume(out / CONFIG_FILE, CONFIG_FORMAT, config.as_dict(), "evaluation")
        read_rows(path, config)
        cut = results_file.repair(path)
        if cut:
            log.warning("%s: cut a partial last row (%d bytes) left by an interrupted run", path, cut)
    else:
        out.mkdir(parents=True, exist_ok=True)
        from mjassist.outputs import write_json

        write_json(out / CONFIG_FILE, results_file.config_record(CONFIG_FORMAT, config.as_dict()))
    done = {(int(r["scene"]), r["operator"], r["mode"]) for r in read_rows(path, config)}
    jobs = []
    for k in range(config.scenes):
        todo = tuple((o, c) for o in config.operators for c in config.conditions if (k, o, c) not in done)
        if todo:
            jobs.append((config, k, todo))
    total = config.scenes * len(config.operators) * len(config.conditions)
    finished, new_file = len(done), not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        if new_file:
            writer.writeheader()
            results_file.sync(f)
        for rows in results_file.pool_map(_scene_job, jobs, workers):
            writer.writerows(rows)
            results_file.sync(f)
            finished += len(rows)
            if progress:
                results_file.progress(finished, total)
    if progress:
        sys.stderr.write("\n")
    return write_outputs(read_rows(path, config), out)


def write_outputs(rows: list[dict[str, str]], out: Path) -> dict[str, Any]:
    """summary.json, report.md and the plots of an evaluation's rows, in ``out``."""
    from mjassist.experiment.eval_plots import plot
    from mjassist.experiment.eval_report import write_report
    from mjassist.experiment.eval_summary import summarize
    from mjassist.outputs import write_json

    summary = summarize(rows)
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
