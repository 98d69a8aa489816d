"""The order in which a sweep dispatches its cells.

Two goals:

* **sharing**: the cells of one dataset run together, so that the RFF tuning and the
  single-step fit one of them computes are still in the memo (and, on the same machine,
  in the page cache) when the others ask (:mod:`dadbench.model.tuning_cache`);
* **a short tail**: longest first (the LPT rule): within a seed, the datasets with the
  most work go first, and within a dataset its longest cells, so the last cells a worker
  picks up are short ones.

The sweep stays seed-major (a sweep cut short still covers every row, with fewer
seeds). A cell's cost is estimated from the records already in the runs folder (the mean
wall time of the same task, learner and base, any seed or code version), else from
:data:`COST_PRIOR`.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from dadbench.results.grids import Cell

#: Relative cost of a cell by learner when no record tells (seconds per RFF cell of the
#: default sweep at commit 4184a2f: the committed records' mean wall time; dad-paper,
#: new since, from results/dad_select_cost.md).
COST_PRIOR: dict[str, float] = {"bptt": 148.0, "lagged-error": 67.0, "dad": 50.0,
                                "dad-paper": 18.0, "single-step": 10.0,
                                "single-step-ms": 8.0}
_UNKNOWN = 30.0


def _key(task_id: str, learner: str, base: str) -> tuple[str, str, str]:
    return (task_id, learner, base)


def recorded_costs(runs_dir: str | Path) -> dict[tuple[str, str, str], float]:
    """Mean wall seconds per (task id, learner, base) of the records in ``runs_dir``.

    Parameters
    ----------
    runs_dir : str or Path
        The runs folder.

    Returns
    -------
    dict
        ``(task id, learner, base) -> mean wall seconds``.
    """
    acc: dict[tuple, list[float]] = defaultdict(list)
    folder = Path(runs_dir)
    if not folder.is_dir():
        return {}
    for p in folder.glob("*.json"):
        if p.name.startswith("."):
            continue
        try:
            rec = json.loads(p.read_text())
            c = rec["config"]
            acc[_key(c["task_id"], c["learner"], c["base"])].append(
                float(rec["timings"]["wall_seconds"]))
        except (OSError, ValueError, KeyError, TypeError):
            continue  # not a record, or an incomplete one
    return {k: sum(v) / len(v) for k, v in acc.items()}


def cell_cost(cell: Cell, costs: dict) -> float:
    """Estimated seconds of ``cell``: its recorded mean, else the learner's prior.

    Parameters
    ----------
    cell : Cell
        The cell.
    costs : dict
        :func:`recorded_costs`.

    Returns
    -------
    float
    """
    got = costs.get(_key(cell.config["task_id"], cell.learner, cell.config["base"]))
    return got if got is not None else COST_PRIOR.get(cell.learner, _UNKNOWN)


def order_cells(cells: Sequence[Cell], costs: dict | None = None) -> list[Cell]:
    """The order a sweep dispatches ``cells`` in.

    Seed-major; within a seed grouped by dataset, the dataset with the most estimated
    work first; within a dataset, longest cell first. Ties keep plan order.

    Parameters
    ----------
    cells : sequence of Cell
        The cells, in plan order.
    costs : dict, optional
        :func:`recorded_costs` (default: none, the learners' priors).

    Returns
    -------
    list of Cell
    """
    costs = costs or {}
    pos = {id(c): i for i, c in enumerate(cells)}
    total: dict[tuple, float] = defaultdict(float)
    for c in cells:
        total[c.dataset_key] += cell_cost(c, costs)
    return sorted(cells, key=lambda c: (c.seed, -total[c.dataset_key], c.dataset_key,
                                        -cell_cost(c, costs), pos[id(c)]))
