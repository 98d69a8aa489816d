"""What can be benchmarked: the tasks, learners and base regressors (``dadbench list``)."""

from __future__ import annotations

from typing import Any

from dadbench.data.cache import load_or_generate
from dadbench.errors import DadbenchError
from dadbench.learners import available_learners
from dadbench.model.regressors import REGRESSORS
from dadbench.tasks import discover_tasks, load_task

#: The part of ``Task.describe()`` that the listing shows, in its order.
LISTED = ("description", "state_dim", "channels", "n_inputs", "inputs", "source", "policy")


def _listed_task(path, *, details: bool = False) -> dict[str, Any]:
    """The listing of one task file; ``details``: also :func:`_file_details` (an invalid
    file is then an error, not a listed entry)."""
    if details:
        task = load_task(path).validate()
        return {**{k: task.describe()[k] for k in LISTED}, **_file_details(task)}
    try:
        d = load_task(path).validate().describe()
        return {k: d[k] for k in LISTED}
    except DadbenchError as exc:  # an invalid task file is listed with its error
        return {**dict.fromkeys(LISTED), "description": f"(invalid: {exc})", "channels": [],
                "inputs": []}


def _file_details(task) -> dict[str, Any]:
    """What ``dadbench list --task FILE`` adds for a file: the split sizes and the hash of
    its first dataset (seed 0, generated into the cache if it is not there yet)."""
    ds, info = load_or_generate(task, seed=0)
    return {"splits": {k: int(len(v)) for k, v in ds.splits.items()},
            "dataset_hash": ds.hash, "dataset_cache_path": info["cache_path"]}


def catalogue(task_files=()) -> dict[str, dict]:
    """``{"tasks": {id: description}, "learners": {name: description}, "bases": {...}}``.

    ``task_files``: further task TOML paths to list (``dadbench list --task FILE``); a
    missing or unreadable one is an error.
    """
    tasks = {tid: _listed_task(p) for tid, p in discover_tasks().items()}
    for f in task_files:
        entry = _listed_task(f, details=True)
        tasks[load_task(f).id] = entry
    return {"tasks": tasks,
            "learners": {n: c.description for n, c in available_learners().items()},
            "bases": {**REGRESSORS.describe(),
                      "module:Class": "any scikit-learn regressor by import path"}}


def format_catalogue(cat: dict[str, dict]) -> str:
    """:func:`catalogue` as text, one entry a line (channels and inputs indented below)."""
    out = ["Tasks:"]
    for tid, t in cat["tasks"].items():
        out.append(f"  {tid:<28} d={t['state_dim']!s:<3} {t['description']}")
        if t["channels"]:
            out.append(f"  {'':<28}       channels: {', '.join(t['channels'])}")
        if t["n_inputs"]:
            out.append(f"  {'':<28}       inputs (n_u={t['n_inputs']}, policy "
                       f"{t['policy']}): {', '.join(t['inputs'])}; source {t['source']}")
        if t.get("splits"):
            sizes = ", ".join(f"{k} {n}" for k, n in t["splits"].items())
            out.append(f"  {'':<28}       splits: {sizes}; seed-0 dataset hash "
                       f"{t['dataset_hash']}")
    for title, names in (("Learners:", cat["learners"]),
                         ("Base regressors (--base):", cat["bases"])):
        out.append(title)
        out += [f"  {n:<28} {d}" for n, d in names.items()]
    return "\n".join(out)
