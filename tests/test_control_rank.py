"""The control section's ranking score (dadbench.results.reporting.control_rank) and the section
built from it (dadbench.results.reporting.control_board), on small synthetic records."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from scipy import stats

from dadbench.results.reporting.control_board import control_section, summary_lines
from dadbench.results.reporting.control_rank import (
    control_entries,
    cost_ratio,
    pair_tests,
    separation_paragraph,
)

RUNS = Path(__file__).resolve().parent.parent / "results" / "runs"


def _rec(learner, seed, ratio, *, task="dmc-cartpole-v0", base="rff", control=True,
         cost_model=None, created="2026-01-01"):
    """A record whose J_oracle / J_model is ``ratio`` (J_oracle = 10 on every seed)."""
    rec = {"config": {"task_id": task, "learner": learner, "base": base, "seed": seed,
                      "base_params": {}, "learner_params": {}, "trajectories": 50},
           "created": created, "dataset": {"hash": f"d{seed}"},
           "metrics": {"test": {"nrmse_pct": 10.0 + seed}, "baseline": {}}}
    if control:
        jm = 10.0 / ratio if cost_model is None else cost_model
        rec["control"] = {"method": "mpc-cem", "score": 0.5, "cost_model": jm,
                          "cost_oracle": 10.0, "cost_floor": 100.0,
                          "episode_costs": {"model": [1.0]}}
    return rec


def _many(learner, ratios, **kw):
    return [_rec(learner, s, r, **kw) for s, r in enumerate(ratios)]


BEST = [0.95, 0.97, 0.96, 0.94, 0.95]
TIED = [0.97, 0.90, 0.99, 0.93, 0.92]  # not separable from BEST
WORSE = [0.50, 0.55, 0.52, 0.49, 0.51]


def test_cost_ratio_of_a_diverged_or_undefined_controller():
    assert cost_ratio({"cost_model": 20.0, "cost_oracle": 10.0}) == 0.5
    for diverged in (math.inf, math.nan, "inf", None):  # JSON stores inf / nan so
        assert cost_ratio({"cost_model": diverged, "cost_oracle": 10.0}) == 0.0
    assert math.isnan(cost_ratio({"cost_model": 20.0, "cost_oracle": None}))
    assert math.isnan(cost_ratio({"cost_model": 0.0, "cost_oracle": 1.0}))
    assert cost_ratio({"cost_model": 0.0, "cost_oracle": 0.0}) == 1.0
    assert math.isnan(cost_ratio({"cost_oracle": 10.0}))  # no evaluation, not a diverged one


def test_cost_ratio_reproduces_the_ratio_the_lqr_evaluation_stored():
    files = sorted(RUNS.glob("helicopter-inputs-v0__*.json"))[:3]
    if not files:
        pytest.skip("no committed helicopter-inputs records")
    for f in files:
        c = json.loads(f.read_text()).get("control")
        if c and "cost_ratio" in c:
            assert cost_ratio(c) == c["cost_ratio"]


def test_entries_are_ranked_by_the_ratio_with_the_overviews_ties():
    recs = _many("dad", TIED) + _many("lagged-error", BEST) + _many("single-step", WORSE)
    recs += [_rec("bptt", 0, 0.999)]  # one seed: highest mean, but no interval, no rank
    es = control_entries(recs)["dmc-cartpole-v0"]
    by = {e.learner: e for e in es}
    assert [e.learner for e in es] == ["lagged-error", "dad", "single-step", "bptt"]
    assert by["lagged-error"].best and by["lagged-error"].rank == 1
    want = stats.ttest_rel(TIED, BEST).pvalue
    assert by["dad"].tie_with_best and by["dad"].rank == 1
    assert by["dad"].p_vs_best == pytest.approx(want)
    assert by["single-step"].rank == 3 and not by["single-step"].tie_with_best
    assert by["bptt"].rank is None
    assert by["lagged-error"].mean == pytest.approx(sum(BEST) / 5)
    md = control_section(recs)
    line = next(ln for ln in md.splitlines() if "| lagged-error |" in ln)
    assert "| #1 |" in line and f"**{sum(BEST) / 5:.4g} ± " in line
    assert f"*{sum(TIED) / 5:.4g} ± " in next(ln for ln in md.splitlines() if "| dad |" in ln)


def test_the_separation_paragraph_names_the_pairs_the_test_cannot_separate():
    recs = _many("dad", TIED) + _many("lagged-error", BEST) + _many("single-step", WORSE)
    es = control_entries(recs)["dmc-cartpole-v0"]
    text = separation_paragraph("dmc-cartpole-v0", es)
    assert text.startswith("Control ranking on dmc-cartpole-v0 (")
    assert f"#1 `lagged-error (rff)` {sum(BEST) / 5:.4g} ± " in text
    assert "#3 `single-step (rff)`" in text
    p = stats.ttest_rel(BEST, TIED).pvalue
    assert (f"separates 2 of the 3 pairs; it cannot separate `lagged-error (rff)` from "
            f"`dad (rff)` (p = {p:.2g})") in text
    assert [(a.learner, b.learner, t.separable()) for a, b, t in pair_tests(es)] == [
        ("lagged-error", "dad", False), ("lagged-error", "single-step", True),
        ("dad", "single-step", True)]
    noise = control_entries(_many("dad", TIED) + _many("lagged-error", BEST))
    assert "separates none of the 1 pair" in separation_paragraph(
        "dmc-cartpole-v0", noise["dmc-cartpole-v0"])
    few = control_entries(_many("dad", BEST) + _many("bptt", TIED) + _many("narx", BEST[::-1])
                          + _many("trajectory", [0.96, 0.93, 0.95, 0.97, 0.94])
                          + _many("single-step", WORSE))["dmc-cartpole-v0"]
    k = sum(t.separable() for _, _, t in pair_tests(few))
    assert 0 < k < 10 - k  # mostly ties: the paragraph lists the separated pairs instead
    text = separation_paragraph("t", few)
    assert f"separates only {k} of the 10 pairs: " in text
    assert f"cannot separate the other {10 - k}." in text
    # each separated pair named better first: the worst entry only ever after "above"
    assert "`single-step (rff)` above" not in text and "above `single-step (rff)` (p = " in text
    apart = control_entries(_many("dad", BEST) + _many("single-step", WORSE))
    assert "separates the 1 pair." in separation_paragraph("t", apart["dmc-cartpole-v0"])
    md = control_section(recs)  # the section carries the paragraph
    assert "it cannot separate `lagged-error (rff)` from `dad (rff)`" in md


def test_records_without_a_control_part_are_left_out_of_the_ranking():
    recs = _many("dad", BEST) + _many("single-step", WORSE)
    recs[0] = _rec("dad", 0, 0.0, control=False)  # dad's seed 0 has no control part
    recs += _many("narx", [0.9] * 5, control=False)  # a learner without any
    es = control_entries(recs)["dmc-cartpole-v0"]
    by = {e.learner: e for e in es}
    assert sorted(by["dad"].ratio) == [1, 2, 3, 4] and by["narx"].ratio == {}
    assert by["narx"].rank is None and es[-1].learner == "narx"
    assert by["dad"].mean == pytest.approx(sum(BEST[1:]) / 4)
    md = control_section(recs)
    assert "narx" not in md  # the section lists only records with a control part
    assert "| dad | rff | 4 |" in md  # the seeds that have one
    assert control_section(_many("narx", [0.9] * 3, control=False)) == ""


def test_a_diverged_controller_ranks_last_with_ratio_zero():
    recs = _many("dad", BEST) + _many("bptt", [0.3, 0.2, 0.25, 0.3, 0.2])
    sick = [_rec("single-step", s, 1.0, cost_model=math.inf) for s in range(5)]
    for r in sick[3:]:
        r["control"]["cost_model"] = None  # a NaN cost, as the record's JSON stores it
    recs += sick
    es = control_entries(recs)["dmc-cartpole-v0"]
    ss = es[-1]
    assert ss.learner == "single-step" and ss.ratio == dict.fromkeys(range(5), 0.0)
    assert ss.rank == 3 and ss.diverged == 5
    text = separation_paragraph("dmc-cartpole-v0", es)
    assert "#3 `single-step (rff)` 0 ± 0, 5 diverged" in text
    sick[0]["control"]["cost_model"] = "inf"  # as the record's JSON stores an infinite cost
    md = control_section(recs)
    line = next(ln for ln in md.splitlines() if "| single-step |" in ln)
    assert "| #3 | single-step | rff | 5 | 0 ± 0 |" in line and "| — | 10 | 100 |" in line
    assert "J_oracle/J_model = 0 " in summary_lines(sick[0])[0]
