"""(f) DaD time against the number of trajectories K."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import TARGETS
from .common import dataset, make_dad, timed, tuned_params


def scaling_figure(task, *, Ks, N: int, cache, n_features=None) -> dict[str, Any]:
    """DaD fit time (fixed sigma / alpha, N iterations) against K; linear fit."""
    params = None
    rows = []
    for K in Ks:
        train, val = dataset(task, K, cache)
        if params is None:
            params = tuned_params(train, val, n_features)
        _, _, t0 = timed(lambda: make_dad(0, params).fit(train, val))  # noqa: B023
        est, _, t = timed(lambda: make_dad(N, params).fit(train, val))  # noqa: B023
        rows.append({"K": int(K), "train_trajectories": int(len(train)),
                     "fit_cpu_s": t, "iterate0_cpu_s": t0,
                     "per_iteration_cpu_s": (t - t0) / max(N, 1),
                     "rows_per_iteration": int(np.mean([h["added"] for h in
                                                        est.history_[1:]])) if N else 0})
    Kv = np.array([r["train_trajectories"] for r in rows], dtype=float)
    tv = np.array([r["per_iteration_cpu_s"] if N else r["fit_cpu_s"] for r in rows])
    slope, icpt = np.polyfit(Kv, tv, 1)
    pred = slope * Kv + icpt
    r2 = 1.0 - np.sum((tv - pred) ** 2) / max(np.sum((tv - tv.mean()) ** 2), 1e-300)
    per_traj = (tv / Kv).tolist()
    # None where a time is not positive (tiny sizes: the N-iteration fit timed faster
    # than iterate 0 alone), as bench.json stores it
    exponent = float(np.polyfit(np.log(Kv), np.log(tv), 1)[0]) if np.all(tv > 0) else None
    # Linear means t = a + b K: a K-independent part (the (p, p) solve) is allowed, and
    # makes the log-log exponent of t itself < 1 at small K. What would not be linear is
    # a growing marginal cost: the quadratic term of a quadratic fit, as a share of the
    # time at the largest K, measures it.
    curv = None
    if len(Kv) >= 3:
        c2 = float(np.polyfit(Kv, tv, 2)[0])
        curv = c2 * Kv[-1] ** 2 / tv[-1]
    marginal = (np.diff(tv) / np.diff(Kv)).tolist()
    met = bool(r2 >= 0.98 and (curv is None or abs(curv) <= 0.10))
    return {"task": task.id, "iterations": int(N), "runs": rows,
            "linear_fit": {"slope_s_per_traj": float(slope), "intercept_s": float(icpt),
                           "r2": float(r2)},
            "per_trajectory_s": per_traj, "marginal_s_per_traj": marginal,
            "quadratic_share_at_max_K": curv, "loglog_exponent": exponent,
            "target": TARGETS["scaling"], "met": met}
