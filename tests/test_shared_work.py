"""Work the DaD learners no longer do twice, against the plain path, bit for bit: the
``dad`` family scores the shared iterate 0 once, not once per variant."""

import numpy as np

from dadbench.learners import DaD

BASE = {"n_features": 30, "sigma": 1.2, "alpha": 1e-6}


def _case(seed: int = 7):
    rng = np.random.default_rng(seed)
    return np.cumsum(0.3 * rng.normal(size=(36, 16, 3)), axis=1)


def _fit(trajs, **kw):
    return DaD(base_params=BASE, **kw).fit(trajs[:24], trajs[24:])


def test_family_scores_iterate_0_once_with_the_same_numbers(monkeypatch):
    """Each restart variant's iterate-0 record (train / val error) is the first variant's,
    equal to scoring iterate 0 afresh; the scoring runs once, not once per variant."""
    trajs = _case()
    firsts, scored = [], []
    real_run, real_scores = DaD.iterate, DaD._scores

    def run(self, *a, **k):
        real_run(self, *a, **k)
        firsts.append(dict(self.history_[0]))

    monkeypatch.setattr(DaD, "iterate", run)
    monkeypatch.setattr(DaD, "_scores", lambda self, *a: scored.append(1) or
                        real_scores(self, *a))
    est = _fit(trajs, iterations=2, patience=None, variants="restart-3,restart-5")
    m0 = est.single_step_model_
    fresh = {"train_nrmse_pct": est._score(m0, trajs[:24]),
             "val_nrmse_pct": est._score(m0, trajs[24:])}
    assert len(firsts) == 2
    for rec in firsts:
        assert {k: rec[k] for k in fresh} == fresh
    assert len(scored) == 1 + 2 + 2  # iterate 0 once, then each variant's 2 iterations


def test_family_fit_equals_the_plain_path_that_rescores_iterate_0(monkeypatch):
    """The default family (paper loop first, then the restarts) with iterate 0 scored
    once is the same fit, bit for bit, as each variant scoring it again."""
    trajs = _case(seed=5)
    shared = _fit(trajs, iterations=4, patience=2)
    real_run = DaD.iterate
    monkeypatch.setattr(DaD, "iterate", lambda self, *a, start_scores=None, **k:
                        real_run(self, *a, **k))
    plain = _fit(trajs, iterations=4, patience=2)
    assert shared.variants_ == plain.variants_
    assert shared.variant_ == plain.variant_
    assert shared.best_iteration_ == plain.best_iteration_
    strip = [{k: v for k, v in h.items() if k != "fit_seconds"} for h in shared.history_]
    assert strip == [{k: v for k, v in h.items() if k != "fit_seconds"}
                     for h in plain.history_]
    np.testing.assert_array_equal(shared.model_.regressor.coef_, plain.model_.regressor.coef_)
