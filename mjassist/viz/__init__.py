"""Looking at trials: offscreen rendering with overlays, MP4 videos and rerun recordings.

Takes a ``Scene`` or a ``TrialLog``, gives frames (``render``), videos (``video``) and ``.rrd``
recordings (``recording``).
"""
