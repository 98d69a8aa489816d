"""Member rollouts through the shared rollout, the NLL and CRPS against plain references,
and the uncertainty scorer on a small fitted learner."""

import numpy as np
import pytest
from scipy import integrate, stats

from dadbench.data import generate
from dadbench.learners import DaD, SingleStep
from dadbench.model.dynamics import DynamicsModel
from dadbench.model.rollout import rollout_plain
from dadbench.model.uncertainty import (
    ensemble_crps,
    gaussian_nll,
    member_rollouts,
    probabilistic_scores,
)
from dadbench.results.running.uncertainty import UncertaintyScorer
from dadbench.tasks import get_task

ENS = {"base": "rff", "base_params": {"n_features": 30, "sigma": 3.0, "alpha": 1e-4},
       "n_members": 3}


def test_gaussian_nll_is_scipys():
    rng = np.random.default_rng(0)
    y, mu, s = rng.normal(size=50), rng.normal(size=50), rng.uniform(0.1, 2, size=50)
    np.testing.assert_allclose(gaussian_nll(y, mu, s), -stats.norm.logpdf(y, mu, s),
                               rtol=1e-12)


def _crps_integral(xs, y):
    """Brute force: the integral of (F_M(z) - 1{z >= y})^2 over z, piecewise exactly."""
    pts = np.sort(np.r_[xs, y])
    F = lambda z: np.mean(xs <= z)  # noqa: E731
    total = 0.0
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        if b > a:
            total += integrate.quad(lambda z: (F(z) - float(z >= y)) ** 2, a, b)[0]
    return total


@pytest.mark.parametrize("M", [1, 2, 5])
def test_ensemble_crps_is_the_integral(M):
    rng = np.random.default_rng(M)
    members = rng.normal(size=(M, 7))
    y = rng.normal(size=7)
    got = ensemble_crps(members, y)
    ref = [_crps_integral(members[:, j], y[j]) for j in range(7)]
    np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-10)
    if M == 1:
        np.testing.assert_allclose(got, np.abs(members[0] - y))


def test_probabilistic_scores_against_plain_loops():
    rng = np.random.default_rng(1)
    M, K, T, d = 4, 3, 6, 2
    truth = rng.normal(size=(K, T, d)) * [1.0, 10.0]
    members = truth[None] + rng.normal(size=(M, K, T, d)) * [0.3, 5.0]
    out = probabilistic_scores(members, truth)
    scale = truth[:, 1:].reshape(-1, d).std(axis=0)
    nll = np.zeros(T - 1)
    crps = np.zeros(T - 1)
    for t in range(1, T):
        for k in range(K):
            for c in range(d):
                xs, y = members[:, k, t, c] / scale[c], truth[k, t, c] / scale[c]
                nll[t - 1] -= stats.norm.logpdf(y, xs.mean(), max(xs.std(ddof=1), 1e-3))
                crps[t - 1] += _crps_integral(xs, y)
    nll /= K * d
    crps /= K * d
    np.testing.assert_allclose(out["nll_per_step"], nll, rtol=1e-10)
    np.testing.assert_allclose(out["crps_per_step"], crps, rtol=1e-7)
    assert out["nll"] == pytest.approx(nll.mean()) and out["crps"] == pytest.approx(crps.mean())
    # a wider, well-centred spread beats an overconfident one on the NLL
    tight = truth[None] + 1e-3 * (members - truth[None]) + 0.5
    assert probabilistic_scores(tight, truth)["nll"] > out["nll"]
    with pytest.raises(ValueError, match="at least 2 members"):
        probabilistic_scores(members[:1], truth)


@pytest.fixture(scope="module")
def pend():
    ds = generate(get_task("pendulum"), seed=0, trajectories=16)
    ss = SingleStep(base="ensemble", base_params=ENS, tune="none").fit(ds.part("train"),
                                                                    ds.part("val"))
    return ds, ss


def test_member_rollouts_are_each_members_plain_rollout(pend):
    ds, ss = pend
    test = ds.part("test", clean=True)
    states, div = member_rollouts(ss, test)
    M = len(ss.model_.regressor.members_)
    assert states.shape == (M, *test.shape) and div.shape == (M, len(test))
    for i, member in enumerate(ss.model_.regressor.members_):
        m = DynamicsModel(member, target=ss.model_.target, bounds=ss.model_.bounds)
        ref = rollout_plain(m.predict, test[:, 0], test.shape[1] - 1, bounds=m.bounds)
        np.testing.assert_allclose(states[i], ref.states, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(div[i], ref.diverged_at)
    assert not np.allclose(states[0], states[1])


def test_scorer_applies_to_ensembles_and_scores_the_test_split(pend):
    ds, ss = pend
    scorer = UncertaintyScorer()
    assert scorer.name == "uncertainty"
    task = get_task("pendulum")
    assert scorer.applies(task, ds, options={"base": "ensemble"})
    assert not scorer.applies(task, ds, options={"base": "rff"})
    assert scorer.applies(task, ds, options={"base": None, "learner": ss})
    out = scorer.score(ss, ss.model_, ds, task, seed=0)["uncertainty"]
    test = ds.part("test", clean=True)
    ref = probabilistic_scores(member_rollouts(ss, test)[0], test)
    assert out["nll"] == ref["nll"] and out["crps_per_step"] == ref["crps_per_step"]
    assert len(out["nll_per_step"]) == test.shape[1] - 1
    assert out["baseline"]["crps"] == ref["crps"]  # the baseline here is the same model
    rff = SingleStep(base="rff", base_params={"n_features": 20}, tune="none").fit(
        ds.part("train"), ds.part("val"))
    with pytest.raises(ValueError, match="bootstrap ensemble"):
        scorer.score(rff, None, ds, task, seed=0)
    assert "baseline" not in scorer.score(ss, rff.model_, ds, task, seed=0)["uncertainty"]


def test_scorer_on_dad_over_an_ensemble_of_a_controlled_task():
    ds = generate(get_task("dmc-cartpole"), seed=0, trajectories=16)
    kw = {"train_inputs": ds.part_inputs("train"), "val_inputs": ds.part_inputs("val")}
    dad = DaD(base="ensemble", base_params=ENS, tune="none", iterations=1, variants=None,
              random_state=0).fit(ds.part("train"), ds.part("val"), **kw)
    out = UncertaintyScorer().score(dad, dad.single_step_model_, ds, get_task("dmc-cartpole"),
                                    seed=0)["uncertainty"]
    test, U = ds.part("test", clean=True), ds.part_inputs("test")
    ref = probabilistic_scores(member_rollouts(dad, test, U)[0], test)
    assert out["crps"] == ref["crps"] and np.isfinite(out["baseline"]["nll"])


def test_a_run_over_an_ensemble_records_its_uncertainty_and_others_do_not(tmp_path):
    """The scorer is registered: run_experiment puts the ensemble's scores in the record,
    equal to the scorer called on the same fitted learner; an RFF run has none."""
    from dadbench.results.running.runner import run_experiment
    from dadbench.results.running.scorers import SCORERS

    assert "uncertainty" in SCORERS
    kw = dict(seed=0, trajectories=12, out_dir=None, cache=tmp_path)
    rec = run_experiment("pendulum", "single-step", base="ensemble", base_params=ENS,
                         learner_params={"tune": "none"}, **kw)
    assert np.isfinite(rec["uncertainty"]["crps"]) and np.isfinite(rec["uncertainty"]["nll"])
    horizon = rec["metrics"]["test"]["horizon_rmse"]  # from x_0 (error 0) on
    assert horizon[0] == 0 and len(rec["uncertainty"]["crps_per_step"]) == len(horizon) - 1
    assert "uncertainty" not in run_experiment("pendulum", "single-step",
                                               learner_params={"tune": "none"}, **kw)
