"""Users' scene files: non-finite numbers, MuJoCo's own rejections, overlaps and settle advice.

Every bad file must raise ``SceneFileError`` with one line naming the file, the body and the
field (or both bodies). Non-finite numbers are loaded in a subprocess, because before the check
``pos="nan 0 0.1"`` crashed the interpreter in ``mj_forward``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest
from conftest import USER_SCENE, generated, hexagon_vertices

import mjassist as mja
from mjassist.scene.physics import NotSettledError, settle

SCENE = USER_SCENE.format(hexagon=hexagon_vertices())
BLOCK_POS = 'pos="-0.15 0 0.04"'
BLOCK_GEOM = '<geom type="box" size="0.03 0.02 0.04"'
BLOCK_JOINT = '<joint type="slide" axis="1 0 0"/>'


def variant(old: str, new: str) -> str:
    """The fixture's 3-object scene with its first ``old`` replaced by ``new``."""
    assert old in SCENE, old
    return SCENE.replace(old, new, 1)


def write(tmp_path: Path, text: str, name: str = "objects.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def planar_body(name: str, pos: str, geom: str) -> str:
    return (
        f'<body name="{name}" pos="{pos}"><joint type="slide" axis="1 0 0"/>'
        f'<joint type="slide" axis="0 0 1"/><joint type="hinge" axis="0 -1 0"/>{geom}</body>'
    )


def scene_of(*bodies: str) -> str:
    return f"<mujoco><worldbody>{''.join(bodies)}</worldbody></mujoco>"


# -- NaN and inf -----------------------------------------------------------------------------

# id: (old, new, what the message must name)
NON_FINITE = {
    "pos-nan": (BLOCK_POS, 'pos="nan 0 0.1"', ["body 'block'", "field 'pos'", "holds nan"]),
    "pos-inf": (BLOCK_POS, 'pos="-0.15 0 inf"', ["body 'block'", "field 'pos'", "holds inf"]),
    "quat": (BLOCK_POS, BLOCK_POS + ' quat="1 0 nan 0"', ["body 'block'", "field 'quat'"]),
    "euler": (BLOCK_POS, BLOCK_POS + ' euler="0 -inf 0"', ["body 'block'", "field 'euler'", "-inf"]),
    "size": (BLOCK_GEOM, '<geom type="box" size="0.03 nan 0.04"', ["body 'block' geom 0", "field 'size'"]),
    # MuJoCo takes a NaN geom mass as "unset" and silently uses the density instead.
    "geom-mass": (BLOCK_GEOM, BLOCK_GEOM + ' mass="nan"', ["body 'block' geom 0", "field 'mass'"]),
    "friction": (BLOCK_GEOM, BLOCK_GEOM + ' friction="inf 0.005 0.0001"', ["geom 0", "field 'friction'"]),
    "inertial-mass": (
        BLOCK_GEOM,
        '<inertial pos="0 0 0" mass="inf" diaginertia="1e-4 1e-4 1e-4"/>' + BLOCK_GEOM,
        ["body 'block' inertial", "field 'mass'", "holds inf"],
    ),
    "diaginertia": (
        BLOCK_GEOM,
        '<inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 nan 1e-4"/>' + BLOCK_GEOM,
        ["body 'block' inertial", "field 'diaginertia'"],
    ),
    "damping": (BLOCK_JOINT, '<joint type="slide" axis="1 0 0" damping="nan"/>', ["joint 0", "'damping'"]),
    # Checked before planarity: the message is about the NaN, not about a tilted axis.
    "axis": (BLOCK_JOINT, '<joint type="slide" axis="1 nan 0"/>', ["body 'block' joint 0", "field 'axis'"]),
    "mesh-vertex": ('vertex="0.030000', 'vertex="nan', ["mesh 'hexagon'", "field 'vertex'"]),
    "site": (
        '<geom type="cylinder"',
        '<site pos="0 0 nan"/><geom type="cylinder"',
        ["body 'wheel' site 0", "field 'pos'"],
    ),
    "child-body": (
        BLOCK_GEOM,
        '<body name="cap" pos="0 nan 0.05"><geom size="0.01"/></body>' + BLOCK_GEOM,
        ["body 'cap'", "field 'pos'"],
    ),
    "default": ("<asset>", '<default><geom density="nan"/></default><asset>', ["default geom", "'density'"]),
    "overflow": (BLOCK_POS, 'pos="1e999 0 0.04"', ["body 'block'", "field 'pos'", "1e999, which overflows"]),
    # Finite as written, but the compiled inertia overflows: caught in the compiled model.
    "compiled": (BLOCK_GEOM, '<geom type="box" size="1e160 0.02 0.04"', ["body 'block'", "'inertia' is inf"]),
}

_LOADER = """
import json, sys
import mjassist as mja
for path in sys.argv[1:]:
    print(json.dumps({"path": path, "started": True}), flush=True)
    try:
        mja.Scene.from_mjcf(path)
        result = {"error": None, "message": ""}
    except Exception as err:
        result = {"error": type(err).__name__, "message": str(err)}
    print(json.dumps({"path": path, **result}), flush=True)
"""


@pytest.fixture(scope="module")
def non_finite_results(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, dict], str]:
    """Load every NON_FINITE variant in one subprocess (one import of mjassist for all);
    returns the outcome per case id and how the subprocess ended."""
    folder = tmp_path_factory.mktemp("non_finite")
    paths = {
        case: write(folder, variant(old, new), f"{case}.xml") for case, (old, new, _) in NON_FINITE.items()
    }
    # A NaN in an included file names that file.
    write(folder, variant(BLOCK_POS, 'pos="nan 0 0.1"'), "included.xml")
    paths["include"] = write(folder, '<mujoco><include file="included.xml"/></mujoco>', "include.xml")
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run(
        [sys.executable, "-c", _LOADER, *map(str, paths.values())],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    by_path = {}
    for line in done.stdout.splitlines():
        if line.startswith('{"path"'):  # MuJoCo may print warnings of its own
            row = json.loads(line)
            by_path.setdefault(row["path"], {}).update(row)
    results = {case: by_path.get(str(path), {}) for case, path in paths.items()}
    return results, f"exit code {done.returncode}; stderr: {done.stderr[-2000:]}"


def _outcome(non_finite_results: tuple[dict[str, dict], str], case: str) -> dict:
    results, detail = non_finite_results
    result = results[case]
    assert result.get("started"), f"the loader never reached {case} ({detail})"
    assert "error" in result, f"loading {case} crashed the interpreter ({detail})"
    return result


@pytest.mark.parametrize("case", list(NON_FINITE))
def test_non_finite_numbers_raise_scene_file_error_naming_body_and_field(non_finite_results, case) -> None:
    result = _outcome(non_finite_results, case)
    assert result["error"] == "SceneFileError", result
    message = result["message"]
    assert "\n" not in message
    assert f"{case}.xml: " in message  # the file, then the body and field
    for part in NON_FINITE[case][2]:
        assert part in message, message
    assert "must be finite" in message


def test_non_finite_number_in_an_included_file_names_that_file(non_finite_results) -> None:
    result = _outcome(non_finite_results, "include")
    assert result["error"] == "SceneFileError"
    assert "included.xml: body 'block' field 'pos'" in result["message"]


def test_a_body_named_like_a_number_is_not_mistaken_for_one(tmp_path) -> None:
    # Also: an object may start sunk into the floor (5 mm here); settling lifts it.
    path = write(
        tmp_path, scene_of(planar_body("inf", "0.1 0 0.015", '<geom type="box" size="0.02 0.02 0.02"/>'))
    )
    scene = mja.Scene.from_mjcf(path)
    assert [o.name for o in scene.objects] == ["user/inf"]
    assert scene.objects[0].pose[1] == pytest.approx(0.02, abs=1e-3)


# -- what MuJoCo itself rejects ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("<mujoco><worldbody><body>", "does not parse as MJCF: XML parse error"),
        (variant(BLOCK_JOINT, '<joint type="twist" axis="1 0 0"/>'), "does not parse as MJCF: .*'twist'"),
        (variant(BLOCK_GEOM, '<geom type="box" size="-0.03 0.02 0.04"'), "do not compile .*size"),
        (variant('mesh="hexagon"', 'mesh="nothing"'), "do not compile .*'user/nothing' not found"),
    ],
    ids=["xml", "keyword", "negative-size", "missing-mesh"],
)
def test_mujoco_rejections_are_one_line_scene_file_errors(tmp_path, text, match) -> None:
    path = write(tmp_path, text)
    with pytest.raises(mja.SceneFileError, match=match) as info:
        mja.Scene.from_mjcf(path)
    assert "\n" not in str(info.value) and str(info.value).startswith(f"{path}")


# -- overlaps ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        # The wheel inside the block: MuJoCo used to call this settled, 40 mm deep.
        ('pos="0.0 0 0.03"', 'pos="-0.15 0 0.03"', "body 'wheel' and body 'block' overlap by 40.0 mm"),
        ('pos="0.15 0 0.03"', 'pos="-0.15 0 0.09"', "body 'block' and body 'nut' overlap by 16.0 mm"),
        (
            BLOCK_POS,
            'pos="0.05 0 0.3"',
            "body 'block' and the gripper's body 'finger_right' at its home pose",
        ),
        (BLOCK_POS, 'pos="0 0 0.37"', "body 'block' and the gripper's body 'gripper' at its home pose"),
    ],
    ids=["object-in-object", "stacked-into", "gripper-finger", "gripper-palm"],
)
def test_objects_overlapping_in_the_file_are_rejected_naming_both(tmp_path, old, new, match) -> None:
    with pytest.raises(mja.SceneFileError, match=match) as info:
        mja.Scene.from_mjcf(write(tmp_path, variant(old, new)))
    assert "in the file's poses" in str(info.value) and "at most 1 mm" in str(info.value)


def test_objects_interpenetrating_once_settled_are_rejected_naming_both(tmp_path) -> None:
    # Touching, not overlapping, in the file; the top box's soft contact lets it sink ~6 mm.
    soft = '<geom type="box" size="0.03 0.02 0.02" solref="0.2 1" priority="1"/>'
    path = write(
        tmp_path,
        scene_of(
            planar_body("base", "0 0 0.02", '<geom type="box" size="0.04 0.02 0.02"/>'),
            planar_body("top", "0 0 0.06", soft),
        ),
    )
    with pytest.raises(mja.SceneFileError, match=r"once settled, body 'base' and body 'top' overlap by \d"):
        mja.Scene.from_mjcf(path)


# -- settle advice -----------------------------------------------------------------------------


def test_one_object_that_does_not_settle_is_named_with_advice_about_its_support(tmp_path) -> None:
    path = write(
        tmp_path, scene_of(planar_body("block", "-0.2 0 0.2", '<geom type="box" size="0.02 0.02 0.02"/>'))
    )
    with pytest.raises(mja.SceneFileError) as info:
        mja.Scene.from_mjcf(path, max_settle_time_s=0.3)
    message = str(info.value)
    assert message.startswith(f"{path}: body 'block' did not come to rest within 0.3 s")
    assert "check its pose and what supports it" in message and "raise max_settle_time_s" in message
    assert "fewer objects" not in message and "no other object pushes it" not in message


def test_several_objects_that_do_not_settle_name_the_fastest(tmp_path) -> None:
    path = write(
        tmp_path,
        scene_of(
            planar_body("resting", "0.1 0 0.02", '<geom type="box" size="0.02 0.02 0.02"/>'),
            planar_body("falling", "-0.2 0 0.25", '<geom type="box" size="0.02 0.02 0.02"/>'),
        ),
    )
    with pytest.raises(
        mja.SceneFileError, match=r"the objects \(fastest: body 'falling'\) did not come to rest"
    ):
        mja.Scene.from_mjcf(path, max_settle_time_s=0.3)


def test_an_object_that_collides_with_nothing_is_told_so(tmp_path) -> None:
    ghost = '<geom type="box" size="0.02 0.02 0.02" contype="0" conaffinity="0"/>'
    path = write(tmp_path, scene_of(planar_body("ghost", "0 0 0.05", ghost)))
    with pytest.raises(
        mja.SceneFileError, match=r"body 'ghost' .* fell through the floor: none of its geoms collides"
    ):
        mja.Scene.from_mjcf(path, max_settle_time_s=1.0)


def test_generated_scenes_keep_the_generic_advice_and_name_the_fastest_body() -> None:
    scene = generated(0)
    data = scene.new_data()
    data.qpos[scene.model.jnt_qposadr[scene.model.joint("object_0_z").id]] += 0.1  # lift one prop
    mujoco.mj_forward(scene.model, data)
    with pytest.raises(NotSettledError, match=r"fastest: body 'object_0'.*use fewer objects") as info:
        settle(scene.model, data, [o.body_id for o in scene.objects], max_time_s=0.1)
    assert isinstance(info.value, mja.SceneError) and info.value.body_id == scene.objects[0].body_id
