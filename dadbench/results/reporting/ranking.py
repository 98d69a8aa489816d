"""Tie-aware ranks per task, the best entry per task, and DaD against the field.

All comparisons are :func:`~dadbench.results.reporting.stats.paired_test` on the per-seed errors
of two rows of the same task, over the seeds they share on the same dataset (dataset
hashes equal), two-sided at :data:`~dadbench.results.reporting.stats.ALPHA`:

* the **best** row of a task is the one with the lowest mean error among the rows with at
  least two seeds (a row of one seed has no interval and is not ranked);
* a row is **tied with the best** when the test cannot tell it from the best (``p >=
  0.05``); the best and its ties share rank 1;
* any other tested row has rank ``1 +`` the number of rows that are significantly better
  than it; a row that shares fewer than two seeds on the same datasets with the best
  cannot be tested and gets no rank.

No correction for the many comparisons is made: a "tie" is "not told apart at 5 %", not
"equal".
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, replace

from dadbench.results.reporting.rows import Row
from dadbench.results.reporting.stats import Paired, paired_test

__all__ = ["FieldResult", "best_rows", "compare", "field_results", "is_dad", "rank_rows"]


def compare(a: Row, b: Row) -> Paired:
    """:func:`paired_test` of ``a``'s against ``b``'s ranked errors (:attr:`Row.score`).

    Only the seeds whose datasets are the same are paired.

    Parameters
    ----------
    a : Row
        One row.
    b : Row
        Another row of the same task.

    Returns
    -------
    Paired
    """
    same = {s: a.dataset_hashes.get(s) == b.dataset_hashes.get(s) for s in a.score}
    return paired_test(a.score, b.score, same=same)


def _eligible(rows: list[Row]) -> list[Row]:
    return [r for r in rows if len(r.score) >= 2 and math.isfinite(r.score_mean)]


def _rank_task(rows: list[Row]) -> list[Row]:
    ok = _eligible(rows)
    if not ok:
        return rows
    best = min(ok, key=lambda r: r.score_mean)
    out = []
    for r in rows:
        if r is best:
            out.append(replace(r, rank=1, best=True, tie_with_best=True, p_vs_best=None))
            continue
        t = compare(r, best)
        if r not in ok or not t.tested:
            out.append(replace(r, rank=None, p_vs_best=None))
        elif not t.separable():
            out.append(replace(r, rank=1, tie_with_best=True, p_vs_best=t.p))
        else:
            better = sum(1 for o in ok if o is not r and (c := compare(o, r)).separable()
                         and c.diff < 0)
            out.append(replace(r, rank=1 + better, p_vs_best=t.p))
    return out


def rank_rows(rows: list[Row]) -> list[Row]:
    """``rows`` with ``rank``, ``best``, ``tie_with_best`` and ``p_vs_best`` set, per task.

    Parameters
    ----------
    rows : list of Row
        Leaderboard rows.

    Returns
    -------
    list of Row
        In the same order.
    """
    by_task: dict[str, list[int]] = defaultdict(list)
    for i, r in enumerate(rows):
        by_task[r.task].append(i)
    out = list(rows)
    for idx in by_task.values():
        for i, r in zip(idx, _rank_task([rows[i] for i in idx]), strict=True):
            out[i] = r
    return out


def best_rows(rows: list[Row]) -> dict[str, list[Row]]:
    """Task -> its best row first, then the rows tied with it (by mean error).

    Parameters
    ----------
    rows : list of Row
        Ranked rows (:func:`rank_rows`).

    Returns
    -------
    dict of str to list of Row
    """
    out: dict[str, list[Row]] = defaultdict(list)
    for r in rows:
        if r.tie_with_best:
            out[r.task].append(r)
    return {t: sorted(rs, key=lambda r: (not r.best, r.score_mean)) for t, rs in
            sorted(out.items())}


def is_dad(learner: str) -> bool:
    """Whether a learner is a DaD variant (``dad``, ``dad-paper``, ``dad-...``).

    Parameters
    ----------
    learner : str
        A learner name.

    Returns
    -------
    bool
    """
    return learner == "dad" or learner.startswith("dad-")


@dataclass(frozen=True)
class FieldResult:
    """One task of "DaD against the field".

    ``best``: the task's best row; ``dad``: the best ``dad`` row over every base and
    configuration; ``field``: the best row of a learner that is not DaD; ``test``: the
    paired test of ``dad`` against ``field`` (``diff`` < 0: DaD's error is lower).
    """

    task: str
    domain: str
    best: Row | None
    dad: Row | None
    field: Row | None
    test: Paired | None

    @property
    def verdict(self) -> str:
        """The comparison in words: ``DaD better``, ``<learner> better``, ``tie`` or not tested."""
        if self.dad is None or self.field is None:
            return "—"
        if self.test is None or not self.test.tested:
            return "not tested (< 2 common seeds)"
        if not self.test.separable():
            return f"tie (p = {self.test.p:.2g})"
        who = "DaD better" if self.test.diff < 0 else f"{self.field.learner} better"
        return f"{who} (p = {self.test.p:.2g})"


def _lowest(cands: list[Row]) -> Row | None:
    return min(cands, key=lambda r: r.score_mean) if cands else None


def field_results(rows: list[Row]) -> list[FieldResult]:
    """Per task: the best entry, the best DaD entry, the best other learner's, and their test.

    The paired test is between the last two; tasks in row order.

    Parameters
    ----------
    rows : list of Row
        Ranked rows (:func:`rank_rows`).

    Returns
    -------
    list of FieldResult
    """
    by_task: dict[str, list[Row]] = defaultdict(list)
    for r in rows:
        by_task[r.task].append(r)
    out = []
    for t, rs in by_task.items():
        ok = _eligible(rs)
        dad = _lowest([r for r in ok if r.learner == "dad"])
        other = _lowest([r for r in ok if not is_dad(r.learner)])
        best = next((r for r in rs if r.best), None)
        test = compare(dad, other) if dad is not None and other is not None else None
        out.append(FieldResult(t, rs[0].domain, best, dad, other, test))
    return out
