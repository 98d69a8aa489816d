"""The learner contract (scikit-learn conventions) and the skeleton all learners share.

A learner:

* takes keyword-only arguments in ``__init__`` and only stores them;
* declares what each parameter may be in ``_parameter_constraints`` (scikit-learn's
  convention: a list of allowed :class:`Constraint` objects, types or ``None`` per
  parameter), checked by :meth:`Learner._validate_params` at the start of ``fit`` and
  before a run;
* ``fit(train, val, *, train_inputs=None, val_inputs=None)`` on trajectory arrays
  (K, T, d), with the exogenous inputs (K, T-1, n_u) of a controlled task (``None`` for
  an autonomous one), returns ``self``;
* ends fitted attributes in ``_``: ``model_`` (a :class:`~dadbench.model.dynamics.DynamicsModel`),
  ``history_`` (per-iteration records), ``tuning_`` (the hyperparameter search);
* supports ``get_params`` / ``set_params`` / ``sklearn.base.clone``;
* overrides :meth:`Learner.trial_params` where its preflight trial fit needs other
  parameters to stay fast.

An iterative learner subclasses :class:`IterativeLearner`, which owns the rule that
matters most: the returned model is the iterate with the lowest multi-step error on the
validation trajectories, iterate 0 (the single-step model) included.

Rollouts go through the one shared batched :func:`dadbench.model.rollout.rollout`; no learner
writes its own prediction loop.

Every built-in learner has a ``tune`` parameter, the criterion that picks the base's
hyperparameters (:mod:`dadbench.model.tuning`): ``"one-step-cv"`` (the paper's, the
default), ``"multi-step-val"`` (the stronger single-step baseline) or ``"none"``. Tuning
applies to the ``rff`` base (sigma and lambda, unless ``base_params`` fixes both), to a
base that declares its grid (``sindy``: threshold x degree) and to an ``ensemble``'s
member base (:func:`tune_base`); other bases are used with the parameters given
(``tuning_`` is then ``None``). The iterative
learners tune their iterate 0 (the single-step model) and keep those values.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator

from dadbench.arrays import check_inputs, check_trajectories
from dadbench.errors import DadbenchError, InvalidParameterError, first_line
from dadbench.model.dynamics import DynamicsModel, make_targets, one_step_pairs
from dadbench.model.metrics import normalized_error_pct
from dadbench.model.regressors import REGRESSORS, make_regressor
from dadbench.model.rollout import data_bounds
from dadbench.model.tuning import TUNE_CRITERIA
from dadbench.model.tuning_cache import shared_fit, shared_tune, shared_tune_grid
from dadbench.registry import Registry


class Constraint:
    """What a parameter may be: a test and the words for it (``"a positive integer"``).

    Numbers are read with ``int()`` / ``float()``, as the learners read them; a value that
    cannot be read fails the constraint.

    Parameters
    ----------
    text : str
        The words, used in error messages.
    test : callable
        ``test(value) -> bool``.
    """

    def __init__(self, text: str, test: Callable[[Any], bool]):
        self.text = text
        self.test = test

    def is_satisfied_by(self, value) -> bool:
        """Whether ``value`` (not None) passes the test.

        Parameters
        ----------
        value : object
            The parameter's value.

        Returns
        -------
        bool
        """
        return value is not None and bool(self.test(value))

    def __str__(self) -> str:
        return self.text


def one_of(*options: str, text: str | None = None) -> Constraint:
    """A string among ``options``.

    Parameters
    ----------
    *options : str
        The allowed strings.
    text : str or None
        The words for it (default: the options listed).

    Returns
    -------
    Constraint
    """
    return Constraint(text or " or ".join(repr(o) for o in options),
                      lambda v: isinstance(v, str) and v in options)


POSITIVE_INT = Constraint("a positive integer", lambda v: int(v) >= 1)
NON_NEGATIVE_INT = Constraint(">= 0", lambda v: int(v) >= 0)
POSITIVE = Constraint("positive", lambda v: float(v) > 0)
REFRESH = Constraint("a share in (0, 1]", lambda v: 0.0 < float(v) <= 1.0)
STARTS = one_of("first", "every")


def _satisfied(allowed, value) -> bool:
    for c in allowed:
        if c is None:
            ok = value is None
        elif isinstance(c, type):
            ok = isinstance(value, c)
        else:
            ok = c.is_satisfied_by(value)
        if ok:
            return True
    return False


def tune_base(base, params: dict, train, val, bounds, U_train=None, U_val=None, *,
              target: str, criterion: str, random_state) -> tuple[dict, dict | None]:
    """The base parameters ``params`` after the ``criterion`` search, and its record.

    * ``rff``: sigma and alpha (:func:`~dadbench.model.tuning.tune_rff`), unless
      ``params`` fixes both;
    * a registered base whose class declares ``tuning_grid`` (``sindy``: threshold x
      degree): that grid (:func:`~dadbench.model.tuning.tune_grid`), less the names
      ``params`` fixes;
    * ``ensemble``: its member base, tuned once on all training pairs as if it were the
      base itself; the members share the result (``base_params``);
    * any other base, or ``criterion="none"``: ``params`` as given (record ``None``).

    Parameters
    ----------
    base : str or estimator
        The base regressor.
    params : dict
        Its parameters given by the user.
    train : (K, T, d) array
        Training trajectories.
    val : (K_val, T, d) array or None
        Validation trajectories.
    bounds : (lo, hi)
        Divergence bound box.
    U_train : (K, T-1, n_u) array or None
        Inputs of ``train``.
    U_val : (K_val, T-1, n_u) array or None
        Inputs of ``val``.
    target : {"next", "delta"}
        The regression target.
    criterion : {"one-step-cv", "multi-step-val", "none"}
        The tuning criterion.
    random_state : int
        Seeds the search.

    Returns
    -------
    params : dict
        The tuned parameters.
    record : dict or None
        The search (best point, table, seconds, whether shared).
    """
    params = dict(params)
    if criterion == "none" or not isinstance(base, str):
        return params, None
    common = dict(target=target, criterion=criterion, val=val, random_state=random_state,
                  bounds=bounds, train_inputs=U_train, val_inputs=U_val)
    t0 = time.perf_counter()
    if base == "rff":
        if {"sigma", "alpha"} <= params.keys():
            return params, None
        best, table, hit = shared_tune(train, fixed=params, **common)
    elif base == "ensemble":
        inner, rec = tune_base(params.get("base", "rff"), dict(params.get("base_params") or {}),
                               train, val, bounds, U_train, U_val, target=target,
                               criterion=criterion, random_state=random_state)
        if rec is not None:
            params["base_params"] = inner
            rec = {**rec, "base": params.get("base", "rff")}
        return params, rec
    elif base in REGRESSORS and hasattr(REGRESSORS.get(base), "tuning_grid"):
        best, table, hit = shared_tune_grid(base, train, fixed=params, **common)
        if not table:  # params fixes every name of the grid
            return params, None
    else:
        return params, None
    params.update(best)
    return params, {"criterion": criterion, "best": best, "table": table,
                    "seconds": time.perf_counter() - t0, "shared": hit}


def small_base_params(base, params: dict | None) -> dict | None:
    """The preflight trial's parameters of a small ``base``, or ``None`` to keep ``params``.

    An RFF base gets 16 frequencies, a SINDy base a library that 8 short trajectories can
    fit; an ``ensemble`` keeps its member count and gets small members (by default RFF
    ones), so that its trial costs what a single small base's does (about 0.1 s, not 2 s).

    Parameters
    ----------
    base : str or estimator
        The run's base.
    params : dict or None
        Its parameters.

    Returns
    -------
    dict or None
    """
    params = dict(params or {})
    if base == "rff":
        return {**params, "n_features": 16}
    if base == "sindy":
        return {**params, "degree": 1, "n_frequencies": 0}
    if base == "ensemble":
        inner = small_base_params(params.get("base", "rff"), params.get("base_params"))
        return None if inner is None else {**params, "base_params": inner}
    return None


class Learner(BaseEstimator):
    """Base class of all learners. Subclasses implement :meth:`fit`."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    #: parameter name -> allowed: a list of :class:`Constraint`, types and ``None``
    _parameter_constraints: ClassVar[dict[str, list]] = {
        "base_params": [dict, None],
        "target": [one_of("next", "delta")],
        "tune": [one_of(*TUNE_CRITERIA, text="one of " + ", ".join(TUNE_CRITERIA))],
    }

    def _validate_params(self) -> None:
        """Check every parameter against ``_parameter_constraints``.

        Raises
        ------
        InvalidParameterError
            One line: the parameter, what it may be, the value given (and why it could
            not be read).
        """
        params = self.get_params(deep=False)
        for pname, allowed in self._parameter_constraints.items():
            if pname not in params:
                continue
            value, why = params[pname], ""
            try:
                ok = _satisfied(allowed, value)
            except (TypeError, ValueError) as exc:
                ok, why = False, f" ({first_line(exc)})"
            if not ok:
                words = " or ".join("None" if c is None else
                                    f"a {c.__name__}" if isinstance(c, type) else str(c)
                                    for c in allowed)
                raise InvalidParameterError(f"{pname} must be {words}, got {value!r}{why}")

    @classmethod
    def trial_params(cls, params: dict) -> dict:
        """Parameters of the preflight trial fit (:func:`~dadbench.learners.trial.check_learner`).

        Given the run's: no tuning grid (``tune`` is validated on its own) and a small RFF
        or SINDy base (its parameters are checked by ``check_base``). Iterative learners
        also run one iteration.

        Parameters
        ----------
        params : dict
            The run's parameters.

        Returns
        -------
        dict
            The parameters to override.
        """
        fast = {}
        if "tune" in params:
            fast["tune"] = "none"
        small = small_base_params(params.get("base"), params.get("base_params"))
        if small is not None:
            fast["base_params"] = small
        return fast

    # -- shared pieces ------------------------------------------------------------
    def _base_spec(self) -> tuple[Any, dict]:
        return self.base, dict(self.base_params or {})

    def _tuned_base_params(self, train, val, bounds, U_train=None, U_val=None) -> dict:
        """Base parameters after tuning (:func:`tune_base`).

        ``tuning_`` records it, or is ``None`` for a base used as given. Inside a
        :func:`dadbench.model.tuning_cache.sharing` block (a sweep cell) the search is shared
        with the other cells of the dataset (``tuning_["shared"]`` says whether this one
        reused it); the result is bit-identical either way.
        """
        base, params = self._base_spec()
        params, self.tuning_ = tune_base(base, params, train, val, bounds, U_train, U_val,
                                         target=self.target, criterion=self.tune,
                                         random_state=self.random_state)
        return params

    def _new_regressor(self, params: dict):
        return make_regressor(self.base, params, random_state=self.random_state)

    def _check_data(self, train, val, train_inputs, val_inputs, *, need_val=False):
        """Validate the parameters, the splits and their inputs.

        Returns (train, val, U_train, U_val).
        """
        self._validate_params()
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
        A ridge fit is shared like the tuning (:func:`~dadbench.model.tuning_cache.shared_fit`).
        """
        self.n_inputs_ = 0 if U_train is None else int(U_train.shape[-1])
        self.bounds_ = data_bounds(train)
        params = self._tuned_base_params(train, val, self.bounds_, U_train, U_val)
        self.base_params_ = params
        X, Xn = one_step_pairs(train, U_train)
        Y = make_targets(X, Xn, self.target)
        reg = shared_fit(self._new_regressor(params), X, Y)
        return reg, X, Y

    def _wrap(self, reg) -> DynamicsModel:
        return DynamicsModel(reg, target=self.target, bounds=self.bounds_,
                             n_inputs=self.n_inputs_)

    @staticmethod
    def _score(model, data, inputs=None) -> float | None:
        """Multi-step error (%) of ``model`` on trajectories ``data``; None without data."""
        if data is None:
            return None
        return normalized_error_pct(model.simulate(data, inputs).states, data)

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
        """One-step prediction.

        Parameters
        ----------
        X : (n, d) array
            States.
        U : (n, n_u) array or None
            Inputs.

        Returns
        -------
        (n, d) array
        """
        return self.model_.predict(X, U)

    def rollout(self, x0: np.ndarray, steps: int, **kw):
        """The fitted model's batched rollout (:meth:`DynamicsModel.rollout`).

        Parameters
        ----------
        x0 : (N, d) array
            Start states.
        steps : int
            Number of predicted steps.
        **kw
            ``inputs`` and ``out``, as the model's.

        Returns
        -------
        RolloutResult
        """
        return self.model_.rollout(x0, steps, **kw)

    def simulate(self, trajs: np.ndarray, inputs: np.ndarray | None = None):
        """The fitted model's rollout from each trajectory's first state.

        Parameters
        ----------
        trajs : (K, T, d) array
            Trajectories.
        inputs : (K, T-1, n_u) array or None
            Their recorded inputs.

        Returns
        -------
        RolloutResult
        """
        return self.model_.simulate(trajs, inputs)

    def __sklearn_is_fitted__(self):
        return hasattr(self, "model_")


#: The built-in learners by name; each module registers its own (:func:`register`).
LEARNERS: Registry = Registry("learner")


def register(cls: type[Learner]) -> type[Learner]:
    """Class decorator (or function) adding a learner class under ``cls.name``.

    Parameters
    ----------
    cls : type
        A :class:`Learner` subclass with a ``name``.

    Returns
    -------
    type
        ``cls``.

    Raises
    ------
    ValueError
        When ``cls`` has no name.
    """
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    LEARNERS.register(cls.name, cls)
    return cls


class IterativeLearner(Learner):
    """A learner that improves the single-step model over iterations.

    It returns the iterate with the lowest validation multi-step error, iterate 0 included.
    A subclass's ``fit`` calls :meth:`_start` with iterate 0 (after the single-step
    fit), :meth:`_offer` with every later iterate it scores, and :meth:`finish`.
    Without validation trajectories the last iterate offered is returned.

    Attributes
    ----------
    model_ : the selected iterate
    single_step_model_ : iterate 0
    best_iteration_ : int
    history_ : per-iteration dicts (``train_nrmse_pct`` and ``val_nrmse_pct`` in % with
        each learner's own entries)
    fit_seconds_ : float, the whole fit
    """

    @classmethod
    def trial_params(cls, params: dict) -> dict:
        """As :meth:`Learner.trial_params`, and one iteration (``iterations`` / ``max_iter``).

        Parameters
        ----------
        params : dict
            The run's parameters.

        Returns
        -------
        dict
            The parameters to override.
        """
        fast = super().trial_params(params)
        for k in ("iterations", "max_iter"):
            if isinstance(params.get(k), int | np.integer) and params[k] > 1:
                fast[k] = 1
        return fast

    def _scores(self, model, train, val, U_train=None, U_val=None) -> dict:
        """``train_nrmse_pct`` and ``val_nrmse_pct`` of ``model`` (None without val)."""
        return {"train_nrmse_pct": self._score(model, train, U_train),
                "val_nrmse_pct": self._score(model, val, U_val)}

    def _start(self, model, record: dict) -> None:
        """Iterate 0: the history's first record; the first candidate."""
        self.history_ = [record]
        self.single_step_model_ = copy.deepcopy(model)
        self._selection = {"best": self.single_step_model_, "val": record["val_nrmse_pct"],
                           "it": 0, "last": (model, 0)}

    def _offer(self, it: int, model, val_pct: float | None) -> float | None:
        """Iterate ``it`` with validation error ``val_pct``; returns the best so far.

        A better iterate is copied, so the caller may keep updating ``model`` in place.
        """
        sel = self._selection
        sel["last"] = (model, it)
        if val_pct is not None and val_pct < sel["val"]:
            sel.update(best=copy.deepcopy(model), val=val_pct, it=it)
        return sel["val"]

    def take_selection(self) -> dict:
        """The selection of the iterations just run, handed over and no longer held.

        It holds the best iterate on validation, its error and iteration, and the last
        iterate: a candidate's result, to compare with others' (as ``GridSearchCV`` scores
        each candidate) and to make the fit's with :meth:`finish`.

        Returns
        -------
        dict
        """
        sel = self._selection
        del self._selection
        return sel

    def finish(self, t0: float, selection: dict | None = None) -> None:
        """Set ``model_``, ``best_iteration_`` and ``fit_seconds_``.

        Parameters
        ----------
        t0 : float
            ``time.perf_counter()`` at the start of the fit.
        selection : dict or None
            From :meth:`take_selection` (default: this fit's own).
        """
        sel = self.take_selection() if selection is None else selection
        if sel["val"] is None:  # no validation trajectories: the last iterate
            self.model_, self.best_iteration_ = sel["last"]
        else:
            self.model_, self.best_iteration_ = sel["best"], sel["it"]
        self.fit_seconds_ = time.perf_counter() - t0
