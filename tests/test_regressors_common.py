"""scikit-learn's estimator checks on the built-in base regressors, and the tuning
search's fold subtraction against plain per-fold refits."""

import numpy as np
import pytest
from reference import ridge_solve
from sklearn.utils.estimator_checks import parametrize_with_checks

from dadbench.model.dynamics import make_targets, one_step_pairs
from dadbench.model.regressors import LinearRidge, RFFRidge
from dadbench.model.tuning import trajectory_folds, tune_rff

#: No expected failures: both pass every check of ``parametrize_with_checks`` (sigma is in
#: standardized units: the small map needs a wider kernel to fit the checks' 10-d data).
EXPECTED_FAILED: dict[str, str] = {}


@parametrize_with_checks([RFFRidge(n_features=50, sigma=3.0), LinearRidge()],
                         expected_failed_checks=lambda est: EXPECTED_FAILED)
def test_sklearn_compatible_regressor(estimator, check):
    check(estimator)


@pytest.mark.parametrize("target", ["next", "delta"])
def test_one_step_cv_equals_a_refit_per_fold(target):
    """``tune_rff``'s one-step CV subtracts each fold's normal-equation terms from the
    whole; a plain refit on the other folds, scored on the fold, gives the same table."""
    rng = np.random.default_rng(0)
    K, T, d = 9, 12, 2
    train = np.cumsum(0.3 * rng.normal(size=(K, T, d)), axis=1)
    sigmas, alphas = (0.5, 2.0), (1e-6, 1e-2)
    best, table = tune_rff(train, target=target, sigmas=sigmas, alphas=alphas,
                           fixed={"n_features": 20}, random_state=3)
    X, Xn = one_step_pairs(train)
    Y = make_targets(X, Xn, target)
    folds = trajectory_folds(K, 3, np.random.default_rng(3 + 7919))
    rows = [(f[:, None] * (T - 1) + np.arange(T - 1)).ravel() for f in folds]
    ref = []
    for s in sigmas:
        # the search's feature map: standardized on all rows, then per fold a dense
        # ridge solve on the other folds' features and the fold's mean squared residual
        reg = RFFRidge(n_features=20, sigma=s * np.sqrt(d), random_state=3)
        reg._init_map(X)
        P = reg.features(X)
        for a in alphas:
            losses = []
            for r in rows:
                rest = np.setdiff1d(np.arange(len(X)), r)
                C = ridge_solve(P[rest], Y[rest], a)
                losses.append(np.mean(np.sum((P[r] @ C - Y[r]) ** 2, axis=1)))
            ref.append(np.mean(losses))
    got = [row["score"] for row in table]
    np.testing.assert_allclose(got, ref, rtol=1e-6)
    i = int(np.argmin(ref))
    assert best == {"sigma": table[i]["sigma"], "alpha": table[i]["alpha"]}
