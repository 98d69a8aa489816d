"""Divergence is data, not a crash.

A learned model built to blow up (``Times10``: x_{t+1} = 10 x_t) must be stopped at the
bound, flagged with its divergence step, scored by the documented finite rule (the row
holds its last in-bound prediction), reported in the metrics and the record, and never
feed a non-finite or out-of-bound point into DaD's aggregate.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from sklearn.base import BaseEstimator, RegressorMixin

from dadbench.learners.dad import dad_pairs
from dadbench.model.dynamics import DynamicsModel
from dadbench.model.metrics import evaluate, trajectory_nrmse
from dadbench.model.rollout import (
    DIVERGENCE_FACTOR,
    data_bounds,
    held_steps,
    rollout,
    rollout_plain,
)
from dadbench.results.running.runner import run_experiment


class Times10(RegressorMixin, BaseEstimator):
    """A base regressor built to blow up: predicts 10 * x whatever it was fit on."""

    def __sklearn_tags__(self):  # multi-output, so dadbench does not wrap it per output
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    def fit(self, X, Y):
        return self

    def predict(self, X):
        return 10.0 * np.asarray(X, dtype=np.float64)


class NaNRight:
    """Identity on rows with x[0] <= 0, NaN on the others."""

    def fit(self, X, Y):
        return self

    def predict(self, X):
        X = np.asarray(X, dtype=np.float64)
        out = X.copy()
        out[X[:, 0] > 0] = np.nan
        return out


class Overflow:
    """Squares its input times 1e100: overflows to inf within a few steps."""

    def fit(self, X, Y):
        return self

    def predict(self, X):
        X = np.asarray(X, dtype=np.float64)
        return 1e100 * X * X + 1.0


def _trajs(K=8, T=7, d=3, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, size=(K, T, d))


def _expected_times10(x0, hi, lo, steps):
    """First t with 10**t * x0 out of [lo, hi] (or -1), computed independently."""
    out = np.full(len(x0), -1)
    for k, x in enumerate(x0):
        for t in range(1, steps + 1):
            y = x * 10.0**t
            if np.any(y > hi) or np.any(y < lo):
                out[k] = t
                break
    return out


def test_bounds_are_the_documented_multiple_of_the_range():
    tr = _trajs()
    lo, hi = data_bounds(tr)
    flat = tr.reshape(-1, 3)
    c, w = (flat.min(0) + flat.max(0)) / 2, flat.max(0) - flat.min(0)
    np.testing.assert_allclose(lo, c - DIVERGENCE_FACTOR * w)
    np.testing.assert_allclose(hi, c + DIVERGENCE_FACTOR * w)


def test_blowup_is_stopped_flagged_and_held():
    tr = _trajs()
    bounds = data_bounds(tr)
    x0 = tr[:, 0]
    steps = 6
    ro = rollout(Times10().predict, x0, steps, bounds=bounds)
    expect = _expected_times10(x0, bounds[1], bounds[0], steps)
    assert_array_equal(ro.diverged_at, expect)
    assert (expect > 0).all()  # every row blows up within the horizon
    assert np.all(np.isfinite(ro.states))
    for k, t_div in enumerate(expect):
        for t in range(t_div):  # in bound: the true 10**t * x0
            np.testing.assert_allclose(ro.states[k, t], x0[k] * 10.0**t, rtol=1e-15)
        for t in range(t_div, steps + 1):  # held at the last in-bound prediction
            assert_array_equal(ro.states[k, t], ro.states[k, t_div - 1])
        assert np.all(ro.states[k] >= bounds[0]) and np.all(ro.states[k] <= bounds[1])
    # the batched fast path equals the plain reference, bit for bit
    ref = rollout_plain(Times10().predict, x0, steps, bounds=bounds)
    assert_array_equal(ro.states, ref.states)
    assert_array_equal(ro.diverged_at, ref.diverged_at)


def test_nonfinite_prediction_is_divergence_even_without_bounds():
    x0 = _trajs()[:, 0]
    ro = rollout(NaNRight().predict, x0, 5, bounds=None)
    right = x0[:, 0] > 0
    assert right.any() and (~right).any()
    assert_array_equal(ro.diverged_at, np.where(right, 1, -1))
    assert np.all(np.isfinite(ro.states))
    assert_array_equal(ro.states[right], np.repeat(x0[right][:, None], 6, axis=1))
    ref = rollout_plain(NaNRight().predict, x0, 5)
    assert_array_equal(ro.states, ref.states)


def test_overflow_to_inf_is_caught_without_warnings():
    x0 = _trajs()[:, 0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow RuntimeWarning would fail here
        ro = rollout(Overflow().predict, x0, 8, bounds=None)
    assert ro.diverged.all() and np.all(np.isfinite(ro.states))
    assert_array_equal(ro.diverged_at, rollout_plain(Overflow().predict, x0, 8).diverged_at)


def test_evaluate_scores_divergence_by_the_documented_finite_rule():
    tr = _trajs(K=10, T=8)
    model = DynamicsModel(Times10(), target="next", bounds=data_bounds(tr))
    m = evaluate(model, tr)
    ro = model.simulate(tr)
    assert m["diverged_fraction"] == 1.0
    assert m["divergence_steps"] == ro.diverged_at.tolist()
    assert m["mean_divergence_step"] == pytest.approx(ro.diverged_at.mean())
    # the score is the paper's metric on the held trajectory: finite and large
    expect = 100.0 * trajectory_nrmse(ro.states, tr)
    np.testing.assert_allclose(m["per_trajectory_pct"], expect)
    assert np.isfinite(m["nrmse_pct"]) and m["nrmse_pct"] > 100.0
    json.dumps(m, allow_nan=False)  # a record can hold it


def test_evaluate_partial_divergence_share():
    tr = _trajs(K=10, T=6)
    model = DynamicsModel(NaNRight(), target="next", bounds=data_bounds(tr))
    m = evaluate(model, tr)
    right = tr[:, 0, 0] > 0
    assert m["diverged_fraction"] == pytest.approx(right.mean())
    assert m["mean_divergence_step"] == 1.0
    assert np.isfinite(m["nrmse_pct"])


@pytest.mark.parametrize("horizon", [None, 3])
@pytest.mark.parametrize("starts", ["every", "first"])
def test_dad_pairs_never_aggregates_diverged_points(starts, horizon):
    tr = _trajs(K=6, T=9)
    bounds = data_bounds(tr)
    model = DynamicsModel(Times10(), target="next", bounds=bounds)
    Xh, Xn, info = dad_pairs(model, tr, starts=starts, horizon=horizon)
    assert np.all(np.isfinite(Xh)) and np.all(np.isfinite(Xn))
    assert np.all(Xh >= bounds[0]) and np.all(Xh <= bounds[1])
    # count the pairs by hand: prediction j of a start s is kept while it is in bound
    K, T, _ = tr.shape
    s_idx = [0] if starts == "first" else list(range(T - 2))
    H = T - 2 if horizon is None else min(horizon, T - 2)
    n = 0
    n_div = 0
    for s in s_idx:
        div = _expected_times10(tr[:, s], bounds[1], bounds[0], H)
        # a rollout counts as diverged when it loses pairs: at or before its last pair
        n_div += int(np.sum((div > 0) & (div <= min(H, T - 2 - s))))
        for k in range(K):
            for j in range(1, H + 1):
                if s + j + 1 <= T - 1 and (div[k] < 0 or j < div[k]):
                    n += 1
    assert len(Xh) == n == info["added"]
    assert info["diverged_rollouts"] == n_div > 0
    # each kept input is a genuine (in-bound) prediction 10**j x_s: never a held copy
    assert len(np.unique(Xh, axis=0)) == len(Xh)


def test_dad_pairs_drops_nonfinite_predictions():
    tr = _trajs(K=6, T=7)
    model = DynamicsModel(NaNRight(), target="next", bounds=None)
    Xh, Xn, info = dad_pairs(model, tr, starts="every", horizon=None)
    assert np.all(np.isfinite(Xh)) and np.all(np.isfinite(Xn))
    assert np.all(Xh[:, 0] <= 0)  # only rows that never went NaN
    assert info["diverged_rollouts"] > 0


def test_dad_fit_over_a_blowup_base_is_recorded_not_crashed(tmp_path):
    rec = run_experiment("pendulum", "dad", seed=0, trajectories=12, iterations=2,
                         base=Times10(), out_dir=tmp_path / "runs", cache=tmp_path / "cache")
    m = rec["metrics"]["test"]
    assert m["diverged_fraction"] == 1.0
    assert np.isfinite(m["nrmse_pct"]) and m["mean_divergence_step"] >= 1
    assert all(s >= 1 for s in m["divergence_steps"])
    assert rec["metrics"]["baseline"]["test"]["diverged_fraction"] == 1.0
    for h in rec["history"]:
        assert np.isfinite(h["val_nrmse_pct"]) and np.isfinite(h["train_nrmse_pct"])
    # the record on disk is strict JSON (no NaN / Infinity tokens)
    text = Path(rec["path"]).read_text()

    def _reject(tok):
        raise AssertionError(f"non-finite token {tok} in the record")

    back = json.loads(text, parse_constant=_reject)
    assert back["metrics"]["test"]["diverged_fraction"] == 1.0
    assert "Times10" in back["learner"]["params"]["base"]  # an instance is labelled by its repr


def test_cli_reports_divergence_of_an_imported_blowup_model(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]),
        DADBENCH_CACHE=str(tmp_path / "cache"), OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1", MUJOCO_GL="disable")
    res = subprocess.run(
        [sys.executable, "-m", "dadbench.cli", "run", "-t", "pendulum", "-l", "single-step",
         "-k", "12", "--base", "test_divergence:Times10", "--json", "--out",
         str(tmp_path / "runs")], capture_output=True, text=True, env=env, timeout=120,
        check=False)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "warning" not in res.stderr
    row = json.loads(res.stdout)
    assert row["diverged_fraction"] == 1.0 and np.isfinite(row["test_nrmse_pct"])


def test_held_steps_start_at_the_divergence_step():
    np.testing.assert_array_equal(
        held_steps(np.array([-1, 1, 3]), 4),
        [[False] * 4, [True] * 4, [False, False, True, True]])
    assert held_steps(np.array([[2, -1]]), 2).shape == (1, 2, 2)
