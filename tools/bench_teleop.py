"""How well ``mjassist teleop`` keeps real time in the viewer under Xvfb: prints JSON.

Starts a private Xvfb, runs ``python -m mjassist teleop`` with a state log for ``--seconds`` of
wall clock while xdotool holds a direction key (and turns it now and then), and reads the state
log back: the control period (wall time between consecutive control steps: p50, p99, max, ms,
against the plan's control period), the real-time factor (trial time over wall time while a
trial runs), the longest freeze (wall time with no control step). The figures are computed from
the state log's ``wall_s`` and ``t`` alone, so the same script measures any version of the
session. Needs Xvfb and xdotool.

    python tools/bench_teleop.py --world planar --seconds 30 > planar.json
    python tools/bench_teleop.py --world spatial --seconds 30 --slow-render-ms 200

The state log's own ``period_ms`` and the session's closing ``timing`` record say the same from
inside; this script reads only what any version wrote.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import select
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def start_xvfb() -> tuple[subprocess.Popen, str]:
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as f:
        ready, _, _ = select.select([f], [], [], 20.0)
        number = f.readline().strip() if ready else ""
    if not number:
        server.kill()
        raise SystemExit("Xvfb did not start")
    return server, f":{number}"


def window(env: dict[str, str], proc: subprocess.Popen, timeout_s: float = 60.0) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        found = subprocess.run(
            ["xdotool", "search", "--onlyvisible", "--name", "MuJoCo"], env=env, capture_output=True
        )
        if found.returncode == 0:
            wid = found.stdout.split()[0].decode()
            subprocess.run(["xdotool", "windowfocus", "--sync", wid], env=env, check=True)
            return wid
        time.sleep(0.2)
    raise SystemExit("the viewer window did not appear")


def figures(rows: list[dict], dt_s: float) -> dict[str, float]:
    """Control-period and real-time figures of the state-log ``rows`` of the first trial."""
    first = rows[0]["trial"]
    steps = [r for r in rows if r["trial"] == first and r.get("phase") == "reach" and "t" in r]
    wall = np.array([r["wall_s"] for r in steps])
    t = np.array([r["t"] for r in steps])
    period = np.diff(wall)
    return {
        "control_steps": len(steps),
        "control_period_target_ms": 1e3 * dt_s,
        "control_period_p50_ms": float(1e3 * np.percentile(period, 50)),
        "control_period_p99_ms": float(1e3 * np.percentile(period, 99)),
        "control_period_max_ms": float(1e3 * period.max()),
        "real_time_factor": float((t[-1] - t[0]) / (wall[-1] - wall[0])),
        "longest_freeze_s": float(period.max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", choices=("planar", "spatial"), default="planar")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--slow-render-ms", type=float, default=0.0, help="make each drawn frame this much slower"
    )
    ap.add_argument("--label", default="", help="a name for this measurement (e.g. before / after)")
    args = ap.parse_args()
    server, display = start_xvfb()
    env = {**os.environ, "DISPLAY": display}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            state = Path(tmp) / "state.jsonl"
            # The session's Python entry: it takes the slow display (``display_delay_s``) the
            # command line does not offer.
            entry = (
                "spatial_session import run_spatial_teleop as run"
                if args.world == "spatial"
                else "session import run_teleop as run"
            )
            options = dict(
                seed=args.seed, mode="manual", state_log=str(state), max_seconds=args.seconds + 120
            )
            options["display_delay_s"] = args.slow_render_ms / 1e3
            code = f"from mjassist.teleop.{entry}; run(**{options!r})"
            cmd = [sys.executable, "-c", code]
            proc = subprocess.Popen(
                cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
            )
            wid = window(env, proc)
            while not state.exists() or not state.read_text().strip():
                time.sleep(0.1)
            # Manual mode: the held keys move the hand away and back, never into a grasp.
            keys = ["KP_4", "KP_6", "KP_8", "KP_2"]
            t0 = time.monotonic()
            k = 0
            while time.monotonic() - t0 < args.seconds:
                subprocess.run(["xdotool", "key", "--window", wid, keys[k % len(keys)]], env=env, check=True)
                k += 1
                time.sleep(1.0)
            subprocess.run(["xdotool", "key", "--window", wid, "KP_5"], env=env, check=True)
            subprocess.run(["xdotool", "key", "--window", wid, "F10"], env=env, check=True)
            _, err = proc.communicate(timeout=300)
            rows = [json.loads(line) for line in state.read_text().splitlines() if line.endswith("}")]
    finally:
        server.terminate()
        server.wait(timeout=10)
    dt_s = 0.04
    out = {"label": args.label, "world": args.world, "wall_seconds": args.seconds}
    out["slow_render_ms"] = args.slow_render_ms
    out |= figures(rows, dt_s)
    out["machine"] = {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()}
    out["load_average_1min"] = os.getloadavg()[0]
    import mujoco

    out["versions"] = {"mujoco": mujoco.__version__, "python": platform.python_version()}
    out["returncode"] = proc.returncode
    if proc.returncode:
        out["stderr"] = err[-2000:]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
