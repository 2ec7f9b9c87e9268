"""Ground-truth surfaces, for evaluation only: features sampled on the objects' true outlines.

Nothing the system decides may read these; tests and benchmarks use them as an oracle (for
example, which objects any grasp could reach at all, given perfect sensing).
"""

from __future__ import annotations

import numpy as np

from mjassist.perception.features import SurfaceFeatures
from mjassist.scene.objects import ShapeKind
from mjassist.scene.scene import Scene

ORACLE_SAMPLES = 8000
ORACLE_CANDIDATES = 60
ORACLE_CHECKS = 4000


def outline_features(scene: Scene, *, spacing_m: float = 0.001) -> SurfaceFeatures:
    """Features every ``spacing_m`` along every object's outline: outward normals, curvature
    1/radius on discs and 0 elsewhere, ``viewpoint`` -1, ``object_id`` the object."""
    points, theta, curvature, object_id = [], [], [], []
    for obj in scene.objects:
        a = obj.outline_world()
        b = np.roll(a, -1, axis=0)
        for p, q in zip(a, b, strict=True):
            length = float(np.linalg.norm(q - p))
            n = max(1, int(length / spacing_m))
            t = (np.arange(n) + 0.5)[:, None] / n
            e = (q - p) / length
            points.append(p + t * (q - p))
            theta.append(np.full(n, np.arctan2(-e[0], e[1])))  # CCW outline: outward = e turned -90 deg
            r = 1.0 / float(obj.size[0]) if obj.shape is ShapeKind.DISC else 0.0
            curvature.append(np.full(n, r))
            object_id.append(np.full(n, obj.id, np.int64))
    pts = np.concatenate(points)
    return SurfaceFeatures(
        pts,
        np.concatenate(theta),
        np.concatenate(curvature),
        np.full(len(pts), -1, np.int64),
        np.concatenate(object_id),
    )


def graspable_objects(scene: Scene, *, seed: int = 0) -> frozenset[int]:
    """Objects that some grasp can take, as far as an exhaustive oracle finds: the antipodal
    sampler on ``outline_features`` (perfect sensing, every face), many samples, a large
    collision-check budget, every candidate verified in physics. The denominator of the grasp
    coverage figures: an object wedged between neighbours or too wide for the fingers is not
    graspable by any method here."""
    from mjassist.grasping.antipodal import antipodal_grasps

    grasps = antipodal_grasps(
        scene,
        outline_features(scene),
        seed=seed,
        n_samples=ORACLE_SAMPLES,
        max_candidates=ORACLE_CANDIDATES,
        max_checks=ORACLE_CHECKS,
        verify=True,
    )
    return frozenset(c.verification.object_id for c in grasps if c.verification and c.verification.ok)
