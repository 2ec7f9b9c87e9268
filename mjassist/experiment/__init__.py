"""The paper's experiment: operators, trials, their logs and metrics, the study.

Takes a ``TrialSetup`` (``trial``) and an operator (``operators``), gives a ``TrialLog``
(``trial_log``) and its ``TrialMetrics`` (``metrics``); ``study`` runs participants x trials x
modes into ``trials.csv`` and ``report`` summarises them. ``phases`` is the grip, lift and hold
sequence every trial and task episode shares.
"""
