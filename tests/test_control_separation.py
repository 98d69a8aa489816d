"""benchmarks/control_separation.py: the scores it compares and its paired test (the
leaderboard's: dadbench.results.reporting.control_rank and dadbench.results.reporting.stats)."""

from __future__ import annotations

import math

import numpy as np

from benchmarks.control_separation import cell_scores, collect, report, separated
from dadbench.results.reporting.control_rank import control_entries


def _rec(learner, seed, model, oracle, floor):
    m, o, f = map(np.mean, (model, oracle, floor))
    return {"config": {"task_id": "t-v0", "learner": learner, "base": "rff", "seed": seed},
            "dataset": {"hash": f"d{seed}"},
            "control": {"score": (f - m) / (f - o), "cost_model": m, "cost_oracle": o,
                        "cost_floor": f,
                        "episode_costs": {"model": model, "oracle": oracle, "floor": floor}}}


def test_the_scores_of_one_cell():
    s = cell_scores(_rec("a", 0, [2.0, 8.0], [1.0, 2.0], [1e6, 1e6])["control"])
    assert math.isclose(s["log-ratio"], np.mean(np.log([2.0, 4.0])))
    assert math.isclose(s["cost-ratio"], 1.5 / 5.0)
    assert s["normalised"] > 0.99999  # the huge floor squeezes every flyer to ~1


def test_a_consistent_difference_is_separated_and_noise_is_not():
    recs = [_rec(lr, s, [2.0], [1.0], [9.0]) for lr in ("a", "b") for s in range(5)]
    ea, eb = control_entries(recs)["t-v0"]
    a = {s: 1.0 + 0.01 * s for s in range(5)}
    assert separated(ea, eb, a, {s: v + 0.1 for s, v in a.items()}).separable()
    noise = {s: v + (0.5 if s % 2 else -0.5) for s, v in a.items()}
    assert not separated(ea, eb, a, noise).separable()
    assert not separated(ea, eb, a, {0: 2.0}).tested  # one common seed: no test


def test_report_lists_every_learner_and_the_pairs_it_cannot_separate():
    recs = [_rec(lr, s, [c * (1 + 0.01 * s)] * 3, [1.0] * 3, [1e5] * 3)
            for lr, c in (("good", 1.01), ("bad", 3.0)) for s in range(4)]
    text = report(collect(recs))
    assert "| good (rff) | 4 |" in text and "| bad (rff) | 4 |" in text
    assert "| cost-ratio | 1 of 1 |" in text
    # the better controller comes first: entries in the leaderboard's rank order
    assert text.index("| good (rff) |") < text.index("| bad (rff) |")
