"""(h) The default sweep's cost, projected from one dataset's cells run now; (i) the BPTT
objective's fast path against its plain loop, alternated.

(h) runs every default cell of one (task, seed) (all learners and bases of
``dadbench sweep``) in this process, one after another in the sweep's dispatch order
(:func:`dadbench.results.running.schedule.order_cells`), sharing tunings and single-step fits
through a fresh memo folder as sweep workers do, with BLAS pinned to one thread (the
sweep's default), and times each cell in process CPU seconds. Each cell's ratio to the
committed record of the same cell (``results/runs``, its wall seconds, one BLAS thread)
scales that learner's committed cell-seconds over the whole sweep; the projected wall time
on two cores is half the projected cell-seconds (two workers, longest first). The
committed records were timed at another moment of the shared machine: the load at both
moments is what limits this ratio, and it is said with the figure. Each cell's metrics are
also compared with the committed record's, bit for bit.
"""

from __future__ import annotations

import json
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from . import TARGETS
from .common import loadavg

#: Today's committed total (issue 19) that figure (h) is measured against.
COMMITTED_CELL_SECONDS = 9047.0


def _committed(runs: Path) -> tuple[dict, dict]:
    """Per (learner, base): total committed wall seconds; per (task, learner, base, seed):
    the record."""
    totals: dict[tuple, float] = defaultdict(float)
    cells = {}
    for p in sorted(runs.glob("*.json")):
        rec = json.loads(p.read_text())
        c = rec["config"]
        totals[(c["learner"], c["base"])] += float(rec["timings"]["wall_seconds"])
        cells[(c["task_id"], c["learner"], c["base"], c["seed"])] = rec
    return dict(totals), cells


def sweep_cost_figure(task_ref: str = "pendulum", *, seed: int = 0, runs="results/runs",
                      cache=None, learners=None) -> dict[str, Any]:
    from threadpoolctl import threadpool_limits

    from dadbench.model.tuning_cache import sharing
    from dadbench.results.grids import default_grids
    from dadbench.results.running.runner import run_experiment
    from dadbench.results.running.schedule import order_cells
    from dadbench.results.running.sweep import plan

    totals, committed = _committed(Path(runs))
    cells = order_cells(plan(default_grids(tasks=[task_ref], seeds=[seed],
                                           learners=learners)))
    rows = []
    load0 = loadavg()
    with tempfile.TemporaryDirectory(prefix="dadbench-shared-") as shared, \
            threadpool_limits(limits=1), sharing(shared):
        for c in cells:
            w0, c0 = time.perf_counter(), time.process_time()
            rec = run_experiment(c.task_ref, c.learner, out_dir=None, cache=cache,
                                 **c.run_kwargs())
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            old = committed.get((c.config["task_id"], c.learner, c.config["base"], c.seed))
            same = None if old is None else (
                json.dumps(old["metrics"], sort_keys=True)
                == json.dumps(json.loads(json.dumps(rec["metrics"], default=repr)),
                              sort_keys=True))
            tun = (rec["learner"] or {}).get("tuning") or {}
            rows.append({"cell": c.label, "learner": c.learner, "base": c.config["base"],
                         "cpu_s": cpu, "wall_s": wall,
                         "committed_wall_s": None if old is None else
                         float(old["timings"]["wall_seconds"]),
                         "tuning_shared": tun.get("shared"), "metrics_identical": same})
    projected, ratios = 0.0, {}
    for (learner, base), total in totals.items():
        mine = [r for r in rows if (r["learner"], r["base"]) == (learner, base)
                and r["committed_wall_s"]]
        if not mine:
            projected += total  # not measured: counted at its committed cost
            continue
        ratio = sum(r["cpu_s"] for r in mine) / sum(r["committed_wall_s"] for r in mine)
        ratios[f"{learner} ({base})"] = ratio
        projected += ratio * total
    committed_total = sum(totals.values()) if totals else COMMITTED_CELL_SECONDS
    wall_2 = projected / 2.0
    return {"task": task_ref, "seed": seed, "cells": rows, "ratio_by_learner": ratios,
            "committed_cell_seconds": committed_total,
            "projected_cell_seconds": projected,
            "speedup": committed_total / projected if projected else None,
            "projected_wall_2_cores_s": wall_2, "loadavg_start": load0,
            "loadavg_end": loadavg(), "target": TARGETS["sweep"],
            "met": bool(wall_2 <= 20 * 60)}


def bptt_kernel_figure(task_refs=("pendulum", "helicopter"), *, seed: int = 0,
                       trajectories: int | None = None, pairs: int = 3,
                       cache=None, n_features: int | None = None) -> dict[str, Any]:
    """The BPTT objective and gradient of the optimizer (fast path) against the plain loop
    (``fast=False``, the code before issue 19), alternated in ``pairs`` pairs on the default windows, CPU
    seconds; with their largest relative difference."""
    from threadpoolctl import threadpool_limits

    from dadbench.data.cache import load_or_generate
    from dadbench.learners.bptt import RFFRollout
    from dadbench.learners.windows import window_inputs, windows
    from dadbench.model.dynamics import one_step_pairs
    from dadbench.model.regressors import RFFRidge
    from dadbench.model.rollout import data_bounds
    from dadbench.tasks.task import get_task

    out = {}
    with threadpool_limits(limits=1):
        for ref in task_refs:
            task = get_task(ref)
            ds, _ = load_or_generate(task, seed=seed, trajectories=trajectories, cache=cache)
            tr, U = ds.part("train"), ds.part_inputs("train")
            X, Xn = one_step_pairs(tr, U)
            kw = {} if n_features is None else {"n_features": n_features}
            reg = RFFRidge(sigma=float(np.sqrt(X.shape[1])), alpha=1e-6, **kw).fit(X, Xn)
            fwd = RFFRollout(reg, target="next", bounds=data_bounds(tr),
                             trig_dtype=np.float32)
            X0, Y, mask, _ = windows(tr, horizon=5)
            Uw = window_inputs(U, horizon=5)
            w = 1.0 / mask.sum()
            fast, plain = [], []
            for _ in range(pairs):
                c0 = time.process_time()
                Lf, Gf, _ = fwd.loss_grad(reg.coef_, X0, Y, mask, weight=w, U=Uw)
                c1 = time.process_time()
                Lp, Gp, _ = fwd.loss_grad(reg.coef_, X0, Y, mask, weight=w, U=Uw,
                                          fast=False)
                c2 = time.process_time()
                fast.append(c1 - c0)
                plain.append(c2 - c1)
            ratios = [p / f for p, f in zip(plain, fast, strict=True)]
            out[task.id] = {"windows": int(len(X0)), "state_dim": task.state_dim,
                            "fast_cpu_s": fast, "plain_cpu_s": plain,
                            "speedup_median": float(np.median(ratios)),
                            "loss_rel_diff": abs(Lf - Lp) / abs(Lp),
                            "grad_rel_diff": float(np.abs(Gf - Gp).max() / np.abs(Gp).max())}
    sp = [v["speedup_median"] for v in out.values()]
    return {"tasks": out, "loadavg_end": loadavg(), "target": TARGETS["bptt_kernel"],
            "met": bool(min(sp) >= 2.0)}
