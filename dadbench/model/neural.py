"""A neural base regressor: scikit-learn's ``MLPRegressor`` behind ``--base mlp``.

:class:`MLPBase` standardizes inputs and targets (with the statistics of its first
``fit``, kept fixed afterwards, so that later training continues in the same units) and
trains a small multi-output MLP with Adam.

DaD over it has two modes, chosen by the base parameter ``update``:

``"online"`` (the default)
    ``incremental = True``: every DaD iteration continues training the same network with
    ``partial_fit`` on that iteration's new pairs only (``online_epochs`` passes), the
    online no-regret learner of the paper's analysis (gradient steps on each new loss).
    No aggregate is kept; memory does not grow with the iterations.
``"refit"``
    ``incremental = False``: DaD refits a fresh network from scratch on the aggregate of
    all pairs so far (capped by DaD's ``max_aggregate``), like any other regressor.

Both are the same single-step model at iterate 0, so ``--base mlp`` single-step is the
baseline of both; ``--base-param update=refit`` makes the refit runs a distinct
leaderboard row. The defaults were chosen on a small grid: hidden sizes (32, 32), (64, 64),
(128, 128) x Adam step 1e-3, 3e-3, scored by the single-step model's validation
multi-step error on pendulum-v0, cartpole-v0 and helicopter-v0 (seed 0); (64, 64) at 1e-3
has the lowest mean over the three tasks. ``benchmarks/mlp_grid.py`` measures it and
DaD online against refit; ``docs/mlp.md`` holds the tables.
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor
from sklearn.utils.validation import check_is_fitted, validate_data

from dadbench.errors import InvalidParameterError
from dadbench.model.regressors import REGRESSORS

UPDATES = ("online", "refit")


class MLPBase(RegressorMixin, BaseEstimator):
    """A standardized multi-output MLP (``sklearn.neural_network.MLPRegressor``, Adam).

    Parameters
    ----------
    hidden_layer_sizes : tuple of int
        Units per hidden layer (ReLU).
    alpha : float
        L2 penalty.
    learning_rate_init : float
        Adam's step size.
    batch_size : int
        Rows per minibatch.
    max_iter : int
        Most epochs of a ``fit`` (it stops earlier once the training loss has not
        improved by 1e-4 for ``n_iter_no_change`` epochs).
    n_iter_no_change : int
        Patience of that stopping rule.
    update : {"online", "refit"}
        How DaD trains it after iterate 0: ``partial_fit`` on each iteration's new pairs
        (``incremental = True``), or a refit from scratch on the aggregate.
    online_epochs : int
        Passes of ``partial_fit`` over the new rows.
    random_state : int
        Seed of the initial weights and of the minibatches.

    Attributes
    ----------
    net_ : the fitted ``MLPRegressor`` (in standardized units)
    x_mean_, x_scale_ : (n_features_in_,)   input standardization
    y_mean_, y_scale_ : (d_out,)            target standardization
    n_samples_ : int   rows trained on (``fit`` plus every ``partial_fit``)
    n_iter_ : int      epochs trained (``fit``'s plus ``online_epochs`` per ``partial_fit``)
    n_features_in_ : int
    """

    def __init__(self, *, hidden_layer_sizes=(64, 64), alpha: float = 1e-4,
                 learning_rate_init: float = 1e-3, batch_size: int = 256,
                 max_iter: int = 200, n_iter_no_change: int = 10, update: str = "online",
                 online_epochs: int = 1, random_state: int = 0):
        self.hidden_layer_sizes = hidden_layer_sizes
        self.alpha = alpha
        self.learning_rate_init = learning_rate_init
        self.batch_size = batch_size
        self.max_iter = max_iter
        self.n_iter_no_change = n_iter_no_change
        self.update = update
        self.online_epochs = online_epochs
        self.random_state = random_state

    @property
    def incremental(self) -> bool:
        """Whether DaD continues training with :meth:`partial_fit` (``update="online"``)."""
        return self.update == "online"

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.non_deterministic = False
        return tags

    def _check_params(self) -> None:
        if self.update not in UPDATES:
            raise InvalidParameterError(f"update must be 'online' or 'refit', got "
                                        f"{self.update!r}")
        if int(self.online_epochs) < 1:
            raise InvalidParameterError(f"online_epochs must be a positive integer, got "
                                        f"{self.online_epochs!r}")

    def _net(self) -> MLPRegressor:
        sizes = self.hidden_layer_sizes
        sizes = (int(sizes),) if isinstance(sizes, int | np.integer) else tuple(sizes)
        return MLPRegressor(hidden_layer_sizes=sizes, alpha=float(self.alpha),
                            learning_rate_init=float(self.learning_rate_init),
                            batch_size=int(self.batch_size), max_iter=int(self.max_iter),
                            n_iter_no_change=int(self.n_iter_no_change),
                            random_state=int(self.random_state))

    def _scaled(self, X, Y=None):
        Xs = (np.asarray(X, dtype=np.float64) - self.x_mean_) / self.x_scale_
        if Y is None:
            return Xs
        return Xs, (np.asarray(Y, dtype=np.float64).reshape(len(Xs), -1) - self.y_mean_) \
            / self.y_scale_

    def fit(self, X, Y):
        """Fit a fresh network.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n,) or (n, d_out) array
            Targets.

        Returns
        -------
        MLPBase
            self.
        """
        self._check_params()
        X, Y = validate_data(self, X, Y, reset=True, multi_output=True, y_numeric=True,
                             dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        self._single_output_ = Y.ndim == 1
        Y2 = Y.reshape(len(X), -1)
        self.x_mean_, self.x_scale_ = _moments(X)
        self.y_mean_, self.y_scale_ = _moments(Y2)
        Xs, Ys = self._scaled(X, Y2)
        self.net_ = self._net()
        self.net_.set_params(batch_size=min(int(self.batch_size), len(X)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.net_.fit(Xs, Ys if Ys.shape[1] > 1 else Ys[:, 0])
        self.n_iter_ = int(self.net_.n_iter_)
        self.n_samples_ = int(len(X))
        self._loss_sum = float(len(X)) * self._mse(X, Y2)
        return self

    def partial_fit(self, X, Y):
        """Continue training on rows (X, Y) only (``online_epochs`` passes).

        The first call on an unfitted model is :meth:`fit`.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n,) or (n, d_out) array
            Targets.

        Returns
        -------
        MLPBase
            self.
        """
        if not hasattr(self, "net_"):
            return self.fit(X, Y)
        if not len(X):
            return self
        X, Y = validate_data(self, X, Y, reset=False, multi_output=True, y_numeric=True,
                             dtype=np.float64)
        Y2 = np.asarray(Y, dtype=np.float64).reshape(len(X), -1)
        Xs, Ys = self._scaled(X, Y2)
        target = Ys if Ys.shape[1] > 1 else Ys[:, 0]
        self.net_.set_params(batch_size=min(int(self.batch_size), len(X)))
        for _ in range(int(self.online_epochs)):
            self.net_.partial_fit(Xs, target)
        self.n_iter_ += int(self.online_epochs)
        self.n_samples_ += int(len(X))
        self._loss_sum += float(len(X)) * self._mse(X, Y2)
        return self

    def _mse(self, X, Y2) -> float:
        P = np.asarray(self.predict(X), dtype=np.float64).reshape(Y2.shape)
        return float(np.mean(np.sum((P - Y2) ** 2, axis=1)))

    def training_loss(self) -> float:
        """Mean ``||f(x) - y||^2`` over every row trained on.

        Each batch is scored right after its own update (the online learner's average loss;
        no pass over old rows, which an online learner does not keep).
        """
        check_is_fitted(self, "net_")
        return self._loss_sum / max(self.n_samples_, 1)

    def predict(self, X):
        """Predictions for inputs X.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.

        Returns
        -------
        (n,) or (n, d_out) array
        """
        check_is_fitted(self, "net_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        P = np.asarray(self.net_.predict(self._scaled(X)), dtype=np.float64)
        P = P.reshape(len(X), -1) * self.y_scale_ + self.y_mean_
        return P[:, 0] if self._single_output_ else P


def _moments(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column means and scales (a constant column keeps scale 1)."""
    std = A.std(axis=0)
    return A.mean(axis=0), np.where(std > 1e-12, std, 1.0)


REGRESSORS.register("mlp", MLPBase, description="scikit-learn MLPRegressor (2 x 64 ReLU, Adam); "
                    "DaD continues training it online (base param update=refit: refit)")
