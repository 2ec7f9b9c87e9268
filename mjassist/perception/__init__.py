"""Sensing: the planar range scanner and the paper's surface features.

Takes a ``Scene`` (and ``MjData``), gives a ``RangeScan`` (``sensing``, MuJoCo ray casting) and
``SurfaceFeatures`` s = (p, theta, r) (``features``: PCA normals, curvature).
"""
