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
        """True when the run's base is a bootstrap ensemble (``options["base"]``, a name
        or an estimator) or the fitted model's regressor is one (``options["learner"]``
        or ``options["est"]``, when given)."""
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
        """``{"uncertainty": scores}``: the scores of ``est`` (a fitted learner or model)
        and, when it is an ensemble too, of ``baseline`` (``scores["baseline"]``), on
        ``dataset``'s clean test states. Deterministic: ``seed`` is
        not used (the members are fitted already)."""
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
