"""How much the BLAS thread count changes a run's errors (the tolerance in
docs/reliability.md and tests/test_determinism.py).

Runs DaD (2 iterations, RFF ridge) on a few pendulum / cartpole configurations with
threadpoolctl limits of 1 and 2 BLAS threads, and prints the relative change of the
headline and per-trajectory normalized errors, and whether the tuned (sigma, lambda), the
chosen DaD iterate and the dataset stayed the same.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/blas_threads.py
"""

from __future__ import annotations

import sys
import tempfile

import numpy as np
from threadpoolctl import threadpool_limits

from dadbench.results.records import test_metrics
from dadbench.results.running.runner import run_experiment

CASES = [
    ("pendulum", 30, {"n_features": 200}),
    ("cartpole", 30, {"n_features": 200}),
    ("pendulum", 30, {"n_features": 200, "sigma": 6.93, "alpha": 1e-8}),
    ("cartpole", 20, {"n_features": 100, "sigma": 8.94, "alpha": 1e-6}),
    ("cartpole", 30, {"n_features": 200, "sigma": 8.94, "alpha": 1e-4}),
    ("pendulum", 20, {"n_features": 100, "sigma": 3.0, "alpha": 1e-8}),
    ("cartpole", 20, {"n_features": 100, "sigma": 4.0, "alpha": 1e-8}),
]


def main() -> None:
    worst = 0.0
    with tempfile.TemporaryDirectory() as cache:
        for task, K, bp in CASES:
            out = {}
            for n in (1, 2):
                with threadpool_limits(limits=n, user_api="blas"):
                    out[n] = run_experiment(task, "dad", seed=1, trajectories=K, iterations=2,
                                            base_params=bp, out_dir=None, cache=cache)
            a, b = out[1], out[2]
            ta, tb = test_metrics(a), test_metrics(b)
            ha, hb = ta["nrmse_pct"], tb["nrmse_pct"]
            pa = np.array(ta["per_trajectory_pct"])
            pb = np.array(tb["per_trajectory_pct"])
            per = float(np.max(np.abs(pa - pb) / pa))
            worst = max(worst, per)
            same = (a["learner"]["best_iteration"] == b["learner"]["best_iteration"],
                    (a["learner"]["tuning"] or {}).get("best")
                    == (b["learner"]["tuning"] or {}).get("best"),
                    a["dataset"]["hash"] == b["dataset"]["hash"])
            print(f"{task} K={K} {bp}: err {ha:.3f} %, headline rel {abs(ha - hb) / ha:.2e}, "
                  f"per-trajectory max rel {per:.2e}, same best iterate / tuning / data: "
                  f"{same}", flush=True)
    print(f"worst per-trajectory relative change: {worst:.2e}", file=sys.stderr)


if __name__ == "__main__":
    main()
