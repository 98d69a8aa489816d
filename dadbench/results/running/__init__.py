"""Running: what makes run records.

``config`` (what defines a run: its hashed configuration), ``runner`` (one run, several
runs on one task), ``scorers`` (a run's extra scores: shift, control, video) and
``uncertainty`` (an ensemble's probabilistic score), ``sweep`` (a grid's cells planned
and driven), ``executors`` (where cells run: this process, a pool, Ray) and
``schedule`` (the order they are dispatched in). The records and grids they write and
plan are :mod:`dadbench.results.records` and :mod:`dadbench.results.grids`.
"""
