"""The ``sindy`` base: pysindy's own coefficients, a fast predict equal to pysindy's, the
library-size and missing-extra errors, its tuning grid, and DaD / single-step over it."""

import json
import sys

import numpy as np
import pytest
from base_conformance import ANY_BASE, TASKS, check_learner_over_base
from sklearn.utils.estimator_checks import parametrize_with_checks

from dadbench.cli import main
from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.learners import DaD, SingleStep, make_learner
from dadbench.model import tuning_cache
from dadbench.model.dynamics import make_targets, one_step_pairs
from dadbench.model.regressors import make_regressor
from dadbench.model.sindy import (
    MAX_TERMS,
    SINDyRegressor,
    n_library_terms,
)
from dadbench.model.tuning import trajectory_folds, tune_grid
from dadbench.seeding import rng as named_rng
from dadbench.tasks import get_task

ps = pytest.importorskip("pysindy")  # the extra: pip install 'dadbench[sindy]'

#: A library needs at least as many rows as terms: a one-row fit is refused with the
#: one-line "more than the 1 training rows" error, which is not one of the messages
#: this check accepts ("1 sample", "one sample", ...).
EXPECTED_FAILED = {"check_fit2d_1sample": "a library needs as many rows as terms; one row "
                                          "is refused with a one-line error naming the fix"}


@parametrize_with_checks([SINDyRegressor(degree=1)],
                         expected_failed_checks=lambda est: EXPECTED_FAILED)
def test_sklearn_compatible_regressor(estimator, check):
    check(estimator)


def _data(n=400, d=3, n_u=1, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d + n_u))
    Y = np.sin(X[:, :d]) + 0.3 * X[:, :d] * X[:, d:].sum(axis=1, keepdims=True) \
        + 0.01 * rng.normal(size=(n, d))
    return X, Y


def _direct(X, Y, *, degree=2, n_frequencies=0, threshold=0.05, alpha=0.05, u=True):
    """pysindy called directly, as its documentation says."""
    lib = ps.PolynomialLibrary(degree=degree)
    if n_frequencies:
        lib = lib + ps.FourierLibrary(n_frequencies=n_frequencies)
    model = ps.DiscreteSINDy(feature_library=lib,
                             optimizer=ps.STLSQ(threshold=threshold, alpha=alpha))
    d = Y.shape[1]
    if u and X.shape[1] > d:
        return model.fit(X[:, :d], t=1, x_next=Y, u=X[:, d:])
    return model.fit(X, t=1, x_next=Y)


def assert_same_fit(coef, ref, *, solver):
    """The plain path is pysindy's own fit, bit for bit; the Gram path equals it to
    rounding, with the same sparsity pattern."""
    if solver == "pysindy":
        np.testing.assert_array_equal(coef, ref)
    else:
        np.testing.assert_array_equal(coef != 0, ref != 0)
        np.testing.assert_allclose(coef, ref, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("solver", ["gram", "pysindy"])
@pytest.mark.parametrize("n_u, n_frequencies", [(0, 0), (1, 0), (2, 2)])
def test_coefficients_are_pysindys_and_predict_equals_pysindys(n_u, n_frequencies, solver):
    X, Y = _data(n_u=n_u)
    reg = SINDyRegressor(degree=2, n_frequencies=n_frequencies, threshold=0.05,
                         solver=solver).fit(X, Y)
    ref = _direct(X, Y, n_frequencies=n_frequencies)
    assert_same_fit(reg.coef_, ref.optimizer.coef_, solver=solver)
    assert reg.n_control_features_ == n_u
    assert reg.n_terms_ == n_library_terms(X.shape[1], 2, n_frequencies)
    d = Y.shape[1]
    P = ref.predict(X[:, :d], u=X[:, d:]) if n_u else ref.predict(X)
    np.testing.assert_allclose(reg.predict(X), np.asarray(P), rtol=1e-13, atol=1e-13)
    # the control columns as pysindy's u give the same fit as the columns taken uniformly
    assert_same_fit(reg.coef_, _direct(X, Y, n_frequencies=n_frequencies,
                                       u=False).optimizer.coef_, solver=solver)
    assert reg.equations() == ref.equations()


def test_single_output_and_sparsity():
    X, Y = _data(n_u=0)
    reg = SINDyRegressor(degree=2, threshold=0.05).fit(X, Y[:, 0])
    assert reg.predict(X).shape == (len(X),)
    dense = SINDyRegressor(degree=2, threshold=0.0).fit(X, Y)
    sparse = SINDyRegressor(degree=2, threshold=0.2).fit(X, Y)
    assert np.count_nonzero(sparse.coef_) < np.count_nonzero(dense.coef_)


def test_a_library_too_large_is_one_line_naming_the_fix():
    X, Y = _data(n=30, d=3, n_u=1)
    with pytest.raises(DadbenchError, match=r"35 terms, more than the 30 training rows: "
                                            r"lower the degree \(--base-param degree=2\)"):
        SINDyRegressor(degree=3).fit(X, Y)
    # degree 3 over 21 states: 2,024 terms, refused before any fit
    X = np.zeros((5000, 21))
    assert n_library_terms(21, 3) == 2024 > MAX_TERMS >= n_library_terms(21, 2)
    with pytest.raises(DadbenchError, match="2024 terms, more than the 500 .*degree=2"):
        SINDyRegressor(degree=3).fit(X, X)


def test_missing_pysindy_is_one_line_with_the_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "pysindy", None)  # import pysindy raises ImportError
    X, Y = _data()
    with pytest.raises(DadbenchError, match=r"needs pysindy.*pip install 'dadbench\[sindy\]'"):
        SINDyRegressor().fit(X, Y)


@pytest.mark.parametrize("params, match", [({"degree": 0}, "degree must be"),
                                           ({"threshold": -1.0}, "threshold must be"),
                                           ({"n_frequencies": 1.5}, "n_frequencies must")])
def test_bad_parameters(params, match):
    X, Y = _data()
    with pytest.raises(DadbenchError, match=match):
        make_regressor("sindy", params).fit(X, Y)


def test_tuning_grid_leaves_out_libraries_too_large_for_the_data():
    grid = SINDyRegressor.tuning_grid(n_columns=5, n_rows=10_000, fixed={})
    assert grid["degree"] == [1, 2, 3] and len(grid["threshold"]) >= 3
    assert SINDyRegressor.tuning_grid(n_columns=21, n_rows=10_000, fixed={})["degree"] == [1, 2]
    assert SINDyRegressor.tuning_grid(n_columns=5, n_rows=30, fixed={})["degree"] == [1, 2]


@pytest.fixture(scope="module")
def traj():
    rng = np.random.default_rng(1)
    K, T = 9, 15
    x = np.empty((K, T, 2))
    x[:, 0] = rng.uniform(-1, 1, size=(K, 2))
    for t in range(1, T):
        a, b = x[:, t - 1, 0], x[:, t - 1, 1]
        x[:, t, 0] = a + 0.1 * b
        x[:, t, 1] = b - 0.1 * np.sin(a) - 0.02 * b
    return x + 0.001 * rng.normal(size=x.shape)


@pytest.mark.parametrize("target", ["next", "delta"])
def test_one_step_cv_equals_plain_refits_by_trajectory_fold(traj, target):
    grid = {"degree": [1, 2], "threshold": [1e-3, 0.05]}
    best, table = tune_grid("sindy", traj, target=target, grid=grid, random_state=4)
    K, T = traj.shape[:2]
    X, Xn = one_step_pairs(traj)
    Y = make_targets(X, Xn, target)
    folds = trajectory_folds(K, 3, named_rng(4, "tuning", "folds"))
    ref = []
    for deg in grid["degree"]:
        for thr in grid["threshold"]:
            losses = []
            for f in folds:
                held = np.isin(np.repeat(np.arange(K), T - 1), f)
                m = _direct(X[~held], Y[~held], degree=deg, threshold=thr, u=False)
                P = np.asarray(m.predict(X[held]))
                losses.append(np.mean(np.sum((P - Y[held]) ** 2, axis=1)))
            ref.append(np.mean(losses))
    # the Gram path agrees to rounding (a small residual amplifies it: rtol 1e-9)
    np.testing.assert_allclose([r["score"] for r in table], ref, rtol=1e-9)
    i = int(np.argmin(ref))
    assert best == {k: table[i][k] for k in ("degree", "threshold")}


def test_learners_tune_sindy_and_share_the_search(traj, tmp_path):
    train, val = traj[:7], traj[7:]
    ss = SingleStep(base="sindy", base_params={"degree": 2}).fit(train, val)
    assert ss.tuning_["best"].keys() == {"threshold"}  # the fixed degree is not searched
    assert ss.base_params_ == {"degree": 2, **ss.tuning_["best"]}
    assert ss.model_.regressor.threshold == ss.tuning_["best"]["threshold"]
    ms = SingleStep(base="sindy", tune="multi-step-val").fit(train, val)
    assert {r["criterion"] for r in ms.tuning_["table"]} == {"multi-step-val"}
    assert SingleStep(base="sindy", tune="none").fit(train, val).tuning_ is None
    with tuning_cache.sharing(tmp_path):
        a = SingleStep(base="sindy").fit(train, val)
        b = SingleStep(base="sindy").fit(train, val)
    assert (a.tuning_["shared"], b.tuning_["shared"]) == (False, True)
    assert a.tuning_["table"] == b.tuning_["table"] == SingleStep(base="sindy").fit(
        train, val).tuning_["table"]


def test_dad_over_sindy_aggregates_and_selects_on_validation():
    ds = generate(get_task("dmc-cartpole"), seed=0, trajectories=16)
    kw = {"train_inputs": ds.part_inputs("train"), "val_inputs": ds.part_inputs("val")}
    fits = {solver: DaD(base="sindy", base_params={"degree": 2, "solver": solver},
                        tune="none", iterations=2, variants=None, random_state=0).fit(
                            ds.part("train"), ds.part("val"), **kw)
            for solver in ("pysindy", "gram")}
    plain, dad = fits["pysindy"], fits["gram"]
    # the plain path refits on the aggregate; the Gram path adds the new pairs (partial_fit)
    assert plain.history_[1]["pairs_seen"] > plain.history_[0]["added"]
    assert dad.history_[1]["pairs_seen"] is None and dad.model_.regressor.incremental
    assert len(dad.history_) == 3
    for a, b in zip(dad.history_, plain.history_, strict=True):  # the same iterates
        assert a["aggregate_size"] == b["aggregate_size"]
        np.testing.assert_allclose(a["val_nrmse_pct"], b["val_nrmse_pct"], rtol=1e-7)
        np.testing.assert_allclose(a["aggregate_loss"], b["aggregate_loss"], rtol=1e-6)
    best = dad.history_[dad.best_iteration_]["val_nrmse_pct"]
    assert best == min(h["val_nrmse_pct"] for h in dad.history_)
    assert dad.model_.regressor.n_control_features_ == 1
    sim = dad.simulate(ds.part("test"), ds.part_inputs("test")).states
    assert np.all(np.isfinite(sim))


def test_cli_dad_over_sindy_on_cartpole(tmp_path, capsys):
    argv = ["run", "-t", "cartpole", "-l", "dad", "-k", "12", "-n", "1", "--json",
            "--out", str(tmp_path), "--base", "sindy", "--base-param", "degree=2"]
    try:
        main(argv)
    except SystemExit as exc:
        assert exc.code == 0
    row = json.loads(capsys.readouterr().out)
    assert row["base"] == "sindy" and np.isfinite(row["test_nrmse_pct"])


def test_cli_too_large_library_is_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "-t", "helicopter", "-l", "single-step", "-k", "12", "--base", "sindy",
              "--base-param", "degree=3", "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "lower the degree" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("name", ANY_BASE)
def test_learner_conformance_over_sindy(name, task):
    check_learner_over_base(name, task, "sindy", {"degree": 2, "threshold": 1e-3})


def test_nothing_is_searched_when_the_grid_is_fixed(traj):
    fixed = {"degree": 2, "threshold": 1e-3}
    assert tune_grid("sindy", traj, fixed=fixed) == ({}, [])
    ss = SingleStep(base="sindy", base_params=fixed).fit(traj[:7], traj[7:])
    assert ss.tuning_ is None and ss.base_params_ == fixed


@pytest.mark.parametrize("state_dim, steps", [(21, 30), (16, 20)])  # helicopter, flag
def test_the_preflight_trial_fits_a_library_its_8_trajectories_can_fit(state_dim, steps):
    # the default degree 2 over 21 (16) columns has 253 (153) terms, more than the trial's
    # 8 x 29 (8 x 19) rows; the run's own library is checked by check_base on 256 rows
    from dadbench.learners.trial import check_base, check_learner

    check_learner(make_learner("dad", base="sindy"), "dad", steps=steps, state_dim=state_dim)
    check_base("sindy", {}, state_dim=state_dim)
    with pytest.raises(DadbenchError, match="lower the degree"):
        check_base("sindy", {"degree": 3}, state_dim=state_dim)
