"""DaD (Algorithm 1): pairs, aggregation and model selection on validation."""

import numpy as np
import pytest

from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.learners import DaD, SingleStep
from dadbench.learners.dad import dad_pairs
from dadbench.learners.windows import plan
from dadbench.model.dynamics import DynamicsModel
from dadbench.model.metrics import normalized_error_pct
from dadbench.tasks import get_task


@pytest.fixture(scope="module")
def pend():
    ds = generate(get_task("pendulum"), seed=0, trajectories=40)
    return ds.part("train"), ds.part("val"), ds.part("test", clean=True)


class _Lin:
    """A deliberately wrong linear one-step model x -> A x."""

    def __init__(self, A):
        self.A = A

    def predict(self, X):
        return X @ self.A.T


def _plain_pairs(model, train, starts, horizon):
    K, T, d = train.shape
    Xh, Xn = [], []
    for k in range(K):
        for s in starts:
            x = train[k, s]
            for j in range(1, horizon + 1):
                x = model.predict(x[None])[0]
                if s + j + 1 > T - 1:
                    break
                Xh.append(x)
                Xn.append(train[k, s + j + 1])
    return np.array(Xh), np.array(Xn)


@pytest.mark.parametrize("starts, horizon", [("first", None), ("every", 3), ("every", 1)])
def test_dad_pairs_equal_plain_reference(pend, starts, horizon):
    train = pend[0][:5]
    T = train.shape[1]
    model = DynamicsModel(_Lin(np.eye(3) * 0.99 + 0.01), bounds=None)
    Xh, Xn, info = dad_pairs(model, train, starts=starts, horizon=horizon)
    s_idx = [0] if starts == "first" else list(range(0, T - 2))
    H = T - 2 if horizon is None else horizon
    rX, rN = _plain_pairs(model, train, s_idx, H)
    # same multiset of pairs (the batched version orders them by (k, start, step) too)
    np.testing.assert_allclose(Xh, rX, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(Xn, rN)
    assert info["added"] == len(rX)


def test_naive_algorithm1_pairs_xhat_t_with_x_t_plus_1(pend):
    """Algorithm 1 line 6: (x_hat_1, x_2), ..., (x_hat_{T-1}, x_T); never (x_hat_t, x_t)."""
    train = pend[0][:2]
    ident = DynamicsModel(_Lin(np.eye(3)))  # predicts x_hat_t = x_0 for all t
    Xh, Xn, _ = dad_pairs(ident, train, starts="first", horizon=None)
    T = train.shape[1]
    assert len(Xh) == 2 * (T - 2)
    np.testing.assert_array_equal(Xh[: T - 2], np.repeat(train[0, :1], T - 2, axis=0))
    np.testing.assert_array_equal(Xn[: T - 2], train[0, 2:])


def test_truncation_drops_late_large_deviations(pend):
    train = pend[0][:8]
    model = DynamicsModel(_Lin(np.eye(3) * 1.05))
    full = dad_pairs(model, train, starts="first", horizon=None)
    cut = dad_pairs(model, train, starts="first", horizon=None, truncate=1.0)
    assert 0 < cut[2]["added"] < full[2]["added"]
    assert cut[2]["dropped_truncation"] == full[2]["added"] - cut[2]["added"]


def test_dad_never_worse_than_iterate0_on_validation(pend):
    train, val, _ = pend
    dad = DaD(iterations=3, base_params={"n_features": 100}, random_state=0).fit(train, val)
    hist = dad.history_
    assert [h["iteration"] for h in hist] == [0, 1, 2, 3]
    best_val = normalized_error_pct(dad.simulate(val).states, val)
    assert best_val <= hist[0]["val_nrmse_pct"] + 1e-12
    assert best_val == pytest.approx(min(h["val_nrmse_pct"] for h in hist))
    assert hist[dad.best_iteration_]["val_nrmse_pct"] == pytest.approx(best_val)
    # aggregate grows by exactly what each iteration added
    for a, b in zip(hist[:-1], hist[1:], strict=True):
        assert b["aggregate_size"] == a["aggregate_size"] + b["added"]


def test_iterate0_equals_single_step(pend):
    train, val, test = pend
    kw = dict(base_params={"n_features": 100}, random_state=3)
    dad = DaD(iterations=1, **kw).fit(train, val)
    ss = SingleStep(**kw).fit(train, val)
    np.testing.assert_array_equal(dad.single_step_model_.predict(test[:, 0]),
                                  ss.predict(test[:, 0]))


def test_dad_over_nonincremental_sklearn_regressor(pend):
    train, val, _ = pend
    dad = DaD(iterations=2, base="sklearn.neighbors:KNeighborsRegressor",
              base_params={"n_neighbors": 3}, max_aggregate=1500).fit(train, val)
    assert all(h["aggregate_size"] <= 1500 for h in dad.history_[1:])
    assert np.all(np.isfinite(dad.simulate(val).states))


def test_one_planner_dad_needs_one_step_of_truth_more_than_windows():
    s, H = plan(10)
    np.testing.assert_array_equal(s, np.arange(9))
    assert H == 9
    s, H = plan(10, lag=1)
    np.testing.assert_array_equal(s, np.arange(8))
    assert H == 8
    s, H = plan(10, stride=3, horizon=20, lag=1)
    np.testing.assert_array_equal(s, [0, 3, 6])
    assert H == 8
    s, H = plan(10, starts="first", horizon=3)
    np.testing.assert_array_equal(s, [0])
    assert H == 3
    with pytest.raises(DadbenchError, match="starts must be 'first' or 'every'"):
        plan(10, starts="middle")


def test_early_stopping_stops_patience_iterations_after_the_best(pend):
    train, val, _ = pend
    dad = DaD(iterations=12, patience=2, variants=None, base_params={"n_features": 100},
              random_state=0).fit(train, val)
    vals = [h["val_nrmse_pct"] for h in dad.history_]
    assert dad.best_iteration_ == int(np.argmin(vals))
    assert len(vals) - 1 == min(12, dad.best_iteration_ + 2)
    # no iterate after the best improved on it
    assert all(v >= vals[dad.best_iteration_] for v in vals[dad.best_iteration_ + 1:])
