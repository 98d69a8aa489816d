"""(c) Incremental normal equations against refitting on the whole aggregate.

:func:`refit_dad` is the reference the package's DaD (``dadbench.learners.dad``) is
measured against: the reference code's approach, which rebuilds features and Gram from
the whole aggregate every iteration. It is a measurement reference, not a learner, and
is not shipped in the package.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from . import TARGETS
from .common import dataset, make_dad, tuned_params


def refit_dad(train, val, params: dict[str, Any], iterations: int, *, starts="every",
              stride=1, horizon=5, truncate=None, target="next", cap: int | None = None,
              random_state: int = 0, on_iteration=None):
    """DaD that rebuilds features and Gram from the whole aggregate every iteration (the
    reference code's approach), with the same feature map as iterate 0 so that its iterates
    equal the incremental learner's up to rounding. ``cap`` subsamples the aggregate to at
    most that many rows, as the reference code does (``None``: keep everything).

    Returns the list of fitted coefficient matrices, one per iterate.
    """
    import copy

    from dadbench.learners.dad import dad_pairs
    from dadbench.model.dynamics import DynamicsModel, make_targets, one_step_pairs
    from dadbench.model.metrics import normalized_error_pct
    from dadbench.model.regressors import RFFRidge
    from dadbench.model.rollout import data_bounds

    rng = np.random.default_rng(random_state)
    bounds = data_bounds(train)
    X0, Xn0 = one_step_pairs(train)
    aggX, aggY = [X0], [make_targets(X0, Xn0, target)]
    reg = RFFRidge(**{"random_state": random_state, **params}).fit(aggX[0], aggY[0])
    coefs = [reg.coef_.copy()]
    model = DynamicsModel(reg, target=target, bounds=bounds)

    def evaluate(it):  # the same per-iterate work as DaD.fit: train and val error
        normalized_error_pct(model.simulate(train).states, train)
        normalized_error_pct(model.simulate(val).states, val)
        if on_iteration is not None:
            on_iteration(it, model)

    evaluate(0)
    for it in range(1, int(iterations) + 1):
        Xh, Xn, _ = dad_pairs(model, train, starts=starts, stride=stride, horizon=horizon,
                              truncate=truncate)
        aggX.append(Xh)
        aggY.append(make_targets(Xh, Xn, target))
        AX, AY = np.concatenate(aggX), np.concatenate(aggY)
        if cap is not None and len(AX) > cap:
            keep = np.sort(rng.choice(len(AX), size=int(cap), replace=False))
            AX, AY = AX[keep], AY[keep]
        new = copy.copy(reg)  # same standardization and frequencies, nothing accumulated
        G, B, _ = new.accumulate(AX, AY)
        new.gram_, new.moment_, new.n_samples_ = G, B, len(AX)
        new.coef_ = new.solve(G, B, len(AX))
        reg = new
        model = DynamicsModel(reg, target=target, bounds=bounds)
        coefs.append(reg.coef_.copy())
        evaluate(it)
    return coefs


def incremental_figure(task, *, K: int, N: int, cache, n_features=None) -> dict[str, Any]:
    """Cumulative CPU time against N: incremental DaD and refit-everything DaD."""
    train, val = dataset(task, K, cache)
    params = tuned_params(train, val, n_features)

    def curve(run):
        marks: list[float] = []
        coefs: list[np.ndarray] = []

        def hook(it, model):
            marks.append(time.process_time() - c0)
            coefs.append(np.array(model.regressor.coef_))

        c0 = time.process_time()
        out = run(hook)
        return marks, coefs, out

    cfg = {k: getattr(make_dad(N, params), k) for k in ("starts", "stride", "horizon",
                                                         "truncate", "target")}
    inc_marks, inc_coefs, inc = curve(
        lambda hook: make_dad(N, params).fit(train, val, on_iteration=hook))
    ref_marks, ref_coefs, _ = curve(
        lambda hook: refit_dad(train, val, params, N, on_iteration=hook, **cfg))
    # both hooks fire after iterate 0 and after each iteration: time of iterations 1..n
    inc_iter = np.array(inc_marks[1:]) - inc_marks[0]
    ref_iter = np.array(ref_marks[1:]) - ref_marks[0]
    ratios = (ref_iter / inc_iter).tolist()
    # same iterates up to rounding (same feature map, same aggregate)
    rel = float(max(np.linalg.norm(a - b) / np.linalg.norm(a)
                    for a, b in zip(inc_coefs, ref_coefs, strict=True)))
    rows_inc = [int(h["aggregate_size"]) for h in inc.history_]
    return {
        "task": task.id, "trajectories": int(K), "iterations": int(N), "dad_config": cfg,
        "aggregate_rows": rows_inc,
        "refit_rows_processed_total": int(sum(rows_inc[1:])),
        "incremental_rows_processed_total": int(rows_inc[-1] - rows_inc[0]),
        "incremental_cum_cpu_s": inc_iter.tolist(), "refit_cum_cpu_s": ref_iter.tolist(),
        "ratio_vs_N": ratios, "ratio_at_N": ratios[-1] if ratios else None,
        "final_coef_rel_diff": rel,
        "target": TARGETS["incremental"],
        "met": bool(ratios and ratios[-1] >= 10.0 and ratios[-1] >= ratios[0]),
    }
