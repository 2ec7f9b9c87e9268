"""Regenerate the golden frames of tests/test_video.py (tests/golden/<name>.png).

    /work/venv/bin/python tools/regen_golden.py            # all goldens
    /work/venv/bin/python tools/regen_golden.py NAME ...    # some (names as in test_video.GOLDEN)

Run it only when a frame is meant to look different: after changing the overlays (colours, widths,
text) in mjassist/video.py or mjassist/render.py, the models (models/*.xml: camera, lights,
materials), tests/synthetic_log.py or what it depends on (scene generation, grasps, planning,
assistance); or on a new machine or Mesa/MuJoCo/matplotlib version where test_golden_frame fails
and you have looked at the frames and accept the difference. Look at the new PNGs before committing
them: the test then only says the frames did not change since.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; before mujoco is first imported

import argparse
import logging
import sys
from pathlib import Path

import matplotlib.image
import numpy as np

TESTS = Path(__file__).resolve().parents[1] / "tests"
sys.path.insert(0, str(TESTS))

from test_video import GOLDEN, GOLDEN_DIR, golden_frame, rms  # noqa: E402

from mjassist.viz.render import save_png  # noqa: E402

log = logging.getLogger("regen_golden")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"goldens to write, of {sorted(GOLDEN)} (default: all)")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(GOLDEN))
    if unknown:
        parser.error(f"unknown goldens {unknown}; known: {sorted(GOLDEN)}")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for name in args.names or sorted(GOLDEN):
        rgb = golden_frame(name)
        path = GOLDEN_DIR / f"{name}.png"
        if path.is_file():
            old = np.rint(matplotlib.image.imread(path)[..., :3] * 255.0)
            change = f"RMS {rms(rgb, old):.2f} from the old one" if old.shape == rgb.shape else "new size"
        else:
            change = "new"
        save_png(path, rgb)
        log.info("wrote %s (%dx%d, %s)", path, rgb.shape[1], rgb.shape[0], change)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
