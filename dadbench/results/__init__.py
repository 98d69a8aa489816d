"""Stage 6, results: one run, run records, sweeps, the leaderboard and its figures.

``records`` (the run record's schema, writer and readers; where results go), ``runner``
(one run, several runs on one task), ``sweep`` (grids of cells) and ``executors`` (where
cells run), ``leaderboard`` (records to rows), ``report`` (the leaderboard's files, a
run's summary), ``figures``, ``catalogue`` (``dadbench list``).
"""
