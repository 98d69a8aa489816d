"""Reports from run records: the leaderboard's files and the summary of one run.

:func:`write_leaderboard` computes the ranked rows once
(:func:`dadbench.results.reporting.leaderboard.leaderboard_rows`), lays the board out as blocks
(:func:`board_blocks`) and writes them as ``results/leaderboard.md``, as the page
``leaderboard.html`` (:mod:`dadbench.results.reporting.html`) and the rows as
``leaderboard.csv``, with the figures of :mod:`dadbench.results.reporting.figures`. They are
generated, never hand-edited; the board ends with how (command, versions, machine, git
commit). :func:`run_summary` is what ``dadbench run`` prints.
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

from dadbench.errors import DadbenchError
from dadbench.fileio import atomic_write_text
from dadbench.results.records import (
    RESULTS_DIR,
    RUNS_DIR,
    RunRecord,
    baseline_metrics,
    git_commit,
    load_records,
    machine_info,
    now_iso,
    package_versions,
    relative_change,
    scored_against,
    test_metrics,
)
from dadbench.results.reporting.board import (
    best_blocks,
    channel_blocks,
    detail_blocks,
    field_blocks,
    overview_blocks,
)
from dadbench.results.reporting.control_board import control_blocks, mismatch_figure, summary_lines
from dadbench.results.reporting.doc import (
    Block,
    Bullets,
    Figure,
    Heading,
    Links,
    Para,
    Table,
    TRow,
    cell,
    markdown,
    pm,
)
from dadbench.results.reporting.figures import make_figures
from dadbench.results.reporting.headline import table1_blocks
from dadbench.results.reporting.html import write_html
from dadbench.results.reporting.leaderboard import current_records, leaderboard_rows
from dadbench.results.reporting.paper import PAPER_TABLE1
from dadbench.results.reporting.rows import Row
from dadbench.results.reporting.stats import CONFIDENCE
from dadbench.results.reporting.table2 import table2_blocks
from dadbench.results.reporting.video_figures import fig6_blocks
from dadbench.tasks.ids import task_name


def provenance(command: str | None, records: list[RunRecord], runs_dir: str | Path) -> dict:
    """Who made the leaderboard: command, versions, machine, commits.

    Parameters
    ----------
    command : str or None
        The command line.
    records : list of RunRecord
        The records shown.
    runs_dir : str or Path
        Their folder.

    Returns
    -------
    dict
    """
    vers = package_versions()
    try:
        vers["matplotlib"] = metadata.version("matplotlib")
    except Exception:  # pragma: no cover
        pass
    m = machine_info()
    commits = sorted({str(r.get("git_commit")) for r in records})
    rec_machines = sorted({f"{r.get('machine', {}).get('platform')}, "
                           f"{r.get('machine', {}).get('cpus')} CPUs" for r in records})
    return {"command": command or "dadbench leaderboard", "generated": now_iso(),
            "git_commit": git_commit(), "versions": vers,
            "machine": f"{m.get('platform')}, {m.get('processor')}, {m.get('cpus')} CPUs, "
                       f"Python {platform.python_version()}",
            "records": len(records), "runs_dir": str(runs_dir),
            "record_commits": commits, "record_machines": rec_machines}


def _intro(rows: list[Row], prov: dict) -> list[Block]:
    tasks = sorted({r.task for r in rows})
    return [Heading("dadbench leaderboard", level=1),
            Para(f"Multi-step prediction error of learned dynamics models on {len(tasks)} "
                 f"tasks, {len(rows)} entries from {prov['records']} run records: the "
                 "overview per domain first (best per task marked, ties by a paired test), "
                 "then DaD against the field, the paper's tables, the results per task with "
                 "every seed, the figures, control and shift; definitions and provenance at "
                 "the end.")]


def _about(prov: dict, dropped: int, confidence: float) -> list[Block]:
    pc = int(round(100 * confidence))
    items = [f"command: `{prov['command']}`",
             f"generated: {prov['generated']} at git commit `{prov['git_commit']}`",
             f"records: {prov['records']} from `{prov['runs_dir']}` (made at commit(s) "
             f"{', '.join(f'`{c}`' for c in prov['record_commits']) or '—'}; on "
             f"{'; '.join(prov['record_machines']) or '—'})"]
    if dropped:
        items.append(f"ignored: {dropped} record(s) made with an older version of their "
                     "task spec")
    items += [f"machine: {prov['machine']}",
              "versions: " + ", ".join(f"{k} {v}" for k, v in prov["versions"].items() if v)]
    return [
        Heading("About the numbers", anchor="about"),
        Para("Test error: the paper's normalized multi-step RMSE in % (per test trajectory, "
             "RMSE of the rollout from the true x_0 divided by the trajectory's signal "
             "power, averaged over trajectories), scored against the clean simulator "
             f"states. `± h`: half-width of the {pc} % Student-t interval over seeds "
             "(mean ± t_{0.975,n-1}·s/√n on the per-seed values; each seed is a new "
             "dataset and a new learner). Ties with the best: a two-sided paired t-test "
             "(scipy.stats.ttest_rel) on the per-seed errors of the two entries over the "
             "seeds they share with the same dataset hash, at 5 %, no correction for "
             "multiple comparisons. A configuration is named by the parameters in which "
             "it differs from its learner's default sweep grid (`dadbench sweep`). "
             "*fit s*: as the sweep ran it (a tuning shared by the cells of a dataset "
             "counts in the cell that computed it)."),
        Heading("Provenance", level=3, anchor="provenance"), Bullets(tuple(items))]


def _controlled_blocks(rows: list[Row], by: dict) -> list[Block]:
    controlled = {r.task: r for r in rows if r.n_inputs and not r.repeats}
    if not controlled:
        return []
    body = []
    for t, r in sorted(controlled.items()):
        ss, dd = by.get((t, "single-step")), by.get((t, "dad"))
        body.append(TRow(tuple(cell(c) for c in (
            t, f"`{r.source}`", str(r.n_inputs), pm(ss.mean, ss.half) if ss else "—",
            pm(dd.mean, dd.half) if dd else "—",
            pm(dd.change_mean, dd.change_half, "+.1f") if dd else "—")), task=t))
    return [Heading("Controlled tasks: single-step against DaD (base: RFF ridge)"),
            Table(("task", "source", "n_u", "single-step %", "DaD %", "change %"),
                  "llrrrr", tuple(body))]


def board_blocks(rows: list[Row], prov: dict, *, figures: list[dict] | None = None,
                 records: list[RunRecord] | None = None, dropped: int = 0,
                 confidence: float = CONFIDENCE) -> list[Block]:
    """Every section of the leaderboard, in order, as blocks.

    The overview, the best per task, DaD against the field, the paper's tables, the
    controlled tasks, the results per task, the per-channel errors, the figures, control
    and shift (from ``records``), then definitions and provenance
    (:mod:`dadbench.results.reporting.doc` blocks).

    Parameters
    ----------
    rows : list of Row
        Ranked leaderboard rows.
    prov : dict
        :func:`provenance`.
    figures : list of dict, optional
        :func:`~dadbench.results.reporting.figures.make_figures`' entries.
    records : list of RunRecord, optional
        The records, for the control and shift section.
    dropped : int
        Records of an older task spec, left out.
    confidence : float
        The intervals' confidence level.

    Returns
    -------
    list of Block
    """
    out = _intro(rows, prov)
    if not rows:
        return out + [Para("_No records yet: run `dadbench sweep`._")] + _about(
            prov, dropped, confidence)
    # the paper's tables: the RFF row of each learner, at the default configuration where
    # the learner has several
    by = {(r.task, r.learner): r for r in rows
          if r.base_full == "rff" and (not r.config or not r.several_settings)}
    out += overview_blocks(rows) + best_blocks(rows) + field_blocks(rows)
    tasks = sorted({r.task for r in rows if task_name(r.task) in PAPER_TABLE1})
    if tasks:
        out += table1_blocks(by, tasks)
    out += table2_blocks(by, sorted({r.task for r in rows}))  # video scenes, if any
    out += fig6_blocks(records or [])
    out += _controlled_blocks(rows, by)
    out += detail_blocks(rows) + channel_blocks(rows)
    if figures:
        out += [Heading("Figures", anchor="figures"),
                Links(tuple((f["caption"], f["href"]) for f in figures))]
        out += [Figure(f["caption"], f["href"], f.get("task") or "") for f in figures
                if f.get("kind") == "dad_iterations"]
    out += control_blocks(records or [], shift=False)  # shifted splits: shown above
    return out + _about(prov, dropped, confidence)


def render_markdown(rows: list[Row], prov: dict, *, figures: list[dict] | None = None,
                    records: list[RunRecord] | None = None, dropped: int = 0,
                    confidence: float = CONFIDENCE) -> str:
    """The leaderboard as Markdown (:func:`board_blocks`).

    Parameters
    ----------
    rows : list of Row
        Ranked leaderboard rows.
    prov : dict
        :func:`provenance`.
    figures : list of dict, optional
        :func:`~dadbench.results.reporting.figures.make_figures`' entries.
    records : list of RunRecord, optional
        The records, for the control and shift section.
    dropped : int
        Records of an older task spec, left out.
    confidence : float
        The intervals' confidence level.

    Returns
    -------
    str
    """
    blocks = board_blocks(rows, prov, figures=figures, records=records, dropped=dropped,
                          confidence=confidence)
    head, rest = markdown(blocks[:1]), markdown(blocks[1:])
    return head + "\n<!-- generated by `dadbench leaderboard`; do not edit by hand -->\n\n" + rest


CSV_COLUMNS = ["task", "domain", "learner", "base", "base_full", "config", "name", "settings",
               "trajectories", "n_seeds", "seeds", "test_values", "test_nrmse_pct",
               "test_ci_lo", "test_ci_hi", "test_ci_half", "rank", "tie_with_best",
               "p_vs_best", "single_step_nrmse_pct", "baseline_from_single_step_records",
               "rel_change_pct", "rel_ci_lo", "rel_ci_hi", "rel_ci_half", "shift_nrmse_pct",
               "shift_ci_half", "repeats", "diverged_pct", "fit_seconds", "wall_seconds",
               "paper_nrmse_pct", "channel_nrmse", "learner_params", "base_params"]


def render_csv(rows: list[Row]) -> str:
    """One line per row (:meth:`Row.as_dict`); dicts and lists as JSON, missing numbers empty.

    Parameters
    ----------
    rows : list of Row
        Ranked leaderboard rows.

    Returns
    -------
    str
    """
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(CSV_COLUMNS)
    for r in rows:
        d = r.as_dict()
        line = []
        for c in CSV_COLUMNS:
            v = d[c]
            if isinstance(v, dict | list):
                v = json.dumps(v, sort_keys=True)
            elif v is None or (isinstance(v, float) and not math.isfinite(v)):
                v = ""
            elif isinstance(v, float):
                v = f"{v:.6g}"
            line.append(v)
        wr.writerow(line)
    return buf.getvalue()


def write_leaderboard(runs_dir: str | Path = RUNS_DIR, out_dir: str | Path = RESULTS_DIR, *,
                      command: str | None = None,
                      figures: bool = True, progress=None) -> dict[str, Any]:
    """Aggregate ``runs_dir`` into ``out_dir``/leaderboard.md, .csv, .html and figures/.

    Parameters
    ----------
    runs_dir : str or Path
        The run records' folder.
    out_dir : str or Path
        Where the leaderboard's files go.
    command : str, optional
        The command line, for the provenance.
    figures : bool
        Also draw the PNG figures.
    progress : optional
        A progress reporter (:mod:`dadbench.progress`).

    Returns
    -------
    dict
        ``markdown``, ``csv``, ``html`` (paths), ``figures`` (list), ``rows`` (the
        :class:`~dadbench.results.reporting.rows.Row` s), ``records`` and ``dropped``
        (records of an older task spec, left out).

    Raises
    ------
    DadbenchError
        When ``runs_dir`` does not exist.
    """
    if not Path(runs_dir).is_dir():
        raise DadbenchError(f"runs folder {str(runs_dir)!r} does not exist: run 'dadbench "
                            "sweep' first or pass --runs")
    out_dir = Path(out_dir)
    records, dropped = current_records(load_records(runs_dir))
    rows = leaderboard_rows(records)
    # provenance first: the commit (and whether the checkout is dirty) as it was before
    # this call rewrote any tracked figure
    prov = provenance(command, records, runs_dir)
    figs: list[dict] = []
    if figures and records:
        figs = make_figures(records, out_dir / "figures", progress=progress)
        figs += mismatch_figure(records, out_dir / "figures")
        for f in figs:
            f["href"] = Path(f["path"]).resolve().relative_to(out_dir.resolve()).as_posix()
    blocks = board_blocks(rows, prov, figures=figs, records=records, dropped=dropped)
    md = atomic_write_text(out_dir / "leaderboard.md", render_markdown(
        rows, prov, figures=figs, records=records, dropped=dropped))
    cs = atomic_write_text(out_dir / "leaderboard.csv", render_csv(rows))
    page = write_html(blocks, rows, out_dir=out_dir)  # the same blocks, as a page
    return {"markdown": md, "csv": cs, "html": page, "figures": figs, "rows": rows,
            "records": len(records), "dropped": dropped}


#: The columns of ``dadbench run``'s summary: row key, heading, number format.
RUN_COLUMNS = [("task", "task", ""), ("learner", "learner", ""), ("base", "base", ""),
               ("seed", "seed", ""), ("test_nrmse_pct", "test err %", ".3f"),
               ("single_step_nrmse_pct", "single-step %", ".3f"),
               ("relative_change_pct", "change %", "+.1f"),
               ("diverged_fraction", "diverged", ".2f"), ("wall_seconds", "wall s", ".1f")]


def summary_row(record: RunRecord) -> dict:
    """The short table row of one run (``dadbench run --json`` prints it).

    Parameters
    ----------
    record : RunRecord
        A run record.

    Returns
    -------
    dict
    """
    c, test = record["config"], test_metrics(record)
    return {"task": c["task_id"], "learner": c["learner"], "base": c["base"], "seed": c["seed"],
            "test_nrmse_pct": test["nrmse_pct"],
            "single_step_nrmse_pct": baseline_metrics(record)["nrmse_pct"],
            "relative_change_pct": 100.0 * relative_change(record),
            "diverged_fraction": test["diverged_fraction"],
            "wall_seconds": record["timings"]["wall_seconds"], "record": record.get("path")}


def format_table(rows: list[dict], cols: list[tuple[str, str, str]]) -> str:
    """Plain-text columns: a heading line, dashes, one line per row.

    Parameters
    ----------
    rows : list of dict
        The rows.
    cols : list of tuple
        ``(key, heading, format spec)`` per column (``""``: ``str``).

    Returns
    -------
    str
    """
    head = [c[1] for c in cols]
    body = [[format(r[k], f) if f else str(r[k]) for k, _, f in cols] for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(v.ljust(w) for v, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(out)


def run_summary(record: RunRecord) -> str:
    """What ``dadbench run`` prints: the summary table, what was scored, the record.

    Parameters
    ----------
    record : RunRecord
        A run record.

    Returns
    -------
    str
    """
    row = summary_row(record)
    return "\n".join([
        format_table([row], RUN_COLUMNS),
        f"normalized multi-step RMSE on {test_metrics(record)['n_trajectories']} test "
        f"trajectories, scored against {scored_against(record)}",
        *summary_lines(record),
        f"record: {row['record']}"])
