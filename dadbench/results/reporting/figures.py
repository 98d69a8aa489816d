"""Leaderboard figures (PNG, matplotlib with the Agg backend; no display needed).

Per task:

* ``<task>_dad_iterations.png`` -- the paper's Fig. 4/5 from the records' ``history``:
  multi-step error on the training and the (held-out) validation trajectories against
  the DaD iteration, and the single-step loss on the aggregate; mean over seeds with a
  min-max band. The learner never sees the test trajectories, so per-iteration *test*
  error is not recorded; the returned model's test error (and single-step's) is drawn
  as a horizontal line instead.
* ``<task>_horizon.png`` -- RMSE of the predicted state against the horizon step, every
  learner x base, mean over seeds.
* ``<task>_rollout.png`` -- one test trajectory (the lowest seed's first), truth against
  each learner, for up to four channels.
* video tasks only (:mod:`dadbench.results.reporting.video_figures`): ``<task>_fig3.png`` (truth,
  single-step and DaD frames) and ``<task>_fig6.png`` (their distance from the mean
  frame against the step).
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np

from dadbench.fileio import writable_dir
from dadbench.results.records import base_label, task_info, test_metrics
from dadbench.results.reporting.plotting import pyplot, save_png
from dadbench.results.reporting.video_figures import fig3_frames, fig6_mean_distance

MAX_CHANNELS = 4


def _label(rec: dict) -> str:
    c = rec["config"]
    return f"{c['learner']} ({base_label(c['base'])})"


def _by_task(records):
    out = defaultdict(list)
    for r in records:
        out[r["config"]["task_id"]].append(r)
    return dict(sorted(out.items()))


def _groups(recs):
    g = defaultdict(list)
    for r in recs:
        c = r["config"]
        g[(c["learner"], c["base"])].append(r)
    order = {"single-step": 0, "dad": 1}
    return dict(sorted(g.items(), key=lambda kv: (kv[0][1] != "rff",
                                                  order.get(kv[0][0], 2), kv[0])))


def _stack(seqs):
    """Stack ragged per-seed sequences, NaN-padded to the longest: (n_seeds, L).

    A seed that stopped early (``dad``'s early stopping) leaves the mean of the others.
    """
    L = max(len(s) for s in seqs)
    return np.array([[np.nan if v is None else float(v) for v in s] + [np.nan] * (L - len(s))
                     for s in seqs])


def dad_iterations(task_id: str, recs: list[dict], path: Path) -> Path | None:
    """The DaD-iteration figure for one task.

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
        ``None`` when no record iterates.
    """
    from matplotlib.lines import Line2D  # heavy import, as in pyplot
    from matplotlib.ticker import MaxNLocator

    groups = _groups(recs)
    it_groups = {k: v for k, v in groups.items()
                 if all(len(r.get("history") or []) > 1 and
                        "val_nrmse_pct" in r["history"][0] for r in v)}
    if not it_groups:
        return None
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    handles = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns (diverged steps)
        for i, rs in enumerate(it_groups.values()):
            col = colors[i % len(colors)]
            handles.append(Line2D([], [], color=col, label=f"{_label(rs[0])}, {len(rs)} seed(s)"))
            for key, style in (("train_nrmse_pct", "--"), ("val_nrmse_pct", "-")):
                a = _stack([[h.get(key) for h in r["history"]] for r in rs])
                x = np.arange(a.shape[1])
                ax1.plot(x, np.nanmean(a, 0), style, color=col)
                if len(rs) > 1 and key == "val_nrmse_pct":
                    ax1.fill_between(x, np.nanmin(a, 0), np.nanmax(a, 0), color=col,
                                     alpha=0.12)
            ax1.axhline(np.mean([test_metrics(r)["nrmse_pct"] for r in rs]), color=col,
                        ls=":", lw=1.6)
            if all("aggregate_loss" in r["history"][0] for r in rs):
                a = _stack([[h.get("aggregate_loss") for h in r["history"]] for r in rs])
                x = np.arange(a.shape[1])
                ax2.plot(x, np.nanmean(a, 0), color=col, label=_label(rs[0]))
                if len(rs) > 1:
                    ax2.fill_between(x, np.nanmin(a, 0), np.nanmax(a, 0), color=col,
                                     alpha=0.12)
    ss = [r for (lrn, base), v in groups.items() if lrn == "single-step" and base == "rff"
          for r in v]
    if ss:
        ax1.axhline(np.mean([test_metrics(r)["nrmse_pct"] for r in ss]), color="k",
                    ls="-.", lw=1.2)
    styles = [Line2D([], [], color="gray", ls="-", label="validation (band: min-max)"),
              Line2D([], [], color="gray", ls="--", label="train"),
              Line2D([], [], color="gray", ls=":", label="test, returned model")]
    if ss:
        styles.append(Line2D([], [], color="k", ls="-.", label="test, single-step (rff)"))
    leg = ax1.legend(handles=handles, fontsize=7, loc="upper right")
    ax1.add_artist(leg)
    ax1.legend(handles=styles, fontsize=7, loc="lower left")
    ax1.set(xlabel="iteration (0 = single-step model)", ylabel="normalized multi-step error %",
            title=f"{task_id}: multi-step error per iteration")
    ax1.set_yscale("log")
    ax2.set(xlabel="iteration", ylabel="single-step loss on the aggregate (MSE)",
            title="training loss on the aggregated data")
    ax2.set_yscale("log")
    if ax2.lines:
        ax2.legend(fontsize=7)
    for ax in (ax1, ax2):
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.text(0.01, -0.02, "train / validation: scored against the observations the learner "
             "sees (noisy where the task adds sensor noise); test: against the clean states.",
             fontsize=7)
    fig.tight_layout()
    out = save_png(fig, path)
    plt.close(fig)
    return out


def horizon(task_id: str, recs: list[dict], path: Path) -> Path | None:
    """Error against horizon for every learner x base of one task.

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
        ``None`` when there is nothing to draw.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    drawn = 0
    for (_, _), rs in _groups(recs).items():
        hs = [test_metrics(r).get("horizon_rmse") for r in rs]
        hs = [h for h in hs if h]
        if not hs:
            continue
        a = _stack(hs)
        ax.plot(np.arange(a.shape[1]), np.nanmean(a, 0), marker=".", ms=3,
                label=f"{_label(rs[0])}, {len(hs)} seed(s)")
        drawn += 1
    if not drawn:
        plt.close(fig)
        return None
    ax.set(xlabel="horizon step t (rollout from the true x_0)",
           ylabel="RMSE of the state vector", title=f"{task_id}: error against horizon")
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    out = save_png(fig, path)
    plt.close(fig)
    return out


def rollout(task_id: str, recs: list[dict], path: Path) -> Path | None:
    """One test trajectory: truth against each learner (up to four channels).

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
        ``None`` without an example rollout.
    """
    with_ex = [r for r in recs if r.get("example_rollout")]
    if not with_ex:
        return None
    seed = min(r["config"]["seed"] for r in with_ex)
    chosen = {}
    for r in with_ex:
        if r["config"]["seed"] == seed and int(r["config"]["trajectories"]) == int(
                with_ex[0]["config"]["trajectories"]):
            chosen.setdefault((r["config"]["learner"], r["config"]["base"]), r)
    chosen = dict(sorted(chosen.items(), key=lambda kv: (kv[0][1] != "rff", kv[0])))
    first = next(iter(chosen.values()))
    truth = np.array(first["example_rollout"]["truth"], dtype=float)
    names = task_info(first).get("channels") or [f"x{i}" for i in range(truth.shape[1])]
    nch = min(MAX_CHANNELS, truth.shape[1])
    U = first["example_rollout"].get("inputs")  # a controlled task's replayed inputs
    U = None if not U else np.array(U, dtype=float)
    rows = nch + (U is not None)
    plt = pyplot()
    fig, axes = plt.subplots(rows, 1, figsize=(8, 1.9 * rows + 0.6), sharex=True,
                             squeeze=False)
    t = np.arange(truth.shape[0])
    if U is not None:
        in_names = task_info(first).get("inputs") or [f"u{i}" for i in range(U.shape[1])]
        ax = axes[-1, 0]
        for i in range(U.shape[1]):
            ax.step(t, np.r_[U[:, i], U[-1, i]], where="post", lw=1.4,  # u_t held to t+1
                    label=in_names[i] if i < len(in_names) else f"u{i}")
        ax.set_ylabel("input (replayed)")
        ax.legend(fontsize=7)
    for j in range(nch):
        ax = axes[j, 0]
        ax.plot(t, truth[:, j], color="k", lw=2.2, label="truth")
        for (_, _), r in chosen.items():
            p = np.array([[np.nan if v is None else v for v in row]
                          for row in r["example_rollout"]["pred"]], dtype=float)
            ax.plot(t, p[:, j], lw=1.2, label=_label(r))
        ax.set_ylabel(names[j] if j < len(names) else f"x{j}")
    axes[0, 0].set_title(f"{task_id}: test trajectory "
                         f"{first['example_rollout']['test_index']} of seed {seed}, "
                         "rollouts from the true x_0")
    axes[-1, 0].set_xlabel("step")
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    out = save_png(fig, path)
    plt.close(fig)
    return out


def make_figures(records: list[dict], out_dir: str | Path, *, progress=None) -> list[dict]:
    """Write every figure for ``records`` into ``out_dir``.

    Parameters
    ----------
    records : list of dict
        Run records.
    out_dir : str or Path
        The figures folder.
    progress : optional
        A progress reporter (:mod:`dadbench.progress`).

    Returns
    -------
    list of dict
        ``{"path", "caption", "kind", "task"}`` per figure.
    """
    out_dir = Path(out_dir)
    writable_dir(out_dir)
    figs = []
    by_task = _by_task(records)
    bar = progress.task("figures", total=len(by_task)) if progress and by_task else None
    for tid, recs in by_task.items():
        for kind, fn, cap in (
                ("dad_iterations", dad_iterations,
                 f"{tid}: DaD iterations (train / validation multi-step error, aggregate loss)"),
                ("horizon", horizon, f"{tid}: error against horizon, every learner"),
                ("rollout", rollout, f"{tid}: example test rollout, truth against each learner"),
                ("fig3", fig3_frames, f"{tid}: Fig. 3 analogue, truth / single-step / DaD "
                 "frames at steps 1, 9, 16"),  # video tasks only
                ("fig6", fig6_mean_distance, f"{tid}: Fig. 6 analogue, distance of the "
                 "frames from the mean frame against the step, truth / single-step / DaD"),
        ):
            p = fn(tid, recs, out_dir / f"{tid}_{kind}.png")
            if p is not None:
                figs.append({"path": str(p), "caption": cap, "kind": kind, "task": tid})
        if bar:
            bar.advance(1, task=tid)
    if bar:
        bar.close()
    return figs
