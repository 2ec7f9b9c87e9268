"""Screenshots of ``mjassist teleop`` in the MuJoCo viewer under Xvfb (for the docs).

Starts a private Xvfb, runs the teleop session of ``--world`` with the given ``--keys`` (xdotool
key names, one per second; ``wait:S`` waits S s), and grabs the screen with ffmpeg's x11grab
(imageio-ffmpeg's binary) after the keys, cropped to the viewer's window.

    python tools/screenshot_viewer.py --world planar --keys KP_6 KP_2 wait:2 --out docs/images/viewer.png
    python tools/screenshot_viewer.py --tlx --out docs/images/session-tlx.png
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_teleop import start_xvfb, window  # a maintainer script beside this one


def grab(env: dict[str, str], display: str, wid: str, out: Path) -> None:
    import imageio_ffmpeg

    geometry = subprocess.run(
        ["xdotool", "getwindowgeometry", "--shell", wid], env=env, capture_output=True, text=True, check=True
    ).stdout
    g = dict(line.split("=") for line in geometry.split())
    size, at = f"{g['WIDTH']}x{g['HEIGHT']}", f"{display}+{g['X']},{g['Y']}"
    out.parent.mkdir(parents=True, exist_ok=True)
    ffmpeg = imageio_ffmpeg.get_ffmpeg_exe()
    cmd = [ffmpeg, "-loglevel", "error", "-y", "-f", "x11grab", "-video_size", size, "-i", at]
    subprocess.run([*cmd, "-frames:v", "1", str(out)], env=env, check=True)


def new_window(env: dict[str, str], proc: subprocess.Popen, seen: set[str], timeout_s: float = 90.0) -> str:
    """The next viewer window the process opens (one not in ``seen``)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        found = subprocess.run(
            ["xdotool", "search", "--onlyvisible", "--name", "MuJoCo"],
            env=env,
            capture_output=True,
            text=True,
        )
        new = [w for w in found.stdout.split() if w not in seen]
        if new:
            seen.add(new[0])
            time.sleep(1.0)
            return new[0]
        time.sleep(0.1)
    raise SystemExit("no new viewer window appeared")


def tlx_screen(env: dict[str, str], display: str, out: Path) -> None:
    """A one-block study session taken to its first NASA-TLX item, 35 typed, then grabbed."""
    with tempfile.TemporaryDirectory() as tmp:
        plan = [
            "session",
            "plan",
            "--participants",
            "1",
            "--modes",
            "manual",
            "bayes",
            "--trials-per-block",
            "1",
        ]
        plan += ["--seed", "0", "--practice-trials", "0", "--timeout", "3", "--objects", "4", "--out", tmp]
        subprocess.run([sys.executable, "-m", "mjassist", *plan], check=True, capture_output=True)
        run = [
            sys.executable,
            "-m",
            "mjassist",
            "session",
            "run",
            "--participant",
            "P01",
            "--out",
            tmp,
            "--no-video",
        ]
        proc = subprocess.Popen(run, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        seen: set[str] = set()
        try:
            for _ in range(2):  # the instructions, the block's start
                wid = new_window(env, proc, seen)
                subprocess.run(["xdotool", "key", "--window", wid, "Return"], env=env, check=True)
            new_window(env, proc, seen)  # the trial: its 3 s run out
            wid = new_window(env, proc, seen)  # the TLX
            for key in ("KP_3", "KP_5"):
                subprocess.run(["xdotool", "key", "--window", wid, key], env=env, check=True)
            time.sleep(1.0)
            grab(env, display, wid, out)
        finally:
            proc.kill()
            proc.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", choices=("planar", "spatial"), default="planar")
    ap.add_argument("--mode", default="bayes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keys", nargs="*", default=[])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--tlx", action="store_true", help="a study session's NASA-TLX screen instead")
    args = ap.parse_args()
    server, display = start_xvfb()
    env = {**os.environ, "DISPLAY": display}
    if args.tlx:
        try:
            tlx_screen(env, display, args.out)
        finally:
            server.terminate()
            server.wait(timeout=10)
        print(args.out)
        return
    try:
        with tempfile.TemporaryDirectory() as tmp:
            state = Path(tmp) / "state.jsonl"
            cmd = [
                sys.executable,
                "-m",
                "mjassist",
                "teleop",
                "--world",
                args.world,
                "--seed",
                str(args.seed),
            ]
            cmd += ["--mode", args.mode, "--state-log", str(state), "--max-seconds", "300"]
            proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wid = window(env, proc)
            while not state.exists() or not state.read_text().strip():
                time.sleep(0.1)
            time.sleep(2.0)
            for key in args.keys:
                if key.startswith("wait:"):
                    time.sleep(float(key[5:]))
                    continue
                subprocess.run(["xdotool", "key", "--window", wid, key], env=env, check=True)
                time.sleep(1.0)
            grab(env, display, wid, args.out)
            subprocess.run(["xdotool", "key", "--window", wid, "F10"], env=env, check=True)
            proc.wait(timeout=120)
    finally:
        server.terminate()
        server.wait(timeout=10)
    print(args.out)


if __name__ == "__main__":
    main()
