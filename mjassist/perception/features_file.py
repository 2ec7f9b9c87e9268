"""Surface features of either world saved as ``features.npz`` and read back.

The file holds, per feature: ``points`` (n, d) world m, ``normals`` (n, d) unit outward,
``curvatures`` (n, c) 1/m, ``frames`` (n, f) feature poses, ``camera_ids`` (n,) which sensor saw
it, ``object_ids`` (n,) ground truth (-1 none; for evaluation only), and the ``world`` tag:
planar d = 2, c = 1 (the paper's r), f = 3 (x, z, theta with the frame's first axis along the
normal); spatial d = 3, c = 2 (k1 >= k2), f = 7 (x, y, z, qw, qx, qy, qz with frame z along the
normal and x along k1), plus ``k1_directions`` (n, 3) and ``umbilic`` (n,) (0/1: frame x is
undefined where k1 ~ k2).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjassist.datafile import load_npz, save_npz
from mjassist.errors import DataFileError
from mjassist.perception.features import SurfaceFeatures
from mjassist.perception.surface3d import SpatialFeatures

FEATURES_FORMAT = "mjassist.surface_features"
FEATURES_VERSION = 1
_DIMS = {"planar": (2, 1, 3), "spatial": (3, 2, 7)}


def save_features(path: str | Path, features: SurfaceFeatures | SpatialFeatures) -> Path:
    """Write ``features`` (planar or spatial) to ``path`` (.npz), atomically."""
    if isinstance(features, SpatialFeatures):
        arrays: dict[str, object] = {
            "world": "spatial",
            "points": features.points,
            "normals": features.normals,
            "curvatures": features.curvatures,
            "frames": features.frames,
            "k1_directions": features.k1_directions,
            "umbilic": features.umbilic.astype(np.int8),
            "camera_ids": features.camera_id,
            "object_ids": features.object_id,
        }
    else:
        arrays = {
            "world": "planar",
            "points": features.points,
            "normals": features.normals,
            "curvatures": features.curvature[:, None],
            "frames": features.poses,
            "camera_ids": features.viewpoint,
            "object_ids": features.object_id,
        }
    return save_npz(path, FEATURES_FORMAT, FEATURES_VERSION, arrays)  # type: ignore[arg-type]


def load_features(path: str | Path) -> SurfaceFeatures | SpatialFeatures:
    """Read a ``features.npz``; DataFileError naming the file and the problem if it is not one."""
    head = load_npz(path, FEATURES_FORMAT, FEATURES_VERSION, {"world": ()}, text=("world",))
    world = str(head["world"])
    if world not in _DIMS:
        raise DataFileError(f"{path}: unknown world {world!r}; expected one of {sorted(_DIMS)}")
    d, c, f = _DIMS[world]
    shapes: dict[str, tuple[int | None, ...]] = {
        "points": (None, d),
        "normals": (None, d),
        "curvatures": (None, c),
        "frames": (None, f),
        "camera_ids": (None,),
        "object_ids": (None,),
    }
    if world == "spatial":
        shapes |= {"k1_directions": (None, 3), "umbilic": (None,)}
    a = load_npz(path, FEATURES_FORMAT, FEATURES_VERSION, shapes | {"world": ()}, text=("world",))
    n = len(a["points"])
    if any(len(a[k]) != n for k in shapes):
        raise DataFileError(f"{path}: the arrays hold different numbers of features")
    ids = {k: a[k].astype(np.int64) for k in ("camera_ids", "object_ids")}
    try:
        if world == "spatial":
            return SpatialFeatures(
                points=a["points"],
                normals=a["normals"],
                curvatures=a["curvatures"],
                k1_directions=a["k1_directions"],
                frames=a["frames"],
                umbilic=a["umbilic"] != 0,
                camera_id=ids["camera_ids"],
                object_id=ids["object_ids"],
            )
        return SurfaceFeatures(
            a["points"], a["frames"][:, 2], a["curvatures"][:, 0], ids["camera_ids"], ids["object_ids"]
        )
    except ValueError as err:  # the dataclasses' own checks
        raise DataFileError(f"{path}: {err}") from err
