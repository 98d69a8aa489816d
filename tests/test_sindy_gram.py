"""The Gram solver of ``--base sindy`` against its plain references: pysindy's STLSQ called
directly (coefficients, sparsity, iterations, warnings), one fit on the concatenation
(``partial_fit``), and the plain grid search (``tune_grid`` with ``solver="pysindy"``)."""

import warnings

import numpy as np
import pytest

from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.model.dynamics import make_targets, one_step_pairs
from dadbench.model.sindy import SINDyRegressor
from dadbench.model.sindy_library import library_matrix, term_plan
from dadbench.model.stlsq import gram_terms
from dadbench.model.tuning import tune_grid
from dadbench.tasks import get_task

ps = pytest.importorskip("pysindy")  # the extra: pip install 'dadbench[sindy]'


def _direct(X, Y, n_u, *, degree, n_frequencies=0, **stlsq):
    """pysindy's DiscreteSINDy with STLSQ, called directly (SINDYc when n_u > 0)."""
    lib = ps.PolynomialLibrary(degree=degree)
    if n_frequencies:
        lib = lib + ps.FourierLibrary(n_frequencies=n_frequencies)
    model = ps.DiscreteSINDy(feature_library=lib, optimizer=ps.STLSQ(**stlsq))
    d = X.shape[1] - n_u
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pysindy's convergence warnings
        model.fit(X[:, :d], t=1, x_next=Y, u=X[:, d:] if n_u else None)
    return model


def _random(n=300, d=3, n_u=1, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d + n_u))
    Y = np.sin(X[:, :d]) + 0.3 * X[:, :d] * X[:, d:].sum(axis=1, keepdims=True) \
        + 0.01 * rng.normal(size=(n, d))
    return X, Y


def _task_pairs(name, target):
    ds = generate(get_task(name), seed=0, trajectories=12)
    U = ds.part_inputs("train")
    X, Xn = one_step_pairs(ds.part("train"), U)
    return X, make_targets(X, Xn, target), 0 if U is None else U.shape[-1]


def assert_matches_pysindy(X, Y, n_u, **params):
    kw = {k: params[k] for k in ("threshold", "alpha", "max_iter", "normalize_columns")
          if k in params}
    ref = _direct(X, Y, n_u, degree=params.get("degree", 2),
                  n_frequencies=params.get("n_frequencies", 0), **kw)
    plain = SINDyRegressor(**params, solver="pysindy").fit(X, Y)
    gram = SINDyRegressor(**params).fit(X, Y)
    want = ref.optimizer.coef_
    np.testing.assert_array_equal(plain.coef_, want)  # the plain path is pysindy's fit
    np.testing.assert_array_equal(gram.coef_ != 0, want != 0)  # the same sparsity
    np.testing.assert_allclose(gram.coef_, want, rtol=1e-9, atol=1e-11 * np.abs(want).max())
    assert gram.n_iter_ == plain.n_iter_ == len(ref.optimizer.history_) - 1
    assert gram.fit_warnings_ == plain.fit_warnings_
    assert gram.n_control_features_ == plain.n_control_features_ == n_u
    assert gram.equations() == ref.equations()
    return gram, plain


@pytest.mark.parametrize("params", [
    {"degree": 2, "threshold": 0.05},
    {"degree": 3, "threshold": 0.02},
    {"degree": 2, "threshold": 0.0},  # nothing thresholded: one iteration
    {"degree": 1, "threshold": 1e-3, "alpha": 0.0},
    {"degree": 2, "n_frequencies": 2, "threshold": 0.05},
    {"degree": 2, "threshold": 0.05, "normalize_columns": True},
    {"degree": 2, "threshold": 0.01, "max_iter": 1},  # pysindy's ConvergenceWarning
    {"degree": 2, "threshold": 50.0},  # every coefficient eliminated: pysindy's warning
])
@pytest.mark.parametrize("n_u", [0, 2])
def test_stlsq_on_the_gram_equals_pysindys_stlsq(params, n_u):
    X, Y = _random(n_u=n_u)
    gram, _ = assert_matches_pysindy(X, Y, n_u, **params)
    if params.get("threshold") == 50.0:
        assert not gram.coef_.any() and "eliminated all" in gram.fit_warnings_[0]
    if params.get("max_iter") == 1:
        assert any("did not converge" in w for w in gram.fit_warnings_)


@pytest.mark.parametrize("task, target, degree", [("pendulum", "next", 3),
                                                   ("pendulum", "delta", 2),
                                                   ("dmc-cartpole", "delta", 2),
                                                   ("dmc-cartpole", "next", 3)])
@pytest.mark.parametrize("threshold", [1e-3, 3e-2])
def test_equal_to_pysindy_on_task_data(task, target, degree, threshold):
    X, Y, n_u = _task_pairs(task, target)
    assert n_u == (1 if task == "dmc-cartpole" else 0)  # SINDYc on the controlled task
    assert_matches_pysindy(X, Y, n_u, degree=degree, threshold=threshold)


def test_zero_columns_and_zero_targets_follow_pysindys_convergence_check():
    # an input that is always 0 gives all-zero library columns, and a target that is
    # always 0 an all-zero least-squares guess: both shape pysindy's first stopping test
    X, Y = _random(n_u=1)
    X[:, -1] = 0.0
    Y[:, 1] = 0.0
    for thr in (0.0, 0.05, 0.3):
        assert_matches_pysindy(X, Y, 1, degree=2, threshold=thr)


def test_single_output():
    X, Y = _random(n_u=0)
    gram = SINDyRegressor(degree=2, threshold=0.05).fit(X, Y[:, 0])
    plain = SINDyRegressor(degree=2, threshold=0.05, solver="pysindy").fit(X, Y[:, 0])
    assert gram.predict(X).shape == (len(X),)
    np.testing.assert_allclose(gram.coef_, plain.coef_, rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize("n_u", [0, 1])
def test_partial_fit_over_batches_equals_one_fit_on_the_concatenation(n_u):
    X, Y = _random(n=600, n_u=n_u, seed=3)
    one = SINDyRegressor(degree=3, threshold=0.02).fit(X, Y)
    inc = SINDyRegressor(degree=3, threshold=0.02)
    for s in (slice(0, 250), slice(250, 250), slice(250, 400), slice(400, 600)):
        inc.partial_fit(X[s], Y[s])  # the first call fits; an empty batch changes nothing
    assert inc.n_samples_ == one.n_samples_ == 600
    np.testing.assert_allclose(inc.gram_, one.gram_, rtol=1e-13, atol=1e-12)
    np.testing.assert_array_equal(inc.coef_ != 0, one.coef_ != 0)
    np.testing.assert_allclose(inc.coef_, one.coef_, rtol=1e-10, atol=1e-13)
    # and equal to pysindy's fit on all the rows
    ref = SINDyRegressor(degree=3, threshold=0.02, solver="pysindy").fit(X, Y)
    np.testing.assert_allclose(inc.coef_, ref.coef_, rtol=1e-9, atol=1e-12)
    # the aggregate's loss from the sufficient statistics equals the loss on the rows
    loss = np.mean(np.sum((inc.predict(X) - Y) ** 2, axis=1))
    np.testing.assert_allclose(inc.training_loss(), loss, rtol=1e-8)
    with pytest.raises(ValueError):
        inc.partial_fit(X[:, :-1], Y)  # another input width


def test_the_plain_solver_refits_and_is_not_incremental():
    plain = SINDyRegressor(solver="pysindy")
    assert not plain.incremental and not hasattr(plain, "partial_fit")
    assert not hasattr(plain, "training_loss")
    assert SINDyRegressor().incremental and hasattr(SINDyRegressor(), "partial_fit")
    with pytest.raises(DadbenchError, match="solver must be one of gram, pysindy"):
        SINDyRegressor(solver="qr").fit(*_random())


@pytest.mark.parametrize("degree, n_frequencies", [(3, 0), (2, 2)])
def test_the_library_matrix_is_pysindys_bit_for_bit(degree, n_frequencies):
    X, _ = _random(n=200, n_u=1)
    lib = SINDyRegressor(degree=degree, n_frequencies=n_frequencies).make_library(ps).fit(X)
    np.testing.assert_array_equal(library_matrix(term_plan(lib), X),
                                  np.asarray(lib.transform(X)))


def test_gram_terms_are_the_library_moments():
    X, Y = _random(n=500, n_u=1)
    reg = SINDyRegressor(degree=2).fit(X, Y)
    theta = reg.features(X)
    G, B, yy, nonzero = gram_terms(term_plan(reg.library_), X, Y, chunk=128)  # blocks
    np.testing.assert_allclose(G, theta.T @ theta, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(B, theta.T @ Y, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(yy, np.sum(Y**2, axis=0), rtol=1e-12)
    assert nonzero.all()


@pytest.fixture(scope="module")
def ctrl():
    ds = generate(get_task("dmc-cartpole"), seed=1, trajectories=14)
    return ds


@pytest.mark.parametrize("criterion", ["one-step-cv", "multi-step-val"])
@pytest.mark.parametrize("grid, fixed", [
    (None, {}),  # the declared grid: degree 1-3 x five thresholds
    ({"degree": [1, 2], "threshold": [1e-3, 0.05]}, {"n_frequencies": 1}),
    ({"alpha": [0.01, 0.1], "threshold": [1e-3, 0.05]}, {"degree": 2}),
])
def test_shared_grid_search_equals_the_plain_search(ctrl, criterion, grid, fixed):
    kw = dict(target="delta", criterion=criterion, val=ctrl.part("val"),
              train_inputs=ctrl.part_inputs("train"), val_inputs=ctrl.part_inputs("val"),
              random_state=2, grid=grid)
    best, table = tune_grid("sindy", ctrl.part("train"), fixed=fixed, **kw)
    plain_best, plain = tune_grid("sindy", ctrl.part("train"),
                                  fixed={**fixed, "solver": "pysindy"}, **kw)
    assert best == plain_best
    assert [{k: v for k, v in r.items() if k != "score"} for r in table] == \
        [{k: v for k, v in r.items() if k != "score"} for r in plain]
    # a rollout amplifies the fits' rounding-level differences (here up to 1e-5 of a
    # diverging model's 336 %: the Fourier terms of an angle's cosine and sine are
    # nearly dependent); the one-step losses agree closer
    np.testing.assert_allclose([r["score"] for r in table], [r["score"] for r in plain],
                               rtol=1e-7 if criterion == "one-step-cv" else 1e-4)


def test_grid_fitter_fits_equal_plain_fits_on_each_fold():
    X, Y = _random(n=400, n_u=1, seed=5)
    rows = [np.arange(0, 300), np.arange(100, 400), slice(None)]
    points = [{"degree": d, "threshold": t} for d in (1, 2, 3) for t in (1e-3, 0.05)]
    fitted = SINDyRegressor.grid_fitter(X, Y, rows, points=points, fixed={"alpha": 0.01})
    for pt in points:
        for k, r in enumerate(rows):
            got = fitted(pt, k)
            want = SINDyRegressor(**pt, alpha=0.01).fit(X[r], Y[r])
            np.testing.assert_array_equal(got.coef_ != 0, want.coef_ != 0)
            np.testing.assert_allclose(got.coef_, want.coef_, rtol=1e-10, atol=1e-13)
            np.testing.assert_allclose(got.predict(X[:5]), want.predict(X[:5]), rtol=1e-10)
    assert SINDyRegressor.grid_fitter(X, Y, rows, points=points,
                                      fixed={"solver": "pysindy"}) is None
    with pytest.raises(DadbenchError, match="more than the 300 training rows"):
        SINDyRegressor.grid_fitter(X, Y, rows[:1], points=[{"degree": 7}], fixed={})(
            {"degree": 7}, 0)


def test_the_tuning_memo_key_holds_the_solvers_module(monkeypatch, tmp_path):
    from dadbench.model import tuning_cache

    traj = generate(get_task("pendulum"), seed=0, trajectories=8).part("train")
    grid = {"degree": [1], "threshold": [1e-3]}
    with tuning_cache.sharing(tmp_path):
        hits = [tuning_cache.shared_tune_grid("sindy", traj, grid=grid)[2] for _ in range(2)]
        # another module named in memo_sources: another key, so no reuse
        monkeypatch.setattr(SINDyRegressor, "memo_sources",
                            ("dadbench.model.stlsq", "dadbench.model.metrics"))
        hits.append(tuning_cache.shared_tune_grid("sindy", traj, grid=grid)[2])
    assert hits == [False, True, False]
