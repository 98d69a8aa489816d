"""The leaderboard's headline beside the paper's Table 1.

Single-step, ``dad-paper`` (the authors' released loop) and ``dad`` (the variant chosen
on validation), each DaD learner's change against single-step with its 95 % interval
over seeds (the paired, per-seed change of
:class:`dadbench.results.reporting.rows.Row`).

A "match" is claimed only when the paper's change lies inside that interval; "gain >=
paper" when the mean change is at least as large a reduction as the paper's.
"""

from __future__ import annotations

import math

from dadbench.results.reporting.doc import (
    Block,
    Heading,
    Para,
    Table,
    TRow,
    cell,
    interval,
    markdown,
    pm,
)
from dadbench.results.reporting.paper import PAPER_TABLE1
from dadbench.results.reporting.stats import CONFIDENCE
from dadbench.tasks.ids import task_name

__all__ = ["HEADLINE_LEARNERS", "HEADING", "change_text", "match", "table1_blocks",
           "table1_section"]

#: The DaD learners of the headline, in column order.
HEADLINE_LEARNERS = ("dad-paper", "dad")
HEADING = "Beside the paper's Table 1 (base: RFF ridge)"


def change_text(r) -> str:
    """A row's change against single-step with its interval: ``-45.8 [-69.3, -22.3]``.

    Parameters
    ----------
    r : Row or None
        A leaderboard row.

    Returns
    -------
    str
    """
    return "—" if r is None else interval(r.change_mean, r.change_lo, r.change_hi)


def match(r, paper_change: float) -> str:
    """Whether the paper's change is inside the row's interval.

    Parameters
    ----------
    r : Row or None
        A leaderboard row.
    paper_change : float
        The paper's change, in %.

    Returns
    -------
    str
        ``"yes"``, ``"no"``, or ``"—"`` (no row, or one seed: no interval).
    """
    if r is None:
        return "—"
    lo, hi = r.change_lo, r.change_hi
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return "—"
    return "yes" if lo <= paper_change <= hi else "no"


def table1_blocks(by: dict, tasks: list[str]) -> list[Block]:
    """The section beside the paper's Table 1.

    Parameters
    ----------
    by : dict
        ``(task id, learner) ->`` the RFF row at its default configuration (a
        :class:`~dadbench.results.reporting.rows.Row`).
    tasks : list of str
        The task ids with records.

    Returns
    -------
    list of Block
    """
    pct = int(round(100 * CONFIDENCE))
    head = ("task", "paper single-step %", "ours single-step %", "paper DaD %",
            "paper change %", *(f"{n} {c}" for n in HEADLINE_LEARNERS
                                for c in ("change %", "match", "gain >= paper")))
    body = []
    for t in tasks:
        p = PAPER_TABLE1[task_name(t)]
        pch = 100.0 * (p["dad"] - p["single-step"]) / p["single-step"]
        ss = by.get((t, "single-step"))
        ss_txt = "—" if ss is None else pm(ss.mean, ss.half).replace(" (n=1)", "")
        cells = [t, f"{p['single-step']:.2f}", ss_txt, f"{p['dad']:.2f}", f"{pch:+.1f}"]
        for n in HEADLINE_LEARNERS:
            r = by.get((t, n))
            gain = "—" if r is None else ("yes" if r.change_mean <= pch else "no")
            cells += [change_text(r), match(r, pch), gain]
        body.append(TRow(tuple(cell(c) for c in cells), task=t))
    out: list[Block] = [
        Heading(HEADING),
        Para(f"Change against single-step in %, mean over seeds [{pct} % interval]. "
             "`dad-paper`: the authors' released loop (off-by-one fixed); `dad`: the best "
             "variant on validation. *match*: the paper's change lies inside the interval; "
             "*gain >= paper*: the mean reduction is at least the paper's."),
        Table(head, "lrrrr" + "rcc" * len(HEADLINE_LEARNERS), tuple(body))]
    missing = sorted(set(PAPER_TABLE1) - {task_name(t) for t in tasks})
    if missing:
        out.append(Para(f"No records yet for the paper's {', '.join(missing)}."))
    return out


def table1_section(by: dict, tasks: list[str]) -> str:
    """:func:`table1_blocks` as Markdown.

    Parameters
    ----------
    by : dict
        ``(task id, learner) ->`` the RFF row at its default configuration (a
        :class:`~dadbench.results.reporting.rows.Row`).
    tasks : list of str
        The task ids with records.

    Returns
    -------
    str
    """
    return markdown(table1_blocks(by, tasks))
