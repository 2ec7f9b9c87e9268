"""Procedural clutter: props sampled from a seed and placed touching, stacked or leaning.

Placement drops each prop straight down onto the floor and the props already placed, using
MuJoCo's own signed geom distance (``mj_geomDistance``) as a conservative step ("sphere
tracing"), so props start out resting on something without overlap; physics then settles them.
"""

from __future__ import annotations

from enum import StrEnum

import mujoco
import numpy as np

from mjassist.errors import SceneError
from mjassist.scene.objects import PropSpec, ShapeKind, stable_face_angles

WORKSPACE_HALF_WIDTH_M = 0.30  # props are placed with x in [-0.30, 0.30]
MAX_TOP_HEIGHT_M = 0.20  # nothing may start higher: the gripper waits with its TCP at 0.30
DROP_START_HEIGHT_M = 0.45
PLACEMENT_GAP_M = 5e-4  # props are released this far above what they land on
PLACEMENT_TRIES = 40
_UNIT_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


class Arrangement(StrEnum):
    FLOOR = "floor"
    TOUCHING = "touching"
    STACKED = "stacked"
    LEANING = "leaning"


ARRANGEMENT_P = {
    Arrangement.FLOOR: 0.35,
    Arrangement.TOUCHING: 0.25,
    Arrangement.STACKED: 0.25,
    Arrangement.LEANING: 0.15,
}


class Placer:
    """Places props one by one in a compiled model whose props are parked out of the way."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        qpos_adr: np.ndarray,  # (n, 3) qpos addresses of each prop's x, z, theta
        geom_ids: list[np.ndarray],  # per prop, its geoms
        floor_geom: int,
    ) -> None:
        self.model, self.data = model, data
        self.qpos_adr, self.geom_ids, self.floor_geom = qpos_adr, geom_ids, floor_geom
        self.placed: list[int] = []

    def _set(self, i: int, pose: np.ndarray) -> None:
        self.data.qpos[self.qpos_adr[i]] = pose
        mujoco.mj_kinematics(self.model, self.data)

    def _clearance(self, i: int) -> float:
        """Smallest signed distance from prop i to the floor and every placed prop, m."""
        others = [self.floor_geom, *[g for j in self.placed for g in self.geom_ids[j]]]
        best = np.inf
        for g in self.geom_ids[i]:
            for h in others:
                best = min(best, mujoco.mj_geomDistance(self.model, self.data, int(g), int(h), 1.0, None))
        return float(best)

    def drop(self, i: int, x: float, theta: float) -> np.ndarray | None:
        """Lower prop i at (x, theta) until it is ``PLACEMENT_GAP_M`` above something.

        Returns its pose, or None if it would start overlapping (e.g. wedged under a prop)."""
        pose = np.array([x, DROP_START_HEIGHT_M, theta])
        for _ in range(200):
            self._set(i, pose)
            clearance = self._clearance(i)
            if clearance < 0.0:
                return None
            if clearance <= 2.0 * PLACEMENT_GAP_M:
                return pose
            # Euclidean clearance never exceeds the vertical gap, so this step cannot overshoot.
            pose[1] -= clearance - PLACEMENT_GAP_M
        return pose

    def _box_corners_world(self, i: int) -> np.ndarray:
        """(8 * n_geoms, 3) world corners of prop i's geoms' bounding boxes."""
        out = []
        for g in self.geom_ids[i]:
            # geom_aabb is (centre, half size) in the geom frame; rotate its corners to the world.
            c, h = self.model.geom_aabb[g, :3], self.model.geom_aabb[g, 3:]
            corners = c + h * _UNIT_CORNERS
            out.append(corners @ self.data.geom_xmat[g].reshape(3, 3).T + self.data.geom_xpos[g])
        return np.concatenate(out)

    def top_height(self, i: int) -> float:
        """Highest world z of prop i's bounding boxes, m."""
        return float(self._box_corners_world(i)[:, 2].max())

    def extent_x(self, i: int) -> tuple[float, float]:
        """World x-interval of prop i's bounding boxes, m."""
        xs = self._box_corners_world(i)[:, 0]
        return float(xs.min()), float(xs.max())


def _initial_theta(rng: np.random.Generator, prop: PropSpec) -> float:
    if prop.shape is ShapeKind.BOX:
        return float(rng.choice([0.0, np.pi / 2.0], p=[0.75, 0.25]))  # upright or on its side
    if prop.shape is ShapeKind.POLYGON:
        faces = stable_face_angles(prop.outline_body)
        if len(faces):
            return float(rng.choice(faces))
    return float(rng.uniform(-np.pi, np.pi))


def _propose(rng: np.random.Generator, placer: Placer, prop: PropSpec) -> tuple[float, float]:
    """An (x, theta) to drop the next prop at, by a randomly chosen arrangement."""
    arrangements = list(ARRANGEMENT_P)
    p = np.array(list(ARRANGEMENT_P.values()))
    kind = Arrangement.FLOOR if not placer.placed else rng.choice(arrangements, p=p / p.sum())
    theta = _initial_theta(rng, prop)
    half = prop.half_width if abs(np.sin(theta)) < 0.5 else prop.bounding_radius
    if kind is Arrangement.FLOOR:
        return float(rng.uniform(-WORKSPACE_HALF_WIDTH_M + half, WORKSPACE_HALF_WIDTH_M - half)), theta
    j = int(rng.choice(placer.placed))
    lo, hi = placer.extent_x(j)
    side = rng.choice([-1.0, 1.0])
    if kind is Arrangement.TOUCHING:
        x = (hi + half + PLACEMENT_GAP_M) if side > 0 else (lo - half - PLACEMENT_GAP_M)
    elif kind is Arrangement.STACKED:
        x = (lo + hi) / 2.0 + rng.uniform(-0.3, 0.3) * (hi - lo) / 2.0
    else:  # leaning: tilted toward the neighbour, its foot a little away from it
        theta = float(side * rng.uniform(0.25, 0.55))
        x = (hi + 0.8 * half) if side > 0 else (lo - 0.8 * half)
    return float(np.clip(x, -WORKSPACE_HALF_WIDTH_M + half, WORKSPACE_HALF_WIDTH_M - half)), theta


def place_props(rng: np.random.Generator, placer: Placer, props: list[PropSpec]) -> np.ndarray:
    """Place every prop; returns their (n, 3) start poses. Raises SceneError if one never fits."""
    poses = np.zeros((len(props), 3))
    for i, prop in enumerate(props):
        for _ in range(PLACEMENT_TRIES):
            x, theta = _propose(rng, placer, prop)
            pose = placer.drop(i, x, theta)
            if pose is not None and placer.top_height(i) <= MAX_TOP_HEIGHT_M:
                break
        else:
            raise SceneError(
                f"could not place object {i + 1} of {len(props)} below {MAX_TOP_HEIGHT_M} m in "
                f"{PLACEMENT_TRIES} tries; use fewer objects"
            )
        poses[i] = pose
        placer.placed.append(i)
    return poses
