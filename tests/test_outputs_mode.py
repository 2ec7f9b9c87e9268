"""Results files are readable like any other new file (mkstemp's 0600 is not kept)."""

from __future__ import annotations

import os
import stat

from mjassist.outputs import write_json


def test_results_files_get_the_usual_mode(tmp_path) -> None:
    old = os.umask(0o022)
    try:
        path = write_json(tmp_path / "summary.json", {"a": 1})
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode) == 0o644
