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


def _trial_report(log, m, args: argparse.Namespace) -> dict[str, object]:
    return {
        "scene": log.scene.source,
        "scene_seed": int(log.scene.seed) if log.scene.seed is not None else None,
        "mode": log.mode,
        "operator": log.operator,
        "participant": args.participant,
        "target_object": log.target_object,
        "intended": log.intended,
        "intended_pose": [float(v) for v in log.intended_pose],
        "candidates": len(log.plan.bank),
        "metrics": m.as_dict(),
        "events": [{"time_s": e.time_s, "kind": e.kind, "detail": e.detail} for e in log.events],
    }


def cmd_trial(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from mjassist.metrics import metrics
    from mjassist.operators import ParticipantParams
    from mjassist.study import make_operator
    from mjassist.trial import TrialSetup, run_trial

    out = args.out if args.out is not None else Path(f"out/{args.command}")
    setup = TrialSetup.prepare(args.seed, args.objects, target=args.target)
    params = ParticipantParams.draw(np.random.default_rng([0, args.participant]))
    operator = make_operator(args.operator, setup, args.mode, params, np.random.default_rng(args.participant))
    log = run_trial(setup, args.mode, operator, timeout_s=args.timeout)
    m = metrics(log)
    out.mkdir(parents=True, exist_ok=True)
    report = _trial_report(log, m, args)
    written = ["trial.json"]
    if args.video:
        from mjassist.video import render_trial

        render_trial(log, out / "trial.mp4", width=args.width, height=args.height)
        written.append("trial.mp4")
    if args.rerun:
        from mjassist.recording import record_trial

        record_trial(log, out / "trial.rrd")
        written.append("trial.rrd")
    (out / "trial.json").write_text(json.dumps(report, indent=2, allow_nan=True))
    verdict = "succeeded" if m.success else f"failed ({m.outcome})"
    print(
        f"{setup.scene.summary()}; {args.mode} trial by {log.operator} on object {log.target_object} "
        f"{verdict}: error {m.position_error_mm:.1f} mm / {m.orientation_error_deg:.1f} deg, "
        f"time {m.execution_time_s:.2f} s, {m.key_presses} key presses, {m.intent_switches} intent "
        f"switches; wrote {', '.join(written)} in {out}"
    )
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    from mjassist.study import StudyConfig, run_study
    from mjassist.study_report import format_table

    config = StudyConfig(
        participants=args.participants,
        trials=args.trials,
        modes=tuple(args.modes),
        operator=args.operator,
        n_objects=args.objects,
        seed=args.seed,
        timeout_s=args.timeout,
    )
    out = args.out if args.out is not None else Path("out/study")
    summary = run_study(config, out, workers=args.workers, resume=args.resume)
    print(format_table(summary))
    print(f"wrote trials.csv, summary.json, accuracy.png, time.png in {out}")
    return 0


def _add_trial_options(p: argparse.ArgumentParser, *, seed: int, objects: int) -> None:
    from mjassist.assist import Mode
    from mjassist.study import OPERATORS

    p.add_argument("--seed", type=int, default=seed, help=f"scene seed (default {seed})")
    p.add_argument("--objects", type=int, default=objects, help=f"number of objects (default {objects})")
    p.add_argument(
        "--mode", choices=[m.value for m in Mode], default="bayes", help="arbitration (default bayes)"
    )
    p.add_argument(
        "--operator", choices=OPERATORS, default="participant", help="who drives (default participant)"
    )
    p.add_argument("--participant", type=int, default=0, help="simulated participant number (default 0)")
    p.add_argument("--target", type=int, default=None, help="target object id (default: drawn from the seed)")
    p.add_argument("--timeout", type=float, default=20.0, help="seconds before a trial gives up (default 20)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR")
    p.add_argument("--width", type=int, default=640, help="video width (default 640)")
    p.add_argument("--height", type=int, default=480, help="video height (default 480)")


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

    p = sub.add_parser(
        "demo", help="the main job: one assisted trial by a simulated participant, video and rerun"
    )
    _add_trial_options(p, seed=2, objects=6)
    p.set_defaults(func=cmd_trial, video=True, rerun=True)

    p = sub.add_parser("trial", help="one trial: a scene, a target, an operator, a mode")
    _add_trial_options(p, seed=0, objects=8)
    p.add_argument("--video", action="store_true", help="also write trial.mp4")
    p.add_argument("--rerun", action="store_true", help="also write trial.rrd")
    p.set_defaults(func=cmd_trial)

    from mjassist.assist import Mode
    from mjassist.study import DEFAULT_MODES, OPERATORS

    p = sub.add_parser(
        "study", help="the paper's experiment: participants x trials x modes, statistics, plots"
    )
    p.add_argument("--participants", type=int, default=4, help="simulated participants (default 4)")
    p.add_argument("--trials", type=int, default=10, help="trials per participant and mode (default 10)")
    p.add_argument(
        "--modes",
        nargs="+",
        choices=[m.value for m in Mode],
        default=list(DEFAULT_MODES),
        help=f"modes to compare (default {' '.join(DEFAULT_MODES)})",
    )
    p.add_argument(
        "--operator", choices=OPERATORS, default="participant", help="who drives (default participant)"
    )
    p.add_argument("--objects", type=int, default=8, help="objects per scene (default 8)")
    p.add_argument("--seed", type=int, default=0, help="study seed (default 0)")
    p.add_argument("--timeout", type=float, default=20.0, help="seconds before a trial gives up (default 20)")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes (default 1)")
    p.add_argument("--resume", action="store_true", help="continue the trials.csv in --out")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="default out/study")
    p.set_defaults(func=cmd_study)

    from mjassist import teleop

    teleop.add_parser(sub)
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
