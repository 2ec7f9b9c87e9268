"""The human-study protocol (``mjassist session``): a plan, each participant's session, a report.

Takes the study's design (participants, modes, trials per block, a seed, a world) and gives a
``Schedule`` (``schedule``: a balanced Latin square of mode order, the same held-out scenes in
every block, practice on development scenes); ``runner`` runs one participant's schedule through
callables the viewer provides (a trial, a questionnaire, a text to show) into that participant's
own files (``participant_files``: trials.csv with evaluate's columns, answers.jsonl,
session.json), resumable at the first trial or questionnaire not on disk; ``questionnaires``
holds the raw NASA-TLX, the SUS and the mode preference; ``report`` reads every participant back
into evaluate's trials.csv, summary, report and plots plus the questionnaires' statistics
(``analysis``, ``report_md``); ``command`` is the command line's ``session`` parser and imports
nothing heavy, so that ``--help`` answers at once.
"""
