"""Re-record the shipped pinch demonstration (models/demos/pinch.npz) in physics.

    python tools/record_demo.py [--out models/demos/pinch.npz]

Run it after changing the gripper, the props' materials or the recording procedure
(mjassist.grasping.demo.record_pinch); commit the new file with the change.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from mjassist.grasping.demo import record_pinch

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "models" / "demos" / "pinch.npz"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    demo = record_pinch()
    demo.save(args.out)
    summary = {
        "out": str(args.out),
        "tcp_pose": demo.tcp_pose.round(5).tolist(),
        "aperture_m": round(demo.aperture_m, 5),
        "box_pose": demo.box_pose.round(5).tolist(),
        "lift_mm": round(demo.lift_m * 1e3, 2),
    }
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
