"""(k) Bench (c) against the real anchor: the authors' released loop, side by side.

(c) compares incremental normal equations with a home-made refit loop at K = 100. The
anchor that matters is the authors' released code (github.com/arunvenk/DaD), whose loop
:mod:`dadbench.learners.dad_paper` ports: roll out from ``x_0``, filter, and refit from
scratch on a uniform subsample of at most 200k rows of the aggregate. ``dad-paper`` with
``max_train_size=200_000`` is that loop as released (a new regressor, standardization and
frequencies every refit); without the cap it is dadbench's incremental version (every
row, in the normal equations). This figure fits, on the same data (seed 0, the default
K), with the same RFF width and penalty (one one-step-cv tuning, then fixed for all), at
the harness's pinned BLAS threads, for ``N`` iterations:

* ``released``: ``dad-paper``, ``max_train_size=200_000`` (refit from scratch);
* ``dad-paper``: dadbench's incremental ``dad-paper``;
* ``dad``: dadbench's default ``dad`` (its variant family, early-stopped), ``iterations=N``;

and reports each one's CPU and wall seconds, rows, chosen iterate and test error (the
record's headline: normalized multi-step error on the clean test split).
"""

from __future__ import annotations

from typing import Any

from . import TARGETS
from .common import timed

#: The release's refit cap (``max_train_size``).
RELEASED_CAP = 200_000


def anchor_figure(task, *, K: int, N: int, cache, n_features=None) -> dict[str, Any]:
    """The three fits of the module docstring on ``task``, ``K`` trajectories, ``N``
    iterations; ratios against the released loop."""
    from dadbench.data import load_or_generate
    from dadbench.learners import DaD
    from dadbench.learners.dad_paper import DaDPaper
    from dadbench.model.metrics import evaluate
    from dadbench.model.tuning import tune_rff

    ds, _ = load_or_generate(task, seed=0, trajectories=int(K), cache=cache)
    train, val, test = ds.part("train"), ds.part("val"), ds.part("test", clean=True)
    U = {s: ds.part_inputs(s) for s in ("train", "val", "test")}
    fixed = {} if n_features is None else {"n_features": int(n_features)}
    best, _ = tune_rff(train, val=val, fixed=fixed, train_inputs=U["train"],
                       val_inputs=U["val"])
    params = {**fixed, **best}
    arms = {
        "released": lambda: DaDPaper(iterations=N, base_params=params,
                                     max_train_size=RELEASED_CAP),
        "dad-paper": lambda: DaDPaper(iterations=N, base_params=params),
        "dad": lambda: DaD(iterations=N, base_params=params),
    }
    out: dict[str, Any] = {}
    for name, make in arms.items():
        est = make()
        _, wall, cpu = timed(lambda est=est: est.fit(train, val, train_inputs=U["train"],
                                                       val_inputs=U["val"]))
        h = est.history_
        out[name] = {
            "cpu_s": cpu, "wall_s": wall,
            "test_nrmse_pct": evaluate(est, test, inputs=U["test"])["nrmse_pct"],
            "val_nrmse_pct": h[est.best_iteration_]["val_nrmse_pct"],
            "single_step_test_nrmse_pct": evaluate(est.single_step_model_, test,
                                                   inputs=U["test"])["nrmse_pct"],
            "best_iteration": int(est.best_iteration_), "iterations_run": len(h) - 1,
            "variant": getattr(est, "variant_", None),
            "refit_rows": [int(r["aggregate_size"]) for r in h],
            "pairs_seen": int(h[-1].get("pairs_seen") or h[-1]["aggregate_size"]),
        }
    rel = out["released"]
    for name in ("dad-paper", "dad"):
        out[name]["released_cpu_over_this"] = rel["cpu_s"] / out[name]["cpu_s"]
        out[name]["released_wall_over_this"] = rel["wall_s"] / out[name]["wall_s"]
    return {"task": task.id, "trajectories": int(K), "iterations": int(N),
            "base_params": params, "released_cap": RELEASED_CAP, "arms": out,
            "target": TARGETS["anchor"],
            "met": bool(out["dad-paper"]["cpu_s"] < rel["cpu_s"])}
