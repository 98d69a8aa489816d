"""The ``ensemble`` base: the mean of its members, each the base fit on its own bootstrap
resample from its named stream; incremental members; tuning once; DaD over it."""

import json
import pickle

import numpy as np
import pytest
from base_conformance import ANY_BASE, TASKS, check_learner_over_base
from sklearn.base import clone
from sklearn.utils.estimator_checks import parametrize_with_checks

from dadbench.cli import main
from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.learners import DaD, SingleStep
from dadbench.model.ensemble import BootstrapEnsemble
from dadbench.model.regressors import LinearRidge, RFFRidge, make_regressor
from dadbench.seeding import rng as named_rng
from dadbench.tasks import get_task

SMALL_RFF = {"n_features": 20, "sigma": 3.0, "alpha": 1e-4}


@parametrize_with_checks([BootstrapEnsemble(base="linear", n_members=3),
                          BootstrapEnsemble(base="rff", base_params={"n_features": 50,
                                                                     "sigma": 3.0},
                                            n_members=3)])
def test_sklearn_compatible_regressor(estimator, check):
    check(estimator)


def _data(n=120, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    return X, np.c_[np.sin(X[:, 0]), X[:, 1] * X[:, 2]]


def test_mean_of_members_and_members_are_the_base_on_their_resample():
    X, Y = _data()
    ens = BootstrapEnsemble(base="rff", base_params=SMALL_RFF, n_members=4,
                            random_state=3).fit(X, Y)
    assert len(ens.members_) == 4
    P = np.stack([m.predict(X) for m in ens.members_])
    np.testing.assert_allclose(ens.predict(X), P.mean(axis=0), rtol=1e-14, atol=1e-14)
    np.testing.assert_array_equal(ens.member_predictions(X), P)
    for i, member in enumerate(ens.members_):
        g = named_rng(3, "ensemble", "member", i)  # the member's stream: seed, then rows
        seed = int(g.integers(2**31))
        idx = g.integers(0, len(X), size=len(X))
        np.testing.assert_array_equal(ens.samples_[i], idx)
        plain = RFFRidge(**SMALL_RFF, random_state=seed).fit(X[idx], Y[idx])
        np.testing.assert_array_equal(member.coef_, plain.coef_)
        np.testing.assert_array_equal(member.predict(X), plain.predict(X))
    # the members differ (own resamples and frequencies) and the seed matters
    assert not np.allclose(P[0], P[1])
    other = BootstrapEnsemble(base="rff", base_params=SMALL_RFF, n_members=4,
                              random_state=4).fit(X, Y)
    assert not np.allclose(other.predict(X), ens.predict(X))


def test_partial_fit_resamples_the_new_rows_per_member():
    X, Y = _data(150)
    ens = BootstrapEnsemble(base="linear", n_members=3, random_state=1)
    assert ens.incremental
    ens.fit(X[:100], Y[:100]).partial_fit(X[100:], Y[100:])
    assert ens.n_samples_ == 150
    for i, member in enumerate(ens.members_):
        g = named_rng(1, "ensemble", "member", i)
        g.integers(2**31)
        a = g.integers(0, 100, size=100)
        b = 100 + g.integers(0, 50, size=50)
        plain = LinearRidge().fit(X[a], Y[a]).partial_fit(X[b], Y[b])
        np.testing.assert_array_equal(member.coef_, plain.coef_)
    assert np.isfinite(ens.training_loss())


def test_non_incremental_members():
    X, Y = _data()
    ens = BootstrapEnsemble(base="sklearn.neighbors:KNeighborsRegressor",
                            base_params={"n_neighbors": 3}, n_members=2).fit(X, Y)
    assert not ens.incremental and not hasattr(ens, "training_loss")
    with pytest.raises(DadbenchError, match="not incremental"):
        ens.partial_fit(X, Y)


@pytest.mark.parametrize("params, match", [
    ({"n_members": 0}, "n_members must be a positive integer"),
    ({"base": "ensemble"}, "cannot be ensembles"),
    ({"base": "nope"}, "unknown base regressor 'nope'"),
])
def test_bad_parameters_are_one_line(params, match):
    X, Y = _data()
    with pytest.raises(DadbenchError, match=match):
        make_regressor("ensemble", params).fit(X, Y)


def test_pickle_and_clone():
    X, Y = _data()
    ens = BootstrapEnsemble(base="rff", base_params=SMALL_RFF, n_members=2).fit(X, Y)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(ens)).predict(X), ens.predict(X))
    twin = clone(ens)
    assert not hasattr(twin, "members_")
    np.testing.assert_array_equal(twin.fit(X, Y).predict(X), ens.predict(X))


@pytest.fixture(scope="module")
def pend():
    ds = generate(get_task("pendulum"), seed=0, trajectories=16)
    return ds.part("train"), ds.part("val")


def test_members_use_the_base_tuned_once(pend):
    train, val = pend
    bp = {"base": "rff", "base_params": {"n_features": 30}, "n_members": 3}
    ens = SingleStep(base="ensemble", base_params=bp, random_state=2).fit(train, val)
    rff = SingleStep(base="rff", base_params={"n_features": 30}, random_state=2).fit(train, val)
    assert ens.tuning_["best"] == rff.tuning_["best"] and ens.tuning_["base"] == "rff"
    assert ens.tuning_["table"] == rff.tuning_["table"]
    tuned = {"n_features": 30, **rff.tuning_["best"]}
    assert ens.base_params_["base_params"] == tuned
    for m in ens.model_.regressor.members_:
        assert {k: m.get_params()[k] for k in tuned} == tuned
    # with both fixed, nothing is searched
    fixed = SingleStep(base="ensemble", base_params={**bp, "base_params": SMALL_RFF}).fit(
        train, val)
    assert fixed.tuning_ is None


def test_dad_over_an_ensemble_of_rff_adds_rows_incrementally(pend):
    train, val = pend
    bp = {"base_params": {"n_features": 30}, "n_members": 3}
    dad = DaD(base="ensemble", base_params=bp, iterations=2, variants=None,
              random_state=0).fit(train, val)
    assert len(dad.history_) == 3
    sizes = [h["aggregate_size"] for h in dad.history_]
    assert sizes[0] == train.shape[0] * (train.shape[1] - 1) and sizes[2] > sizes[1] > sizes[0]
    assert dad.history_[1]["pairs_seen"] is None  # the incremental path: no aggregate kept
    best = dad.history_[dad.best_iteration_]["val_nrmse_pct"]
    assert best == min(h["val_nrmse_pct"] for h in dad.history_)
    assert dad.single_step_model_.regressor.n_samples_ == sizes[0]


def test_dad_over_an_ensemble_of_sindy_refits(pend):
    pytest.importorskip("pysindy")
    train, val = pend
    # the plain solver refits (the default Gram solver is incremental, as rff is)
    bp = {"base": "sindy", "base_params": {"degree": 2, "threshold": 1e-3, "solver": "pysindy"},
          "n_members": 2}
    dad = DaD(base="ensemble", base_params=bp, iterations=1, variants=None,
              random_state=0).fit(train, val)
    assert dad.history_[1]["pairs_seen"] > dad.history_[0]["added"]
    assert len(dad.model_.regressor.members_) == 2


def test_cli_dad_over_ensemble_on_cartpole(tmp_path, capsys):
    argv = ["run", "-t", "cartpole", "-l", "dad", "-k", "12", "-n", "1", "--json",
            "--out", str(tmp_path), "--base", "ensemble", "--base-param", "n_members=2",
            "--base-param", "base=linear"]
    try:
        main(argv)
    except SystemExit as exc:
        assert exc.code == 0
    row = json.loads(capsys.readouterr().out)
    assert row["base"] == "ensemble" and np.isfinite(row["test_nrmse_pct"])


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("name", ANY_BASE)
def test_learner_conformance_over_ensemble(name, task):
    check_learner_over_base(name, task, "ensemble", {"base_params": SMALL_RFF, "n_members": 2})
