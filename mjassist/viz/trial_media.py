"""A trial's video and rerun recording in either world: the planar writers (``video``,
``recording``) for logs of SE(2) poses, the spatial ones (``spatial_video``,
``spatial_recording``) for logs of SE(3) poses."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from mjassist.experiment.trial_log import TrialLog


def is_spatial(log: TrialLog) -> bool:
    """Whether ``log`` is a spatial trial's (TCP poses (n, 7))."""
    return bool(log.tcp_pose.ndim == 2 and log.tcp_pose.shape[1] == 7)


def write_trial_video(
    log: TrialLog,
    path: str | Path,
    *,
    progress: Callable[[int, int], None] | None = None,
    workers: int | None = None,
    **options: Any,
) -> Path:
    """The trial's MP4 (``render_trial`` or ``render_spatial_trial``, with their other options):
    ``progress(done, total)`` is called with 0 frames done, then after each frame written;
    ``workers`` processes render the frames (None: one per core for long enough videos)."""
    if isinstance(log, TrialLog) and is_spatial(log):
        from mjassist.viz.spatial_video import render_spatial_trial

        return render_spatial_trial(log, path, progress=progress, workers=workers, **options)
    from mjassist.viz.video import render_trial

    return render_trial(log, path, progress=progress, workers=workers, **options)


def write_trial_recording(log: TrialLog, path: str | Path, **options: Any) -> Path:
    """The trial's .rrd (``record_trial`` or ``record_spatial_trial``, with their options:
    ``video`` the trial's MP4 from ``write_trial_video``, ``application_id``), written atomically."""
    if isinstance(log, TrialLog) and is_spatial(log):
        from mjassist.viz.spatial_recording import record_spatial_trial

        return record_spatial_trial(log, path, **options)
    from mjassist.viz.recording import record_trial

    return record_trial(log, path, **options)
