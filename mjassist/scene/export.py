"""A settled scene written back out as one MJCF file other tools can load.

The file is the scene's own spec (gripper, floor or table, cameras, objects with their meshes
inlined) with the settled state as a keyframe named ``settled``; MuJoCo loads it with
``MjModel.from_xml_path`` and ``mj_resetDataKeyframe(model, data, model.key("settled").id)``
restores the state the scene was settled to, in either world.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.errors import OutputError
from mjassist.outputs import atomic_path

SETTLED_KEY = "settled"


class _Settled(Protocol):
    spec: mujoco.MjSpec
    qpos: NDArray[np.float64]
    qvel: NDArray[np.float64]
    ctrl: NDArray[np.float64]

    def new_data(self) -> mujoco.MjData: ...


def scene_mjcf(scene: _Settled) -> str:
    """The scene as MJCF text with its settled state as the keyframe ``settled``."""
    spec = scene.spec.copy()
    for key in list(spec.keys):
        if key.name == SETTLED_KEY:
            spec.delete(key)
    data = scene.new_data()
    key = spec.add_key(name=SETTLED_KEY)
    key.qpos = scene.qpos.tolist()
    key.qvel = scene.qvel.tolist()
    key.ctrl = scene.ctrl.tolist()
    if data.mocap_pos.size:
        key.mpos = data.mocap_pos.ravel().tolist()
        key.mquat = data.mocap_quat.ravel().tolist()
    spec.compile()  # to_xml needs a compiled spec
    return _exact_key(spec.to_xml(), {"qpos": scene.qpos, "qvel": scene.qvel, "ctrl": scene.ctrl})


def _exact_key(xml: str, values: dict[str, NDArray[np.float64]]) -> str:
    """``xml`` with the ``settled`` key's vectors written in full (repr) precision: MuJoCo's
    writer rounds to about 6 digits, enough to move a settled prop by a micrometre."""
    root = ET.fromstring(xml)
    for key in root.iter("key"):
        if key.get("name") == SETTLED_KEY:
            for attr, vec in values.items():
                if vec.size:
                    key.set(attr, " ".join(repr(float(v)) for v in vec))
    return ET.tostring(root, encoding="unicode")


def write_scene_mjcf(scene: _Settled, path: str | Path) -> Path:
    """Write ``scene_mjcf(scene)`` to ``path`` atomically; OutputError if it cannot be written."""
    path = Path(path)
    text = scene_mjcf(scene)
    try:
        with atomic_path(path) as tmp:
            tmp.write_text(text)
    except OSError as err:
        raise OutputError(f"{path}: cannot be written: {err.strerror or err}") from err
    return path
