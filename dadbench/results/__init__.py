"""Stage 6, results: one run, run records, sweeps, the leaderboard and its figures."""
