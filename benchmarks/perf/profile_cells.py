"""(m) Where a sweep cell's time goes: cProfile of the costliest cells of one dataset.

Each cell is one :func:`dadbench.results.running.runner.run_experiment`, run as a sweep worker
runs it (one BLAS thread, the shared-work memo in a fresh temporary folder, so the
tuning is computed here once and reused by the later cells as in a sweep). Reported per
cell: its CPU seconds under the profiler and the functions with the largest own time
(``tottime``), each with its share of the cell. The profiler adds overhead to Python
calls, not to the compiled kernels that dominate these cells.
"""

from __future__ import annotations

import cProfile
import pstats
import tempfile
import time
from pathlib import Path
from typing import Any

from .common import loadavg

#: (learner, base) of the cells profiled: the four that carry most of the sweep's time.
CELLS = (("dad", "tree"), ("dad", "rff"), ("bptt", "rff"), ("lagged-error", "rff"))


def _where(file: str, line: int, func: str) -> str:
    p = Path(file)
    for pkg in ("dadbench", "sklearn", "scipy", "numpy", "joblib"):
        if pkg in p.parts:
            i = p.parts.index(pkg)
            return f"{'/'.join(p.parts[i:])}:{line} {func}"
    return f"{p.name}:{line} {func}" if file != "~" else func


def top_functions(stats: pstats.Stats, total: float, n: int) -> list[dict[str, Any]]:
    """The ``n`` functions with the largest own time, with their share of ``total``."""
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:n]
    return [{"function": _where(*key), "calls": int(v[1]), "tottime_s": float(v[2]),
             "share": float(v[2]) / total if total else None} for key, v in rows]


def cell_profile_figure(task_ref: str = "helicopter", *, seed: int = 0, cells=CELLS,
                        trajectories: int | None = None, iterations: int | None = None,
                        top: int = 5, cache=None) -> dict[str, Any]:
    """Profile ``cells`` ((learner, base) pairs) on one dataset; ``trajectories`` and
    ``iterations``: smaller than the sweep's (the smoke sizes), default the sweep's."""
    from threadpoolctl import threadpool_limits

    from dadbench.model.tuning_cache import sharing
    from dadbench.results.grids import TREE_BASE, TREE_BASE_PARAMS, TREE_LEARNER_PARAMS
    from dadbench.results.running.runner import run_experiment

    out, load0 = [], loadavg()
    with tempfile.TemporaryDirectory(prefix="dadbench-profile-") as shared, \
            threadpool_limits(limits=1), sharing(shared):
        for learner, base in cells:
            kw = ({"base": TREE_BASE, "base_params": dict(TREE_BASE_PARAMS),
                   "learner_params": dict(TREE_LEARNER_PARAMS)} if base == "tree" else
                  {"base": base})
            prof = cProfile.Profile()
            c0 = time.process_time()
            prof.enable()
            rec = run_experiment(task_ref, learner, seed=seed, trajectories=trajectories,
                                 iterations=iterations, out_dir=None, cache=cache, **kw)
            prof.disable()
            cpu = time.process_time() - c0
            st = pstats.Stats(prof)
            out.append({"cell": f"{rec['config']['task_id']}/{learner}/{base}/seed{seed}",
                        "cpu_s": cpu, "profiled_s": float(st.total_tt),
                        "test_nrmse_pct": rec["metrics"]["test"]["nrmse_pct"],
                        "top": top_functions(st, float(st.total_tt), top)})
    return {"task": task_ref, "seed": seed, "iterations": iterations, "cells": out,
            "loadavg_start": load0,
            "loadavg_end": loadavg(), "target": "where the time goes (no target)",
            "met": True}
