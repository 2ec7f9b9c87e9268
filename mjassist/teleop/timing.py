"""The teleop control loop's wall-clock record (``ControlTiming``): the period between
consecutive control steps, the real-time factor, the display's frame rate."""

from __future__ import annotations

import math

import numpy as np


class ControlTiming:
    """The control loop's wall-clock record: the period between consecutive control steps and
    the trial time they advanced, for the state log and the session's summary."""

    def __init__(self, dt_s: float) -> None:
        self.dt_s, self.periods_s, self.dropped_s = dt_s, list[float](), 0.0
        self.frames, self.display_s = 0, 0.0  # frames drawn, and the wall time the display ran
        self._last: float | None = None

    def tick(self, wall_s: float) -> float:
        """A control step at ``wall_s`` (perf_counter s); returns the period since the last, s
        (NaN for the first after a pause)."""
        period = math.nan if self._last is None else wall_s - self._last
        if self._last is not None:
            self.periods_s.append(period)
        self._last = wall_s
        return period

    def pause(self) -> None:
        """The loop stops (a new scene, quit): the next step starts a new run of periods."""
        self._last = None

    def summary(self) -> dict[str, float]:
        """p50 / p99 / max of the control period (ms, against the plan's ``target_ms``) and the
        real-time factor: trial time advanced over the wall time it took."""
        p = np.array(self.periods_s)
        if len(p) == 0:
            return {"control_steps": 0}
        return {
            "control_steps": len(p) + 1,
            "control_period_target_ms": 1e3 * self.dt_s,
            "control_period_p50_ms": float(1e3 * np.percentile(p, 50)),
            "control_period_p99_ms": float(1e3 * np.percentile(p, 99)),
            "control_period_max_ms": float(1e3 * p.max()),
            "real_time_factor": float(len(p) * self.dt_s / p.sum()),
            "dropped_s": float(self.dropped_s),
            "display_frames": self.frames,
            "display_fps": self.frames / self.display_s if self.display_s > 0 else math.nan,
        }
