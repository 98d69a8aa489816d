"""The leaderboard's headline beside the paper's Table 1: single-step, ``dad-paper`` (the
authors' released loop) and ``dad`` (the variant chosen on validation), each DaD
learner's change against single-step with its 95 % interval over seeds (the paired,
per-seed change of :func:`dadbench.results.leaderboard.aggregate`).

A "match" is claimed only when the paper's change lies inside that interval; "gain >=
paper" when the mean change is at least as large a reduction as the paper's.
"""

from __future__ import annotations

import math

from dadbench.results.leaderboard import CONFIDENCE, PAPER_TABLE1
from dadbench.tasks.ids import task_name

#: The DaD learners of the headline, in column order.
HEADLINE_LEARNERS = ("dad-paper", "dad")


def _num(v, fmt):
    return "—" if v is None or not math.isfinite(v) else format(v, fmt)


def _change(r: dict | None) -> str:
    if r is None:
        return "—"
    lo, hi = r.get("rel_ci_lo"), r.get("rel_ci_hi")
    ci = (f" [{_num(lo, '+.1f')}, {_num(hi, '+.1f')}]" if lo is not None and
          math.isfinite(lo) else " (n=1)")
    return f"{_num(r['rel_change_pct'], '+.1f')}{ci}"


def match(r: dict | None, paper_change: float) -> str:
    """``"yes"`` when ``paper_change`` is inside the row's interval, ``"no"``, or ``"—"``
    (no row, or one seed: no interval)."""
    if r is None:
        return "—"
    lo, hi = r.get("rel_ci_lo"), r.get("rel_ci_hi")
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return "—"
    return "yes" if lo <= paper_change <= hi else "no"


def table1_section(by: dict, tasks: list[str]) -> str:
    """The Markdown section; ``by`` maps (task id, learner) to an RFF leaderboard row."""
    pct = int(round(100 * CONFIDENCE))
    out = ["\n## Beside the paper's Table 1 (base: RFF ridge)\n\n",
           f"Change against single-step in %, mean over seeds [{pct} % interval]. "
           "`dad-paper`: the authors' released loop (off-by-one fixed); `dad`: the best "
           "variant on validation. *match*: the paper's change lies inside the interval; "
           "*gain >= paper*: the mean reduction is at least the paper's.\n\n",
           "| task | paper single-step % | ours single-step % | paper DaD % | paper change % "
           + "".join(f"| {n} change % | {n} match | {n} gain >= paper " for n in
                     HEADLINE_LEARNERS) + "|\n",
           "|---|---:|---:|---:|---:" + "|---:|:---:|:---:" * len(HEADLINE_LEARNERS) + "|\n"]
    for t in tasks:
        p = PAPER_TABLE1[task_name(t)]
        pch = 100.0 * (p["dad"] - p["single-step"]) / p["single-step"]
        ss = by.get((t, "single-step"))
        ss_txt = "—" if ss is None else (
            f"{_num(ss['test_nrmse_pct'], '.2f')}"
            + (f" ± {_num(ss['test_ci_half'], '.2f')}" if ss.get("test_ci_half") is not None
               and math.isfinite(ss["test_ci_half"]) else ""))
        cells = []
        for n in HEADLINE_LEARNERS:
            r = by.get((t, n))
            gain = "—" if r is None else ("yes" if r["rel_change_pct"] <= pch else "no")
            cells.append(f"| {_change(r)} | {match(r, pch)} | {gain} ")
        out.append(f"| {t} | {p['single-step']:.2f} | {ss_txt} | {p['dad']:.2f} | {pch:+.1f} "
                   + "".join(cells) + "|\n")
    missing = sorted(set(PAPER_TABLE1) - {task_name(t) for t in tasks})
    if missing:
        out.append(f"\nNo records yet for the paper's {', '.join(missing)}.\n")
    return "".join(out)
