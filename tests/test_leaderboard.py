"""Leaderboard: the confidence interval, aggregation, and regeneration from records."""

from __future__ import annotations

import copy
import csv
import io
import json
import math

import pytest

from dadbench.results.records import load_records
from dadbench.results.reporting.leaderboard import (
    PAPER_TABLE1,
    aggregate,
    leaderboard_rows,
    t_interval,
)
from dadbench.results.reporting.report import render_csv, render_markdown, write_leaderboard

PROV = {"command": "x", "generated": "now", "git_commit": "c", "records": 2, "runs_dir": "r",
        "record_commits": [], "record_machines": [], "machine": "m", "versions": {}}


# ---------------------------------------------------------------- the interval, known values
def test_t_interval_known_sample():
    # mean 3, s = sqrt(2.5), t_{0.975,4} = 2.776445 (tables): half = 2.776445 * sqrt(0.5)
    ci = t_interval([1, 2, 3, 4, 5])
    assert ci["n"] == 5 and ci["mean"] == pytest.approx(3.0)
    assert ci["half"] == pytest.approx(1.963243, abs=1e-6)
    assert (ci["lo"], ci["hi"]) == (pytest.approx(1.036757, abs=1e-6),
                                   pytest.approx(4.963243, abs=1e-6))
    # two values: t_{0.975,1} = 12.706205, s / sqrt(n) = 1
    assert t_interval([0.0, 2.0])["half"] == pytest.approx(12.706205, abs=1e-6)
    # 90 %: t_{0.95,4} = 2.131847
    assert t_interval([1, 2, 3, 4, 5], 0.90)["half"] == pytest.approx(
        2.131847 * math.sqrt(0.5), abs=1e-6)


def test_t_interval_degenerate():
    one = t_interval([4.0])
    assert one["mean"] == 4.0 and math.isnan(one["half"]) and one["n"] == 1
    assert t_interval([])["n"] == 0
    assert t_interval([2.0, 2.0, 2.0])["half"] == 0.0


# ----------------------------------------------------------------- aggregation on fakes
def _fake(learner, seed, test, base_err, *, base="rff", task="pendulum-v0", div=0.0):
    return {
        "config": {"task_id": task, "spec_hash": "x", "learner": learner, "base": base,
                   "base_params": {}, "learner_params": {}, "seed": seed, "trajectories": 50},
        "config_hash": f"{learner}{seed}", "created": "2026-01-01T00:00:00+00:00",
        "dataset": {"hash": f"d{seed}"},
        "metrics": {"test": {"nrmse_pct": test, "diverged_fraction": div,
                             "channel_nrmse": {"a": test / 100, "b": 2 * test / 100},
                             "horizon_rmse": [0.0, 0.1, 0.2]},
                    "baseline": {"test": {"nrmse_pct": base_err}},
                    "relative_change": (test - base_err) / base_err},
        "timings": {"fit_seconds": 2.0, "wall_seconds": 3.0},
    }


def test_aggregate_pairs_by_seed_and_adds_the_paper():
    recs = [_fake("single-step", s, e, e) for s, e in enumerate([10.0, 20.0, 30.0])]
    recs += [_fake("dad", s, e, b, div=d) for s, (e, b, d) in
             enumerate([(5.0, 10.0, 0.0), (10.0, 20.0, 0.1), (30.0, 30.0, 0.2)])]
    rows = {r["learner"]: r for r in aggregate(recs)}
    dad, ss = rows["dad"], rows["single-step"]
    assert [r["learner"] for r in aggregate(recs)] == ["single-step", "dad"]
    # paired per seed: -50 %, -50 %, 0 %  -> mean -33.3 % (not the ratio of the means, -25 %)
    assert dad["rel_change_pct"] == pytest.approx(-100 / 3)
    assert dad["rel_ci_half"] == pytest.approx(t_interval([-50, -50, 0])["half"])
    assert dad["test_nrmse_pct"] == pytest.approx(15.0)
    assert dad["test_ci_half"] == pytest.approx(t_interval([5, 10, 30])["half"])
    assert dad["diverged_pct"] == pytest.approx(10.0)
    assert dad["n_seeds"] == 3 and dad["seeds"] == [0, 1, 2]
    assert dad["channel_nrmse"]["b"] == pytest.approx(0.30)
    assert ss["rel_change_pct"] == 0.0
    assert dad["paper_nrmse_pct"] == PAPER_TABLE1["pendulum"]["dad"]
    assert ss["paper_nrmse_pct"] == PAPER_TABLE1["pendulum"]["single-step"]
    trees = aggregate([_fake("dad", 0, 1.0, 2.0, base="sklearn.ensemble:ExtraTreesRegressor")])
    assert trees[0]["paper_nrmse_pct"] is None and trees[0]["base"] == "ExtraTreesRegressor"


def test_baseline_is_the_single_step_record_on_the_same_dataset():
    ss = [_fake("single-step", s, 10.0, 10.0) for s in (0, 1)]
    # a learner whose own internal baseline is weaker (20 %) is still compared with 10 %
    lag = [_fake("lagged-error", s, 8.0, 20.0) for s in (0, 1)]
    row = {r["learner"]: r for r in aggregate(ss + lag)}["lagged-error"]
    assert row["single_step_nrmse_pct"] == 10.0 and row["rel_change_pct"] == pytest.approx(-20)
    assert row["baseline_from_single_step_records"] == 2
    # a different dataset (hash) is no pair: fall back to the record's own baseline
    lag[1]["dataset"]["hash"] = "other"
    row = {r["learner"]: r for r in aggregate(ss + lag)}["lagged-error"]
    assert row["baseline_from_single_step_records"] == 1
    assert row["rel_change_pct"] == pytest.approx((-20 + -60) / 2)


def test_records_differing_in_settings_are_separate_rows():
    a = _fake("dad", 0, 5.0, 10.0)
    b = copy.deepcopy(a)
    b["config"]["learner_params"] = {"iterations": 3}
    rows = aggregate([a, b])
    assert len(rows) == 2 and all(r["several_settings"] for r in rows)
    csv_rows = list(csv.DictReader(io.StringIO(render_csv(leaderboard_rows([a, b])))))
    assert {r["learner_params"] for r in csv_rows} == {"{}", '{"iterations": 3}'}
    # named by what differs from the default grid, never by a hash
    assert {r["name"] for r in csv_rows} == {"dad (rff)", "dad (rff, iterations=3)"}
    assert {r["settings"] for r in csv_rows}.isdisjoint(r["name"] for r in csv_rows)


# ----------------------------------------------------------------- the record's readers
def test_record_readers_and_accessors(tmp_path):
    from dadbench.results import records
    from dadbench.results.reporting.report import summary_row

    rec = _fake("dad", 3, 5.0, 10.0)
    rec["config"].update(resolved_params={}, dadbench_version="0")
    path = tmp_path / records.record_filename(rec["config"])
    path.write_text(json.dumps(rec))
    back = records.read_record(path)
    assert back == rec and records.is_run_record(back)
    assert records.is_complete(back, rec["config_hash"])
    assert not records.is_complete(back, "0" * 12) and not records.is_complete([], "x")
    assert records.is_complete_file(path, rec["config_hash"])
    assert not records.is_complete_file(tmp_path / "missing.json", rec["config_hash"])
    assert records.test_metrics(rec)["nrmse_pct"] == 5.0
    assert records.baseline_metrics(rec)["nrmse_pct"] == 10.0
    assert records.relative_change(rec) == pytest.approx(-0.5)
    assert records.task_info(rec) == {}
    assert records.base_label("sklearn.ensemble:ExtraTreesRegressor") == "ExtraTreesRegressor"
    assert records.RUNS_DIR == records.RESULTS_DIR / "runs"
    row = summary_row(rec)
    assert (row["test_nrmse_pct"], row["relative_change_pct"]) == (5.0, pytest.approx(-50.0))


# ------------------------------------------------------- regenerate from real records
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from dadbench.results.grids import Grid
    from dadbench.results.running.sweep import plan, run_sweep

    out = tmp_path_factory.mktemp("runs")
    cells = plan(Grid(tasks=["pendulum"], learners=["single-step", "dad"], bases=["rff"],
                      seeds=[0, 1], trajectories=20, iterations=2))
    res = run_sweep(cells, out_dir=out, jobs=1)
    assert res.done == 4
    return out


def _body(md: str) -> str:
    return "\n".join(ln for ln in md.splitlines() if not ln.startswith(("- generated:",
                                                                          "- command:")))


def _tables(md: str) -> tuple[str, str]:
    """The board without its figures: the sections before them, and the provenance."""
    body = _body(md)
    return (body.split("## Figures")[0].split("## About the numbers")[0].strip(),
            body.split("## About the numbers")[1].strip())


def test_leaderboard_regenerates_from_records(runs, tmp_path):
    res = write_leaderboard(runs, tmp_path, command="dadbench leaderboard")
    md = res["markdown"].read_text()
    assert res["records"] == 4 and len(res["rows"]) == 2
    for needle in ("git commit", "mujoco", "machine:", "Student-t", "## Overview",
                   "| entry | pendulum-v0 |", "### pendulum-v0",
                   "| dad (rff, iterations=2) | 2 |",  # named by what differs from the default
                   "Beside the paper's Table 1", "paper 6.00", "paper 3.32", "figures/",
                   "## Best per task", "## DaD against the field"):
        assert needle in md, needle
    # the overview comes first, the details and the provenance after it
    assert md.index("## Overview") < md.index("## Results per task") < md.index("## Figures")
    assert md.index("## Overview") < md.index("git commit")
    kinds = {f["kind"] for f in res["figures"]}
    assert kinds == {"dad_iterations", "horizon", "rollout"}
    for f in res["figures"]:
        assert (tmp_path / f["href"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({f['href']})" in md
    # the CSV holds the records' numbers
    recs = {(r["config"]["learner"], r["config"]["seed"]): r for r in load_records(runs)}
    rows = {r["learner"]: r for r in csv.DictReader(io.StringIO(res["csv"].read_text()))}
    assert json.loads(rows["dad"]["test_values"]) == {
        str(s): recs[("dad", s)]["metrics"]["test"]["nrmse_pct"] for s in (0, 1)}
    dad_vals = [recs[("dad", s)]["metrics"]["test"]["nrmse_pct"] for s in (0, 1)]
    assert float(rows["dad"]["test_nrmse_pct"]) == pytest.approx(sum(dad_vals) / 2, rel=1e-5)
    assert float(rows["dad"]["test_ci_half"]) == pytest.approx(t_interval(dad_vals)["half"],
                                                               rel=1e-5)
    assert rows["dad"]["n_seeds"] == "2"
    assert json.loads(rows["dad"]["channel_nrmse"]).keys() == \
        recs[("dad", 0)]["metrics"]["test"]["channel_nrmse"].keys()
    # regenerating gives the same tables (only the header's time and command change)
    again = write_leaderboard(runs, tmp_path, command="dadbench leaderboard", figures=False)
    assert again["csv"].read_text() == res["csv"].read_text()
    md2 = again["markdown"].read_text()
    assert _tables(md2) == _tables(md)


def test_leaderboard_ignores_temporary_and_foreign_files(runs, tmp_path):
    import shutil

    d = tmp_path / "runs"
    shutil.copytree(runs, d)
    (d / ".x.json.abc.tmp").write_text('{"config":')  # a write cut short by a kill
    (d / "notes.json").write_text('{"hello": 1}')
    with pytest.warns(UserWarning, match="not a dadbench run record"):
        assert len(load_records(d)) == 4


def test_a_record_with_a_non_finite_score_is_skipped_with_the_fix(runs, tmp_path):
    """A null / NaN test score (a record from before scores were made finite, or edited)
    is skipped with one warning naming the file and the fix; the leaderboard still builds."""
    import shutil

    from click.testing import CliRunner

    from dadbench.cli import cli

    d = tmp_path / "runs"
    shutil.copytree(runs, d)
    victim = sorted(d.glob("*.json"))[0]
    rec = json.loads(victim.read_text())
    rec["metrics"]["test"]["nrmse_pct"] = None
    victim.write_text(json.dumps(rec))
    with pytest.warns(UserWarning, match=r"not a finite number: delete it and re-run"):
        assert len(load_records(d)) == 3
    r = CliRunner().invoke(cli, ["leaderboard", "--runs", str(d), "-o", str(tmp_path / "lb"),
                                 "--no-figures", "-q"])
    assert r.exit_code == 0, r.output
    assert "3 records" in r.output


def test_leaderboard_cli(runs, tmp_path):
    from click.testing import CliRunner

    from dadbench.cli import cli

    r = CliRunner().invoke(cli, ["leaderboard", "--runs", str(runs), "-o", str(tmp_path),
                                 "--no-figures", "-q"])
    assert r.exit_code == 0, r.output
    assert "4 records -> 2 rows" in r.output
    assert (tmp_path / "leaderboard.md").is_file() and (tmp_path / "leaderboard.csv").is_file()
    r = CliRunner().invoke(cli, ["leaderboard", "--runs", str(tmp_path / "nope")])
    assert r.exit_code != 0


def test_controlled_task_is_run_end_to_end_and_marked_on_the_leaderboard(tmp_path):
    """A controlled task goes through run -> record -> leaderboard; the leaderboard says
    which tasks replay inputs, and autonomous records (without the new keys) still load."""
    from dadbench.results.running.runner import run_experiment

    rec = run_experiment("dmc-cartpole-v0", "single-step", seed=0, trajectories=20,
                         base="linear", out_dir=None)
    assert rec["task"]["n_inputs"] == 1 and rec["task"]["inputs"] == ["slide"]
    assert len(rec["example_rollout"]["inputs"]) == 29  # T-1 replayed inputs
    old = _fake("single-step", 0, 5.0, 5.0)  # an autonomous record in the old format
    assert "n_inputs" not in old.get("task", {})
    rows = aggregate([rec, old])
    assert {r["task"]: r["n_inputs"] for r in rows} == {"dmc-cartpole-v0": 1,
                                                        "pendulum-v0": 0}
    md = render_markdown(leaderboard_rows([rec, old]), PROV)
    note = next(ln for ln in md.splitlines() if ln.startswith("Controlled tasks"))
    assert "dmc-cartpole-v0: n_u = 1 (slide)" in note and "pendulum" not in note
    from dadbench.results.reporting import figures

    png = figures.rollout("dmc-cartpole-v0", [rec], tmp_path / "rollout.png")
    assert png is not None and png.stat().st_size > 1000  # with its replayed-input panel


# ------------------------------------------------ ranks, ties, names, shifted repeats
def _many(learner, values, *, base="rff", task="pendulum-v0", **kw):
    return [_fake(learner, s, v, v, base=base, task=task, **kw) for s, v in enumerate(values)]


def test_paired_test_against_scipy_and_its_degenerate_cases():
    from scipy import stats

    from dadbench.results.reporting.stats import paired_test

    a, b = {0: 1.0, 1: 2.5, 2: 2.0, 3: 4.0}, {0: 2.0, 1: 2.0, 2: 3.5, 3: 5.5, 9: 1.0}
    t = paired_test(a, b)
    assert t.n == 4 and t.diff == pytest.approx(-0.875)
    assert t.p == pytest.approx(stats.ttest_rel([1, 2.5, 2, 4], [2, 2, 3.5, 5.5]).pvalue)
    assert paired_test(a, a).p == 1.0 and not paired_test(a, a).separable()  # equal numbers
    shifted = {s: v + 1.0 for s, v in a.items()}  # a constant difference: told apart
    assert paired_test(a, shifted).p == 0.0 and paired_test(a, shifted).separable()
    one = paired_test({0: 1.0}, {0: 3.0})
    assert one.n == 1 and not one.tested and not one.separable()
    # only seeds on the same dataset are paired
    assert paired_test(a, b, same={0: True, 1: False, 2: False, 3: False}).n == 1


def test_ranks_are_tie_aware_and_the_best_is_marked():
    from scipy import stats

    best = _many("lagged-error", [3.0, 3.2, 2.9, 3.1, 3.0])
    tied = _many("dad", [3.1, 2.8, 3.6, 2.7, 3.4])  # not separable from the best
    worse = _many("single-step", [6.0, 6.5, 6.2, 6.1, 6.6])
    single = [_fake("bptt", 0, 1.0, 1.0)]  # one seed: lower mean, but no interval
    rows = {r.learner: r for r in leaderboard_rows(best + tied + worse + single)}
    assert rows["lagged-error"].best and rows["lagged-error"].rank == 1
    assert rows["dad"].tie_with_best and rows["dad"].rank == 1 and not rows["dad"].best
    want = stats.ttest_rel([3.1, 2.8, 3.6, 2.7, 3.4], [3.0, 3.2, 2.9, 3.1, 3.0]).pvalue
    assert want >= 0.05 and rows["dad"].p_vs_best == pytest.approx(want)
    # worse than both: rank 1 + the number of entries significantly better
    assert not rows["single-step"].tie_with_best and rows["single-step"].rank == 3
    assert rows["bptt"].rank is None and not rows["bptt"].best
    md = render_markdown(list(rows.values()), PROV)
    line = next(ln for ln in md.splitlines() if ln.startswith("| lagged-error (rff) |"))
    assert "**3.04 ± " in line and "#1**" in line
    assert "*3.12 ± " in next(ln for ln in md.splitlines() if ln.startswith("| dad (rff) |"))
    assert "paired t-test" in md  # the legend names the test


def test_another_dataset_is_not_paired_so_not_ranked():
    best = _many("dad", [3.0, 3.2, 2.9])
    other = _many("bptt", [9.0, 9.5, 9.2])
    for r in other:
        r["dataset"]["hash"] = "elsewhere"
    rows = {r.learner: r for r in leaderboard_rows(best + other)}
    assert rows["dad"].rank == 1 and rows["bptt"].rank is None


def test_configurations_are_named_by_what_differs_from_the_default_grid():
    from dadbench.results.grids import TREE_BASE, TREE_BASE_PARAMS, TREE_LEARNER_PARAMS
    from dadbench.results.reporting.rows import config_label

    cfg = {"task_id": "pendulum-v0", "learner": "dad", "base": TREE_BASE,
           "base_params": dict(TREE_BASE_PARAMS), "learner_params": dict(TREE_LEARNER_PARAMS),
           "trajectories": 1000}
    assert config_label(cfg) == ""  # the tree grid's own settings
    assert config_label({**cfg, "base_params": {**TREE_BASE_PARAMS, "n_estimators": 90}}) \
        == "n_estimators=90"
    mlp = {**cfg, "base": "mlp", "base_params": {"update": "refit"},
           "learner_params": {"max_aggregate": 50000}}
    assert config_label(mlp) == "max_aggregate=50000, update=refit"
    assert config_label({**mlp, "trajectories": 20}).startswith("k=20, ")
    assert config_label({**mlp, "trajectories": 20}, with_k=False).startswith("max_agg")
    # on a board: the variants of one learner x base get those names, never a hash
    a = _many("dad", [5.0, 6.0], base="mlp")
    b = _many("dad", [4.0, 5.0], base="mlp")
    for r in b:
        r["config"]["base_params"] = {"update": "refit"}
    names = {r.name for r in leaderboard_rows(a + b)}
    assert names == {"dad (mlp)", "dad (mlp, update=refit)"}


def test_a_shifted_task_shows_only_its_shifted_split():
    plain = _many("dad", [3.0, 3.5, 2.5]) + _many("single-step", [6.0, 6.5, 6.2])
    shifted = []
    for r in plain:
        s = copy.deepcopy(r)
        s["config"]["task_id"] = "pendulum-shift-v0"
        s["metrics"]["shift"] = {"nrmse_pct": 2 * s["metrics"]["test"]["nrmse_pct"]}
        shifted.append(s)
    rows = leaderboard_rows(plain + shifted)
    sh = {r.learner: r for r in rows if r.task == "pendulum-shift-v0"}
    assert {r.domain for r in sh.values()} == {"shifted"}
    assert {r.repeats for r in sh.values()} == {"pendulum-v0"}
    assert sh["dad"].score_mean == pytest.approx(6.0) and sh["dad"].best
    md = render_markdown(rows, PROV)
    assert "### Distribution shift" in md
    part = md.split("### pendulum-shift-v0")[1].split("###")[0]
    assert "| rank | entry | seeds | shifted % | per seed |" in part
    assert "| dad (rff) | 3 | **6.00 ± " in part
    assert "test error %" not in part and "3.00 ±" not in part  # not repeated


def test_dad_against_the_field_uses_the_paired_test():
    from dadbench.results.reporting.ranking import field_results

    recs = _many("dad", [3.0, 3.1, 2.9, 3.0], base="rff") + \
        _many("dad", [9.0, 9.1, 8.9, 9.0], base="mlp") + \
        _many("dad-paper", [1.0, 1.1, 0.9, 1.0]) + \
        _many("bptt", [5.0, 5.3, 4.8, 5.2]) + _many("single-step", [6.0, 6.4, 6.1, 5.9])
    (f,) = field_results(leaderboard_rows(recs))
    assert (f.dad.learner, f.dad.base) == ("dad", "rff")  # the best base
    assert f.field.learner == "bptt"  # the best learner that is not DaD (dad-paper is)
    assert f.best.learner == "dad-paper"
    assert f.test.n == 4 and f.test.diff == pytest.approx(-2.075) and f.test.separable()
    # a learner the package does not know yet (a plugin's records) joins the field
    (f,) = field_results(leaderboard_rows(recs + _many("narx", [4.0, 4.2, 3.9, 4.1])))
    assert f.field.learner == "narx" and f.test.diff == pytest.approx(-1.05)
    assert f.verdict.startswith("DaD better")
    tie = _many("dad", [3.0, 3.5, 2.5, 3.0]) + _many("bptt", [3.1, 2.9, 3.2, 2.9])
    (g,) = field_results(leaderboard_rows(tie))
    assert g.verdict.startswith("tie")
    (h,) = field_results(leaderboard_rows(_many("dad", [3.0, 3.5])))
    assert h.field is None and h.verdict == "—"
