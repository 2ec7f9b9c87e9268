"""Depth cameras against known truth: mj_multiRay of the same pixels, the analytic surfaces of the
primitives, an invisible gripper, a removed table, seeded noise and dropout, and bad inputs."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import mjassist.resources as res
from mjassist.errors import InvalidArgumentError, InvalidTypeError, MjassistError
from mjassist.perception import depth
from mjassist.perception.depth import DEPTH_CAMERAS, PointCloud, depth_point_cloud, pixel_rays

SPHERE, BOX, CYLINDER, CAPSULE = (
    mujoco.mjtGeom.mjGEOM_SPHERE,
    mujoco.mjtGeom.mjGEOM_BOX,
    mujoco.mjtGeom.mjGEOM_CYLINDER,
    mujoco.mjtGeom.mjGEOM_CAPSULE,
)
# Realistic graspable sizes: (type, MuJoCo size, position m, xyz Euler angles deg). Fixed bodies,
# so mj_forward places them exactly; the sphere and cylinders rest on the table (z = 0).
CLUTTER = (
    (SPHERE, (0.03, 0, 0), (0.0, 0.0, 0.03), (0, 0, 0)),
    (BOX, (0.03, 0.02, 0.03), (0.13, 0.06, 0.03), (0, 0, 30)),
    (CYLINDER, (0.025, 0.05, 0), (-0.13, 0.06, 0.025), (90, 0, 30)),
    (CAPSULE, (0.02, 0.03, 0), (-0.1, -0.1, 0.06), (20, 60, 30)),
    (CYLINDER, (0.02, 0.04, 0), (0.12, -0.1, 0.04), (0, 0, 0)),
)
TOP_SPHERE = (0.0, 0.0, 0.14)  # where the gripper hangs: above the sphere, in every camera's view


@dataclass(frozen=True)
class World:
    model: mujoco.MjModel
    data: mujoco.MjData
    geom_object: np.ndarray  # (ngeom,) object index per geom, -1 for table, floor and gripper
    object_geoms: np.ndarray  # (k,) geom id of object k


def _quat(euler_deg: tuple[float, float, float]) -> np.ndarray:
    return np.roll(Rotation.from_euler("xyz", euler_deg, degrees=True).as_quat(), 1)  # (w, x, y, z)


def _gripper_root(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """The world's child body holding the gripper's geoms (groups 2-3), whatever it is called."""
    for body in spec.worldbody.bodies:
        stack = [body]
        while stack:
            b = stack.pop()
            if any(g.group >= 2 for g in b.geoms):
                return body
            stack.extend(b.bodies)
    raise AssertionError("the spatial scene has no gripper geoms (groups 2-3)")


def build_world(objects=CLUTTER, gripper_pos=TOP_SPHERE) -> World:
    """The shipped spatial scene with ``objects`` fixed on the table and the gripper at
    ``gripper_pos`` (m), forwarded."""
    spec = mujoco.MjSpec.from_file(str(res.model_file(res.SPATIAL_SCENE)))
    _gripper_root(spec).pos = gripper_pos
    for i, (kind, size, pos, euler) in enumerate(objects):
        body = spec.worldbody.add_body(name=f"object{i}", pos=pos, quat=_quat(euler))
        body.add_geom(name=f"object{i}", type=kind, size=size, group=0)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ids = np.array([model.geom(f"object{i}").id for i in range(len(objects))])
    geom_object = np.full(model.ngeom, -1, np.int64)
    geom_object[ids] = np.arange(len(objects))
    return World(model, data, geom_object, ids)


def signed_distance(model: mujoco.MjModel, data: mujoco.MjData, geom: int, p: np.ndarray) -> np.ndarray:
    """(n,) signed distance (m, positive outside) of world points p (n, 3) to primitive ``geom``."""
    q = (p - data.geom_xpos[geom]) @ data.geom_xmat[geom].reshape(3, 3)  # the geom's frame
    s = model.geom_size[geom]
    kind = model.geom_type[geom]
    if kind == SPHERE:
        return np.linalg.norm(q, axis=1) - s[0]
    if kind == CAPSULE:
        q = q.copy()
        q[:, 2] -= np.clip(q[:, 2], -s[1], s[1])
        return np.linalg.norm(q, axis=1) - s[0]
    if kind == BOX:
        d = np.abs(q) - s
    elif kind == CYLINDER:
        d = np.stack([np.linalg.norm(q[:, :2], axis=1) - s[0], np.abs(q[:, 2]) - s[1]], -1)
    else:
        raise AssertionError(f"no distance for geom type {kind}")
    return np.linalg.norm(np.maximum(d, 0.0), axis=1) + np.minimum(d.max(1), 0.0)


def surface_distance(model: mujoco.MjModel, data: mujoco.MjData, geom: int, p: np.ndarray) -> np.ndarray:
    """(n,) distance (m) of world points p (n, 3) to primitive ``geom``'s true surface."""
    return np.abs(signed_distance(model, data, geom, p))


@functools.cache
def world() -> World:
    return build_world()


@pytest.fixture(scope="module")
def renderer():
    with depth.depth_renderer(world().model) as r:
        yield r


@pytest.fixture(scope="module")
def cloud(renderer) -> PointCloud:
    w = world()
    return depth_point_cloud(w.model, w.data, geom_object=w.geom_object, renderer=renderer)


def project(model, data, camera: str, p: np.ndarray, width=320, height=240) -> np.ndarray:
    """(n, 2) sub-pixel (row, col) of world points in ``camera``'s image (pixel centres at .0)."""
    cam = model.camera(camera).id
    local = (p - data.cam_xpos[cam]) @ data.cam_xmat[cam].reshape(3, 3)
    f = 0.5 * height / np.tan(np.deg2rad(model.cam_fovy[cam]) / 2)
    col = f * local[:, 0] / -local[:, 2] + width / 2 - 0.5
    row = height / 2 - 0.5 - f * local[:, 1] / -local[:, 2]
    return np.stack([row, col], -1)


def cast(model, data, origins, directions, groups=(0, 1)) -> tuple[np.ndarray, np.ndarray]:
    """mj_multiRay from one camera: (m,) hit geom (-1 none) and (m,) distance."""
    geomgroup = np.zeros(6, np.uint8)
    geomgroup[list(groups)] = 1
    n = len(directions)
    geom, dist = np.full(n, -1, np.int32), np.full(n, -1.0)
    mujoco.mj_multiRay(
        model, data, origins[0], directions.ravel(), geomgroup, 1, -1, geom, dist, None, n, 10.0
    )
    return geom, dist


def test_points_match_multiray_hits_of_the_same_pixels(cloud: PointCloud) -> None:
    w = world()
    errors = []
    for k, name in enumerate(DEPTH_CAMERAS):
        mine = cloud.points[cloud.camera_id == k]
        pix = project(w.model, w.data, name, mine)
        # Back-projection is exact: every point projects onto a pixel centre.
        np.testing.assert_allclose(pix, np.round(pix), atol=1e-6)
        origins, directions, pixel = pixel_rays(w.model, w.data, name, 320, 240)
        flat = np.round(pix).astype(int) @ np.array([320, 1])
        np.testing.assert_array_equal(pixel[flat], np.round(pix))
        geom, dist = cast(w.model, w.data, origins[flat], directions[flat])
        assert (geom >= 0).all()
        hits = origins[flat] + dist[:, None] * directions[flat]
        errors.append(np.linalg.norm(mine - hits, axis=1))
    err = np.concatenate(errors)
    assert len(err) > 5000
    assert np.percentile(err, 99) < 5e-4
    assert np.mean(err < 5e-4) > 0.998  # the rest: silhouette pixels, sub-pixel edge disagreement


def test_every_point_lies_on_its_geoms_surface(cloud: PointCloud) -> None:
    w = world()
    assert np.isin(cloud.geom_id, w.object_geoms).all()
    np.testing.assert_array_equal(cloud.object_id, w.geom_object[cloud.geom_id])
    for geom in w.object_geoms:
        mine = cloud.geom_id == geom
        assert mine.sum() > 200  # every object is seen
        assert surface_distance(w.model, w.data, geom, cloud.points[mine]).max() < 5e-4


def test_gripper_in_view_is_invisible_and_the_table_is_removed(renderer, cloud: PointCloud) -> None:
    w = world()
    gripper = np.flatnonzero(w.model.geom_group >= 2)
    # The gripper is in view: rays that see groups 2-3 hit it in the top camera's image ...
    origins, directions, _ = pixel_rays(w.model, w.data, "depth_top", 320, 240, stride=2)
    geom, _ = cast(w.model, w.data, origins, directions, groups=(0, 1, 2, 3))
    assert np.isin(geom, gripper).sum() > 20
    # ... yet never in the cloud, which equals the cloud of a world with the gripper far away.
    assert not np.isin(cloud.geom_id, gripper).any()
    away = build_world(gripper_pos=(0.0, 0.0, 3.0))
    with depth.depth_renderer(away.model) as r:
        clear = depth_point_cloud(away.model, away.data, renderer=r)
    np.testing.assert_array_equal(cloud.points, clear.points)
    table = [w.model.geom("table").id, w.model.geom("floor").id]
    assert not np.isin(cloud.geom_id, table).any()
    assert cloud.points[:, 2].min() >= 0.002
    assert cloud.camera_names == DEPTH_CAMERAS
    np.testing.assert_allclose(cloud.camera_positions[0], w.model.camera("depth_top").pos)


def test_a_raised_support_height_cuts_points_below_it(renderer) -> None:
    w = world()
    cut = depth_point_cloud(w.model, w.data, renderer=renderer, support_z_m=0.03, support_tolerance_m=0.0)
    assert cut.points[:, 2].min() >= 0.03
    assert len(cut) > 1000


@functools.cache
def floating_sphere() -> World:
    """One 3 cm sphere clear of the table, so no noisy table point can sit near it."""
    return build_world(objects=((SPHERE, (0.03, 0, 0), (0.0, 0.0, 0.1), (0, 0, 0)),), gripper_pos=(0, 0, 3))


def test_range_noise_is_seeded_along_rays_with_the_stated_std() -> None:
    w = floating_sphere()
    with depth.depth_renderer(w.model) as r:
        noisy = [
            depth_point_cloud(w.model, w.data, renderer=r, range_noise_m=1e-3, rng=np.random.default_rng(s))
            for s in (5, 5, 6)
        ]
    np.testing.assert_array_equal(noisy[0].points, noisy[1].points)
    assert not np.array_equal(noisy[0].points, noisy[2].points)
    c = noisy[0]
    on = c.geom_id == w.object_geoms[0]
    o = c.camera_positions[c.camera_id[on]]
    rel = c.points[on] - o
    r_meas = np.linalg.norm(rel, axis=1)
    u = rel / r_meas[:, None]
    # The true range along each (unchanged) ray: the near root of |o + t u - centre| = rho.
    oc = o - w.data.geom_xpos[w.object_geoms[0]]
    b = np.einsum("ni,ni->n", u, oc)
    t = -b - np.sqrt(b * b - (np.einsum("ni,ni->n", oc, oc) - 0.03**2))
    err = r_meas - t
    assert on.sum() > 1000
    assert abs(err.mean()) < 1.5e-4
    assert 0.9e-3 < err.std() < 1.1e-3


def test_dropout_removes_the_stated_fraction_of_the_same_points(renderer) -> None:
    w = world()
    clean = depth_point_cloud(w.model, w.data, renderer=renderer)
    a = depth_point_cloud(w.model, w.data, renderer=renderer, dropout=0.3, rng=np.random.default_rng(1))
    b = depth_point_cloud(w.model, w.data, renderer=renderer, dropout=0.3, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(a.points, b.points)
    assert abs(len(a) / len(clean) - 0.7) < 0.02
    # The kept points are clean points, untouched.
    kept = {tuple(p) for p in clean.points}
    assert all(tuple(p) in kept for p in a.points)


@pytest.mark.parametrize("kwargs", [{"range_noise_m": 1e-3}, {"dropout": 0.1}, {"dropout": 0.1, "rng": 0}])
def test_noise_and_dropout_need_a_generator(renderer, kwargs) -> None:
    w = world()
    with pytest.raises(MjassistError, match=r"np\.random\.Generator"):
        depth_point_cloud(w.model, w.data, renderer=renderer, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"cameras": ("depth_top", "nope")}, InvalidArgumentError, r"unknown camera 'nope'.*'depth_front'"),
        ({"cameras": "depth_top"}, InvalidTypeError, "sequence of camera names"),
        ({"cameras": ()}, InvalidTypeError, "non-empty"),
        ({"cameras": ("depth_top", "depth_top")}, InvalidArgumentError, "repeat"),
        ({"cameras": ("depth_top", 3)}, InvalidTypeError, "by name"),
        ({"width": 5000}, InvalidArgumentError, r"width must be in \[1, 1280\]"),
        ({"height": 0}, InvalidArgumentError, r"height must be in \[1, 960\]"),
        ({"width": 320.0}, InvalidTypeError, "int number of pixels"),
        ({"range_noise_m": -1e-3}, InvalidArgumentError, r"range_noise_m must be in \[0.0, 0.05\]"),
        ({"dropout": 1.5}, InvalidArgumentError, r"dropout must be in \[0.0, 1.0\]"),
        ({"support_z_m": float("nan")}, InvalidArgumentError, "support_z_m must be finite"),
        ({"support_tolerance_m": -1.0}, InvalidArgumentError, r"support_tolerance_m must be in \[0.0, 0.1\]"),
        ({"geom_object": np.zeros(3, int)}, InvalidArgumentError, r"geom_object must be \(\d+,\) ints"),
        ({"geom_object": "x"}, InvalidArgumentError, "geom_object must be"),
        ({"renderer": "r"}, InvalidTypeError, "mujoco.Renderer"),
    ],
)
def test_bad_arguments_name_what_is_valid(kwargs, error, match) -> None:
    w = world()
    with pytest.raises(error, match=match):
        depth_point_cloud(w.model, w.data, **kwargs)


def test_a_renderer_of_another_size_or_model_is_refused(renderer) -> None:
    w = world()
    with pytest.raises(
        InvalidArgumentError, match=r"renderer is 320x240 pixels but width x height is 160x120"
    ):
        depth_point_cloud(w.model, w.data, width=160, height=120, renderer=renderer)
    other = floating_sphere()
    with pytest.raises(InvalidArgumentError, match="made for this model"):
        depth_point_cloud(other.model, other.data, renderer=renderer)


def test_pixel_rays_are_unit_and_strided() -> None:
    w = world()
    origins, directions, pixel = pixel_rays(w.model, w.data, "depth_front", 320, 240, stride=4)
    assert directions.shape == (80 * 60, 3) and origins.shape == (80 * 60, 3)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert pixel[:, 0].max() == 236 and pixel[:, 1].max() == 316
    # The central ray is (nearly) the optical axis, -z of the camera.
    axis = -w.data.cam_xmat[w.model.camera("depth_front").id].reshape(3, 3)[:, 2]
    assert np.degrees(np.arccos(directions @ axis).min()) < 0.2
    with pytest.raises(InvalidArgumentError, match="stride must be an int >= 1"):
        pixel_rays(w.model, w.data, "depth_front", 320, 240, stride=0)
    with pytest.raises(InvalidArgumentError, match=r"the model's cameras: \['overview', 'depth_top'"):
        pixel_rays(w.model, w.data, "front", 320, 240)


def test_point_cloud_validates_its_shapes() -> None:
    ok = dict(
        points=np.zeros((2, 3)),
        camera_id=np.zeros(2, np.int64),
        camera_names=("a",),
        camera_positions=np.zeros((1, 3)),
        geom_id=np.zeros(2, np.int64),
        object_id=np.zeros(2, np.int64),
    )
    assert len(PointCloud(**ok)) == 2
    for change, match in [
        ({"points": np.zeros((2, 2))}, "points must have shape"),
        ({"camera_positions": np.zeros((2, 3))}, "camera_positions must have shape"),
        ({"geom_id": np.zeros(3, np.int64)}, "geom_id must be"),
        ({"camera_id": np.array([0, 1])}, "camera_id must index"),
        ({"points": np.full((2, 3), np.nan)}, "finite"),
    ]:
        with pytest.raises(MjassistError, match=match):
            PointCloud(**{**ok, **change})
