"""Exogenous inputs end to end: the controlled-data path of the learners and the rollout.

* a learned linear model recovers a known linear system's A and B from random-input data;
* the batched rollout with inputs equals the plain reference loop;
* DaD pairs each prediction with the input applied at that step;
* a model refuses inputs of the wrong width.
"""

import numpy as np
import pytest

from dadbench.errors import DadbenchError
from dadbench.learners import make_learner
from dadbench.learners.dad import dad_pairs
from dadbench.model.dynamics import DynamicsModel, one_step_pairs
from dadbench.model.rollout import rollout, rollout_plain


def _linear_system(seed=0, K=60, T=25, d=3, n_u=2, noise=0.0):
    rng = np.random.default_rng(seed)
    th = 0.3
    A = 0.9 * np.array([[np.cos(th), -np.sin(th), 0.0],
                        [np.sin(th), np.cos(th), 0.0],
                        [0.0, 0.0, 1.0 / 0.9 * 0.8]])
    B = rng.normal(size=(d, n_u))
    U = rng.uniform(-1, 1, size=(K, T - 1, n_u))
    X = np.empty((K, T, d))
    X[:, 0] = rng.uniform(-1, 1, size=(K, d))
    for t in range(T - 1):
        X[:, t + 1] = X[:, t] @ A.T + U[:, t] @ B.T + noise * rng.normal(size=(K, d))
    return A, B, X, U


def _identified(model, d, n_u):
    """A, B read off a fitted model by finite differences of its one-step prediction."""
    f0 = model.predict(np.zeros((1, d)), np.zeros((1, n_u)))[0]
    A = np.stack([model.predict(np.eye(d)[[j]], np.zeros((1, n_u)))[0] - f0
                  for j in range(d)], axis=1)
    B = np.stack([model.predict(np.zeros((1, d)), np.eye(n_u)[[j]])[0] - f0
                  for j in range(n_u)], axis=1)
    return A, B


@pytest.mark.parametrize("target", ["next", "delta"])
def test_linear_model_recovers_A_and_B_from_random_input_data(target):
    A, B, X, U = _linear_system()
    ss = make_learner("single-step", base="linear", base_params={"alpha": 1e-10},
                      tune="none", target=target)
    ss.fit(X[:40], X[40:], train_inputs=U[:40], val_inputs=U[40:])
    A_hat, B_hat = _identified(ss, 3, 2)
    np.testing.assert_allclose(A_hat, A, atol=1e-6)
    np.testing.assert_allclose(B_hat, B, atol=1e-6)
    # and its rollout replaying the inputs is the true trajectory
    np.testing.assert_allclose(ss.simulate(X[40:], U[40:]).states, X[40:], atol=1e-6)


def test_without_the_inputs_the_same_data_cannot_be_fit():
    """The inputs carry information: an autonomous fit of the same states is much worse."""
    A, B, X, U = _linear_system()
    ctl = make_learner("single-step", base="linear", tune="none").fit(
        X[:40], train_inputs=U[:40])
    aut = make_learner("single-step", base="linear", tune="none").fit(X[:40])
    err_c = np.abs(ctl.simulate(X[40:], U[40:]).states - X[40:]).max()
    err_a = np.abs(aut.simulate(X[40:]).states - X[40:]).max()
    assert err_c < 1e-3 < 0.1 < err_a


def test_one_step_pairs_put_u_t_beside_x_t():
    _, _, X, U = _linear_system(K=4, T=6)
    Xin, Y = one_step_pairs(X, U)
    assert Xin.shape == (4 * 5, 5) and Y.shape == (4 * 5, 3)
    np.testing.assert_array_equal(Xin[7], np.r_[X[1, 2], U[1, 2]])
    np.testing.assert_array_equal(Y[7], X[1, 3])


@pytest.mark.parametrize("bounded", [False, True])
def test_rollout_with_inputs_equals_plain_reference(bounded):
    rng = np.random.default_rng(3)

    def predict(x, u):  # elementwise (no BLAS), so a row's bits do not depend on the batch
        return np.tanh(1.3 * np.roll(x, 1, axis=1) + 0.7 * u[:, [0, 1, 0]]) * 3.0

    x0 = rng.normal(size=(9, 3))
    U = rng.normal(size=(9, 12, 2))
    bounds = (np.full(3, -2.5), np.full(3, 2.5)) if bounded else None
    fast = rollout(predict, x0, 12, inputs=U, bounds=bounds)
    plain = rollout_plain(predict, x0, 12, inputs=U, bounds=bounds)
    np.testing.assert_array_equal(fast.states, plain.states)
    np.testing.assert_array_equal(fast.diverged_at, plain.diverged_at)
    if bounded:
        assert fast.diverged.any()  # the bounded case exercises the stop


def test_model_rejects_inputs_of_the_wrong_width():
    _, _, X, U = _linear_system(K=10)
    ss = make_learner("single-step", base="linear", tune="none").fit(X, train_inputs=U)
    assert ss.n_inputs == 2
    with pytest.raises(DadbenchError, match="inputs of width 2"):
        ss.simulate(X)
    with pytest.raises(DadbenchError, match="got width 3"):
        ss.predict(X[:, 0], np.zeros((10, 3)))
    aut = make_learner("single-step", base="linear", tune="none").fit(X)
    with pytest.raises(DadbenchError, match="no inputs"):
        aut.predict(X[:, 0], U[:, 0])


def test_fit_rejects_misshapen_inputs():
    _, _, X, U = _linear_system(K=10)
    with pytest.raises(DadbenchError, match=r"train_inputs must have shape \(K, T-1, n_u\)"):
        make_learner("single-step", tune="none").fit(X, train_inputs=U[:, :-1])
    with pytest.raises(DadbenchError, match="both be given"):
        make_learner("single-step", tune="none").fit(X[:6], X[6:], train_inputs=U[:6])


def test_dad_pairs_use_the_input_of_each_predicted_step():
    """With the exact model, DaD's predicted states are the true ones; with a model that
    ignores u the pairs still carry the recorded u_t beside each x_hat_t."""
    A, B, X, U = _linear_system(K=5, T=8)

    class Exact:
        def predict(self, Z):
            return Z[:, :3] @ A.T + Z[:, 3:] @ B.T

    model = DynamicsModel(Exact(), target="next", n_inputs=2)
    Xh, Xn, _ = dad_pairs(model, X, inputs=U)
    d = 3
    np.testing.assert_allclose(Xh[:, :d] @ A.T + Xh[:, d:] @ B.T, Xn, atol=1e-12)
    # every (x_hat, u) pair's input is one of the recorded inputs at a matching state
    flat_x, flat_u = X[:, :-1].reshape(-1, d), U.reshape(-1, 2)
    for row in Xh[:10]:
        j = np.argmin(np.abs(flat_x - row[:d]).sum(axis=1))
        np.testing.assert_allclose(row[d:], flat_u[j], atol=1e-12)


def test_dad_fit_with_inputs_improves_on_its_iterate_0_on_training_data():
    rng = np.random.default_rng(0)
    A, B, X, U = _linear_system(K=40, T=20, noise=0.0)
    Xn = X + 0.05 * rng.normal(size=X.shape)  # noisy observations
    dad = make_learner("dad", base="linear", tune="none", iterations=4, random_state=0)
    dad.fit(Xn[:30], Xn[30:], train_inputs=U[:30], val_inputs=U[30:])
    assert dad.n_inputs == 2
    h = dad.history_
    assert len(h) == 5 and all("train_nrmse_pct" in r for r in h)
    assert min(r["train_nrmse_pct"] for r in h[1:]) <= h[0]["train_nrmse_pct"] + 1e-9
