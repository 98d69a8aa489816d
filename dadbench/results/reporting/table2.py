"""The leaderboard's section beside the paper's Table 2 (video textures).

Each bundled video scene stands in for one of the paper's videos (:data:`PAPER_TABLE2`):
the scene, its analogue, our single-step and DaD errors (normalized RMSE on the PCA
coefficients, the paper's Table 2 metric), the change with its interval over seeds, the
pixel RMSE of the reconstructed test frames (single-step and DaD), and the paper's row.
The scenes are analogues, not the paper's videos: compare the *shape* (larger gains on
irregular scenes, small ones on periodic), not the numbers.
"""

from __future__ import annotations

from dadbench.results.reporting.doc import (
    Block,
    Heading,
    Para,
    Table,
    TRow,
    cell,
    markdown,
    num,
    pm,
)
from dadbench.results.reporting.headline import change_text
from dadbench.results.reporting.paper import PAPER_TABLE2
from dadbench.tasks.ids import task_name

__all__ = ["HEADING", "PAPER_TABLE2", "table2_blocks", "table2_section"]

HEADING = "Beside the paper's Table 2 (video textures, base: RFF ridge)"


def _err(r) -> str:
    return "—" if r is None else pm(r.mean, r.half, ".1f").replace(" (n=1)", "")


def _px(r, key: str = "pixel_rmse") -> str:
    v = None if r is None else getattr(r, key)
    return "—" if v is None else num(v, ".4f")


def table2_blocks(by: dict, tasks: list[str]) -> list[Block]:
    """The section beside the paper's Table 2 (the video scenes are kept).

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
    tasks = [t for t in tasks if task_name(t) in PAPER_TABLE2]
    if not tasks:
        return []
    body = []
    for t in sorted(tasks, key=lambda t: list(PAPER_TABLE2).index(task_name(t))):
        name, pss, pdad = PAPER_TABLE2[task_name(t)]
        ss, dad, dp = by.get((t, "single-step")), by.get((t, "dad")), by.get((t, "dad-paper"))
        ss_txt = _err(ss) if ss is not None or dad is None else (
            num(dad.single_step, ".1f") + " (DaD's iterate 0)")
        ss_px = _px(ss) if ss is not None or dad is None else (
            _px(dad, "baseline_pixel_rmse") + " (DaD's iterate 0)")
        body.append(TRow(tuple(cell(c) for c in (
            t, name, ss_txt, _err(dad), change_text(dad), change_text(dp), ss_px, _px(dad),
            f"{pss:.1f} → {pdad:.1f} ({100 * (pdad - pss) / pss:+.1f})")), task=t))
    return [
        Heading(HEADING),
        Para("Normalized multi-step RMSE in % on the PCA coefficients of rendered MuJoCo "
             "scenes (`dadbench list` shows them), mean over seeds; change against "
             "single-step with its interval. *px*: the pixel RMSE of the test frames "
             "reconstructed from each rollout (intensities in [0, 1], mean over seeds, "
             "`video.pixel_rmse`)."),
        Table(("scene", "analogue", "single-step %", "DaD %", "change %",
               "dad-paper change %", "single-step px", "DaD px",
               "paper single-step → DaD % (change)"), "llrrrrrrl", tuple(body))]


def table2_section(by: dict, tasks: list[str]) -> str:
    """:func:`table2_blocks` as Markdown (empty without video scenes).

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
    return markdown(table2_blocks(by, tasks))
