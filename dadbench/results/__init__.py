"""Stage 7, results: runs and their records, sweeps, the leaderboard and its figures.

Two subpackages over one shared layer, split by what a module does with a run record:

* this package's own modules, the contract both halves speak: ``records`` (the run
  record's schema, its writer and readers; where results go), ``record_read`` (reading a
  record safely: version first, then the fields every reader relies on) and ``grids``
  (a sweep's :class:`~dadbench.results.grids.Cell` and
  :class:`~dadbench.results.grids.Grid`, and the default leaderboard's grids);
* :mod:`dadbench.results.running` *makes* records: what defines a run (``config``),
  one run (``runner``), its extra scores (``scorers``, ``uncertainty``), a sweep of
  cells (``sweep``), where cells run (``executors``) and in which order (``schedule``);
* :mod:`dadbench.results.reporting` *reads* records (and the registries) and shows
  them: the leaderboard's rows (``leaderboard``, ``rows``, ``ranking``, ``stats``,
  ``paper``), its sections as blocks (``doc``, ``board``, ``headline``, ``table2``,
  ``control_board``), its files (``report``, ``html``), figures (``plotting``,
  ``figures``, ``video_figures``), one record's summary (``show``) and the listing of
  ``dadbench list`` (``catalogue``, ``catalogue_build``).

Running and reporting import the shared layer, never each other
(``tests/test_architecture.py``): a report never needs to run anything, and a run
never renders a report.
"""
