"""The command line, end to end on tiny data."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from _cli_helper import run_cli as _run


def test_run_prints_table_and_writes_record(tmp_path, capsys):
    code, out, err = _run(["run", "--task", "pendulum", "--learner", "dad", "-k", "30",
                           "-n", "2", "--out", str(tmp_path), "--quiet",
                           "--base-param", "n_features=50"], capsys)
    assert code == 0
    assert "pendulum-v0" in out and "single-step %" in out and "test err %" in out
    recs = list(tmp_path.glob("*.json"))
    assert len(recs) == 1
    rec = json.loads(recs[0].read_text())
    assert rec["config"]["learner"] == "dad" and rec["config"]["seed"] == 0
    assert rec["dataset"]["hash"] and rec["task"]["spec_hash"]
    assert rec["versions"]["mujoco"] and len(rec["history"]) == 3
    m = rec["metrics"]
    assert m["baseline"]["source"] == "iterate 0"
    assert set(m["test"]["channel_nrmse"]) == {"cos(hinge)", "sin(hinge)", "vel(hinge)"}
    assert m["test"]["nrmse_pct"] > 0


@pytest.mark.parametrize("task, n_u", [("dmc-cartpole-v0", 1),
                                       ("gym-inverted-double-pendulum-v0", 1)])
def test_run_dad_on_the_controlled_tasks(task, n_u, tmp_path, capsys):
    """The issue's commands, `dadbench run --task <controlled> --learner dad`, on tiny
    data: the record carries the inputs and DaD's pairs went through the controlled path."""
    code, out, err = _run(["run", "--task", task, "--learner", "dad", "-k", "30", "-n", "2",
                           "--out", str(tmp_path), "--quiet", "--base-param",
                           "n_features=50"], capsys)
    assert code == 0, err
    rec = json.loads(next(tmp_path.glob("*.json")).read_text())
    assert rec["task"]["n_inputs"] == n_u and rec["dataset"]["meta"]["inputs"]
    assert rec["dataset"]["meta"]["policy"]["type"] == "filtered"
    assert len(rec["history"]) == 3 and rec["history"][1]["added"] > 0
    T = rec["task"]["steps"]
    assert np.array(rec["example_rollout"]["inputs"]).shape == (T - 1, n_u)
    assert np.isfinite(rec["metrics"]["test"]["nrmse_pct"])


def test_run_json_is_one_object(tmp_path, capsys):
    code, out, _ = _run(["run", "-t", "cartpole", "-l", "single-step", "-k", "20", "--json",
                         "--out", str(tmp_path), "--base-param", "n_features=50"], capsys)
    row = json.loads(out)
    assert row["task"] == "cartpole-v0" and row["learner"] == "single-step"
    assert row["test_nrmse_pct"] == pytest.approx(row["single_step_nrmse_pct"])


@pytest.mark.parametrize("argv, words", [
    (["run", "--task", "nope", "--learner", "dad"], "known tasks are"),
    (["run", "--task", "pendulum", "--learner", "nope"], "known learners are"),
])
def test_unknown_names_one_line_exit_2(argv, words, capsys, tmp_path):
    code, out, err = _run(argv + ["--out", str(tmp_path)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_list_names_tasks_learners_and_channels(capsys):
    code, out, _ = _run(["list"], capsys)
    assert code == 0
    for word in ("pendulum-v0", "cartpole-v0", "single-step", "dad", "cos(hinge)", "rff"):
        assert word in out


def test_generate_writes_open_files(tmp_path, capsys):
    out_file = tmp_path / "pend.npz"
    code, out, _ = _run(["generate", "-t", "pendulum", "-k", "9", "--seed", "4", "--out",
                         str(out_file)], capsys)
    assert code == 0 and "hash" in out
    with np.load(out_file, allow_pickle=False) as z:
        assert z["states"].shape == (9, 30, 3)
    meta = json.loads(out_file.with_suffix(".json").read_text())
    assert meta["seed"] == 4 and meta["task_id"] == "pendulum-v0"


def test_console_script_entry_point():
    res = subprocess.run([sys.executable, "-m", "dadbench.cli", "run", "--task", "nope",
                          "--learner", "dad"], capture_output=True, text=True)
    assert res.returncode == 2 and "unknown task 'nope'" in res.stderr


@pytest.mark.parametrize("argv, expect", [([], 1), (["--blas-threads", "2"], 2)])
def test_run_pins_blas_threads_during_the_fit(argv, expect, monkeypatch, tmp_path, capsys):
    """`dadbench run` fits with one BLAS thread unless told otherwise (measured faster on
    2 cores); the limit holds while run_experiment runs."""
    from threadpoolctl import threadpool_info

    import dadbench.results.running.runner as runner

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        # the CLI pins them for its child processes: restore them after the test
        monkeypatch.setenv(var, os.environ.get(var, "1"))
    seen = []
    real = runner.run_experiment

    def spy(*a, **kw):
        seen.append({p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"})
        return real(*a, **kw)

    monkeypatch.setattr(runner, "run_experiment", spy)
    code, _, err = _run(["run", "-t", "pendulum", "-l", "single-step", "-k", "20", "-b",
                         "linear", "-q", "--out", str(tmp_path), *argv], capsys)
    assert code == 0, err
    assert seen == [{expect}]


def test_run_many_checks_every_learner_before_the_first_fit(tmp_path, monkeypatch):
    """`dadbench record` runs several learners: a bad one fails before any data is made."""
    from dadbench.errors import DadbenchError
    from dadbench.results.running.runner import run_many

    cache = tmp_path / "cache"
    seen = []
    with pytest.raises(DadbenchError, match="unknown learner 'dadd'"):
        run_many("pendulum", ["single-step", "dadd"], trajectories=12, base="linear",
                 out_dir=None, cache=cache, ready=seen.append)
    assert not cache.exists() and seen == []
    recs = run_many("pendulum", ["single-step", "dad"], trajectories=12, iterations=1,
                    base="linear", out_dir=None, cache=cache, ready=seen.append)
    assert [r["config"]["learner"] for r in recs] == ["single-step", "dad"]
    assert len(seen) == 1 and seen[0].id == "pendulum-v0"
    assert recs[0]["dataset"]["hash"] == recs[1]["dataset"]["hash"]
