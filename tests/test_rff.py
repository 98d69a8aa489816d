"""RFF ridge: incremental normal equations equal a direct solve on the stacked data."""

import numpy as np
from reference import ridge_solve

from dadbench.model.regressors import LinearRidge, RFFRidge

_MIX = np.random.default_rng(123).normal(size=(3, 3))


def _data(n, d=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    Y = np.sin(X) @ _MIX[:d, :d] + 0.01 * rng.normal(size=(n, d))
    return X, Y


def test_incremental_equals_direct_solve_on_stacked_data():
    X1, Y1 = _data(3000, seed=1)
    X2, Y2 = _data(20000, seed=2)  # > one chunk, so chunking is exercised
    X3, Y3 = _data(777, seed=3)
    reg = RFFRidge(n_features=200, sigma=1.5, alpha=1e-4, random_state=0).fit(X1, Y1)
    reg.partial_fit(X2, Y2).partial_fit(X3, Y3)
    X, Y = np.vstack([X1, X2, X3]), np.vstack([Y1, Y2, Y3])
    C = ridge_solve(reg.features(X), Y, reg.alpha)
    rel = np.linalg.norm(reg.coef_ - C) / np.linalg.norm(C)
    assert rel < 1e-8
    assert reg.n_samples_ == len(X)
    # the loss from normal-equation terms equals the loss from a pass over the data
    direct_loss = np.mean(np.sum((reg.features(X) @ reg.coef_ - Y) ** 2, axis=1))
    np.testing.assert_allclose(reg.training_loss(), direct_loss, rtol=1e-8)


def test_float32_trig_matches_float64_features():
    X, _ = _data(500)
    reg = RFFRidge(n_features=300, sigma=1.0, random_state=0)
    reg._init_map(X)
    P = reg.features(X)
    Z = (X - reg.mean_) / reg.scale_
    proj = Z @ reg.omega_
    ref = np.hstack([np.cos(proj), np.sin(proj)]) / np.sqrt(300)
    np.testing.assert_allclose(P[:, :-1], ref, atol=1e-6)
    np.testing.assert_array_equal(P[:, -1], 1.0)


def test_rff_fits_a_smooth_function_and_random_state_matters():
    X, Y = _data(4000)
    a = RFFRidge(n_features=300, sigma=2.0, alpha=1e-6, random_state=0).fit(X, Y)
    b = RFFRidge(n_features=300, sigma=2.0, alpha=1e-6, random_state=0).fit(X, Y)
    c = RFFRidge(n_features=300, sigma=2.0, alpha=1e-6, random_state=1).fit(X, Y)
    Xt, Yt = _data(500, seed=9)
    err = np.sqrt(np.mean((a.predict(Xt) - Yt) ** 2)) / Yt.std()
    assert err < 0.1
    np.testing.assert_array_equal(a.coef_, b.coef_)
    assert not np.array_equal(a.coef_, c.coef_)


def test_linear_ridge_recovers_linear_map():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(4, 4))
    X = rng.normal(size=(2000, 4))
    reg = LinearRidge(alpha=1e-10).fit(X, X @ A.T + 0.5)
    np.testing.assert_allclose(reg.predict(X[:5]), X[:5] @ A.T + 0.5, atol=1e-6)
