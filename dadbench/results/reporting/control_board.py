"""The leaderboard's control and distribution-shift section, and the objective-mismatch plot.

From the records that carry them: the shifted test split's error beside the ordinary test
error (a task's ``[shift]``), the control score (``dadbench run --control``) ranked by the
cost ratio ``J_oracle / J_model`` (:mod:`dadbench.results.reporting.control_rank`: its interval over
seeds, the overview's tie-aware rank, and one generated paragraph per task saying which
pairs a paired t-test over seeds separates), the normalised score beside it, a figure of
multi-step test error against the ratio (one point per learner x seed, Lambert et al.
2020's objective mismatch), and a generated paragraph that says, per task, whether lower
multi-step error went with better control (Spearman's rank correlation over the fitted
models).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats

from dadbench.fileio import writable_dir
from dadbench.results.records import (
    RunRecord,
    base_label,
    control_result,
    shift_metrics,
    test_metrics,
)
from dadbench.results.reporting.control_rank import (
    RATIO,
    ControlEntry,
    as_cost,
    control_entries,
    cost_ratio,
    fmt_ratio,
    separation_paragraph,
)
from dadbench.results.reporting.doc import Block, Cell, Heading, Para, Table, TRow, cell, markdown
from dadbench.results.reporting.plotting import pyplot, save_png
from dadbench.results.reporting.stats import t_interval

__all__ = ["HEADING", "control_blocks", "control_points", "control_section", "mismatch_figure",
           "mismatch_paragraph", "summary_lines"]

HEADING = "Control and distribution shift"

#: Rank correlations with a two-sided p-value below this are called a relation.
ALPHA = 0.05


def _num(v, fmt=".2f") -> str:
    return "—" if v is None or not math.isfinite(v) else format(v, fmt)


def _pm(values, fmt=".2f") -> str:
    ci = t_interval(values)
    if ci["n"] == 0:
        return "—"
    half = "" if ci["n"] < 2 else f" ± {format(ci['half'], fmt)}"
    return format(ci["mean"], fmt) + half


def summary_lines(record: RunRecord) -> list[str]:
    """The lines ``dadbench run`` adds for a shifted split and a control score.

    Parameters
    ----------
    record : RunRecord
        A run record.

    Returns
    -------
    list of str
    """
    out = []
    s = shift_metrics(record)
    if s is not None:
        b = shift_metrics(record, baseline=True)
        out.append(f"shifted test split: {s['nrmse_pct']:.3f} % (single-step "
                   f"{b['nrmse_pct']:.3f} %) on {s['n_trajectories']} trajectories drawn "
                   "outside the training distribution")
    c = control_result(record)
    if c is not None:
        out.append(f"control ({c['method']}): {RATIO} = {fmt_ratio(cost_ratio(c))} (1: the "
                   f"oracle; the leaderboard ranks by it), score (J_model - J_floor) / "
                   f"(J_oracle - J_floor) = {_num(c['score'], '.3f')}; costs "
                   + " / ".join(format(as_cost(c.get(k)), ".4g") for k in
                                ("cost_model", "cost_oracle", "cost_floor")) + " "
                   f"over {len(c['episode_costs']['model'])} episodes")
    return out


def control_points(records: list[RunRecord]) -> dict[str, list[dict]]:
    """One point per record with a control score, per task.

    Each point has the learner, base, ``name`` (``learner (base)``), seed, error, ratio
    (:func:`~dadbench.results.reporting.control_rank.cost_ratio`, ``score``) and the
    normalised score (``normalised``).

    Parameters
    ----------
    records : list of RunRecord
        Run records.

    Returns
    -------
    dict of str to list of dict
    """
    out: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        c = control_result(r)
        ratio = cost_ratio(c) if c is not None else math.nan
        if not math.isfinite(ratio):
            continue
        out[r["config"]["task_id"]].append({
            "learner": r["config"]["learner"], "seed": r["config"]["seed"],
            "base": r["config"]["base"],
            "name": f"{r['config']['learner']} ({base_label(r['config']['base'])})", "error": float(test_metrics(r)["nrmse_pct"]),
            "score": ratio, "normalised": c.get("score"), "method": c["method"]})
    return dict(out)


def mismatch_paragraph(points: dict[str, list[dict]]) -> str:
    """Per task, from the numbers: whether lower multi-step error went with better control.

    Parameters
    ----------
    points : dict of str to list of dict
        :func:`control_points`.

    Returns
    -------
    str
    """
    parts = []
    for tid, pts in sorted(points.items()):
        if len(pts) < 3:
            parts.append(f"On {tid} only {len(pts)} fitted model(s) have a control "
                         "score, too few to relate error and control.")
            continue
        err = np.array([p["error"] for p in pts])
        sc = np.array([p["score"] for p in pts])
        rho, pval = stats.spearmanr(err, sc)
        means = defaultdict(list)
        for p in pts:
            means[p["name"]].append(p)
        by_err = min(means, key=lambda n: np.mean([p["error"] for p in means[n]]))
        by_ctl = max(means, key=lambda n: np.mean([p["score"] for p in means[n]]))
        if not math.isfinite(rho):
            verdict = "the scores do not vary, so nothing can be said"
        elif pval < ALPHA and rho < 0:
            verdict = "lower multi-step error went with better control"
        elif pval < ALPHA and rho > 0:
            verdict = ("lower multi-step error went with *worse* control (objective "
                       "mismatch)")
        else:
            verdict = ("lower multi-step error did not go reliably with better control "
                       f"(p ≥ {ALPHA})")
        same = ("the same learner" if by_err == by_ctl
                else f"not the same: `{by_ctl}` controlled best")
        parts.append(f"On {tid}, over {len(pts)} fitted models ({len(means)} entries x "
                     f"seeds), Spearman's ρ between test error and {RATIO} is "
                     f"{rho:+.2f} (p = {pval:.2g}): {verdict}. The learner with the lowest "
                     f"mean error, `{by_err}`, and the best mean controller are {same}.")
    return " ".join(parts)


def _ratio_cell(e: ControlEntry) -> Cell:
    if not e.ratio:
        return Cell("—")
    text = fmt_ratio(e.mean) + (f" ± {e.half:.2g}" if math.isfinite(e.half) else " (n=1)")
    mark = "best" if e.best else "tie" if e.tie_with_best else ""
    title = f"{e.name} on {e.task}: {len(e.ratio)} seed(s)"
    if e.p_vs_best is not None:
        title += f", p = {e.p_vs_best:.2g} against the best"
    return Cell(text, title=title, sort=e.mean, mark=mark)


def _entry_row(e: ControlEntry, with_shift: bool) -> TRow:
    recs = list(e.records.values())
    ctl = [c for c in (control_result(r) for r in recs) if c]
    costs = [_num(float(np.mean([as_cost(c.get(k)) for c in ctl])), ".4g") if ctl else "—"
             for k in ("cost_model", "cost_oracle", "cost_floor")]
    shifted = [shift_metrics(r)["nrmse_pct"] for r in recs if shift_metrics(r)]
    cells = [cell(e.task), cell("—" if e.rank is None else f"#{e.rank}"), cell(e.learner),
             cell(e.base), cell(str(len(recs))), _ratio_cell(e),
             cell(_pm(list(e.normalised.values()), ".3f")),
             cell(_pm([test_metrics(r)["nrmse_pct"] for r in recs]))]
    if with_shift:
        cells.append(cell(_pm(shifted)))
    return TRow(tuple(cells + [cell(c) for c in costs]), task=e.task, learner=e.learner,
                base=e.base)


def control_blocks(records: list[RunRecord], *, shift: bool = True) -> list[Block]:
    """The section (empty when no record has a shifted split or a control score).

    Per task, the entries are ranked by
    :data:`~dadbench.results.reporting.control_rank.RATIO` and followed by their
    separation paragraph.

    Parameters
    ----------
    records : list of RunRecord
        Run records.
    shift : bool
        ``False`` leaves out the records that have a shifted split but no control score
        (the leaderboard shows those in its overview and per-task tables).

    Returns
    -------
    list of Block
    """
    chosen = [r for r in records
              if (shift and shift_metrics(r) is not None) or control_result(r) is not None]
    if not chosen:
        return []
    by_task = control_entries(chosen)
    with_shift = any(shift_metrics(r) is not None for r in chosen)
    out: list[Block] = [
        Heading(HEADING),
        Para(f"*{RATIO}*: the oracle's mean summed episode cost over the learned model's, "
             "in the true simulator (1: as good as the oracle, towards 0: worse; above 1 "
             "the model's plans beat the oracle's sampled ones; a diverged controller, "
             "whose cost is infinite or undefined, counts 0). It ranks the entries: mean "
             "± 95 % t-interval over seeds, *#k* the rank by the overview's rule (**bold** "
             "the highest mean, *italic* the entries a paired t-test over seeds on the same "
             "datasets cannot tell apart from it). *score*: the normalised (J_model − "
             "J_floor) / (J_oracle − J_floor) (1: the oracle, 0: the floor), kept beside "
             "it: where the floor's cost dwarfs the oracle's (the helicopter), it reads "
             "1.000 for every model that flies and cannot rank them (docs/control.md). MPC "
             "tasks plan with the cross-entropy method on the learned model, the oracle "
             "plans the same way on the true simulator, the floor applies no input; on LQR "
             "tasks the gain is designed on the learned model's hover linearization, the "
             "oracle is the task's own LQR, the floor holds the trim."
             + (" *test %*: the ordinary test error; *shifted %*: the same models on the "
                "task's shifted test split (`[shift]`)." if with_shift else
                " *test %*: the ordinary test error.")),
        Para("*J_model*, *J_oracle*, *J_floor*: the mean summed episode costs the scores "
             "are made of (the oracle and the floor depend only on the task and the seed).")]
    head = ("task", "rank", "learner", "base", "seeds", RATIO, "score", "test %",
            *(("shifted %",) if with_shift else ()), "J_model", "J_oracle", "J_floor")
    body = [_entry_row(e, with_shift) for es in by_task.values() for e in es]
    out.append(Table(head, "lrllr" + "r" * (len(head) - 5), tuple(body)))
    out += [Para(separation_paragraph(t, es)) for t, es in by_task.items()
            if any(e.ratio for e in es)]
    points = control_points(records)
    if points:
        out.append(Para(mismatch_paragraph(points)))
    return out


def control_section(records: list[RunRecord]) -> str:
    """:func:`control_blocks` as Markdown ("" without shifted splits or control scores).

    Parameters
    ----------
    records : list of RunRecord
        Run records.

    Returns
    -------
    str
    """
    return markdown(control_blocks(records))


def mismatch_figure(records: list[RunRecord], out_dir: str | Path) -> list[dict]:
    """The objective-mismatch figure: one panel per task with control scores.

    Parameters
    ----------
    records : list of RunRecord
        Run records.
    out_dir : str or Path
        The figures folder.

    Returns
    -------
    list of dict
        One leaderboard figure entry (``[]`` without control scores).
    """
    points = control_points(records)
    if not points:
        return []
    plt = pyplot()  # matplotlib is imported only here
    n = len(points)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), squeeze=False)
    for ax, (tid, pts) in zip(axes[0], sorted(points.items()), strict=True):
        for i, learner in enumerate(sorted({p["name"] for p in pts})):
            mine = [p for p in pts if p["name"] == learner]
            ax.scatter([p["error"] for p in mine], [p["score"] for p in mine], s=22,
                       label=learner, color=f"C{i}")
        ax.set_title(tid, fontsize=9)
        ax.set_xlabel("multi-step test error %")
        ax.set_ylabel(RATIO)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    writable_dir(Path(out_dir))
    path = Path(out_dir) / "objective_mismatch.png"
    return [{"path": str(save_png(fig, path)), "kind": "objective_mismatch", "task": None,
             "caption": f"objective mismatch: multi-step test error against {RATIO}, "
                        "one point per learner x seed"}]
