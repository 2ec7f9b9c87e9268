"""Benchmark spatial grasp generation: the KDE method beside the 3D antipodal baseline.

On the same development scenes (seeds 0..N-1, 10 objects by default) prints one JSON object: per
scene and method the candidates kept (all distinct after near-duplicate suppression), the
fraction of graspable objects they cover (graspable: an exhaustive oracle on the true meshes
finds a grasp that holds in physics, ``mjassist.scene.spatial_truth``), whether the first choice
holds in physics (top-1) and the verified fraction of the top 10, the generation time (sensing
excluded) and the verification time per candidate; then medians, means and pooled figures, and
mj_step of the same scenes as the reference. Scenes run in ``--workers`` forked processes, each
single-threaded ("per scene on one core").

    MUJOCO_GL=egl python tools/bench_spatial_grasps.py --seeds 20 --objects 10 --workers 2
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy loads its BLAS

import argparse  # noqa: E402
import json  # noqa: E402
import multiprocessing  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mjassist.grasping.spatial_antipodal import SpatialGraspSet, spatial_antipodal_grasps  # noqa: E402
from mjassist.grasping.spatial_contact_model import SpatialContactModel  # noqa: E402
from mjassist.grasping.spatial_generate import (  # noqa: E402
    DEFAULT_UNIFORM_FRACTION,
    generate_spatial_grasps,
)
from mjassist.grasping.spatial_verify import verify_spatial_grasps  # noqa: E402
from mjassist.perception.sense import spatial_point_cloud  # noqa: E402
from mjassist.perception.surface3d import estimate_spatial_features  # noqa: E402
from mjassist.scene.spatial_scene import SpatialScene  # noqa: E402
from mjassist.scene.spatial_truth import graspable_objects  # noqa: E402

TOP = 10


def measure(scene: SpatialScene, grasps: SpatialGraspSet, graspable: frozenset[int]) -> dict[str, float]:
    t0 = time.perf_counter()
    top = verify_spatial_grasps(scene, list(grasps.candidates[:TOP]))
    t_verify = time.perf_counter() - t0
    objects = {c.object_id for c in grasps} - {-1}
    ok = [bool(c.verification and c.verification.ok) for c in top]
    return {
        "candidates": len(grasps),
        "objects_covered": len(objects & graspable),
        "coverage": len(objects & graspable) / len(graspable) if graspable else float("nan"),
        "top1_verified": float(ok[0]) if ok else float("nan"),
        "top10_verified": float(np.mean(ok)) if ok else float("nan"),
        "generation_s": grasps.generation_time_s,
        "verify_s_per_candidate": t_verify / max(1, len(top)),
    }


def one_scene(job: tuple[int, int]) -> dict[str, object]:
    seed, n_objects, uniform_fraction = job
    scene = SpatialScene.generate(seed, n_objects)
    data = scene.new_data()
    t0 = time.perf_counter()
    mujoco.mj_step(scene.model, data, nstep=500)
    step_ms = 1e3 * (time.perf_counter() - t0) / 500
    cloud = spatial_point_cloud(scene)
    features = estimate_spatial_features(cloud)
    graspable = graspable_objects(scene)
    model = SpatialContactModel.from_demo("pinch")
    kde = generate_spatial_grasps(scene, features, model, cloud, seed=seed, uniform_fraction=uniform_fraction)
    anti = spatial_antipodal_grasps(scene, features, cloud, seed=seed)
    return {
        "seed": seed,
        "graspable": len(graspable),
        "mj_step_ms": step_ms,
        "kde": measure(scene, kde, graspable),
        "antipodal": measure(scene, anti, graspable),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--objects", type=int, default=10)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument(
        "--uniform-fraction",
        type=float,
        default=DEFAULT_UNIFORM_FRACTION,
        help=f"of the KDE's draws from its kernels chosen uniformly (default {DEFAULT_UNIFORM_FRACTION})",
    )
    args = parser.parse_args()
    jobs = [(seed, args.objects, args.uniform_fraction) for seed in range(args.seeds)]
    if args.workers > 1:
        with multiprocessing.get_context("fork").Pool(args.workers) as pool:
            scenes = pool.map(one_scene, jobs)
    else:
        scenes = [one_scene(j) for j in jobs]
    graspable = [int(s["graspable"]) for s in scenes]  # type: ignore[call-overload]
    summary = {}
    for method in ("kde", "antipodal"):
        rows = [s[method] for s in scenes]
        keys = rows[0].keys()  # type: ignore[attr-defined]
        summary[method] = {
            **{f"median_{k}": float(np.nanmedian([r[k] for r in rows])) for k in keys},  # type: ignore[index]
            **{f"mean_{k}": float(np.nanmean([r[k] for r in rows])) for k in keys},  # type: ignore[index]
            "min_candidates": int(min(r["candidates"] for r in rows)),  # type: ignore[index]
            "pooled_coverage": sum(r["objects_covered"] for r in rows) / max(1, sum(graspable)),  # type: ignore[index]
        }
    print(
        json.dumps(
            {
                "seeds": f"development 0-{args.seeds - 1}",
                "objects": args.objects,
                "workers": args.workers,
                "uniform_fraction": args.uniform_fraction,
                "graspable_objects_per_scene": float(np.mean(graspable)),
                "mj_step_ms_median": float(np.median([s["mj_step_ms"] for s in scenes])),  # type: ignore[misc]
                "summary": summary,
                "per_scene": scenes,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
