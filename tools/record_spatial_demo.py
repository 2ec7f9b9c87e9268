"""Re-record the shipped spatial pinch demonstration (models/demos/pinch_spatial.npz) in physics.

    python tools/record_spatial_demo.py [--out models/demos/pinch_spatial.npz]

Run it after changing the spatial gripper, the props' materials or the recording procedure
(mjassist.grasping.spatial_demo.record_spatial_demo); commit the new file with the change.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from mjassist.grasping.spatial_demo import record_spatial_demo

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "models" / "demos" / "pinch_spatial.npz"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    start = time.perf_counter()
    demo = record_spatial_demo()
    demo.save(args.out)
    summary = {
        "out": str(args.out),
        "tcp_pose": demo.tcp_pose.round(5).tolist(),
        "aperture_mm": round(demo.aperture_m * 1e3, 3),
        "lift_mm": round(demo.lift_m * 1e3, 2),
        "recording_s": round(time.perf_counter() - start, 2),
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
