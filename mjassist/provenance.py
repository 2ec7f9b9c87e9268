"""What produced a result: the versions of mjassist and the stack, and the platform.

Every output that carries results records ``versions()`` so that two runs can be compared. It
reads installed package metadata only, so it costs nothing to call and imports nothing heavy.
"""

from __future__ import annotations

import platform
from collections.abc import Iterable, Mapping
from importlib import metadata

from mjassist._version import __version__

# Distribution names whose versions move seeded results (physics, sampling, statistics).
TRACKED = ("mujoco", "dm-control", "numpy", "scipy", "trimesh", "rerun-sdk")
# Those a resumed run must match and a row of a study records (the platform string, a kernel
# build, does not move seeded rows).
RESULT_VERSIONS = ("mjassist", "mujoco", "dm-control", "numpy", "scipy", "python")


def _installed(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def versions() -> dict[str, str | None]:
    """``{"mjassist": ..., "mujoco": ..., ..., "python": ..., "platform": ...}``; a package
    that is not installed is ``None``."""
    out: dict[str, str | None] = {"mjassist": __version__}
    out.update({dist: _installed(dist) for dist in TRACKED})
    out["python"] = platform.python_version()
    out["platform"] = platform.platform()
    return out


def differences(a: Mapping[str, object], b: Mapping[str, object]) -> dict[str, tuple[object, object]]:
    """The keys whose values differ between two ``versions()`` records: ``{key: (a, b)}``."""
    return {k: (a.get(k), b.get(k)) for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)}


def row_versions(rows: Iterable[Mapping[str, object]]) -> list[str]:
    """The distinct ``versions`` fields of a run's rows, sorted: one entry for a uniform run,
    several for rows from a mixed cluster (rows without the field are skipped)."""
    return sorted({str(r["versions"]) for r in rows if r.get("versions")})
