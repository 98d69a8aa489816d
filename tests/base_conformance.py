"""The learner contract checked over a given base (``--base sindy``, ``--base ensemble``):
the checks of ``test_learners_conformance.py`` that a base can break, for the learners
that take any base, on an autonomous and a controlled task."""

import pickle

import numpy as np
import pytest
from sklearn.base import clone

from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.learners import IterativeLearner, available_learners
from dadbench.tasks import get_task

#: The built-in learners that take any base regressor (lagged-error and bptt need a
#: normal-equation / RFF base).
ANY_BASE = ("single-step", "single-step-ms", "dad", "dad-paper")
TASKS = ("pendulum", "dmc-cartpole")


def tiny(task: str):
    ds = generate(get_task(task), seed=1, trajectories=16)
    train, val = ds.part("train"), ds.part("val")
    for a in (train, val):
        a.setflags(write=False)  # an in-place write in fit raises
    kw = {} if ds.inputs is None else {"train_inputs": ds.part_inputs("train"),
                                       "val_inputs": ds.part_inputs("val")}
    return ds, train, val, kw


def check_learner_over_base(name: str, task: str, base: str, base_params: dict) -> None:
    ds, train, val, kw = tiny(task)
    cls = available_learners()[name]
    fast = {"iterations": 1, "variants": None, "tune": "none"}
    params = {k: v for k, v in fast.items() if k in cls._get_param_names()}

    def make():
        return cls(base=base, base_params=base_params, random_state=0, **params)

    est = make()
    before = set(vars(est))
    assert est.fit(train, val, **kw) is est
    new = set(vars(est)) - before
    assert new and all(a.endswith("_") for a in new), sorted(new)
    assert est.get_params() == make().get_params()
    test, U = ds.part("test", clean=True), ds.part_inputs("test")
    K, T, d = test.shape
    assert est.n_inputs == ds.n_inputs
    sim = est.simulate(test, U)
    assert sim.states.shape == (K, T, d) and np.all(np.isfinite(sim.states))
    u0 = None if U is None else U[:, 0]
    one = est.predict(test[:, 0], u0)
    assert one.shape == (K, d) and np.all(np.isfinite(one))
    with pytest.raises(DadbenchError, match="inputs"):
        est.predict(test[:, 0], None if U is not None else np.zeros((K, 1)))
    if U is not None:
        assert not np.allclose(one, est.predict(test[:, 0], -u0))
    again = make().fit(train, val, **kw)
    np.testing.assert_array_equal(again.simulate(test, U).states, sim.states)
    back = pickle.loads(pickle.dumps(est))
    np.testing.assert_array_equal(back.predict(test[:, 0], u0), one)
    assert not hasattr(clone(est), "model_")
    if isinstance(est, IterativeLearner):
        scored = [h["val_nrmse_pct"] for h in est.history_]
        best = est.history_[est.best_iteration_]["val_nrmse_pct"]
        assert best == min(scored) and best <= est.history_[0]["val_nrmse_pct"]
