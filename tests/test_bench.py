"""Smoke test of the performance harness ``benchmarks/perf`` on minimal sizes. Timings are
never asserted.

The harness is not part of the installed package: it is imported from the repository
root (CI installs dadbench non-editable and runs pytest from the root).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks import perf  # noqa: E402
from benchmarks.perf import (  # noqa: E402
    end_to_end,
    incremental,
    machine_rates,
    memory,
    rates,
    report,
    scaling,
)
from benchmarks.perf.harness import run_bench  # noqa: E402


def _perf_cli(*args, cwd=ROOT):
    env = {**os.environ, "MUJOCO_GL": "disable",
           "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH"))
                                         if p)}
    return subprocess.run([sys.executable, "-m", "benchmarks.perf", *map(str, args)],
                          capture_output=True, text=True, env=env, cwd=cwd, check=False)


def test_bench_tiny_writes_json_and_markdown(tmp_path):
    out = tmp_path / "bench"
    res = run_bench(mode="tiny", out=out, only="acdf", task_ref="pendulum",
                    cache=tmp_path / "cache")
    data = json.loads((out / "bench.json").read_text())
    md = (out / "bench.md").read_text()
    assert data["mode"] == "tiny" and data["figures"].keys() == {"a", "c", "d", "f"}
    assert data["command"] == "python -m benchmarks.perf --tiny"
    assert data["machine"]["blas_pinned_threads"] == 1
    assert any(t["user_api"] == "blas" for t in data["machine"]["threadpools"])
    for key, fig in data["figures"].items():
        assert "error" not in fig, (key, fig.get("error"))
        assert isinstance(fig["met"], bool) and fig["target"] == perf.TARGETS[perf.FIGURES[key]]
    a = data["figures"]["a"]
    assert a["bound_s"] > 0 and a["ratio_unpaired"] == a["per_iteration_cpu_s"] / a["bound_s"]
    assert a["ratio"] > 0 and a["probes"] == perf.SIZES["tiny"]["a_repeats"] * (
        perf.SIZES["tiny"]["a_N"] + 1)  # one rate probe at each iteration boundary
    assert set(a["bound_parts_s"]) == {"trig", "gram_syrk", "thin_products", "solve"}
    c = data["figures"]["c"]
    assert len(c["incremental_cum_cpu_s"]) == len(c["refit_cum_cpu_s"]) == c["iterations"]
    assert c["final_coef_rel_diff"] < 1e-6  # refit and incremental iterates agree
    assert c["refit_rows_processed_total"] > c["incremental_rows_processed_total"]
    d = data["figures"]["d"]["tasks"]["cartpole-v0"]
    assert d["threads_1"]["generate_steps_per_s"] > 0 and "threads_2" in d
    f = data["figures"]["f"]
    assert [r["K"] for r in f["runs"]] == list(perf.SIZES["tiny"]["f_K"])
    assert len(f["marginal_s_per_traj"]) == len(f["runs"]) - 1
    # every figure carries the machine's rates, probed in this process before and after it
    for key, fig in data["figures"].items():
        mr = fig["machine_rates"]
        for k in ("gram", "trig32", "mj_step"):
            assert mr["before"][f"{k}_per_s"] > 0 and mr["after"][f"{k}_per_cpu_s"] > 0
            assert mr["mean"][f"{k}_per_s"] == (mr["before"][f"{k}_per_s"]
                                                + mr["after"][f"{k}_per_s"]) / 2
        assert fig["normalised"]["kind"].startswith("a ratio"), key  # a, c, d, f: ratios
    # the markdown table has one row per figure, and names the BLAS thread count
    for key in "abcdef":
        assert f"| {key} |" in md
    assert "| c | incremental vs refit-everything |" in md and "retired: see (k)" in md
    assert "gram 38.9 GFLOP/s, trig32 437 M values/s, mj_step 56.8 k steps/s" in md
    assert machine_rates.short(data["figures"]["d"]["machine_rates"]["mean"]) in md
    assert "pinned to **1 thread(s)**" in md
    assert res["figures"]["a"]["ratio"] == a["ratio"]
    # --merge reruns one figure and keeps the others, each with its own time stamp; through
    # the command line, from another folder (the harness is found through PYTHONPATH)
    run = _perf_cli("--tiny", "--only", "f", "--task", "pendulum", "--cache",
                    tmp_path / "cache", "--out", out, "--merge", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "| f |" in run.stdout  # it prints the markdown
    again = json.loads((out / "bench.json").read_text())
    assert again["figures"].keys() == {"a", "c", "d", "f"}
    assert again["figures"]["a"]["measured_at"] == a["measured_at"]
    assert again["merged_from"]["figures"] == ["a", "c", "d"]
    # --render rewrites bench.md from bench.json alone, identically
    md_again = (out / "bench.md").read_text()
    run = _perf_cli("--render", out / "bench.json")
    assert run.returncode == 0, run.stderr
    assert (out / "bench.md").read_text() == md_again


def test_cli_help_runs_from_the_repository_root():
    run = _perf_cli("--help")
    assert run.returncode == 0, run.stderr
    assert "python -m benchmarks.perf" in run.stdout and "--render" in run.stdout


def test_one_rate_probe_serves_the_boundary_samples_and_the_best_rates():
    probe = rates.RateProbe(21, rows=256)
    boundary = probe.sample(kernels=rates.BOUND_KERNELS)  # between two DaD iterations
    best = probe.sample(3)  # the rates at their best: every kernel, best of 3
    assert tuple(boundary) == rates.BOUND_RATES
    assert set(best) == set(rates.RATE_NAMES.values())
    assert all(v > 0 for v in (*boundary.values(), *best.values()))


def test_child_rss_reports_peak_memory(tmp_path):
    row = memory.child_rss("pendulum", 8, 1, tmp_path / "cache", 20)
    assert row["N"] == 1 and row["ru_maxrss_kib"] >= row["ru_maxrss_after_data_kib"] > 0
    assert row["aggregate_rows_total"] > 0


def test_refit_dad_iterates_equal_incremental(tmp_path):
    from dadbench.data import load_or_generate
    from dadbench.learners import DaD
    from dadbench.tasks import get_task

    ds, _ = load_or_generate(get_task("pendulum"), seed=0, trajectories=10,
                             cache=tmp_path / "cache")
    train, val = ds.part("train"), ds.part("val")
    params = {"n_features": 30, "sigma": 2.0, "alpha": 1e-4}
    coefs = []
    DaD(iterations=3, base_params=params).fit(
        train, val, on_iteration=lambda it, m: coefs.append(m.regressor.coef_.copy()))
    est = DaD(iterations=3, base_params=params)
    cfg = {k: getattr(est, k) for k in ("starts", "stride", "horizon", "truncate", "target")}
    ref = incremental.refit_dad(train, val, params, 3, **cfg)
    assert len(ref) == len(coefs) == 4
    for a, b in zip(coefs, ref, strict=True):
        assert abs(a - b).max() <= 1e-8 * abs(a).max()


def test_incremental_ceiling_separates_fixed_and_per_row_cost():
    # refit time per iteration exactly f + g * rows, incremental f + g * m: the note
    # recovers g, the new rows' cost g * m and the rest f
    f, g, m0, m = 0.2, 1e-5, 1000, 4000
    rows = [m0 + n * m for n in range(0, 11)]
    ref = np.cumsum([f + g * r for r in rows[1:]]).tolist()
    inc = np.cumsum([f + g * m] * 10).tolist()
    c = {"refit_cum_cpu_s": ref, "incremental_cum_cpu_s": inc, "aggregate_rows": rows,
         "iterations": 10, "refit_rows_processed_total": sum(rows[1:]),
         "incremental_rows_processed_total": rows[-1] - rows[0]}
    note = report.incremental_ceiling(c)
    assert "10.0 us per aggregate row" in note
    assert "0.040 s on its 4000 new rows and 0.200 s on the rest: 5.00x" in note


def test_scaling_linearity_rule_allows_a_constant_but_not_curvature(monkeypatch, tmp_path):
    """(f) is met by t = a + b K with a > 0, and missed by a growing marginal cost."""
    def fake(times):
        it = iter(times)

        def timed(fn):
            out = fn()
            return out, 0.0, next(it)
        return timed

    class Est:
        history_ = [{"added": 1}, {"added": 1}]

        def fit(self, *a, **k):
            return self

    monkeypatch.setattr(scaling, "dataset", lambda task, K, cache: (np.zeros((K, 3, 1)),
                                                                    np.zeros((2, 3, 1))))
    monkeypatch.setattr(scaling, "tuned_params", lambda *a: {})
    monkeypatch.setattr(scaling, "make_dad", lambda N, params: Est())

    class T:
        id = "t"

    Ks = (100, 200, 400, 800)
    linear = [0.5 + 0.01 * K for K in Ks]  # a constant plus a constant marginal cost
    quadratic = [1e-4 * K * K for K in Ks]  # a growing marginal cost
    for per_iteration, met in ((linear, True), (quadratic, False)):
        seq = []
        for t in per_iteration:
            seq += [0.0, t]  # the iterate-0 fit, then the N=1 fit
        monkeypatch.setattr(scaling, "timed", fake(seq))
        res = scaling.scaling_figure(T(), Ks=Ks, N=1, cache=None)
        assert res["met"] is met, res
        assert res["loglog_exponent"] < 0.9 if met else res["loglog_exponent"] > 1.1


def test_e_runs_fresh_then_cached_and_a_smoke_run_never_meets_the_target():
    e = end_to_end.end_to_end_figure("pendulum", threads=1, K=8, N=2)
    assert e["command"] == "dadbench run --task pendulum --learner dad -k 8 -n 2"
    warm = e["cached_dataset_run"]
    assert e["wall_s"] > 0 and warm["wall_s"] > 0
    # the same dataset (from the cache the first run filled) gives the same result
    assert warm["test_nrmse_pct"] == e["test_nrmse_pct"]
    assert e["met"] is False  # K given: a smoke run, not the default configuration


def test_anchor_figure_runs_the_three_fits_side_by_side(tmp_path):
    """(k): the released loop (refit from scratch, capped), dadbench's incremental
    dad-paper and dad, on the same data and base parameters (timings not asserted)."""
    res = run_bench(mode="tiny", out=tmp_path / "bench", only="k", task_ref="pendulum",
                    cache=tmp_path / "cache")
    k = res["figures"]["k"]
    assert "error" not in k, k.get("error")
    assert set(k["arms"]) == {"released", "dad-paper", "dad"}
    assert k["iterations"] == perf.SIZES["tiny"]["k_N"]
    for name, arm in k["arms"].items():
        assert arm["test_nrmse_pct"] > 0 and arm["cpu_s"] >= 0, name
        assert arm["iterations_run"] <= k["iterations"]
    # the uncapped incremental loop keeps every row it aggregated
    assert k["arms"]["dad-paper"]["refit_rows"][-1] == k["arms"]["dad-paper"]["pairs_seen"]
    assert "| k |" in (tmp_path / "bench" / "bench.md").read_text()


def test_sweep_wall_runs_the_sweep_and_compares_each_cell_with_the_committed(tmp_path):
    from benchmarks.perf import sweep_wall
    from benchmarks.perf.common import machine
    from dadbench.results.grids import Grid
    from dadbench.results.running.sweep import plan, run_sweep

    S = perf.SIZES["tiny"]
    # run mode: a fresh memo, the figure's own sweep; nothing committed to compare with
    fig = sweep_wall.sweep_wall_figure(S["l_tasks"], seeds=S["l_seeds"],
                                       trajectories=S["l_K"], learners=S["l_learners"],
                                       committed=tmp_path / "none")
    # the default grid's bases: rff, trees and the field's (sindy, ensemble)
    assert fig["cells"] == 4 * S["l_seeds"] and fig["failed"] == 0
    assert set(fig["per_learner"]) == {"single-step (rff)", "single-step (ExtraTreesRegressor)",
                                       "single-step (sindy)", "single-step (ensemble)"}
    assert 0 < fig["cells_seconds"] <= fig["sweep_seconds"] <= fig["wall_s"]
    assert fig["compared_with_committed"] == 0 and fig["met"] is True
    # analyse mode: a sweep's records against "committed" copies, one of them altered
    runs = tmp_path / "runs"
    cells = plan([Grid(tasks=["pendulum"], learners=["single-step"], bases=["linear"],
                       seeds=[0, 1], trajectories=12)])
    summary = run_sweep(cells, out_dir=runs, jobs=1).as_dict()
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    committed = tmp_path / "committed"
    committed.mkdir()
    recs = sorted(runs.glob("*.json"))
    for i, p in enumerate(recs):
        rec = json.loads(p.read_text())
        if i == 1:
            rec["metrics"]["test"]["nrmse_pct"] += 1e-9
        (committed / p.name).write_text(json.dumps(rec))
    (committed / "not-a-record.json").write_text("[1, 2]")
    res = sweep_wall.sweep_wall_figure(("pendulum",), runs=runs,
                                       summary=tmp_path / "summary.json", committed=committed)
    walls = [json.loads(p.read_text())["timings"]["wall_seconds"] for p in recs]
    assert res["cells"] == 2 and res["compared_with_committed"] == 2
    assert res["cell_seconds"] == sum(walls) and res["wall_s"] == summary["seconds"]
    second = json.loads(recs[1].read_text())["config"]["seed"]
    assert res["metrics_differing"] == [f"pendulum-v0/single-step/linear/{second}"]
    assert list(res["per_learner"]) == ["single-step (linear)"]
    md = report.markdown({"machine": machine(1), "mode": "tiny",
                          "command": "x", "created": "now", "git_commit": "g",
                          "figures": {"l": res}, "notes": []})
    assert "| l | default sweep, measured |" in md and "single-step (linear) | 2 |" in md


def test_profile_figure_names_each_cells_costliest_functions(tmp_path):
    from benchmarks.perf import profile_cells

    S = perf.SIZES["tiny"]
    fig = profile_cells.cell_profile_figure(S["m_task"], trajectories=S["m_K"],
                                            iterations=S["m_N"], top=3,
                                            cells=(("dad", "tree"), ("lagged-error", "rff")))
    assert fig["iterations"] == S["m_N"]
    assert [c["cell"].split("/")[1:3] for c in fig["cells"]] == [
        ["dad", "tree"], ["lagged-error", "rff"]]
    for c in fig["cells"]:
        own = [t["tottime_s"] for t in c["top"]]
        assert len(own) == 3 and own == sorted(own, reverse=True)
        assert 0 < sum(t["share"] for t in c["top"]) <= 1.0 + 1e-9
    # the tree cell's time is in scikit-learn's trees, the RFF cell's in dadbench/numpy
    assert any(t["function"].startswith("sklearn/") for t in fig["cells"][0]["top"])
    md = report.markdown({"machine": __import__("benchmarks.perf.common",
                                                fromlist=["machine"]).machine(1),
                          "mode": "tiny", "command": "x", "created": "now",
                          "git_commit": "g", "figures": {"m": fig}, "notes": []})
    assert "| m | where a sweep cell's time goes |" in md and "pendulum-v0/dad/tree" in md


def test_ray_figure_times_both_executors_and_checks_the_records(tmp_path):
    import pytest

    pytest.importorskip("ray", reason="Ray is not installed (pip install 'dadbench[ray]')")
    from benchmarks.perf.ray import ray_figure

    S = perf.SIZES["tiny"]
    fig = ray_figure(repeats=S["n_repeats"], seeds=S["n_seeds"], trajectories=S["n_K"])
    assert fig["cells"] == 2 * 2 * S["n_seeds"] and fig["records_identical"] is True
    for k in ("ray-1", "ray-2", "local-2"):
        assert 0 < fig["best_cells_s"][k] < fig["best_s"][k]  # the span is inside the run
        assert fig["fixed_cost_s"][k] > 0
    assert fig["met"] == (fig["ray2_cells_speedup_vs_ray1"] >= 1.8)
    md = report.markdown({"machine": __import__("benchmarks.perf.common",
                                                fromlist=["machine"]).machine(1),
                          "mode": "tiny", "command": "x", "created": "now",
                          "git_commit": "g", "figures": {"n": fig}, "notes": []})
    assert "| n | Ray, 2 workers vs 1 |" in md


def test_a_time_target_is_judged_at_the_reference_rates_too():
    """A run at half the reference rates that takes 90 s (10 s generating) is 45 s at the
    reference rates: missed on the wall, met there; a smoke run is met nowhere."""
    ref = machine_rates.REFERENCE
    half = {f"{k}_per_s": v / 2 for k, v in ref.items()}
    e = {"wall_s": 90.0, "record_timings": {"dataset_seconds": 10.0}, "met": False,
         "trajectories": None}
    got = machine_rates.normalised("end_to_end", e, half)
    assert got["seconds"] == 45.0 and got["met"] is True and got["wall_s"] == 90.0
    assert "mj_step" in got["how"] and "gram" in got["how"]
    smoke = {**e, "wall_s": 30.0, "met": False, "trajectories": 8}  # missed: a smoke run
    assert machine_rates.normalised("end_to_end", smoke, half)["met"] is False
    fast = {f"{k}_per_s": 2 * v for k, v in ref.items()}  # a faster machine: 40 s is 80 s
    sweep = {"wall_s": 1000.0, "met": True}
    assert machine_rates.normalised("sweep_wall", sweep, fast) == {
        "kind": "time", "seconds": 2000.0, "wall_s": 1000.0, "limit_s": 1200.0,
        "how": "wall x gram rate / reference", "met": False}
    assert machine_rates.normalised("scaling", {"met": True}, fast)["kind"].startswith(
        "a ratio")
    assert machine_rates.normalised("memory", {"met": True}, fast)["kind"] == (
        "memory, not a time")
    md = report.markdown({"machine": {"blas_pinned_threads": 1}, "mode": "tiny",
                          "command": "x", "created": "now", "git_commit": "g", "notes": [],
                          "figures": {"l": {**_SWEEP_FIG, "normalised": machine_rates.normalised(
                              "sweep_wall", _SWEEP_FIG, fast)}}})
    assert ("| **2000.0 s** (wall x gram rate / reference) |" in md
            and "yes (wall); **no** at the reference rates" in md)


_SWEEP_FIG = {"wall_s": 1000.0, "met": True, "cells": 2, "cells_seconds": 900.0,
              "datasets_seconds": 1.0, "cell_seconds": 1800.0, "issue_cell_seconds": 9047.0,
              "speedup_vs_issue": 5.0, "compared_with_committed": 0, "metrics_differing": [],
              "tasks": ["pendulum"], "source": "run", "parallel_efficiency": 0.9,
              "per_learner": {}}
