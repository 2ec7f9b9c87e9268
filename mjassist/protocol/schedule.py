"""A human study's schedule: who runs which mode when, on which scenes, with which target.

Mode order: participant p (P01 is p = 0) takes row p mod rows of a balanced Latin square
(Williams design: n rows for an even number n of modes, 2n for odd n), so every mode is in every
position, and follows every other mode, equally often when the number of participants is a
multiple of the rows. Every block (one mode) runs the same K held-out scenes
(``seeds.evaluation_seeds("test", K)``: scene k is evaluate's scene k), in an order shuffled per
(seed, participant, block): every mode sees exactly the same scenes, paired by scene. Each scene's
target object is fixed by the plan, as evaluate's setup chooses it from the seed (``resolve``).
Each block starts with ``practice_trials`` practice trials on development scenes (from
``PRACTICE_SEED_START``; block position i always gets the same ones), never measured.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mjassist.errors import InvalidArgumentError, InvalidTypeError, StudyFileError
from mjassist.experiment.seeds import DEV, TEST, evaluation_seeds
from mjassist.names import MAX_OBJECTS, MODES, Mode, World
from mjassist.protocol.latin import block_label, participant_ids, williams_square

FORMAT = "mjassist-session-schedule"
FORMAT_VERSION = 1
PRACTICE_SEED_START = 900_000_000  # development seeds clear of the study's and evaluate --split dev's
MAX_PARTICIPANTS = 999
MAX_TRIALS_PER_BLOCK = 200
MAX_PRACTICE_TRIALS = 20
Resolve = Callable[[int], tuple[int, int]]  # scene seed -> (the seed set up after reseeds, target object)


@dataclass(frozen=True)
class PlanConfig:
    """A study's design: ``participants`` people, each running every one of ``modes`` in a block of
    ``trials_per_block`` measured trials after ``practice_trials`` practice trials; ``seed`` seeds
    the scene orders; trials in ``world`` with ``n_objects`` objects, given up after ``timeout_s``;
    the SUS after every block (``sus_per_block``) or once at the end."""

    participants: int
    modes: tuple[str, ...]
    trials_per_block: int
    seed: int
    world: str = World.PLANAR.value
    practice_trials: int = 2
    n_objects: int = 8
    timeout_s: float = 20.0
    sus_per_block: bool = False

    def __post_init__(self) -> None:
        _int("participants", self.participants, 1, MAX_PARTICIPANTS)
        _int("trials_per_block", self.trials_per_block, 1, MAX_TRIALS_PER_BLOCK)
        _int("practice_trials", self.practice_trials, 0, MAX_PRACTICE_TRIALS)
        _int("seed", self.seed, 0, 2**31 - 1)
        _int("n_objects", self.n_objects, 1, MAX_OBJECTS)
        object.__setattr__(self, "world", World.parse(self.world).value)
        if isinstance(self.modes, str) or not isinstance(self.modes, tuple | list):
            raise InvalidTypeError(f"modes must be a sequence of mode names; got {self.modes!r:.80}")
        modes = tuple(self.modes)
        if len(modes) < 2 or len(set(modes)) != len(modes) or any(m not in MODES for m in modes):
            raise InvalidArgumentError(
                f"modes must be 2 or more distinct of {list(MODES)}; got {list(modes)}"
            )
        object.__setattr__(self, "modes", modes)
        t = self.timeout_s
        if isinstance(t, bool) or not isinstance(t, int | float) or not 0 < t <= 600:
            raise InvalidArgumentError(f"timeout_s must be in (0, 600] seconds; got {t!r}")
        object.__setattr__(self, "timeout_s", float(t))
        if not isinstance(self.sus_per_block, bool):
            raise InvalidTypeError(f"sus_per_block must be a bool; got {self.sus_per_block!r}")

    @property
    def baseline(self) -> str:
        """The mode the others are compared with: manual if planned, else the first mode."""
        return Mode.MANUAL.value if Mode.MANUAL.value in self.modes else self.modes[0]

    @property
    def latin_rows(self) -> int:
        """Rows of the Latin square: full balance needs a multiple of this many participants."""
        return len(self.modes) * (1 if len(self.modes) % 2 == 0 else 2)

    @property
    def balanced(self) -> bool:
        return self.participants % self.latin_rows == 0

    def as_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "modes": list(self.modes)}


@dataclass(frozen=True)
class SceneSpec:
    """A scene of the plan: ``scene`` its index (evaluate's scene index for held-out scenes,
    the practice index for practice ones), its ``split``, the ``seed`` it is set up from (after
    any reseed) and the ``target_object`` the participant is asked to grasp."""

    scene: int
    split: str
    seed: int
    target_object: int


@dataclass(frozen=True)
class TrialSpec:
    """One trial as the viewer runs it: ``participant``, ``block`` (1-based) with its ``label``
    and ``mode``, ``trial`` (1-based within the block, practice first), whether it is
    ``practice``; the scene (``scene``, ``split``, ``seed``: set up with
    ``prepare(seed, n_objects, target=target_object)``), the ``world`` and ``timeout_s`` (s)."""

    participant: str
    block: int
    label: str
    mode: str
    trial: int
    practice: bool
    scene: int
    split: str
    seed: int
    target_object: int
    world: str
    n_objects: int
    timeout_s: float

    @property
    def key(self) -> tuple[int, int]:
        return (self.block, self.trial)


@dataclass(frozen=True)
class Block:
    """One mode's block: its number (1-based), label, mode and trials (practice first)."""

    number: int
    label: str
    mode: str
    trials: tuple[TrialSpec, ...]


@dataclass(frozen=True)
class ParticipantSchedule:
    """A participant's ``id``, the Latin square row (``latin_row``) it follows and its blocks."""

    id: str
    latin_row: int
    blocks: tuple[Block, ...]

    @property
    def order(self) -> tuple[str, ...]:
        return tuple(b.mode for b in self.blocks)

    @property
    def trials(self) -> tuple[TrialSpec, ...]:
        return tuple(t for b in self.blocks for t in b.trials)

    def as_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "latin_row": self.latin_row,
            "blocks": [
                {
                    "block": b.number,
                    "label": b.label,
                    "mode": b.mode,
                    "practice": [t.scene for t in b.trials if t.practice],
                    "scenes": [t.scene for t in b.trials if not t.practice],
                }
                for b in self.blocks
            ],
        }


@dataclass(frozen=True)
class Schedule:
    """A study's plan: its ``config``, the held-out ``scenes`` (K) and ``practice_scenes`` (one
    set per block position), every participant's schedule, and the ``versions`` it was planned
    with (scenes and targets depend on them)."""

    config: PlanConfig
    scenes: tuple[SceneSpec, ...]
    practice_scenes: tuple[SceneSpec, ...]
    participants: tuple[ParticipantSchedule, ...]
    versions: Mapping[str, str | None]

    @property
    def ids(self) -> list[str]:
        return [p.id for p in self.participants]

    def participant(self, participant_id: str) -> ParticipantSchedule:
        """The schedule of ``participant_id``; InvalidArgumentError naming the valid IDs otherwise."""
        for p in self.participants:
            if p.id == participant_id:
                return p
        shown = f"{self.ids[0]}..{self.ids[-1]}" if len(self.ids) > 1 else self.ids[0]
        raise InvalidArgumentError(f"unknown participant {participant_id!r:.40}; the schedule has {shown}")

    def design(self) -> dict[str, Any]:
        """What the hash covers: the config, the scenes and every participant's blocks."""
        return {
            "config": self.config.as_dict(),
            "scenes": [dataclasses.asdict(s) for s in self.scenes],
            "practice_scenes": [dataclasses.asdict(s) for s in self.practice_scenes],
            "participants": [p.as_dict() for p in self.participants],
        }

    @property
    def sha256(self) -> str:
        text = json.dumps(self.design(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            **self.design(),
            "versions": dict(self.versions),
            "sha256": self.sha256,
        }

    def save(self, path: str | Path) -> Path:
        """Write the schedule as JSON, atomically."""
        from mjassist.outputs import write_json

        return write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> Schedule:
        """The schedule in ``path``; StudyFileError (one line) if it is missing, corrupt, of another
        format or edited (its participants are re-planned from its config and scenes and compared)."""
        path = Path(path)
        if not path.is_file():
            raise StudyFileError(f"{path} does not exist; write one with `mjassist session plan`")
        try:
            return cls.from_dict(json.loads(path.read_text()))
        except (ValueError, KeyError, TypeError, AttributeError) as err:
            text = " ".join(str(err).split())
            raise StudyFileError(f"{path} is not a valid session schedule ({text}); plan it again") from None

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Schedule:
        if d.get("format") != FORMAT or d.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"format {d.get('format')!r} version {d.get('format_version')!r}")
        config = PlanConfig(**{**d["config"], "modes": tuple(d["config"]["modes"])})
        stored = {(s["split"], s["scene"]): SceneSpec(**s) for s in [*d["scenes"], *d["practice_scenes"]]}

        def resolve(seed: int) -> tuple[int, int]:
            split = "test" if seed in TEST else "dev"
            index = seed - (TEST.start if split == "test" else PRACTICE_SEED_START)
            s = stored[(split, index)]
            return s.seed, s.target_object

        schedule = plan_config(config, resolve=resolve, versions=dict(d["versions"]))
        if schedule.design() != {k: d[k] for k in ("config", "scenes", "practice_scenes", "participants")}:
            raise ValueError("its scenes or participants differ from what its config plans: it was edited")
        if d.get("sha256") != schedule.sha256:
            raise ValueError("its sha256 does not match its content")
        return schedule


def setup_resolver(world: str, n_objects: int) -> Resolve:
    """The target evaluate's setup chooses: ``prepare(seed, n_objects)`` of the ``world`` gives the
    seed it set up (a scene without a grasp that holds is replaced) and its target object."""
    from mjassist.experiment.trial_worlds import trial_world

    stages = trial_world(world)

    def resolve(seed: int) -> tuple[int, int]:
        setup = stages.prepare(seed, n_objects)
        return int(setup.seed), int(setup.target_object)

    return resolve


def plan_schedule(
    participants: int,
    modes: Sequence[str],
    trials_per_block: int,
    seed: int,
    *,
    world: str = World.PLANAR.value,
    practice_trials: int = 2,
    n_objects: int = 8,
    timeout_s: float = 20.0,
    sus_per_block: bool = False,
    resolve: Resolve | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Schedule:
    """The schedule of a study (the arguments are ``PlanConfig``'s). ``resolve(seed)`` fixes each
    scene's target (default ``setup_resolver``: each scene is set up once, about 1 s a planar
    scene); ``progress(done, total)`` is told after each scene."""
    if isinstance(modes, str) or not isinstance(modes, Sequence):
        raise InvalidTypeError(f"modes must be a sequence of mode names; got {modes!r:.80}")
    config = PlanConfig(
        participants, tuple(modes), trials_per_block, seed, world, practice_trials, n_objects, timeout_s,
        sus_per_block,
    )  # fmt: skip
    return plan_config(config, resolve=resolve, progress=progress)


def plan_config(
    config: PlanConfig,
    *,
    resolve: Resolve | None = None,
    progress: Callable[[int, int], None] | None = None,
    versions: Mapping[str, str | None] | None = None,
) -> Schedule:
    """The schedule of ``config`` (see ``plan_schedule``); ``versions`` default to this process's."""
    from mjassist.provenance import versions as current_versions

    if not isinstance(config, PlanConfig):
        raise InvalidTypeError(f"config must be a PlanConfig; got {type(config).__name__}")
    resolve = resolve if resolve is not None else setup_resolver(config.world, config.n_objects)
    k, n_modes, n_practice = config.trials_per_block, len(config.modes), config.practice_trials
    wanted = [("test", i, s) for i, s in enumerate(evaluation_seeds("test", k))]
    wanted += [("dev", j, PRACTICE_SEED_START + j) for j in range(n_modes * n_practice)]
    resolved: list[SceneSpec] = []
    for split, index, seed in wanted:
        scene_seed, target = resolve(seed)
        if scene_seed not in (TEST if split == "test" else DEV):
            raise InvalidArgumentError(f"resolve({seed}) gave seed {scene_seed} outside the {split} split")
        if isinstance(target, bool) or not isinstance(target, int | np.integer) or target < 0:
            raise InvalidArgumentError(
                f"resolve({seed}) gave target {target!r}; it must be an object id >= 0"
            )
        resolved.append(SceneSpec(index, split, int(scene_seed), int(target)))
        if progress is not None:
            progress(len(resolved), len(wanted))
    scenes, practice = tuple(resolved[:k]), tuple(resolved[k:])
    square = williams_square(n_modes)
    fixed: dict[str, Any] = {
        "world": config.world,
        "n_objects": config.n_objects,
        "timeout_s": config.timeout_s,
    }
    participants = []
    for p, pid in enumerate(participant_ids(config.participants)):
        row = p % len(square)
        blocks = []
        for b, mode_index in enumerate(square[row]):
            order = np.random.default_rng([config.seed, p, b]).permutation(k)
            specs = [practice[b * n_practice + j] for j in range(n_practice)] + [scenes[i] for i in order]
            label, mode = block_label(b), config.modes[mode_index]
            trials = tuple(
                TrialSpec(pid, b + 1, label, mode, t + 1, t < n_practice, **dataclasses.asdict(s), **fixed)
                for t, s in enumerate(specs)
            )
            blocks.append(Block(b + 1, label, mode, trials))
        participants.append(ParticipantSchedule(pid, row, tuple(blocks)))
    planned = dict(versions) if versions is not None else current_versions()
    return Schedule(config, scenes, practice, tuple(participants), planned)


def _int(name: str, value: object, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise InvalidArgumentError(f"{name} must be an integer in [{lo}, {hi}]; got {value!r:.40}")
