"""Building the listing of ``dadbench list``: every task and learner is loaded.

Loading them imports mujoco, dm_control, Gymnasium and scikit-learn.
:mod:`dadbench.results.reporting.catalogue` keeps what this builds in the cache and
imports this module only when the cache misses.
"""

from __future__ import annotations

import warnings
from typing import Any

from dadbench.data.cache import load_or_generate
from dadbench.errors import DadbenchError
from dadbench.learners import available_learners
from dadbench.model.regressors import REGRESSORS
from dadbench.tasks import discover_tasks, load_task

#: The part of ``Task.describe()`` that the listing shows, in its order.
LISTED = ("description", "state_dim", "channels", "n_inputs", "inputs", "source", "policy")
#: What a file named with ``--task`` adds: its sampling and its spec hash (no data needed).
SPEC = ("dt", "trajectories", "steps", "spec_hash")


def listed_task(path, *, details: bool = False, dataset_hash: bool = False) -> dict[str, Any]:
    """The listing of one task file.

    Parameters
    ----------
    path : str or Path
        The task file.
    details : bool
        A file named with ``--task``: also its sampling and spec hash (an invalid file is
        then an error, not a listed entry).
    dataset_hash : bool
        Also :func:`file_details`, which generates the seed-0 dataset (or reads it from
        the cache).

    Returns
    -------
    dict
    """
    if details:
        task = load_task(path).validate()
        d = task.describe()
        out = {k: d[k] for k in LISTED + SPEC}
        return {**out, **file_details(task)} if dataset_hash else out
    try:
        d = load_task(path).validate().describe()
        return {k: d[k] for k in LISTED}
    except DadbenchError as exc:  # an invalid task file is listed with its error
        return {**dict.fromkeys(LISTED), "description": f"(invalid: {exc})", "channels": [],
                "inputs": []}


def file_details(task) -> dict[str, Any]:
    """What ``dadbench list --task FILE --hash`` adds for a file.

    The split sizes and the hash of its first dataset (seed 0, generated into the cache
    if it is not there yet).

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    dict
    """
    ds, info = load_or_generate(task, seed=0)
    return {"splits": {k: int(len(v)) for k, v in ds.splits.items()},
            "dataset_hash": ds.hash, "dataset_cache_path": info["cache_path"]}


def build_listing() -> dict[str, Any]:
    """The discovered tasks, the learners and the bases, and the warnings loading the tasks gave.

    Returns
    -------
    dict
        ``{"catalogue": ..., "warnings": [text, ...], "valid": bool}``.
    """
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        tasks = {tid: listed_task(p) for tid, p in discover_tasks().items()}
    cat = {"tasks": tasks,
           "learners": {n: c.description for n, c in available_learners().items()},
           "bases": {**REGRESSORS.describe(),
                     "module:Class": "any scikit-learn regressor by import path"}}
    texts = list(dict.fromkeys(str(w.message) for w in got))
    valid = not any(str(t["description"]).startswith("(invalid: ") for t in tasks.values())
    return {"catalogue": cat, "warnings": texts, "valid": valid}


def file_entry(path, *, dataset_hash: bool = False) -> tuple[str, dict[str, Any]]:
    """``(task id, listing)`` of a file named with ``--task`` (errors are raised).

    Parameters
    ----------
    path : str or Path
        The task file.
    dataset_hash : bool
        Also its split sizes and seed-0 dataset hash (:func:`file_details`).

    Returns
    -------
    tuple
    """
    entry = listed_task(path, details=True, dataset_hash=dataset_hash)
    return load_task(path).id, entry
