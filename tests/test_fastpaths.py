"""Fast paths equal plain references.

Covered elsewhere, not repeated here: float32 trig features against float64 features
(tests/test_rff.py, atol 1e-6), incremental ridge against a direct solve on the stacked
data (tests/test_rff.py), ``mujoco.rollout`` generation against an ``mj_step`` loop
(tests/test_simulate.py), and ``mujoco.batch`` closed-loop generation against its plain
loop (tests/test_helicopter.py).

Documented tolerances:

* float32 trig: features within 1e-6 absolute of float64 trig (entries are O(1/sqrt(m)));
  ridge weights within 1e-5 relative and predictions within 1e-6 relative of a fit on
  float64 features (ridge penalty 1e-6 here; a smaller penalty amplifies the difference).
* blocked Gram accumulation and blocked prediction: equal to the one-shot products up to
  summation order, 1e-12 relative.
* batched rollout: equal to the one-row-at-a-time reference to 1e-12 relative (BLAS may
  round a batch and a single row differently in the last bit); divergence steps exactly.
* fused DaD iteration (``dad_terms``): the normal-equation terms of ``dad_pairs`` +
  ``accumulate`` up to summation order (1e-10 relative), the same pair and divergence
  counts; a DaD fit on it equals the plain fit's weights to 1e-8 relative.
"""

import numpy as np
import pytest
from reference import ridge_solve

from dadbench.model import regressors
from dadbench.model.dynamics import DynamicsModel
from dadbench.model.regressors import LinearRidge, RFFRidge
from dadbench.model.rollout import data_bounds, rollout, rollout_plain


def _data(n, d=4, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    Y = np.tanh(X @ rng.normal(size=(d, d))) + 0.01 * rng.normal(size=(n, d))
    return X, Y


def _float64_features(reg, X):
    proj = ((X - reg.mean_) / reg.scale_) @ reg.omega_
    trig = np.hstack([np.cos(proj), np.sin(proj)]) / np.sqrt(proj.shape[1])
    return np.hstack([trig, np.ones((len(X), 1))])


# -- float32 trig ------------------------------------------------------------------------
def test_float32_trig_weights_and_predictions_match_float64():
    X, Y = _data(6000)
    reg = RFFRidge(n_features=300, sigma=2.0, alpha=1e-6, random_state=0).fit(X, Y)
    P64 = _float64_features(reg, X)
    np.testing.assert_array_equal(P64[:, -1], 1.0)
    C64 = ridge_solve(P64, Y, reg.alpha)
    rel_w = np.linalg.norm(reg.coef_ - C64) / np.linalg.norm(C64)
    assert rel_w < 1e-5
    Xt, _ = _data(500, seed=3)
    pred64 = _float64_features(reg, Xt) @ C64
    rel_p = np.abs(reg.predict(Xt) - pred64).max() / np.abs(pred64).max()
    assert rel_p < 1e-6
    # and the float32 path is really used: it differs from float64 trig in the last bits
    assert not np.array_equal(reg.features(X[:100]), P64[:100])


def test_raw_features_are_float64_of_float32_trig_and_features_divide_the_gain():
    X, Y = _data(700)
    reg = RFFRidge(n_features=50, random_state=1)
    reg._init_map(X)
    Z = (X - reg.mean_) / reg.scale_
    proj = (Z @ reg.omega_).astype(np.float32)
    raw_ref = np.hstack([np.cos(proj).astype(np.float64), np.sin(proj).astype(np.float64)])
    R = reg.raw_features(X)
    np.testing.assert_array_equal(R[:, :-1], raw_ref)
    np.testing.assert_array_equal(R[:, -1], np.sqrt(50))
    assert reg.gain == np.sqrt(50)
    P = reg.features(X)
    np.testing.assert_array_equal(P[:, :-1], raw_ref * (1.0 / np.sqrt(50)))
    np.testing.assert_array_equal(P[:, -1], 1.0)
    buf = np.full((700, 101), np.nan)
    out = reg.features(X, out=buf)
    assert out is buf
    np.testing.assert_array_equal(buf, P)
    # the weights for raw features give the same predictions as the weights for features
    reg = RFFRidge(n_features=50, random_state=1).fit(X, Y)
    np.testing.assert_allclose(reg.raw_features(X) @ reg.raw_coef(),
                               reg.features(X) @ reg.coef_, rtol=1e-12, atol=1e-12)


# -- blocked Gram accumulation and prediction --------------------------------------------
@pytest.mark.parametrize("cls", [RFFRidge, LinearRidge])
def test_blocked_gram_equals_one_shot_product(cls, monkeypatch):
    monkeypatch.setattr(regressors, "GRAM_CHUNK", 300)  # many blocks and a ragged last one
    X, Y = _data(1000)
    reg = cls(n_features=40) if cls is RFFRidge else cls()
    reg._init_map(X)
    G, B, yy = reg.accumulate(X, Y)
    P = reg.features(X)
    np.testing.assert_allclose(G, P.T @ P, rtol=1e-12, atol=1e-12 * np.abs(G).max())
    np.testing.assert_allclose(B, P.T @ Y, rtol=1e-12, atol=1e-12 * np.abs(B).max())
    np.testing.assert_allclose(yy, np.sum(Y * Y), rtol=1e-12)
    np.testing.assert_array_equal(G, G.T)


@pytest.mark.parametrize("n", [1, 999, 2500])
def test_blocked_predict_equals_one_shot(n, monkeypatch):
    monkeypatch.setattr(regressors, "_PREDICT_CHUNK", 1000)
    X, Y = _data(3000)
    reg = RFFRidge(n_features=50, sigma=2.0, random_state=0).fit(X, Y)
    Xt = X[:n] + 0.1
    ref = reg.features(Xt) @ reg.coef_
    np.testing.assert_allclose(reg.predict(Xt), ref, rtol=1e-12, atol=1e-12)
    single = RFFRidge(n_features=50, sigma=2.0, random_state=0).fit(X, Y[:, 0])
    assert single.predict(Xt).shape == (n,)


# -- batched rollout ---------------------------------------------------------------------
class _Nonlinear:
    """A one-step model whose rows leave the bound box (or turn NaN) at different steps."""

    def predict(self, X):
        Y = 1.3 * X + 0.2 * np.sin(3.0 * X[:, ::-1])
        Y[np.abs(X[:, 0]) > 40.0, 1] = np.nan
        return Y


@pytest.mark.parametrize("bounded", [True, False])
def test_batched_rollout_equals_plain(bounded):
    rng = np.random.default_rng(0)
    x0 = rng.normal(size=(37, 3)) * np.linspace(0.01, 3.0, 37)[:, None]
    bounds = (np.full(3, -25.0), np.full(3, 25.0)) if bounded else None
    model = _Nonlinear()
    out = np.full((37, 13, 3), np.nan)
    fast = rollout(model.predict, x0, 12, bounds=bounds, out=out)
    plain = rollout_plain(model.predict, x0, 12, bounds=bounds)
    assert fast.states is out  # the preallocated buffer is filled, not replaced
    np.testing.assert_array_equal(fast.diverged_at, plain.diverged_at)
    np.testing.assert_allclose(fast.states, plain.states, rtol=1e-12, atol=0)
    # the case mix is real: some rows diverge, at different steps, some never
    steps = set(fast.diverged_at.tolist())
    assert -1 in steps and len(steps) >= 3


def test_rff_model_rollout_equals_plain():
    X, _ = _data(2000, d=3)
    trajs = np.cumsum(0.1 * X.reshape(40, 50, 3), axis=1)
    Xin, Xn = trajs[:, :-1].reshape(-1, 3), trajs[:, 1:].reshape(-1, 3)
    reg = RFFRidge(n_features=60, sigma=3.0, alpha=1e-6, random_state=0).fit(Xin, Xn)
    model = DynamicsModel(reg, target="next", bounds=data_bounds(trajs, factor=0.5))
    fast = model.rollout(trajs[:, 0], 49)
    plain = rollout_plain(model.predict, trajs[:, 0], 49, bounds=model.bounds)
    np.testing.assert_array_equal(fast.diverged_at, plain.diverged_at)
    np.testing.assert_allclose(fast.states, plain.states, rtol=1e-12, atol=1e-12)


# -- fused DaD iteration ------------------------------------------------------------------
def _dad_case(target, controlled, seed=0):
    rng = np.random.default_rng(seed)
    K, T, d = 23, 17, 3
    trajs = np.cumsum(0.2 * rng.normal(size=(K, T, d)), axis=1)
    U = rng.normal(size=(K, T - 1, 2)) if controlled else None
    Xin = trajs[:, :-1].reshape(-1, d)
    if controlled:
        Xin = np.hstack([Xin, U.reshape(-1, 2)])
    Y = trajs[:, 1:].reshape(-1, d)
    if target == "delta":
        Y = Y - trajs[:, :-1].reshape(-1, d)
    reg = RFFRidge(n_features=40, sigma=1.5, alpha=1e-3, random_state=seed).fit(Xin, Y)
    # a tight bound box, so that some rollouts diverge at different steps
    model = DynamicsModel(reg, target=target, bounds=data_bounds(trajs, factor=0.4),
                          n_inputs=2 if controlled else 0)
    return model, trajs, U


@pytest.mark.parametrize("target, controlled", [("next", False), ("delta", False),
                                                ("next", True)])
@pytest.mark.parametrize("cfg", [dict(starts="every", horizon=3),
                                 dict(starts="every", stride=2, horizon=None),
                                 dict(starts="first", horizon=None)])
def test_fused_dad_iteration_equals_pairs_then_accumulate(target, controlled, cfg,
                                                          monkeypatch):
    from dadbench.learners.dad import dad_pairs, dad_terms
    from dadbench.model.dynamics import make_targets

    monkeypatch.setattr(regressors, "GRAM_CHUNK", 50)  # many start blocks, a ragged last one
    model, trajs, U = _dad_case(target, controlled)
    reg = model.regressor
    Xh, Xn, info = dad_pairs(model, trajs, inputs=U, **cfg)
    G0, B0, yy0 = reg.accumulate(Xh, make_targets(Xh, Xn, target))
    G, B, yy, n, finfo = dad_terms(model, trajs, inputs=U, **cfg)
    assert n == len(Xh) == info["added"] == finfo["added"]
    assert finfo == info
    np.testing.assert_allclose(G, G0, rtol=1e-10, atol=1e-10 * np.abs(G0).max())
    np.testing.assert_allclose(B, B0, rtol=1e-10, atol=1e-10 * np.abs(B0).max())
    np.testing.assert_allclose(yy, yy0, rtol=1e-10)
    np.testing.assert_array_equal(G, G.T)
    if cfg["starts"] == "every":
        assert 0 < info["diverged_rollouts"] < info["starts"]  # the divergence bookkeeping is exercised


@pytest.mark.parametrize("controlled", [False, True])
def test_dad_fit_on_fused_path_equals_plain_path(controlled):
    from dadbench.learners import DaD

    rng = np.random.default_rng(1)
    K, T, d = 30, 20, 3
    trajs = np.cumsum(0.2 * rng.normal(size=(K, T, d)), axis=1)
    U = rng.normal(size=(K, T - 1, 1)) if controlled else None
    kw = dict(train_inputs=None if U is None else U[:20],
              val_inputs=None if U is None else U[20:])
    fits = {}
    for fused in (True, False):
        fits[fused] = DaD(iterations=3, solver="fused" if fused else "pairs",
                          base_params={"n_features": 40, "sigma": 2.0, "alpha": 1e-4}).fit(
            trajs[:20], trajs[20:], **kw)
    a, b = fits[True], fits[False]
    wa, wb = a.model_.regressor.coef_, b.model_.regressor.coef_
    assert np.linalg.norm(wa - wb) / np.linalg.norm(wb) < 1e-8
    assert a.best_iteration_ == b.best_iteration_
    for ha, hb in zip(a.history_, b.history_, strict=True):
        assert ha["added"] == hb["added"] and ha["aggregate_size"] == hb["aggregate_size"]
        assert ha.get("diverged_rollouts") == hb.get("diverged_rollouts")
        np.testing.assert_allclose(ha["val_nrmse_pct"], hb["val_nrmse_pct"], rtol=1e-8)
    # the last iterate (not just the selected one) agrees too
    assert a.history_[-1]["aggregate_size"] > a.history_[0]["aggregate_size"]


@pytest.mark.parametrize("target, controlled, bounded", [
    ("next", False, True), ("delta", False, True), ("next", True, True),
    ("delta", True, False)])
def test_bptt_fast_loss_grad_equals_the_plain_loop(target, controlled, bounded):
    """The optimizer's blocked, fused BPTT objective and gradient equal the plain
    step-by-step loop (the diagnostics path) to summation-order rounding, with clipping
    active on some rows, over several blocks and a ragged last one."""
    from dadbench.learners import bptt
    from dadbench.learners.windows import window_inputs, windows

    rng = np.random.default_rng(5)
    K, T, d, n_u = 9, 17, 3, (2 if controlled else 0)
    trajs = np.cumsum(0.1 * rng.standard_normal((K, T, d)), axis=1)
    U = rng.uniform(-1, 1, (K, T - 1, n_u)) if controlled else None
    X, Xn = trajs[:, :-1].reshape(-1, d), trajs[:, 1:].reshape(-1, d)
    Xin = X if U is None else np.concatenate([X, U.reshape(-1, n_u)], axis=1)
    reg = RFFRidge(n_features=24, sigma=2.0, alpha=1e-3, random_state=1).fit(
        Xin, Xn - X if target == "delta" else Xn)
    lo, hi = data_bounds(trajs)
    bounds = (lo, 0.5 * (lo + hi)) if bounded else None  # clips a good share of the rows
    fwd = bptt.RFFRollout(reg, target=target, bounds=bounds, trig_dtype=np.float32)
    X0, Y, mask, H = windows(trajs, horizon=4)
    Uw = window_inputs(U, horizon=4)
    assert len(X0) > 2 * bptt._FAST_CHUNK and len(X0) % bptt._FAST_CHUNK
    W = reg.coef_ + 0.05 * rng.standard_normal(reg.coef_.shape)
    w = 1.0 / mask.sum()
    L_fast, G_fast, none = fwd.loss_grad(W, X0, Y, mask, weight=w, U=Uw)
    L_ref, G_ref, none_ref = fwd.loss_grad(W, X0, Y, mask, weight=w, U=Uw, fast=False)
    L_diag, G_diag, diag = fwd.loss_grad(W, X0, Y, mask, weight=w, U=Uw, diagnostics=True)
    assert none is None is none_ref and diag is not None
    assert (L_diag, G_diag.tobytes()) == (L_ref, G_ref.tobytes())  # the same plain loop
    assert L_fast == pytest.approx(L_ref, rel=1e-12)
    np.testing.assert_allclose(G_fast, G_ref, rtol=0, atol=1e-11 * np.abs(G_ref).max())


def _linearised_solve_plain(reg, ro, X0, Y, mask, *, target, U=None):
    """Step 3 of lagged-error in one shot: np.cumsum of the features, boolean indexing."""
    from dadbench.model.dynamics import model_input
    from dadbench.model.rollout import held_steps

    N, H1, d = ro.states.shape
    H = H1 - 1
    keep = mask & ~held_steps(ro.diverged_at, H)
    S = ro.states[:, :H].reshape(-1, d)
    Z = S if U is None else model_input(S, U.reshape(-1, U.shape[-1]))
    F = reg.features(Z).reshape(N, H, -1)
    if target == "delta":
        F = np.cumsum(F, axis=1)
        T_ = Y - X0[:, None, :]
    else:
        T_ = Y
    Psi, Tk = F[keep], T_[keep]
    return reg.solve(Psi.T @ Psi, Psi.T @ Tk, len(Psi))


@pytest.mark.parametrize("target", ["delta", "next"])
@pytest.mark.parametrize("diverging", [False, True])
def test_lagged_error_linearised_solve_equals_plain(target, diverging):
    """The blocked solve (in-place cumulative sums, views where every step is kept)
    equals the one-shot plain solve bit for bit, in one block (all rows kept or some
    dropped by divergence)."""
    from dadbench.learners.lagged_error import linearised_solve
    from dadbench.learners.windows import windows

    rng = np.random.default_rng(2)
    trajs = np.cumsum(0.1 * rng.standard_normal((6, 12, 3)), axis=1)
    X, Xn = trajs[:, :-1].reshape(-1, 3), trajs[:, 1:].reshape(-1, 3)
    reg = RFFRidge(n_features=16, sigma=2.0, alpha=1e-4, random_state=0).fit(
        X, Xn - X if target == "delta" else Xn)
    lo, hi = data_bounds(trajs)
    bounds = (lo, 0.6 * lo + 0.4 * hi) if diverging else None
    X0, Y, mask, H = windows(trajs, horizon=4)
    model = DynamicsModel(reg, target=target, bounds=bounds)
    ro = model.rollout(X0, H)
    assert (ro.diverged_at >= 0).any() == diverging
    got = linearised_solve(reg, ro, X0, Y, np.ones_like(mask) if not diverging else mask,
                           target=target)
    ref = _linearised_solve_plain(reg, ro, X0, Y, np.ones_like(mask) if not diverging
                                  else mask, target=target)
    np.testing.assert_array_equal(got, ref)
