"""The paper's Fig. 3 and Fig. 6 analogues for video tasks: frames, distance from the mean.

:func:`fig3_frames` draws one test window of a video task (the lowest seed's ``dad``
record, whose ``example_rollout`` holds the true coefficients, DaD's rollout and its
single-step iterate 0's) at steps 1, 9 and 16, each reconstructed from its PCA
coefficients with the basis of the record's dataset (taken from the dataset cache, or
regenerated from the seed when the cache is gone).

:func:`fig6_mean_distance` is the paper's Fig. 6 ("the single-step rollout converges to
the mean frame by halfway through the horizon; DaD keeps the motion"): the distance of
the frames from the PCA mean frame, ``||c_t||`` (:func:`~dadbench.data.video.
mean_distance`), against the step, for the truth, single-step (DaD's iterate 0) and DaD,
averaged over the test windows and the seeds of the ``dad`` records
(:func:`fig6_curves`; records without ``video.mean_distance`` give their one example
window each). On the fire scene (:data:`FIG6_FRAMES`) it adds the true, single-step and
DaD frames of the lowest seed's example window across the horizon, as in Fig. 6(a).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from dadbench.data.cache import load_or_generate
from dadbench.data.video import frames_of, mean_distance
from dadbench.errors import DadbenchError
from dadbench.results.reporting.doc import Block, Heading, Para, Table, TRow, cell, num
from dadbench.results.reporting.plotting import pyplot, save_png
from dadbench.tasks.ids import task_name
from dadbench.tasks.task import get_task

#: The steps the paper's Fig. 3 shows.
FIG3_STEPS = (1, 9, 16)
#: The scenes whose Fig. 6 analogue also shows frames (the paper's Fig. 6(a): Fireplace).
FIG6_FRAMES = ("fire",)
#: The curves of the Fig. 6 analogue: label -> (``video.mean_distance`` key,
#: ``example_rollout`` key).
FIG6_CURVES = {"truth": ("truth", "truth"), "single-step": ("baseline", "baseline_pred"),
               "DaD": ("model", "pred")}


def _dad_records(recs: list[dict]) -> list[dict]:
    """The task's ``dad`` records of one base: RFF, the paper's, where it has them.

    A task may have ``dad`` over several bases (the flag has sindy's and the ensemble's
    beside RFF's), which Fig. 3 and Fig. 6 must not mix; without RFF records, the first
    other base by name.
    """
    if recs and recs[0].get("task", {}).get("kind") != "video":
        return []
    dad = [r for r in recs if r["config"]["learner"] == "dad" and r.get("example_rollout")]
    if not dad:
        return []
    base = min({str(r["config"].get("base")) for r in dad}, key=lambda b: (b != "rff", b))
    return [r for r in dad if str(r["config"].get("base")) == base]


def _dataset(task_id: str, rec: dict):
    """The record's dataset (cache, else regenerated), ``None`` if its task changed."""
    try:
        task = get_task(task_id)
    except DadbenchError:
        return None
    if task.spec_hash != rec["config"]["spec_hash"]:
        return None
    ds, _ = load_or_generate(task, seed=rec["config"]["seed"],
                             trajectories=rec["config"]["trajectories"])
    return ds


def _save(fig, plt, path: Path) -> Path:
    save_png(fig, path, tight=False)
    plt.close(fig)
    return path


def _coeffs(rows) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in rows], dtype=float)


def _frame(ax, img, title: str | None = None, ylabel: str | None = None) -> None:
    ax.imshow(img, cmap="gray" if img.ndim == 2 else None, vmin=0, vmax=1)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=9)


def fig3_frames(task_id: str, recs: list[dict], path: Path) -> Path | None:
    """Write the Fig. 3 analogue for a video task: true and predicted frames.

    Parameters
    ----------
    task_id : str
        The task.
    recs : list of dict
        The task's records.
    path : Path
        The PNG to write.

    Returns
    -------
    Path or None
        ``None`` for other tasks or without records.
    """
    dad = _dad_records(recs)
    if not dad:
        return None
    rec = min(dad, key=lambda r: r["config"]["seed"])
    ds = _dataset(task_id, rec)
    if ds is None:
        return None
    ex = rec["example_rollout"]
    rows = [("truth", ex["truth"]), ("single-step", ex["baseline_pred"]), ("DaD", ex["pred"])]
    steps = [s for s in FIG3_STEPS if s < len(ex["truth"])]
    plt = pyplot()
    fig, axes = plt.subplots(3, len(steps), figsize=(1.6 * len(steps) + 0.8, 5.2),
                             squeeze=False)
    for i, (label, coeffs) in enumerate(rows):
        frames = frames_of(ds, _coeffs(coeffs))
        for j, s in enumerate(steps):
            _frame(axes[i, j], frames[s], f"step {s}" if i == 0 else None,
                   label if j == 0 else None)
    fig.suptitle(f"{task_id}: test window, seed {rec['config']['seed']}", fontsize=9)
    fig.tight_layout()
    return _save(fig, plt, path)


def fig6_curves(recs: list[dict]) -> tuple[dict[str, np.ndarray], str]:
    """The Fig. 6 curves of ``dad`` records, averaged over seeds.

    A record's ``video.mean_distance`` (all its test windows) when every record has one,
    else :func:`~dadbench.data.video.mean_distance` of each record's example window.

    Parameters
    ----------
    recs : list of dict
        A video task's ``dad`` records.

    Returns
    -------
    tuple
        ``(curves, what)``: label (truth, single-step, DaD) -> (T,) mean distance from
        the mean frame, and what was averaged (text).
    """
    seeds = len(recs)
    if all((r.get("video") or {}).get("mean_distance") for r in recs):
        per = {lab: [_coeffs([r["video"]["mean_distance"][key]])[0] for r in recs]
               for lab, (key, _) in FIG6_CURVES.items()}
        what = f"test windows of {seeds} seed(s)"
    else:
        per = {lab: [mean_distance(_coeffs(r["example_rollout"][ex])[None]) for r in recs]
               for lab, (_, ex) in FIG6_CURVES.items()}
        what = f"one example test window of each of {seeds} seed(s)"
    with np.errstate(all="ignore"):  # a diverged seed is NaN; the others still count
        return {lab: np.nanmean(np.stack(v), axis=0) if np.isfinite(np.stack(v)).any()
                else np.stack(v)[0] for lab, v in per.items()}, what


def fig6_mean_distance(task_id: str, recs: list[dict], path: Path) -> Path | None:
    """Write the Fig. 6 analogue of a video task: distance from the mean frame.

    Parameters
    ----------
    task_id : str
        The task.
    recs : list of dict
        The task's records.
    path : Path
        The PNG to write.

    Returns
    -------
    Path or None
        ``None`` for other tasks or without records.
    """
    dad = _dad_records(recs)
    if not dad:
        return None
    curves, what = fig6_curves(dad)
    rec = min(dad, key=lambda r: r["config"]["seed"])
    ex = rec["example_rollout"]
    T = len(ex["truth"])
    steps = sorted({max(1, T // 4), T // 2, (3 * T) // 4, T - 1})
    ds = _dataset(task_id, rec) if task_name(task_id) in FIG6_FRAMES else None
    plt = pyplot()
    shown = (("truth", "truth"), ("single-step", "baseline_pred"), ("DaD", "pred"))
    nrow = 1 if ds is None else 1 + len(shown)
    fig = plt.figure(figsize=(max(6.4, 1.5 * len(steps) + 1.0), 3.2 + 1.5 * (nrow - 1)))
    gs = fig.add_gridspec(nrow, len(steps), height_ratios=[2.2] + [1.0] * (nrow - 1))
    ax = fig.add_subplot(gs[0, :])
    styles = {"truth": ("k", 2.2, "-"), "single-step": ("tab:blue", 1.6, "-"),
              "DaD": ("tab:red", 1.4, "--")}  # dashed: visible where it equals iterate 0
    for lab, c in curves.items():
        col, lw, ls = styles[lab]
        ax.plot(np.arange(len(c)), c, color=col, lw=lw, ls=ls, label=lab)
    ax.set_xlabel("step")
    ax.set_ylabel("distance from mean frame")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)
    ax.set_title(f"{task_id}: ||c_t||, mean over {what}", fontsize=9)
    if ds is not None:  # Fig. 6(a): the single-step frames fade to the mean, DaD's move
        for i, (label, key) in enumerate(shown):
            frames = frames_of(ds, _coeffs(ex[key]))
            for j, s in enumerate(steps):
                _frame(fig.add_subplot(gs[i + 1, j]), frames[s],
                       f"step {s}" if i == 0 else None, label if j == 0 else None)
    fig.tight_layout()
    return _save(fig, plt, path)


def fig6_blocks(records: list[dict]) -> list[Block]:
    """The Fig. 6 analogue in numbers, one row per video scene.

    The distance from the mean frame halfway through the horizon and at its last step,
    single-step's and DaD's as a share of the truth's (the curves of :func:`fig6_curves`,
    ``dad`` over RFF).

    Parameters
    ----------
    records : list of dict
        Run records of the current task specs.

    Returns
    -------
    list of Block
        Empty without video records.
    """
    by = defaultdict(list)
    for r in records:
        by[r["config"]["task_id"]].append(r)
    body, low = [], {"single-step": 0, "DaD": 0}
    for tid in sorted(by):
        dad = _dad_records(by[tid])
        if not dad:
            continue
        curves, what = fig6_curves(dad)
        truth = curves["truth"]
        T = len(truth)
        cells = [tid, str(dad[0]["config"].get("base")), what]
        for s in (T // 2, T - 1):
            cells += [f"{s} of {T - 1}", num(truth[s], ".2f")]
            cells += [num(100 * curves[lab][s] / truth[s], ".0f") for lab in low]
        for lab in low:
            low[lab] += bool(curves[lab][T // 2] < 0.5 * truth[T // 2])
        body.append(TRow(tuple(cell(c) for c in cells), task=tid))
    if not body:
        return []
    n = len(body)
    return [Heading("The Fig. 6 analogue in numbers (video textures)"),
            Para("The paper's Fig. 6: the single-step rollout converges to the mean frame by "
                 "halfway through the horizon, and DaD keeps the motion. Here the distance of "
                 "the frames from the PCA mean frame (`video.mean_distance`, `dad` over RFF, "
                 "the paper's base, and its iterate 0) halfway and at the last step, single-step's and DaD's "
                 "as % of the truth's (0 %: at the mean frame). Below half the truth's "
                 f"distance halfway: single-step on {low['single-step']} of {n} scenes, DaD "
                 f"on {low['DaD']} of {n}."),
            Table(("scene", "base", "averaged over", "halfway: step", "truth", "single-step %",
                   "DaD %", "last: step", "truth", "single-step %", "DaD %"),
                  "lllrrrrrrrr", tuple(body))]
