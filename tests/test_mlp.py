"""The ``mlp`` base: the wrapper against a plain MLPRegressor, and DaD over it online
(``partial_fit`` on each iteration's new pairs) or refit on the aggregate."""

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.neural_network import MLPRegressor
from sklearn.utils.estimator_checks import parametrize_with_checks

from dadbench.errors import DadbenchError
from dadbench.learners import DaD
from dadbench.learners.trial import check_base, trial_trajectories
from dadbench.model.neural import MLPBase
from dadbench.model.regressors import make_regressor

SMALL = {"hidden_layer_sizes": (8,), "max_iter": 30}


@parametrize_with_checks([MLPBase(hidden_layer_sizes=(16,), learning_rate_init=1e-2)],
                         expected_failed_checks=lambda est: {})
def test_sklearn_compatible_regressor(estimator, check):
    """No expected failures: every check of scikit-learn's ``parametrize_with_checks``."""
    check(estimator)


def _data(n=120, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3)) * [1.0, 5.0, 0.1] + [0.0, 2.0, -1.0]
    Y = np.c_[np.sin(X[:, 0]), X[:, 1] * X[:, 2]]
    return X, Y


def test_fit_and_partial_fit_equal_a_plain_standardized_mlp():
    X, Y = _data()
    X2, Y2 = _data(60, seed=1)
    reg = MLPBase(**SMALL, random_state=4).fit(X, Y)
    # the plain reference: standardize with the first fit's statistics, drive sklearn
    mx, sx, my, sy = X.mean(0), X.std(0), Y.mean(0), Y.std(0)
    net = MLPRegressor(hidden_layer_sizes=(8,), max_iter=30, batch_size=len(X),
                       n_iter_no_change=10, random_state=4)
    with pytest.warns(Warning):  # 30 epochs: sklearn's ConvergenceWarning (the wrapper hides it)
        net.fit((X - mx) / sx, (Y - my) / sy)
    np.testing.assert_array_equal(reg.predict(X2), net.predict((X2 - mx) / sx) * sy + my)
    reg.partial_fit(X2, Y2)
    net.set_params(batch_size=len(X2))
    net.partial_fit((X2 - mx) / sx, (Y2 - my) / sy)
    np.testing.assert_array_equal(reg.predict(X), net.predict((X - mx) / sx) * sy + my)
    assert reg.n_samples_ == len(X) + len(X2)
    np.testing.assert_array_equal(reg.x_mean_, mx)  # the units stay those of the first fit


def test_partial_fit_continues_the_same_network_and_tracks_its_loss():
    X, Y = _data()
    reg = MLPBase(**SMALL).fit(X, Y)
    w0 = reg.net_.coefs_[0].copy()
    loss0 = reg.training_loss()
    assert loss0 == pytest.approx(np.mean(np.sum((reg.predict(X) - Y) ** 2, axis=1)))
    reg.partial_fit(X[:0], Y[:0])  # no rows: nothing changes
    np.testing.assert_array_equal(reg.net_.coefs_[0], w0)
    reg.partial_fit(X[:40], Y[:40])
    assert not np.array_equal(reg.net_.coefs_[0], w0) and reg.net_.coefs_[0].shape == w0.shape
    assert reg.n_samples_ == 160 and np.isfinite(reg.training_loss())
    assert MLPBase().incremental and not MLPBase(update="refit").incremental
    assert not hasattr(clone(reg), "net_")


@pytest.mark.parametrize("update", ["online", "refit"])
def test_dad_over_mlp_online_uses_partial_fit_and_refit_the_aggregate(update, monkeypatch):
    calls = {"fit": 0, "partial_fit": 0}
    for name in calls:
        orig = getattr(MLPBase, name)

        def spy(self, X, Y, _orig=orig, _name=name):
            calls[_name] += 1
            return _orig(self, X, Y)

        monkeypatch.setattr(MLPBase, name, spy)
    train, val = trial_trajectories(10, 12, 2, seed=1), trial_trajectories(4, 12, 2, seed=2)
    # the plain DaD loop (no variant family, no early stop): one update per iteration
    est = DaD(base="mlp", base_params={**SMALL, "update": update}, iterations=3,
              tune="none", variants=None, patience=None).fit(train, val)
    hist = est.history_
    added = [h["added"] for h in hist]
    if update == "online":
        assert calls == {"fit": 1, "partial_fit": 3}
        # the network's row count is every pair it was trained on, iteration by iteration
        assert [h["aggregate_size"] for h in hist] == list(np.cumsum(added))
        assert all(h["pairs_seen"] is None for h in hist[1:])
    else:
        assert calls == {"fit": 4, "partial_fit": 0}
        assert [h["pairs_seen"] for h in hist[1:]] == list(np.cumsum(added)[1:])
    assert all(np.isfinite(h["aggregate_loss"]) for h in hist)
    assert est.best_iteration_ in range(4)


def test_mlp_is_a_registered_base_and_bad_parameters_are_one_line():
    assert isinstance(make_regressor("mlp", random_state=3), MLPBase)
    assert make_regressor("mlp", random_state=3).random_state == 3
    with pytest.raises(DadbenchError, match="update must be 'online' or 'refit'"):
        check_base("mlp", {"update": "sometimes"}, state_dim=2)
    with pytest.raises(DadbenchError, match="hidden_layer_sizes"):
        check_base("mlp", {"hidden_layer_sizes": [0]}, state_dim=2)
