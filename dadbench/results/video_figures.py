"""The paper's Fig. 3 analogue for video tasks: truth, single-step and DaD frames.

:func:`fig3_frames` draws one test window of a video task (the lowest seed's ``dad``
record, whose ``example_rollout`` holds the true coefficients, DaD's rollout and its
single-step iterate 0's) at steps 1, 9 and 16, each reconstructed from its PCA
coefficients with the basis of the record's dataset (taken from the dataset cache, or
regenerated from the seed when the cache is gone).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from dadbench.data.cache import load_or_generate
from dadbench.data.video import frames_of
from dadbench.errors import DadbenchError
from dadbench.fileio import atomic_write_bytes
from dadbench.tasks.task import get_task

#: The steps the paper's Fig. 3 shows.
FIG3_STEPS = (1, 9, 16)


def fig3_frames(task_id: str, recs: list[dict], path: Path) -> Path | None:
    """Write the figure for a video task (``None`` for other tasks or without records)."""
    if recs and recs[0].get("task", {}).get("kind") != "video":
        return None
    dad = [r for r in recs if r["config"]["learner"] == "dad" and r.get("example_rollout")]
    if not dad:
        return None
    rec = min(dad, key=lambda r: r["config"]["seed"])
    try:
        task = get_task(task_id)
    except DadbenchError:
        return None
    if task.spec_hash != rec["config"]["spec_hash"]:
        return None
    ds, _ = load_or_generate(task, seed=rec["config"]["seed"],
                             trajectories=rec["config"]["trajectories"])
    ex = rec["example_rollout"]
    rows = [("truth", ex["truth"]), ("single-step", ex["baseline_pred"]), ("DaD", ex["pred"])]
    steps = [s for s in FIG3_STEPS if s < len(ex["truth"])]
    import matplotlib  # heavy import: only the leaderboard figures need it

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, len(steps), figsize=(1.6 * len(steps) + 0.8, 5.2),
                             squeeze=False)
    for i, (label, coeffs) in enumerate(rows):
        frames = frames_of(ds, np.asarray(coeffs, dtype=float))
        for j, s in enumerate(steps):
            ax = axes[i, j]
            ax.imshow(frames[s], cmap="gray" if frames.ndim == 3 else None, vmin=0, vmax=1)
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(f"step {s}", fontsize=9)
            if j == 0:
                ax.set_ylabel(label, fontsize=9)
    fig.suptitle(f"{task_id}: test window, seed {rec['config']['seed']}", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path
