"""The one place mjassist's version is defined (pyproject.toml reads it from here)."""

__version__ = "0.2.0"
