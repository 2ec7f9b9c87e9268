"""Benchmark grasp generation: the KDE method beside the antipodal baseline, on the same scenes.

Prints one JSON object: per scene and method the candidates kept (all distinct after duplicate
suppression), the fraction of graspable objects they cover (graspable: an exhaustive oracle on
the true outlines finds a verified grasp, see mjassist.scene.truth), the verified fraction of the top
10, the generation time without verification and the verification time per candidate; then
medians and means, and mj_step of the same scenes as the reference. Runs on one core.

    python tools/bench_grasps.py --seeds 20 --objects 10
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # "per scene on one core": before numpy loads its BLAS

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import mjassist as mja  # noqa: E402
from mjassist.grasping.antipodal import antipodal_grasps  # noqa: E402
from mjassist.grasping.contact_model import ContactModel  # noqa: E402
from mjassist.grasping.generate import generate_grasps  # noqa: E402
from mjassist.grasping.verify import verify_grasps  # noqa: E402
from mjassist.scene.physics import full_dynamics  # noqa: E402
from mjassist.scene.truth import graspable_objects  # noqa: E402


def step_ms(scene: mja.Scene) -> float:
    data = scene.new_data()
    with full_dynamics(scene.model):  # the reference: every body awake
        t0 = time.perf_counter()
        mujoco.mj_step(scene.model, data, nstep=500)
        return 1e3 * (time.perf_counter() - t0) / 500


def measure(scene: mja.Scene, grasps, graspable: frozenset[int]) -> dict[str, float]:
    t0 = time.perf_counter()
    verified = verify_grasps(scene, grasps.candidates)
    t_verify = time.perf_counter() - t0
    top = verified[:10]
    objects = {c.object_id for c in grasps} - {-1}
    return {
        "candidates": len(grasps),
        "objects_covered": len(objects & graspable),
        "coverage": len(objects & graspable) / len(graspable) if graspable else float("nan"),
        "top10_verified": float(np.mean([c.verification.ok for c in top])) if top else float("nan"),
        "generation_ms": 1e3 * grasps.generation_time_s,
        "verify_ms_per_candidate": 1e3 * t_verify / max(1, len(verified)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--objects", type=int, default=10)
    args = parser.parse_args()
    model = ContactModel.from_demo("pinch")
    rows: dict[str, list[dict[str, float]]] = {"kde": [], "antipodal": []}
    graspable_counts, steps = [], []
    for seed in range(args.seeds):
        scene = mja.Scene.generate(seed, args.objects)
        features = mja.scan(scene)
        graspable = graspable_objects(scene)
        graspable_counts.append(len(graspable))
        steps.append(step_ms(scene))
        rows["kde"].append(measure(scene, generate_grasps(scene, features, model, seed=seed), graspable))
        rows["antipodal"].append(measure(scene, antipodal_grasps(scene, features, seed=seed), graspable))
    summary = {}
    for method, per_scene in rows.items():
        keys = per_scene[0].keys()
        summary[method] = {
            **{f"median_{k}": float(np.nanmedian([r[k] for r in per_scene])) for k in keys},
            **{f"mean_{k}": float(np.nanmean([r[k] for r in per_scene])) for k in keys},
            "min_candidates": int(min(r["candidates"] for r in per_scene)),
            "pooled_coverage": sum(r["objects_covered"] for r in per_scene) / max(1, sum(graspable_counts)),
        }
    kde, anti = summary["kde"], summary["antipodal"]
    result = {
        "seeds": args.seeds,
        "objects": args.objects,
        "graspable_objects_per_scene": float(np.mean(graspable_counts)),
        "mj_step_ms_median": float(np.median(steps)),
        "summary": summary,
        "kde_vs_antipodal": {
            "top10_verified_points": 100.0 * (kde["mean_top10_verified"] - anti["mean_top10_verified"]),
            "generation_time_ratio": kde["median_generation_ms"] / anti["median_generation_ms"],
            "generation_in_mj_steps": kde["median_generation_ms"] / float(np.median(steps)),
        },
        "per_scene": rows,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
