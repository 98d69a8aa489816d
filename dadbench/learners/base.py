"""The learner contract (scikit-learn conventions) and what all learners share.

A learner:

* takes keyword-only arguments in ``__init__`` and only stores them;
* ``fit(train, val)`` on trajectory arrays (K, T, d) returns ``self``;
* ends fitted attributes in ``_``: ``model_`` (a :class:`~dadbench.rollout.DynamicsModel`),
  ``history_`` (per-iteration records), ``tuning_`` (the hyperparameter search);
* supports ``get_params`` / ``set_params`` / ``sklearn.base.clone``.

Rollouts go through the one shared batched :func:`dadbench.rollout.rollout`; no learner
writes its own prediction loop.

Every built-in learner has a ``tune`` parameter, the criterion that picks the RFF base's
sigma and lambda (:mod:`dadbench.tuning`): ``"one-step-cv"`` (the paper's, the default),
``"multi-step-val"`` (the stronger single-step baseline) or ``"none"``. Tuning applies to
the ``rff`` base when ``base_params`` does not fix both ``sigma`` and ``alpha``; other
bases are used with the parameters given (``tuning_`` is then ``None``). The iterative
learners tune their iterate 0 (the single-step model) and keep those values.
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator

from dadbench.errors import DadbenchError
from dadbench.regressors import make_regressor
from dadbench.rollout import DynamicsModel, data_bounds, make_targets, one_step_pairs
from dadbench.tuning import TUNE_CRITERIA, tune_rff


def check_trajectories(trajs, name: str, *, min_steps: int = 3) -> np.ndarray:
    a = np.asarray(trajs, dtype=np.float64)
    if a.ndim != 3:
        raise DadbenchError(f"{name} must have shape (K, T, d), got {a.shape}")
    if a.shape[1] < min_steps:
        raise DadbenchError(f"{name} needs at least {min_steps} steps per trajectory, got "
                            f"{a.shape[1]}")
    if not np.all(np.isfinite(a)):
        raise DadbenchError(f"{name} contains NaN or inf: remove those trajectories")
    return a


class Learner(BaseEstimator):
    """Base class of all learners. Subclasses implement :meth:`fit`."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""

    # -- shared pieces ------------------------------------------------------------
    def _check_common(self):
        if getattr(self, "target", "next") not in ("next", "delta"):
            raise DadbenchError(f"target must be 'next' or 'delta', got {self.target!r}")
        if getattr(self, "tune", "none") not in TUNE_CRITERIA:
            raise DadbenchError(
                f"tune must be one of {', '.join(TUNE_CRITERIA)}, got {self.tune!r}")

    def _base_spec(self) -> tuple[Any, dict]:
        return self.base, dict(self.base_params or {})

    def _tuned_base_params(self, train, val, bounds) -> dict:
        """Base parameters after tuning (RFF only; other bases are used as given)."""
        base, params = self._base_spec()
        self.tuning_ = None
        if base == "rff" and self.tune != "none" and not {"sigma", "alpha"} <= params.keys():
            t0 = time.perf_counter()
            best, table = tune_rff(train, target=self.target, criterion=self.tune, val=val,
                                   fixed=params, random_state=self.random_state, bounds=bounds)
            self.tuning_ = {"criterion": self.tune, "best": best, "table": table,
                            "seconds": time.perf_counter() - t0}
            params.update(best)
        return params

    def _new_regressor(self, params: dict):
        return make_regressor(self.base, params, random_state=self.random_state)

    def _fit_single_step(self, train, val):
        """Fit the single-step model M0 on all (x_t, x_{t+1}) pairs of ``train``.

        Returns the regressor and the pair arrays (X, Y-target) it was fit on.
        """
        self._check_common()
        self.bounds_ = data_bounds(train)
        params = self._tuned_base_params(train, val, self.bounds_)
        self.base_params_ = params
        X, Xn = one_step_pairs(train)
        Y = make_targets(X, Xn, self.target)
        reg = self._new_regressor(params)
        reg.fit(X, Y)
        return reg, X, Y

    def _wrap(self, reg) -> DynamicsModel:
        return DynamicsModel(reg, target=self.target, bounds=self.bounds_)

    # -- prediction: everything goes through the shared rollout ----------------------
    def predict(self, X: np.ndarray) -> np.ndarray:
        """One-step prediction (n, d) -> (n, d)."""
        return self.model_.predict(X)

    def rollout(self, x0: np.ndarray, steps: int, **kw):
        return self.model_.rollout(x0, steps, **kw)

    def simulate(self, trajs: np.ndarray):
        return self.model_.simulate(trajs)

    def __sklearn_is_fitted__(self):
        return hasattr(self, "model_")
