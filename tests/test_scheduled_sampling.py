"""Scheduled sampling against plain references: teacher forcing, free run, a loop."""

import json

import numpy as np
import pytest
from _cli_helper import run_cli as _cli

from dadbench.learners import SingleStep, make_learner
from dadbench.learners.scheduled_sampling import (
    SCHEDULES,
    mixed_inputs,
    mixed_pairs,
    sampling_rate,
)
from dadbench.learners.trial import trial_inputs, trial_trajectories
from dadbench.model.dynamics import DynamicsModel, one_step_pairs
from dadbench.model.regressors import LinearRidge

FAST = {"base": "linear", "tune": "none"}


def _linear_model(train, U=None):
    X, Y = one_step_pairs(train, U)
    reg = LinearRidge(alpha=1e-3).fit(X, Y)
    return DynamicsModel(reg, n_inputs=0 if U is None else U.shape[-1])


@pytest.fixture(params=[0, 2], ids=["autonomous", "controlled"])
def data(request):
    n_u = request.param
    train = trial_trajectories(9, 12, 4, seed=1)
    U = trial_inputs(9, 12, n_u, seed=2)
    return train, U


@pytest.mark.parametrize("schedule", SCHEDULES)
def test_schedules_rise_from_teacher_forcing_to_the_final_rate(schedule):
    n = 7
    p = [sampling_rate(schedule, i, n, 0.8) for i in range(n + 1)]
    assert p[0] == 0.0 and p[-1] == pytest.approx(0.8)
    assert all(b > a for a, b in zip(p, p[1:], strict=False))
    assert all(0.0 <= v <= 0.8 + 1e-12 for v in p)


def test_linear_schedule_values_and_shapes_differ():
    assert sampling_rate("linear", 2, 8, 1.0) == pytest.approx(0.25)
    mid = {s: sampling_rate(s, 2, 8, 1.0) for s in SCHEDULES}
    assert mid["exponential"] > mid["linear"] > mid["inverse-sigmoid"]  # early, even, late
    with pytest.raises(ValueError, match="schedule"):
        sampling_rate("cosine", 1, 2, 1.0)


def test_rate_zero_is_teacher_forcing_the_single_step_pairs(data):
    train, U = data
    model = _linear_model(train, U)
    X, Y = mixed_pairs(model, train, np.zeros(train.shape[:1] + (train.shape[1] - 1,), bool),
                       U)
    X0, Y0 = one_step_pairs(train, U)
    # the same pairs (mixed_pairs orders them by trajectory, then step, as one_step_pairs)
    np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(Y, Y0)


@pytest.mark.parametrize("aggregate", [False, True])
def test_rate_zero_fits_exactly_the_single_step_model(data, aggregate):
    train, U = data
    val = trial_trajectories(4, 12, 4, seed=5)
    Uv = trial_inputs(4, 12, 0 if U is None else U.shape[-1], seed=6)
    kw = {} if U is None else {"train_inputs": U, "val_inputs": Uv}
    ss = make_learner("scheduled-sampling", final_rate=0.0, iterations=2,
                      aggregate=aggregate, **FAST).fit(train, val, **kw)
    ref = SingleStep(**FAST).fit(train, val, **kw)
    for h in ss.history_:
        assert h["val_nrmse_pct"] == pytest.approx(ref.history_[0]["val_nrmse_pct"], rel=1e-9)
    np.testing.assert_allclose(ss.single_step_model_.regressor.coef_,
                               ref.model_.regressor.coef_)


def test_rate_one_gives_the_free_run_rollout_inputs(data):
    train, U = data
    model = _linear_model(train, U)
    K, T, _ = train.shape
    Z, valid = mixed_inputs(model, train, np.ones((K, T - 1), bool), U)
    ro = model.rollout(train[:, 0], T - 2, inputs=None if U is None else U[:, :T - 2])
    np.testing.assert_allclose(Z, ro.states, rtol=1e-12, atol=1e-12)
    assert valid.all()


def _mixed_loop(model, trajs, use_pred, U):
    """Plain reference: one trajectory and one step at a time."""
    K, T, d = trajs.shape
    Z = np.empty((K, T - 1, d))
    for k in range(K):
        z = trajs[k, 0]
        Z[k, 0] = z
        for t in range(1, T - 1):
            u = None if U is None else U[k, t - 1][None]
            pred = model.predict(z[None], u)[0]
            z = pred if use_pred[k, t] else trajs[k, t]
            Z[k, t] = z
    return Z


def test_batched_mixing_equals_a_per_trajectory_loop(data):
    train, U = data
    model = _linear_model(train, U)
    K, T, _ = train.shape
    use = np.random.default_rng(3).random((K, T - 1)) < 0.5
    Z, valid = mixed_inputs(model, train, use, U)
    np.testing.assert_allclose(Z, _mixed_loop(model, train, use, U), rtol=1e-12, atol=1e-12)
    assert valid.all()


def test_diverged_predictions_are_dropped_true_states_kept():
    train = trial_trajectories(5, 10, 2, seed=1)
    reg = LinearRidge(alpha=1e-3).fit(*one_step_pairs(train))
    reg.coef_ = reg.coef_ * 50.0  # explodes at once
    lo, hi = train.min(axis=(0, 1)), train.max(axis=(0, 1))
    model = DynamicsModel(reg, bounds=(lo - 1, hi + 1))
    K, T, _ = train.shape
    use = np.zeros((K, T - 1), bool)
    use[:, 3] = True  # one predicted input per trajectory, after the true ones
    Z, valid = mixed_inputs(model, train, use, None)
    assert not valid[:, 3].any() and valid[:, [0, 1, 2, 4, 5]].all()
    X, _ = mixed_pairs(model, train, use, None)
    assert len(X) == K * (T - 2) and np.all(np.isfinite(X))


def test_iterations_record_the_schedule_and_select_on_validation():
    train = trial_trajectories(12, 15, 4, seed=1)
    val = trial_trajectories(5, 15, 4, seed=2)
    est = make_learner("scheduled-sampling", iterations=4, schedule="linear",
                       final_rate=1.0, aggregate=False, **FAST).fit(train, val)
    assert [h["sampling_rate"] for h in est.history_] == pytest.approx([0, .25, .5, .75, 1])
    vals = [h["val_nrmse_pct"] for h in est.history_]
    assert est.history_[est.best_iteration_]["val_nrmse_pct"] == min(vals)
    # the aggregate grows; the current mixture stays one iteration's pairs
    agg = make_learner("scheduled-sampling", iterations=3, aggregate=True, **FAST).fit(
        train, val)
    sizes = [h["aggregate_size"] for h in agg.history_]
    assert sizes == sorted(sizes) and sizes[-1] > sizes[0]
    assert {h["aggregate_size"] for h in est.history_[1:]} == {12 * 14}  # K * (T - 1)


def test_coins_follow_the_seed():
    train = trial_trajectories(12, 15, 4, seed=1)
    val = trial_trajectories(5, 15, 4, seed=2)
    kw = dict(iterations=2, final_rate=0.5, **FAST)
    a = make_learner("scheduled-sampling", random_state=1, **kw).fit(train, val)
    b = make_learner("scheduled-sampling", random_state=1, **kw).fit(train, val)
    c = make_learner("scheduled-sampling", random_state=2, **kw).fit(train, val)
    assert a.history_[2]["val_nrmse_pct"] == b.history_[2]["val_nrmse_pct"]
    assert a.history_[2]["val_nrmse_pct"] != c.history_[2]["val_nrmse_pct"]


def test_bad_schedule_is_a_one_line_error():
    from dadbench.errors import InvalidParameterError

    with pytest.raises(InvalidParameterError, match="schedule must be"):
        make_learner("scheduled-sampling", schedule="cosine")._validate_params()
    with pytest.raises(InvalidParameterError, match="final_rate must be"):
        make_learner("scheduled-sampling", final_rate=1.5)._validate_params()


def test_runs_end_to_end_from_the_cli(tmp_path, capsys):
    code, out, err = _cli(["run", "-t", "cartpole", "-l", "scheduled-sampling", "-k", "12",
                           "-q", "--json", "--out", tmp_path / "out", "--cache-dir",
                           tmp_path / "cache", "--base-param", "n_features=20",
                           "--param", "iterations=2"], capsys)
    assert code == 0, err
    assert json.loads(out)["learner"] == "scheduled-sampling"
    (path,) = (tmp_path / "out").glob("*.json")
    rec = json.loads(path.read_text())
    assert len(rec["history"]) == 3 and rec["learner"]["best_iteration"] in (0, 1, 2)
    assert rec["metrics"]["baseline"]["source"] == "iterate 0"
