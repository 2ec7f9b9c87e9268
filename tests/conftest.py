"""Shared fixtures. Scenes are cached per session: generating one takes ~0.2 s."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; before mujoco is first imported

import functools

import pytest

import mjassist as mja


@pytest.fixture(autouse=True, scope="session")
def _no_held_out_scenes():
    """Tests never see a held-out scene: generating one fails the test (workers forked from this
    process inherit the guard)."""
    from mjassist.experiment.seeds import TEST
    from mjassist.scene.scene import Scene
    from mjassist.scene.spatial_scene import SpatialScene

    originals = {kind: kind.__dict__["generate"] for kind in (Scene, SpatialScene)}

    def guard(original):
        def guarded(cls, seed, *args, **kwargs):
            if seed in TEST:
                raise AssertionError(f"a test generated held-out scene {seed}: use development seeds")
            return original.__func__(cls, seed, *args, **kwargs)

        return classmethod(guarded)

    for kind, original in originals.items():
        kind.generate = guard(original)
    yield
    for kind, original in originals.items():
        kind.generate = original


@functools.cache
def generated(seed: int, n_objects: int = 8) -> mja.Scene:
    return mja.Scene.generate(seed, n_objects)


@pytest.fixture
def scene0() -> mja.Scene:
    return generated(0)


USER_SCENE = """
<mujoco>
  <asset>
    <mesh name="hexagon" vertex="{hexagon}"/>
  </asset>
  <worldbody>
    <body name="block" pos="-0.15 0 0.04">
      <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/>
      <joint type="hinge" axis="0 -1 0"/>
      <geom type="box" size="0.03 0.02 0.04" rgba="0.9 0.5 0.2 1"/>
    </body>
    <body name="wheel" pos="0.0 0 0.03">
      <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/>
      <joint type="hinge" axis="0 1 0"/>
      <geom type="cylinder" size="0.03 0.02" euler="90 0 0" rgba="0.3 0.6 0.9 1"/>
    </body>
    <body name="nut" pos="0.15 0 0.03">
      <joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/>
      <joint type="hinge" axis="0 -1 0"/>
      <geom type="mesh" mesh="hexagon" rgba="0.5 0.8 0.4 1"/>
    </body>
  </worldbody>
</mujoco>
"""


def hexagon_vertices(radius: float = 0.03, half_depth: float = 0.02) -> str:
    import numpy as np

    a = np.arange(6) * np.pi / 3.0
    ring = np.stack([radius * np.cos(a), radius * np.sin(a)], -1)
    verts = [(x, y, z) for y in (-half_depth, half_depth) for x, z in ring]
    return " ".join(f"{v:.6f}" for p in verts for v in p)


@pytest.fixture
def user_scene_file(tmp_path):
    path = tmp_path / "objects.xml"
    path.write_text(USER_SCENE.format(hexagon=hexagon_vertices()))
    return path
