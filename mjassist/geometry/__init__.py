"""Pose spaces, behind one interface.

Takes and gives plain arrays of poses. ``space.PoseSpace`` is the interface every stage reaches
poses through (compose, inverse, between, translation, rotation distance, wrap, interpolation and
the distances kernels use); ``space.SE2`` implements it on the paper's x-z plane (``se2`` holds
the algebra) and ``space.SE3`` in MuJoCo's 3D world, poses (x, y, z, qw, qx, qy, qz) (``se3``
holds the quaternion algebra). ``plane`` owns the embedding of the x-z plane in that world.
Imports nothing else of mjassist but its errors and checks.
"""
