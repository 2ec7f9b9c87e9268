"""Benchmark trials: a 10 s assisted trial without video, the default study with 2 workers, and
the video render rate, beside mj_step of the same scene.

Prints one JSON object.

    python tools/bench_trials.py [--skip-study]
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (mjassist would, too late here)

import argparse
import json
import shutil
import tempfile
import time

import mujoco
import numpy as np

from mjassist.experiment.operators import KeyInput, ScriptedOperator
from mjassist.experiment.setup import TrialSetup
from mjassist.experiment.study import StudyConfig, run_study
from mjassist.experiment.trial import run_trial
from mjassist.scene.physics import full_dynamics
from mjassist.viz.video import trial_frames


class Dawdler(ScriptedOperator):
    """Holds still for the first seconds, then drives: a trial of known length (~10 s)."""

    def act(self, obs):  # type: ignore[override]
        if obs.time_s < 7.0:
            self.velocity = np.zeros(2)
            return KeyInput()
        return super().act(obs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-study", action="store_true")
    args = parser.parse_args()
    setup = TrialSetup.prepare(2, 8)
    data = setup.scene.new_data()
    with full_dynamics(setup.scene.model):  # the reference: every body awake
        t0 = time.perf_counter()
        mujoco.mj_step(setup.scene.model, data, nstep=2000)
        step_ms = 1e3 * (time.perf_counter() - t0) / 2000
    times, sims = [], []
    for _ in range(5):
        op = Dawdler(continuous=True)
        t0 = time.perf_counter()
        log = run_trial(setup, "bayes", op)
        times.append(time.perf_counter() - t0)
        sims.append(float(log.time_s[-1]))
    result: dict[str, object] = {
        "mj_step_ms": step_ms,
        "trial_sim_s": float(np.median(sims)),
        "trial_wall_s": float(np.median(times)),
        "trial_wall_per_10_sim_s": float(np.median(times)) * 10.0 / float(np.median(sims)),
        "trial_real_time_factor": float(np.median(sims)) / float(np.median(times)),
    }
    n = 60
    t0 = time.perf_counter()
    for i, _ in enumerate(trial_frames(log, width=640, height=480)):
        if i + 1 >= n:
            break
    result["video_fps_640x480"] = n / (time.perf_counter() - t0)
    if not args.skip_study:
        out = tempfile.mkdtemp()
        try:
            t0 = time.perf_counter()
            run_study(StudyConfig(), out, workers=2, progress=False)
            result["default_study_s_2_workers"] = time.perf_counter() - t0
        finally:
            shutil.rmtree(out)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
