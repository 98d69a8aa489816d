"""Leaderboard: the confidence interval, aggregation, and regeneration from records."""

from __future__ import annotations

import copy
import csv
import io
import json
import math

import pytest

from dadbench.results.leaderboard import PAPER_TABLE1, aggregate, t_interval
from dadbench.results.records import load_records
from dadbench.results.report import render_csv, write_leaderboard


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
    csv_rows = list(csv.DictReader(io.StringIO(render_csv(rows))))
    assert {r["learner_params"] for r in csv_rows} == {"{}", '{"iterations": 3}'}


# ----------------------------------------------------------------- the record's readers
def test_record_readers_and_accessors(tmp_path):
    from dadbench.results import records
    from dadbench.results.report import summary_row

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
    from dadbench.results.sweep import Grid, plan, run_sweep

    out = tmp_path_factory.mktemp("runs")
    cells = plan(Grid(tasks=["pendulum"], learners=["single-step", "dad"], bases=["rff"],
                      seeds=[0, 1], trajectories=20, iterations=2))
    res = run_sweep(cells, out_dir=out, jobs=1)
    assert res.done == 4
    return out


def _body(md: str) -> str:
    return "\n".join(ln for ln in md.splitlines() if not ln.startswith(("- generated:",
                                                                          "- command:")))


def test_leaderboard_regenerates_from_records(runs, tmp_path):
    res = write_leaderboard(runs, tmp_path, command="dadbench leaderboard")
    md = res["markdown"].read_text()
    assert res["records"] == 4 and len(res["rows"]) == 2
    for needle in ("git commit", "mujoco", "machine:", "Student-t", "| pendulum-v0 | dad |",
                   "Beside the paper's Table 1", "6.00", "3.32", "figures/"):
        assert needle in md, needle
    kinds = {f["kind"] for f in res["figures"]}
    assert kinds == {"dad_iterations", "horizon", "rollout"}
    for f in res["figures"]:
        assert (tmp_path / f["href"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({f['href']})" in md
    # the CSV holds the records' numbers
    recs = {(r["config"]["learner"], r["config"]["seed"]): r for r in load_records(runs)}
    rows = {r["learner"]: r for r in csv.DictReader(io.StringIO(res["csv"].read_text()))}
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
    assert _body(md2).split("## Figures")[0].strip() == _body(md).split("## Figures")[0].strip()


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
    from dadbench.results.report import render_markdown
    from dadbench.results.runner import run_experiment

    rec = run_experiment("dmc-cartpole-v0", "single-step", seed=0, trajectories=20,
                         base="linear", out_dir=None)
    assert rec["task"]["n_inputs"] == 1 and rec["task"]["inputs"] == ["slide"]
    assert len(rec["example_rollout"]["inputs"]) == 29  # T-1 replayed inputs
    old = _fake("single-step", 0, 5.0, 5.0)  # an autonomous record in the old format
    assert "n_inputs" not in old.get("task", {})
    rows = aggregate([rec, old])
    assert {r["task"]: r["n_inputs"] for r in rows} == {"dmc-cartpole-v0": 1,
                                                        "pendulum-v0": 0}
    md = render_markdown(rows, {"command": "x", "generated": "now", "git_commit": "c",
                                "records": 2, "runs_dir": "r", "record_commits": [],
                                "record_machines": [], "machine": "m", "versions": {}})
    note = next(ln for ln in md.splitlines() if ln.startswith("Controlled tasks"))
    assert "dmc-cartpole-v0: n_u = 1 (slide)" in note and "pendulum" not in note
    from dadbench.results import figures

    png = figures.rollout("dmc-cartpole-v0", [rec], tmp_path / "rollout.png")
    assert png is not None and png.stat().st_size > 1000  # with its replayed-input panel
