"""The learned one-step model: a base regressor, its target convention and its inputs.

:class:`DynamicsModel` is what every learner returns; its multi-step predictions go
through the one batched :func:`dadbench.model.rollout.rollout`.
"""

from __future__ import annotations

import numpy as np
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted

from dadbench.arrays import as_inputs, check_input_width
from dadbench.model.rollout import RolloutResult, rollout


def model_input(X: np.ndarray, U: np.ndarray | None) -> np.ndarray:
    """What the base regressor sees: ``X``, or ``[X, U]``.

    Parameters
    ----------
    X : (n, d) array
        States.
    U : (n, n_u) array or None
        Inputs, appended after the state columns; ``None`` for an autonomous model.

    Returns
    -------
    (n, d) or (n, d + n_u) array
    """
    if U is None or U.shape[-1] == 0:
        return X
    return np.concatenate([X, U], axis=-1)



class DynamicsModel:
    """A fitted one-step model: a base regressor plus its target convention.

    ``target="next"`` predicts ``x_{t+1} = f(x_t, u_t)`` (paper eq. 8); ``target="delta"``
    predicts the residual, ``x_{t+1} = x_t + f(x_t, u_t)``. Autonomous models have
    ``n_inputs = 0`` and no ``u``.

    Parameters
    ----------
    regressor : object
        Fitted, with ``predict``, on inputs ``[x, u]`` (n, d + n_u).
    target : {"next", "delta"}
        What the regressor predicts: the next state or the residual.
    bounds : (lo, hi) or None
        Divergence bound box of the states (from the training data).
    n_inputs : int
        Width n_u of the exogenous input the model was fitted with.
    """

    def __init__(self, regressor, *, target: str = "next",
                 bounds: tuple[np.ndarray, np.ndarray] | None = None, n_inputs: int = 0):
        self.regressor = regressor
        self.target = target
        self.bounds = bounds
        self.n_inputs = int(n_inputs)

    def predict(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        """One-step prediction.

        Parameters
        ----------
        X : (n, d) array
            States.
        U : (n, n_u) array or None
            Inputs (``None`` for an autonomous model).

        Returns
        -------
        (n, d) array
            The next states.
        """
        X = np.asarray(X, dtype=np.float64)
        U = check_input_width(U, self.n_inputs, X.shape[:-1])
        return self._next_states(self.regressor.predict, X, U)

    def _next_states(self, predict, X: np.ndarray, U) -> np.ndarray:
        # the regressor's output as next states: the one place predict and its twin share
        Y = np.asarray(predict(model_input(X, U)), dtype=np.float64).reshape(X.shape)
        return X + Y if self.target == "delta" else Y

    def rollout(self, x0: np.ndarray, steps: int, *, inputs=None, out=None) -> RolloutResult:
        """Batched rollout from ``x0``, replaying ``inputs``.

        Parameters
        ----------
        x0 : (N, d) array
            Start states.
        steps : int
            Number of predicted steps.
        inputs : (N, steps, n_u) array or None
            Exogenous inputs replayed along the rollout.
        out : (N, steps + 1, d) array or None
            Preallocated output buffer.

        Returns
        -------
        RolloutResult
        """
        inputs = check_input_width(inputs, self.n_inputs, (np.shape(x0)[0], steps))
        return rollout(self.step_function(x0, inputs), x0, steps, inputs=inputs,
                       bounds=self.bounds, out=out)

    def step_function(self, x0: np.ndarray, inputs: np.ndarray | None = None):
        """The one-step prediction a rollout from ``x0`` calls at every step.

        That is :meth:`predict`, or, where the regressor has ``predict_rows`` (its
        ``predict`` without scikit-learn's input checks: RFF and linear ridge, a bootstrap
        ensemble), a twin of :meth:`predict` that calls it. The twin is used only when
        the checks cannot fail: the regressor is fitted, the start states and inputs are
        finite and of the fitted width; the rollout then only feeds back finite in-bound
        predictions (:func:`~dadbench.model.rollout.in_bounds`). Both give the same
        numbers (``tests/test_ensemble_speed.py``); the twin saves the checks' cost at
        every step, for every member of an ensemble.

        Parameters
        ----------
        x0 : (N, d) array
            Start states.
        inputs : (N, steps, n_u) float64 array or None
            The inputs, as :meth:`rollout` checked them.

        Returns
        -------
        callable
            ``f(X)`` or ``f(X, U)``, as :func:`~dadbench.model.rollout.rollout` takes it.
        """
        rows = getattr(self.regressor, "predict_rows", None)
        if rows is None or type(self).predict is not DynamicsModel.predict:
            return self.predict  # no twin, or a subclass's own predict
        x0 = np.asarray(x0)
        width = (x0.shape[-1] if x0.ndim == 2 else -1) + self.n_inputs
        try:
            check_is_fitted(self.regressor)
            fitted = getattr(self.regressor, "n_features_in_", None) == width
        except (NotFittedError, TypeError, AttributeError):
            fitted = False
        if not fitted or not np.all(np.isfinite(x0)) or \
                (inputs is not None and not np.all(np.isfinite(inputs))):
            return self.predict
        def step(X, U=None):
            return self._next_states(rows, X, U)
        return step

    def simulate(self, trajs: np.ndarray, inputs: np.ndarray | None = None) -> RolloutResult:
        """Roll out from each trajectory's first state over its length.

        Parameters
        ----------
        trajs : (K, T, d) array
            Trajectories; only ``trajs[:, 0]`` and the length are used.
        inputs : (K, T-1, n_u) array or None
            The recorded inputs, for a controlled model.

        Returns
        -------
        RolloutResult
        """
        return self.rollout(trajs[:, 0], trajs.shape[1] - 1, inputs=inputs)


def make_targets(X: np.ndarray, Xnext: np.ndarray, target: str) -> np.ndarray:
    """Regression targets of the pairs (X, Xnext).

    Parameters
    ----------
    X : (n, d) or (n, d + n_u) array
        States, possibly carrying inputs after their d state columns (``[x, u]``), which
        a residual target ignores.
    Xnext : (n, d) array
        Next states.
    target : {"next", "delta"}
        ``Xnext`` itself, or the residual ``Xnext - x``.

    Returns
    -------
    (n, d) array
    """
    if target == "next":
        return Xnext
    if target == "delta":
        return Xnext - X[:, : Xnext.shape[1]]
    raise ValueError(f"target must be 'next' or 'delta', got {target!r}")


def one_step_pairs(trajs: np.ndarray, inputs: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """All one-step pairs of trajectories.

    Parameters
    ----------
    trajs : (K, T, d) array
        Trajectories.
    inputs : (K, T-1, n_u) array or None
        Their inputs, or ``None`` for an autonomous task.

    Returns
    -------
    X : (K*(T-1), d + n_u) array
        Regressor inputs ``[x_t, u_t]``.
    Y : (K*(T-1), d) array
        Next states ``x_{t+1}``.
    """
    d = trajs.shape[-1]
    X = trajs[:, :-1].reshape(-1, d)
    Y = trajs[:, 1:].reshape(-1, d)
    U = as_inputs(inputs)
    if U is not None:
        X = model_input(X, U.reshape(-1, U.shape[-1]))
    return X, Y
