"""Benchmark the command line's start-up: ``mjassist --help`` and ``--version`` beside the
interpreter's own start (``python -c pass``) in the same run. Target: --help under 0.3 s.

Prints one JSON object.

    python tools/bench_cli.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time


def median_s(cmd: list[str], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    python = median_s([sys.executable, "-c", "pass"], args.repeats)
    help_s = median_s([sys.executable, "-m", "mjassist", "--help"], args.repeats)
    version_s = median_s([sys.executable, "-m", "mjassist", "--version"], args.repeats)
    import_s = median_s([sys.executable, "-c", "import mujoco"], args.repeats)
    result = {
        "python_start_s": python,
        "help_s": help_s,
        "version_s": version_s,
        "import_mujoco_s": import_s,
        "help_over_python_start": help_s / python,
        "help_under_0_3_s": help_s < 0.3,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
