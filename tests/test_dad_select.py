"""The default ``dad``: a variant family chosen on the validation split only."""

import dataclasses
import math

import numpy as np
import pytest

from dadbench.data import generate
from dadbench.errors import InvalidParameterError
from dadbench.learners import DaD
from dadbench.learners.dad_select import FAMILY
from dadbench.results.running.runner import run_experiment
from dadbench.tasks import get_task

LP = {"iterations": 6, "patience": 3}
BP = {"n_features": 60}


@pytest.fixture(scope="module")
def pend():
    task = get_task("pendulum")
    return task, generate(task, seed=0, trajectories=60)


def _choice(task, ds):
    r = run_experiment(task, "dad", seed=0, dataset=ds, out_dir=None, learner_params=LP,
                       base_params=BP)
    lr = r["learner"]
    return (lr["variant"], lr["best_iteration"], lr["variants"]), r["metrics"]["test"]


def _replace(ds, rows, src, scale=1.0):
    obs, st = ds.obs.copy(), ds.states.copy()
    obs[rows], st[rows] = ds.obs[src] * scale, ds.states[src] * scale
    return dataclasses.replace(ds, obs=obs, states=st)


def test_choice_uses_validation_never_test(pend):
    task, ds = pend
    tr, va, te = (ds.splits[k] for k in ("train", "val", "test"))
    base, test0 = _choice(task, ds)
    # other test trajectories: the test score moves, the choice cannot
    moved, test1 = _choice(task, _replace(ds, te, tr[: len(te)], 0.9))
    assert test1["nrmse_pct"] != pytest.approx(test0["nrmse_pct"])
    assert moved == base
    # other validation trajectories: the curves, and here the winning variant, change
    other, _ = _choice(task, _replace(ds, va, tr[12: 12 + len(va)]))
    assert other[2] != base[2]
    assert other[0] != base[0]


def test_winner_is_the_best_iterate_over_all_variants(pend):
    _, ds = pend
    train, val = ds.part("train"), ds.part("val")
    dad = DaD(**LP, base_params=BP).fit(train, val)
    assert set(dad.variants_) == set(FAMILY)
    best = min(min(v["val_curve"]) for v in dad.variants_.values())
    assert dad.variants_[dad.variant_]["best_val_pct"] == pytest.approx(best)
    assert [h["val_nrmse_pct"] for h in dad.history_] == dad.variants_[dad.variant_][
        "val_curve"]
    assert dad.history_[dad.best_iteration_]["val_nrmse_pct"] == pytest.approx(best)
    # iterate 0 is shared: every curve starts at the single-step model's error
    assert len({v["val_curve"][0] for v in dad.variants_.values()}) == 1
    # early stopping on the family's best, replayed plainly in family order
    best = math.inf
    for name in FAMILY:
        curve = dad.variants_[name]["val_curve"]
        last = 0  # the last iterate that beat every earlier one, of all variants
        for it, v in enumerate(curve):
            if v < best:
                best, last = v, it
            if it - last >= LP["patience"]:
                break
        assert dad.variants_[name]["iterations_run"] == it
        assert it == LP["iterations"] or it - last == LP["patience"]


def test_one_variant_equals_the_single_configuration(pend):
    _, ds = pend
    train, val = ds.part("train"), ds.part("val")
    one = DaD(**LP, base_params=BP, variants="restart-3").fit(train, val)
    plain = DaD(**LP, base_params=BP, variants=None, horizon=3).fit(train, val)
    assert one.best_iteration_ == plain.best_iteration_
    np.testing.assert_array_equal([h["val_nrmse_pct"] for h in one.history_],
                                  [h["val_nrmse_pct"] for h in plain.history_])
    np.testing.assert_array_equal(one.predict(val[:, 0]), plain.predict(val[:, 0]))


def test_unknown_variant_is_a_one_line_error(pend):
    _, ds = pend
    with pytest.raises(InvalidParameterError, match="variants must be 'auto' or"):
        DaD(variants="restart-4").fit(ds.part("train"), ds.part("val"))


def test_the_family_is_public_variants_run_through_public_methods():
    import ast
    from pathlib import Path

    from dadbench.learners import dad_select
    from dadbench.learners.dad_paper import DaDPaper
    from dadbench.learners.dad_select import Variant

    assert all(isinstance(v, Variant) and v.name == n for n, v in FAMILY.items())
    est = DaD(iterations=4, refresh=1.0, random_state=3)
    for attr in ("bounds_", "n_inputs_", "base_params_", "tuning_"):
        setattr(est, attr, {"fitted": attr})
    assert FAMILY["restart-3"].runner(est, object()) is est
    assert FAMILY["restart-5"].options(None)["horizon"] == 5
    paper = FAMILY["paper"].runner(est, object())
    assert isinstance(paper, DaDPaper) and paper.iterations == 4 and paper.random_state == 3
    assert paper.tuning_ == {"fitted": "tuning_"} and FAMILY["paper"].options({}) == {}
    # the selection drives its candidates through their public API only
    tree = ast.parse(Path(dad_select.__file__).read_text(encoding="utf-8"))
    private = [ast.unparse(n) for n in ast.walk(tree) if isinstance(n, ast.Attribute)
               and n.attr.startswith("_") and not n.attr.startswith("__")]
    assert private == []
