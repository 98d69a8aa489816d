"""Hooks that keep what a recording needs while a learner is fitted."""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np


@dataclass
class DadIterations:
    """Per-iteration predictions of one iterative learner on the recorded trajectories.

    Attributes
    ----------
    iterations : (I,) int array
        Iteration numbers (0 = single-step).
    states : (I, N, T, d) array
        Each iterate's rollout of the N recorded trajectories.
    best : int or None
        The returned iteration.
    history : list
        The learner's ``history_`` (train / val error per iteration), optional.
    """

    iterations: np.ndarray
    states: np.ndarray
    best: int | None = None
    history: list = field(default_factory=list)


class IterationRecorder:
    """Collects a learner's iterates during ``fit`` (pass as ``on_iteration=``).

    DaD calls ``recorder(iteration, model)`` after each iteration; the model may be
    updated in place afterwards, so a deep copy is kept. Call :meth:`rollouts` afterwards.

    Attributes
    ----------
    models : list of (iteration, model copy)
    """

    def __init__(self):
        self.models: list[tuple[int, object]] = []

    def __call__(self, iteration: int, model) -> None:
        """Keep a deep copy of iterate ``iteration``'s ``model``.

        Parameters
        ----------
        iteration : int
            The iteration.
        model : DynamicsModel
            Its model (may be updated in place later).
        """
        self.models.append((int(iteration), copy.deepcopy(model)))

    def rollouts(self, truth: np.ndarray, *, inputs: np.ndarray | None = None,
                 best: int | None = None, history=None) -> DadIterations | None:
        """Roll every kept iterate out on trajectories from their true starts.

        Parameters
        ----------
        truth : (N, T, d) array
            Trajectories.
        inputs : (N, T-1, n_u) array or None
            Inputs replayed along the rollouts (a controlled task).
        best : int or None
            The returned iteration.
        history : list or None
            The learner's ``history_``.

        Returns
        -------
        DadIterations or None
            ``None`` if no iterate was kept.
        """
        if not self.models:
            return None
        states = np.stack([m.simulate(truth, inputs).states for _, m in self.models])
        return DadIterations(iterations=np.array([i for i, _ in self.models]), states=states,
                             best=best, history=list(history or []))


class FitCollector:
    """An ``on_fitted=`` hook for :func:`dadbench.results.running.runner.run_experiment`.

    Attributes
    ----------
    got : dict
        The run's task, dataset, fitted learner and baseline, as passed to the hook.
    """

    def __init__(self):
        self.got: dict = {}

    def __call__(self, **kw) -> None:
        """Keep the keyword arguments the hook is called with.

        Parameters
        ----------
        **kw
            The run's task, dataset, fitted learner and baseline.
        """
        self.got.update(kw)
