"""The contact model (the paper's section II-B, after Kopicki et al.): per finger link, the
demonstrated object's surface features near that link and where the link was relative to each.

For link L_i with pose l in the demonstration, every feature v_j = (p_j, theta_j) of the demo
object within ``cutoff_m`` of the link's surface contributes a contact with weight
w_j = exp(-lambda d_j^2) (d_j its distance to the fingertip sphere), the link pose in the
feature's frame z_j = v_j^-1 o l, and the feature's curvature r_j.

The demonstrations are recorded with the shipped gripper (``shipped_hand()``): its fingertip
radius is the link's, whatever hand the model is later queried for.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjassist.arrays import FloatArray
from mjassist.checks import brief as _brief
from mjassist.checks import real as _real
from mjassist.datafile import data_path, load_npz, save_npz
from mjassist.errors import DataFileError, InvalidArgumentError, InvalidTypeError
from mjassist.geometry import se2
from mjassist.geometry.space import SE2
from mjassist.grasping.demo import Demonstration, load_demo
from mjassist.grasping.kde import MAX_ABS_CURVATURE_PER_M
from mjassist.hands.hand import shipped_hand
from mjassist.perception.features import SurfaceFeatures, scan

MODEL_KIND = "mjassist-contact-model"
MODEL_VERSION = 1
LINKS = ("left", "right")
DEFAULT_CUTOFF_M = 0.01  # Kopicki et al.'s reference implementation
CUTOFF_RANGE_M = (0.002, 0.05)
MIN_CONTACTS = 3
# A contact's link lies within the cut-off of the fingertip sphere around the feature: its
# offset |z_j| is at most cutoff_m + the demonstrating fingertip's radius, up to this rounding.
_OFFSET_TOLERANCE_M = 1e-9


def _real_array(name: str, value: object) -> FloatArray:
    """``value`` as a float64 array (the same object if it already is one)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise InvalidTypeError(f"{name} must be an array of real numbers; got {_brief(value)}") from err
    if arr.dtype.kind not in "iuf":
        raise InvalidTypeError(f"{name} must be an array of real numbers; got dtype {arr.dtype}")
    return arr.astype(np.float64, copy=False)


@dataclass(frozen=True)
class LinkContacts:
    """One link's contacts: ``link_in_feature`` (n, 3) z_j, ``curvature`` (n,) r_j in 1/m,
    ``weights`` (n,) normalised to sum 1, ``distance_m`` (n,) d_j."""

    link_in_feature: FloatArray
    curvature: FloatArray
    weights: FloatArray
    distance_m: FloatArray

    def __post_init__(self) -> None:
        for name in ("link_in_feature", "curvature", "weights", "distance_m"):
            object.__setattr__(self, name, _real_array(name, getattr(self, name)))
        shape = self.link_in_feature.shape
        n = shape[0] if len(shape) == 2 else 0
        if shape != (n, 3) or n < MIN_CONTACTS:
            raise InvalidArgumentError(
                f"a link needs at least {MIN_CONTACTS} contacts as (n, 3) poses; got {shape}"
            )
        for name in ("curvature", "weights", "distance_m"):
            if getattr(self, name).shape != (n,):
                raise InvalidArgumentError(f"{name} must have shape ({n},); got {getattr(self, name).shape}")
        for name in ("link_in_feature", "curvature", "weights", "distance_m"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise InvalidArgumentError(f"{name} must be finite; it holds NaN or inf")
        if not np.isclose(self.weights.sum(), 1.0) or np.any(self.weights < 0):
            raise InvalidArgumentError(
                f"contact weights must be non-negative and sum to 1; got min {self.weights.min():.3g}, "
                f"sum {self.weights.sum():.6g}"
            )
        if np.any(self.distance_m < 0.0):
            raise InvalidArgumentError(f"distance_m must be >= 0; got min {self.distance_m.min():.3g} m")
        if np.any(np.abs(self.curvature) > MAX_ABS_CURVATURE_PER_M):
            raise InvalidArgumentError(
                f"curvature must be within +-{MAX_ABS_CURVATURE_PER_M:g} 1/m; "
                f"got {np.abs(self.curvature).max():.3g}"
            )

    def __len__(self) -> int:
        return len(self.link_in_feature)


@dataclass(frozen=True)
class ContactModel:
    """Both links' contacts, learnt from one demonstration. ``links`` is (left, right)."""

    links: tuple[LinkContacts, LinkContacts]
    cutoff_m: float
    lambda_per_m2: float
    demo_name: str

    def __post_init__(self) -> None:
        links = self.links
        if not (isinstance(links, tuple | list) and len(links) == 2):
            raise InvalidTypeError(f"links must be a (left, right) pair of LinkContacts; got {_brief(links)}")
        for name, link in zip(LINKS, links, strict=True):
            if not isinstance(link, LinkContacts):
                raise InvalidTypeError(f"the {name} link must be LinkContacts; got {type(link).__name__}")
        object.__setattr__(self, "links", tuple(links))
        cutoff = _real("cutoff_m", self.cutoff_m, *CUTOFF_RANGE_M, unit="m")
        object.__setattr__(self, "cutoff_m", cutoff)
        object.__setattr__(
            self, "lambda_per_m2", _real("lambda_per_m2", self.lambda_per_m2, 0.0, np.inf, unit="1/m^2")
        )
        if not isinstance(self.demo_name, str):
            raise InvalidTypeError(f"demo_name must be a str; got {type(self.demo_name).__name__}")
        for name, link in zip(LINKS, self.links, strict=True):
            # Every contact lies within the cut-off of the link (that is what makes it one).
            if link.distance_m.max() > cutoff:
                raise InvalidArgumentError(
                    f"the {name} link has a contact {link.distance_m.max():.4g} m away, beyond the "
                    f"cut-off {cutoff} m"
                )
            offset = float(np.hypot(*SE2.translation(link.link_in_feature).T).max())
            radius = shipped_hand().fingertip_radius_m
            if offset > cutoff + radius + _OFFSET_TOLERANCE_M:
                raise InvalidArgumentError(
                    f"the {name} link lies {offset:.4g} m from one of its contacts' features; it can be "
                    f"at most cutoff_m + the fingertip radius = {cutoff + radius:.4g} m"
                )

    @classmethod
    def from_demo(
        cls,
        demo: str | Demonstration = "pinch",
        *,
        features: SurfaceFeatures | None = None,
        cutoff_m: float = DEFAULT_CUTOFF_M,
        lambda_per_m2: float | None = None,
    ) -> ContactModel:
        """Learn from a demonstration (a shipped name or a ``Demonstration``). ``features``
        defaults to a scan of the demonstration's rebuilt scene; ``lambda_per_m2`` to
        1 / cutoff_m^2, the scale at which it matters. ``cutoff_m`` must be in
        ``CUTOFF_RANGE_M`` (m), ``lambda_per_m2`` finite and >= 0."""
        if isinstance(demo, str):
            demo = load_demo(demo)
        elif not isinstance(demo, Demonstration):
            raise InvalidTypeError(
                f"demo must be a shipped name or a Demonstration; got {type(demo).__name__}"
            )
        _real("cutoff_m", cutoff_m, *CUTOFF_RANGE_M, unit="m")
        lam = 1.0 / cutoff_m**2 if lambda_per_m2 is None else lambda_per_m2
        lam = _real("lambda_per_m2", lam, 0.0, np.inf, unit="1/m^2")
        if features is not None and not isinstance(features, SurfaceFeatures):
            raise InvalidTypeError(f"features must be SurfaceFeatures or None; got {type(features).__name__}")
        if features is None:
            scene = demo.scene()
            features = scan(scene)
            link_poses = demo.link_poses_on(scene.objects[0].pose)
            radius = scene.hand.fingertip_radius_m
        else:
            link_poses = demo.link_poses
            radius = shipped_hand().fingertip_radius_m
        links = tuple(
            _link_contacts(features, link_poses[i], cutoff_m, lam, LINKS[i], radius) for i in range(2)
        )
        return cls(links=links, cutoff_m=cutoff_m, lambda_per_m2=lam, demo_name=demo.name)  # type: ignore[arg-type]

    def save(self, path: str | Path) -> Path:
        arrays: dict[str, object] = {"cutoff_m": self.cutoff_m, "lambda_per_m2": self.lambda_per_m2}
        arrays["demo_name"] = self.demo_name
        for name, link in zip(LINKS, self.links, strict=True):
            arrays[f"{name}_link_in_feature"] = link.link_in_feature
            arrays[f"{name}_curvature"] = link.curvature
            arrays[f"{name}_weights"] = link.weights
            arrays[f"{name}_distance_m"] = link.distance_m
        return save_npz(path, MODEL_KIND, MODEL_VERSION, arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | Path) -> ContactModel:
        """A model written by ``save``; DataFileError naming the file and the problem if it is
        missing, corrupt, of another kind, or holds values ``ContactModel`` would refuse."""
        path = data_path(path)
        shapes: dict[str, tuple[int | None, ...]] = {"cutoff_m": (), "lambda_per_m2": (), "demo_name": ()}
        for name in LINKS:
            shapes |= {
                f"{name}_link_in_feature": (None, 3),
                f"{name}_curvature": (None,),
                f"{name}_weights": (None,),
                f"{name}_distance_m": (None,),
            }
        a = load_npz(path, MODEL_KIND, MODEL_VERSION, shapes, text=("demo_name",))
        try:
            links = tuple(
                LinkContacts(
                    a[f"{n}_link_in_feature"],
                    a[f"{n}_curvature"],
                    a[f"{n}_weights"],
                    a[f"{n}_distance_m"],
                )
                for n in LINKS
            )
            return cls(links, float(a["cutoff_m"]), float(a["lambda_per_m2"]), str(a["demo_name"]))  # type: ignore[arg-type]
        except (InvalidArgumentError, InvalidTypeError) as err:
            raise DataFileError(f"{path}: invalid contact model: {err}") from err


def _link_contacts(
    features: SurfaceFeatures, link_pose: FloatArray, cutoff_m: float, lam: float, name: str, radius_m: float
) -> LinkContacts:
    """Features within ``cutoff_m`` of the fingertip sphere of radius ``radius_m`` at ``link_pose`` (3,)."""
    d = np.maximum(np.linalg.norm(features.points - SE2.translation(link_pose), axis=1) - radius_m, 0.0)
    near = d <= cutoff_m
    if near.sum() < MIN_CONTACTS:
        raise InvalidArgumentError(
            f"only {near.sum()} surface features lie within {cutoff_m} m of the {name} link; "
            f"the demonstration needs at least {MIN_CONTACTS} (is the fingertip on a sensed surface?)"
        )
    w = np.exp(-lam * d[near] ** 2)
    z = se2.between(features.poses[near], link_pose[None, :])
    return LinkContacts(z, features.curvature[near].copy(), w / w.sum(), d[near])
