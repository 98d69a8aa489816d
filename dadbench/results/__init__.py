"""Stage 6, results: one run, run records, sweeps, the leaderboard and its figures.

``records`` (the run record's schema, writer and readers; where results go), ``config``
(what defines a run: its hashed configuration), ``runner`` (one run, several runs on one
task), ``scorers`` (a run's extra scores: shift, control, video), ``sweep`` (grids of cells) and ``executors`` (where
cells run), ``leaderboard`` (records to rows), ``report`` (the leaderboard's files, a
run's summary), ``figures``, ``catalogue`` (``dadbench list``).
"""
