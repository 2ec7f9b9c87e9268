"""Checks of a user's scene file beyond the planar contract: every number finite (in the XML
text and in the compiled model, before MuJoCo steps it), no object sunk more than
``MAX_PENETRATION_M`` into another or into the gripper, and advice that fits a scene that does
not settle. Each raises ``SceneFileError`` with one line naming the file, the body and the field
or the other body.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from mjassist.errors import SceneFileError
from mjassist.scene.physics import NotSettledError

USER_PREFIX = "user/"
SUPPORT_GEOMS = ("floor", "table")  # what objects rest on, in the planar and spatial worlds
MAX_PENETRATION_M = 1e-3  # the deepest an object may sink into another, the gripper or the floor
_FINITE_RULE = "every number in a scene file must be finite"
_WORLD = "worldbody"
# MJCF attributes that hold names, not numbers (a body may be called "inf").
_NAME_ATTRIBUTES = frozenset({
    "name", "class", "childclass", "prefix", "file", "meshdir", "texturedir", "assetdir",
    "content_type", "mesh", "material", "texture", "hfield", "joint", "joint1", "joint2", "tendon",
    "tendon1", "tendon2", "body", "body1", "body2", "site", "site1", "site2", "geom", "geom1",
    "geom2", "target", "objname", "refname", "actuator", "camera", "light", "slidersite",
    "cranksite", "flex", "plugin", "instance", "key",
})  # fmt: skip
# Compiled-model arrays a user writes (or MuJoCo computes from what they wrote), most direct
# first, as (array, field name in the message); any other non-finite array is named as it is.
_MODEL_FIELDS = (
    ("body_pos", "pos"), ("body_quat", "quat"), ("body_ipos", "inertial pos"),
    ("body_iquat", "inertial quat"), ("body_mass", "mass"), ("body_inertia", "inertia"),
    ("geom_size", "size"), ("geom_pos", "pos"), ("geom_quat", "quat"), ("geom_friction", "friction"),
    ("geom_solref", "solref"), ("geom_solimp", "solimp"), ("geom_margin", "margin"),
    ("geom_gap", "gap"), ("geom_rgba", "rgba"), ("jnt_pos", "pos"), ("jnt_axis", "axis"),
    ("jnt_range", "range"), ("jnt_stiffness", "stiffness"),
    ("dof_damping", "damping"), ("dof_armature", "armature"), ("dof_frictionloss", "frictionloss"),
    ("site_pos", "pos"), ("site_quat", "quat"), ("site_size", "size"),
)  # fmt: skip
_ELEMENT_OF = {
    "geom": ("geom_bodyid", "geom"),
    "jnt": ("jnt_bodyid", "joint"),
    "site": ("site_bodyid", "site"),
}


def _non_finite_token(value: str) -> str | None:
    """The first number in ``value`` that is NaN or infinite, as written (None if there is none)."""
    for token in value.split():
        try:
            x = float(token)
        except ValueError:
            continue
        if not math.isfinite(x):
            spelled = token.lstrip("+-").lower() in ("nan", "inf", "infinity")
            return token if spelled else f"{token}, which overflows to inf"
    return None


def _shorten(value: str, n: int = 60) -> str:
    return value if len(value) <= n else value[: n - 3] + "..."


class _XmlScan:
    """A walk over the file's elements (and those of the files it includes) that labels each
    element by the body it belongs to, as ``body 'block' geom 0``."""

    def __init__(self, path: Path) -> None:
        self.file = path  # the file being read: ``path`` or one it includes
        self.root_dir = path.parent
        self.seen = {path.resolve()}
        self.top_bodies = 0

    def element(self, elem: ET.Element, label: str) -> None:
        for attr, value in elem.attrib.items():
            token = None if attr in _NAME_ATTRIBUTES else _non_finite_token(value)
            if token is not None:
                raise SceneFileError(
                    f"{self.file}: {label} field {attr!r} = {_shorten(value)!r} holds {token}; {_FINITE_RULE}"
                )

    def children(self, elem: ET.Element, label: str, owner: str | None, counts: dict[str, int]) -> None:
        """Check the children of ``elem`` (labelled ``label``). ``owner`` labels the body they
        belong to: ``_WORLD`` in the worldbody, None outside it (assets, defaults, keyframes);
        ``counts`` numbers the owner's unnamed elements of each tag."""
        for child in elem:
            tag, name = str(child.tag), child.get("name") or child.get("class")
            if tag == "include":
                self.include(child, label, owner, counts)
                continue
            if tag == "body":
                k = self.top_bodies if owner == _WORLD else counts.get("body", 0)
                if owner == _WORLD:  # a top-level body: an object
                    self.top_bodies += 1
                    own = f"body {name!r}" if name else f"body 'object_{k}' (unnamed)"
                else:
                    counts["body"] = k + 1
                    own = f"body {name!r}" if name else f"unnamed child body {k} of {owner}"
                self.element(child, own)
                self.children(child, own, own, {})
                continue
            if owner is None:
                if tag == "default":  # nested classes are named alone
                    own = f"default class {name!r}" if name else "default"
                else:
                    own = f"{label} {tag}".strip() + (f" {name!r}" if name else "")
                inner, inner_counts = (_WORLD if tag == "worldbody" else None), {}
            else:  # part of a body (or of the worldbody), numbered within it
                k = counts.get(tag, 0)
                counts[tag] = k + 1
                own = f"{owner} {tag}" + ("" if tag == "inertial" else f" {name!r}" if name else f" {k}")
                held = [b.get("name") for b in child.iter("body") if b.get("name")] if tag == "frame" else []
                if held:
                    own += f" (around body {held[0]!r})"
                inner, inner_counts = owner, counts  # a frame's contents belong to the body
            self.element(child, own)
            self.children(child, own, inner, inner_counts)

    def include(self, elem: ET.Element, label: str, owner: str | None, counts: dict[str, int]) -> None:
        # MuJoCo resolves included files against the main file's directory.
        target = (self.root_dir / elem.get("file", "")).resolve()
        if target in self.seen or not target.is_file():
            return  # MuJoCo's parser reports a missing or recursive include
        self.seen.add(target)
        try:
            root = ET.parse(target).getroot()
        except ET.ParseError:
            return
        outer, self.file = self.file, target
        self.children(root, label, owner, counts)
        self.file = outer


def check_finite_file(path: Path) -> None:
    """Raise SceneFileError if any number written in the MJCF at ``path`` (or a file it includes)
    is NaN or infinite. MuJoCo takes some NaNs as "unset" (a geom's mass, ``fromto``) and crashes
    on others in ``mj_forward``, so the text is checked before MuJoCo reads it. A file that is not
    well-formed XML is left to MuJoCo's parser to report."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        return
    _XmlScan(path).children(root, "", None, {})


def _body_label(model: mujoco.MjModel, body: int) -> str:
    name = model.body(body).name.removeprefix(USER_PREFIX)
    if name:
        return f"body {name!r}"
    root = model.body(int(model.body_rootid[body])).name.removeprefix(USER_PREFIX)
    return f"an unnamed child body of {root!r}"


def check_finite_model(model: mujoco.MjModel, path: Path) -> None:
    """Raise SceneFileError if the compiled model holds a NaN or inf (from an included mesh, or a
    size or density large enough to overflow a mass or inertia). Call before any ``mj_forward``:
    a non-finite pose crashes it."""
    direct = dict(_MODEL_FIELDS)
    for attr in [*direct, *sorted(a for a in dir(model) if not a.startswith("_") and a not in direct)]:
        values = getattr(model, attr)
        if not (isinstance(values, np.ndarray) and values.dtype.kind == "f") or np.isfinite(values).all():
            continue
        rows = values.reshape(len(values), -1)
        row = int(np.flatnonzero(~np.isfinite(rows).all(axis=1))[0])
        value = rows[row][~np.isfinite(rows[row])][0]
        raise SceneFileError(
            f"{path}: {_model_field(model, attr, row, direct.get(attr, attr))} is {value} once compiled; "
            f"{_FINITE_RULE} (look for a NaN, an inf or a size or density so large that a mass or "
            "inertia overflows, in the file, its defaults or the files it includes)"
        )


def _model_field(model: mujoco.MjModel, attr: str, row: int, field: str) -> str:
    """``body 'block' geom 0 field 'size'`` for row ``row`` of the model array ``attr``."""
    kind = attr.split("_")[0]
    n = len(getattr(model, attr))
    if kind == "body" and n == model.nbody:
        return f"{_body_label(model, row)} field {field!r}"
    if kind == "dof" and n == model.nv:
        kind, row = "jnt", int(model.dof_jntid[row])
    elif kind not in _ELEMENT_OF or n != len(getattr(model, _ELEMENT_OF[kind][0])):
        return f"the model's {attr} (row {row})"
    owner = getattr(model, _ELEMENT_OF[kind][0])
    body = int(owner[row])
    k = np.flatnonzero(owner == body).tolist().index(row)
    return f"{_body_label(model, body)} {_ELEMENT_OF[kind][1]} {k} field {field!r}"


# -- overlaps and settling -------------------------------------------------------------------


def _contact_label(
    model: mujoco.MjModel, gripper_bodies: frozenset[int], gripper_home: str, geom: int
) -> str:
    body = int(model.geom_bodyid[geom])
    if body == 0:
        name = model.geom(geom).name
        return f"the {name}" if name in SUPPORT_GEOMS else f"the worldbody's geom {geom}"
    if body in gripper_bodies:
        return f"the gripper's body {model.body(body).name!r} at its home pose ({gripper_home})"
    return _body_label(model, int(model.body_rootid[body]))


def deepest_contact(
    model: mujoco.MjModel, data: mujoco.MjData, object_bodies: list[int], *, with_world: bool = True
) -> tuple[float, tuple[int, int] | None]:
    """The deepest penetration (m, >= 0) among contacts of ``data``'s last ``mj_forward`` that
    involve an object (a root body in ``object_bodies``), and its geom pair (the object's geom
    first), or (0, None). ``with_world=False`` skips contacts with the worldbody's geoms (the
    floor or table, which settling lifts objects out of)."""
    objects = set(object_bodies)
    worst, pair = 0.0, None
    for c in data.contact[: data.ncon]:
        geoms = [int(c.geom1), int(c.geom2)]
        roots = [int(model.body_rootid[model.geom_bodyid[g]]) for g in geoms]
        if not any(r in objects for r in roots) or (not with_world and 0 in roots):
            continue
        if -c.dist > worst:
            worst = -float(c.dist)
            pair = (geoms[0], geoms[1]) if roots[0] in objects else (geoms[1], geoms[0])
    return worst, pair


def check_overlaps(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    names: list[str],
    gripper_bodies: frozenset[int],
    gripper_home: str,
    path: Path,
    *,
    settled: bool,
) -> None:
    """Raise SceneFileError, naming both bodies and the depth, if an object sinks deeper than
    MAX_PENETRATION_M into another object or the gripper (its bodies ``gripper_bodies``, its home
    pose described by ``gripper_home``), or (once ``settled``) the floor or table.

    Reads the contacts of ``data``'s last ``mj_forward``: before settling, the file's poses with
    the gripper at its home pose; after, the settled state.
    """
    objects = [model.body(n).id for n in names]
    worst, pair = deepest_contact(model, data, objects, with_world=settled)
    if pair is None or worst <= MAX_PENETRATION_M:
        return
    a, b = (_contact_label(model, gripper_bodies, gripper_home, g) for g in pair)
    overlap = (
        f"{a} and {b} overlap by {worst * 1e3:.1f} mm (at most {MAX_PENETRATION_M * 1e3:g} mm is allowed)"
    )
    if settled:
        raise SceneFileError(
            f"{path}: once settled, {overlap}; check that they do not start inside each other and "
            "that their geoms' solref and solimp, if set, keep contacts stiff"
        )
    raise SceneFileError(f"{path}: in the file's poses, {overlap}; move them apart")


def _collides_with(model: mujoco.MjModel, body: int, support: str) -> bool:
    floor = model.geom(support).id
    geoms = np.flatnonzero(model.body_rootid[model.geom_bodyid] == model.body_rootid[body])
    return bool(
        np.any(model.geom_contype[geoms] & model.geom_conaffinity[floor])
        or np.any(model.geom_conaffinity[geoms] & model.geom_contype[floor])
    )


def not_settled_message(
    model: mujoco.MjModel,
    err: NotSettledError,
    names: list[str],
    path: Path,
    max_time_s: float,
    *,
    support: str = "floor",
    axes: str = "xz",
) -> str:
    """Advice that fits a user's scene whose objects did not come to rest: it names the
    fastest-moving body, where it is (its world ``axes``) and what to check about it.
    ``support``: the geom the objects rest on (its top at z = 0)."""
    body = _body_label(model, err.body_id)
    z = float(err.xpos[2])
    where = ", ".join(f"{a} = {err.xpos['xyz'.index(a)]:.3f}" for a in axes)
    at = f"{err.speed:.1e} m/s or rad/s at {where} m"
    subject = body if len(names) == 1 else f"the objects (fastest: {body})"
    if err.restarted:
        what = f"{subject} looked at rest but moved again once restarted from rest ({at})"
    else:
        what = f"{subject} did not come to rest within {max_time_s:g} s of simulated time (still {at})"
    if z < 0.0 and not _collides_with(model, err.body_id, support):
        advice = (
            f"it fell through the {support}: none of its geoms collides (give one contype and conaffinity 1)"
        )
    elif z < 0.0:
        mass = model.body_subtreemass[model.body_rootid[err.body_id]]
        advice = f"it sank through the {support}: check its mass ({mass:.3g} kg), density and inertia"
    else:
        advice = (
            f"check its pose and what supports it (rest it on a flat face, on the {support} or on another "
            "object, not balanced on an edge, a corner or a curved face)"
        )
        if len(names) > 1:
            advice += " and that no other object pushes it"
        if not err.restarted:
            advice += ", or raise max_settle_time_s"
    return f"{path}: {what}; {advice}"
