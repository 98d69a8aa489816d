"""Where results go by default (re-exported by :mod:`dadbench.results.records`).

A leaf with no imports, so that the command line can show these defaults in ``--help``
without loading the results stage.
"""

from pathlib import Path

#: The leaderboard files (``leaderboard.md``, ``.csv``) and ``figures/``.
RESULTS_DIR = Path("results")
#: Run records, one JSON file per run.
RUNS_DIR = RESULTS_DIR / "runs"
