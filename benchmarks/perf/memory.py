"""(b) Peak RSS of DaD (RFF ridge) at two iteration counts, each fit in a fresh process."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from typing import Any

from . import TARGETS
from .common import REPO_ROOT, child_env, dataset, make_dad, tuned_params


def child_rss(task_ref: str, K: int, N: int, cache, n_features) -> dict[str, Any]:
    """Run in a fresh process (``python -m benchmarks.perf --child-rss SPEC``): fit DaD for
    N iterations, report peak RSS."""
    import tracemalloc

    from dadbench.tasks.task import get_task

    task = get_task(task_ref)
    train, val = dataset(task, K, cache)
    rss_data = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    params = tuned_params(train, val, n_features)
    tracemalloc.start()  # numpy reports its buffers to tracemalloc: DaD's own peak
    est = make_dad(N, params).fit(train, val)
    traced_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    agg = int(est.model_.regressor.n_samples_) if hasattr(est.model_.regressor,
                                                          "n_samples_") else None
    return {"N": int(N), "ru_maxrss_kib": int(resource.getrusage(
        resource.RUSAGE_SELF).ru_maxrss), "ru_maxrss_after_data_kib": int(rss_data),
        "fit_traced_peak_kib": int(traced_peak // 1024),
        "aggregate_rows_final_model": agg,
        "aggregate_rows_total": int(sum(h.get("added", 0) for h in est.history_))}


def memory_figure(task, *, K: int, Ns, threads: int, cache, n_features=None) -> dict[str, Any]:
    """Peak RSS at two iteration counts, each fit in its own fresh process."""
    dataset(task, K, cache)  # generate once, so both children read the cache
    env = child_env(threads, cache)
    # the harness is not installed: the child finds ``benchmarks`` through the repo root
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH"))
                                        if p)
    runs = []
    for N in Ns:
        cmd = [sys.executable, "-m", "benchmarks.perf", "--child-rss",
               json.dumps({"task": task.id, "K": int(K), "N": int(N),
                           "cache": None if cache is None else str(cache),
                           "n_features": n_features})]
        res = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        if res.returncode != 0:
            raise RuntimeError(f"RSS child failed: {res.stderr.strip()[-2000:]}")
        runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
    lo, hi = runs[0]["ru_maxrss_kib"], runs[-1]["ru_maxrss_kib"]
    growth = hi / lo - 1.0
    # the process RSS includes ~300 MB of imported libraries; the traced peak of the fit
    # alone (numpy buffers) is the sensitive measure of growth with N
    fit_growth = runs[-1]["fit_traced_peak_kib"] / runs[0]["fit_traced_peak_kib"] - 1.0
    return {"task": task.id, "trajectories": int(K), "runs": runs,
            "rss_growth": growth, "fit_traced_peak_growth": fit_growth,
            "target": TARGETS["memory"],
            "met": bool(abs(growth) <= 0.10 and abs(fit_growth) <= 0.10)}
