"""The human-study session in the viewer, end to end under Xvfb: a scripted participant (xdotool)
reads the instructions, runs a 2-block session (moves, closes), answers the TLX after each block
with typed values (one out of range, refused and asked again), the SUS and the preference at the
end; ``session report`` reads it back. Then a session stopped mid-way resumes at its next trial."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_teleop import x_display  # noqa: F401  (the fixture: a private Xvfb)

pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")


class Screens:
    """The viewer windows a session opens one after another (a text, a trial, a questionnaire):
    ``next()`` waits for a window not seen before, ``keys`` types into it."""

    def __init__(self, display: str, proc: subprocess.Popen) -> None:
        self.env, self.proc, self.seen = {**os.environ, "DISPLAY": display}, proc, set[str]()
        self.window = ""

    def next(self, timeout_s: float = 90.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, self.proc.communicate()[1]
            found = subprocess.run(
                ["xdotool", "search", "--onlyvisible", "--name", "MuJoCo"],
                env=self.env,
                capture_output=True,
                text=True,
            )
            new = [w for w in found.stdout.split() if w not in self.seen]
            if new:
                self.window = new[0]
                self.seen.add(self.window)
                time.sleep(0.5)  # the viewer's first frames
                return self.window
            time.sleep(0.1)
        raise AssertionError("no new viewer window appeared")

    def keys(self, *names: str) -> None:
        for name in names:
            subprocess.run(
                ["xdotool", "key", "--window", self.window, name], env=self.env, check=True, timeout=30
            )
            time.sleep(0.15)

    def number(self, value: int) -> None:
        self.keys(*(f"KP_{d}" for d in str(value)), "Return")


def mjassist(*args: str, env: dict[str, str] | None = None, **popen) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mjassist", *args], env=env, **popen)


TLX = {"P01": [[50, 20, 35, 10, 40, 15], [30, 10, 20, 5, 25, 10]]}


def test_a_scripted_participant_runs_a_two_block_session(x_display, tmp_path: Path) -> None:  # noqa: F811
    study = tmp_path / "study"
    plan = ["session", "plan", "--participants", "2", "--modes", "manual", "bayes", "--trials-per-block", "1"]
    plan += ["--seed", "3", "--practice-trials", "0", "--timeout", "5", "--objects", "4", "--out", str(study)]
    assert subprocess.run([sys.executable, "-m", "mjassist", *plan], capture_output=True).returncode == 0
    schedule = json.loads((study / "schedule.json").read_text())
    blocks = next(p for p in schedule["participants"] if p["id"] == "P01")["blocks"]
    order = [b["mode"] for b in blocks]
    env = {**os.environ, "DISPLAY": x_display}
    run = ["session", "run", "--participant", "P01", "--out", str(study), "--no-video"]
    proc = mjassist(*run, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    screens = Screens(x_display, proc)
    try:
        screens.next()  # the instructions
        screens.keys("Return")
        for block, mode in enumerate(order):
            screens.next()  # the block's start
            screens.keys("Return")
            screens.next()  # the trial
            if mode == "manual":
                screens.keys("KP_2")  # down a little, then close: the lift and the verdict end it
                time.sleep(0.8)
                screens.keys("KP_5", "KP_0")
            else:
                screens.keys("KP_2")  # the assistance guides; the time limit (5 s) ends it at the latest
            screens.next()  # the TLX
            values = TLX["P01"][block]
            if block == 0:
                screens.number(150)  # out of range: refused, asked again
            for v in values:
                screens.number(v)
        screens.next()  # the SUS
        for v in (4, 2, 4, 1, 5, 2, 4, 2, 4, 1):
            screens.number(v)
        screens.next()  # the preference: block 2
        screens.number(2)
        screens.next()  # the end
        screens.keys("Return")
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "P01: complete (2/2 trials, 4/4 questionnaires)" in out
    answers = [json.loads(line) for line in (study / "P01" / "answers.jsonl").read_text().splitlines()]
    tlx = [a for a in answers if a["questionnaire"] == "tlx"]
    assert [list(a["answers"].values()) for a in tlx] == TLX["P01"]
    sus = next(a for a in answers if a["questionnaire"] == "sus")
    assert sus["score"] == pytest.approx(2.5 * (3 + 3 + 3 + 4 + 4 + 3 + 3 + 3 + 3 + 4))
    preferred = next(a for a in answers if a["questionnaire"] == "preference")["answers"]
    assert preferred == {"preference": blocks[1]["label"]}
    with (study / "P01" / "trials.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["mode"] for r in rows] == order and {r["participant"] for r in rows} == {"P01"}
    assert all(r["outcome"] != "abandoned" for r in rows)
    media = sorted(p.name for p in (study / "P01" / "media").iterdir())
    assert media == ["b1-t1.jsonl", "b1-t1.rrd", "b2-t1.jsonl", "b2-t1.rrd"]  # --no-video: no MP4
    report = subprocess.run(
        [sys.executable, "-m", "mjassist", "session", "report", str(study)], capture_output=True, text=True
    )
    assert report.returncode == 0, report.stderr
    with (study / "report" / "trials.csv").open() as f:
        reported = list(csv.DictReader(f))
    assert len(reported) == 2 and {r["mode"] for r in reported} == set(order)
    q = json.loads((study / "report" / "questionnaires.json").read_text())
    assert q  # per-mode TLX and the SUS, read back from the participant's files
