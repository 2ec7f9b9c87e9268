"""A spatial scene with the Jaco arm: the same clutter, the gripper on the arm instead of floating.

``jaco_scene(scene)`` builds it from a settled free-floating ``SpatialScene``: the spec without the
floating gripper, the arm attached (``hands.jaco_model.add_jaco``), the objects at the floating
scene's settled poses and the arm at its home posture (the TCP where the floating gripper
waits), settled again with the arm holding still. The result is a ``SpatialScene`` with
``robot = jaco`` whose ``gripper`` is a ``JacoIndex`` and whose ``hand_scene`` is the floating
scene: the grasp stages (collision checks of the hand alone, verification in physics) run there,
the arm's own checks and the trials run on the arm's model.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from mjassist.errors import InvalidArgumentError, SceneError
from mjassist.hands.arm_ik import ArmIK
from mjassist.hands.jaco import JacoIndex
from mjassist.hands.jaco_model import HOME_Q_RAD, add_jaco, strip_floating_gripper
from mjassist.names import Robot
from mjassist.scene.checks import MAX_PENETRATION_M, deepest_contact
from mjassist.scene.physics import settle_into_home_key
from mjassist.scene.spatial_info import TABLE_GEOM, spatial_object_infos

if TYPE_CHECKING:  # spatial_scene imports this module for SpatialScene.with_robot
    from mjassist.scene.spatial_scene import SpatialScene


def table_box(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The table geom's centre (3,) and half sizes (3,), m (a box, as the shipped scene's)."""
    table = model.geom(TABLE_GEOM)
    if table.type[0] != mujoco.mjtGeom.mjGEOM_BOX:
        raise SceneError("the arm needs a box table (its links are kept off it)")
    return table.pos.copy(), table.size.copy()


def jaco_scene(scene: SpatialScene, *, max_settle_time_s: float = 5.0) -> SpatialScene:
    """``scene``'s clutter with the Jaco arm carrying the gripper (see the module's docstring)."""
    if getattr(scene, "world", None) != "spatial" or not hasattr(scene, "robot"):
        raise InvalidArgumentError(f"scene must be a SpatialScene; got {type(scene).__name__}")
    if scene.robot is not Robot.FLOATING:
        raise InvalidArgumentError(f"scene already has the robot {scene.robot.value!r}")
    spec = scene.spec.copy()
    strip_floating_gripper(spec)
    add_jaco(spec)
    model = spec.compile()
    pos, half = table_box(model)
    gripper = JacoIndex.from_model(model, ArmIK(pos, half))
    data = mujoco.MjData(model)
    names = [o.name for o in scene.objects]
    for name in names:
        joint = f"{name}_free"
        src, dst = int(scene.model.joint(joint).qposadr[0]), int(model.joint(joint).qposadr[0])
        data.qpos[dst : dst + 7] = scene.qpos[src : src + 7]
    gripper.set_joint_angles(data, HOME_Q_RAD, scene.gripper.aperture_range_m[1])
    mujoco.mj_forward(model, data)
    depth, pair = deepest_contact(model, data, [int(b) for b in gripper.body_ids])
    if depth > MAX_PENETRATION_M:
        raise SceneError(f"{scene.source}: the arm at home touches the scene (geoms {pair})")
    source = f"{scene.source} with the Jaco arm"
    t, body_ids, geom_object = settle_into_home_key(model, spec, data, names, source, max_settle_time_s)
    gripper.sync(data)
    return dataclasses.replace(
        scene,
        model=model,
        spec=spec,
        qpos=data.qpos.copy(),
        qvel=data.qvel.copy(),
        ctrl=data.ctrl.copy(),
        mocap_pos=data.mocap_pos.copy(),
        mocap_quat=data.mocap_quat.copy(),
        objects=spatial_object_infos(model, data, names, body_ids, geom_object),
        geom_object=geom_object,
        gripper=gripper,  # type: ignore[arg-type]  # the arm's index has the floating one's interface
        source=source,
        settle_time_s=t,
        robot=Robot.JACO,
        hand_scene=scene,
    )
