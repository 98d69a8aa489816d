"""From fitted models to a recording: roll them out on chosen test trajectories."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from dadbench.errors import DadbenchError
from dadbench.viz.hooks import IterationRecorder
from dadbench.viz.layout import dedupe
from dadbench.viz.recording import RecordingInfo, write_recording
from dadbench.viz.video_frames import frame_logger

#: Test trajectories recorded when none are chosen.
DEFAULT_TRAJECTORIES = 3


def pick_trajectories(n_test: int, chosen: Sequence[int] | None) -> list[int]:
    """Validate indices into the test split (default: the first few).

    Parameters
    ----------
    n_test : int
        The test split's size.
    chosen : sequence of int or None
        Indices, or ``None`` / empty for the first :data:`DEFAULT_TRAJECTORIES`.

    Returns
    -------
    list of int
        The distinct indices, in the order given.

    Raises
    ------
    DadbenchError
        An index outside the test split.
    """
    if not chosen:
        return list(range(min(DEFAULT_TRAJECTORIES, n_test)))
    out = []
    for i in chosen:
        i = int(i)
        if not 0 <= i < n_test:
            raise DadbenchError(f"trajectory {i} is not in the test split, which has {n_test} "
                                f"trajectories: choose indices 0..{n_test - 1}")
        if i not in out:
            out.append(i)
    return out


@dataclass
class Fitted:
    """A fitted model to record.

    Attributes
    ----------
    label : the learner's name in the recording
    model : anything with ``simulate(trajs, inputs)``
    iterations : the iterates collected during its fit, optional
    best : the returned iteration, optional
    history : the learner's ``history_``, optional
    """

    label: str
    model: object
    iterations: IterationRecorder | None = None
    best: int | None = None
    history: list = field(default_factory=list)


def record_models(path, task, dataset, fitted: Sequence[Fitted], *,
                  trajectories: Sequence[int] | None = None, spawn: bool = False,
                  recording_name: str | None = None) -> RecordingInfo:
    """Roll fitted models out on chosen test trajectories (clean states) and record them.

    Parameters
    ----------
    path : str or Path
        The ``.rrd`` file.
    task : Task
        The task.
    dataset : Dataset
        The dataset the models were fitted on (its test split is recorded).
    fitted : sequence of Fitted
        The models.
    trajectories : sequence of int or None
        Indices into the test split (see :func:`pick_trajectories`).
    spawn : bool
        As in :func:`~dadbench.viz.recording.write_recording`.
    recording_name : str or None
        As in :func:`~dadbench.viz.recording.write_recording`.

    Returns
    -------
    RecordingInfo
    """
    test = dataset.part("test", clean=True)
    ids = pick_trajectories(len(test), trajectories)
    truth = test[ids]
    U = dataset.part_inputs("test")
    U = None if U is None else U[ids]
    preds, dad = {}, {}
    labels = dedupe([f.label for f in fitted], "-")
    for lab, f in zip(labels, fitted, strict=True):
        preds[lab] = f.model.simulate(truth, U).states
        if f.iterations is not None and len(f.iterations.models) > 1:
            dad[lab] = f.iterations.rollouts(truth, inputs=U, best=f.best, history=f.history)
    dt = float(dataset.meta.get("dt", task.spec.simulation.dt))
    frames = (frame_logger(dataset, ids, preds, dt) if "video_basis" in dataset.extra
              else None)  # a video task: predicted frames beside the true ones
    return write_recording(path, task, truth, preds, trajectory_ids=ids, dad=dad, dt=dt,
                           spawn=spawn, recording_name=recording_name, inputs=U,
                           per_trajectory=frames)


def fitted_from_run(learner_label: str, est, baseline, recorder: IterationRecorder | None,
                    *, include_baseline: bool = True) -> list[Fitted]:
    """What ``run --rerun`` records: the learner, and the single-step baseline if distinct.

    Parameters
    ----------
    learner_label : str
        The learner's label.
    est : Learner
        The fitted learner.
    baseline : DynamicsModel
        The run's single-step baseline model.
    recorder : IterationRecorder or None
        The iterates collected during the fit.
    include_baseline : bool
        Record the baseline too (when it is not the learner's own model).

    Returns
    -------
    list of Fitted
        The baseline first.
    """
    out = [Fitted(learner_label, est, recorder, getattr(est, "best_iteration_", None),
                  list(getattr(est, "history_", [])))]
    if include_baseline and baseline is not getattr(est, "model_", None):
        out.insert(0, Fitted("single-step", baseline))
    return out
