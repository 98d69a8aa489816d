"""Recordings of video tasks: predicted frames beside the true ones at every step.

:func:`frame_logger` builds the hook :func:`~dadbench.viz.recording.write_recording` calls
once per recorded trajectory: it logs ``<traj>/frames/truth`` (the rendered frames) and
``<traj>/frames/<learner>`` (frames reconstructed from each rollout's PCA coefficients)
as images on the ``step`` / ``time`` timelines. The first PCA components are already in
the recording as the channel series (``pc1``, ``pc2``, ...).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from dadbench.data.dataset import Dataset
from dadbench.data.video import frames_of, true_frames
from dadbench.viz.layout import TRUTH, path_part


def _u8(frames: np.ndarray) -> np.ndarray:
    return np.rint(np.clip(frames, 0.0, 1.0) * 255).astype(np.uint8)


def frame_logger(dataset: Dataset, test_ids: Sequence[int],
                 preds: Mapping[str, np.ndarray], dt: float) -> Callable:
    """The per-trajectory hook ``hook(log, root, k)`` for recorded test trajectory ``k``.

    Parameters
    ----------
    dataset : Dataset
        A video dataset.
    test_ids : sequence of int
        Indices into the dataset's test split.
    preds : mapping
        Label -> rollouts (N, T, k) of those trajectories.
    dt : float
        Seconds between states.

    Returns
    -------
    callable
    """
    windows = dataset.splits["test"][np.asarray(test_ids, dtype=int)]
    who = {TRUTH: _u8(true_frames(dataset, windows))}
    who.update({lab: _u8(frames_of(dataset, p)) for lab, p in preds.items()})

    def hook(log, root: str, k: int) -> None:
        import rerun as rr  # optional heavy dependency: loaded only to record

        for name, frames in who.items():
            ent = f"{root}/frames/{path_part(name)}"
            for t, img in enumerate(frames[k]):
                rr.set_time("step", sequence=t, recording=log.rec)
                rr.set_time("time", duration=t * dt, recording=log.rec)
                rr.log(ent, rr.Image(img), recording=log.rec)
            log.entities.append(ent)

    return hook
