"""Benchmark the spatial world's scene generation, depth sensing and 3D features beside mj_step.

Prints one JSON object: medians in milliseconds over the seeds, and each stage's cost in
mj_steps of the same settled scene (the reference measured in the same run). ``features_2000_ms``
scales the feature fit to 2000 features (its cost is linear in the number of features), the
issue's goal being at most 500 ms; ``ray_cast_per_camera_ms`` is ``mj_multiRay`` over the same
pixels as one camera's depth image, the way to sense without a GL context.

    MUJOCO_GL=egl python tools/bench_spatial.py --seeds 10 --objects 8
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

from mjassist.perception.depth import DEPTH_CAMERAS, depth_renderer, pixel_rays, render_depth
from mjassist.perception.sense import spatial_point_cloud
from mjassist.perception.surface3d import estimate_spatial_features
from mjassist.scene.objects import OBJECT_GROUP
from mjassist.scene.spatial_scene import SpatialScene

WIDTH, HEIGHT = 320, 240


def median_ms(repeats: int, fn, *args, **kwargs) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args, **kwargs)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def ray_cast(model: mujoco.MjModel, data: mujoco.MjData, camera: str) -> None:
    origins, directions, _ = pixel_rays(model, data, camera, WIDTH, HEIGHT)
    n = len(directions)
    geomgroup = np.zeros(6, np.uint8)
    geomgroup[[OBJECT_GROUP, 1]] = 1
    geom, dist = np.full(n, -1, np.int32), np.full(n, -1.0)
    vec = directions.ravel()
    mujoco.mj_multiRay(model, data, origins[0], vec, geomgroup, 1, -1, geom, dist, None, n, 5.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--objects", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    rows: dict[str, list[float]] = {
        k: [] for k in ("generate", "step", "render", "ray", "cloud", "features", "n_features", "n_points")
    }
    for seed in range(args.seeds):
        t0 = time.perf_counter()
        scene = SpatialScene.generate(seed, args.objects)
        rows["generate"].append(1e3 * (time.perf_counter() - t0))
        data = scene.new_data()
        rows["step"].append(median_ms(args.repeats, mujoco.mj_step, scene.model, data, nstep=100) / 100)
        data = scene.new_data()
        with depth_renderer(scene.model, WIDTH, HEIGHT) as renderer:
            per_camera = [median_ms(args.repeats, render_depth, renderer, data, c) for c in DEPTH_CAMERAS]
            rows["render"].append(float(np.median(per_camera)))
            rows["cloud"].append(median_ms(args.repeats, spatial_point_cloud, scene, data, renderer=renderer))
            cloud = spatial_point_cloud(scene, data, renderer=renderer)
        rows["ray"].append(median_ms(args.repeats, ray_cast, scene.model, data, DEPTH_CAMERAS[0]))
        rows["features"].append(median_ms(args.repeats, estimate_spatial_features, cloud))
        rows["n_features"].append(len(estimate_spatial_features(cloud)))
        rows["n_points"].append(len(cloud))
    med = {k: float(np.median(v)) for k, v in rows.items()}
    step = med["step"]
    per_feature = np.median(np.array(rows["features"]) / np.array(rows["n_features"]))
    result = {
        "seeds": args.seeds,
        "objects": args.objects,
        "image": f"{WIDTH}x{HEIGHT}",
        "cameras": len(DEPTH_CAMERAS),
        "mj_step_ms": step,
        "generate_ms": med["generate"],
        "generate_ms_max": float(np.max(rows["generate"])),
        "depth_render_per_camera_ms": med["render"],
        "ray_cast_per_camera_ms": med["ray"],
        "point_cloud_ms": med["cloud"],
        "points": int(med["n_points"]),
        "features_ms": med["features"],
        "features": int(med["n_features"]),
        "features_2000_ms": float(2000 * per_feature),
        "generate_in_steps": med["generate"] / step,
        "depth_render_per_camera_in_steps": med["render"] / step,
        "render_vs_ray_cast": med["render"] / med["ray"],
        "point_cloud_in_steps": med["cloud"] / step,
        "features_in_steps": med["features"] / step,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
