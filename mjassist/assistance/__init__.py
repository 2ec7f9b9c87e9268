"""User-awareness: reach trajectories, the LTV-LQR bank, intention detection, arbitration.

Takes a ``Scene`` and candidates, gives an ``AssistancePlan`` (``plan``: ``trajectory`` bank and
``lqr`` gains); the ``Assistant`` (``assist``) turns the user's input into gripper commands each
control step, through the ``IntentEstimator`` (``intent``) and one arbitration per mode
(``arbitration``).
"""
