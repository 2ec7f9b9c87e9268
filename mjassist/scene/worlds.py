"""One entry point per scene source for both worlds: ``generate_scene`` and ``load_scene``.

``world="planar"`` gives a ``scene.Scene`` (the paper's x-z plane), ``world="spatial"`` a
``spatial_scene.SpatialScene`` (SE(3) over a table); the arguments mean the same in both.
"""

from __future__ import annotations

from pathlib import Path

from mjassist.names import Robot, World, check_robot
from mjassist.scene.scene import Scene
from mjassist.scene.spatial_scene import SpatialScene

AnyScene = Scene | SpatialScene


def generate_scene(
    seed: int,
    n_objects: int = 8,
    *,
    world: World | str = World.PLANAR,
    max_settle_time_s: float = 5.0,
    base_scene: str | Path | None = None,
    robot: Robot | str = Robot.FLOATING,
) -> AnyScene:
    """Procedural clutter of ``n_objects`` from ``seed`` in ``world`` (planar or spatial; in
    space the gripper carried by ``robot``, "floating" or "jaco")."""
    kind, carrier = World.parse(world), check_robot(world, robot)
    if kind is World.SPATIAL:
        return SpatialScene.generate(
            seed, n_objects, max_settle_time_s=max_settle_time_s, base_scene=base_scene
        ).with_robot(carrier)
    return Scene.generate(seed, n_objects, max_settle_time_s=max_settle_time_s, base_scene=base_scene)


def load_scene(
    path: str | Path,
    *,
    world: World | str = World.PLANAR,
    max_settle_time_s: float = 10.0,
    base_scene: str | Path | None = None,
    robot: Robot | str = Robot.FLOATING,
) -> AnyScene:
    """A user's MJCF file of objects (planar-constrained, or free-joint for ``spatial``),
    merged into the world's base scene and settled (in space with ``robot``)."""
    kind, carrier = World.parse(world), check_robot(world, robot)
    if kind is World.SPATIAL:
        return SpatialScene.from_mjcf(
            path, max_settle_time_s=max_settle_time_s, base_scene=base_scene
        ).with_robot(carrier)
    return Scene.from_mjcf(path, max_settle_time_s=max_settle_time_s, base_scene=base_scene)
