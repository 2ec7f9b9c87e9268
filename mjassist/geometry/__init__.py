"""Pose spaces, behind one interface.

Takes and gives plain arrays of poses. ``space.PoseSpace`` is the interface every stage reaches
poses through (compose, inverse, between, translation, rotation distance, wrap, interpolation and
the distances kernels use); ``space.SE2`` implements it on the paper's x-z plane (``se2`` holds
the algebra) and an SE(3) space slots in beside it. ``plane`` owns the embedding of the x-z plane
in MuJoCo's 3D world. Imports nothing else of mjassist but its errors and checks.
"""
