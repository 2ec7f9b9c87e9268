"""MJCF models and data files shipped with mjassist (found through importlib.resources)."""
