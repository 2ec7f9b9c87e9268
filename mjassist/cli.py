"""The ``mjassist`` command line. The library never parses flags; this module only does."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from mjassist.errors import MjassistError
from mjassist.scene import Scene

log = logging.getLogger("mjassist")


def _add_scene_source(parser: argparse.ArgumentParser) -> None:
    """``--seed``/``--objects`` for procedural clutter, or ``--scene FILE.xml`` for a user's own."""
    from mjassist.scene import MAX_OBJECTS

    parser.add_argument("--seed", type=int, default=0, help="procedural scene seed (default 0)")
    parser.add_argument(
        "--objects", type=int, default=8, help=f"number of objects, 1..{MAX_OBJECTS} (default 8)"
    )
    parser.add_argument(
        "--scene",
        type=Path,
        default=None,
        metavar="FILE.xml",
        help="an MJCF file of planar-constrained objects to use instead of procedural clutter",
    )


def load_scene(args: argparse.Namespace) -> Scene:

    if args.scene is not None:
        return Scene.from_mjcf(args.scene)
    return Scene.generate(args.seed, args.objects)


def cmd_scene(args: argparse.Namespace) -> int:
    from mjassist.features import scan
    from mjassist.render import SceneRenderer, save_png

    scene = load_scene(args)
    features = scan(scene)
    out = args.out if args.out is not None else Path("out/scene/scene.png")
    with SceneRenderer(scene, width=args.width, height=args.height) as renderer:
        rgb = renderer.render(scene.new_data(), features=features)
    save_png(out, rgb)
    seen = len({int(i) for i in features.object_id if i >= 0})
    print(f"{scene.summary()}; {len(features)} surface features on {seen} objects; wrote {out}")
    return 0


def cmd_grasps(args: argparse.Namespace) -> int:
    import json

    from mjassist.antipodal import antipodal_grasps
    from mjassist.contact_model import ContactModel
    from mjassist.features import scan
    from mjassist.generate import generate_grasps
    from mjassist.render import SceneRenderer, save_png

    out = args.out if args.out is not None else Path("out/grasps")
    contact = ContactModel.from_demo(args.demo) if args.method == "kde" else None
    scene = load_scene(args)
    features = scan(scene)
    common = dict(seed=args.seed, max_candidates=args.max_candidates, verify=args.verify)
    if contact is not None:
        grasps = generate_grasps(scene, features, contact, **common)
    else:
        grasps = antipodal_grasps(scene, features, **common)
    report = {
        "scene": {
            "source": scene.source,
            "seed": scene.seed,
            "objects": [
                {"id": o.id, "name": o.name, "shape": o.shape.value, "pose": o.pose.tolist()}
                for o in scene.objects
            ],
        },
        "demo": args.demo if contact is not None else None,
        **grasps.to_dict(),
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "candidates.json").write_text(json.dumps(report, indent=2))
    with SceneRenderer(scene, width=args.width, height=args.height, camera="workspace") as renderer:
        save_png(out / "candidates.png", renderer.render(scene.new_data(), grasps=grasps.candidates))
    verified = f", {report['n_verified']} verified in physics" if args.verify else ""
    objects = len({c.object_id for c in grasps} - {-1})
    print(
        f"{scene.summary()}; {len(grasps)} {args.method} candidates on {objects} objects{verified} "
        f"(generated in {grasps.generation_time_s:.2f} s); wrote {out}/candidates.json and candidates.png"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjassist", description="Assisted reach-to-grasp teleoperation in MuJoCo."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress (INFO)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("scene", help="generate (or load) a scene, scan it, render it with its features")
    _add_scene_source(p)
    p.add_argument("--out", type=Path, default=None, metavar="FILE.png", help="default out/scene/scene.png")
    p.add_argument("--width", type=int, default=960, help="image width in pixels (default 960)")
    p.add_argument("--height", type=int, default=720, help="image height in pixels (default 720)")
    p.set_defaults(func=cmd_scene)

    p = sub.add_parser(
        "grasps", help="generate candidate grasps on a scene, verify them in physics, draw them"
    )
    _add_scene_source(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="default out/grasps")
    p.add_argument(
        "--method",
        choices=["kde", "antipodal"],
        default="kde",
        help="kde: the paper's contact model from one demonstration (default); antipodal: the baseline",
    )
    p.add_argument("--demo", default="pinch", help="shipped demonstration for the kde method (default pinch)")
    p.add_argument("--max-candidates", type=int, default=40, help="most candidates kept (default 40)")
    p.add_argument(
        "--no-verify", dest="verify", action="store_false", help="skip executing each candidate in physics"
    )
    p.add_argument("--width", type=int, default=1280, help="image width in pixels (default 1280)")
    p.add_argument("--height", type=int, default=960, help="image height in pixels (default 960)")
    p.set_defaults(func=cmd_grasps)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(name)s: %(message)s"
    )
    try:
        return int(args.func(args))
    except MjassistError as err:
        print(f"mjassist {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
