"""Sensing: the planar range scanner and the paper's surface features.

Takes a ``Scene`` (and ``MjData``), gives a ``RangeScan`` (``sensing``, MuJoCo ray casting) and
``SurfaceFeatures`` s = (p, theta, r) (``features``: PCA normals, curvature). In the spatial world
``depth`` renders the depth cameras into a fused ``PointCloud`` and ``surface3d`` fits
``SpatialFeatures`` (normals, principal curvatures, frames); ``sense`` senses a scene of either
world, ``features_file`` saves and loads ``features.npz``.
"""
