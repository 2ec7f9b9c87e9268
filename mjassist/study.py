"""The paper's experiment with simulated operators: participants x trials x modes, paired.

Trial i of participant p uses the same scene, target and intended grasp in every mode, and the
operator's random stream is seeded by (seed, p, i), so modes are compared on equal terms. Rows
are appended to ``trials.csv`` as each (participant, trial) block ends; ``resume`` skips the
rows already there; ``workers`` > 1 runs blocks in processes with identical rows.
"""

from __future__ import annotations

import csv
import logging
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from itertools import combinations
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from scipy import stats

from mjassist.assist import Mode
from mjassist.errors import InvalidArgumentError
from mjassist.metrics import metrics
from mjassist.operators import (
    GoalSwitchingOperator,
    LaggyPilot,
    NoisyPilot,
    Operator,
    ParticipantParams,
    ScriptedOperator,
    SimulatedParticipant,
)
from mjassist.trial import TrialSetup, run_trial

log = logging.getLogger(__name__)

OPERATORS = ("participant", "scripted", "noisy", "laggy", "switching")
DEFAULT_MODES = ("manual", "paper", "bayes")  # bayes: the best assisted mode in the study
KEY_COLUMNS = ["participant", "trial", "mode"]
COLUMNS = [
    *KEY_COLUMNS,
    "operator",
    "scene_seed",
    "target_object",
    "intended",
    "success",
    "outcome",
    "position_error_mm",
    "orientation_error_deg",
    "execution_time_s",
    "key_presses",
    "intent_switches",
    "time_to_correct_intent_s",
    "correct_intent_fraction",
]


@dataclass(frozen=True)
class StudyConfig:
    participants: int = 4
    trials: int = 10
    modes: tuple[str, ...] = DEFAULT_MODES
    operator: str = "participant"
    n_objects: int = 8
    seed: int = 0
    timeout_s: float = 20.0

    def __post_init__(self) -> None:
        if not (1 <= self.participants <= 1000 and 1 <= self.trials <= 10_000):
            raise InvalidArgumentError(
                f"participants and trials must be >= 1; got {self.participants}, {self.trials}"
            )
        valid = [m.value for m in Mode]
        bad = [m for m in self.modes if m not in valid]
        if bad or not self.modes or len(set(self.modes)) != len(self.modes):
            raise InvalidArgumentError(f"modes must be distinct choices of {valid}; got {list(self.modes)}")
        if self.operator not in OPERATORS:
            raise InvalidArgumentError(f"unknown operator {self.operator!r}; choose one of {list(OPERATORS)}")

    def scene_seed(self, participant: int, trial: int) -> int:
        return 1_000_000 * self.seed + 1000 * participant + trial


def make_operator(
    name: str, setup: TrialSetup, mode: str, params: ParticipantParams, rng: np.random.Generator
) -> Operator:
    """An operator by name (``OPERATORS``) for one trial; manual mode turns and closes itself."""
    manual = mode == Mode.MANUAL.value
    if name == "participant":
        return SimulatedParticipant(params, rng, manual=manual)
    if name == "scripted":
        return ScriptedOperator()
    if name == "noisy":
        return NoisyPilot(SimulatedParticipant(params, rng, manual=manual), rng)
    if name == "laggy":
        return LaggyPilot(SimulatedParticipant(params, rng, manual=manual), rng)
    if name == "switching":
        others = [k for k, g in enumerate(setup.plan.bank.grasps) if g.object_id != setup.target_object]
        second = setup.plan.bank.grasps[others[0]].pose if others else setup.intended_pose
        return GoalSwitchingOperator(
            SimulatedParticipant(params, rng, manual=manual), second, switch_at_s=1.0
        )
    raise InvalidArgumentError(f"unknown operator {name!r}; choose one of {list(OPERATORS)}")


def run_block(
    config: StudyConfig, participant: int, trial: int, modes: Sequence[str]
) -> list[dict[str, object]]:
    """Rows of one (participant, trial) in the given modes, on one shared setup."""
    params = ParticipantParams.draw(np.random.default_rng([config.seed, participant]))
    setup = TrialSetup.prepare(config.scene_seed(participant, trial), config.n_objects)
    rows = []
    for mode in modes:
        rng = np.random.default_rng([config.seed, participant, trial])
        operator = make_operator(config.operator, setup, mode, params, rng)
        m = metrics(run_trial(setup, mode, operator, timeout_s=config.timeout_s))
        rows.append(
            {
                "participant": participant,
                "trial": trial,
                "mode": mode,
                "operator": operator.name,
                "scene_seed": setup.seed,
                "target_object": setup.target_object,
                "intended": setup.intended,
                **m.as_dict(),
            }
        )
    return rows


def _block(args: tuple[StudyConfig, int, int, tuple[str, ...]]) -> list[dict[str, object]]:
    return run_block(*args)


def read_rows(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and list(rows[0]) != COLUMNS:
        raise InvalidArgumentError(f"{path} is not a trials.csv of this study (columns {list(rows[0])})")
    return rows


def run_study(
    config: StudyConfig, out: str | Path, *, workers: int = 1, resume: bool = False, progress: bool = True
) -> dict[str, object]:
    """Run (or continue) the study into ``out``; returns the summary (also ``summary.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "trials.csv"
    if path.exists() and not resume:
        raise InvalidArgumentError(
            f"{path} exists: pass resume=True (--resume) to continue it, or another --out"
        )
    done = {(int(r["participant"]), int(r["trial"]), r["mode"]) for r in read_rows(path)}
    todo = []
    for p in range(config.participants):
        for i in range(config.trials):
            missing = tuple(m for m in config.modes if (p, i, m) not in done)
            if missing:
                todo.append((config, p, i, missing))
    total = config.participants * config.trials * len(config.modes)
    finished = len(done)
    new_file = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        if new_file:
            writer.writeheader()
        for rows in _blocks(todo, workers):
            writer.writerows(rows)
            f.flush()  # an interrupted study keeps every finished block
            finished += len(rows)
            if progress:
                _progress(finished, total)
    if progress:
        sys.stderr.write("\n")
    from mjassist.study_report import write_report

    return write_report(config, read_rows(path), out)


def _blocks(todo: list, workers: int) -> Iterator[list[dict[str, object]]]:
    if workers <= 1 or len(todo) <= 1:
        yield from map(_block, todo)
        return
    # fork: workers inherit the loaded libraries; no renderer is open in a study.
    with get_context("fork").Pool(workers) as pool:
        yield from pool.imap(_block, todo)


def _progress(done: int, total: int) -> None:
    width = 30
    filled = int(width * done / max(1, total))
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} trials")
    sys.stderr.flush()


def paired_tests(rows: list[dict[str, str]], modes: Sequence[str]) -> list[dict[str, object]]:
    """Wilcoxon signed-rank and paired t tests of error and time between every pair of modes,
    over the (participant, trial) pairs where both succeeded."""
    by = {(r["participant"], r["trial"], r["mode"]): r for r in rows}
    keys = sorted({(r["participant"], r["trial"]) for r in rows})
    out = []
    for a, b in combinations(modes, 2):
        for column in ("position_error_mm", "execution_time_s"):
            pairs = [
                (float(by[(*k, a)][column]), float(by[(*k, b)][column]))
                for k in keys
                if (*k, a) in by
                and (*k, b) in by
                and by[(*k, a)]["success"] == "True"
                and by[(*k, b)]["success"] == "True"
            ]
            entry: dict[str, object] = {"a": a, "b": b, "metric": column, "n_pairs": len(pairs)}
            if len(pairs) >= 3:
                x, y = np.array(pairs).T
                entry["mean_difference"] = float(np.mean(x - y))
                entry["wilcoxon_p"] = float(stats.wilcoxon(x, y).pvalue) if np.any(x != y) else 1.0
                entry["ttest_rel_p"] = float(stats.ttest_rel(x, y).pvalue) if np.std(x - y) > 0 else 1.0
            out.append(entry)
    return out


def finite(values: list[float]) -> list[float]:
    return [v for v in values if math.isfinite(v)]
