"""Base regressors by name or import path, wrapping, and DaD over non-gradient learners."""

import json

import numpy as np
import pytest
from sklearn.multioutput import MultiOutputRegressor

from dadbench.cli import main
from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.learners import DaD
from dadbench.learners.aggregate import Reservoir
from dadbench.model.regressors import LinearRidge, RFFRidge, base_name, make_regressor
from dadbench.tasks import get_task


@pytest.fixture(scope="module")
def pend():
    ds = generate(get_task("pendulum"), seed=0, trajectories=20)
    return ds.part("train"), ds.part("val")


def test_builtin_names_and_params():
    assert isinstance(make_regressor("rff", {"n_features": 7}), RFFRidge)
    assert make_regressor("rff", {"n_features": 7}).n_features == 7
    assert isinstance(make_regressor("linear"), LinearRidge)
    assert make_regressor("rff", random_state=5).random_state == 5
    assert make_regressor("rff", {"random_state": 2}, random_state=5).random_state == 2


def test_import_path_with_params_and_seed():
    est = make_regressor("sklearn.ensemble:ExtraTreesRegressor", {"n_estimators": 3},
                         random_state=4)
    assert type(est).__name__ == "ExtraTreesRegressor"
    assert est.n_estimators == 3 and est.random_state == 4
    assert base_name("sklearn.ensemble:ExtraTreesRegressor").endswith("ExtraTreesRegressor")


def test_single_output_regressors_are_wrapped():
    est = make_regressor("sklearn.svm:SVR", {"C": 2.0})
    assert isinstance(est, MultiOutputRegressor) and est.estimator.C == 2.0
    X = np.random.default_rng(0).normal(size=(40, 3))
    est.fit(X, X[:, ::-1] ** 2)
    assert est.predict(X).shape == (40, 3)
    # multi-output ones are not
    assert not isinstance(make_regressor("sklearn.neighbors:KNeighborsRegressor"),
                          MultiOutputRegressor)


@pytest.mark.parametrize("base, params, match", [
    ("nope", {}, "unknown base regressor 'nope'"),
    ("sklearn.ensemble:NoSuchThing", {}, "has no attribute"),
    ("no_such_pkg.mod:Cls", {}, "cannot import module"),
    ("sklearn.ensemble:ExtraTreesRegressor", {"n_trees": 3}, "does not accept"),
    ("numpy:pi", {}, "is not a class"),
])
def test_bad_bases_are_one_line_errors(base, params, match):
    with pytest.raises(DadbenchError, match=match):
        make_regressor(base, params)


@pytest.mark.parametrize("base, params", [
    ("sklearn.ensemble:ExtraTreesRegressor", {"n_estimators": 5, "min_samples_leaf": 2}),
    ("sklearn.ensemble:RandomForestRegressor", {"n_estimators": 5, "max_depth": 8}),
    ("sklearn.neighbors:KNeighborsRegressor", {"n_neighbors": 4}),
])
def test_dad_over_gradient_free_regressors(pend, base, params):
    train, val = pend
    dad = DaD(base=base, base_params=params, iterations=2, max_aggregate=3000,
              random_state=0).fit(train, val)
    assert len(dad.history_) == 3
    assert all(h["aggregate_size"] <= 3000 for h in dad.history_)
    assert dad.history_[-1]["pairs_seen"] > 3000  # the cap did bind
    assert np.all(np.isfinite(dad.simulate(val).states))
    assert dad.history_[dad.best_iteration_]["val_nrmse_pct"] <= dad.history_[0][
        "val_nrmse_pct"]


def test_reservoir_is_uniform_over_all_iterations():
    """Each iteration keeps pairs in proportion to how many it added (not geometric decay,
    as re-subsampling the previous subset would give)."""
    rng = np.random.default_rng(0)
    res = Reservoir(600, 1, 1)
    sizes = [1000, 1000, 1000]
    for i, n in enumerate(sizes):
        res.add(np.full((n, 1), float(i)), np.zeros((n, 1)), rng)
    assert len(res.X) == 600 and res.seen == 3000
    counts = np.bincount(res.X[:, 0].astype(int), minlength=3)
    assert np.all(np.abs(counts - 200) < 50), counts  # re-subsampling: about 89/178/333


def test_reservoir_keeps_everything_below_the_cap():
    rng = np.random.default_rng(0)
    res = Reservoir(100, 2, 2)
    X = np.arange(60.0).reshape(30, 2)
    res.add(X, X, rng)
    np.testing.assert_array_equal(res.X, X)


def test_cli_dad_over_extra_trees_and_knn(tmp_path, capsys):
    for base, bp in (("sklearn.ensemble:ExtraTreesRegressor", ["n_estimators=5"]),
                     ("sklearn.neighbors:KNeighborsRegressor", ["n_neighbors=3"])):
        argv = ["run", "-t", "cartpole", "-l", "dad", "-k", "15", "-n", "1", "--json",
                "--out", str(tmp_path), "--base", base]
        for p in bp:
            argv += ["--base-param", p]
        try:
            main(argv)
        except SystemExit as exc:
            assert exc.code == 0
        row = json.loads(capsys.readouterr().out)
        assert row["base"] == base and np.isfinite(row["test_nrmse_pct"])
    recs = [json.loads(p.read_text()) for p in tmp_path.glob("*.json")]
    assert {r["learner"]["params"]["base_params"].get("n_estimators") for r in recs} == {5,
                                                                                        None}


# ------------------------------------------------------------- refresh: the rolling forest
def test_refresh_replaces_the_oldest_trees_and_leaves_the_old_forest_alone():
    from sklearn.ensemble import ExtraTreesRegressor

    from dadbench.learners.aggregate import refit

    rng = np.random.default_rng(0)
    X, Y = rng.normal(size=(200, 3)), rng.normal(size=(200, 2))
    est = DaD(base="sklearn.ensemble:ExtraTreesRegressor", base_params={"n_estimators": 6},
              refresh=1 / 3)
    est.base_params_ = {"n_estimators": 6}
    old = ExtraTreesRegressor(6, random_state=0).fit(X, Y)
    before = list(old.estimators_)
    new = refit(est, old, X + 1.0, Y, iteration=1)
    assert old.estimators_ == before  # the current iterate is not modified
    assert len(new.estimators_) == 6 and new.estimators_[:4] == before[2:]
    assert all(t not in before for t in new.estimators_[4:])  # two new trees, fit now
    again = refit(est, new, X + 1.0, Y, iteration=2)
    assert again.estimators_[:4] == new.estimators_[2:]  # first in, first out
    mean = np.mean([t.predict(X.astype(np.float32)) for t in new.estimators_], axis=0)
    np.testing.assert_allclose(new.predict(X), mean, rtol=1e-12)
    # refresh = 1 is a new regressor fit from scratch, as before the option existed
    est.refresh = 1.0
    full = refit(est, old, X, Y, iteration=1)
    assert full is not old and all(t not in before for t in full.estimators_)


def test_refresh_needs_a_forest_and_a_share(pend):
    train, val = pend
    with pytest.raises(DadbenchError, match="not a forest"):
        DaD(base="rff", refresh=0.5, iterations=1, variants=None).fit(train, val)
    for bad in (0.0, 1.5):
        with pytest.raises(DadbenchError, match="refresh"):
            DaD(refresh=bad).fit(train, val)
    dad = DaD(base="sklearn.ensemble:ExtraTreesRegressor",
              base_params={"n_estimators": 4, "min_samples_leaf": 3}, refresh=0.5,
              iterations=2, variants=None, max_aggregate=2000).fit(train, val)
    assert len(dad.history_) == 3 and len(dad.model_.regressor.estimators_) == 4


def test_refresh_at_its_default_keeps_the_config_hash_of_earlier_cells():
    from dadbench.results.running.runner import run_config

    task = get_task("pendulum")
    plain = run_config(task, "dad", learner_params={"max_aggregate": 50_000})
    same = run_config(task, "dad", learner_params={"max_aggregate": 50_000, "refresh": 1.0})
    other = run_config(task, "dad", learner_params={"max_aggregate": 50_000, "refresh": 0.5})
    assert "refresh" not in plain["resolved_params"]
    assert same["resolved_params"] == plain["resolved_params"]
    assert other["resolved_params"]["refresh"] == 0.5
    assert "refresh" not in run_config(task, "dad-paper")["resolved_params"]
