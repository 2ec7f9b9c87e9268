"""Find the files that ship inside the package (``mjassist.models``), never by repository paths."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from mjassist.errors import InvalidArgumentError

# One folder per model, as mujoco_menagerie does: the robot's MJCF and a scene that includes it.
PLANAR_GRIPPER = "planar_gripper/gripper.xml"
PLANAR_SCENE = "planar_gripper/scene.xml"
SPATIAL_GRIPPER = "spatial_gripper/gripper.xml"
SPATIAL_SCENE = "spatial_gripper/scene.xml"


def models_dir() -> Path:
    """The installed ``models/`` folder as a real directory (MJCF includes need one)."""
    root = files("mjassist.models")
    path = Path(str(root))
    if not path.is_dir():
        raise FileNotFoundError(
            f"mjassist's models folder is not a directory on disk ({root!r}); install mjassist "
            "unzipped (pip installs it so by default)"
        )
    return path


def model_file(name: str) -> Path:
    """Path of a shipped model file, e.g. ``model_file(PLANAR_SCENE)``."""
    path = models_dir() / name
    if not path.is_file():
        root = models_dir()
        available = sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.suffix in {".xml", ".npz"})
        raise InvalidArgumentError(f"no shipped model file {name!r}; available: {available}")
    return path


def offscreen_size() -> tuple[int, int]:
    """(width, height) in pixels of the shipped scene's offscreen buffer, the largest frame any
    renderer of a mjassist scene can make; read from ``scene.xml`` without compiling it."""
    import xml.etree.ElementTree as ET

    node = ET.parse(model_file(PLANAR_SCENE)).getroot().find("visual/global")
    if node is None:
        return 640, 480  # MuJoCo's default offscreen buffer
    return int(node.get("offwidth", 640)), int(node.get("offheight", 480))
