"""Scenes: procedural clutter and users' MJCF files, settled in physics, with ground truth.

Takes a seed (or an MJCF path), gives a ``Scene`` (``scene.Scene``): the compiled model, the
settled state, per-object metadata (``objects``, ``outline``) and the gripper's ``Hand``.
``clutter`` places props, ``user_scene`` and ``checks`` load and validate users' files,
``physics`` settles and checks health, ``truth`` is ground truth for evaluation only. The
spatial world's siblings: ``spatial_scene.SpatialScene`` (``spatial_objects``, ``spatial_clutter``,
``spatial_info``, ``spatial_user``); ``worlds`` picks either by name; ``export`` writes a settled
scene of either world as MJCF.
"""
