"""The record's probabilistic score of a bootstrap ensemble's rollouts.

:class:`UncertaintyScorer` applies to runs whose base is ``ensemble``: it rolls every
member out on its own over the clean test trajectories (replaying the test inputs of a
controlled task) and scores the true states under the members' spread: the Gaussian NLL
and the ensemble CRPS, per horizon step and averaged
(:func:`dadbench.model.uncertainty.probabilistic_scores`). The single-step baseline is
scored the same way when it is an ensemble too (DaD's iterate 0 is).
"""

from __future__ import annotations

from dadbench.model.ensemble import BootstrapEnsemble
from dadbench.model.uncertainty import ensemble_of, member_rollouts, probabilistic_scores


class UncertaintyScorer:
    """Probabilistic scores (NLL, CRPS) of an ensemble's member rollouts on the test split."""

    name = "uncertainty"

    def applies(self, task, dataset, *, options: dict) -> bool:
        """Whether the run's base, or the fitted model's regressor, is a bootstrap ensemble.

        Parameters
        ----------
        task : Task
            The task.
        dataset : Dataset
            The run's dataset.
        options : dict
            The run's options: ``base`` (a name or an estimator), and ``learner`` or ``est``
            (the fitted model) when given.

        Returns
        -------
        bool
        """
        base = options.get("base")
        if base == "ensemble" or isinstance(base, BootstrapEnsemble):
            return True
        est = options.get("est", options.get("learner"))
        return est is not None and not isinstance(est, str) and ensemble_of(est) is not None

    def _score_model(self, model, truth, inputs) -> dict:
        states, diverged = member_rollouts(model, truth, inputs)
        out = probabilistic_scores(states, truth)
        out["member_diverged_fraction"] = float((diverged >= 0).mean())
        return out

    def score(self, est, baseline, dataset, task, *, seed: int, progress=None) -> dict:
        """``{"uncertainty": scores}`` on ``dataset``'s clean test states.

        The scores of ``est`` and, when it is an ensemble too, of ``baseline``
        (``scores["baseline"]``). Deterministic: ``seed`` is not used (the members are fitted
        already).

        Parameters
        ----------
        est : Learner or DynamicsModel
            The fitted model, over a bootstrap ensemble.
        baseline : Learner
            Its single-step baseline, fitted on the same data.
        dataset : Dataset
            The run's dataset.
        task : Task
            The task.
        seed : int
            Not used.
        progress : optional
            A progress reporter (:mod:`dadbench.progress`).

        Returns
        -------
        dict

        Raises
        ------
        ValueError
            ``est`` is not a model over a bootstrap ensemble.
        """
        if ensemble_of(est) is None:
            raise ValueError("the uncertainty score needs a model over a bootstrap ensemble "
                             "(--base ensemble)")
        truth = dataset.part("test", clean=True)
        inputs = dataset.part_inputs("test")
        if progress is not None:
            progress.message("uncertainty: rolling out every ensemble member")
        out = {"score": "gaussian nll (members' mean and std, ddof=1) and ensemble crps, "
                        "per channel in test-state stds",
               **self._score_model(est, truth, inputs)}
        if baseline is not None and ensemble_of(baseline) is not None:
            out["baseline"] = self._score_model(baseline, truth, inputs)
        return {self.name: out}
