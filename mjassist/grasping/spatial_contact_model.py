"""The spatial contact model (Kopicki et al.'s, in SE(3)): per finger pad, the demonstrated object's
surface features near that pad and where the pad was relative to each.

For pad L_i with pose l (its contact-face centre, see ``SpatialDemonstration.pad_poses``) every
3D feature v_j of the demonstrated object within ``cutoff_m`` of the pad's box contributes a
contact with weight w_j proportional to exp(-lambda d_j^2) (d_j the feature point's distance to
the pad box, 0 inside it), the pad pose in the feature's frame z_j = v_j^-1 o l, and the
feature's principal curvatures (k1, k2). lambda defaults to 1 / cutoff_m^2: Kopicki et al. note
it only matters near that scale, where a contact at the cut-off weighs e^-1 of one under the pad.

A feature frame (z the outward normal, x the k1 direction) is defined only up to a turn of pi
about the normal (x and -x are one principal direction), and not at all about the normal where
k1 ~= k2 (``umbilic``: flat faces and spheres, x is a canonical tangent). So each feature is
stored as several frames turned about its normal, its weight shared evenly among them:

- a feature with a k1 direction: two frames, v and v turned by pi, half the weight each;
- an umbilic feature: ``umbilic_turns`` frames (K, even, default 24) turned by 2 pi k / K,
  weight / K each; an even K contains the pi turn, so the spread is symmetric under it too.

Composing any stored frame with its z_j gives back the demonstrated pad pose, so a query that
picks a scene feature and composes l = v o z (the next stage) proposes the pad at every turn
about the normal the demonstration does not rule out. The demonstrations are recorded with the
spatial gripper named in the demonstration; its pad size is the one distances are measured to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mjassist.arrays import FloatArray, IntArray
from mjassist.checks import brief as _brief
from mjassist.checks import real as _real
from mjassist.datafile import data_path, load_npz, save_npz
from mjassist.errors import DataFileError, InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se3
from mjassist.grasping.kde import MAX_ABS_CURVATURE_PER_M
from mjassist.grasping.spatial_demo import SpatialDemonstration, finite_poses, load_spatial_demo
from mjassist.perception.sense import sense_spatial
from mjassist.perception.surface3d import SpatialFeatures

SPATIAL_MODEL_KIND = "mjassist-spatial-contact-model"
SPATIAL_MODEL_VERSION = 1
PADS = ("left", "right")
PAD_SIDES = (-1.0, 1.0)  # each pad's box lies on this side of its face along the TCP's x
DEFAULT_CUTOFF_M = 0.01  # Kopicki et al.'s reference implementation
CUTOFF_RANGE_M = (0.002, 0.05)
# 15 degrees apart: with the 0.14 rad rotation bandwidth the turned kernels merge into a ring
# about the normal (at 8, 45 degrees apart, they stay eight separate peaks).
DEFAULT_UMBILIC_TURNS = 24
UMBILIC_TURNS_RANGE = (2, 64)
MIN_CONTACTS = 3  # sensed features per pad, before the frames are copied
DEMO_OBJECT_ID = 0  # the demonstration's scene holds its box alone
# Stored frames and offsets are computed from one another: they agree to rounding.
_CONSISTENCY_TOL = 1e-9


def turn_about_normal(frames: FloatArray, angles_rad: FloatArray) -> FloatArray:
    """(n, 7) feature ``frames`` (n, 7) turned by ``angles_rad`` (n,) about their own z (the
    normal): the position and the normal stay, x and y turn."""
    half = 0.5 * np.asarray(angles_rad, float)
    turn = np.zeros((len(half), 7))
    turn[:, 3], turn[:, 6] = np.cos(half), np.sin(half)
    return se3.compose(frames, turn)


def pad_box_distance_m(
    points: FloatArray, pad_pose: FloatArray, half_size_m: FloatArray, side: float
) -> FloatArray:
    """(n,) distance (m) of world ``points`` (n, 3) to the pad box of half sizes ``half_size_m``
    (3,) whose contact face is at ``pad_pose`` (7,), the box on ``side`` (-1 or +1) of the face
    along the pad's x; 0 inside the box."""
    centre = se3.compose(pad_pose, np.array([side * half_size_m[0], 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
    local = se3.transform_points(se3.inverse(centre), points)
    return np.asarray(np.linalg.norm(np.maximum(np.abs(local) - half_size_m, 0.0), axis=-1))


@dataclass(frozen=True)
class SpatialLinkContacts:
    """One pad's contacts, each a (turned) feature frame and the pad relative to it.

    ``pad_in_feature`` (n, 7) z_j = v_j^-1 o l, the pad's contact-face pose in the frame v_j;
    ``curvature`` (n, 2) the feature's (k1, k2), 1/m, k1 >= k2; ``weights`` (n,) >= 0, summing
    to 1; ``distance_m`` (n,) d_j, the feature point's distance to the pad box. ``feature_frames``
    (n, 7) the frames v_j in the demonstration's world; ``feature_index`` (n,) which sensed
    feature of the demonstrated object each came from (its copies share it); ``turn_rad`` (n,)
    in [0, 2 pi) the turn about the normal from the sensed frame to v_j.
    """

    pad_in_feature: FloatArray
    curvature: FloatArray
    weights: FloatArray
    distance_m: FloatArray
    feature_frames: FloatArray
    feature_index: IntArray
    turn_rad: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "pad_in_feature", finite_poses("pad_in_feature", self.pad_in_feature, (None, 7))
        )
        n = len(self.pad_in_feature)
        object.__setattr__(
            self, "feature_frames", finite_poses("feature_frames", self.feature_frames, (n, 7))
        )
        for name, shape in (
            ("curvature", (n, 2)),
            ("weights", (n,)),
            ("distance_m", (n,)),
            ("turn_rad", (n,)),
        ):
            object.__setattr__(self, name, finite_poses(name, getattr(self, name), shape))
        index = finite_poses("feature_index", self.feature_index, (n,))
        if np.any(index != np.round(index)) or np.any(index < 0):
            raise InvalidArgumentError("feature_index must hold non-negative integers")
        object.__setattr__(self, "feature_index", index.astype(np.int64))
        if len(np.unique(self.feature_index)) < MIN_CONTACTS:
            raise InvalidArgumentError(
                f"a pad needs contacts from at least {MIN_CONTACTS} features; got "
                f"{len(np.unique(self.feature_index))}"
            )
        w = self.weights
        if np.any(w < 0.0) or not math.isclose(float(w.sum()), 1.0, abs_tol=1e-9):
            raise InvalidArgumentError(
                "contact weights must be non-negative and sum to 1; "
                f"got min {w.min():.3g}, sum {w.sum():.12g}"
            )
        if np.any(self.distance_m < 0.0):
            raise InvalidArgumentError(f"distance_m must be >= 0; got min {self.distance_m.min():.3g} m")
        if np.any(np.abs(self.curvature) > MAX_ABS_CURVATURE_PER_M):
            raise InvalidArgumentError(
                f"curvature must be within +-{MAX_ABS_CURVATURE_PER_M:g} 1/m; "
                f"got {np.abs(self.curvature).max():.3g}"
            )
        if np.any(self.curvature[:, 0] < self.curvature[:, 1]):
            raise InvalidArgumentError("curvature must hold (k1, k2) with k1 >= k2")
        if np.any(self.turn_rad < 0.0) or np.any(self.turn_rad >= 2.0 * np.pi):
            raise InvalidArgumentError("turn_rad must lie in [0, 2 pi)")

    def __len__(self) -> int:
        return len(self.pad_in_feature)


@dataclass(frozen=True)
class SpatialContactModel:
    """Both pads' contacts, learnt from one spatial demonstration. ``pads`` is (left, right);
    ``pad_poses`` (2, 7) the demonstrated pads' contact-face poses in the demonstration's world;
    ``pad_half_size_m`` (3,) the demonstrating hand's pad box; ``cutoff_m`` (m),
    ``lambda_per_m2`` (1/m^2) and ``umbilic_turns`` as in ``from_demo``."""

    pads: tuple[SpatialLinkContacts, SpatialLinkContacts]
    pad_poses: FloatArray
    pad_half_size_m: FloatArray
    cutoff_m: float
    lambda_per_m2: float
    umbilic_turns: int
    demo_name: str

    def __post_init__(self) -> None:
        pads = self.pads
        if not (isinstance(pads, tuple | list) and len(pads) == 2):
            raise InvalidTypeError(
                f"pads must be a (left, right) pair of SpatialLinkContacts; got {_brief(pads)}"
            )
        for name, pad in zip(PADS, pads, strict=True):
            if not isinstance(pad, SpatialLinkContacts):
                raise InvalidTypeError(
                    f"the {name} pad must be SpatialLinkContacts; got {type(pad).__name__}"
                )
        object.__setattr__(self, "pads", tuple(pads))
        object.__setattr__(self, "pad_poses", finite_poses("pad_poses", self.pad_poses, (2, 7)))
        object.__setattr__(
            self, "pad_half_size_m", finite_poses("pad_half_size_m", self.pad_half_size_m, (3,))
        )
        if np.any(self.pad_half_size_m <= 0.0):
            raise InvalidArgumentError(f"pad_half_size_m must be > 0; got {self.pad_half_size_m.tolist()}")
        cutoff = _real("cutoff_m", self.cutoff_m, *CUTOFF_RANGE_M, unit="m")
        object.__setattr__(self, "cutoff_m", cutoff)
        object.__setattr__(
            self, "lambda_per_m2", _real("lambda_per_m2", self.lambda_per_m2, 0.0, 1e12, unit="1/m^2")
        )
        object.__setattr__(self, "umbilic_turns", _turns(self.umbilic_turns))
        if not isinstance(self.demo_name, str):
            raise InvalidTypeError(f"demo_name must be a str; got {type(self.demo_name).__name__}")
        tol = _CONSISTENCY_TOL
        for i, (name, pad) in enumerate(zip(PADS, self.pads, strict=True)):
            # Every contact lies within the cut-off of the pad (that is what makes it one) ...
            if pad.distance_m.max() > cutoff:
                raise InvalidArgumentError(
                    f"the {name} pad has a contact {pad.distance_m.max():.4g} m away, "
                    f"beyond the cut-off {cutoff} m"
                )
            # ... each frame composed with its offset is the demonstrated pad pose ...
            back = se3.compose(pad.feature_frames, pad.pad_in_feature)
            if (
                np.abs(back[:, :3] - self.pad_poses[i, :3]).max() > tol
                or se3.quat_angle(back[:, 3:], self.pad_poses[i, 3:]).max() > tol
            ):
                raise InvalidArgumentError(
                    f"the {name} pad's feature_frames o pad_in_feature must give its pad pose; they differ"
                )
            # ... and its distance is its feature point's to the pad box.
            d = pad_box_distance_m(
                pad.feature_frames[:, :3], self.pad_poses[i], self.pad_half_size_m, PAD_SIDES[i]
            )
            if np.abs(d - pad.distance_m).max() > tol:
                raise InvalidArgumentError(
                    f"the {name} pad's distance_m are not its features' distances to the pad"
                )

    @classmethod
    def from_demo(
        cls,
        demo: str | SpatialDemonstration = "pinch",
        *,
        cutoff_m: float = DEFAULT_CUTOFF_M,
        lambda_per_m2: float | None = None,
        umbilic_turns: int = DEFAULT_UMBILIC_TURNS,
        features: SpatialFeatures | None = None,
    ) -> SpatialContactModel:
        """Learn from a spatial demonstration (a shipped name or a ``SpatialDemonstration``).

        ``features`` defaults to ``sense_spatial`` of the demonstration's scene with the box put
        at its pose at the grasp (so the pads are at ``demo.pad_poses``); given ones must be in
        that world. Only the demonstrated object's features are used (by ``object_id``: the
        demonstration is the teacher's, a known single object). ``cutoff_m`` in
        ``CUTOFF_RANGE_M`` (m); ``lambda_per_m2`` >= 0, default 1 / cutoff_m^2; ``umbilic_turns``
        an even count in ``UMBILIC_TURNS_RANGE``."""
        if isinstance(demo, str):
            demo = load_spatial_demo(demo)
        elif not isinstance(demo, SpatialDemonstration):
            raise InvalidTypeError(
                f"demo must be a shipped name or a SpatialDemonstration; got {type(demo).__name__}"
            )
        cutoff_m = _real("cutoff_m", cutoff_m, *CUTOFF_RANGE_M, unit="m")
        lam = 1.0 / cutoff_m**2 if lambda_per_m2 is None else lambda_per_m2
        lam = _real("lambda_per_m2", lam, 0.0, 1e12, unit="1/m^2")
        turns = _turns(umbilic_turns)
        if features is None:
            features = sense_demo(demo)
        elif not isinstance(features, SpatialFeatures):
            raise InvalidTypeError(f"features must be SpatialFeatures or None; got {type(features).__name__}")
        on_object = features.subset(features.object_id == DEMO_OBJECT_ID)
        pads = tuple(
            _pad_contacts(
                on_object,
                demo.pad_poses[i],
                demo.pad_half_size_m,
                PAD_SIDES[i],
                cutoff_m,
                lam,
                turns,
                PADS[i],
            )
            for i in range(2)
        )
        return cls(
            pads=pads,  # type: ignore[arg-type]  # a pair, built above
            pad_poses=demo.pad_poses,
            pad_half_size_m=demo.pad_half_size_m,
            cutoff_m=cutoff_m,
            lambda_per_m2=lam,
            umbilic_turns=turns,
            demo_name=demo.name,
        )

    def save(self, path: str | Path) -> Path:
        arrays: dict[str, object] = {
            "pad_poses": self.pad_poses,
            "pad_half_size_m": self.pad_half_size_m,
            "cutoff_m": self.cutoff_m,
            "lambda_per_m2": self.lambda_per_m2,
            "umbilic_turns": self.umbilic_turns,
            "demo_name": self.demo_name,
        }
        for name, pad in zip(PADS, self.pads, strict=True):
            for key in _PAD_SHAPES:
                arrays[f"{name}_{key}"] = getattr(pad, key)
        return save_npz(path, SPATIAL_MODEL_KIND, SPATIAL_MODEL_VERSION, arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | Path) -> SpatialContactModel:
        """A model written by ``save``; DataFileError naming the file and the problem if it is
        missing, corrupt, of another kind, or holds values ``SpatialContactModel`` would refuse."""
        path = data_path(path)
        shapes: dict[str, tuple[int | None, ...]] = {
            "pad_poses": (2, 7),
            "pad_half_size_m": (3,),
            "cutoff_m": (),
            "lambda_per_m2": (),
            "umbilic_turns": (),
            "demo_name": (),
        }
        for name in PADS:
            shapes |= {f"{name}_{key}": shape for key, shape in _PAD_SHAPES.items()}
        a = load_npz(path, SPATIAL_MODEL_KIND, SPATIAL_MODEL_VERSION, shapes, text=("demo_name",))
        try:
            turns = float(a["umbilic_turns"])
            if turns != round(turns):
                raise InvalidArgumentError(f"umbilic_turns must be an integer; got {turns}")
            pads = tuple(
                SpatialLinkContacts(**{key: a[f"{name}_{key}"] for key in _PAD_SHAPES}) for name in PADS
            )
            return cls(
                pads=pads,  # type: ignore[arg-type]  # a pair, built above
                pad_poses=a["pad_poses"],
                pad_half_size_m=a["pad_half_size_m"],
                cutoff_m=float(a["cutoff_m"]),
                lambda_per_m2=float(a["lambda_per_m2"]),
                umbilic_turns=round(turns),
                demo_name=str(a["demo_name"]),
            )
        except (InvalidArgumentError, InvalidTypeError) as err:
            raise DataFileError(f"{path}: invalid spatial contact model: {err}") from err


_PAD_SHAPES: dict[str, tuple[int | None, ...]] = {
    "pad_in_feature": (None, 7),
    "curvature": (None, 2),
    "weights": (None,),
    "distance_m": (None,),
    "feature_frames": (None, 7),
    "feature_index": (None,),
    "turn_rad": (None,),
}


def _turns(value: object) -> int:
    lo, hi = UMBILIC_TURNS_RANGE
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidTypeError(f"umbilic_turns must be an int; got {_brief(value)}")
    if not (lo <= value <= hi and value % 2 == 0):
        raise InvalidArgumentError(
            f"umbilic_turns must be even (the spread then holds the pi turn), in [{lo}, {hi}]; got {value}"
        )
    return int(value)


def sense_demo(demo: SpatialDemonstration) -> SpatialFeatures:
    """``sense_spatial`` of the demonstration's scene with its box at ``demo.box_pose``, where it
    was at the grasp; the hand is never seen by the depth cameras."""
    scene = demo.scene()
    data = scene.new_data()
    model, body = scene.model, scene.objects[0].body_id
    adr = int(model.jnt_qposadr[model.body_jntadr[body]])
    data.qpos[adr : adr + 7] = demo.box_pose
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    return sense_spatial(scene, data)


def _pad_contacts(
    features: SpatialFeatures,
    pad_pose: FloatArray,
    half_size_m: FloatArray,
    side: float,
    cutoff_m: float,
    lam: float,
    turns: int,
    name: str,
) -> SpatialLinkContacts:
    """The contacts of the pad at ``pad_pose`` (7,): ``features`` within ``cutoff_m`` of its box,
    each copied into 2 (or ``turns`` if umbilic) frames turned about its normal."""
    d = pad_box_distance_m(features.points, pad_pose, half_size_m, side)
    near = np.flatnonzero(d <= cutoff_m)
    if len(near) < MIN_CONTACTS:
        raise InvalidArgumentError(
            f"only {len(near)} surface features lie within {cutoff_m} m of the {name} pad; the "
            f"demonstration needs at least {MIN_CONTACTS} (is the pad on a sensed surface?)"
        )
    copies = np.where(features.umbilic[near], turns, 2)
    index = np.repeat(near, copies)
    # The k-th of a feature's c copies is turned by 2 pi k / c: 0 and pi, or K even turns.
    k = np.arange(len(index)) - np.repeat(np.cumsum(copies) - copies, copies)
    turn = 2.0 * np.pi * k / np.repeat(copies, copies)
    frames = turn_about_normal(features.frames[index], turn)
    w = np.repeat(np.exp(-lam * d[near] ** 2) / copies, copies)
    return SpatialLinkContacts(
        pad_in_feature=se3.between(frames, pad_pose[None, :]),
        curvature=features.curvatures[index].copy(),
        weights=w / w.sum(),
        distance_m=d[index],
        feature_frames=frames,
        feature_index=index.astype(np.int64),
        turn_rad=turn,
    )
