"""The exact fast paths of DaD over an ensemble, each against its plain path.

* :func:`~dadbench.model.regressors.symmetric_from_upper` (the Gram split of every ridge
  fit) against ``triu(U) + triu(U, 1).T``, bit for bit;
* ``predict_rows`` (predict without scikit-learn's input checks) against ``predict``,
  and the ensemble's mean against the mean of its members' own ``predict``;
* :meth:`DynamicsModel.rollout` (which calls ``predict_rows`` through
  :meth:`~DynamicsModel.step_function`) against the rollout of the checked ``predict``;
* a whole small run over the ensemble with every fast path against the same run with
  them switched off (monkeypatched to the plain paths): the same record numbers.
"""

import copy

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from dadbench.data import generate
from dadbench.learners import DaD
from dadbench.learners.base import small_base_params
from dadbench.model import regressors
from dadbench.model.dynamics import DynamicsModel
from dadbench.model.ensemble import BootstrapEnsemble
from dadbench.model.regressors import RFFRidge, symmetric_from_upper
from dadbench.model.rollout import data_bounds, rollout
from dadbench.tasks import get_task

ENS = {"n_members": 3, "base_params": {"n_features": 20, "sigma": 3.0, "alpha": 1e-4}}


def _bits(a):
    return np.ascontiguousarray(a).view(np.uint64)


def plain_symmetric(U):
    G = np.triu(U)
    G += np.triu(G, 1).T
    return G


@pytest.mark.parametrize("p", [1, 2, 7, 64])
def test_symmetric_from_upper_is_the_plain_triu_sum_bit_for_bit(p):
    rng = np.random.default_rng(p)
    A = np.asfortranarray(rng.normal(size=(p + 3, p + 3)))
    A[rng.random(A.shape) < 0.2] = -0.0  # signed zeros: the sum turns them into +0.0
    U = A[:p, :p]
    G = symmetric_from_upper(U)
    np.testing.assert_array_equal(_bits(G), _bits(plain_symmetric(U)))
    np.testing.assert_array_equal(G, G.T)
    assert G.flags.c_contiguous and not np.shares_memory(G, A)


def _xy(n=90, d_in=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d_in))
    return X, np.c_[np.sin(X[:, 0]), X[:, 1] * X[:, 2]]


def test_predict_rows_is_predict_and_the_ensemble_mean_is_its_members_mean():
    X, Y = _xy()
    ridge = RFFRidge(n_features=20, sigma=2.0).fit(X, Y)
    np.testing.assert_array_equal(ridge.predict_rows(X), ridge.predict(X))
    ens = BootstrapEnsemble(base="rff", base_params=ENS["base_params"], n_members=4,
                            random_state=2).fit(X, Y)
    plain = np.mean([m.predict(X) for m in ens.members_], axis=0)
    np.testing.assert_array_equal(ens.predict(X), plain)
    np.testing.assert_array_equal(ens.predict_rows(X), plain)
    np.testing.assert_array_equal(ens.member_rows(X), ens.member_predictions(X))
    # a single output keeps its (n,) shape on both paths
    one = BootstrapEnsemble(base="linear", n_members=2).fit(X, Y[:, 0])
    np.testing.assert_array_equal(one.predict_rows(X), one.predict(X))
    assert one.predict_rows(X).shape == (len(X),)
    # members without predict_rows (a scikit-learn base) go through their predict
    knn = BootstrapEnsemble(base="sklearn.neighbors:KNeighborsRegressor", n_members=2).fit(X, Y)
    np.testing.assert_array_equal(knn.predict_rows(X), knn.predict(X))


def _model(base, target="next", n_inputs=0, seed=0):
    rng = np.random.default_rng(seed)
    trajs = np.cumsum(rng.normal(scale=0.1, size=(12, 15, 2)), axis=1)
    U = rng.normal(size=(12, 14, n_inputs)) if n_inputs else None
    X = trajs[:, :-1].reshape(-1, 2)
    if U is not None:
        X = np.c_[X, U.reshape(-1, n_inputs)]
    Y = trajs[:, 1:].reshape(-1, 2)
    if target == "delta":
        Y = Y - X[:, :2]
    reg = (BootstrapEnsemble(base="rff", base_params=ENS["base_params"], n_members=3)
           if base == "ensemble" else RFFRidge(n_features=20, sigma=2.0)).fit(X, Y)
    return DynamicsModel(reg, target=target, bounds=data_bounds(trajs, 0.3),
                         n_inputs=n_inputs), trajs, U


@pytest.mark.parametrize("base,target,n_inputs", [("rff", "next", 0), ("ensemble", "next", 0),
                                                  ("ensemble", "delta", 1), ("rff", "delta", 2)])
def test_rollout_through_predict_rows_is_the_checked_rollout(base, target, n_inputs):
    """The rollout's twin step gives the rollout of the checked ``predict`` bit for bit,
    diverging rows included (the bound box is tight enough that some leave it)."""
    model, trajs, U = _model(base, target, n_inputs)
    assert model.step_function(trajs[:, 0], U) is not model.predict
    fast = model.simulate(trajs, U)
    plain = rollout(model.predict, trajs[:, 0], trajs.shape[1] - 1, inputs=U,
                    bounds=model.bounds)
    np.testing.assert_array_equal(_bits(fast.states), _bits(plain.states))
    np.testing.assert_array_equal(fast.diverged_at, plain.diverged_at)
    assert fast.diverged.any() and not fast.diverged.all()


def test_the_checked_predict_is_kept_where_its_checks_could_fail():
    model, trajs, _ = _model("ensemble")
    x0 = trajs[:, 0].copy()
    x0[3, 1] = np.nan
    assert model.step_function(x0) == model.predict
    with pytest.raises(ValueError, match="NaN"):  # the checked path's own error, as before
        model.rollout(x0, 3)
    assert model.step_function(np.zeros((2, 3))) == model.predict  # another width
    unfitted = DynamicsModel(BootstrapEnsemble(), target="next")
    assert unfitted.step_function(x0) == unfitted.predict
    with pytest.raises(NotFittedError):
        unfitted.rollout(trajs[:, 0], 2)
    bare = DynamicsModel(Bare(), target="next")  # no scikit-learn estimator: no fit check
    assert bare.step_function(x0[:, :1]) == bare.predict
    np.testing.assert_array_equal(bare.rollout(trajs[:, 0, :1], 2).states[:, 2],
                                  trajs[:, 0, :1])
    ctl, trajs, U = _model("rff", n_inputs=1)
    U = U.copy()
    U[0, 0, 0] = np.inf
    assert ctl.step_function(trajs[:, 0], U) == ctl.predict


def test_small_base_params_shrink_an_ensembles_members():
    assert small_base_params("ensemble", None) == {"base_params": {"n_features": 16}}
    assert small_base_params("ensemble", {"n_members": 3, "base_params": {"sigma": 2.0}}) == {
        "n_members": 3, "base_params": {"sigma": 2.0, "n_features": 16}}
    assert small_base_params("ensemble", {"base": "sindy"})["base_params"]["degree"] == 1
    assert small_base_params("ensemble", {"base": "linear"}) is None
    assert small_base_params("linear", {"alpha": 1.0}) is None
    fast = DaD.trial_params(DaD(base="ensemble").get_params(deep=False))
    assert fast["base_params"]["base_params"]["n_features"] == 16


class Bare:
    """A regressor that is no scikit-learn estimator, with a ``predict_rows`` never used."""

    def predict(self, X):
        return np.asarray(X, dtype=np.float64)

    def predict_rows(self, X):
        raise AssertionError("the twin step needs a fitted scikit-learn estimator")


def _plain_paths(monkeypatch):
    monkeypatch.setattr(DynamicsModel, "step_function", lambda self, x0, inputs=None:
                        self.predict)
    monkeypatch.setattr(regressors, "symmetric_from_upper", plain_symmetric)


def _numbers(rec):
    return copy.deepcopy({k: rec[k] for k in ("metrics", "history", "uncertainty",
                                              "example_rollout", "learner")})


@pytest.mark.parametrize("task", ["pendulum", "dmc-cartpole"])
def test_a_run_over_the_ensemble_gives_the_plain_paths_numbers(task, tmp_path, monkeypatch):
    """Default DaD (the variant family, early stopping, the uncertainty score) over a
    small ensemble: every number of the record is the plain paths' one."""
    from dadbench.results.running.runner import run_experiment

    kw = dict(seed=0, trajectories=12, iterations=3, base="ensemble", out_dir=None,
              base_params={"n_members": 3, "base_params": {"n_features": 20}}, cache=tmp_path)
    orig, twins = DynamicsModel.step_function, []

    def spy(self, x0, inputs=None):
        step = orig(self, x0, inputs)
        twins.append(step != self.predict)
        return step

    monkeypatch.setattr(DynamicsModel, "step_function", spy)
    fast = _numbers(run_experiment(task, "dad", **kw))
    assert len(twins) > 20 and all(twins)  # every rollout of the run took the fast path
    _plain_paths(monkeypatch)
    plain = _numbers(run_experiment(task, "dad", **kw))
    assert len(fast["history"]) > 1
    for rec in (fast, plain):
        for h in rec["history"]:
            h.pop("fit_seconds", None)
        rec["learner"]["tuning"].pop("seconds")  # the member base's sigma / alpha search
    assert fast == plain
    assert np.isfinite(fast["uncertainty"]["crps"])


def test_dad_over_the_ensemble_fits_the_same_members_on_both_paths(monkeypatch):
    ds = generate(get_task("pendulum"), seed=1, trajectories=12)
    kw = dict(base="ensemble", base_params=ENS, tune="none", iterations=2, random_state=0)
    fast = DaD(**kw).fit(ds.part("train"), ds.part("val"))
    _plain_paths(monkeypatch)
    plain = DaD(**kw).fit(ds.part("train"), ds.part("val"))
    for a, b in zip(fast.model_.regressor.members_, plain.model_.regressor.members_,
                    strict=True):
        np.testing.assert_array_equal(_bits(a.coef_), _bits(b.coef_))
        np.testing.assert_array_equal(_bits(a.gram_), _bits(b.gram_))
