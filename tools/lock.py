"""Regenerate ``constraints.txt``, the lock the README installs from: resolve mjassist with its
``dev`` extra (which holds the test dependencies) in a fresh virtual environment, newest
releases, and freeze it. Run it, then run the suite and ``tools/regen_readme.py`` on the lock.

    python tools/lock.py [--python python3.11]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEADER = (
    "# The lock: every package the README's install and test commands resolve, at the versions the\n"
    "# README's numbers were produced with (Python 3.11, Linux x86_64). Regenerate: python tools/lock.py\n"
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", default=sys.executable, help="interpreter to resolve for")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([args.python, "-m", "venv", str(venv)], check=True)
        pip = [str(venv / "bin" / "python"), "-m", "pip"]
        subprocess.run([*pip, "install", "-q", "--upgrade", "pip"], check=True)
        subprocess.run([*pip, "install", "-q", f"{ROOT}[dev]"], check=True)
        frozen = subprocess.run([*pip, "freeze"], check=True, capture_output=True, text=True).stdout
    lines = [ln for ln in frozen.splitlines() if ln and not ln.lower().startswith("mjassist")]
    (ROOT / "constraints.txt").write_text(HEADER + "\n".join(lines) + "\n")
    print(f"wrote {ROOT / 'constraints.txt'}: {len(lines)} packages")
    return 0


if __name__ == "__main__":
    sys.exit(main())
