"""Sweeps: the evaluation protocol at every point of a design over assistant and operator parameters.

A *setting* gives each of ``SWEEP_PARAMETERS`` a value (its default unless swept): the Assistant's
``pull``, ``basin_m``, cost schedule ``decay_per_s`` (lambda), belief ``cap`` and
``theta_rate_rad_s``, and the operators' perception ``noise_scale`` and ``delay_scale`` (times the
values each drawn operator has). A design is a full grid of listed values, or a random design of
``samples`` points (scipy's Latin hypercube, seeded by ``design_seed``) over ranges. Every point
runs the same scenes with the same operators (seeded as in the evaluation), so points differ only
in their setting. Rows (long format: key, the setting's values, the evaluation's strict metrics)
are keyed (scene, setting, operator, mode) and written scene-major in key order, whichever
executor ran them; ``resume`` continues an interrupted sweep.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError
from mjassist.experiment import results_file
from mjassist.experiment.evaluation import COLUMNS as EVALUATION_COLUMNS
from mjassist.experiment.evaluation import KEY_COLUMNS as EVALUATION_KEYS
from mjassist.experiment.evaluation import EvaluationConfig, run_scene
from mjassist.experiment.executors import Executor
from mjassist.experiment.setup import TrialSetup
from mjassist.names import DEFAULT_EVAL_OPERATORS, SWEEP_PARAMETERS

CONFIG_FILE = "sweep.json"
CONFIG_FORMAT = "mjassist-sweep"
MAX_POINTS = 10_000
MAX_VALUES = 1000
PARAMETERS = tuple(SWEEP_PARAMETERS)
KEY_COLUMNS = ["scene", "setting", "operator", "mode"]
COLUMNS = [
    *KEY_COLUMNS,
    *PARAMETERS,
    *(c for c in EVALUATION_COLUMNS if c not in EVALUATION_KEYS),
]
FILES = results_file.RunFiles(CONFIG_FILE, CONFIG_FORMAT, "sweep", COLUMNS)
DEFAULT_SWEEP_MODES = ("bayes",)
DEFAULT_SWEEP_SCENES = 20


def default_setting() -> dict[str, float]:
    """Every parameter at its default: the evaluation's own assistant and operators."""
    return {name: spec[0] for name, spec in SWEEP_PARAMETERS.items()}


def _value(name: str, raw: object) -> float:
    _, lo, hi, unit, _ = SWEEP_PARAMETERS[name]
    if isinstance(raw, bool) or not isinstance(raw, int | float):
        raise InvalidTypeError(f"{name} values must be numbers; got {raw!r:.40}")
    v = float(raw)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise InvalidArgumentError(
            f"{name} = {raw!r:.40} is out of range; give {lo:g}..{hi:g} {unit}".rstrip()
        )
    return v


@dataclass(frozen=True)
class Axis:
    """One swept parameter: listed ``values`` (a grid's, or a random design's choices), or a range
    ``low`` < ``high`` (a random design draws uniformly in it)."""

    name: str
    values: tuple[float, ...] = ()
    low: float | None = None
    high: float | None = None

    def __post_init__(self) -> None:
        if self.name not in SWEEP_PARAMETERS:
            raise InvalidArgumentError(
                f"unknown sweep parameter {self.name!r:.40}; choose from {list(PARAMETERS)}"
            )
        if isinstance(self.values, str) or not isinstance(self.values, tuple | list):
            raise InvalidTypeError(f"{self.name} values must be a tuple of numbers; got {self.values!r:.40}")
        values = tuple(_value(self.name, v) for v in self.values)
        object.__setattr__(self, "values", values)
        ranged = self.low is not None or self.high is not None
        if ranged == bool(values):
            raise InvalidArgumentError(
                f"{self.name}: give either values or a range low:high, not both or neither"
            )
        if values and (len(set(values)) != len(values) or len(values) > MAX_VALUES):
            raise InvalidArgumentError(
                f"{self.name}: give 1..{MAX_VALUES} distinct values; got {list(values)}"
            )
        if ranged:
            low, high = _value(self.name, self.low), _value(self.name, self.high)
            if not low < high:
                raise InvalidArgumentError(f"{self.name}: a range needs low < high; got {low:g}:{high:g}")
            object.__setattr__(self, "low", low)
            object.__setattr__(self, "high", high)

    @property
    def is_range(self) -> bool:
        return self.low is not None

    @classmethod
    def parse(cls, text: str) -> Axis:
        """``NAME=V1,V2,...`` (values) or ``NAME=LOW:HIGH`` (a range)."""
        name, eq, spec = str(text).partition("=")
        name = name.strip()
        if not eq or not spec.strip():
            raise InvalidArgumentError(
                f"{text!r:.60} is not NAME=V1,V2,... or NAME=LOW:HIGH (names: {list(PARAMETERS)})"
            )
        try:
            numbers = [float(v) for v in spec.replace(":", ",").split(",")]
        except ValueError:
            raise InvalidArgumentError(f"{text!r:.60}: the values are not numbers") from None
        if ":" in spec:
            if len(numbers) != 2:
                raise InvalidArgumentError(f"{text!r:.60}: a range is LOW:HIGH")
            return cls(name, low=numbers[0], high=numbers[1])
        return cls(name, values=tuple(numbers))

    def as_dict(self) -> dict[str, object]:
        if self.is_range:
            return {"name": self.name, "low": self.low, "high": self.high}
        return {"name": self.name, "values": list(self.values)}


@dataclass(frozen=True)
class SweepConfig:
    """The ``axes`` swept; a full grid (``samples`` None) or a random design of ``samples``
    points drawn with ``design_seed``; each point evaluated as ``EvaluationConfig`` with
    ``scenes``, ``split``, ``modes``, ``operators``, ``n_objects``, ``timeout_s`` and ``seed``
    (no ablations). A sweep on the held-out split reports sensitivity; choose settings on dev."""

    axes: tuple[Axis, ...]
    samples: int | None = None
    design_seed: int = 0
    scenes: int = DEFAULT_SWEEP_SCENES
    split: str = "test"
    modes: tuple[str, ...] = DEFAULT_SWEEP_MODES
    operators: tuple[str, ...] = DEFAULT_EVAL_OPERATORS
    n_objects: int = 8
    timeout_s: float = 20.0
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.axes, str) or not isinstance(self.axes, tuple | list):
            raise InvalidTypeError(f"axes must be a tuple of Axis; got {self.axes!r:.40}")
        axes = tuple(self.axes)
        if not axes or not all(isinstance(a, Axis) for a in axes):
            raise InvalidArgumentError("a sweep needs at least one Axis (--param NAME=...)")
        names = [a.name for a in axes]
        if len(set(names)) != len(names):
            raise InvalidArgumentError(f"each parameter may be swept once; got {names}")
        object.__setattr__(self, "axes", axes)
        if self.samples is None:
            ranged = [a.name for a in axes if a.is_range]
            if ranged:
                raise InvalidArgumentError(
                    f"{ranged} are ranges: give samples (--samples N) for a random design, or list values"
                )
            n = math.prod(len(a.values) for a in axes)
            if n > MAX_POINTS:
                raise InvalidArgumentError(f"the grid has {n} points; at most {MAX_POINTS}")
        else:
            _int("samples", self.samples, 1, MAX_POINTS)
        _int("design_seed", self.design_seed, 0, 2**31 - 1)
        self.evaluation  # validates the rest  # noqa: B018

    @property
    def evaluation(self) -> EvaluationConfig:
        """The evaluation every point runs."""
        return EvaluationConfig(
            scenes=self.scenes,
            split=self.split,
            modes=self.modes,
            operators=self.operators,
            n_objects=self.n_objects,
            timeout_s=self.timeout_s,
            seed=self.seed,
        )

    @functools.cached_property
    def settings(self) -> list[dict[str, float]]:
        """The design's points in order, every parameter given (defaults for those not swept)."""
        base = default_setting()
        if self.samples is None:
            grid = itertools.product(*(a.values for a in self.axes))
            return [{**base, **dict(zip((a.name for a in self.axes), p, strict=True))} for p in grid]
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=len(self.axes), rng=np.random.default_rng(self.design_seed)).random(
            self.samples
        )
        points = []
        for row in u:
            point = dict(base)
            for a, x in zip(self.axes, row, strict=True):
                if a.is_range:
                    assert a.low is not None and a.high is not None
                    point[a.name] = float(a.low + x * (a.high - a.low))
                else:
                    point[a.name] = a.values[min(int(x * len(a.values)), len(a.values) - 1)]
            points.append(point)
        return points

    def as_dict(self) -> dict[str, object]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["axes"] = [a.as_dict() for a in self.axes]
        d["modes"], d["operators"] = list(self.modes), list(self.operators)
        return d


def _int(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise InvalidArgumentError(f"{name} must be an integer in [{lo}, {hi}]; got {value!r}")
    return value


def assistant_options(setting: Mapping[str, float]) -> dict[str, Any]:
    """The Assistant options of a setting (the operator scales are applied to the operators)."""
    from mjassist.assistance.lqr import CostSchedule

    return {
        "pull": setting["pull"],
        "basin_m": setting["basin_m"],
        "theta_rate_rad_s": setting["theta_rate_rad_s"],
        "cap": setting["cap"],
        "schedule": CostSchedule(decay_per_s=setting["decay_per_s"]),
    }


@functools.lru_cache(maxsize=4)
def _setup(seed: int, n_objects: int) -> TrialSetup:
    """A scene's setup, kept per worker process: a scene's points run back to back (scene-major),
    so each worker plans a scene about once."""
    return TrialSetup.prepare(seed, n_objects)


def run_point(
    config: SweepConfig, scene: int, setting: int, todo: Sequence[tuple[str, str]]
) -> list[dict[str, object]]:
    """Rows of scene ``scene`` at point ``setting`` for the (operator, mode) pairs ``todo``."""
    evaluation = config.evaluation
    values = config.settings[setting]
    rows = run_scene(
        evaluation,
        scene,
        todo,
        setup=_setup(evaluation.seeds[scene], evaluation.n_objects),
        options=assistant_options(values),
        noise=values["noise_scale"],
        delay=values["delay_scale"],
    )
    return [{**row, "setting": setting, **values} for row in rows]


def _point_job(args: tuple[SweepConfig, int, int, tuple[tuple[str, str], ...]]) -> list[dict[str, object]]:
    return run_point(*args)


def read_rows(path: Path, config: SweepConfig | None = None) -> list[dict[str, str]]:
    """The rows of a sweep's trials.csv (none if it does not exist); a header or row that does not
    belong raises StudyFileError; an unterminated last line is ignored (``repair``)."""

    def belongs(row: Mapping[str, str]) -> bool:
        if config is None:
            return True
        return (
            row["scene"].isdigit()
            and int(row["scene"]) < config.scenes
            and row["setting"].isdigit()
            and int(row["setting"]) < len(config.settings)
            and row["operator"] in config.operators
            and row["mode"] in config.modes
        )

    return results_file.read_keyed_rows(path, COLUMNS, KEY_COLUMNS, belongs, "a sweep's")


def run_sweep(
    config: SweepConfig,
    out: str | Path,
    *,
    workers: int = 1,
    executor: Executor | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or continue) the sweep into ``out``; returns the summary (``summary.json``), with
    ``points.csv``, ``report.md`` and the plots beside it (``sweep_report``). ``out`` gets
    ``sweep.json`` (config, design and versions) before any trial runs; ``resume`` refuses another
    config or other versions. Points run on ``executor`` or ``workers`` local processes."""

    def plan(
        rows: list[dict[str, str]],
    ) -> tuple[list[tuple[SweepConfig, int, int, tuple[tuple[str, str], ...]]], int]:
        done = {(int(r["scene"]), int(r["setting"]), r["operator"], r["mode"]) for r in rows}
        jobs = []
        for k in range(config.scenes):
            for s in range(len(config.settings)):
                todo = tuple(
                    (o, m) for o in config.operators for m in config.modes if (k, s, o, m) not in done
                )
                if todo:
                    jobs.append((config, k, s, todo))
        return jobs, config.scenes * len(config.settings) * len(config.operators) * len(config.modes)

    out = Path(out)
    rows = results_file.run_jobs(
        out,
        FILES,
        {**config.as_dict(), "settings": config.settings},
        lambda path: read_rows(path, config),
        plan,
        _point_job,
        executor=executor,
        workers=workers,
        resume=resume,
        progress=progress,
    )
    from mjassist.experiment.sweep_report import write_outputs

    return write_outputs(config, rows, out)
