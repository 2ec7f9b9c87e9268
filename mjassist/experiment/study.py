"""The paper's experiment with simulated operators: participants x trials x modes, paired.

Trial i of participant p uses the same scene, target and intended grasp in every mode, and the
operator's random stream is seeded by (seed, p, i), so modes are compared on equal terms. Rows
are appended to ``trials.csv`` as each (participant, trial) block ends; ``resume`` skips the
rows already there; ``workers`` > 1 runs blocks in processes with identical rows.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError, StudyFileError
from mjassist.experiment import results_file
from mjassist.experiment.executors import Executor, worker_versions
from mjassist.experiment.metrics import metrics
from mjassist.experiment.operators import (
    Operator,
    ParticipantParams,
)
from mjassist.experiment.seeds import DEV_EVALUATION_START
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.trial_worlds import trial_world
from mjassist.names import (
    DEFAULT_MODES,
    MAX_OBJECTS,
    MODES,
    OPERATORS,
    Bank,
    Mode,
    Robot,
    World,
    check_robot,
    parse_bank,
)

__all__ = ["COLUMNS", "DEFAULT_MODES", "OPERATORS", "StudyConfig", "read_rows", "run_block", "run_study"]

CONFIG_FILE = "study.json"
CONFIG_FORMAT = "mjassist-study"
MAX_PARTICIPANTS = 1000
MAX_TRIALS = 1000  # scene seeds are 1000 * participant + trial: more would repeat scenes
MAX_TIMEOUT_S = 3600.0
# Scene seeds are 10^6 seed + 1000 participant + trial: below the development evaluation's range.
MAX_SEED = DEV_EVALUATION_START // 1_000_000 - 1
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
    "versions",  # the worker's result-moving versions: a mixed cluster shows here
]


def _int_field(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidTypeError(f"{name} must be an integer; got {value!r}")
    if not lo <= int(value) <= hi:
        raise InvalidArgumentError(f"{name} must be between {lo} and {hi}; got {value}")
    return int(value)


@dataclass(frozen=True)
class StudyConfig:
    """What a study is: ``participants`` x ``trials`` in each of ``modes``, by ``operator``, on
    ``n_objects``-object clutter from ``seed`` (or every trial on the MJCF ``scene_file``), each
    trial given up after ``timeout_s`` seconds. ``bank``: the assistant plans for every generated
    candidate (``"generated"``, as a real system) or only those verified in physics (``"verified"``,
    an oracle). Scene seeds are development seeds (``experiment.seeds``): ``seed`` <= MAX_SEED."""

    participants: int = 4
    trials: int = 10
    modes: tuple[str, ...] = DEFAULT_MODES
    operator: str = "participant"
    n_objects: int = 8
    seed: int = 0
    timeout_s: float = 20.0
    scene_file: str | None = None
    scene_sha256: str | None = None
    bank: str = Bank.GENERATED.value
    world: str = World.PLANAR.value
    robot: str = Robot.FLOATING.value

    def __post_init__(self) -> None:
        object.__setattr__(self, "world", World.parse(self.world).value)
        object.__setattr__(self, "robot", check_robot(self.world, self.robot).value)
        _int_field("participants", self.participants, 1, MAX_PARTICIPANTS)
        _int_field("trials", self.trials, 1, MAX_TRIALS)
        _int_field("n_objects", self.n_objects, 1, MAX_OBJECTS)
        _int_field("seed", self.seed, 0, MAX_SEED)
        object.__setattr__(self, "bank", parse_bank(self.bank).value)
        if isinstance(self.modes, str) or not isinstance(self.modes, tuple | list):
            raise InvalidTypeError(f"modes must be a tuple of mode names; got {self.modes!r}")
        object.__setattr__(self, "modes", tuple(self.modes))
        bad = [m for m in self.modes if m not in MODES]
        if bad or not self.modes or len(set(self.modes)) != len(self.modes):
            raise InvalidArgumentError(
                f"modes must be distinct choices of {list(MODES)}; got {list(self.modes)}"
            )
        if self.operator not in OPERATORS:
            raise InvalidArgumentError(f"unknown operator {self.operator!r}; choose one of {list(OPERATORS)}")
        t = self.timeout_s
        if isinstance(t, bool) or not isinstance(t, int | float) or not 0 < t <= MAX_TIMEOUT_S:
            raise InvalidArgumentError(f"timeout_s must be in (0, {MAX_TIMEOUT_S:g}] seconds; got {t!r}")
        if self.scene_file is not None:
            path = Path(self.scene_file)
            if not path.is_file():
                raise InvalidArgumentError(f"scene file {path} is not a file; give an MJCF .xml")
            if self.scene_sha256 is None:
                object.__setattr__(self, "scene_sha256", _sha256(path))

    def scene_seed(self, participant: int, trial: int) -> int:
        return 1_000_000 * self.seed + 1000 * participant + trial

    def as_dict(self) -> dict[str, object]:
        d = dataclasses.asdict(self)
        d["modes"] = list(self.modes)
        if self.world == World.PLANAR.value:  # planar runs' files stay as they were written
            del d["world"]
        if self.robot == Robot.FLOATING.value:  # and the floating gripper's as before the arm
            del d["robot"]
        return d


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def make_operator(
    name: str,
    setup: TrialSetup,
    mode: str,
    params: ParticipantParams,
    rng: np.random.Generator,
    world: World | str = World.PLANAR,
) -> Operator:
    """An operator by name (``OPERATORS``) for one trial of ``world``; manual mode turns and
    closes itself."""
    if name not in OPERATORS:
        raise InvalidArgumentError(f"unknown operator {name!r}; choose one of {list(OPERATORS)}")
    manual = mode == Mode.MANUAL.value
    return trial_world(world).operator(name, rng, rng, manual, setup=setup, params=params)  # type: ignore[no-any-return]


@functools.lru_cache(maxsize=2)
def _planned_scene(
    path: str,
    sha256: str,
    seed: int,
    bank: str,
    world: str = World.PLANAR.value,
    robot: str = Robot.FLOATING.value,
) -> TrialSetup:
    """A user scene, sensed and planned once per process (the file's hash keys the cache and is
    checked against the file this process reads)."""
    if _sha256(Path(path)) != sha256:  # a worker elsewhere may see another file at this path
        raise StudyFileError(
            f"scene file {path} is not the study's (its SHA-256 differs from study.json's); give every "
            "worker the same file at that path"
        )
    stages = trial_world(world, robot)
    return stages.prepare(seed, scene=stages.load_scene(path), bank=bank)


def setup_for(config: StudyConfig, participant: int, trial: int) -> TrialSetup:
    """The setup every mode of one (participant, trial) shares."""
    seed = config.scene_seed(participant, trial)
    stages = trial_world(config.world, config.robot)
    if config.scene_file is None:
        return stages.prepare(seed, config.n_objects, bank=config.bank)
    base = _planned_scene(
        config.scene_file, str(config.scene_sha256), config.seed, config.bank, config.world, config.robot
    )
    return stages.from_plan(base.scene, base.features, base.plan, seed)


def run_block(
    config: StudyConfig, participant: int, trial: int, modes: Sequence[str]
) -> list[dict[str, object]]:
    """Rows of one (participant, trial) in the given modes, on one shared setup."""
    params = ParticipantParams.draw(np.random.default_rng([config.seed, participant]))
    setup = setup_for(config, participant, trial)
    rows = []
    for mode in modes:
        rng = np.random.default_rng([config.seed, participant, trial])
        operator = make_operator(config.operator, setup, mode, params, rng, config.world)
        m = metrics(
            trial_world(config.world, config.robot).run(setup, mode, operator, timeout_s=config.timeout_s)
        )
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
                "versions": worker_versions(),
            }
        )
    return rows


def _block(args: tuple[StudyConfig, int, int, tuple[str, ...]]) -> list[dict[str, object]]:
    return run_block(*args)


# -- the files on disk ------------------------------------------------------------------------


FILES = results_file.RunFiles(CONFIG_FILE, CONFIG_FORMAT, "study", COLUMNS)


def _check_row(path: Path, line_no: int, row: list[str], config: StudyConfig | None) -> None:
    if len(row) != len(COLUMNS):
        raise StudyFileError(
            f"{path} line {line_no} has {len(row)} fields, not {len(COLUMNS)}; the file is corrupt "
            "(restore it, or start the study again in another --out)"
        )
    values = dict(zip(COLUMNS, row, strict=True))
    try:
        p, i = int(values["participant"]), int(values["trial"])
    except ValueError:
        raise StudyFileError(
            f"{path} line {line_no}: participant/trial are not integers: {row[:2]}"
        ) from None
    if values["success"] not in ("True", "False"):
        raise StudyFileError(f"{path} line {line_no}: success is {values['success']!r}, not True/False")
    if config is not None and not (
        0 <= p < config.participants and 0 <= i < config.trials and values["mode"] in config.modes
    ):
        raise StudyFileError(
            f"{path} line {line_no}: ({p}, {i}, {values['mode']!r}) is not a trial of this study's config"
        )


def read_rows(path: Path, config: StudyConfig | None = None) -> list[dict[str, str]]:
    """The rows of a trials.csv (none if it does not exist). A header or row that does not parse
    raises StudyFileError; an unterminated last line is ignored here (``repair`` cuts it)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        text = f.read()
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # a partial last row
    if not lines:
        raise StudyFileError(f"{path} has no complete header line; it is not a trials.csv of a study")
    records = list(csv.reader(lines))
    if records[0] != COLUMNS:
        raise StudyFileError(
            f"{path} header is {records[0]}, not the columns of a trials.csv; restore it or use another --out"
        )
    rows = []
    seen = set()
    for n, rec in enumerate(records[1:], start=2):
        _check_row(path, n, rec, config)
        row = dict(zip(COLUMNS, rec, strict=True))
        key = (row["participant"], row["trial"], row["mode"])
        if key in seen:
            raise StudyFileError(f"{path} line {n}: trial {key} appears twice")
        seen.add(key)
        rows.append(row)
    return rows


def run_study(
    config: StudyConfig,
    out: str | Path,
    *,
    workers: int = 1,
    executor: Executor | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, object]:
    """Run (or continue) the study into ``out``; returns the summary (also ``summary.json``).

    Blocks run on ``executor`` (``executors``: serial, a process pool, Dask), or else on
    ``workers`` local processes; the rows are the same whichever. ``out`` gets ``study.json``
    (the config and versions) before any trial runs; ``resume`` refuses a study whose config or
    versions differ, cuts a partial last row and appends the missing trials. Every block's rows
    are flushed and fsynced as they are written."""

    def plan(rows: list[dict[str, str]]) -> tuple[list[tuple[StudyConfig, int, int, tuple[str, ...]]], int]:
        done = {(int(r["participant"]), int(r["trial"]), r["mode"]) for r in rows}
        todo = []
        for p in range(config.participants):
            for i in range(config.trials):
                missing = tuple(m for m in config.modes if (p, i, m) not in done)
                if missing:
                    todo.append((config, p, i, missing))
        return todo, config.participants * config.trials * len(config.modes)

    out = Path(out)
    rows = results_file.run_jobs(
        out,
        FILES,
        config.as_dict(),
        lambda path: read_rows(path, config),
        plan,
        _block,
        executor=executor,
        workers=workers,
        resume=resume,
        progress=progress,
        renders=config.world == World.SPATIAL.value,  # depth cameras: spawn, never fork
    )
    from mjassist.experiment.report import write_report

    return write_report(config, rows, out)
