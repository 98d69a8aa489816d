"""The single-step baseline: minimize the one-step loss (paper eq. 2 / eq. 4)."""

from __future__ import annotations

import time

from dadbench.learners.base import Learner, register


@register
class SingleStep(Learner):
    """Fit ``x_{t+1} = f(x_t, u_t)`` on all consecutive pairs; no multi-step correction.

    Parameters
    ----------
    base : str or estimator
        Base regressor: ``"rff"`` (default), ``"linear"``, ``"module:Class"`` or an object.
    base_params : dict, optional
        Constructor arguments of the base regressor.
    target : {"next", "delta"}
        Predict the next state (eq. 8) or the residual ``x_{t+1} - x_t``.
    tune : {"one-step-cv", "multi-step-val", "none"}
        How RFF's sigma and lambda are chosen (see :mod:`dadbench.model.tuning`).
    random_state : int
        Seed of the base regressor and of the tuning folds.

    Attributes
    ----------
    model_ : DynamicsModel
    history_ : [dict], one record: train / val multi-step error in %, seconds
    tuning_ : dict or None, the sigma / lambda search
    base_params_ : dict, the base regressor's parameters after tuning
    """

    name = "single-step"
    description = "fit the one-step loss only (the paper's baseline)"

    def __init__(self, *, base="rff", base_params=None, target="next", tune="one-step-cv",
                 random_state=0):
        self.base = base
        self.base_params = base_params
        self.target = target
        self.tune = tune
        self.random_state = random_state

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None):
        """Fit the single-step model on every one-step pair of ``train``.

        Parameters
        ----------
        train : (K, T, d) array
            Training trajectories.
        val : (K_val, T, d) array or None
            Validation trajectories (the model choice; scored into ``history_``).
        train_inputs : (K, T-1, n_u) array or None
            A controlled task's recorded inputs of ``train`` (``None``: autonomous).
        val_inputs : (K_val, T-1, n_u) array or None
            The recorded inputs of ``val``.
        progress : callable or None
            Progress callback.

        Returns
        -------
        SingleStep
            self.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs)
        t0 = time.perf_counter()
        reg, _, _ = self._fit_single_step(train, val, U_tr, U_va)
        self.model_ = self._wrap(reg)
        rec = {"iteration": 0, "fit_seconds": time.perf_counter() - t0,
               "train_nrmse_pct": self._score(self.model_, train, U_tr)}
        if val is not None:
            rec["val_nrmse_pct"] = self._score(self.model_, val, U_va)
        self.history_ = [rec]
        return self
