"""A bootstrap ensemble of any other base regressor: ``--base ensemble``.

:class:`BootstrapEnsemble` fits ``n_members`` copies of a base (``base``, with
``base_params``), each on its own bootstrap resample of the training rows, and predicts
their mean. PETS (Chua et al. 2018), as MBRL-Lib ships it, is this with neural members;
here any base works (``rff`` by default). The members (``members_``) are also rolled out
one by one for the ensemble's spread (:mod:`dadbench.model.uncertainty`).

Seeds
    Member ``i`` draws from its own stream ``dadbench.seeding.rng(random_state,
    "ensemble", "member", i)``: first its base's ``random_state`` (the RFF frequencies),
    then its resample indices.

Bootstrap by pair
    Rows are resampled one by one (with replacement, as many as there are). A base only
    sees rows ``(X, Y)``: they carry no trajectory index, and DaD's aggregate mixes the
    single-step pairs with corrections from many rollouts, so a by-trajectory resample is
    not available at this interface. It is also PETS's choice. Pairs of one trajectory
    are correlated, so the pair bootstrap gives a narrower spread than a by-trajectory
    one would.

Incremental members
    When the base is incremental (``rff``, ``linear``, ``mlp``), so is the ensemble:
    :meth:`BootstrapEnsemble.partial_fit` resamples the new rows (as many as were given)
    for each member from its stream and adds them to the member's own ``partial_fit``, so
    DaD keeps its cheap aggregation (each batch is resampled on its own, a bootstrap
    stratified by batch). Otherwise DaD refits it from scratch on the aggregate.

Tuning
    The learners tune the member base once, on all training pairs, and every member uses
    the result (:func:`dadbench.learners.base.tune_base`).
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.metaestimators import available_if
from sklearn.utils.validation import check_is_fitted, validate_data

from dadbench.errors import DadbenchError, InvalidParameterError
from dadbench.model.regressors import REGRESSORS, make_regressor
from dadbench.seeding import rng as named_rng


def _members_have(attr: str):
    def check(self) -> bool:
        return all(hasattr(m, attr) for m in getattr(self, "members_", []))
    return check


class BootstrapEnsemble(RegressorMixin, BaseEstimator):
    """The mean of ``n_members`` base regressors, each fit on a bootstrap resample.

    Parameters
    ----------
    base : str or estimator
        The member base: any ``--base`` name but ``ensemble``, an import path, or an
        estimator (as :func:`~dadbench.model.regressors.make_regressor` takes them).
    base_params : dict or None
        The members' parameters (tuned by the learners, see the module docstring).
    n_members : int
        Members M (>= 2 for a spread).
    random_state : int
        Seeds the members' streams.

    Attributes
    ----------
    members_ : list of the M fitted base regressors
    samples_ : list of (n,) int arrays, member i's resample of the ``fit`` rows
    n_samples_ : int, rows given (``fit`` plus every ``partial_fit``), before resampling
    """

    def __init__(self, *, base="rff", base_params=None, n_members: int = 5,
                 random_state: int = 0):
        self.base = base
        self.base_params = base_params
        self.n_members = n_members
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    @property
    def incremental(self) -> bool:
        """True when every member is incremental (DaD then calls :meth:`partial_fit`)."""
        probe = self.members_ if hasattr(self, "members_") else [self._new_member(0)]
        return all(bool(getattr(m, "incremental", False)) and hasattr(m, "partial_fit")
                   for m in probe)

    def _check_params(self) -> None:
        m = self.n_members
        if isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1:
            raise InvalidParameterError(f"n_members must be a positive integer, got {m!r}")
        if isinstance(self.base, str) and self.base == "ensemble":
            raise DadbenchError("an ensemble's members cannot be ensembles: choose another "
                                "member base (--base-param base=rff)")
        rs = self.random_state
        if isinstance(rs, bool) or not isinstance(rs, int | np.integer) or rs < 0:
            raise InvalidParameterError(f"random_state must be an integer >= 0, got {rs!r}")

    def member_stream(self, i: int) -> np.random.Generator:
        """Member ``i``'s generator: its seed, then its resamples.

        Parameters
        ----------
        i : int
            The member's index.

        Returns
        -------
        numpy.random.Generator
        """
        return named_rng(int(self.random_state), "ensemble", "member", int(i))

    def _new_member(self, seed: int):
        return make_regressor(self.base, self.base_params, random_state=int(seed))

    def fit(self, X, Y):
        """Fit every member on its bootstrap resample of (X, Y).

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n,) or (n, d_out) array
            Targets.

        Returns
        -------
        BootstrapEnsemble
            self.
        """
        self._check_params()
        X, Y = validate_data(self, X, Y, multi_output=True, y_numeric=True, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        self._single_output_ = Y.ndim == 1
        n = len(X)
        self.streams_, self.members_, self.samples_ = [], [], []
        for i in range(int(self.n_members)):
            g = self.member_stream(i)
            member = self._new_member(int(g.integers(2**31)))
            idx = g.integers(0, n, size=n)
            member.fit(X[idx], Y[idx])
            self.streams_.append(g)
            self.members_.append(member)
            self.samples_.append(idx)
        self.n_samples_ = n
        return self

    def partial_fit(self, X, Y):
        """Add rows (X, Y): each member gets its own resample of them (``partial_fit``).

        The first call on an unfitted ensemble is :meth:`fit`.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n,) or (n, d_out) array
            Targets.

        Returns
        -------
        BootstrapEnsemble
            self.

        Raises
        ------
        DadbenchError
            When the member base is not incremental.
        """
        if not hasattr(self, "members_"):
            return self.fit(X, Y)
        if not self.incremental:
            raise DadbenchError(f"the ensemble's member base {self.base!r} is not "
                                "incremental: refit the ensemble instead of partial_fit")
        X, Y = validate_data(self, X, Y, reset=False, multi_output=True, y_numeric=True,
                             dtype=np.float64, ensure_min_samples=0)
        Y = np.asarray(Y, dtype=np.float64)
        n = len(X)
        for g, member in zip(self.streams_, self.members_, strict=True):
            idx = g.integers(0, n, size=n) if n else np.empty(0, dtype=np.int64)
            member.partial_fit(X[idx], Y[idx])
        self.n_samples_ += n
        return self

    @available_if(_members_have("training_loss"))
    def training_loss(self) -> float:
        """The members' own training losses (on their resamples), averaged."""
        return float(np.mean([m.training_loss() for m in self.members_]))

    def member_predictions(self, X) -> np.ndarray:
        """Every member's prediction.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.

        Returns
        -------
        (M, n, d_out) or (M, n) array
            (M, n) for a single output.
        """
        check_is_fitted(self, "members_")
        return self.member_rows(validate_data(self, X, reset=False, dtype=np.float64))

    def member_rows(self, X: np.ndarray) -> np.ndarray:
        """:meth:`member_predictions` without the input checks: the rollout's hot path.

        A member with ``predict_rows`` (RFF and linear ridge) is called through it, others
        through their ``predict``; the same numbers as :meth:`member_predictions`.

        Parameters
        ----------
        X : (n, d_in) float64 array
            Finite inputs of the fitted width (not checked).

        Returns
        -------
        (M, n, d_out) or (M, n) array
        """
        return np.stack([np.asarray(getattr(m, "predict_rows", m.predict)(X), dtype=np.float64)
                         for m in self.members_])

    def _mean(self, P: np.ndarray) -> np.ndarray:
        out = P.mean(axis=0)
        if self._single_output_ and out.ndim == 2 and out.shape[1] == 1:
            out = out[:, 0]
        return out

    def predict(self, X):
        """The members' mean prediction.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.

        Returns
        -------
        (n,) or (n, d_out) array
        """
        return self._mean(self.member_predictions(X))

    def predict_rows(self, X: np.ndarray):
        """:meth:`predict` without the input checks (the rollout's hot path).

        Parameters
        ----------
        X : (n, d_in) float64 array
            Finite inputs of the fitted width (not checked).

        Returns
        -------
        (n,) or (n, d_out) array
        """
        return self._mean(self.member_rows(X))


REGRESSORS.register("ensemble", BootstrapEnsemble, description="bootstrap ensemble of another "
                    "base (default 5 x rff); mean prediction, members' spread scored")
