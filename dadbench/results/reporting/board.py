"""The leaderboard's own sections, from the ranked rows: the overview, then the details.

* :func:`overview_blocks`: one matrix per domain
  (:data:`~dadbench.results.reporting.rows.DOMAINS`): tasks are the columns, learner x
  base (x configuration) the rows, each cell the mean ± the 95 % Student-t half-width
  over seeds and the task's tie-aware rank (:mod:`dadbench.results.reporting.ranking`);
  the best per task in bold, every entry the paired test cannot tell from it in italics;
  the paper's number beside the cells it has;
* :func:`best_blocks`: the best entry per task and the entries tied with it;
* :func:`field_blocks`: DaD against the field, per task;
* :func:`detail_blocks`: one table per task, every row with its per-seed values;
* :func:`channel_blocks`: the per-channel NRMSE per task.

A shifted task's rows show only what is new, the error on its shifted test split: their
in-distribution numbers are the base task's rows (``Row.repeats``).
"""

from __future__ import annotations

import re

from dadbench.results.reporting.doc import Block, Cell, Heading, Para, Table, TRow, num, pm
from dadbench.results.reporting.ranking import best_rows, field_results
from dadbench.results.reporting.rows import DOMAINS, Row
from dadbench.results.reporting.stats import ALPHA

__all__ = ["anchor", "best_blocks", "channel_blocks", "detail_blocks", "field_blocks",
           "overview_blocks", "rank_text"]

_ORDER = {"single-step": 0, "dad": 1}
LEGEND = (
    "Normalized multi-step test error in % (lower is better), mean ± half-width of the "
    "95 % Student-t interval over seeds; `#k`: the entry's rank on the task. **Bold**: the "
    "lowest mean of the task; *italic*: an entry a paired t-test over seeds (the same "
    f"datasets, two-sided, {int(ALPHA * 100)} %) cannot tell apart from it. Those share "
    "rank 1; any other entry ranks 1 + the number of entries significantly better than "
    "it. An entry of one seed, or with fewer than two seeds on the same datasets as the "
    "best, is not ranked. *paper*: the paper's number for that cell (Table 1 or 2, "
    "base RFF).")


def anchor(r: Row) -> str:
    """The id of the row's line in the detailed tables (the page links cells there).

    Parameters
    ----------
    r : Row
        A leaderboard row.

    Returns
    -------
    str
    """
    return "row-" + re.sub(r"[^a-z0-9]+", "-", f"{r.task} {r.name}".lower()).strip("-")


def rank_text(r: Row) -> str:
    """The row's rank as text: ``#2``, or ``""`` for an unranked row.

    Parameters
    ----------
    r : Row
        A leaderboard row.

    Returns
    -------
    str
    """
    return "" if r.rank is None else f"#{r.rank}"


def _entry_order(entry: tuple[str, str, str]):
    learner, base, config = entry
    return (base != "rff", _ORDER.get(learner, 2), learner, base, config)


def _score_cell(r: Row) -> Cell:
    text = pm(r.score_mean, r.score_half)
    if r.rank is not None:
        text += f" {rank_text(r)}"
    note = f" · paper {r.paper:.2f}" if r.paper is not None and r.domain != "shifted" else ""
    mark = "best" if r.best else "tie" if r.tie_with_best else ""
    title = f"{r.name} on {r.task}: {r.n_seeds} seed(s)"
    if r.p_vs_best is not None:
        title += f", p = {r.p_vs_best:.2g} against the best"
    return Cell(text, href="#" + anchor(r), title=title, sort=r.score_mean, mark=mark,
                note=note)


def overview_blocks(rows: list[Row]) -> list[Block]:
    """The overview: one matrix per domain that has rows.

    Parameters
    ----------
    rows : list of Row
        Ranked leaderboard rows.

    Returns
    -------
    list of Block
    """
    out: list[Block] = [Heading("Overview", anchor="overview"), Para(LEGEND)]
    for dom, title in DOMAINS.items():
        mine = [r for r in rows if r.domain == dom]
        if not mine:
            continue
        tasks = sorted({r.task for r in mine})
        by = {(r.entry, r.task): r for r in mine}
        names = {r.entry: r for r in mine}
        body = []
        for entry in sorted(names, key=_entry_order):
            r0 = names[entry]
            cells = [Cell(r0.name)] + [_score_cell(by[(entry, t)]) if (entry, t) in by
                                       else Cell("—") for t in tasks]
            body.append(TRow(tuple(cells), learner=r0.learner, base=r0.base))
        out += [Heading(title, level=3, anchor=f"overview-{dom}"),
                Table(("entry", *tasks), "l" + "r" * len(tasks), tuple(body),
                      col_tasks=("", *tasks), kind="matrix")]
        if dom == "controlled":
            out.append(Para(
                "Controlled tasks (the learners fit x_{t+1} = f(x_t, u_t) and every rollout "
                "replays the recorded inputs): " + "; ".join(
                    f"{t}: n_u = {r.n_inputs} ({', '.join(r.inputs)}), policy `{r.policy}`, "
                    f"source `{r.source}`" for t, r in sorted(
                        {r.task: r for r in mine}.items())) + "."))
    return out


def best_blocks(rows: list[Row]) -> list[Block]:
    """The best entry per task (the README's compact table).

    Parameters
    ----------
    rows : list of Row
        Ranked leaderboard rows.

    Returns
    -------
    list of Block
    """
    body = []
    order = list(DOMAINS)
    for t, rs in sorted(best_rows(rows).items(), key=lambda kv: (order.index(kv[1][0].domain),
                                                                  kv[0])):
        b, ties = rs[0], rs[1:]
        body.append(TRow((Cell(DOMAINS[b.domain].split(" (")[0]), Cell(t), Cell(b.name),
                          Cell(pm(b.score_mean, b.score_half), href="#" + anchor(b),
                               sort=b.score_mean, mark="best"),
                          Cell(", ".join(r.name for r in ties) or "—")),
                         task=t, learner=b.learner, base=b.base))
    if not body:
        return []
    return [Heading("Best per task", anchor="best"),
            Para("The entry with the lowest mean error on each task (the shifted split's "
                 "on a shifted task), ± the 95 % interval, and the entries a paired t-test "
                 "over seeds cannot tell apart from it (p ≥ 0.05)."),
            Table(("domain", "task", "best", "error %", "tied with it"), "lllrl",
                  tuple(body))]


def field_blocks(rows: list[Row]) -> list[Block]:
    """DaD against the field, per task, by the paired test.

    The best DaD row (any base) against the best row of a learner that is not DaD.

    Parameters
    ----------
    rows : list of Row
        Ranked leaderboard rows.

    Returns
    -------
    list of Block
    """
    body = []
    for f in field_results(rows):
        d, o, t = f.dad, f.field, f.test
        diff = "—" if t is None or t.n == 0 else (
            f"{t.diff:+.2f}" + (f" ± {t.half:.2f}" if t.tested else ""))
        body.append(TRow((
            Cell(f.task),
            Cell("—" if f.best is None else f"{f.best.name}: "
                 f"{pm(f.best.score_mean, f.best.score_half)}"),
            Cell("—" if d is None else d.name),
            Cell("—" if d is None else pm(d.score_mean, d.score_half),
                 href=None if d is None else "#" + anchor(d)),
            Cell("—" if o is None else o.name),
            Cell("—" if o is None else pm(o.score_mean, o.score_half),
                 href=None if o is None else "#" + anchor(o)),
            Cell(diff), Cell(f.verdict)), task=f.task))
    if not body:
        return []
    return [Heading("DaD against the field", anchor="field"),
            Para("Per task: the best entry; the best `dad` entry over every base and "
                 "configuration; the best entry of a learner that is not DaD (neither "
                 "`dad` nor `dad-*`); their difference (DaD − field, error points, mean ± "
                 "95 % interval over the paired seeds) and the paired t-test's verdict at "
                 "5 %. New learners join the field as their records appear."),
            Table(("task", "best entry", "DaD (best base)", "DaD %", "best non-DaD",
                   "non-DaD %", "DaD − non-DaD", "verdict"), "lllrlrrl", tuple(body))]


def _per_seed(values: dict[int, float], records: dict[int, str], fmt: str = ".2f") -> Cell:
    text = " · ".join(f"{s}: {v:{fmt}}" for s, v in sorted(values.items()))
    links = tuple((f"{s}: {v:{fmt}}", records[s]) for s, v in sorted(values.items())
                  if s in records)
    return Cell(text, links=links)


def _detail_row(r: Row, shifted: bool, with_test: bool) -> TRow:
    cells = [Cell(rank_text(r) or "—", sort=r.rank), Cell(r.name), Cell(str(r.n_seeds))]
    if shifted:
        cells += [Cell(pm(r.shift_mean, r.shift_half), sort=r.shift_mean,
                       mark="best" if r.best else "tie" if r.tie_with_best else ""),
                  _per_seed(r.shift, r.records)]
        if with_test:
            cells.append(Cell(f"as {r.repeats}" if r.repeats else pm(r.mean, r.half),
                              sort=r.mean))
    else:
        cells += [Cell(pm(r.mean, r.half), sort=r.mean,
                       mark="best" if r.best else "tie" if r.tie_with_best else ""),
                  _per_seed(r.values, r.records),
                  Cell(num(r.single_step), sort=r.single_step),
                  Cell(pm(r.change_mean, r.change_half, "+.1f"), sort=r.change_mean),
                  Cell(num(r.diverged_pct, ".1f"), sort=r.diverged_pct),
                  Cell(num(r.fit_seconds, ".1f"), sort=r.fit_seconds),
                  Cell(num(r.paper), sort=r.paper)]
    return TRow(tuple(cells), task=r.task, learner=r.learner, base=r.base, anchor=anchor(r))


def detail_blocks(rows: list[Row]) -> list[Block]:
    """One table per task: every row, its per-seed values, and against single-step.

    Each per-seed value links to its record on the page.

    Parameters
    ----------
    rows : list of Row
        Ranked leaderboard rows.

    Returns
    -------
    list of Block
    """
    out: list[Block] = [
        Heading("Results per task", anchor="details"),
        Para("Every entry of every task. *per seed*: `seed: error` (on the page each links "
             "its run record). *single-step %* and *vs single-step %*: the `single-step` "
             "learner's test error on the same dataset and the change against it, per "
             "seed then averaged (± 95 % interval); without such a record, the run's own "
             "single-step baseline (DaD's iterate 0). *diverged*: share of test rollouts "
             "that left the data bounds. *fit s*: mean fit time per seed.")]
    for t in sorted({r.task for r in rows}):
        rs = [r for r in rows if r.task == t]
        shifted = rs[0].domain == "shifted"
        out.append(Heading(t, level=3, anchor=f"task-{t}", task=t))
        if shifted:
            with_test = not all(r.repeats for r in rs)
            twins = sorted({r.repeats for r in rs if r.repeats})
            if twins:
                out.append(Para(f"The error on the shifted test split. The in-distribution "
                                f"test errors are those of {', '.join(twins)} (the same "
                                "models on the same data), not repeated here."))
            head = ("rank", "entry", "seeds", "shifted %", "per seed") + (
                ("test %",) if with_test else ())
            align = "rlrrl" + ("r" if with_test else "")
        else:
            with_test = True
            head = ("rank", "entry", "seeds", "test error %", "per seed", "single-step %",
                    "vs single-step %", "diverged %", "fit s", "paper %")
            align = "rlrrlrrrrr"
        out.append(Table(head, align, tuple(_detail_row(r, shifted, with_test)
                                            for r in rs)))
    return out


def channel_blocks(rows: list[Row]) -> list[Block]:
    """Per-channel NRMSE, one table per task (rows that repeat another task's: left out).

    Parameters
    ----------
    rows : list of Row
        Ranked leaderboard rows.

    Returns
    -------
    list of Block
    """
    out: list[Block] = [Heading("Per-channel NRMSE (rollout RMSE / channel std, mean over "
                                "seeds)")]
    for t in sorted({r.task for r in rows}):
        rs = [r for r in rows if r.task == t and not r.repeats]
        if not rs:
            continue
        names = list(dict.fromkeys(n for r in rs for n in r.channel_nrmse))
        body = tuple(TRow((Cell(r.learner), Cell(r.base if not r.config else
                                                 f"{r.base} ({r.config})"),
                           *(Cell(num(r.channel_nrmse.get(n), ".3f")) for n in names)),
                          task=t, learner=r.learner, base=r.base) for r in rs)
        out += [Heading(t, level=3, anchor=f"channels-{t}", task=t),
                Table(("learner", "base", *names), "ll" + "r" * len(names), body)]
    return out
