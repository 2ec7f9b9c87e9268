"""A person at the keypad: the MuJoCo viewer session and its viewer-free stepping.

Takes a ``TrialSetup`` and the viewer's key presses, gives ``TrialLog`` records; ``trial`` is the
stepping and key map, ``session`` the viewer. ``python -m mjassist.teleop`` is ``mjassist teleop``.
"""
