"""Benchmark scene generation, scanning and features beside mj_step of the same scene.

Prints one JSON object: medians in milliseconds and each stage's cost in mj_steps of the
settled scene (the reference measured in the same run).

    python tools/bench_scene.py --seeds 20 --objects 8
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

import mjassist as mja
from mjassist.scene.physics import full_dynamics


def median_ms(repeats: int, fn, *args, **kwargs) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args, **kwargs)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--objects", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()

    generate, step, asleep, ray, features, n_feat = [], [], [], [], [], []
    for seed in range(args.seeds):
        t0 = time.perf_counter()
        scene = mja.Scene.generate(seed, args.objects)
        generate.append(1e3 * (time.perf_counter() - t0))
        data = scene.new_data()
        with full_dynamics(scene.model):  # the reference: every body awake
            step.append(median_ms(args.repeats, mujoco.mj_step, scene.model, data, nstep=100) / 100)
        asleep.append(median_ms(args.repeats, mujoco.mj_step, scene.model, scene.new_data(), nstep=100) / 100)
        ray.append(median_ms(args.repeats, mja.range_scan, scene, data))
        points = mja.range_scan(scene, data)
        features.append(median_ms(args.repeats, mja.estimate_features, points))
        n_feat.append(len(mja.estimate_features(points)))
    result = {
        "seeds": args.seeds,
        "objects": args.objects,
        "mj_step_ms": float(np.median(step)),
        "mj_step_asleep_ms": float(np.median(asleep)),
        "generate_ms": float(np.median(generate)),
        "generate_ms_max": float(np.max(generate)),
        "range_scan_ms": float(np.median(ray)),
        "estimate_features_ms": float(np.median(features)),
        "features": int(np.median(n_feat)),
        "generate_in_steps": float(np.median(generate) / np.median(step)),
        "scan_plus_features_in_steps": float((np.median(ray) + np.median(features)) / np.median(step)),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
