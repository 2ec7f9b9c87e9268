"""The Kinova Jaco arm carrying the spatial gripper, built with ``MjSpec`` from the MJCF that ships
inside dm_control (``dm_control/third_party/kinova/jaco_arm.xml``, Apache-2.0).

``add_jaco(spec)`` attaches the arm (names prefixed ``jaco/``) on a pedestal beside the table and
the project's spatial gripper at its wrist site (``MjsSite.attach_body``, names unprefixed, so the
gripper keeps its interface: the site ``tcp``, the pads, the ``aperture`` actuator), adds a
position servo per joint and gravity compensation. ``strip_floating_gripper(spec)`` removes the
free-floating gripper of a spatial scene's spec first; ``jaco_ik_spec(table)`` is the kinematic
model the inverse kinematics runs on (the arm, the hand with rigid fingers, and the table).

Frames: the base sits at ``BASE_POS_M`` (behind the table, facing the user); at ``HOME_Q_RAD`` the
TCP is at the floating gripper's home pose, (0, 0, 0.3) m with the identity rotation (fingers
down), so trajectories planned from the floating gripper's start hold for the arm.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from mjassist.errors import SceneError
from mjassist.resources import SPATIAL_GRIPPER, model_file

ARM_PREFIX = "jaco/"
ARM_JOINTS = tuple(f"{ARM_PREFIX}joint_{j}" for j in range(1, 7))
WRIST_SITE = f"{ARM_PREFIX}wristsite"
HAND_PREFIX = "hand/"  # only while attaching (``add_jaco``)
PEDESTAL = "jaco_pedestal"
# Behind the table's far edge (y = 0.3 m), its base on the table's height: every point of the
# clutter area (|x| <= 0.25, |y| <= 0.18 m) lies 0.23-0.65 m from the base's axis, inside the
# arm's 0.9 m reach, and the user (facing +y) sees the arm across the table.
BASE_POS_M = (0.0, 0.42, 0.0)
# The gripper's wrist flange (its top, 0.105 m above the TCP) on the wrist site, its z axis (toward
# the palm) pointing back into the wrist: pi about the site's x.
FLANGE_TO_TCP_M = 0.105
HAND_QUAT_IN_SITE = (0.0, 1.0, 0.0, 0.0)
# Joint servos (N m / rad). The shipped joints carry 4 (large) and 2 (small) kg m^2 of armature
# and 2 / 1 N m of friction loss; kp 2000 / 500 hold the TCP within 1 mm of rest against the
# friction (2 N m / 2000 = 1 mrad at 0.6 m) and track 0.1 m/s within 2.4 mm (tools/bench_arm.py,
# the worst of six directions).
# Critical damping (dampratio 1) on the joints' own inertia plus armature.
SERVO_KP = (2000.0, 2000.0, 2000.0, 500.0, 500.0, 500.0)
# Solved with mink (tools/bench_arm.py --solve-home): TCP at (0, 0, 0.3) m, identity rotation,
# elbow up; tests/test_jaco.py checks it to 0.1 mm.
HOME_Q_RAD = (-1.716551, 3.628352, 1.427358, -0.297877, 1.101335, -0.443632)
USERDATA_SIZE = 7  # commanded joint angles (6) and a flag that they are set (``jaco.JacoIndex``)


def jaco_arm_file() -> Path:
    """The Jaco arm's MJCF inside the installed dm_control; SceneError if it is not there."""
    try:
        import dm_control
    except ImportError as err:  # a dependency, so only a broken install gets here
        raise SceneError("the Jaco arm needs dm_control (pip install dm-control)") from err
    path = Path(dm_control.__file__).parent / "third_party" / "kinova" / "jaco_arm.xml"
    if not path.is_file():
        raise SceneError(f"dm_control {dm_control.__version__} ships no Jaco arm at {path}")
    return path


def _equality(spec: mujoco.MjSpec, name: str) -> mujoco.MjsEquality:
    for e in spec.equalities:
        if e.name == name:
            return e
    raise SceneError(f"the spec has no equality {name!r}")


def _gripper_on_wrist(*, rigid_fingers: bool) -> mujoco.MjSpec:
    """The spatial gripper's spec without what makes it free-floating (the mocap target, its weld,
    the free joint, the home key); with ``rigid_fingers`` also without finger joints (open)."""
    g = mujoco.MjSpec.from_file(str(model_file(SPATIAL_GRIPPER)))
    g.delete(_equality(g, "gripper_weld"))
    g.delete(g.body("gripper_target"))
    g.delete(g.joint("gripper_free"))
    g.delete(g.key("home"))
    if rigid_fingers:
        g.delete(_equality(g, "fingers_symmetric"))
        g.delete(g.actuator("aperture"))
        g.delete(g.tendon("aperture"))
        for name in ("finger_left", "finger_right"):
            g.delete(g.joint(name))
    return g


def strip_floating_gripper(spec: mujoco.MjSpec) -> None:
    """Remove the free-floating gripper (bodies, weld, tendon, actuator, its defaults, materials,
    numerics, the home key) from a spatial scene's ``spec``, in place; the objects stay."""
    for name in ("gripper_weld", "fingers_symmetric"):
        spec.delete(_equality(spec, name))
    spec.delete(spec.actuator("aperture"))
    spec.delete(spec.tendon("aperture"))
    for exclude in list(spec.excludes):
        if {exclude.bodyname1, exclude.bodyname2} == {"finger_left", "finger_right"}:
            spec.delete(exclude)
    spec.delete(spec.body("gripper_target"))
    spec.delete(spec.body("gripper"))
    if spec.key("home") is not None:
        spec.delete(spec.key("home"))
    # The attached gripper brings its own; two of a name do not compile.
    for name in ("pad", "collision", "visual", "spatial_gripper"):
        default = spec.find_default(name)
        if default is not None:
            spec.delete(default)
    for material in list(spec.materials):
        if material.name.startswith("spatial_") and material.name.endswith("_mat"):
            spec.delete(material)
    for numeric in list(spec.numerics):
        if numeric.name.startswith("spatial_gripper/"):
            spec.delete(numeric)


def add_jaco(spec: mujoco.MjSpec, *, rigid_fingers: bool = False, servos: bool = True) -> None:
    """Attach the Jaco arm on its pedestal and the spatial gripper at its wrist to ``spec``, in
    place. The arm's geoms go to group 2 (visual and collision, like the gripper's, so the depth
    cameras, which render groups 0-1, do not see the robot: the self-filtering a real system
    does); ``servos`` adds a position servo per joint."""
    arm = mujoco.MjSpec.from_file(str(jaco_arm_file()))
    for body in arm.bodies:
        if body.name != "world":
            body.gravcomp = 1.0  # the arm's controller cancels its weight, as the Jaco's does
    for geom in arm.geoms:
        geom.group = 2
        # contype 2 / conaffinity 1: the arm touches the table, the props and the hand (contype 1,
        # conaffinity 1) but not itself (2 & 1 = 0): its links sit in one chain and the IK keeps
        # the posture; it saves the mesh-mesh tests between neighbouring links every step.
        geom.contype, geom.conaffinity = 2, 1
    top_z = BASE_POS_M[2]
    spec.worldbody.add_geom(
        name=PEDESTAL,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        pos=[BASE_POS_M[0], BASE_POS_M[1], top_z - 0.375],
        size=[0.06, 0.375, 0.0],
        rgba=[0.3, 0.3, 0.32, 1.0],
        group=2,
        contype=2,
        conaffinity=1,
    )
    frame = spec.worldbody.add_frame(pos=list(BASE_POS_M))
    spec.attach(arm, prefix=ARM_PREFIX, frame=frame)
    site = spec.site(WRIST_SITE)
    gripper = _gripper_on_wrist(rigid_fingers=rigid_fingers)
    # The attached gripper's options (implicitfast, elliptic cones, impratio) are the scene's
    # already (scene.xml includes gripper.xml); a bare IK spec takes them too, so nothing conflicts.
    for field in ("integrator", "cone", "impratio", "timestep"):
        setattr(spec.option, field, getattr(gripper.option, field))
    hand = gripper.body("gripper")
    hand.pos = [0.0, 0.0, FLANGE_TO_TCP_M]
    hand.quat = list(HAND_QUAT_IN_SITE)
    site.attach_body(hand, prefix=HAND_PREFIX)
    # Attached under a prefix, then renamed: the gripper keeps its interface names (tcp, pad_left,
    # aperture, ...). MuJoCo warns about an empty prefix (into MUJOCO_LOG.TXT in the working
    # directory) because a spec with repeated names cannot be saved; the names here are unique.
    _unprefix(spec, HAND_PREFIX)
    spec.nuserdata = max(spec.nuserdata, USERDATA_SIZE)
    if servos:
        for name, kp in zip(ARM_JOINTS, SERVO_KP, strict=True):
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=kp, dampratio=1.0)


def _unprefix(spec: mujoco.MjSpec, prefix: str) -> None:
    """Drop ``prefix`` from the names of the elements attached under it, and from the names that
    refer to them (materials of geoms, targets of actuators, the bodies and joints of equalities
    and excludes)."""

    def bare(name: str) -> str:
        return name[len(prefix) :] if name.startswith(prefix) else name

    for geom in spec.geoms:
        geom.material = bare(geom.material)
    for actuator in spec.actuators:
        actuator.target = bare(actuator.target)
    for equality in spec.equalities:
        equality.name1, equality.name2 = bare(equality.name1), bare(equality.name2)
    for exclude in spec.excludes:
        exclude.bodyname1, exclude.bodyname2 = bare(exclude.bodyname1), bare(exclude.bodyname2)
    tendons = [t for t in spec.tendons if t.name.startswith(prefix)]
    rebuilt = [(t.name, [(w.target.name, w.coef) for w in t.path], _tendon_fields(t)) for t in tendons]
    for tendon in tendons:
        spec.delete(tendon)
    kinds = (
        "bodies",
        "geoms",
        "sites",
        "joints",
        "tendons",
        "actuators",
        "equalities",
        "materials",
        "numerics",
    )
    for kind in kinds:
        for element in getattr(spec, kind):
            element.name = bare(element.name)
    # A tendon's wraps keep their joints' names as they were when attached (and cannot be
    # retargeted), so the gripper's fixed tendons are built again on the renamed joints.
    for name, wraps, fields in rebuilt:
        tendon = spec.add_tendon(name=bare(name))
        for attr, value in fields.items():
            setattr(tendon, attr, value)
        for joint, coef in wraps:
            tendon.wrap_joint(bare(joint), coef)


_TENDON_FIELDS = (
    "limited",
    "range",
    "stiffness",
    "damping",
    "springlength",
    "frictionloss",
    "armature",
    "margin",
    "width",
    "rgba",
    "group",
    "actfrclimited",
    "actfrcrange",
)


def _tendon_fields(tendon: mujoco.MjsTendon) -> dict[str, object]:
    """A fixed tendon's settings (everything but its name and wraps)."""
    if any(w.type != mujoco.mjtWrap.mjWRAP_JOINT for w in tendon.path):
        raise SceneError(f"tendon {tendon.name!r}: only fixed (joint) tendons can be renamed here")
    return {attr: getattr(tendon, attr) for attr in _TENDON_FIELDS}


def jaco_ik_spec(table_pos_m: np.ndarray, table_half_size_m: np.ndarray) -> mujoco.MjSpec:
    """The kinematic model of the IK: the arm and the hand (fingers rigid, open) and a box
    ``table`` at ``table_pos_m`` (3,) with half sizes ``table_half_size_m`` (3,), m."""
    spec = mujoco.MjSpec()
    spec.modelname = "jaco_ik"
    spec.worldbody.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[float(v) for v in table_pos_m],
        size=[float(v) for v in table_half_size_m],
    )
    add_jaco(spec, rigid_fingers=True, servos=False)
    return spec
