"""The learner contract (scikit-learn conventions) and what all learners share.

A learner:

* takes keyword-only arguments in ``__init__`` and only stores them;
* ``fit(train, val, *, train_inputs=None, val_inputs=None)`` on trajectory arrays
  (K, T, d), with the exogenous inputs (K, T-1, n_u) of a controlled task (``None`` for
  an autonomous one), returns ``self``;
* ends fitted attributes in ``_``: ``model_`` (a :class:`~dadbench.model.rollout.DynamicsModel`),
  ``history_`` (per-iteration records), ``tuning_`` (the hyperparameter search);
* supports ``get_params`` / ``set_params`` / ``sklearn.base.clone``.

Rollouts go through the one shared batched :func:`dadbench.model.rollout.rollout`; no learner
writes its own prediction loop.

Every built-in learner has a ``tune`` parameter, the criterion that picks the RFF base's
sigma and lambda (:mod:`dadbench.model.tuning`): ``"one-step-cv"`` (the paper's, the default),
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

from dadbench.arrays import as_inputs
from dadbench.errors import DadbenchError
from dadbench.model.regressors import make_regressor
from dadbench.model.rollout import (
    DynamicsModel,
    data_bounds,
    make_targets,
    one_step_pairs,
)
from dadbench.model.tuning import TUNE_CRITERIA, tune_rff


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


def check_inputs(inputs, trajs: np.ndarray | None, name: str) -> np.ndarray | None:
    """Validate a split's exogenous inputs against its trajectories (K, T, d).

    Returns ``None`` for an autonomous split (no inputs, or width 0), else the float64
    array (K, T-1, n_u).
    """
    if inputs is None or trajs is None:
        return None
    u = np.asarray(inputs, dtype=np.float64)
    K, T = trajs.shape[:2]
    if u.ndim != 3 or u.shape[:2] != (K, T - 1):
        raise DadbenchError(f"{name} must have shape (K, T-1, n_u) = ({K}, {T - 1}, n_u) "
                            f"to match its trajectories, got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise DadbenchError(f"{name} contains NaN or inf: remove those trajectories")
    return as_inputs(u)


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

    def _tuned_base_params(self, train, val, bounds, U_train=None, U_val=None) -> dict:
        """Base parameters after tuning (RFF only; other bases are used as given)."""
        base, params = self._base_spec()
        self.tuning_ = None
        if base == "rff" and self.tune != "none" and not {"sigma", "alpha"} <= params.keys():
            t0 = time.perf_counter()
            best, table = tune_rff(train, target=self.target, criterion=self.tune, val=val,
                                   fixed=params, random_state=self.random_state, bounds=bounds,
                                   train_inputs=U_train, val_inputs=U_val)
            self.tuning_ = {"criterion": self.tune, "best": best, "table": table,
                            "seconds": time.perf_counter() - t0}
            params.update(best)
        return params

    def _new_regressor(self, params: dict):
        return make_regressor(self.base, params, random_state=self.random_state)

    def _check_data(self, train, val, train_inputs, val_inputs, *, need_val=False):
        """Validate the splits and their inputs; returns (train, val, U_train, U_val)."""
        train = check_trajectories(train, "train")
        if val is None and need_val:
            raise DadbenchError(f"{self.name} selects its model on validation trajectories: "
                                "pass val")
        val = None if val is None else check_trajectories(val, "val")
        U_tr = check_inputs(train_inputs, train, "train_inputs")
        U_va = check_inputs(val_inputs, val, "val_inputs")
        width = [0 if u is None else u.shape[-1] for u in (U_tr, U_va)]
        if val is not None and width[0] != width[1]:
            raise DadbenchError("train_inputs and val_inputs must both be given, with the "
                                "same width n_u, or both be None (an autonomous task)")
        return train, val, U_tr, U_va

    def _fit_single_step(self, train, val, U_train=None, U_val=None):
        """Fit the single-step model M0 on all (x_t, u_t) -> x_{t+1} pairs of ``train``.

        Returns the regressor and the pair arrays (X = [x, u], Y-target) it was fit on.
        """
        self._check_common()
        self.n_inputs_ = 0 if U_train is None else int(U_train.shape[-1])
        self.bounds_ = data_bounds(train)
        params = self._tuned_base_params(train, val, self.bounds_, U_train, U_val)
        self.base_params_ = params
        X, Xn = one_step_pairs(train, U_train)
        Y = make_targets(X, Xn, self.target)
        reg = self._new_regressor(params)
        reg.fit(X, Y)
        return reg, X, Y

    def _wrap(self, reg) -> DynamicsModel:
        return DynamicsModel(reg, target=self.target, bounds=self.bounds_,
                             n_inputs=self.n_inputs_)

    # -- prediction: everything goes through the shared rollout ----------------------
    @property
    def n_inputs(self) -> int:
        """Width n_u of the exogenous input (0: autonomous)."""
        return self.model_.n_inputs

    @property
    def bounds(self):
        """The fitted model's divergence bound box (lo, hi) of the states."""
        return self.model_.bounds

    def predict(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        """One-step prediction: X (n, d), U (n, n_u) or None -> (n, d)."""
        return self.model_.predict(X, U)

    def rollout(self, x0: np.ndarray, steps: int, **kw):
        return self.model_.rollout(x0, steps, **kw)

    def simulate(self, trajs: np.ndarray, inputs: np.ndarray | None = None):
        return self.model_.simulate(trajs, inputs)

    def __sklearn_is_fitted__(self):
        return hasattr(self, "model_")
