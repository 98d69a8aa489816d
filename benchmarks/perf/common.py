"""What every figure shares: timers, the machine facts, the dataset and DaD of a figure,
and the environment of a child process."""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

#: The repository root (``benchmarks/`` is not installed: children find it through here).
REPO_ROOT = Path(__file__).resolve().parents[2]


# -- timing ------------------------------------------------------------------------------
def clock() -> tuple[float, float]:
    """Wall and process CPU time, now."""
    return time.perf_counter(), time.process_time()


def timed(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    """``fn()``, its wall seconds and its CPU seconds."""
    w0, c0 = clock()
    out = fn()
    w1, c1 = clock()
    return out, w1 - w0, c1 - c0


def best_of(fn: Callable[[], Any], repeats: int) -> dict[str, float]:
    """Minimum wall and CPU seconds of ``fn`` over ``repeats`` calls (after one warm-up
    when ``repeats`` > 1)."""
    if repeats > 1:
        fn()
    walls, cpus = [], []
    for _ in range(max(1, repeats)):
        _, w, c = timed(fn)
        walls.append(w)
        cpus.append(c)
    return {"wall": min(walls), "cpu": min(cpus)}


def loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return None


# -- the machine -------------------------------------------------------------------------
def machine(threads: int) -> dict[str, Any]:
    """Machine, BLAS and thread facts recorded with every result."""
    import mujoco
    from threadpoolctl import threadpool_info

    from dadbench.results.records import machine_info

    info = machine_info()
    info["blas_pinned_threads"] = int(threads)
    info["threadpools"] = [{k: t.get(k) for k in ("user_api", "internal_api", "num_threads",
                                                    "version", "architecture")}
                           for t in threadpool_info()]
    try:
        model = next(ln.split(":", 1)[1].strip() for ln in
                     Path("/proc/cpuinfo").read_text().splitlines()
                     if ln.startswith("model name"))
        info["cpu_model"] = model
    except (OSError, StopIteration):
        info["cpu_model"] = platform.processor()
    info["numpy"] = np.__version__
    info["mujoco"] = mujoco.__version__
    info["loadavg_start"] = loadavg()
    return info


def child_env(threads: int, cache=None) -> dict[str, str]:
    """This process's environment for a child with ``threads`` BLAS threads (and the
    dataset cache ``cache``, if given)."""
    from dadbench.threads import blas_env

    env = {**os.environ, **blas_env(threads)}
    if cache is not None:
        env["DADBENCH_CACHE"] = str(cache)
    env.setdefault("MUJOCO_GL", "disable")
    return env


# -- data and DaD ------------------------------------------------------------------------
def dataset(task, K: int, cache):
    """Train and validation trajectories of ``task`` (seed 0, ``K`` trajectories)."""
    from dadbench.data import load_or_generate

    ds, _ = load_or_generate(task, seed=0, trajectories=int(K), cache=cache)
    return ds.part("train"), ds.part("val")


def tuned_params(train, val, n_features: int | None) -> dict[str, Any]:
    """Tuned sigma / alpha (one one-step-cv search), so later fits skip tuning."""
    from dadbench.model.tuning import tune_rff

    fixed = {} if n_features is None else {"n_features": int(n_features)}
    best, _ = tune_rff(train, val=val, fixed=fixed)
    return {**fixed, **best}


def make_dad(iterations: int, params: dict[str, Any]):
    """DaD (default configuration) with fixed base parameters: no tuning runs in a fit."""
    from dadbench.learners import DaD

    return DaD(iterations=int(iterations), base_params=dict(params), random_state=0)
