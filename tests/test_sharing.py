"""The work shared by the cells of one dataset (dadbench.model.tuning_cache) gives exactly
the plain path's results: the tuning, the single-step fit and whole learner fits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dadbench.learners import make_learner
from dadbench.learners.trial import trial_inputs, trial_trajectories
from dadbench.model.dynamics import make_targets, one_step_pairs
from dadbench.model.regressors import RFFRidge, make_regressor
from dadbench.model.rollout import data_bounds
from dadbench.model.tuning import tune_rff
from dadbench.model.tuning_cache import memo_key, shared_fit, shared_tune, sharing
from dadbench.results.grids import Cell, Grid
from dadbench.results.running.executors import shared_dir
from dadbench.results.running.schedule import order_cells, recorded_costs
from dadbench.results.running.sweep import plan, run_sweep


@pytest.fixture(scope="module")
def data():
    train = trial_trajectories(10, 25, 4, seed=1)
    val = trial_trajectories(5, 25, 4, seed=2)
    return train, val


def _entries(folder):
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))


@pytest.mark.parametrize("criterion", ["one-step-cv", "multi-step-val"])
def test_shared_tune_equals_plain(tmp_path, data, criterion):
    train, val = data
    kw = dict(target="next", criterion=criterion, val=val, fixed={"n_features": 24},
              random_state=3, bounds=data_bounds(train), sigmas=(0.5, 1.0), alphas=(1e-6, 1e-2))
    plain = tune_rff(train, **kw)
    with sharing(tmp_path):
        miss = shared_tune(train, **kw)
        hit = shared_tune(train, **kw)
    assert (miss[2], hit[2]) == (False, True)
    assert miss[:2] == plain and hit[:2] == plain  # floats compare exactly
    assert len(_entries(tmp_path)) == 1
    assert shared_tune(train, **kw) == (*plain, False)  # outside a block: no memo


def test_shared_fit_restores_the_fitted_state_bit_for_bit(tmp_path, data):
    train, _ = data
    X, Xn = one_step_pairs(train)
    Y = make_targets(X, Xn, "next")
    plain = RFFRidge(n_features=20, sigma=1.5, alpha=1e-4, random_state=2).fit(X, Y)
    with sharing(tmp_path):
        a = shared_fit(RFFRidge(n_features=20, sigma=1.5, alpha=1e-4, random_state=2), X, Y)
        b = shared_fit(RFFRidge(n_features=20, sigma=1.5, alpha=1e-4, random_state=2), X, Y)
    for reg in (a, b):
        assert vars(reg).keys() == vars(plain).keys()
        for k, v in vars(plain).items():
            got = vars(reg)[k]
            assert type(got) is type(v), k
            if isinstance(v, np.ndarray):
                assert got.dtype == v.dtype
                np.testing.assert_array_equal(got, v)
            else:
                assert got == v, k
        np.testing.assert_array_equal(reg.predict(X[:7]), plain.predict(X[:7]))
        # the normal equations go on growing exactly as after a plain fit
        np.testing.assert_array_equal(reg.partial_fit(X[:9], Y[:9]).coef_,
                                      plain.__class__(**plain.get_params()).fit(X, Y)
                                      .partial_fit(X[:9], Y[:9]).coef_)
    assert len(_entries(tmp_path)) == 1


def test_shared_fit_other_parameters_and_data_are_other_entries(tmp_path, data):
    train, _ = data
    X, Xn = one_step_pairs(train)
    with sharing(tmp_path):
        shared_fit(RFFRidge(n_features=20, random_state=2), X, Xn)
        shared_fit(RFFRidge(n_features=20, random_state=3), X, Xn)
        shared_fit(RFFRidge(n_features=20, random_state=2), X, Xn + 1e-12)
    assert len(_entries(tmp_path)) == 3
    assert memo_key("fit", {"X": X}, {"a": 1}) != memo_key("fit", {"X": X.astype(np.float32)},
                                                           {"a": 1})


def test_a_corrupt_entry_is_recomputed(tmp_path, data):
    train, val = data
    X, Xn = one_step_pairs(train)
    kw = dict(criterion="one-step-cv", val=val, fixed={"n_features": 16}, sigmas=(1.0,))
    with sharing(tmp_path):
        shared_tune(train, **kw)
        shared_fit(RFFRidge(n_features=16), X, Xn)
        for name in _entries(tmp_path):
            (tmp_path / name).write_bytes(b"not a memo")
        with pytest.warns(UserWarning, match="cannot be trusted.*recomputing") as got:
            assert shared_tune(train, **kw)[2] is False
            reg = shared_fit(RFFRidge(n_features=16), X, Xn)
        assert len(got) == 2  # one warning per entry
        np.testing.assert_array_equal(reg.coef_, RFFRidge(n_features=16).fit(X, Xn).coef_)
        assert shared_tune(train, **kw)[2] is True


def test_other_bases_are_fit_not_memoized(tmp_path, data):
    train, _ = data
    X, Xn = one_step_pairs(train)
    with sharing(tmp_path):
        shared_fit(make_regressor("sklearn.tree:DecisionTreeRegressor", {}), X, Xn)
    assert _entries(tmp_path) == []


def _fit_outcome(learner, params, train, val, inputs):
    est = make_learner(learner, **params).fit(train, val, **inputs)
    hist = [{k: v for k, v in h.items() if "seconds" not in k} for h in est.history_]
    return est, hist


@pytest.mark.parametrize("learner,params", [
    ("single-step", {}),
    ("dad", {"iterations": 2}),
    ("lagged-error", {"iterations": 1}),
    ("bptt", {"max_iter": 2}),
    ("single-step-ms", {}),
])
def test_learners_fit_the_same_with_sharing(tmp_path, learner, params):
    """Two cells on one dataset: the second reuses the first's tuning and fit, and every
    learner's history and predictions equal the unshared fit's, bit for bit."""
    train = trial_trajectories(10, 20, 4, seed=5)
    val = trial_trajectories(4, 20, 4, seed=6)
    inputs = {"train_inputs": trial_inputs(10, 20, 2, seed=7),
              "val_inputs": trial_inputs(4, 20, 2, seed=8)}
    params = {"base_params": {"n_features": 16}, **params}
    plain, h_plain = _fit_outcome(learner, params, train, val, inputs)
    with sharing(tmp_path):
        first, h_first = _fit_outcome(learner, params, train, val, inputs)
        shared, h_shared = _fit_outcome(learner, params, train, val, inputs)
    assert (first.tuning_["shared"], shared.tuning_["shared"]) == (False, True)
    assert h_first == h_plain and h_shared == h_plain
    assert shared.base_params_ == plain.base_params_
    assert shared.tuning_["table"] == plain.tuning_["table"]
    X = val[:, :5].reshape(-1, 4)
    U = inputs["val_inputs"][:, :5].reshape(-1, 2)
    np.testing.assert_array_equal(shared.predict(X, U), plain.predict(X, U))
    np.testing.assert_array_equal(first.predict(X, U), plain.predict(X, U))


def test_cells_of_one_dataset_share_one_tuning(tmp_path):
    """single-step, dad and bptt (target "next", the paper's criterion) use one entry."""
    train = trial_trajectories(10, 20, 4, seed=5)
    val = trial_trajectories(4, 20, 4, seed=6)
    bp = {"base_params": {"n_features": 16}}
    with sharing(tmp_path):
        hits = [_fit_outcome(lr, {**bp, **p}, train, val, {})[0].tuning_["shared"]
                for lr, p in (("single-step", {}), ("dad", {"iterations": 1}),
                              ("bptt", {"max_iter": 1}))]
    assert hits == [False, True, True]
    assert len([e for e in _entries(tmp_path) if e.startswith("tune-")]) == 1


def _cell(task, learner, seed, base="rff"):
    cfg = {"task_id": task, "seed": seed, "trajectories": 100, "base": base}
    return Cell(task_ref=task, learner=learner, base=base, seed=seed, trajectories=100,
                iterations=None, config=cfg, config_hash=f"{task}{learner}{seed}{base}")


def test_schedule_groups_a_dataset_longest_first_seed_major():
    cells = [_cell(t, lr, s) for s in (0, 1) for t in ("a-v0", "b-v0")
             for lr in ("single-step", "dad", "bptt")]
    costs = {("b-v0", "bptt", "rff"): 500.0}  # b's datasets have the most work
    got = [(c.seed, c.config["task_id"], c.learner) for c in order_cells(cells, costs)]
    assert got[:6] == [(0, "b-v0", "bptt"), (0, "b-v0", "dad"), (0, "b-v0", "single-step"),
                       (0, "a-v0", "bptt"), (0, "a-v0", "dad"), (0, "a-v0", "single-step")]
    assert [g[0] for g in got] == [0] * 6 + [1] * 6
    assert sorted(got) == sorted((c.seed, c.config["task_id"], c.learner) for c in cells)


def test_recorded_costs_read_the_runs_folder(tmp_path):
    for i, w in enumerate((10.0, 30.0)):
        (tmp_path / f"r{i}.json").write_text(json.dumps(
            {"config": {"task_id": "a-v0", "learner": "dad", "base": "rff"},
             "timings": {"wall_seconds": w}}))
    (tmp_path / "junk.json").write_text("{")
    assert recorded_costs(tmp_path) == {("a-v0", "dad", "rff"): 20.0}
    assert recorded_costs(tmp_path / "none") == {}


def test_a_sweep_shares_one_tuning_per_dataset(tmp_path):
    """The cells of one dataset (single-step and dad on pendulum seed 0) tune once,
    through ``<cache>/shared``; the records say which cell reused it."""
    grid = Grid(tasks=["pendulum"], learners=["single-step", "dad"], bases=["rff"],
                seeds=[0], trajectories=8, iterations=1, base_params={"n_features": 16})
    res = run_sweep(plan(grid), out_dir=tmp_path / "runs", jobs=1, cache=tmp_path / "c")
    assert res.ran == 2 and not res.failed, res.failed
    recs = [json.loads(p.read_text()) for p in sorted((tmp_path / "runs").glob("*.json"))]
    shared = sorted(r["learner"]["tuning"]["shared"] for r in recs)
    assert shared == [False, True]
    assert len(list(shared_dir(tmp_path / "c").glob("tune-*.json"))) == 1


def test_an_unwritable_memo_folder_only_turns_sharing_off(tmp_path, data):
    train, val = data
    blocker = tmp_path / "file"
    blocker.write_text("a file where the memo folder should be")
    kw = dict(criterion="one-step-cv", val=val, fixed={"n_features": 16}, sigmas=(1.0,))
    with sharing(blocker / "shared"):
        assert shared_tune(train, **kw) == (*tune_rff(train, **kw), False)
        X, Xn = one_step_pairs(train)
        np.testing.assert_array_equal(shared_fit(RFFRidge(n_features=16), X, Xn).coef_,
                                      RFFRidge(n_features=16).fit(X, Xn).coef_)


def test_an_edited_tuning_entry_is_detected_and_the_result_unchanged(tmp_path, data):
    """The silent wrong result of an edited memo: a tuning file whose alpha was changed by
    hand (still valid JSON) is caught by its seal, recomputed with one warning, and the
    learner's validation error is the plain fit's, bit for bit."""
    train, val = data
    params = {"base_params": {"n_features": 16}}
    plain, _ = _fit_outcome("single-step", params, train, val, {})
    with sharing(tmp_path):
        _fit_outcome("single-step", params, train, val, {})
        (tune_file,) = tmp_path.glob("tune-*.json")
        doc = json.loads(tune_file.read_text())
        doc["body"]["best"]["alpha"] = 10.0  # a plausible but wrong value
        tune_file.write_text(json.dumps(doc))
        for fit_file in tmp_path.glob("fit-*.npz"):
            fit_file.unlink()
        with pytest.warns(UserWarning, match="does not match its checksum") as got:
            edited, _ = _fit_outcome("single-step", params, train, val, {})
        assert len(got) == 1
    assert edited.tuning_["shared"] is False
    assert edited.base_params_ == plain.base_params_
    X, _ = one_step_pairs(val)
    np.testing.assert_array_equal(edited.predict(X), plain.predict(X))


def test_a_fit_entry_copied_over_another_keys_is_detected(tmp_path, data):
    train, _ = data
    X, Xn = one_step_pairs(train)
    with sharing(tmp_path):
        shared_fit(RFFRidge(n_features=16, random_state=1), X, Xn)
        shared_fit(RFFRidge(n_features=16, random_state=2), X, Xn)
        a, b = sorted(tmp_path.glob("fit-*.npz"))
        b.write_bytes(a.read_bytes())
        with pytest.warns(UserWarning, match="holds the result of key"):
            r1 = shared_fit(RFFRidge(n_features=16, random_state=1), X, Xn)
            r2 = shared_fit(RFFRidge(n_features=16, random_state=2), X, Xn)
    for r, rs in ((r1, 1), (r2, 2)):
        np.testing.assert_array_equal(r.coef_,
                                      RFFRidge(n_features=16, random_state=rs).fit(X, Xn).coef_)
