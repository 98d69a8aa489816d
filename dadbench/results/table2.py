"""The leaderboard's section beside the paper's Table 2 (video textures).

Each bundled video scene stands in for one of the paper's videos (:data:`PAPER_TABLE2`):
the scene, its analogue, our single-step and DaD errors (normalized RMSE on the PCA
coefficients, the paper's Table 2 metric), the change with its interval over seeds, the
pixel RMSE of the reconstructed test frames (single-step and DaD), and the paper's row. The scenes are analogues, not the paper's videos: compare the *shape*
(larger gains on irregular scenes, small ones on periodic), not the numbers.
"""

from __future__ import annotations

from dadbench.results.headline import _change, _num
from dadbench.tasks.ids import task_name

#: scene name -> (the paper's video it stands in for, paper single-step %, paper DaD %)
PAPER_TABLE2: dict[str, tuple[str, float, float]] = {
    "flag": ("Flag", 80.7, 67.2),
    "fire": ("Fireplace", 92.8, 81.4),
    "chain": ("Beach (irregular, nearest in character)", 48.0, 38.4),
    "pumpjack": ("Pumpjack", 18.6, 15.4),
    "windfarm": ("Windfarm", 39.8, 38.8),
}


def _err(r: dict | None) -> str:
    if r is None:
        return "—"
    half = r.get("test_ci_half")
    return _num(r["test_nrmse_pct"], ".1f") + (
        f" ± {_num(half, '.1f')}" if half is not None and half == half else "")


def _px(r: dict | None, key: str = "pixel_rmse") -> str:
    v = None if r is None else r.get(key)
    return "—" if v is None else _num(v, ".4f")


def table2_section(by: dict, tasks: list[str]) -> str:
    """The Markdown section; ``by`` maps (task id, learner) to an RFF leaderboard row,
    ``tasks`` the video task ids with records."""
    tasks = [t for t in tasks if task_name(t) in PAPER_TABLE2]
    if not tasks:
        return ""
    out = ["\n## Beside the paper's Table 2 (video textures, base: RFF ridge)\n\n",
           "Normalized multi-step RMSE in % on the PCA coefficients of rendered MuJoCo "
           "scenes (`dadbench list` shows them), mean over seeds; change against "
           "single-step with its interval. *px*: the pixel RMSE of the test frames "
           "reconstructed from each rollout (intensities in [0, 1], mean over seeds, "
           "`video.pixel_rmse`).\n\n",
           "| scene | analogue | single-step % | DaD % | change % | dad-paper change % "
           "| single-step px | DaD px | paper single-step → DaD % (change) |\n",
           "|---|---|---:|---:|---:|---:|---:|---:|---|\n"]
    for t in sorted(tasks, key=lambda t: list(PAPER_TABLE2).index(task_name(t))):
        name, pss, pdad = PAPER_TABLE2[task_name(t)]
        ss, dad, dp = by.get((t, "single-step")), by.get((t, "dad")), by.get((t, "dad-paper"))
        ss_txt = _err(ss) if ss is not None or dad is None else (
            _num(dad["single_step_nrmse_pct"], ".1f") + " (DaD's iterate 0)")
        ss_px = _px(ss) if ss is not None or dad is None else (
            _px(dad, "baseline_pixel_rmse") + " (DaD's iterate 0)")
        out.append(f"| {t} | {name} | {ss_txt} | {_err(dad)} | {_change(dad)} "
                   f"| {_change(dp)} | {ss_px} | {_px(dad)} | {pss:.1f} → {pdad:.1f} "
                   f"({100 * (pdad - pss) / pss:+.1f}) |\n")
    return "".join(out)
