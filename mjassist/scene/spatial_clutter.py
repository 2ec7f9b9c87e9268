"""Spatial clutter: props placed on the table touching, stacked or leaning, from a seed.

Each prop is lowered straight down at its (x, y) and orientation onto the table and the props
already placed, with MuJoCo's signed geom distance (``mj_geomDistance``) as a conservative step
("sphere tracing", as the planar placer does), so it starts resting on something without
overlap; physics then settles the lot.
"""

from __future__ import annotations

from enum import StrEnum

import mujoco
import numpy as np

from mjassist.arrays import FloatArray, IntArray
from mjassist.errors import SceneError
from mjassist.scene.spatial_objects import SpatialPropSpec, rest_quaternion

WORKSPACE_HALF_X_M = 0.25  # props are placed with x in [-0.25, 0.25] ...
WORKSPACE_HALF_Y_M = 0.18  # ... and y in [-0.18, 0.18]
MAX_TOP_HEIGHT_M = 0.18  # nothing may start higher: the gripper waits with its TCP at 0.30
DROP_START_HEIGHT_M = 0.40
PLACEMENT_GAP_M = 5e-4  # props are released this far above what they land on
PLACEMENT_TRIES = 40
_UNIT_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


class Arrangement(StrEnum):
    TABLE = "table"
    TOUCHING = "touching"
    STACKED = "stacked"
    LEANING = "leaning"


ARRANGEMENT_P = {
    Arrangement.TABLE: 0.4,
    Arrangement.TOUCHING: 0.25,
    Arrangement.STACKED: 0.2,
    Arrangement.LEANING: 0.15,
}


class SpatialPlacer:
    """Places props one by one in a compiled model whose props are parked out of the way."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        qpos_adr: list[int],  # per prop, the qpos address of its free joint
        geom_ids: list[IntArray],  # per prop, its geoms
        support_geoms: list[int],  # the table (and anything else fixed the props may land on)
    ) -> None:
        self.model, self.data = model, data
        self.qpos_adr, self.geom_ids, self.support_geoms = qpos_adr, geom_ids, support_geoms
        self.placed: list[int] = []

    def _set(self, i: int, pos: FloatArray, quat: FloatArray) -> None:
        a = self.qpos_adr[i]
        self.data.qpos[a : a + 3] = pos
        self.data.qpos[a + 3 : a + 7] = quat
        mujoco.mj_kinematics(self.model, self.data)

    def _clearance(self, i: int) -> float:
        """Smallest signed distance from prop i to the supports and every placed prop, m."""
        others = [*self.support_geoms, *[g for j in self.placed for g in self.geom_ids[j]]]
        best = np.inf
        for g in self.geom_ids[i]:
            for h in others:
                best = min(best, mujoco.mj_geomDistance(self.model, self.data, int(g), int(h), 1.0, None))
        return float(best)

    def drop(self, i: int, x: float, y: float, quat: FloatArray) -> FloatArray | None:
        """Lower prop i at (x, y) with orientation ``quat`` until it is ``PLACEMENT_GAP_M``
        above something. Returns its (3,) position, or None if it would start overlapping."""
        pos = np.array([x, y, DROP_START_HEIGHT_M])
        for _ in range(200):
            self._set(i, pos, quat)
            clearance = self._clearance(i)
            if clearance < 0.0:
                return None
            if clearance <= 2.0 * PLACEMENT_GAP_M:
                return pos
            # Euclidean clearance never exceeds the vertical gap, so this step cannot overshoot.
            pos[2] -= clearance - PLACEMENT_GAP_M
        return pos

    def corners_world(self, i: int) -> FloatArray:
        """(8 * n_geoms, 3) world corners of prop i's geoms' bounding boxes."""
        out = []
        for g in self.geom_ids[i]:
            c, h = self.model.geom_aabb[g, :3], self.model.geom_aabb[g, 3:]
            corners = c + h * _UNIT_CORNERS
            out.append(corners @ self.data.geom_xmat[g].reshape(3, 3).T + self.data.geom_xpos[g])
        return np.concatenate(out)

    def centre(self, i: int) -> FloatArray:
        """(3,) world position of prop i's body."""
        a = self.qpos_adr[i]
        return np.array(self.data.qpos[a : a + 3])


def _tilt(quat: FloatArray, axis_world: FloatArray, angle: float) -> FloatArray:
    """``quat`` turned by ``angle`` about the world ``axis_world``."""
    turn, out = np.zeros(4), np.zeros(4)
    mujoco.mju_axisAngle2Quat(turn, axis_world, angle)
    mujoco.mju_mulQuat(out, turn, quat)
    return out


def _propose(
    rng: np.random.Generator, placer: SpatialPlacer, prop: SpatialPropSpec
) -> tuple[float, float, FloatArray]:
    """An (x, y, quat) to drop the next prop at, by a randomly chosen arrangement."""
    kinds = list(ARRANGEMENT_P)
    p = np.array(list(ARRANGEMENT_P.values()))
    kind = Arrangement.TABLE if not placer.placed else kinds[int(rng.choice(len(kinds), p=p / p.sum()))]
    quat = rest_quaternion(rng, prop)
    r = prop.bounding_radius
    hx, hy = WORKSPACE_HALF_X_M - r, WORKSPACE_HALF_Y_M - r
    if kind is Arrangement.TABLE:
        return float(rng.uniform(-hx, hx)), float(rng.uniform(-hy, hy)), quat
    j = int(rng.choice(placer.placed))
    centre = placer.centre(j)
    corners = placer.corners_world(j)
    reach = float(np.max(np.linalg.norm(corners[:, :2] - centre[:2], axis=1)))
    heading = rng.uniform(-np.pi, np.pi)
    direction = np.array([np.cos(heading), np.sin(heading)])
    if kind is Arrangement.TOUCHING:
        # Next to j: as close as the two props' horizontal extents allow, so they often touch.
        xy = centre[:2] + direction * (0.8 * reach + 0.8 * r)
    elif kind is Arrangement.STACKED:
        xy = centre[:2] + direction * rng.uniform(0.0, 0.3) * reach
    else:  # leaning: tilted toward the neighbour, its foot a little away from it
        xy = centre[:2] + direction * (reach + 0.7 * r)
        axis = np.array([-direction[1], direction[0], 0.0])  # tips the top toward j
        quat = _tilt(quat, axis, -float(rng.uniform(0.25, 0.5)))
    return float(np.clip(xy[0], -hx, hx)), float(np.clip(xy[1], -hy, hy)), quat


def place_spatial_props(
    rng: np.random.Generator, placer: SpatialPlacer, props: list[SpatialPropSpec]
) -> None:
    """Place every prop in turn. Raises SceneError if one never fits below the height limit."""
    for i, prop in enumerate(props):
        for _ in range(PLACEMENT_TRIES):
            x, y, quat = _propose(rng, placer, prop)
            pos = placer.drop(i, x, y, quat)
            if pos is not None and placer.corners_world(i)[:, 2].max() <= MAX_TOP_HEIGHT_M:
                break
        else:
            raise SceneError(
                f"could not place object {i + 1} of {len(props)} below {MAX_TOP_HEIGHT_M} m in "
                f"{PLACEMENT_TRIES} tries; use fewer objects"
            )
        placer.placed.append(i)
