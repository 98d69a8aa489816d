"""Polynomial NARX by FROLS (sysidentpy), its lags and degree chosen on validation.

The model (:class:`~dadbench.model.narx_model.NARXModel`) is d sysidentpy FROLS models,
one per state channel, each with the other channels and the task's inputs as exogenous
regressors, stepped together in free run (sysidentpy's native simulation mode). The
install is an extra that pip cannot express as one: after dadbench,
``pip install --no-deps sysidentpy==0.9.0`` (sysidentpy pins numpy<=2.3.5; it runs on
the numpy 2.4 the records need, and its other dependencies, scipy and matplotlib, are
dadbench's own).

Selection. For every (lag, degree) of the grid (``ylag = xlag = lag``), FROLS picks its
terms by error reduction ratio and the term count by its information criterion (AIC over
1..``n_info_values`` terms, sysidentpy's default rule): each output is fitted as
sysidentpy fits it when called directly. The grid point with the lowest *validation*
free-run error (the benchmark's metric, rollouts from ``x_0`` only) is returned. A grid
point with more than ``max_candidates`` candidate terms per output is skipped (its
regressor matrix is n_rows x candidates; the helicopter's 21 channels at degree 3 give
2,024), and the history says so.

Why the information criterion, not a fixed ``n_terms``: it is what sysidentpy does when
called directly (``order_selection=True``, AIC over 15 values), it sizes each output on
its own (the term counts it chose: ``docs/measured.md``), and a term count on
validation would be a third grid axis of d fits each. Its cost is one ERR run per
output, not one per candidate count: FROLS selects greedily, so
:func:`~dadbench.model.narx_model.fit_frols` scores the prefixes of one run
(sysidentpy's ``information_criterion`` reruns the selection for every count, most of
the time of a fit in a profile: ``docs/measured.md``); tests check the values equal
sysidentpy's.

The first steps of a rollout: lags before t = 0 are ``x_0`` (and ``u_0``) repeated, so a
scored rollout starts from ``x_0`` alone, as every other learner's; lag 1 needs no past.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from dadbench.errors import DadbenchError
from dadbench.learners.base import POSITIVE_INT, Constraint, Learner, register
from dadbench.model.narx_model import NARXModel, fit_frols, make_frols
from dadbench.model.rollout import data_bounds

INT_TUPLE = Constraint("a non-empty list of positive integers",
                       lambda v: isinstance(v, list | tuple) and len(v) > 0
                       and all(int(x) >= 1 and int(x) == x for x in v))


def n_candidates(n_vars: int, degree: int) -> int:
    """Candidate terms of a polynomial of ``degree`` in ``n_vars`` lagged variables.

    Constant included: C(n_vars + degree, degree).

    Parameters
    ----------
    n_vars : int
        Lagged variables.
    degree : int
        Polynomial degree.

    Returns
    -------
    int
    """
    from math import comb
    return comb(n_vars + degree, degree)


def channel_data(trajs, inputs, j: int):
    """Output j's sysidentpy series per trajectory.

    y (T, 1) = x_j, X (T, p) = the other channels and the inputs (the input row t drives
    t -> t+1; the last row, never read by a lag >= 1, repeats the one before).

    Parameters
    ----------
    trajs : (K, T, d) array
        Trajectories.
    inputs : (K, T-1, n_u) array or None
        Their inputs.
    j : int
        The output channel.

    Returns
    -------
    ys : list of (T, 1) arrays
    Xs : list of (T, p) arrays
    """
    K, T, d = trajs.shape
    others = [i for i in range(d) if i != j]
    ys, Xs = [], []
    for k in range(K):
        cols = [trajs[k][:, others]]
        if inputs is not None and inputs.shape[-1]:
            cols.append(np.concatenate([inputs[k], inputs[k][-1:]], axis=0))
        ys.append(trajs[k][:, j : j + 1].astype(np.float64))
        Xs.append(np.concatenate(cols, axis=1).astype(np.float64))
    return ys, Xs


@register
class NARX(Learner):
    """sysidentpy's FROLS polynomial NARX, one output per state channel, joint free run.

    Parameters
    ----------
    lags : list of int
        Candidate ``ylag = xlag`` values (lags 1..lag of every channel and input).
    degrees : list of int
        Candidate polynomial degrees.
    n_info_values : int
        Most terms the information criterion considers per output (sysidentpy's default
        is 15).
    info_criteria : {"aic", "aicc", "bic", "fpe", "lilc"}
        sysidentpy's criterion for the term count.
    max_candidates : int
        Skip grid points with more candidate terms per output than this.
    target : "next"
        NARX models the state itself (sysidentpy's output y); "delta" is refused.
    tune : str
        The criterion of the runner's single-step RFF baseline; narx's own lags and degree
        are always chosen on the validation multi-step error.
    base : str or estimator
        The regressor of the runner's single-step baseline (narx has no base regressor).
    base_params : dict, optional
        That baseline regressor's parameters.
    random_state : int
        Unused (FROLS is deterministic); kept for the learner contract.

    Attributes
    ----------
    model_ : NARXModel
    lag_, degree_ : the chosen grid point
    n_terms_ : list of int, terms per output
    history_ : one record per grid point (lag, degree, val/train error, seconds, terms)
    fit_seconds_ : float
    """

    name = "narx"
    description = ("polynomial NARX by FROLS (sysidentpy), one output per channel, "
                   "lags and degree chosen on validation free run")
    _parameter_constraints = {
        **Learner._parameter_constraints,
        "lags": [INT_TUPLE],
        "degrees": [INT_TUPLE],
        "n_info_values": [POSITIVE_INT],
        "info_criteria": [Constraint("one of aic, aicc, bic, fpe, lilc", lambda v: v in (
            "aic", "aicc", "bic", "fpe", "lilc"))],
        "max_candidates": [POSITIVE_INT],
    }

    def __init__(self, *, lags=(1, 2), degrees=(1, 2, 3), n_info_values=15,
                 info_criteria="aic", max_candidates=600, target="next",
                 tune="one-step-cv", base="rff", base_params=None, random_state=0):
        self.lags = lags
        self.degrees = degrees
        self.n_info_values = n_info_values
        self.info_criteria = info_criteria
        self.max_candidates = max_candidates
        self.target = target
        self.tune = tune
        self.base = base
        self.base_params = base_params
        self.random_state = random_state

    @classmethod
    def trial_params(cls, params: dict) -> dict:
        """Lag 1, degree 1 and 3 information values: the smallest grid.

        Parameters
        ----------
        params : dict
            The run's parameters.

        Returns
        -------
        dict
            The parameters to override.
        """
        return {**super().trial_params(params), "lags": [1], "degrees": [1], "n_info_values": 3}

    def _fit_point(self, train, U, lag: int, degree: int) -> NARXModel:
        models = []
        for j in range(train.shape[-1]):
            ys, Xs = channel_data(train, U, j)
            m = make_frols(lag=lag, degree=degree, n_exog=Xs[0].shape[1],
                           n_info_values=self.n_info_values,
                           info_criteria=self.info_criteria)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # n_info_values capped to the candidates
                with np.errstate(all="ignore"):
                    models.append(fit_frols(m, ys, Xs))
        return NARXModel(models, lag=lag, bounds=self.bounds_, n_inputs=self.n_inputs_)

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None):
        """Fit every grid point and keep the one with the lowest validation free-run error.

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
        NARX
            self.

        Raises
        ------
        DadbenchError
            A target other than ``"next"``, a single channel without inputs (no exogenous
            regressor), or no grid point within ``max_candidates``.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs)
        if self.target != "next":
            raise DadbenchError("narx models the state itself (sysidentpy's output y): "
                                "use target='next'")
        t0 = time.perf_counter()
        d = train.shape[-1]
        self.n_inputs_ = 0 if U_tr is None else int(U_tr.shape[-1])
        if d + self.n_inputs_ < 2:
            raise DadbenchError("narx needs exogenous regressors (a second state channel or "
                                "an input): use another learner for a 1-d autonomous state")
        self.bounds_ = data_bounds(train)
        T = train.shape[1]
        grid = [(int(a), int(b)) for a in self.lags for b in self.degrees]
        self.history_, best = [], None
        bar = progress.task("NARX grid", total=len(grid)) if progress else None
        for lag, degree in grid:
            t1 = time.perf_counter()
            cands = n_candidates(lag * (d + self.n_inputs_), degree)
            rec = {"iteration": len(self.history_), "lag": lag, "degree": degree,
                   "candidates": cands}
            if cands > int(self.max_candidates) or lag >= T - 1:
                rec["skipped"] = (f"{cands} candidate terms > max_candidates"
                                  if lag < T - 1 else "lag >= trajectory length - 1")
            else:
                model = self._fit_point(train, U_tr, lag, degree)
                rec.update(n_terms=[len(t[1]) for t in model.terms],
                           train_nrmse_pct=self._score(model, train, U_tr),
                           val_nrmse_pct=self._score(model, val, U_va))
                key = rec["val_nrmse_pct"] if val is not None else len(self.history_)
                if not np.isfinite(key):
                    key = np.inf
                if best is None or key < best[0]:
                    best = (key, model, lag, degree)
            rec["fit_seconds"] = time.perf_counter() - t1
            self.history_.append(rec)
            if bar:
                bar.advance()
        if bar:
            bar.close()
        if best is None:
            raise DadbenchError(f"narx: every grid point has more than max_candidates="
                                f"{self.max_candidates} candidate terms: pass lower degrees "
                                "or lags (--param degrees=[1,2])")
        _, self.model_, self.lag_, self.degree_ = best
        self.n_terms_ = [len(t[1]) for t in self.model_.terms]
        self.fit_seconds_ = time.perf_counter() - t0
        return self
