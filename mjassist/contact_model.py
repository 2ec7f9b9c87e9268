"""The contact model (the paper's section II-B, after Kopicki et al.): per finger link, the
demonstrated object's surface features near that link and where the link was relative to each.

For link L_i with pose l in the demonstration, every feature v_j = (p_j, theta_j) of the demo
object within ``cutoff_m`` of the link's surface contributes a contact with weight
w_j = exp(-lambda d_j^2) (d_j its distance to the fingertip sphere), the link pose in the
feature's frame z_j = v_j^-1 o l, and the feature's curvature r_j.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mjassist import se2
from mjassist.datafile import load_npz, save_npz
from mjassist.demo import Demonstration, load_demo
from mjassist.errors import DataFileError, InvalidArgumentError, InvalidTypeError
from mjassist.features import SurfaceFeatures, scan
from mjassist.grasps import FINGERTIP_RADIUS_M

FloatArray = NDArray[np.float64]

MODEL_KIND = "mjassist-contact-model"
MODEL_VERSION = 1
LINKS = ("left", "right")
DEFAULT_CUTOFF_M = 0.01  # Kopicki et al.'s reference implementation
MIN_CONTACTS = 3


@dataclass(frozen=True)
class LinkContacts:
    """One link's contacts: ``link_in_feature`` (n, 3) z_j, ``curvature`` (n,) r_j in 1/m,
    ``weights`` (n,) normalised to sum 1, ``distance_m`` (n,) d_j."""

    link_in_feature: FloatArray
    curvature: FloatArray
    weights: FloatArray
    distance_m: FloatArray

    def __post_init__(self) -> None:
        n = len(self.link_in_feature)
        if self.link_in_feature.shape != (n, 3) or n < MIN_CONTACTS:
            raise InvalidArgumentError(
                f"a link needs at least {MIN_CONTACTS} contacts as (n, 3) poses; "
                f"got {self.link_in_feature.shape}"
            )
        for name in ("curvature", "weights", "distance_m"):
            if getattr(self, name).shape != (n,):
                raise InvalidArgumentError(f"{name} must have shape ({n},); got {getattr(self, name).shape}")
        if not np.isclose(self.weights.sum(), 1.0) or np.any(self.weights < 0):
            raise InvalidArgumentError("contact weights must be non-negative and sum to 1")

    def __len__(self) -> int:
        return len(self.link_in_feature)


@dataclass(frozen=True)
class ContactModel:
    """Both links' contacts, learnt from one demonstration. ``links`` is (left, right)."""

    links: tuple[LinkContacts, LinkContacts]
    cutoff_m: float
    lambda_per_m2: float
    demo_name: str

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
        1 / cutoff_m^2, the scale at which it matters."""
        if isinstance(demo, str):
            demo = load_demo(demo)
        elif not isinstance(demo, Demonstration):
            raise InvalidTypeError(
                f"demo must be a shipped name or a Demonstration; got {type(demo).__name__}"
            )
        if not (np.isfinite(cutoff_m) and 0.002 <= cutoff_m <= 0.05):
            raise InvalidArgumentError(f"cutoff_m must be in [0.002, 0.05] m; got {cutoff_m}")
        lam = 1.0 / cutoff_m**2 if lambda_per_m2 is None else float(lambda_per_m2)
        if not (np.isfinite(lam) and lam >= 0):
            raise InvalidArgumentError(f"lambda_per_m2 must be finite and >= 0; got {lambda_per_m2}")
        if features is None:
            scene = demo.scene()
            features = scan(scene)
            link_poses = demo.link_poses_on(scene.objects[0].pose)
        else:
            link_poses = demo.link_poses
        links = tuple(_link_contacts(features, link_poses[i], cutoff_m, lam, LINKS[i]) for i in range(2))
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
        shapes: dict[str, tuple[int | None, ...]] = {"cutoff_m": (), "lambda_per_m2": (), "demo_name": ()}
        for name in LINKS:
            shapes |= {
                f"{name}_link_in_feature": (None, 3),
                f"{name}_curvature": (None,),
                f"{name}_weights": (None,),
                f"{name}_distance_m": (None,),
            }
        a = load_npz(path, MODEL_KIND, MODEL_VERSION, shapes)
        try:
            links = tuple(
                LinkContacts(
                    a[f"{n}_link_in_feature"].astype(float),
                    a[f"{n}_curvature"].astype(float),
                    a[f"{n}_weights"].astype(float),
                    a[f"{n}_distance_m"].astype(float),
                )
                for n in LINKS
            )
        except InvalidArgumentError as err:
            raise DataFileError(f"{path}: inconsistent contact model: {err}") from err
        return cls(links, float(a["cutoff_m"]), float(a["lambda_per_m2"]), str(a["demo_name"]))  # type: ignore[arg-type]


def _link_contacts(
    features: SurfaceFeatures, link_pose: FloatArray, cutoff_m: float, lam: float, name: str
) -> LinkContacts:
    """Features within ``cutoff_m`` of the fingertip sphere at ``link_pose`` (3,)."""
    d = np.maximum(np.linalg.norm(features.points - link_pose[:2], axis=1) - FINGERTIP_RADIUS_M, 0.0)
    near = d <= cutoff_m
    if near.sum() < MIN_CONTACTS:
        raise InvalidArgumentError(
            f"only {near.sum()} surface features lie within {cutoff_m} m of the {name} link; "
            f"the demonstration needs at least {MIN_CONTACTS} (is the fingertip on a sensed surface?)"
        )
    w = np.exp(-lam * d[near] ** 2)
    z = se2.between(features.poses[near], link_pose[None, :])
    return LinkContacts(z, features.curvature[near].copy(), w / w.sum(), d[near])
