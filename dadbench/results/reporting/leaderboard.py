"""The leaderboard's rows from run records: filter, aggregate, rank.

:func:`leaderboard_rows` is the one computation every view of the leaderboard shares
(the Markdown, the CSV and the page of :mod:`dadbench.results.reporting.report` and
:mod:`dadbench.results.reporting.html`): records of the current task specs
(:func:`current_records`) grouped into typed :class:`~dadbench.results.reporting.rows.Row` s
(:func:`~dadbench.results.reporting.rows.build_rows`: mean and 95 % Student-t interval over
seeds, change against single-step paired by seed on the same dataset, readable
configurations) and ranked per task with a paired test
(:func:`~dadbench.results.reporting.ranking.rank_rows`). :func:`aggregate` gives the same rows as
dicts, for callers that read them by key.
"""

from __future__ import annotations

from dadbench.errors import DadbenchError
from dadbench.results.records import RunRecord
from dadbench.results.reporting.paper import PAPER_TABLE1
from dadbench.results.reporting.ranking import rank_rows
from dadbench.results.reporting.rows import Row, build_rows, paired_baseline, settings_key
from dadbench.results.reporting.stats import CONFIDENCE, t_interval
from dadbench.tasks.task import get_task

__all__ = ["CONFIDENCE", "PAPER_TABLE1", "aggregate", "current_records", "leaderboard_rows",
           "paired_baseline", "settings_key", "t_interval"]


def current_records(records: list[RunRecord]) -> tuple[list[RunRecord], int]:
    """Keep the records made with the task spec as it is now; count the others.

    Parameters
    ----------
    records : list of RunRecord
        Run records (:func:`~dadbench.results.records.load_records`).

    Returns
    -------
    tuple
        ``(records of the current specs, number dropped)``.
    """
    hashes: dict[str, str | None] = {}
    keep, dropped = [], 0
    for r in records:
        tid = r["config"]["task_id"]
        if tid not in hashes:
            try:
                hashes[tid] = get_task(tid).spec_hash
            except DadbenchError:
                hashes[tid] = None
        if hashes[tid] is not None and hashes[tid] == r["config"].get("spec_hash"):
            keep.append(r)
        else:
            dropped += 1
    return keep, dropped


def leaderboard_rows(records: list[RunRecord], *, confidence: float = CONFIDENCE) -> list[Row]:
    """The ranked rows of ``records`` (see the module docstring).

    Parameters
    ----------
    records : list of RunRecord
        Run records (:func:`~dadbench.results.records.load_records`).
    confidence : float
        The intervals' confidence level.

    Returns
    -------
    list of Row
    """
    return rank_rows(build_rows(records, confidence=confidence))


def aggregate(records: list[RunRecord], *, confidence: float = CONFIDENCE) -> list[dict]:
    """:func:`leaderboard_rows` as dicts (:meth:`Row.as_dict`), in the same order.

    Parameters
    ----------
    records : list of RunRecord
        Run records (:func:`~dadbench.results.records.load_records`).
    confidence : float
        The intervals' confidence level.

    Returns
    -------
    list of dict
    """
    return [r.as_dict() for r in leaderboard_rows(records, confidence=confidence)]
