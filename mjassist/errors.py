"""The exception hierarchy: one root, one subclass per kind of failure.

Every bad-input error also derives from ``ValueError`` (or ``TypeError``) so callers that
catch the builtin still work; messages name the bad value and what is valid.
"""

from __future__ import annotations


class MjassistError(Exception):
    """Root of every error mjassist raises on purpose."""


class InvalidArgumentError(MjassistError, ValueError):
    """An argument has the wrong value: out of range, NaN, unknown name."""


class InvalidTypeError(MjassistError, TypeError):
    """An argument has the wrong type."""


class SceneError(MjassistError):
    """A scene cannot be built: too many objects to fit, or physics that does not settle."""


class SceneFileError(SceneError, ValueError):
    """A user's MJCF scene file is missing, does not parse, or breaks the planar contract."""


class SimulationError(MjassistError):
    """The physics produced non-finite values or MuJoCo raised a warning mid-run."""


class DataFileError(MjassistError, ValueError):
    """A data file (demonstration, contact model) is missing, truncated, corrupt or of another kind."""


class NumericalError(MjassistError):
    """A computation produced non-finite or unstable numbers (for example LQR gains)."""


class OutputError(MjassistError):
    """An output cannot be written: the folder is read-only, a file stands where a folder must,
    or the name has an extension the writer does not know."""


class StudyFileError(MjassistError, ValueError):
    """A study's files on disk (trials.csv, its config) are corrupt or belong to another study."""


class ClusterError(MjassistError):
    """A Dask cluster cannot be used: distributed is not installed, the scheduler cannot be
    reached, or a task was lost with every worker it ran on."""


class NotSupportedError(MjassistError, ValueError):
    """A valid request the chosen world does not support yet (for example trials in the
    spatial world before its assistance exists)."""
