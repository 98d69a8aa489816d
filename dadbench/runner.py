"""One benchmark run: task -> dataset -> learner -> metrics -> record.

:func:`run_experiment` is the single implementation behind ``dadbench run`` and every
sweep cell. It fits the requested learner, obtains the single-step baseline *on the same
data* (DaD's iterate 0 when the learner is DaD, so it is not fit twice), scores both on
the held-out test trajectories against the clean simulator states, and writes one JSON
record atomically.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from dadbench.data import load_or_generate
from dadbench.learners import SingleStep, get_learner_class, make_learner
from dadbench.metrics import evaluate
from dadbench.records import (
    RECORD_VERSION,
    config_hash,
    git_commit,
    machine_info,
    now_iso,
    package_versions,
    write_record,
)
from dadbench.regressors import base_name
from dadbench.tasks import get_task

DEFAULT_OUT = Path("results") / "runs"


def run_config(task, learner: str, *, seed: int = 0, trajectories: int | None = None,
               iterations: int | None = None, base: Any = "rff",
               base_params: dict | None = None, learner_params: dict | None = None) -> dict:
    """The configuration that defines a run (and a sweep cell); hashed into its name."""
    cls = get_learner_class(learner)
    lp = dict(learner_params or {})
    if iterations is not None and "iterations" in cls._get_param_names():
        lp["iterations"] = int(iterations)
    return {
        "task_id": task.id,
        "spec_hash": task.spec_hash,
        "learner": learner,
        "base": base_name(base),
        "base_params": dict(base_params or {}),
        "learner_params": lp,
        "seed": int(seed),
        "trajectories": int(trajectories or task.spec.simulation.trajectories),
    }


def run_experiment(task_ref, learner: str, *, seed: int = 0, trajectories: int | None = None,
                   iterations: int | None = None, base: Any = "rff",
                   base_params: dict | None = None, learner_params: dict | None = None,
                   out_dir: str | Path | None = DEFAULT_OUT, cache: str | Path | None = None,
                   progress=None, command: str | None = None, dataset=None) -> dict:
    """Run one learner on one task and seed; return (and write) its record.

    Parameters
    ----------
    task_ref : str or Task
    learner : registered learner name
    seed : int
        Seeds the dataset and the learner.
    out_dir : folder for the JSON record, or ``None`` to write nothing.
    dataset : Dataset, optional
        Use this dataset instead of the cached / generated one.
    """
    t_start = time.perf_counter()
    task = get_task(task_ref)
    config = run_config(task, learner, seed=seed, trajectories=trajectories,
                        iterations=iterations, base=base, base_params=base_params,
                        learner_params=learner_params)
    t0 = time.perf_counter()
    if dataset is None:
        if progress:
            progress.message(f"dataset: {task.id}, seed {seed}, {config['trajectories']} "
                             "trajectories")
        ds, cache_info = load_or_generate(task, seed=seed, trajectories=config["trajectories"],
                                          cache=cache, progress=progress)
    else:
        ds, cache_info = dataset, {"cache_hit": None, "cache_path": None}
    t_data = time.perf_counter() - t0
    train, val = ds.part("train"), ds.part("val")
    test_clean = ds.part("test", clean=True)

    params = dict(config["learner_params"], base=base, base_params=config["base_params"],
                  random_state=int(seed))
    est = make_learner(learner, **params)
    if progress:
        progress.message(f"fitting {learner} (base {config['base']})")
    t0 = time.perf_counter()
    est.fit(train, val, progress=progress)
    t_fit = time.perf_counter() - t0

    # single-step baseline on the same data, with the same base and tuning
    t0 = time.perf_counter()
    if isinstance(est, SingleStep):
        baseline_model, baseline_src = est.model_, "itself"
    elif hasattr(est, "single_step_model_"):
        baseline_model, baseline_src = est.single_step_model_, "iterate 0"
    else:
        ss = SingleStep(base=base, base_params=config["base_params"],
                        tune=getattr(est, "tune", "one-step-cv"), random_state=int(seed))
        baseline_model, baseline_src = ss.fit(train, val).model_, "separate fit"
    t_base = time.perf_counter() - t0

    names = ds.meta.get("channels") or task.channel_names
    m_test = evaluate(est, test_clean, channel_names=names)
    m_base = evaluate(baseline_model, test_clean, channel_names=names)
    m_val = evaluate(est, val, channel_names=names)
    rel = ((m_test["nrmse_pct"] - m_base["nrmse_pct"]) / m_base["nrmse_pct"]
           if m_base["nrmse_pct"] > 0 else 0.0)
    record = {
        "record_version": RECORD_VERSION,
        "config": config,
        "config_hash": config_hash(config),
        "command": command,
        "created": now_iso(),
        "task": task.describe(),
        "dataset": {
            "hash": ds.hash,
            "shape": list(ds.shape),
            "split_sizes": {k: int(len(v)) for k, v in ds.splits.items()},
            "meta": {k: v for k, v in ds.meta.items() if k != "channels"},
            **cache_info,
        },
        "learner": {
            "name": learner,
            "class": f"{type(est).__module__}:{type(est).__name__}",
            "params": est.get_params(deep=False),
            "base_params_used": getattr(est, "base_params_", None),
            "tuning": getattr(est, "tuning_", None),
            "best_iteration": getattr(est, "best_iteration_", None),
        },
        "metrics": {
            "scored_against": "clean simulator states; rollouts start from the true x_0",
            "test": m_test,
            "val": {k: m_val[k] for k in ("nrmse_pct", "diverged_fraction")},
            "baseline": {"learner": "single-step", "source": baseline_src, "test": m_base},
            "relative_change": rel,
        },
        "history": getattr(est, "history_", []),
        "timings": {"dataset_seconds": t_data, "fit_seconds": t_fit,
                    "baseline_seconds": t_base, "wall_seconds": time.perf_counter() - t_start},
        "versions": package_versions(),
        "git_commit": git_commit(),
        "machine": machine_info(),
    }
    if out_dir is not None:
        record["path"] = str(write_record(record, out_dir))
    return record


def summary_row(record: dict) -> dict:
    """The short table row that ``dadbench run`` prints."""
    m = record["metrics"]
    return {
        "task": record["config"]["task_id"],
        "learner": record["config"]["learner"],
        "base": record["config"]["base"],
        "seed": record["config"]["seed"],
        "test_nrmse_pct": m["test"]["nrmse_pct"],
        "single_step_nrmse_pct": m["baseline"]["test"]["nrmse_pct"],
        "relative_change_pct": 100.0 * m["relative_change"],
        "diverged_fraction": m["test"]["diverged_fraction"],
        "wall_seconds": record["timings"]["wall_seconds"],
        "record": record.get("path"),
    }
