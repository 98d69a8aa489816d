"""The trajectory model against plain references: a linear system's closed form, a
per-trajectory loop, the runner's scoring."""

import json

import numpy as np
import pytest
from _cli_helper import run_cli as _cli

from dadbench.learners import make_learner
from dadbench.learners.trial import trial_inputs
from dadbench.model.metrics import evaluate
from dadbench.model.trajectory_model import (
    TrajectoryModel,
    trajectory_features,
    trajectory_pairs,
)


class PerStepLinear:
    """A test base: one least-squares map [x_0, u-columns] -> target per value of t (the
    column after the d state columns). Exact for a linear system at every t."""

    def __init__(self, d):
        self.d = d

    def fit(self, X, Y):
        self.W_ = {}
        for t in np.unique(X[:, self.d]):
            r = X[:, self.d] == t
            A = np.delete(X[r], self.d, axis=1)
            self.W_[float(t)] = np.linalg.lstsq(A, Y[r], rcond=None)[0]
        return self

    def predict(self, X):
        out = np.empty((len(X), self.W_[1.0].shape[1]))
        for t, W in self.W_.items():
            r = X[:, self.d] == t
            out[r] = np.delete(X[r], self.d, axis=1) @ W
        return out


def _linear_system(K=40, T=9, d=3, n_u=0, seed=0):
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((d, d)))
    A = 0.9 * Q
    B = rng.standard_normal((d, n_u))
    U = trial_inputs(K, T, n_u, seed=seed + 1)
    X = np.empty((K, T, d))
    X[:, 0] = rng.standard_normal((K, d))
    for t in range(1, T):
        X[:, t] = X[:, t - 1] @ A.T + (0 if U is None else U[:, t - 1] @ B.T)
    return X, U, A, B


@pytest.mark.parametrize("n_u", [0, 2])
@pytest.mark.parametrize("starts", ["first", "every"])
def test_linear_system_recovers_the_closed_form(n_u, starts):
    train, U, A, B = _linear_system(n_u=n_u)
    test, Ut, _, _ = _linear_system(K=6, n_u=n_u, seed=9)
    est = make_learner("trajectory", base=PerStepLinear(3), tune="none", starts=starts)
    est.fit(train, train, **({} if U is None else {"train_inputs": U, "val_inputs": U}))
    T = test.shape[1]
    closed = np.empty_like(test)  # x_t = A^t x_0 + sum_j A^(t-1-j) B u_j
    closed[:, 0] = test[:, 0]
    for t in range(1, T):
        x = test[:, 0] @ np.linalg.matrix_power(A, t).T
        for j in range(t if n_u else 0):
            x = x + Ut[:, j] @ (np.linalg.matrix_power(A, t - 1 - j) @ B).T
        closed[:, t] = x
    np.testing.assert_allclose(est.simulate(test, Ut).states, closed, atol=1e-8)


def test_batched_prediction_equals_a_per_trajectory_loop():
    train, U, _, _ = _linear_system(n_u=1, T=8)
    est = make_learner("trajectory", base="rff", base_params={"n_features": 30},
                       tune="none").fit(train, None, train_inputs=U)
    m = est.model_
    K, T, d = train.shape
    got = m.simulate(train, U).states
    for k in range(K):
        for t in range(1, T):
            row = trajectory_features(train[k, :1], np.array([t]), U[k:k + 1, :t], T - 1)
            np.testing.assert_allclose(got[k, t], m.regressor.predict(row)[0], rtol=1e-10,
                                       atol=1e-12)
    # the one-step prediction is f(x, 1, u)
    np.testing.assert_allclose(m.predict(train[:, 0], U[:, 0]), got[:, 1], rtol=1e-12)


def test_beyond_the_horizon_it_restarts_from_its_own_prediction():
    train, U, _, _ = _linear_system(n_u=1, T=6)
    est = make_learner("trajectory", base="linear", tune="none").fit(train, None,
                                                                   train_inputs=U)
    m = est.model_
    x0 = train[:3, 0]
    V = np.random.default_rng(0).standard_normal((3, 8, 1))
    long = m.rollout(x0, 8, inputs=V).states
    first = m.rollout(x0, 5, inputs=V[:, :5]).states
    second = m.rollout(first[:, -1], 3, inputs=V[:, 5:]).states
    np.testing.assert_allclose(long, np.concatenate([first, second[:, 1:]], axis=1))


def test_pairs_from_every_start():
    train, U, _, _ = _linear_system(K=3, T=5, n_u=1)
    X, x0, xt, traj = trajectory_pairs(train, U, starts=np.arange(4), horizon=4)
    assert len(X) == 3 * (4 + 3 + 2 + 1) and X.shape[1] == 3 + 1 + 4
    # row (k=1, s=2, t=2): x_2 -> x_4 with u_2, u_3 then zeros
    i = np.flatnonzero((traj == 1) & (X[:, 3] == 2))[2]  # after s=0 and s=1
    np.testing.assert_array_equal(x0[i], train[1, 2])
    np.testing.assert_array_equal(xt[i], train[1, 4])
    np.testing.assert_array_equal(X[i, 4:], [U[1, 2, 0], U[1, 3, 0], 0, 0])


def test_divergence_holds_the_last_in_bound_state():
    train, _, _, _ = _linear_system(T=6)
    est = make_learner("trajectory", base="linear", tune="none").fit(train)
    m = est.model_
    bad = TrajectoryModel(m.regressor, horizon=m.horizon, bounds=(np.full(3, -0.5),
                                                                    np.full(3, 0.5)))
    ro = bad.rollout(train[:, 0], 5)
    for k in np.flatnonzero(ro.diverged_at >= 0):
        s = ro.diverged_at[k]
        assert np.all(ro.states[k, s:] == ro.states[k, s - 1])
    assert ro.diverged.any()


def test_scored_by_the_shared_evaluate_and_tuned_on_its_own_pairs():
    train, U, _, _ = _linear_system(n_u=1, T=8)
    val, Uv, _, _ = _linear_system(K=10, n_u=1, T=8, seed=4)
    est = make_learner("trajectory", base_params={"n_features": 20}).fit(
        train, val, train_inputs=U, val_inputs=Uv)
    assert est.tuning_["criterion"] == "one-step-cv" and len(est.tuning_["table"]) == 24
    assert est.base_params_["sigma"] == est.tuning_["best"]["sigma"]
    m = evaluate(est, val, inputs=Uv)
    assert m["nrmse_pct"] == pytest.approx(est.history_[0]["val_nrmse_pct"])
    ms = make_learner("trajectory", base_params={"n_features": 20},
                      tune="multi-step-val").fit(train, val, train_inputs=U, val_inputs=Uv)
    best = min(r["score"] for r in ms.tuning_["table"])
    assert ms.history_[0]["val_nrmse_pct"] == pytest.approx(best)


def test_max_pairs_subsamples():
    train, _, _, _ = _linear_system(T=6)
    est = make_learner("trajectory", base="linear", tune="none", starts="every",
                       max_pairs=50).fit(train)
    assert est.history_[0]["pairs"] == 50


def test_runs_end_to_end_from_the_cli(tmp_path, capsys):
    code, out, err = _cli(["run", "-t", "cartpole", "-l", "trajectory", "-k", "12", "-q",
                           "--json", "--out", tmp_path / "out", "--cache-dir",
                           tmp_path / "cache", "--base-param", "n_features=20"], capsys)
    assert code == 0, err
    assert json.loads(out)["learner"] == "trajectory"
    (path,) = (tmp_path / "out").glob("*.json")
    rec = json.loads(path.read_text())
    assert rec["metrics"]["baseline"]["source"] == "separate fit"
    ex = rec["example_rollout"]
    assert len(ex["pred"]) == len(ex["truth"]) == len(ex["baseline_pred"])
    assert np.isfinite(rec["metrics"]["test"]["nrmse_pct"])


def test_tuning_sees_a_subsample_the_fit_all_pairs(monkeypatch):
    from dadbench.learners import trajectory

    train, _, _, _ = _linear_system(T=6)
    monkeypatch.setattr(trajectory, "TUNE_ROWS", 60)
    seen, real = [], trajectory.tune_pairs

    def spy(X, Y, groups, **kw):
        seen.append(len(X))
        return real(X, Y, groups, **kw)

    monkeypatch.setattr(trajectory, "tune_pairs", spy)
    est = make_learner("trajectory", base_params={"n_features": 10}, starts="every").fit(
        train, train)
    assert seen == [60] and est.history_[0]["pairs"] == 40 * (5 + 4 + 3 + 2 + 1)
    assert est.tuning_["best"] == {k: est.base_params_[k] for k in ("sigma", "alpha")}
