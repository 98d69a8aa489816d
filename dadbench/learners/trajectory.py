"""The trajectory-based model (Lambert et al. 2021) as a learner, over any base regressor.

"Learning Accurate Long-term Dynamics for Model-based Reinforcement Learning", CDC.
The base maps ``(x_s, t, u_s .. u_{s+t-1})`` directly to ``x_{s+t}``
(:class:`~dadbench.model.trajectory_model.TrajectoryModel`; the inputs zero-padded to
``T-1`` steps on a controlled task), trained on the pairs of every (training trajectory,
``t = 1..T-1``) from ``x_0`` (``starts="first"``, the default), or from every
``stride``-th start point along the trajectory as well (``starts="every"``, like DaD's
restarts). A prediction for a test trajectory is ``x_hat_t = f(x_0, t, u_<t)`` for all
``t`` at once: no feedback loop, so no compounding of one-step errors.

``starts="every"`` was measured on validation against ``"first"`` (the numbers and
the command: ``docs/measured.md``): restarts do not help, so ``"first"`` is the
default. On cartpole the model underfits (its training error equals its validation
error): one map from ``(x_0, t)`` to 6 s ahead is a harder regression for 500 random
features than one step. More than ``max_pairs`` pairs are subsampled uniformly
(``dadbench.seeding.rng(random_state, "trajectory", "pairs")``).

Tuning
------
The RFF base's sigma and lambda are searched on the trajectory model's own pairs, over the
grid of :mod:`dadbench.model.tuning` (sigma in units of the square root of the
regressor's input width): ``tune="one-step-cv"`` by 3-fold cross-validation of this
model's regression loss with folds split by trajectory (its "one step" is the whole jump
from ``x_0`` to ``x_t``, so this is the criterion the single-step learner uses, applied to
this model's own loss); ``"multi-step-val"`` by the validation trajectories' multi-step
error; ``"none"`` uses ``base_params`` as given. Other bases are used as given. The
search sees at most :data:`TUNE_ROWS` pairs (a uniform subsample), the fit all of them.
"""

from __future__ import annotations

import time

import numpy as np

from dadbench.errors import DadbenchError
from dadbench.learners.base import POSITIVE_INT, STARTS, Constraint, Learner, register
from dadbench.learners.windows import plan
from dadbench.model.metrics import normalized_error_pct
from dadbench.model.regressors import RFFRidge
from dadbench.model.rollout import data_bounds
from dadbench.model.trajectory_model import TrajectoryModel, trajectory_pairs, trajectory_targets
from dadbench.model.tuning import ALPHA_GRID, SIGMA_GRID, trajectory_folds
from dadbench.seeding import rng as named_rng

#: The sigma / lambda search uses a uniform subsample of at most this many pairs (the
#: pairs from x_0 of the tasks' default 800 training trajectories of 30 states: 23,200);
#: the model is then fit on all of them.
TUNE_ROWS = 25_000
#: Bandwidths searched (times the square root of the input width): the single-step grid
#: of :mod:`dadbench.model.tuning` and one below it, since on pendulum-v0 (seed 0) the
#: search chose the grid's smallest bandwidth.
SIGMAS = (0.125, *SIGMA_GRID)


def tune_pairs(X, Y, groups, *, criterion: str, fixed: dict, random_state: int,
               score_val=None):
    """Grid-search RFF's sigma and alpha on pairs (X, Y) whose rows belong to trajectories.

    Parameters
    ----------
    X : (n, p) array
        Regressor inputs.
    Y : (n, d) array
        Targets.
    groups : (n,) int array
        The trajectory of each row (the folds split by it).
    criterion : {"one-step-cv", "multi-step-val"}
        The tuning criterion.
    fixed : dict
        Base parameters given by the user (not searched).
    random_state : int
        Seeds the features and the folds.
    score_val : callable or None
        ``score_val(regressor)``: the validation multi-step error (%) of a fitted
        regressor, for ``criterion="multi-step-val"``.

    Returns
    -------
    best : dict
    table : list of dict
    """
    w = X.shape[1]
    sig_grid = [fixed["sigma"]] if "sigma" in fixed else [s * np.sqrt(w) for s in SIGMAS]
    alp_grid = [fixed["alpha"]] if "alpha" in fixed else list(ALPHA_GRID)
    ctor = {k: v for k, v in fixed.items() if k not in ("sigma", "alpha")}
    ctor.setdefault("random_state", random_state)
    table = []
    if criterion == "one-step-cv":
        folds = trajectory_folds(int(groups.max()) + 1, 3,
                                 named_rng(int(random_state or 0), "trajectory", "folds"))
        rows = [np.flatnonzero(np.isin(groups, f)) for f in folds]
    for sigma in sig_grid:
        reg = RFFRidge(sigma=float(sigma), alpha=float(alp_grid[0]), **ctor).fit(X, Y)
        G, B, n = reg.gram_, reg.moment_, reg.n_samples_
        if criterion == "one-step-cv":
            terms = [reg.accumulate(X[r], Y[r]) + (len(r),) for r in rows]
        for alpha in alp_grid:
            if criterion == "one-step-cv":
                score = float(np.mean([reg.loss_from_terms(reg.solve(G - g, B - b, n - m, alpha),
                                                           g, b, yy, m)
                                       for g, b, yy, m in terms]))
            else:
                reg.coef_ = reg.solve(G, B, n, alpha)
                score = float(score_val(reg))
            table.append({"sigma": float(sigma), "alpha": float(alpha), "score": score,
                          "criterion": criterion})
    best = min(table, key=lambda r: (r["score"], -r["sigma"], r["alpha"]))
    return {"sigma": best["sigma"], "alpha": best["alpha"]}, table


@register
class Trajectory(Learner):
    """A trajectory-based model ``x_t = f(x_0, t, u_<t)`` over any base regressor.

    Parameters
    ----------
    base : str or estimator
        The base regressor, as for :class:`~dadbench.learners.single_step.SingleStep`.
    base_params : dict, optional
        Constructor arguments of the base regressor.
    target : {"next", "delta"}
        The base predicts ``x_t`` or the displacement ``x_t - x_0``.
    tune : {"one-step-cv", "multi-step-val", "none"}
        RFF's sigma / lambda search on this model's own pairs (module docstring).
    starts : {"first", "every"}
        Pairs from ``x_0`` only, or from every ``stride``-th state along each trajectory.
    stride : int
        Spacing of the start points.
    max_pairs : int
        Most training pairs (a uniform subsample beyond).
    random_state : int
        Seed of the base regressor, the tuning and the pair subsample.

    Attributes
    ----------
    model_ : TrajectoryModel
    history_ : [dict], one record: train / val multi-step error in %, pairs, seconds
    tuning_ : dict or None
    base_params_ : dict, the base regressor's parameters after tuning
    """

    name = "trajectory"
    description = ("trajectory-based model (Lambert et al. 2021): the base maps "
                   "(x_0, t, inputs so far) to x_t directly, no feedback loop")
    _parameter_constraints = {
        **Learner._parameter_constraints,
        "starts": [STARTS],
        "stride": [POSITIVE_INT],
        "max_pairs": [Constraint("positive", lambda v: int(v) >= 1)],
    }

    def __init__(self, *, base="rff", base_params=None, target="next", tune="one-step-cv",
                 starts="first", stride=1, max_pairs=200_000, random_state=0):
        self.base = base
        self.base_params = base_params
        self.target = target
        self.tune = tune
        self.starts = starts
        self.stride = stride
        self.max_pairs = max_pairs
        self.random_state = random_state

    def _model(self, reg) -> TrajectoryModel:
        return TrajectoryModel(reg, horizon=self.horizon_, target=self.target,
                               bounds=self.bounds_, n_inputs=self.n_inputs_)

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None):
        """Fit the trajectory model on the pairs of ``train``.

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
        Trajectory
            self.

        Raises
        ------
        DadbenchError
            ``tune="multi-step-val"`` without validation trajectories.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs)
        t0 = time.perf_counter()
        K, T, _ = train.shape
        self.n_inputs_ = 0 if U_tr is None else int(U_tr.shape[-1])
        self.bounds_ = data_bounds(train)
        self.horizon_ = T - 1
        s_idx, _ = plan(T, starts=self.starts, stride=self.stride)
        X, x0, xt, groups = trajectory_pairs(train, U_tr, starts=s_idx, horizon=T - 1)
        if len(X) > int(self.max_pairs):
            keep = np.sort(named_rng(int(self.random_state or 0), "trajectory", "pairs")
                           .choice(len(X), int(self.max_pairs), replace=False))
            X, x0, xt, groups = X[keep], x0[keep], xt[keep], groups[keep]
        Y = trajectory_targets(x0, xt, self.target)
        params = dict(self.base_params or {})
        self.tuning_ = None
        if self.base == "rff" and self.tune != "none" and not {"sigma", "alpha"} <= params.keys():
            if self.tune == "multi-step-val" and val is None:
                raise DadbenchError("tune='multi-step-val' scores on validation trajectories: "
                                    "pass val")
            t1 = time.perf_counter()

            def score_val(reg):
                return normalized_error_pct(self._model(reg).simulate(val, U_va).states, val)

            r = np.arange(len(X))
            if len(X) > TUNE_ROWS:
                r = np.sort(named_rng(int(self.random_state or 0), "trajectory", "tune")
                            .choice(len(X), TUNE_ROWS, replace=False))
            best, table = tune_pairs(X[r], Y[r], groups[r], criterion=self.tune,
                                     fixed=params, random_state=self.random_state,
                                     score_val=score_val)
            self.tuning_ = {"criterion": self.tune, "best": best, "table": table,
                            "seconds": time.perf_counter() - t1, "shared": False}
            params.update(best)
        self.base_params_ = params
        self.model_ = self._model(self._new_regressor(params).fit(X, Y))
        rec = {"iteration": 0, "pairs": int(len(X)), "fit_seconds": time.perf_counter() - t0,
               "train_nrmse_pct": self._score(self.model_, train, U_tr)}
        if val is not None:
            rec["val_nrmse_pct"] = self._score(self.model_, val, U_va)
        self.history_ = [rec]
        return self
