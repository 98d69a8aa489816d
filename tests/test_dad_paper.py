"""dad-paper (the authors' released loop): filter, aggregation and selection against a
plain, one-trajectory-at-a-time reference loop."""

import numpy as np
import pytest

from dadbench.data import generate
from dadbench.learners import make_learner
from dadbench.learners.dad_paper import DaDPaper, paper_pairs, rollout_error, traj_power
from dadbench.model.metrics import normalized_error_pct
from dadbench.model.regressors import make_regressor
from dadbench.model.rollout import data_bounds, rollout_plain
from dadbench.tasks import get_task
from tests.reference import ridge_solve

PARAMS = {"n_features": 40, "sigma": 1.5, "alpha": 1e-3}


@pytest.fixture(scope="module")
def pend():
    ds = generate(get_task("pendulum"), seed=0, trajectories=30)
    return ds.part("train")[:8], ds.part("val")[:6], ds.part("test", clean=True)[:6]


def _plain_power(trajs):
    return np.mean([np.sqrt(np.mean([x @ x for x in traj])) for traj in trajs])


def _plain_loop(train, val, iterations, pwr=1.0, rerr=1.5):
    """The released loop written out plainly (offset fixed), on a fixed RFF map."""
    K, T, d = train.shape
    X0 = train[:, :-1].reshape(-1, d)
    Y0 = train[:, 1:].reshape(-1, d)
    reg0 = make_regressor("rff", PARAMS, random_state=0).fit(X0, Y0)
    bounds = data_bounds(train)
    aggX, aggY = X0, Y0
    C = ridge_solve(reg0.features(aggX), aggY, PARAMS["alpha"])
    power = _plain_power(train)
    curve, kept = [], []

    def run(C, trajs):
        return rollout_plain(lambda x: reg0.features(x) @ C, trajs[:, 0], T - 1,
                             bounds=bounds)

    curve.append(normalized_error_pct(run(C, val).states, val))
    for _ in range(iterations):
        ro = run(C, train)
        errs = [np.sqrt(np.mean([np.sum((ro.states[k, t] - train[k, t]) ** 2)
                                 for t in range(1, T)])) for k in range(K)]
        mean_err = np.mean(errs)
        newX, newY = [], []
        for k in range(K):
            for t in range(T - 1):
                if ro.diverged_at[k] >= 0 and t >= ro.diverged_at[k]:
                    continue
                e = np.linalg.norm(ro.states[k, t] - train[k, t])
                if e < pwr * power and e < rerr * mean_err:
                    newX.append(ro.states[k, t])
                    newY.append(train[k, t + 1])
        kept.append(len(newX))
        aggX = np.concatenate([aggX, np.array(newX)])
        aggY = np.concatenate([aggY, np.array(newY)])
        C = ridge_solve(reg0.features(aggX), aggY, PARAMS["alpha"])  # refit from scratch
        curve.append(normalized_error_pct(run(C, val).states, val))
    return np.array(curve), kept, C


def test_dad_paper_equals_plain_reference_loop(pend):
    train, val, _ = pend
    n = 4
    fit = DaDPaper(iterations=n, tune="none", base_params=PARAMS).fit(train, val)
    curve, kept, _ = _plain_loop(train, val, n)
    got = np.array([h["val_nrmse_pct"] for h in fit.history_])
    np.testing.assert_allclose(got, curve, rtol=1e-6)
    assert [h["kept"] for h in fit.history_[1:]] == kept
    # the filter bites on this data: some pairs are dropped
    assert all(h["kept"] < h["candidates"] for h in fit.history_[1:])
    assert fit.best_iteration_ == int(np.argmin(curve))


def test_incremental_aggregate_equals_refit_from_scratch(pend):
    train, val, _ = pend
    coefs = {}
    fit = DaDPaper(iterations=2, tune="none", base_params=PARAMS).fit(
        train, val, on_iteration=lambda it, m: coefs.__setitem__(it, m.regressor.coef_.copy()))
    *_, C = _plain_loop(train, val, 2)
    np.testing.assert_allclose(coefs[2], C, rtol=1e-6, atol=1e-9)
    # the last iterate's normal equations hold every aggregated row
    assert fit.history_[-1]["aggregate_size"] == train.shape[0] * (train.shape[1] - 1) + sum(
        h["added"] for h in fit.history_[1:])


def test_filter_thresholds_plain(pend):
    train = pend[0]
    K, T, d = train.shape
    rng = np.random.default_rng(0)
    pred = train + rng.normal(scale=0.3, size=train.shape) * np.arange(T)[None, :, None] / T
    pred[:, 0] = train[:, 0]
    div = np.full(K, -1)
    div[0] = 5  # a diverged rollout: its held steps never count
    power = traj_power(train)
    assert power == pytest.approx(_plain_power(train))
    keep, info = paper_pairs(pred, div, train, power=power, pwr_filter=1.0, err_filter=1.5)
    mean_err = rollout_error(pred, train)
    for k in range(K):
        for t in range(T - 1):
            e = np.linalg.norm(pred[k, t] - train[k, t])
            want = e < power and e < 1.5 * mean_err and not (k == 0 and t >= 5)
            assert keep[k, t] == want, (k, t)
    assert 0 < info["kept"] < info["candidates"]
    # the release's off-by-one compares x_hat_t with x_{t+1}: a different filter
    keep1, _ = paper_pairs(pred, div, train, power=power, pwr_filter=1.0, err_filter=1.5,
                           offset=1)
    assert not np.array_equal(keep, keep1)
    off = np.sqrt(np.mean(np.sum((pred[:, :-1] - train[:, 1:]) ** 2, -1), 1)).mean()
    assert rollout_error(pred, train, 1) == pytest.approx(off)


def test_selection_uses_validation_and_iterate0_is_single_step(pend):
    train, val, test = pend
    fit = make_learner("dad-paper", iterations=3, base_params={"n_features": 40}).fit(
        train, val)
    ss = make_learner("single-step", base_params={"n_features": 40}).fit(train, val)
    np.testing.assert_array_equal(fit.single_step_model_.predict(test[:, 0]),
                                  ss.predict(test[:, 0]))
    vals = [h["val_nrmse_pct"] for h in fit.history_]
    assert fit.best_iteration_ == int(np.argmin(vals))
    assert normalized_error_pct(fit.simulate(val).states, val) == pytest.approx(min(vals))


def test_subsample_cap_and_nonincremental_base(pend):
    train, val, _ = pend
    fit = DaDPaper(iterations=2, base="sklearn.neighbors:KNeighborsRegressor",
                   base_params={"n_neighbors": 3}, max_train_size=300).fit(train, val)
    assert len(fit.history_) == 3
    assert np.all(np.isfinite(fit.simulate(val).states))
    capped = DaDPaper(iterations=2, tune="none", base_params=PARAMS,
                      max_train_size=250).fit(train, val)
    last = capped.history_[-1]
    assert last["pairs_seen"] > 250 and last["aggregate_size"] == 250
