"""Regenerate every number the README and docs/ quote, on the installed (locked) versions.

Runs, each in a scratch folder so the printed paths read as a user's would:

- ``mjassist scene``, ``mjassist grasps`` and ``mjassist demo`` with their defaults: the example
  lines of docs/cli.md;
- the default ``mjassist study --workers 2``: the README's headline table;
- the benchmarks (``tools/bench_*.py``): the tables of docs/development.md (``--skip-bench``
  leaves them as they are);
- with ``--evaluation``, the default evaluation (held-out scenes): the README's headline;
- with ``--spatial-evaluation SCENES``, the spatial world's evaluation (every mode and operator,
  SCENES held-out scenes, 2 workers) and ``tools/bench_spatial_assist.py``: docs/spatial.md
  (``--spatial-only`` runs nothing planar and keeps its figures from docs/results.json);
  ``--spatial-assist`` re-runs that benchmark alone, keeping the evaluation;
  ``--spatial-evaluation-from DIR`` reads that evaluation instead from a run of ``mjassist evaluate
  --world spatial --workers 2 --out DIR/eval_spatial`` (its output in DIR/eval_spatial.log), which
  ``--resume`` can continue after an interruption (about 1.5 h at the default 200 scenes);
- with ``--arm-from DIR``, the Jaco arm's figures of docs/arm.md, read from the outputs of the
  commands listed there (run into DIR: hours on 2 cores, so they are not run from here);
- with ``--executors``, ``tools/bench_executors.py`` on the default evaluation's first 30
  held-out scenes (serial, a local pool and a Dask LocalCluster, interleaved; about 10 min on 2
  cores): docs/cluster.md.

Writes ``docs/results.json`` (every figure, the versions, the machine) and rewrites the marked
blocks (``<!-- regen:NAME -->`` ... ``<!-- /regen:NAME -->``) of README.md, docs/cli.md and
docs/development.md. The seeds are the project's development seeds (study seed 0, scene seeds
0 and 2); nothing here is a held-out result.

    python tools/regen_results.py [--skip-bench] [--check]

``--check`` regenerates and exits 1 if any block would change (nothing is written).
"""

# ruff: noqa: RUF001  # the tables are typeset: multiplication signs and dashes are meant
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = (
    ROOT / "README.md",
    ROOT / "docs" / "cli.md",
    ROOT / "docs" / "development.md",
    ROOT / "docs" / "spatial.md",
    ROOT / "docs" / "cluster.md",
    ROOT / "docs" / "arm.md",
)


def run(cmd: list[str], cwd: Path) -> str:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    return done.stdout


def mjassist(*args: str, cwd: Path) -> str:
    return run([sys.executable, "-m", "mjassist", *args], cwd).strip()


def bench(name: str, *args: str, cwd: Path) -> dict:
    return json.loads(run([sys.executable, str(ROOT / "tools" / name), *args], cwd))


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}, {platform.system()} {platform.release()}"


def versions_line(v: dict) -> str:
    keys = ("mjassist", "mujoco", "dm-control", "numpy", "scipy", "rerun-sdk", "python")
    return ", ".join(f"{k} {v[k]}" for k in keys if v.get(k))


def study_table(summary: dict) -> str:
    rows = [
        "| mode   | success | position error, mm (mean ± sd, median) "
        "| execution time, s (mean ± sd, median) |",
        "|--------|---------|----------------------------------------|---------------------------------------|",
    ]
    for mode, s in summary["modes"].items():
        e, t = s["position_error_mm"], s["execution_time_s"]
        success = f"{100 * s['success_rate']:.0f} %"
        error = f"{e['mean']:.1f} ± {e['sd']:.1f}, {e['median']:.1f}"
        time = f"{t['mean']:.2f} ± {t['sd']:.2f}, {t['median']:.2f}"
        rows.append(f"| {mode:<6} | {success:<7} | {error:<38} | {time:<37} |")
    return "\n".join(rows)


def study_tests(summary: dict) -> str:
    lines = []
    for test in summary["paired_tests"]:
        if test.get("wilcoxon_p") is None:
            continue
        unit = "mm" if test["metric"] == "position_error_mm" else "s"
        what = "error" if unit == "mm" else "time"
        lines.append(
            f"- {test['a']} minus {test['b']}, {what}: {test['mean_difference']:+.2f} {unit} over "
            f"{test['n_pairs']} paired successes, Wilcoxon p = {test['wilcoxon_p']:.2g}"
        )
    return "\n".join(lines)


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def _num(x: float | None, fmt: str) -> str:
    return "–" if x is None else format(x, fmt)


def _failures_line(group: dict) -> list[str]:
    """Where the best assisted mode's failed trials ended (``experiment.outcomes``), if counted."""
    from mjassist.experiment.outcomes import FAILURES

    best = group.get("best_assisted")
    counts = group["modes"][best].get("outcomes") if best else None
    if not counts:
        return []
    failed = ", ".join(f"{k.replace('_', ' ')} {counts[k]}" for k in FAILURES if counts[k]) or "none"
    return [f"- {best}'s failed trials ended: {failed} (of {group['modes'][best]['n']} trials)"]


def evaluation_table(
    e: dict, command: str = "python tools/regen_results.py --evaluation", *, switches: bool = False
) -> str:
    """Per operator: every mode's strict numbers (with ``switches``, the mean intent switches too),
    then the best assisted mode and the paper's rule against manual; ``command`` regenerates it."""
    summary = e["summary"]
    lines = []
    for op, group in summary["groups"].items():
        if op == "all":
            continue
        lines += [
            f"**{op}** ({group['n_scenes']} scenes)",
            "",
            "| mode | grasp success | object success | lenient success | time to success, s (median) "
            "| success time, s (median) | position error, mm (median) | key presses (mean) |"
            + (" intent switches (mean) |" if switches else ""),
            "|---|---:|---:|---:|---:|---:|---:|---:|" + ("---:|" if switches else ""),
        ]
        for mode, m in group["modes"].items():
            lines.append(
                f"| {mode} | {_pct(m['grasp_success_rate'])} | {_pct(m['object_success_rate'])} | "
                f"{_pct(m['lenient_success_rate'])} | {_num(m['median_time_to_success_s'], '.2f')} | "
                f"{_num(m['median_success_time_s'], '.2f')} | {_num(m['median_position_error_mm'], '.1f')} | "
                f"{_num(m['mean_key_presses'], '.1f')} |"
                + (f" {_num(m.get('mean_intent_switches'), '.1f')} |" if switches else "")
            )
        lines.append("")
        best = group.get("best_assisted")
        for c in group["comparisons"]:
            if c["reference"] != summary["baseline"] or c["mode"] not in (best, "paper"):
                continue
            g, t = c["grasp_success"], c["time_to_success_s"]
            lines.append(
                f"- {c['difference']}: grasp success {100 * g['rate_difference']:+.0f} points "
                f"(McNemar p = {g['p']:.2g}, Holm {g['p_holm']:.2g}); time to success "
                f"{_num(t['median_difference'], '+.2f')} s "
                f"[{_num(t['ci_low'], '.2f')}, {_num(t['ci_high'], '.2f')}], "
                f"{_num(t.get('ratio_of_medians'), '.2f')}× manual (Wilcoxon p = {_num(t['p'], '.2g')}, "
                f"Holm {_num(t['p_holm'], '.2g')})"
            )
        lines += _failures_line(group)
        lines.append("")
    split = ", ".join(
        f"{name}: {v['scenes']} scenes, seeds {v['seed_range'][0]}–{v['seed_range'][1]}"
        for name, v in summary["splits"].items()
    )
    lines.append(
        f"Held-out seeds ({split}); {summary['n_trials']} trials in {e['wall_s'] / 60:.0f} min "
        f"with {e.get('workers', 2)} worker{'s' if e.get('workers', 2) != 1 else ''}; "
        f"{versions_line(e['versions'])}; {e['machine']}; regenerate with "
        f"`{command}`."
    )
    return "\n".join(lines)


def blocks(results: dict) -> dict[str, str]:
    v, study = results["versions"], results["study"]
    n = study["config"]["participants"] * study["config"]["trials"]
    provenance = (
        f"Development seeds (study seed 0: {n} paired trials per mode, scene seeds 0–"
        f"{1000 * (study['config']['participants'] - 1) + study['config']['trials'] - 1}); "
        f"{versions_line(v)}; {results['machine']}; regenerate with `python tools/regen_results.py`."
    )
    out = {
        "study-table": study_table(study) + "\n\n" + study_tests(study) + "\n\n" + provenance,
        "demo-line": f"```\n{results['lines']['demo']}\n```",
        "scene-line": f"```\n{results['lines']['scene']}\n```",
        "grasps-line": f"```\n{results['lines']['grasps']}\n```",
    }
    if "bench" in results:
        out["bench"] = bench_text(results["bench"], v, results["machine"])
    if "evaluation" in results:
        out["evaluation"] = evaluation_table(results["evaluation"])
    if "executors" in results:
        ex = results["executors"]
        out["executors"] = executors_text(ex, ex.get("where", results["machine"]))
    if "spatial_evaluation" in results:
        se = results["spatial_evaluation"]
        command = se.get(
            "command", f"python tools/regen_results.py --spatial-only --spatial-evaluation {se['scenes']}"
        )
        out["spatial-evaluation"] = evaluation_table(se, command, switches=True)
        out["spatial-assist-bench"] = spatial_assist_text(se["assist"], se["versions"], se["machine"])
    if "arm" in results:
        out.update(arm_blocks(results["arm"]))
    if "spatial" in results:
        out["spatial-scene-line"] = f"```\n{results['spatial']['line']}\n```"
        out["spatial-bench"] = spatial_text(results["spatial"])
        if "grasps" in results["spatial"]:
            out["spatial-grasps-bench"] = spatial_grasps_text(results["spatial"])
    return out


ARM_COMMAND = "python tools/regen_results.py --spatial-only --arm-from DIR"


def arm_blocks(a: dict) -> dict[str, str]:
    """docs/arm.md's blocks: the arm's grasp evaluation, both robots' pick-and-place, the bench."""
    from mjassist.experiment.place_summary import place_tables_md

    out: dict[str, str] = {}
    if "evaluation" in a:
        out["arm-evaluation"] = evaluation_table(a["evaluation"], ARM_COMMAND, switches=True)
    if "pick_place" in a:
        lines: list[str] = []
        for robot, e in a["pick_place"].items():
            lines += [f"### {'The Jaco arm' if robot == 'jaco' else 'The free-floating gripper'}", ""]
            lines += place_tables_md(e["summary"]["place"])[2:]  # without its heading
            grasp = e["summary"]["groups"]
            lines += [
                "Grasp success of the same trials (the grasp stage, strict): "
                + "; ".join(
                    f"{op}: "
                    + ", ".join(f"{mode} {_pct(m['grasp_success_rate'])}" for mode, m in g["modes"].items())
                    for op, g in grasp.items()
                    if op != "all"
                )
                + ".",
                "",
                f"Held-out seeds ({_splits(e['summary'])}); "
                f"{e['summary']['n_trials']} trials in {e['wall_s'] / 60:.0f} min with {e['workers']} worker"
                f"{'s' if e['workers'] != 1 else ''}; {versions_line(e['versions'])}; {e['machine']}; "
                f"regenerate with `{ARM_COMMAND}`.",
                "",
            ]
        out["arm-pick-place"] = "\n".join(lines).rstrip()
    if "bench" in a:
        out["arm-bench"] = arm_bench_text(a["bench"])
    return out


def _splits(summary: dict) -> str:
    return ", ".join(
        f"{k}: {v['scenes']} scenes, seeds {v['seed_range'][0]}–{v['seed_range'][1]}"
        for k, v in summary["splits"].items()
    )


def arm_bench_text(b: dict) -> str:
    """tools/bench_arm.py's table."""
    t = b["trials"]
    lines = [
        f"`tools/bench_arm.py` ({b['scene']}; {versions_line(b['versions'])}; {b.get('machine', '')}).",
        "",
        "| | value | reference |",
        "|---|---:|---|",
        f"| mj_step of the arm scene | {b['mj_step_us']:.0f} µs "
        f"| floating scene {b['floating_mj_step_us']:.0f} µs |",
        f"| TCP error under a {b['speed_mps']:g} m/s twist, worst of 6 directions | "
        f"{b['worst_max_error_mm']:.1f} mm | goal ≤ 5 mm |",
        f"| IK tick (command law + mink QP), median / p99 | {b['ik_tick_ms']['median']:.2f} / "
        f"{b['ik_tick_ms']['p99']:.2f} ms | goal ≤ 1 ms; {b['ik_tick_over_control_step_physics']:.2f}× "
        "the control step's 20 mj_steps |",
        f"| whole trials without video (arm) | {t['jaco']['real_time_factor']:.1f}× real time | "
        f"floating {t['floating']['real_time_factor']:.1f}×; goal ≥ 5× |",
        "| trial setup per scene (sensing, grasps, plan; arm checks) | "
        f"{t['jaco']['setup_s_per_scene']:.1f} s | floating {t['floating']['setup_s_per_scene']:.1f} s |",
    ]
    return "\n".join(lines)


def read_run(folder: Path, name: str) -> dict:
    """One evaluation run into ``folder``: ``name``/summary.json, ``name``.log (the CLI's output,
    whose last lines say the wall time) and runs.json ({name: {"workers": N, "wall_s": S}}, both
    optional: 1 worker, and the log's time, which a run resumed after an interruption undercounts)."""
    from mjassist.provenance import versions

    runs = json.loads((folder / "runs.json").read_text()) if (folder / "runs.json").is_file() else {}
    summary = json.loads((folder / name / "summary.json").read_text())
    text = (folder / f"{name}.log").read_text()
    took = re.findall(r"trials on \d+ \w+ scenes in (\d+) s", text)
    return {
        "summary": summary,
        "wall_s": float(runs.get(name, {}).get("wall_s", took[-1] if took else "nan")),
        "scenes": summary["n_scenes"],
        "workers": int(runs.get(name, {}).get("workers", 1)),
        "versions": versions(),
        "machine": machine(),
    }


def read_arm_runs(folder: Path) -> dict:
    """results["arm"] from the outputs of the commands docs/arm.md lists, run into ``folder``:
    eval_arm/, pp_jaco/, pp_floating/ (each read by ``read_run``) and bench_arm.json."""
    arm: dict = {}
    if (folder / "eval_arm" / "summary.json").is_file():
        arm["evaluation"] = read_run(folder, "eval_arm")
    pick = {
        r: read_run(folder, f"pp_{r}")
        for r in ("jaco", "floating")
        if (folder / f"pp_{r}" / "summary.json").is_file()
    }
    if pick:
        arm["pick_place"] = pick
    if (folder / "bench_arm.json").is_file():
        arm["bench"] = json.loads((folder / "bench_arm.json").read_text()) | {"machine": machine()}
    return arm


def spatial_assist_text(b: dict, v: dict, where: str) -> str:
    """The spatial assist-step benchmark's table (tools/bench_spatial_assist.py)."""
    lines = [
        f"`tools/bench_spatial_assist.py` ({b['candidates']} candidates x {b['waypoints']} waypoints, "
        f"beside mj_step of {b['scene']}); {versions_line(v)}; {where}.",
        "",
        "| mode | step, µs (median) | in mj_steps | mean, µs | without the guard, µs | in mj_steps |",
        "|---|---:|---:|---:|---:|---:|",
        f"| mj_step (the reference) | {b['mj_step_us']:.0f} | 1 | | | |",
    ]
    bare = b.get("step_us_without_clearance", {})
    bare_ratio = b.get("step_in_mj_steps_without_clearance", {})
    means = b.get("step_us_mean", {})
    for mode, us in b["step_us"].items():
        other = bare.get(mode)
        ratio = bare_ratio.get(mode, other / b["mj_step_us"] if other is not None else None)
        tail = f"{other:.0f} | {ratio:.2f}" if other is not None else " | "
        mean = f"{means[mode]:.0f}" if mode in means else ""
        lines.append(f"| {mode} | {us:.0f} | {b['step_in_mj_steps'][mode]:.2f} | {mean} | {tail} |")
    if "mj_step_us_range" in b:
        lo, hi = b["mj_step_us_range"]
        lines += [
            "",
            f"mj_step was measured again just before each mode's steps ({lo:.0f}–{hi:.0f} µs; the "
            "table gives the median), and each ratio is to the measurement beside it. The mean "
            "(with the guard) counts the steps near the clutter, where the guard queries the "
            "sensed points and tests the hand's boxes, in full.",
        ]
    return "\n".join(lines)


def spatial_grasps_text(r: dict) -> str:
    """The spatial grasp benchmark's table (tools/bench_spatial_grasps.py)."""
    b = r["grasps"]
    kde, anti = b["summary"]["kde"], b["summary"]["antipodal"]
    rows = [
        ("distinct candidates per scene (median, min)", "median_candidates", "min_candidates", "{:.0f}"),
        ("graspable objects covered (pooled)", "pooled_coverage", None, "{:.0%}"),
        ("first choice verified in physics", "mean_top1_verified", None, "{:.0%}"),
        ("top 10 verified in physics", "mean_top10_verified", None, "{:.0%}"),
        ("generation per scene, median (sensing excluded)", "median_generation_s", None, "{:.2f} s"),
        ("verification per candidate, median", "median_verify_s_per_candidate", None, "{:.2f} s"),
    ]
    lines = [
        f"`tools/bench_spatial_grasps.py --seeds {len(b['per_scene'])} --workers {b['workers']}` "
        f"({b['seeds']}, {b['objects']} objects, {b['graspable_objects_per_scene']:.1f} graspable objects "
        f"per scene by the oracle on the true meshes; each scene on one core); "
        f"{versions_line(r['versions'])}; {r['machine']}.",
        "",
        "| per scene | KDE (one demonstrated pinch) | antipodal |",
        "|---|---:|---:|",
    ]
    for label, key, extra, fmt in rows:
        cells = []
        for m in (kde, anti):
            text = fmt.format(m[key])
            if extra:
                text += f" ({m[extra]})"
            cells.append(text)
        lines.append(f"| {label} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def spatial_text(r: dict) -> str:
    """The spatial world's benchmark (tools/bench_spatial.py)."""
    b = r["bench"]
    return "\n".join(
        [
            f"`tools/bench_spatial.py --seeds {b['seeds']}` (development seeds 0–{b['seeds'] - 1}, "
            f"{b['objects']} objects, {b['cameras']} depth cameras at {b['image']}); "
            f"{versions_line(r['versions'])}; {r['machine']}.",
            "",
            "| stage | median | in mj_steps of the same scene |",
            "|---|---:|---:|",
            f"| mj_step (the reference) | {1e3 * b['mj_step_ms']:.0f} µs | 1 |",
            f"| scene generation (settled) | {b['generate_ms']:.0f} ms (max {b['generate_ms_max']:.0f}) | "
            f"{b['generate_in_steps']:.0f} |",
            f"| depth render, one camera | {b['depth_render_per_camera_ms']:.1f} ms | "
            f"{b['depth_render_per_camera_in_steps']:.0f} |",
            f"| mj_multiRay over the same pixels | {b['ray_cast_per_camera_ms']:.1f} ms | "
            f"{b['ray_cast_per_camera_ms'] / b['mj_step_ms']:.0f} |",
            f"| fused point cloud, all cameras ({b['points']} points) | {b['point_cloud_ms']:.0f} ms | "
            f"{b['point_cloud_in_steps']:.0f} |",
            f"| 3D features ({b['features']}) | {b['features_ms']:.0f} ms | {b['features_in_steps']:.0f} |",
            f"| 3D features, scaled to 2000 (goal ≤ 500 ms) | {b['features_2000_ms']:.0f} ms | |",
        ]
    )


WAYS = {3: "three", 4: "four"}


def _executor_label(name: str) -> str:
    """``dask_x2_dask_defaults`` -> "dask x2, Dask's worker defaults" (with a multiplication sign)."""
    label = name.removesuffix("_dask_defaults").replace("_x", " ×")
    return label + (", Dask's worker defaults" if name.endswith("_dask_defaults") else "")


def executors_text(b: dict, where: str) -> str:
    """The executor benchmark's table (tools/bench_executors.py)."""
    split = "held-out test" if b["split"] == "test" else "development"
    lines = [
        f"One evaluation (`tools/bench_executors.py --split {b['split']} --scenes {b['scenes']}`: "
        f"{b['trials']} trials on {b['scenes']} {split} scenes, every mode, the three operator models), "
        f"run {WAYS.get(len(b['runs']), len(b['runs']))} ways in one process, "
        f"in {b.get('chunks', 1)} chunks of scenes that every executor "
        f"runs in turn (the order rotating); {versions_line(b['versions'])}, distributed "
        f"{b['versions'].get('distributed')}; {where}.",
        "",
        "| executor | wall time | trials/s | throughput vs serial | rows (SHA-256 of trials.csv) |",
        "|---|---:|---:|---:|---|",
    ]
    for name, r in b["runs"].items():
        lines.append(
            f"| {_executor_label(name)} | {r['wall_s']:.0f} s | {r['trials_per_s']:.2f} | "
            f"{r['throughput_vs_serial']:.2f}× | `{r['sha256'][:16]}…` |"
        )
    dask = next(r for k, r in b["runs"].items() if k.startswith("dask"))
    lines += [
        "",
        f"The Dask LocalCluster started in {dask['cluster_startup_s']:.1f} s and closed in "
        f"{dask['cluster_teardown_s']:.1f} s; counting both, its throughput is "
        f"{dask['throughput_vs_serial_with_startup']:.2f}× serial. "
        + ("Every run wrote the same rows." if b["identical_rows"] else "**The runs wrote different rows.**"),
    ]
    return "\n".join(lines)


def bench_text(b: dict, v: dict, where: str) -> str:
    g, a, t, s = b["grasps"], b["assist"], b["trials"], b["scene"]
    kde, anti = g["summary"]["kde"], g["summary"]["antipodal"]
    steps = a["step_us"]
    lines = [
        f"Measured with {versions_line(v)} on {where} (development seeds).",
        "",
        f"Scenes (`tools/bench_scene.py --seeds 20`, {s['objects']} objects): generation "
        f"{s['generate_ms']:.0f} ms median ({s['generate_in_steps']:.0f} mj_steps of the same scene), "
        f"range scan {s['range_scan_ms']:.1f} ms and features {s['estimate_features_ms']:.1f} ms "
        f"({s['features']} features; mj_step with every body awake {1e3 * s['mj_step_ms']:.0f} µs"
        + (f", props asleep {1e3 * s['mj_step_asleep_ms']:.0f} µs" if "mj_step_asleep_ms" in s else "")
        + ").",
        "",
        f"Grasps (`tools/bench_grasps.py --seeds 20`, {g['objects']}-object clutter; "
        f"{g['graspable_objects_per_scene']:.2f} graspable objects per scene by the oracle):",
        "",
        "| per scene                                 | KDE (paper + cone) | antipodal |",
        "|-------------------------------------------|--------------------|-----------|",
        f"| candidates (mean)                         | {kde['mean_candidates']:.1f}{'':<15}| "
        f"{anti['mean_candidates']:.1f}{'':<6}|",
        f"| graspable objects covered (pooled)        | {100 * kde['pooled_coverage']:.0f} %{'':<14}| "
        f"{100 * anti['pooled_coverage']:.0f} %{'':<5}|",
        f"| top 10 verified in physics (mean)         | {100 * kde['mean_top10_verified']:.0f} %{'':<14}| "
        f"{100 * anti['mean_top10_verified']:.0f} %{'':<5}|",
        f"| generation, median                        | {kde['median_generation_ms']:.0f} ms{'':<13}| "
        f"{anti['median_generation_ms']:.0f} ms{'':<4}|",
        f"| verification per candidate, median        "
        f"| {kde['median_verify_ms_per_candidate']:.0f} ms{'':<14}| "
        f"{anti['median_verify_ms_per_candidate']:.0f} ms{'':<5}|",
        "",
        f"Assistance (`tools/bench_assist.py`, {a['candidates']} candidates × {a['waypoints']} waypoints, "
        "median over 5000 steps): one step "
        + ", ".join(f"{k} {us:.0f} µs ({a['step_in_mj_steps'][k]:.2f} mj_steps)" for k, us in steps.items())
        + f"; the bank's gains {a['gains_us']:.0f} µs; "
        f"mj_step of a 10-object scene with every body awake {a['mj_step_us']:.0f} µs"
        + (f" (with its props asleep {a['mj_step_asleep_us']:.0f} µs)" if "mj_step_asleep_us" in a else "")
        + ".",
        "",
        f"Trials (`tools/bench_trials.py`): a {t['trial_sim_s']:.1f} s assisted trial without video "
        f"simulates in {t['trial_wall_s']:.2f} s ({t['trial_real_time_factor']:.0f}× real time); "
        f"video renders at {t['video_fps_640x480']:.1f} frames/s at 640×480"
        + (
            f"; the default study takes {t['default_study_s_2_workers']:.0f} s with 2 workers."
            if "default_study_s_2_workers" in t
            else "."
        ),
    ]
    return "\n".join(lines)


def rewrite(text: str, new: dict[str, str]) -> str:
    for name, body in new.items():
        pattern = re.compile(rf"(<!-- regen:{name} -->\n)(?:.*?\n)?(<!-- /regen:{name} -->)", re.S)
        text = pattern.sub(lambda m, body=body: m.group(1) + body + "\n" + m.group(2), text)
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-bench", action="store_true", help="keep the benchmark tables")
    parser.add_argument("--check", action="store_true", help="exit 1 if any block would change")
    parser.add_argument(
        "--from-results", action="store_true", help="rewrite the blocks from docs/results.json, run nothing"
    )
    parser.add_argument(
        "--evaluation",
        action="store_true",
        help="also run the default evaluation (held-out scenes; about 7 min on 2 cores)",
    )
    parser.add_argument(
        "--spatial",
        action="store_true",
        help="also the spatial world: its scene line and tools/bench_spatial.py (about 1 min)",
    )
    parser.add_argument(
        "--spatial-evaluation",
        type=int,
        default=0,
        metavar="SCENES",
        help="also the spatial world's evaluation on SCENES held-out scenes and its assist benchmark",
    )
    parser.add_argument(
        "--spatial-evaluation-from",
        type=Path,
        default=None,
        metavar="DIR",
        help="the same, the evaluation read from a run of mjassist evaluate --world spatial into "
        "DIR/eval_spatial (its output in DIR/eval_spatial.log); the assist benchmark is run",
    )
    parser.add_argument(
        "--spatial-assist",
        action="store_true",
        help="also tools/bench_spatial_assist.py alone (kept with the spatial evaluation's figures)",
    )
    parser.add_argument(
        "--spatial-only",
        action="store_true",
        help="run only the spatial parts asked for; keep every planar figure from docs/results.json",
    )
    parser.add_argument(
        "--arm-from",
        type=Path,
        default=None,
        metavar="DIR",
        help="the Jaco arm's figures (docs/arm.md) from the outputs of the runs that page lists, in DIR",
    )
    parser.add_argument(
        "--executors",
        action="store_true",
        help="also benchmark the executors on 30 held-out scenes of the default evaluation (about 10 min)",
    )
    args = parser.parse_args()
    if args.from_results:
        return write_blocks(json.loads((ROOT / "docs" / "results.json").read_text()), check=args.check)
    from mjassist.provenance import versions

    results: dict = {"versions": versions(), "machine": machine()}
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        if not args.spatial_only:
            results["lines"] = {
                "scene": mjassist("scene", cwd=cwd),
                "grasps": mjassist("grasps", cwd=cwd),
                "demo": mjassist("demo", cwd=cwd),
            }
            mjassist("study", "--workers", "2", cwd=cwd)
            results["study"] = json.loads((cwd / "out" / "study" / "summary.json").read_text())
        if not args.skip_bench and not args.spatial_only:
            results["bench"] = {
                "scene": bench("bench_scene.py", "--seeds", "20", cwd=cwd),
                "grasps": bench("bench_grasps.py", "--seeds", "20", cwd=cwd),
                "assist": bench("bench_assist.py", cwd=cwd),
                "trials": bench("bench_trials.py", cwd=cwd),
            }
            for b in results["bench"].values():
                b.pop("per_scene", None)
        if args.spatial_evaluation:
            t0 = time.perf_counter()
            n = str(args.spatial_evaluation)
            mjassist("evaluate", "--world", "spatial", "--scenes", n, "--workers", "2", cwd=cwd)
            results["spatial_evaluation"] = {
                "summary": json.loads((cwd / "out" / "evaluate" / "summary.json").read_text()),
                "wall_s": time.perf_counter() - t0,
                "scenes": args.spatial_evaluation,
                "assist": bench("bench_spatial_assist.py", cwd=cwd),
                "versions": results["versions"],
                "machine": results["machine"],
            }
        if args.spatial_evaluation_from is not None:
            results["spatial_evaluation"] = read_run(args.spatial_evaluation_from, "eval_spatial") | {
                "assist": bench("bench_spatial_assist.py", cwd=cwd),
                "command": "python tools/regen_results.py --spatial-only --spatial-evaluation-from DIR",
            }
        if args.spatial_assist and not (args.spatial_evaluation or args.spatial_evaluation_from):
            previous = json.loads((ROOT / "docs" / "results.json").read_text())
            results["spatial_evaluation"] = previous["spatial_evaluation"] | {
                "assist": bench("bench_spatial_assist.py", cwd=cwd)
            }
        if args.evaluation:
            t0 = time.perf_counter()
            mjassist("evaluate", "--workers", "2", cwd=cwd)
            results["evaluation"] = {
                "summary": json.loads((cwd / "out" / "evaluate" / "summary.json").read_text()),
                "wall_s": time.perf_counter() - t0,
                "versions": results["versions"],
                "machine": results["machine"],
            }
        if args.executors:
            results["executors"] = bench("bench_executors.py", "--split", "test", "--scenes", "30", cwd=cwd)
            results["executors"]["where"] = results["machine"]  # kept with it when not re-run
        if args.arm_from is not None:
            results["arm"] = read_arm_runs(args.arm_from)
        if args.spatial:
            results["spatial"] = {
                "line": mjassist("scene", "--world", "spatial", cwd=cwd),
                "bench": bench("bench_spatial.py", "--seeds", "10", cwd=cwd),
                "grasps": bench("bench_spatial_grasps.py", "--seeds", "20", "--workers", "2", cwd=cwd),
                "versions": results["versions"],
                "machine": results["machine"],
            }
    if not args.check:
        previous = {}
        path = ROOT / "docs" / "results.json"
        if path.exists():
            previous = json.loads(path.read_text())
        kept_keys = (
            ("lines", args.spatial_only),
            ("study", args.spatial_only),
            ("bench", args.skip_bench or args.spatial_only),
            (
                "spatial_evaluation",
                not (args.spatial_evaluation or args.spatial_evaluation_from or args.spatial_assist),
            ),
            ("evaluation", not args.evaluation),
            ("executors", not args.executors),
            ("spatial", not args.spatial),
            ("arm", args.arm_from is None),
        )
        for key, kept in kept_keys:
            if kept and key in previous:
                results.setdefault(key, previous[key])
        from mjassist.outputs import strict

        path.write_text(json.dumps(strict(results), indent=2, allow_nan=False) + "\n")
    return write_blocks(results, check=args.check)


def write_blocks(results: dict, *, check: bool) -> int:
    new = blocks(results)
    changed = []
    for path in FILES:
        before = path.read_text()
        after = rewrite(before, new)
        if after != before:
            changed.append(path.name)
            if not check:
                path.write_text(after)
    print(f"{'would change' if check else 'rewrote'}: {', '.join(changed) or 'nothing'}")
    return 1 if check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
