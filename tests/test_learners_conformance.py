"""The common conformance suite: every registered learner honours the same contract.

Parametrized over :func:`dadbench.learners.available_learners`, so a new built-in (or an
installed plugin) is checked without writing a test for it (cf. sklearn's test_common),
and over two datasets: an autonomous task (pendulum, n_u = 0) and a controlled one
(dmc-cartpole, n_u = 1, whose recorded inputs go to fit, predict, rollout and simulate).
"""
import inspect
import pickle
from types import SimpleNamespace

import numpy as np
import pytest
from sklearn.base import clone

from dadbench.data import generate
from dadbench.learners import IterativeLearner, available_learners
from dadbench.tasks import get_task

LEARNERS = sorted(available_learners())
BUILTIN = [n for n, c in available_learners().items() if c.__module__.startswith("dadbench.")]

# small settings, applied only where the learner has the parameter
_FAST = {"base_params": {"n_features": 40}, "iterations": 2, "max_iter": 3, "horizon": 3}


def _fast(cls, **extra):
    names = cls._get_param_names()
    return {k: v for k, v in {**_FAST, **extra}.items() if k in names}


@pytest.fixture(scope="module", params=["pendulum", "dmc-cartpole"])
def tiny(request):
    ds = generate(get_task(request.param), seed=1, trajectories=16)
    train, val = ds.part("train"), ds.part("val")
    U = {s: ds.part_inputs(s) for s in ("train", "val", "test")}
    for a in (train, val, *(u for u in U.values() if u is not None)):
        a.setflags(write=False)  # an in-place write in fit raises
    fit_kw = {} if ds.inputs is None else {"train_inputs": U["train"], "val_inputs": U["val"]}
    return SimpleNamespace(train=train, val=val, test=ds.part("test", clean=True),
                           U_test=U["test"], fit_kw=fit_kw, n_u=ds.n_inputs,
                           task=request.param)


@pytest.fixture(scope="module")
def fitted(tiny):
    """One fitted instance per learner, shared by the checks that only read it."""
    cache = {}

    def get(name):
        if name not in cache:
            cls = available_learners()[name]
            cache[name] = cls(**_fast(cls, random_state=0)).fit(tiny.train, tiny.val,
                                                               **tiny.fit_kw)
        return cache[name]

    return get


def _u0(tiny):
    return None if tiny.U_test is None else tiny.U_test[:, 0]


def test_registry_has_the_builtin_learners():
    for name in ("single-step", "dad", "lagged-error", "bptt", "dad-paper", "single-step-ms"):
        assert name in LEARNERS


@pytest.mark.parametrize("name", LEARNERS)
def test_init_only_stores_keyword_only_arguments(name):
    cls = available_learners()[name]
    sig = inspect.signature(cls.__init__)
    params = [p for p in sig.parameters.values() if p.name != "self"]
    assert all(p.kind is p.KEYWORD_ONLY for p in params), "arguments must be keyword-only"
    est = cls()
    assert sorted(vars(est)) == sorted(cls._get_param_names())
    for p in params:
        assert getattr(est, p.name) is p.default or getattr(est, p.name) == p.default
    assert cls.description and "\n" not in cls.description


@pytest.mark.parametrize("name", BUILTIN)
def test_every_builtin_learner_has_the_tuning_criterion(name):
    cls = available_learners()[name]
    assert "tune" in cls._get_param_names()
    assert cls().tune in ("one-step-cv", "multi-step-val")


@pytest.mark.parametrize("name", LEARNERS)
def test_get_set_params_and_clone(name):
    cls = available_learners()[name]
    est = cls(**_fast(cls, random_state=7))
    params = est.get_params()
    c = clone(est)
    assert type(c) is type(est) and c is not est
    assert c.get_params() == params
    assert est.set_params(random_state=11) is est and est.random_state == 11
    assert c.random_state == 7  # clone is independent


@pytest.mark.parametrize("name", LEARNERS)
def test_fit_returns_self_with_fitted_attributes_ending_in_underscore(name, tiny):
    cls = available_learners()[name]
    est = cls(**_fast(cls, random_state=0))
    before = set(vars(est))
    assert not hasattr(est, "model_")
    out = est.fit(tiny.train, tiny.val, **tiny.fit_kw)
    assert out is est
    new = set(vars(est)) - before
    assert new and all(a.endswith("_") for a in new), sorted(new)
    assert isinstance(est.history_, list) and est.history_
    assert all(isinstance(h, dict) for h in est.history_)
    # the constructor parameters are untouched by fit
    assert est.get_params() == cls(**_fast(cls, random_state=0)).get_params()


@pytest.mark.parametrize("name", LEARNERS)
def test_shapes_and_finite_output(name, tiny, fitted):
    test, U = tiny.test, tiny.U_test
    est = fitted(name)
    K, T, d = test.shape
    assert est.n_inputs == tiny.n_u
    one = est.predict(test[:, 0], _u0(tiny))
    assert one.shape == (K, d) and np.all(np.isfinite(one))
    ro = est.rollout(test[:, 0], 7, inputs=None if U is None else U[:, :7])
    assert ro.states.shape == (K, 8, d) and ro.diverged_at.shape == (K,)
    np.testing.assert_array_equal(ro.states[:, 0], test[:, 0])
    sim = est.simulate(test, U)
    assert sim.states.shape == (K, T, d) and np.all(np.isfinite(sim.states))


@pytest.mark.parametrize("name", LEARNERS)
def test_inputs_are_required_exactly_when_fitted_with_them(name, tiny, fitted):
    """A controlled model refuses to run without its inputs (and an autonomous one with
    inputs), with a one-line error, instead of silently predicting something else."""
    from dadbench.errors import DadbenchError

    est = fitted(name)
    x0 = tiny.test[:, 0]
    wrong = (np.zeros((len(x0), tiny.n_u + 1)) if tiny.n_u == 0 else None)
    with pytest.raises(DadbenchError, match="inputs"):
        est.predict(x0, wrong)
    if tiny.n_u:  # the inputs are used: other inputs give other predictions
        U = tiny.U_test[:, 0]
        assert not np.allclose(est.predict(x0, U), est.predict(x0, -U))


@pytest.mark.parametrize("name", LEARNERS)
def test_deterministic_under_a_seed(name, tiny, fitted):
    cls = available_learners()[name]
    a = fitted(name)
    b = cls(**_fast(cls, random_state=0)).fit(tiny.train, tiny.val, **tiny.fit_kw)
    np.testing.assert_array_equal(a.simulate(tiny.test, tiny.U_test).states,
                                  b.simulate(tiny.test, tiny.U_test).states)


@pytest.mark.parametrize("name", LEARNERS)
def test_does_not_mutate_inputs(name, tiny):
    tr, va = np.array(tiny.train), np.array(tiny.val)  # writeable copies
    tr0, va0 = tr.copy(), va.copy()
    kw = {k: np.array(v) for k, v in tiny.fit_kw.items()}
    kw0 = {k: v.copy() for k, v in kw.items()}
    cls = available_learners()[name]
    cls(**_fast(cls, random_state=0)).fit(tr, va, **kw)
    np.testing.assert_array_equal(tr, tr0)
    np.testing.assert_array_equal(va, va0)
    for k in kw:
        np.testing.assert_array_equal(kw[k], kw0[k])


@pytest.mark.parametrize("name", LEARNERS)
def test_fitted_learner_pickles_and_clone_is_unfitted(name, tiny, fitted):
    est = fitted(name)
    back = pickle.loads(pickle.dumps(est))
    x0, u0 = tiny.test[:, 0], _u0(tiny)
    np.testing.assert_array_equal(back.predict(x0, u0), est.predict(x0, u0))
    assert not hasattr(clone(est), "model_")


@pytest.mark.parametrize("name", BUILTIN)
def test_defaults_satisfy_the_declared_constraints_and_bad_values_fail(name):
    from dadbench.errors import InvalidParameterError

    cls = available_learners()[name]
    est = cls()
    est._validate_params()
    assert set(cls._parameter_constraints) <= set(est.get_params()) | {"base_params"}
    with pytest.raises(InvalidParameterError, match="target must be 'next' or 'delta'"):
        cls(target="bogus")._validate_params()


@pytest.mark.parametrize("name", BUILTIN)
def test_trial_params_are_parameters_and_keep_the_base(name):
    cls = available_learners()[name]
    ps = cls().get_params(deep=False)
    fast = cls.trial_params(ps)
    assert set(fast) <= set(ps)
    cls(**{**ps, **fast})._validate_params()
    assert fast.get("tune") == "none" and fast["base_params"]["n_features"] == 16
    assert all(fast[k] == 1 for k in ("iterations", "max_iter") if k in ps)


@pytest.mark.parametrize("name", [n for n in BUILTIN if issubclass(
    available_learners()[n], IterativeLearner)])
def test_iterative_learners_select_on_validation_with_iterate_0_a_candidate(name, fitted):
    est = fitted(name)
    scored = [h["val_nrmse_pct"] for h in est.history_ if h.get("val_nrmse_pct") is not None]
    best = est.history_[est.best_iteration_]["val_nrmse_pct"]
    assert best == min(scored) and best <= est.history_[0]["val_nrmse_pct"]
    assert est.fit_seconds_ > 0
