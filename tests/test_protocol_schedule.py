"""The session plan: a balanced Latin square of mode orders, the same held-out scenes in every
block, practice on development scenes, and a schedule file that refuses to be edited."""

from __future__ import annotations

import itertools
import json
from collections import Counter
from pathlib import Path

import pytest

from mjassist.errors import InvalidArgumentError, InvalidTypeError, StudyFileError
from mjassist.experiment.seeds import DEV, TEST, evaluation_seeds
from mjassist.protocol.latin import block_label, participant_ids, williams_square
from mjassist.protocol.schedule import (
    PRACTICE_SEED_START,
    PlanConfig,
    Schedule,
    plan_schedule,
    setup_resolver,
)


def fake_resolve(seed: int) -> tuple[int, int]:
    """Held-out scenes are never built in tests: each scene's target is fixed by its seed."""
    return seed, seed % 5


def plan(
    participants: int = 6, modes: tuple[str, ...] = ("manual", "bayes", "greedy"), k: int = 4, **kw
) -> Schedule:
    return plan_schedule(participants, modes, k, 3, resolve=fake_resolve, **kw)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_the_williams_square_is_latin_and_balanced_for_carryover(n: int) -> None:
    rows = williams_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    repeats = len(rows) // n
    for row in rows:
        assert sorted(row) == list(range(n))
    for position in range(n):  # every condition in every position equally often
        assert Counter(row[position] for row in rows) == {c: repeats for c in range(n)}
    pairs = Counter((a, b) for row in rows for a, b in itertools.pairwise(row))
    assert pairs == {(a, b): repeats for a in range(n) for b in range(n) if a != b}


def test_ids_and_labels() -> None:
    assert participant_ids(3) == ["P01", "P02", "P03"]
    assert participant_ids(120)[-1] == "P120" and participant_ids(120)[0] == "P001"
    assert [block_label(i) for i in range(4)] == ["A", "B", "C", "D"]
    with pytest.raises(InvalidArgumentError, match="number of conditions"):
        williams_square(0)


def test_participants_follow_the_square_row_by_row() -> None:
    s = plan(participants=8)
    rows = williams_square(3)
    modes = s.config.modes
    for p, part in enumerate(s.participants):
        assert part.latin_row == p % 6
        assert part.order == tuple(modes[i] for i in rows[p % 6])
        assert [b.label for b in part.blocks] == ["A", "B", "C"]
    assert s.config.latin_rows == 6 and not s.config.balanced
    assert plan(participants=12).config.balanced
    assert plan(participants=4, modes=("manual", "bayes")).config.latin_rows == 2


def test_every_mode_sees_the_same_held_out_scenes_with_fixed_targets() -> None:
    s = plan(participants=6, k=5)
    assert [sc.seed for sc in s.scenes] == evaluation_seeds("test", 5)  # evaluate's scenes 0..4
    scenes_by_mode: dict[str, set[tuple[str, int, int]]] = {}
    orders = set()
    for part in s.participants:
        for block in part.blocks:
            measured = [t for t in block.trials if not t.practice]
            assert sorted(t.scene for t in measured) == list(range(5))  # each scene once a block
            assert all(t.seed in TEST and t.split == "test" and t.mode == block.mode for t in measured)
            assert all(t.target_object == t.seed % 5 for t in measured)  # the plan's target
            scenes_by_mode.setdefault(block.mode, set()).update(
                (p.id, t.scene, t.seed) for p in [part] for t in measured
            )
            orders.add(tuple(t.scene for t in measured))
    # Paired by scene: every mode has exactly the same (participant, scene, seed) triples.
    assert len({frozenset(v) for v in scenes_by_mode.values()}) == 1
    assert len(orders) > 1  # the order is shuffled per participant and block


def test_practice_comes_first_on_development_scenes() -> None:
    s = plan(participants=2, k=3, practice_trials=2)
    assert [sc.seed for sc in s.practice_scenes] == [PRACTICE_SEED_START + j for j in range(6)]
    for part in s.participants:
        for i, block in enumerate(part.blocks):
            assert [t.practice for t in block.trials] == [True, True, False, False, False]
            assert [t.trial for t in block.trials] == [1, 2, 3, 4, 5]
            practice = [t for t in block.trials if t.practice]
            assert all(t.seed in DEV and t.split == "dev" for t in practice)
            assert [t.scene for t in practice] == [2 * i, 2 * i + 1]  # by block position
    assert not any(t.practice for t in plan(practice_trials=0).participants[0].trials)


def test_the_plan_is_deterministic_in_its_seed() -> None:
    assert plan().sha256 == plan().sha256
    other = plan_schedule(6, ("manual", "bayes", "greedy"), 4, 4, resolve=fake_resolve)
    assert other.sha256 != plan().sha256


def test_the_schedule_file_round_trips_and_refuses_edits(tmp_path: Path) -> None:
    s = plan()
    path = s.save(tmp_path / "schedule.json")
    back = Schedule.load(path)
    assert back == s and back.sha256 == s.sha256
    record = json.loads(path.read_text())
    record["participants"][1]["blocks"][0]["mode"] = "greedy"  # a hand edit
    path.write_text(json.dumps(record))
    with pytest.raises(StudyFileError, match="was edited") as err:
        Schedule.load(path)
    assert "\n" not in str(err.value)
    record = json.loads(s.save(path).read_text())
    record["sha256"] = "0" * 64
    path.write_text(json.dumps(record))
    with pytest.raises(StudyFileError, match="sha256"):
        Schedule.load(path)
    path.write_text(path.read_text()[:50])
    with pytest.raises(StudyFileError, match="not a valid session schedule"):
        Schedule.load(path)
    with pytest.raises(StudyFileError, match="does not exist"):
        Schedule.load(tmp_path / "missing.json")


def test_participant_ids_are_checked_against_the_schedule() -> None:
    s = plan(participants=3)
    assert s.participant("P02").id == "P02"
    with pytest.raises(InvalidArgumentError, match=r"unknown participant 'P04'; the schedule has P01..P03"):
        s.participant("P04")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"participants": 0}, "participants must be an integer in"),
        ({"modes": ("manual",)}, "modes must be 2 or more distinct"),
        ({"modes": ("manual", "manual")}, "modes must be 2 or more distinct"),
        ({"modes": ("manual", "fast")}, "modes must be 2 or more distinct"),
        ({"trials_per_block": 0}, "trials_per_block must be"),
        ({"seed": -1}, "seed must be"),
        ({"practice_trials": 21}, "practice_trials must be"),
        ({"timeout_s": float("nan")}, "timeout_s must be in"),
        ({"world": "moon"}, "unknown world"),
        ({"n_objects": 99}, "n_objects must be"),
    ],
)
def test_bad_designs_are_refused_in_one_line(kwargs: dict, match: str) -> None:
    base = {"participants": 2, "modes": ("manual", "bayes"), "trials_per_block": 2, "seed": 0}
    with pytest.raises(InvalidArgumentError, match=match) as err:
        PlanConfig(**{**base, **kwargs})
    assert "\n" not in str(err.value)
    with pytest.raises(InvalidTypeError, match="modes must be a sequence"):
        plan_schedule(2, "manual", 2, 0, resolve=fake_resolve)


def test_a_resolver_must_stay_in_the_split() -> None:
    with pytest.raises(InvalidArgumentError, match="outside the test split"):
        plan_schedule(2, ("manual", "bayes"), 2, 0, resolve=lambda seed: (seed - TEST.start, 0))
    with pytest.raises(InvalidArgumentError, match="must be an object id"):
        plan_schedule(2, ("manual", "bayes"), 2, 0, resolve=lambda seed: (seed, -1))


def test_the_setup_resolver_fixes_the_target_evaluate_would_use() -> None:
    from mjassist.experiment.setup import TrialSetup

    seed = PRACTICE_SEED_START + 1  # a development scene (practice)
    setup = TrialSetup.prepare(seed, 4)
    assert setup_resolver("planar", 4)(seed) == (setup.seed, setup.target_object)
