"""Hyperparameter selection for the RFF base regressor (sigma, lambda).

Two criteria, a parameter of every learner (``tune=``):

``"one-step-cv"`` (the paper's)
    K-fold cross-validation of the one-step squared loss, folds split **by trajectory**.
    Each fold's loss comes from its normal-equation terms alone, so the whole grid costs
    one feature pass per sigma.
``"multi-step-val"``
    Fit on all training pairs, roll out on the validation trajectories and keep the
    (sigma, lambda) with the lowest normalized multi-step error. A stronger single-step
    baseline: a gain over it is not a gain over a weak model.

The sigma grid is in units of ``sqrt(d)`` (the typical distance between standardized
inputs grows like ``sqrt(d)``).

Other bases declare their own grid (a ``tuning_grid`` classmethod, e.g. SINDy's
threshold x degree) and are searched by :func:`tune_grid` on the same criteria, each
point by plain fits.
"""

from __future__ import annotations

import itertools

import numpy as np

import dadbench.seeding as seeding
from dadbench.model.dynamics import DynamicsModel, make_targets, one_step_pairs
from dadbench.model.metrics import normalized_error_pct
from dadbench.model.regressors import REGRESSORS, RFFRidge, make_regressor

SIGMA_GRID = (0.25, 0.5, 1.0, 2.0, 4.0)  # times sqrt(d)
ALPHA_GRID = (1e-8, 1e-6, 1e-4, 1e-2)
TUNE_CRITERIA = ("one-step-cv", "multi-step-val", "none")


def trajectory_folds(K: int, n_folds: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Split trajectory indices 0..K-1 into ``n_folds`` folds at random.

    Parameters
    ----------
    K : int
        Number of trajectories.
    n_folds : int
        Folds (clipped to 2..K).
    rng : numpy.random.Generator
        Draws the permutation.

    Returns
    -------
    list of int arrays
        Sorted indices of each fold.
    """
    n_folds = max(2, min(n_folds, K))
    return [np.sort(f) for f in np.array_split(rng.permutation(K), n_folds)]


def tune_rff(train: np.ndarray, *, target: str = "next", criterion: str = "one-step-cv",
             val: np.ndarray | None = None, fixed: dict | None = None, n_folds: int = 3,
             random_state: int = 0, bounds=None, sigmas=None, alphas=None,
             train_inputs=None, val_inputs=None):
    """Grid-search sigma and alpha of :class:`RFFRidge`.

    Parameters
    ----------
    train : (K, T, d) array
        Training trajectories (observations).
    target : {"next", "delta"}
        The regression target.
    criterion : {"one-step-cv", "multi-step-val"}
        The selection criterion (module docstring).
    val : (K_val, T, d) array or None
        Validation trajectories (needed by ``"multi-step-val"``).
    fixed : dict or None
        RFFRidge parameters given by the user; ``sigma`` / ``alpha`` found there are not
        searched.
    n_folds : int
        Folds of ``"one-step-cv"``, split by trajectory.
    random_state : int
        Seeds the features and the folds.
    bounds : (lo, hi) or None
        Divergence bound box of the validation rollouts.
    sigmas : list of float or None
        The sigma grid in units of ``sqrt(d)`` (default ``SIGMA_GRID``).
    alphas : list of float or None
        The alpha grid (default ``ALPHA_GRID``).
    train_inputs : (K, T-1, n_u) array or None
        Exogenous inputs of a controlled task (the regressor input is then ``[x, u]``).
    val_inputs : (K_val, T-1, n_u) array or None
        The validation trajectories' inputs.

    Returns
    -------
    best : dict
        ``sigma`` and ``alpha``.
    table : list of dict
        One per grid point, with its score.

    Raises
    ------
    ValueError
        An unknown criterion, or ``"multi-step-val"`` without validation trajectories.
    """
    fixed = dict(fixed or {})
    K, T = train.shape[:2]
    X, Xn = one_step_pairs(train, train_inputs)
    d = X.shape[1]  # the regressor's input width, d + n_u
    sig_grid = [fixed["sigma"]] if "sigma" in fixed else [
        s * np.sqrt(d) for s in (sigmas or SIGMA_GRID)]
    alp_grid = [fixed["alpha"]] if "alpha" in fixed else list(alphas or ALPHA_GRID)
    ctor = {k: v for k, v in fixed.items() if k not in ("sigma", "alpha")}
    ctor.setdefault("random_state", random_state)
    Y = make_targets(X, Xn, target)
    table = []
    if criterion == "one-step-cv":
        rng = seeding.rng(random_state, "tuning", "folds")
        folds = trajectory_folds(K, n_folds, rng)
        rows_of = [(f[:, None] * (T - 1) + np.arange(T - 1)).ravel() for f in folds]
    for sigma in sig_grid:
        reg = RFFRidge(sigma=float(sigma), alpha=float(alp_grid[0]), **ctor)
        reg._init_map(X)
        if criterion == "one-step-cv":
            terms = [reg.accumulate(X[r], Y[r]) + (len(r),) for r in rows_of]
            G = sum(t[0] for t in terms)
            B = sum(t[1] for t in terms)
            n = sum(t[3] for t in terms)
            for alpha in alp_grid:
                losses = []
                for Gf, Bf, yyf, nf in terms:
                    C = reg.solve(G - Gf, B - Bf, n - nf, alpha)
                    losses.append(reg.loss_from_terms(C, Gf, Bf, yyf, nf))
                table.append({"sigma": float(sigma), "alpha": float(alpha),
                              "score": float(np.mean(losses)), "criterion": criterion})
        elif criterion == "multi-step-val":
            if val is None:
                raise ValueError("multi-step-val tuning needs validation trajectories")
            G, B, _ = reg.accumulate(X, Y)
            reg._single_output_ = False
            for alpha in alp_grid:
                reg.coef_ = reg.solve(G, B, len(X), alpha)
                model = DynamicsModel(reg, target=target, bounds=bounds,
                                      n_inputs=X.shape[1] - Xn.shape[1])
                score = normalized_error_pct(model.simulate(val, val_inputs).states, val)
                table.append({"sigma": float(sigma), "alpha": float(alpha),
                              "score": float(score), "criterion": criterion})
        else:
            raise ValueError(f"unknown tuning criterion {criterion!r}")
    best = min(table, key=lambda r: (r["score"], -r["sigma"], r["alpha"]))
    return {"sigma": best["sigma"], "alpha": best["alpha"]}, table


# -- any base that declares its grid -----------------------------------------------------
def grid_points(grid: dict[str, list]) -> list[dict]:
    """The grid's points, the last name varying fastest.

    Parameters
    ----------
    grid : dict
        Name -> list of values.

    Returns
    -------
    list of dict
    """
    names = list(grid)
    return [dict(zip(names, vals, strict=True)) for vals in itertools.product(
        *(grid[n] for n in names))]


def tune_grid(base: str, train: np.ndarray, *, target: str = "next",
              criterion: str = "one-step-cv", val: np.ndarray | None = None,
              fixed: dict | None = None, n_folds: int = 3, random_state: int = 0,
              bounds=None, grid: dict | None = None, train_inputs=None, val_inputs=None):
    """Grid-search the parameters a base regressor declares, as :func:`tune_rff` does RFF's.

    The grid is its ``tuning_grid`` classmethod, e.g. SINDy's threshold x degree.
    ``"one-step-cv"``: the one-step squared loss (summed over outputs, mean over rows)
    of a fit on the other folds, mean over ``n_folds`` folds split **by trajectory**
    (:func:`trajectory_folds`); ``"multi-step-val"``: a fit on all training pairs, rolled
    out on the validation trajectories (normalized multi-step error, %). Each point is a
    plain fit of the base, so a grid costs ``n_folds`` fits per point, unless the base's
    class has ``grid_fitter(X, Y, fit_rows, points=, fixed=)``: it returns the fits
    ``fitted(point, k)`` on the rows ``fit_rows[k]``, sharing work across points (SINDy:
    one Gram per fold), or ``None`` for the plain fits.

    Parameters
    ----------
    base : str
        A registered base name whose class has ``tuning_grid``.
    train : (K, T, d) array
        Training trajectories.
    target : {"next", "delta"}
        The regression target.
    criterion : {"one-step-cv", "multi-step-val"}
        The selection criterion.
    val : (K_val, T, d) array or None
        Validation trajectories (needed by ``"multi-step-val"``).
    fixed : dict or None
        The base parameters given by the user; names found there are not searched.
    n_folds : int
        Folds of ``"one-step-cv"``.
    random_state : int
        Seeds the base and the folds.
    bounds : (lo, hi) or None
        Divergence bound box of the validation rollouts.
    grid : dict or None
        Replaces the declared grid (name -> values).
    train_inputs : (K, T-1, n_u) array or None
        Exogenous inputs of a controlled task.
    val_inputs : (K_val, T-1, n_u) array or None
        The validation trajectories' inputs.

    Returns
    -------
    best : dict
        The chosen point (ties: the first in grid order); ``{}`` when ``fixed`` holds
        every name of the grid.
    table : list of dict
        One per grid point, with its score (``[]`` then).

    Raises
    ------
    ValueError
        An unknown criterion, or ``"multi-step-val"`` without validation trajectories.
    """
    fixed = dict(fixed or {})
    K, T = train.shape[:2]
    X, Xn = one_step_pairs(train, train_inputs)
    Y = make_targets(X, Xn, target)
    if grid is None:
        n_rows = len(X)
        if criterion == "one-step-cv":  # the smallest training fold
            n_rows = (K - -(-K // max(2, min(n_folds, K)))) * (T - 1)
        grid = REGRESSORS.get(base).tuning_grid(n_columns=X.shape[1], n_rows=n_rows,
                                                fixed=fixed)
    grid = {k: list(v) for k, v in grid.items() if k not in fixed}
    if not grid:  # everything fixed: nothing to search
        return {}, []
    points = grid_points(grid)
    if criterion == "one-step-cv":
        folds = trajectory_folds(K, n_folds, seeding.rng(random_state, "tuning", "folds"))
        rows_of = [(f[:, None] * (T - 1) + np.arange(T - 1)).ravel() for f in folds]
        fit_rows = [np.setdiff1d(np.arange(len(X)), r) for r in rows_of]
    elif criterion == "multi-step-val":
        if val is None:
            raise ValueError("multi-step-val tuning needs validation trajectories")
        fit_rows = [slice(None)]
    else:
        raise ValueError(f"unknown tuning criterion {criterion!r}")
    # a base may share work across the points' fits (SINDy: one Gram per row set)
    sharer = getattr(REGRESSORS.get(base), "grid_fitter", None) if base in REGRESSORS else None
    shared = sharer(X, Y, fit_rows, points=points, fixed=fixed) if sharer else None

    def fitted(point, k):
        """The base at ``point`` fit on the rows ``fit_rows[k]``."""
        if shared is not None:
            return shared(point, k)
        reg = make_regressor(base, {**fixed, **point}, random_state=random_state)
        return reg.fit(X[fit_rows[k]], Y[fit_rows[k]])

    table = []
    for point in points:
        if criterion == "one-step-cv":
            losses = []
            for k, r in enumerate(rows_of):
                with np.errstate(all="ignore"):
                    P = np.asarray(fitted(point, k).predict(X[r])).reshape(Y[r].shape)
                    loss = float(np.mean(np.sum((P - Y[r]) ** 2, axis=1)))
                losses.append(loss if np.isfinite(loss) else float("inf"))
            score = float(np.mean(losses))
        else:
            model = DynamicsModel(fitted(point, 0), target=target, bounds=bounds,
                                  n_inputs=X.shape[1] - Xn.shape[1])
            score = normalized_error_pct(model.simulate(val, val_inputs).states, val)
        table.append({**point, "score": float(score), "criterion": criterion})
    best = min(range(len(table)), key=lambda i: (table[i]["score"], i))
    return dict(points[best]), table
