"""The ``mjassist`` command line. The library never parses flags; this module only does.

Every argument is validated while parsing (before any scene is built or file written); bad
input prints one line and exits with 2, Ctrl-C prints one line saying what was written and
exits with 130. The parser imports nothing heavy, so ``mjassist --help`` answers at once.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mjassist._version import __version__
from mjassist.argtypes import float_in, int_in
from mjassist.errors import InvalidArgumentError, MjassistError
from mjassist.experiment.executors import max_workers
from mjassist.names import (
    ABLATION_NAMES,
    BANKS,
    DEFAULT_EVAL_MODES,
    DEFAULT_EVAL_OPERATORS,
    DEFAULT_MODES,
    EVAL_OPERATORS,
    GRASP_METHODS,
    MAX_OBJECTS,
    MODES,
    OPERATORS,
    ROBOTS,
    SPLITS,
    SWEEP_PARAMETERS,
    WORLDS,
)

log = logging.getLogger("mjassist")

MAX_SEED = 2**31 - 1
MAX_TIMEOUT_S = 3600.0
MAX_CANDIDATES = 1000
MIN_SIZE_PX = 16


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and an epilog built only when help is shown."""

    epilog_factory: Callable[[], str] | None = None

    def format_help(self) -> str:
        if self.epilog_factory is not None:
            self.epilog = self.epilog_factory()
        return super().format_help()

    def error(self, message: str) -> Any:  # argparse's signature is NoReturn
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


class Outputs:
    """The files a command has finished writing, for the line printed if it is interrupted."""

    def __init__(self) -> None:
        self.files: list[Path] = []
        self.partial: list[str] = []

    def add(self, path: Path) -> Path:
        self.files.append(path)
        return path

    def describe(self) -> str:
        parts = [str(p) for p in self.files] + self.partial
        return "wrote " + ", ".join(parts) if parts else "nothing was written"


# -- argument types: each raises argparse.ArgumentTypeError naming the value and the range ----


def workers(text: str) -> int:
    return int_in(1, max_workers())(text)


def scene_file(text: str) -> Path:
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder; give an MJCF .xml file of planar objects")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text} does not exist; give an MJCF .xml file of planar objects")
    return path


def suffixed(*suffixes: str) -> Callable[[str], Path]:
    def parse(text: str) -> Path:
        path = Path(text)
        if path.suffix.lower() not in suffixes:
            shown = f"extension {path.suffix}" if path.suffix else "no extension"
            raise argparse.ArgumentTypeError(
                f"{text} has {shown}; give a file ending in {' or '.join(suffixes)}"
            )
        return path

    parse.__name__ = "file name"
    return parse


SEED = int_in(0, MAX_SEED)
OBJECTS = int_in(1, MAX_OBJECTS)
TIMEOUT = float_in(0.0, MAX_TIMEOUT_S, unit=" s")


# -- shared argument groups ----------------------------------------------------------------


def _add_world(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--world",
        choices=WORLDS,
        default="planar",
        help="planar: the paper's x-z plane (default); spatial: SE(3) over a table, with depth cameras",
    )
    p.add_argument(
        "--robot",
        choices=ROBOTS,
        default="floating",
        help="with --world spatial, what carries the gripper: floating (default: free in space) or "
        "jaco (the Kinova Jaco arm, driven through inverse kinematics; see docs/arm.md)",
    )


def _add_scene_source(p: argparse.ArgumentParser, *, seed: int = 0, objects: int = 8) -> None:
    """``--world``, then ``--seed``/``--objects`` for procedural clutter, or ``--scene FILE.xml``
    for a user's own."""
    _add_world(p)
    p.add_argument("--seed", type=SEED, default=seed, help=f"scene seed, 0..{MAX_SEED} (default {seed})")
    p.add_argument(
        "--objects",
        type=OBJECTS,
        default=objects,
        help=f"number of objects, 1..{MAX_OBJECTS} (default {objects})",
    )
    p.add_argument(
        "--scene",
        type=scene_file,
        default=None,
        metavar="FILE.xml",
        help="an MJCF file of objects to use instead of procedural clutter (planar-constrained bodies, "
        "or free-joint bodies with --world spatial)",
    )


def _add_task(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--task",
        choices=("grasp", "pick-place"),
        default="grasp",
        help="grasp: reach, grasp and lift (default); pick-place: then carry the object to a marked "
        "region of the table and release it (--world spatial)",
    )


def _add_size(p: argparse.ArgumentParser, width: int, height: int, what: str) -> None:
    from mjassist.resources import offscreen_size

    w_max, h_max = offscreen_size()
    p.add_argument(
        "--width", type=int_in(MIN_SIZE_PX, w_max), default=width, help=f"{what} width (default {width})"
    )
    p.add_argument(
        "--height", type=int_in(MIN_SIZE_PX, h_max), default=height, help=f"{what} height (default {height})"
    )


def _add_trial_options(p: argparse.ArgumentParser, *, seed: int, objects: int) -> None:
    _add_scene_source(p, seed=seed, objects=objects)
    p.add_argument("--mode", choices=MODES, default="bayes", help="arbitration (default bayes)")
    p.add_argument(
        "--operator", choices=OPERATORS, default="participant", help="who drives (default participant)"
    )
    p.add_argument(
        "--participant", type=int_in(0, 10**6), default=0, help="simulated participant number (default 0)"
    )
    p.add_argument(
        "--target",
        type=int_in(0, 10**6),
        default=None,
        help="target object id (default: drawn from the seed)",
    )
    p.add_argument(
        "--timeout", type=TIMEOUT, default=20.0, help="seconds before a trial gives up (default 20)"
    )
    p.add_argument("--out", type=Path, default=None, metavar="DIR")
    _add_size(p, 640, 480, "video")


# -- commands --------------------------------------------------------------------------------


def cluster(text: str) -> str:
    """``--cluster``: ``local:N`` or a scheduler address, checked without importing Dask."""
    from mjassist.errors import InvalidArgumentError
    from mjassist.experiment.executors import ClusterSpec

    try:
        ClusterSpec.parse(text)
    except InvalidArgumentError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def _add_executor_options(p: argparse.ArgumentParser) -> None:
    """Where the trials run: ``--workers N`` local processes, or ``--cluster`` (Dask), with TLS."""
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=workers,
        default=1,
        help=f"parallel worker processes on this machine, 1..{max_workers()} (default 1)",
    )
    where.add_argument(
        "--cluster",
        type=cluster,
        default=None,
        metavar="ADDRESS",
        help="run on Dask: local:N (N single-threaded workers on 127.0.0.1) or a running scheduler, "
        "tcp://HOST:PORT or tls://HOST:PORT (needs mjassist[cluster]; see docs/cluster.md)",
    )
    for flag, what in (
        ("--tls-ca-file", "the CA certificate that signed the scheduler's"),
        ("--tls-cert", "this client's certificate"),
        ("--tls-key", "this client's private key (if not in --tls-cert)"),
    ):
        p.add_argument(flag, type=Path, default=None, metavar="FILE", help=f"with tls://: {what} (PEM)")


def _executor(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """The executor of ``--workers`` / ``--cluster`` (a context manager)."""
    from mjassist.experiment.executors import TlsFiles, open_executor

    tls = TlsFiles(args.tls_ca_file, args.tls_cert, args.tls_key)
    if args.cluster is not None:
        log.info("starting or connecting to the Dask cluster %s", args.cluster)
        with contextlib.suppress(ImportError):  # without it, open_executor says how to install it
            import distributed  # noqa: F401  # its import sets its loggers' levels; ours must come after
        # Dask logs every worker and connection at INFO: shown with -v only.
        logging.getLogger("distributed").setLevel(logging.INFO if args.verbose else logging.WARNING)
    return open_executor(args.workers, args.cluster, tls)


def load_scene(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from mjassist.scene.worlds import generate_scene
    from mjassist.scene.worlds import load_scene as load

    robot = getattr(args, "robot", "floating")
    if args.scene is not None:
        return load(args.scene, world=args.world, robot=robot)
    return generate_scene(args.seed, args.objects, world=args.world, robot=robot)


def _planar_only(args: argparse.Namespace) -> None:
    """Refuse, in one line, a command the spatial world does not support yet."""
    from mjassist.errors import NotSupportedError

    if getattr(args, "world", "planar") != "planar":
        raise NotSupportedError(
            f"'mjassist {args.command} --world {args.world}' is not supported yet: the spatial world "
            "has scenes, grasps, trials, studies and evaluations ('mjassist scene|grasps|demo|trial|"
            "study|evaluate --world spatial'; see docs/spatial.md); use --world planar"
        )


def _even_size(args: argparse.Namespace) -> None:
    from mjassist.errors import InvalidArgumentError

    if args.width % 2 or args.height % 2:
        raise InvalidArgumentError(
            f"video width and height must be even (H.264); got {args.width}x{args.height}"
        )


def cmd_scene(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.outputs import atomic_path, check_out_file
    from mjassist.perception.features_file import save_features
    from mjassist.perception.sense import sense
    from mjassist.scene.export import write_scene_mjcf
    from mjassist.viz.render import SceneRenderer, save_png

    out = check_out_file(args.out if args.out is not None else Path("out/scene/scene.png"), (".png",))
    scene = load_scene(args)
    features = sense(scene)
    with SceneRenderer(scene, width=args.width, height=args.height) as renderer:
        rgb = renderer.render(scene.new_data(), features=features)
    with atomic_path(out) as tmp:
        save_png(tmp, rgb)
    outputs.add(out)
    outputs.add(write_scene_mjcf(scene, out.with_name("scene.xml")))
    outputs.add(save_features(out.with_name("features.npz"), features))
    if args.rerun is not None:
        from mjassist.viz.scene_recording import record_scene

        outputs.add(record_scene(scene, args.rerun, features=features))
    seen = len({int(i) for i in features.object_id if i >= 0})
    print(
        f"{scene.summary()}; {len(features)} surface features on {seen} objects; wrote {out} "
        f"and scene.xml, features.npz beside it"
    )
    return 0


def scene_record(scene: Any) -> dict[str, object]:
    """The scene's source, seed and objects, as results files record them."""
    return {
        "source": scene.source,
        "seed": scene.seed,
        "objects": [
            {"id": o.id, "name": o.name, "shape": o.shape.value, "pose": o.pose.tolist()}
            for o in scene.objects
        ],
    }


def cmd_grasps(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.errors import InvalidArgumentError
    from mjassist.grasping.antipodal import antipodal_grasps
    from mjassist.grasping.contact_model import ContactModel
    from mjassist.grasping.demo import available_demos
    from mjassist.grasping.generate import generate_grasps
    from mjassist.outputs import check_out_dir
    from mjassist.perception.features import scan

    if args.world == "spatial":
        return _spatial_grasps(args, outputs)
    if args.method == "kde" and args.demo not in available_demos():
        raise InvalidArgumentError(f"unknown demonstration {args.demo!r}; available: {available_demos()}")
    out = check_out_dir(args.out if args.out is not None else Path("out/grasps"))
    contact = ContactModel.from_demo(args.demo) if args.method == "kde" else None
    scene = load_scene(args)
    features = scan(scene)
    common = dict(seed=args.seed, max_candidates=args.max_candidates, verify=args.verify)
    if contact is not None:
        grasps = generate_grasps(scene, features, contact, **common)
    else:
        grasps = antipodal_grasps(scene, features, **common)
    return _write_grasps(
        args, outputs, out, scene, grasps, args.demo if contact is not None else None, "workspace"
    )


def _spatial_grasps(args: argparse.Namespace, outputs: Outputs) -> int:
    """``mjassist grasps --world spatial``: the same files and schema as the planar command."""
    from mjassist.errors import InvalidArgumentError
    from mjassist.grasping.spatial_antipodal import spatial_antipodal_grasps
    from mjassist.grasping.spatial_contact_model import SpatialContactModel
    from mjassist.grasping.spatial_demo import available_spatial_demos
    from mjassist.grasping.spatial_generate import generate_spatial_grasps, verify_set
    from mjassist.outputs import check_out_dir
    from mjassist.perception.sense import spatial_point_cloud
    from mjassist.perception.surface3d import estimate_spatial_features

    if args.method == "kde" and args.demo not in available_spatial_demos():
        raise InvalidArgumentError(
            f"unknown spatial demonstration {args.demo!r}; available: {available_spatial_demos()}"
        )
    out = check_out_dir(args.out if args.out is not None else Path("out/grasps"))
    model = SpatialContactModel.from_demo(args.demo) if args.method == "kde" else None
    scene = load_scene(args)
    hand = scene.grasp_scene  # with an arm, the hand's own checks run on its floating twin
    cloud = spatial_point_cloud(scene)
    features = estimate_spatial_features(cloud)
    if model is not None:
        grasps = generate_spatial_grasps(
            hand, features, model, cloud, seed=args.seed, max_candidates=args.max_candidates
        )
    else:
        grasps = spatial_antipodal_grasps(
            hand, features, cloud, seed=args.seed, max_candidates=args.max_candidates
        )
    if args.verify:
        grasps = verify_set(hand, grasps)
    arm = None
    if scene.robot.value != "floating":
        from mjassist.assistance.arm_plan import reach_rejection

        reasons = [reach_rejection(scene.gripper, g) for g in grasps]  # type: ignore[arg-type]
        arm = {
            "robot": scene.robot.value,
            "reach": reasons,  # per candidate: "" if the arm reaches its pre-grasp and grasp
            "unreachable": {r: reasons.count(r) for r in sorted(set(reasons) - {""})},
        }
    return _write_grasps(
        args, outputs, out, scene, grasps, args.demo if model is not None else None, None, arm=arm
    )


def _write_grasps(
    args: argparse.Namespace,
    outputs: Outputs,
    out: Path,
    scene: Any,
    grasps: Any,
    demo: str | None,
    camera: str | None,
    *,
    arm: dict[str, Any] | None = None,
) -> int:
    """candidates.json, candidates.png and the summary line of ``grasps`` in either world (with an
    arm, ``arm`` says which candidates it reaches)."""
    from mjassist.outputs import atomic_path, write_json
    from mjassist.provenance import versions
    from mjassist.viz.render import SceneRenderer, save_png

    report = {"scene": scene_record(scene), "demo": demo, **grasps.to_dict(), "versions": versions()}
    if arm is not None:
        report["arm"] = arm
    outputs.add(write_json(out / "candidates.json", report))
    with SceneRenderer(scene, width=args.width, height=args.height, camera=camera) as renderer:
        rgb = renderer.render(scene.new_data(), grasps=grasps.candidates)
    with atomic_path(out / "candidates.png") as tmp:
        save_png(tmp, rgb)
    outputs.add(out / "candidates.png")
    verified = f", {report['n_verified']} verified in physics" if args.verify else ""
    if arm is not None:
        verified += f", {arm['reach'].count('')} within the arm's reach"
    objects = len({c.object_id for c in grasps} - {-1})
    print(
        f"{scene.summary()}; {len(grasps)} {args.method} candidates on {objects} objects{verified} "
        f"(generated in {grasps.generation_time_s:.2f} s); wrote {out}/candidates.json and candidates.png"
    )
    return 0


def _trial_report(log: Any, m: Any, args: argparse.Namespace) -> dict[str, object]:
    from mjassist.provenance import versions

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
        "versions": versions(),
    }


def cmd_trial(args: argparse.Namespace, outputs: Outputs) -> int:
    import numpy as np

    from mjassist.experiment.metrics import metrics
    from mjassist.experiment.operators import ParticipantParams
    from mjassist.experiment.study import make_operator
    from mjassist.experiment.trial_worlds import trial_world
    from mjassist.outputs import atomic_path, check_out_dir, write_json

    if args.video:
        _even_size(args)
    out = check_out_dir(args.out if args.out is not None else Path(f"out/{args.command}"))
    stages = trial_world(args.world, args.robot)
    if args.scene is not None:
        setup = stages.prepare(args.seed, target=args.target, scene=load_scene(args))
    else:
        setup = stages.prepare(args.seed, args.objects, target=args.target)
    params = ParticipantParams.draw(np.random.default_rng([0, args.participant]))
    rng = np.random.default_rng(args.participant)
    operator = make_operator(args.operator, setup, args.mode, params, rng, args.world)
    place: dict[str, object] | None = None
    if args.task == "pick-place":
        from mjassist.experiment.pick_place import pick_place_metrics, run_pick_place_trial

        pp = run_pick_place_trial(setup, args.mode, operator, timeout_s=args.timeout)  # type: ignore[arg-type]
        log, pm = pp.trial, pick_place_metrics(pp)
        place = {
            **{k: v for k, v in pm.as_dict().items() if k not in pm.grasp.as_dict()},
            "intended_region": pp.intended_region,
            "regions": [{"centre_m": r.centre_m.tolist(), "half_size_m": r.half_size_m} for r in pp.regions],
        }
        m = metrics(pp.grasp_log())
    else:
        log = stages.run(setup, args.mode, operator, timeout_s=args.timeout)
        m = metrics(log)
    report = _trial_report(log, m, args)
    if place is not None:
        report["place"] = place
    written = [outputs.add(write_json(out / "trial.json", report))]
    if args.video:
        from mjassist.viz.trial_media import write_trial_video

        with atomic_path(out / "trial.mp4") as tmp:
            write_trial_video(log, tmp, width=args.width, height=args.height)
        written.append(outputs.add(out / "trial.mp4"))
    if args.rerun:
        from mjassist.viz.trial_media import write_trial_recording

        # (written whole or not at all by the recorder itself) with the video on its timeline
        video = out / "trial.mp4" if args.video else None
        written.append(outputs.add(write_trial_recording(log, out / "trial.rrd", video=video)))
    verdict = "succeeded" if m.success else f"failed ({m.outcome})"
    if place is not None:
        verdict += (
            f", then placed in region {place['intended_region']} ({place['place_error_mm']:.1f} mm off its "
            f"centre, carried {place['place_time_s']:.2f} s)"
            if place["place_success"]
            else ", then not placed"
        )
    print(
        f"{setup.scene.summary()}; {args.mode} trial by {log.operator} on object {log.target_object} "
        f"{verdict}: error {m.position_error_mm:.1f} mm / {m.orientation_error_deg:.1f} deg, "
        f"time {m.execution_time_s:.2f} s, {m.key_presses} key presses, {m.intent_switches} intent "
        f"switches; wrote {', '.join(p.name for p in written)} in {out}"
    )
    return 0


def _rows_out(args: argparse.Namespace, default: str, unit: str, outputs: Outputs) -> Path:
    """The ``--out`` folder of a run that appends rows to trials.csv: refused if the file exists
    without ``--resume`` (before anything is created), checked, and named as partial output."""
    from mjassist.outputs import check_out_dir

    out = args.out if args.out is not None else Path(default)
    if (out / "trials.csv").exists() and not args.resume:
        from mjassist.errors import InvalidArgumentError

        raise InvalidArgumentError(
            f"{out / 'trials.csv'} exists: pass --resume to continue it, or another --out"
        )
    out = check_out_dir(out)
    outputs.partial.append(f"{out / 'trials.csv'} (every finished {unit}; continue with --resume)")
    return out


def _run_rows(
    args: argparse.Namespace,
    outputs: Outputs,
    default: str,
    unit: str,
    files: tuple[str, ...],
    run: Callable[[Path, Any], dict[str, Any]],
) -> tuple[dict[str, Any], Path, float]:
    """Run ``run(out, executor)`` of a command that appends rows (study, evaluate, sweep) on the
    executor of ``--workers``/``--cluster``; returns (summary, out, seconds) with ``files`` named
    as written."""
    import time

    out = _rows_out(args, default, unit, outputs)
    t0 = time.perf_counter()
    with _executor(args) as executor:
        summary = run(out, executor)
    outputs.partial.clear()
    for name in files:
        outputs.add(out / name)
    return summary, out, time.perf_counter() - t0


def cmd_study(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.experiment.report import format_table
    from mjassist.experiment.study import StudyConfig, run_study

    config = StudyConfig(
        participants=args.participants,
        trials=args.trials,
        modes=tuple(args.modes),
        operator=args.operator,
        n_objects=args.objects,
        seed=args.seed,
        timeout_s=args.timeout,
        # Absolute: the workers of a cluster read it too (and check its hash).
        scene_file=str(args.scene.resolve()) if args.scene is not None else None,
        bank=args.bank,
        world=args.world,
        robot=args.robot,
    )
    files = ("study.json", "trials.csv", "summary.json", "accuracy.png", "time.png")
    summary, out, _ = _run_rows(
        args,
        outputs,
        "out/study",
        "trial",
        files,
        lambda o, ex: run_study(config, o, executor=ex, resume=args.resume),
    )
    print(format_table(summary))
    print(f"wrote {', '.join(files)} in {out}")
    return 0


def cmd_evaluate(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.experiment.evaluation import EvaluationConfig, run_evaluation

    config = EvaluationConfig(
        scenes=args.scenes,
        split=args.split,
        modes=tuple(args.modes),
        operators=tuple(args.operators),
        ablations=tuple(args.ablations),
        ablation_mode=args.ablation_mode,
        n_objects=args.objects,
        timeout_s=args.timeout,
        seed=args.seed,
        world=args.world,
        robot=args.robot,
        task=args.task,
    )
    files = ("evaluation.json", "trials.csv", "summary.json", "report.md")
    summary, out, took_s = _run_rows(
        args,
        outputs,
        "out/evaluate",
        "scene",
        files,
        lambda o, ex: run_evaluation(config, o, executor=ex, resume=args.resume),
    )
    print(f"{summary['n_trials']} trials on {config.scenes} {config.split} scenes in {took_s:.0f} s")
    print(f"wrote evaluation.json, trials.csv, summary.json, report.md and plots in {out}")
    return 0


def cmd_sweep(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.experiment.sweep import Axis, SweepConfig, run_sweep

    _planar_only(args)
    config = SweepConfig(
        axes=tuple(Axis.parse(text) for text in args.param),
        samples=args.samples,
        design_seed=args.design_seed,
        scenes=args.scenes,
        split=args.split,
        modes=tuple(args.modes),
        operators=tuple(args.operators),
        n_objects=args.objects,
        timeout_s=args.timeout,
        seed=args.seed,
    )
    files = ("sweep.json", "trials.csv", "summary.json", "points.csv", "report.md")
    summary, out, took_s = _run_rows(
        args,
        outputs,
        "out/sweep",
        "point of a scene",
        files,
        lambda o, ex: run_sweep(config, o, executor=ex, resume=args.resume),
    )
    print(
        f"{summary['n_trials']} trials at {summary['n_points']} points on {config.scenes} {config.split} "
        f"scenes in {took_s:.0f} s"
    )
    print(f"wrote sweep.json, trials.csv, summary.json, points.csv, report.md and plots in {out}")
    return 0


def cmd_teleop(args: argparse.Namespace, outputs: Outputs) -> int:
    from mjassist.experiment.metrics import metrics
    from mjassist.outputs import check_out_dir

    run_teleop: Callable[..., Any]
    if args.world == "spatial":
        from mjassist.teleop.spatial_session import run_spatial_teleop as run_teleop
    else:
        from mjassist.teleop.session import run_teleop
    _even_size(args)
    for path in (args.rerun, args.video, args.state_log):
        if path is not None:
            check_out_dir(path.parent)
    options = {"n_objects": args.objects, "max_seconds": args.max_seconds, "state_log": args.state_log}
    options["timeout_s"] = args.timeout
    for name in ("seed", "mode", "target", "rerun", "video", "width", "height", "scene"):
        options[name] = getattr(args, name)
    if args.world == "spatial":
        options["robot"] = args.robot
    summary = run_teleop(**options, echo=lambda text: print(text, flush=True), on_written=outputs.add)
    for k, trial_log in enumerate(summary.logs, 1):
        m = metrics(trial_log)
        print(
            f"trial {k}: {trial_log.mode} on object {trial_log.target_object}: {m.outcome}, "
            f"{len(trial_log)} steps, {m.key_presses} key presses"
        )
    t = summary.timing
    if t.get("control_steps"):
        print(
            f"control: {t['control_steps']} steps, period p50 {t['control_period_p50_ms']:.1f} ms / p99 "
            f"{t['control_period_p99_ms']:.1f} ms (target {t['control_period_target_ms']:.0f} ms), "
            f"{t['real_time_factor']:.2f}x real time; display {t['display_fps']:.1f} frames/s"
        )
    print(f"{len(summary.logs)} trials; wrote {', '.join(map(str, summary.files)) or 'nothing'}")
    return 0


# -- the parser ------------------------------------------------------------------------------


def _version_line() -> str:
    from mjassist.provenance import versions

    v = versions()
    stack = ", ".join(f"{k} {v[k]}" for k in ("mujoco", "dm-control", "numpy", "python") if v.get(k))
    return f"mjassist {__version__} ({stack})"


class _VersionAction(argparse.Action):
    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *_: Any, **__: Any) -> None:
        print(_version_line())
        parser.exit(0)


def _keymap_epilog() -> str:
    from mjassist.teleop.spatial_trial import spatial_keymap_text
    from mjassist.teleop.trial import keymap_text

    return f"Keys (--world planar):\n{keymap_text()}\n\nKeys (--world spatial):\n{spatial_keymap_text()}"


def _add_ablation_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ablations",
        nargs="*",
        choices=ABLATION_NAMES,
        default=[],
        help="also run the ablation mode with: pull0 (no LQR pull), nohome (no homing), noguide (no "
        "approach guide), noclear (no clearance guard), verified (an oracle bank of verified candidates)",
    )
    p.add_argument(
        "--ablation-mode",
        choices=[m for m in MODES if m != "manual"],
        default="bayes",
        help="the mode the ablations modify (default bayes)",
    )


def _add_protocol_options(
    p: argparse.ArgumentParser,
    *,
    scenes: int,
    modes: Sequence[str],
    split_help: str,
    out: str,
    after_operators: Callable[[argparse.ArgumentParser], None] | None = None,
) -> None:
    """The options of a command that runs the evaluation protocol (evaluate, sweep)."""
    p.add_argument(
        "--scenes", type=int_in(1, 100_000), default=scenes, help=f"scenes, 1..100000 (default {scenes})"
    )
    p.add_argument("--split", choices=SPLITS, default="test", help=split_help)
    p.add_argument(
        "--modes", nargs="+", choices=MODES, default=list(modes), help=f"modes (default {' '.join(modes)})"
    )
    p.add_argument(
        "--operators",
        nargs="+",
        choices=EVAL_OPERATORS,
        default=list(DEFAULT_EVAL_OPERATORS),
        help=f"operator models (default {' '.join(DEFAULT_EVAL_OPERATORS)})",
    )
    if after_operators is not None:
        after_operators(p)
    _add_world(p)
    p.add_argument("--objects", type=int_in(1, MAX_OBJECTS), default=8, help="objects per scene (default 8)")
    p.add_argument(
        "--timeout", type=TIMEOUT, default=20.0, help="seconds before a trial gives up (default 20)"
    )
    p.add_argument("--seed", type=int_in(0, 2**31 - 1), default=0, help="seeds the operators (default 0)")
    _add_executor_options(p)
    p.add_argument("--resume", action="store_true", help="continue the trials.csv in --out")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help=f"default {out}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mjassist", description="Assisted reach-to-grasp teleoperation in MuJoCo.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress (INFO)")
    parser.add_argument("--version", action=_VersionAction, help="print the versions and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "scene",
        help="generate (or load) a scene, sense it, render it with its features; scene.xml and "
        "features.npz beside the image",
    )
    _add_scene_source(p)
    p.add_argument(
        "--out", type=suffixed(".png"), default=None, metavar="FILE.png", help="default out/scene/scene.png"
    )
    p.add_argument(
        "--rerun",
        type=suffixed(".rrd"),
        default=None,
        metavar="FILE.rrd",
        help="also record the scene (rerun)",
    )
    _add_size(p, 960, 720, "image")
    p.set_defaults(func=cmd_scene)

    p = sub.add_parser(
        "grasps", help="generate candidate grasps on a scene, verify them in physics, draw them"
    )
    _add_scene_source(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="default out/grasps")
    p.add_argument(
        "--method",
        choices=GRASP_METHODS,
        default="kde",
        help="kde: the paper's contact model from one demonstration (default); antipodal: the baseline",
    )
    p.add_argument("--demo", default="pinch", help="shipped demonstration for the kde method (default pinch)")
    p.add_argument(
        "--max-candidates",
        type=int_in(1, MAX_CANDIDATES),
        default=40,
        help=f"most candidates kept, 1..{MAX_CANDIDATES} (default 40)",
    )
    p.add_argument(
        "--no-verify", dest="verify", action="store_false", help="skip executing each candidate in physics"
    )
    _add_size(p, 1280, 960, "image")
    p.set_defaults(func=cmd_grasps)

    p = sub.add_parser(
        "demo", help="the main job: one assisted trial by a simulated participant, video and rerun"
    )
    _add_trial_options(p, seed=2, objects=6)
    _add_task(p)
    p.set_defaults(func=cmd_trial, video=True, rerun=True)

    p = sub.add_parser("trial", help="one trial: a scene, a target, an operator, a mode")
    _add_trial_options(p, seed=0, objects=8)
    p.add_argument("--video", action="store_true", help="also write trial.mp4")
    p.add_argument("--rerun", action="store_true", help="also write trial.rrd")
    _add_task(p)
    p.set_defaults(func=cmd_trial)

    p = sub.add_parser(
        "study", help="the paper's experiment: participants x trials x modes, statistics, plots"
    )
    p.add_argument(
        "--participants", type=int_in(1, 1000), default=4, help="simulated participants, 1..1000 (default 4)"
    )
    p.add_argument(
        "--trials", type=int_in(1, 1000), default=10, help="trials per participant and mode (default 10)"
    )
    p.add_argument(
        "--modes",
        nargs="+",
        choices=MODES,
        default=list(DEFAULT_MODES),
        help=f"modes to compare (default {' '.join(DEFAULT_MODES)})",
    )
    p.add_argument(
        "--operator", choices=OPERATORS, default="participant", help="who drives (default participant)"
    )
    _add_scene_source(p)
    p.add_argument(
        "--timeout", type=TIMEOUT, default=20.0, help="seconds before a trial gives up (default 20)"
    )
    _add_executor_options(p)
    p.add_argument(
        "--bank",
        choices=BANKS,
        default="generated",
        help="the assistant plans every generated candidate (default) or only verified ones (an oracle)",
    )
    p.add_argument("--resume", action="store_true", help="continue the trials.csv in --out")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="default out/study")
    p.set_defaults(func=cmd_study)

    p = sub.add_parser(
        "evaluate",
        help="the evaluation protocol: held-out scenes, every mode and operator model, strict metrics",
    )
    _add_protocol_options(
        p,
        scenes=200,
        modes=DEFAULT_EVAL_MODES,
        split_help="test: held-out scenes, what results are claimed on (default); dev: for tuning",
        out="out/evaluate",
        after_operators=_add_ablation_options,
    )
    _add_task(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser(
        "sweep",
        help="the evaluation at every point of a grid or random design of assistant and operator settings",
        description="Parameters: "
        + "; ".join(f"{k} ({v[4]}, default {v[0]:g})" for k, v in SWEEP_PARAMETERS.items()),
    )
    p.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="NAME=VALUES",
        help="a swept parameter: NAME=V1,V2,... (listed values) or NAME=LOW:HIGH (a range, with "
        f"--samples); repeat for more. NAME is one of {', '.join(SWEEP_PARAMETERS)}",
    )
    p.add_argument(
        "--samples",
        type=int_in(1, 10_000),
        default=None,
        help="a random design (Latin hypercube) of this many points; without it, the full grid",
    )
    p.add_argument(
        "--design-seed", type=int_in(0, 2**31 - 1), default=0, help="seeds the random design (default 0)"
    )
    _add_protocol_options(
        p,
        scenes=20,
        modes=("bayes",),
        split_help="test: held-out scenes, to report sensitivity (default); dev: to choose settings",
        out="out/sweep",
    )
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser(
        "teleop",
        help="drive the gripper yourself in the MuJoCo viewer (numeric keypad), with assistance",
        description="Teleoperate the gripper in the MuJoCo viewer; recordings are written on quit.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    assert isinstance(p, _Parser)
    p.epilog_factory = _keymap_epilog
    p.add_argument("--mode", choices=MODES, default="bayes", help="arbitration (default bayes)")
    _add_scene_source(p)
    p.add_argument(
        "--target",
        type=int_in(0, 10**6),
        default=None,
        help="target object id (default: drawn from the seed)",
    )
    p.add_argument(
        "--rerun", type=suffixed(".rrd"), default=None, metavar="FILE.rrd", help="record each trial (rerun)"
    )
    p.add_argument(
        "--video", type=suffixed(".mp4"), default=None, metavar="FILE.mp4", help="render each trial (MP4)"
    )
    p.add_argument(
        "--state-log",
        type=suffixed(".jsonl"),
        default=None,
        metavar="FILE.jsonl",
        help="a JSON line per step",
    )
    p.add_argument(
        "--max-seconds",
        type=float_in(0.0, 7 * 24 * 3600.0, unit=" s"),
        default=None,
        metavar="S",
        help="quit after S s (wall clock)",
    )
    p.add_argument(
        "--timeout",
        type=float_in(0.0, 600.0, unit=" s"),
        default=None,
        metavar="S",
        help="end a reach that takes longer than S s (a timeout; default no limit)",
    )
    _add_size(p, 640, 480, "video")
    p.set_defaults(func=cmd_teleop)

    from mjassist.protocol.command import add_session_parser

    add_session_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # Offscreen rendering must be chosen before mujoco is first imported; respect a user's choice.
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # --help, --version or a bad argument (already reported)
        return done.code if isinstance(done.code, int) else 2
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(name)s: %(message)s"
    )
    outputs = Outputs()
    prefix = f"mjassist {args.command}"
    try:
        if getattr(args, "robot", "floating") != "floating":
            from mjassist.names import check_robot

            check_robot(args.world, args.robot)
        if getattr(args, "task", "grasp") != "grasp" and args.world != "spatial":
            raise InvalidArgumentError("--task pick-place needs --world spatial")
        return int(args.func(args, outputs))
    except MjassistError as err:
        print(f"{prefix}: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except OSError as err:  # a full disk or a folder that vanished mid-run
        where = f" ({err.filename})" if err.filename else ""
        print(
            f"{prefix}: error: cannot write{where}: {err.strerror or err}; {outputs.describe()}",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted; {outputs.describe()}", file=sys.stderr)
        return 130


def _one_line(err: BaseException | str) -> str:
    """``err`` on one printable line: whitespace runs become one space, control characters
    (which a user's argument may carry) are shown escaped."""
    text = " ".join(str(err).split())
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


if __name__ == "__main__":
    sys.exit(main())
