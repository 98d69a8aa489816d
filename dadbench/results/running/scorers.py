"""The extra scores of a run, beside its test error: one small object each.

A :class:`Scorer` has a ``name`` (the record key it fills), says whether it ``applies`` to
a run (the task, its dataset and the run's options, e.g. ``{"control": True}``), and
scores the fitted learner and its single-step baseline, returning the record entries
it fills. :data:`SCORERS` holds the built-in ones, in the order they run:

* ``shift``: both models on the shifted test split of a task with a ``[shift]``
  (``metrics.shift`` and ``metrics.baseline.shift``);
* ``control``: the learned model as a controller in the true system, when the run asks
  for it (:func:`dadbench.control.evaluate_control`; the record's ``control``);
* ``video``: the pixel error of the reconstructed frames of a video task (``video``);
* ``uncertainty``: the NLL and CRPS of the true test states under a bootstrap ensemble's
  member rollouts, for a run over ``--base ensemble`` (``uncertainty``).

:func:`dadbench.results.running.runner.run_experiment` runs every registered scorer that
applies, or the list it is given.
"""

from __future__ import annotations

import time
from typing import Any, Protocol, runtime_checkable

from dadbench.control import evaluate_control
from dadbench.data.video import video_scores
from dadbench.model.metrics import evaluate
from dadbench.registry import Registry
from dadbench.results.running.uncertainty import UncertaintyScorer

__all__ = ["SCORERS", "ControlScorer", "Scorer", "ShiftScorer", "UncertaintyScorer",
           "VideoScorer",
           "channel_names"]


@runtime_checkable
class Scorer(Protocol):
    """An extra score of a run."""

    name: str   # the record key it fills ("shift", "control", "video", ...)

    def applies(self, task, dataset, *, options: dict) -> bool:
        """Whether this run gets the score.

        Parameters
        ----------
        task : Task
            The task.
        dataset : Dataset
            The run's dataset.
        options : dict
            The run's flags (``{"control": True}``, its ``base``, ...).

        Returns
        -------
        bool
        """
        ...

    def score(self, est, baseline, dataset, task, *, seed: int, progress=None) -> dict:
        """The record entries of the score of the fitted ``est`` (and ``baseline``).

        Parameters
        ----------
        est : Learner
            The fitted learner.
        baseline : Learner
            Its single-step baseline, fitted on the same data.
        dataset : Dataset
            The run's dataset.
        task : Task
            The task.
        seed : int
            The run's seed.
        progress : optional
            A progress reporter (:mod:`dadbench.progress`).

        Returns
        -------
        dict
            The record entries it fills.
        """
        ...


def channel_names(task, dataset) -> list[str]:
    """The state channels of ``dataset``.

    The data's own, where ``[pca] variance`` chose the dimension.

    Parameters
    ----------
    task : Task
        The task.
    dataset : Dataset
        The run's dataset.

    Returns
    -------
    list of str
    """
    return (dataset.meta.get("channels") or task.channels_of(dataset.states.shape[2])
            or task.channel_names)


class ShiftScorer:
    """Both models on the shifted test split (``[shift]``), scored on its clean states."""

    name = "shift"

    def applies(self, task, dataset, *, options: dict) -> bool:
        """Whether the dataset has a shifted test split (:meth:`Scorer.applies`)."""
        return "shift" in dataset.splits

    def score(self, est, baseline, dataset, task, *, seed: int, progress=None) -> dict:
        """``shift`` and ``baseline_shift``: both models' scores there (:meth:`Scorer.score`)."""
        names = channel_names(task, dataset)
        clean, inputs = dataset.part("shift", clean=True), dataset.part_inputs("shift")
        return {"shift": evaluate(est, clean, inputs=inputs, channel_names=names),
                "baseline_shift": evaluate(baseline, clean, inputs=inputs,
                                           channel_names=names)}


class ControlScorer:
    """The learned model as a controller in the true system (``options["control"]``)."""

    name = "control"

    def applies(self, task, dataset, *, options: dict) -> bool:
        """Whether the run asks for it, ``options["control"]`` (:meth:`Scorer.applies`)."""
        return bool(options.get("control"))

    def score(self, est, baseline, dataset, task, *, seed: int, progress=None) -> dict:
        """``control``: :func:`dadbench.control.evaluate_control` (:meth:`Scorer.score`)."""
        t0 = time.perf_counter()
        out: dict[str, Any] = evaluate_control(task, est, seed=seed, progress=progress)
        out["seconds"] = time.perf_counter() - t0
        return {"control": out}


class VideoScorer:
    """The pixel RMSE of a video task's reconstructed frames."""

    name = "video"

    def applies(self, task, dataset, *, options: dict) -> bool:
        """Whether the dataset carries a video basis (:meth:`Scorer.applies`)."""
        return "video_basis" in dataset.extra

    def score(self, est, baseline, dataset, task, *, seed: int, progress=None) -> dict:
        """``video``: the pixel RMSE of both models' frames (:meth:`Scorer.score`)."""
        return {"video": video_scores(dataset, est, baseline)}


#: The built-in scorers, in the order a run applies them.
SCORERS: Registry[Scorer] = Registry("scorer")
SCORERS.register("shift", ShiftScorer(),
                 description="both models on the shifted test split ([shift])")
SCORERS.register("control", ControlScorer(),
                 description="the learned model as a controller in the true system")
SCORERS.register("video", VideoScorer(),
                 description="pixel RMSE of a video task's reconstructed frames")
SCORERS.register("uncertainty", UncertaintyScorer(),
                 description="NLL and CRPS of the true states under an ensemble's members")
