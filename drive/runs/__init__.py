"""The run skeleton every learner shares, knowing no learner: the ``Workspace`` loop (preflight, epochs,
validation, selection, checkpoints, one test, the results files), checkpoint files, the run folder and its
record, the process-group helpers, and the generic preflight checks a learner's own checks build on."""
