"""Context-awareness: candidate grasps from one demonstration.

Takes ``SurfaceFeatures`` and a ``ContactModel`` (learnt from a ``Demonstration``: ``demo``,
``contact_model``), gives a ranked ``GraspSet`` (``generate``: query densities ``query`` on the
KDE ``kde``, closing ``closing``, selection ``select``, collision checks ``grasps``), optionally
verified in physics (``verify``); ``antipodal`` is the baseline.
"""
