"""``dadbench.evaluate``: bring-your-own model, the same record as the CLI's; the README's
example, run as documentation."""

import re
from pathlib import Path

import numpy as np
import pytest
from _cli_helper import run_cli
from sklearn.linear_model import Ridge

import dadbench
from dadbench.api import OneStepFunction
from dadbench.data.cache import load_or_generate
from dadbench.errors import DadbenchError
from dadbench.learners import DaD
from dadbench.model.metrics import normalized_error_pct
from dadbench.results.records import base_label, load_records, test_metrics
from dadbench.results.reporting.leaderboard import aggregate
from dadbench.results.running.runner import run_experiment
from dadbench.tasks.task import get_task

K = 12  # trajectories: tiny data


def test_a_regressor_gets_the_record_of_single_step_over_it():
    rec = dadbench.evaluate(Ridge(alpha=0.5), "pendulum", seed=1, trajectories=K)
    ref = run_experiment("pendulum", "single-step", base=Ridge(alpha=0.5),
                         base_params=Ridge(alpha=0.5).get_params(), seed=1, trajectories=K,
                         out_dir=None)
    assert rec["config_hash"] == ref["config_hash"]
    assert rec["config"]["base"] == "sklearn.linear_model._ridge:Ridge"
    assert test_metrics(rec)["nrmse_pct"] == test_metrics(ref)["nrmse_pct"]
    other = dadbench.evaluate(Ridge(alpha=5.0), "pendulum", seed=1, trajectories=K)
    assert other["config_hash"] != rec["config_hash"]  # the regressor's parameters count


def test_a_learner_instance_gets_the_cli_config():
    rec = dadbench.evaluate(DaD(base="linear", iterations=2), "pendulum", seed=0,
                            trajectories=K)
    # what `dadbench run --task pendulum -l dad --base linear -n 2` runs
    ref = run_experiment("pendulum", "dad", base="linear", iterations=2, seed=0,
                         trajectories=K, out_dir=None)
    assert rec["config"] == ref["config"] and rec["config_hash"] == ref["config_hash"]
    assert test_metrics(rec)["nrmse_pct"] == pytest.approx(test_metrics(ref)["nrmse_pct"])


def test_a_function_is_scored_as_is_and_named_in_the_record(tmp_path):
    def hold(x, u):  # the constant model: x_{t+1} = x_t
        return x

    rec = dadbench.evaluate(hold, "pendulum", seed=0, trajectories=K, out_dir=tmp_path)
    assert rec["config"]["base"].startswith("test_evaluate:")
    assert base_label(rec["config"]["base"]) == "hold"
    # the holding model's error, computed here by hand: every prediction is x_0
    ds, _ = load_or_generate(get_task("pendulum"), seed=0, trajectories=K)
    truth = ds.part("test", clean=True)
    held = np.repeat(truth[:, :1], truth.shape[1], axis=1)
    assert test_metrics(rec)["nrmse_pct"] == pytest.approx(normalized_error_pct(held, truth))
    (path,) = [r["path"] for r in load_records(tmp_path)]
    assert Path(path).name == Path(rec["path"]).name
    rows = aggregate(load_records(tmp_path))
    assert [r["base"] for r in rows] == ["hold"]


def test_a_per_state_function_is_called_row_by_row():
    def step(x, u):  # written for one state (d,): fails on a batch
        assert x.ndim == 1
        return 0.9 * x

    f = OneStepFunction(step, state_dim=3).fit(np.zeros((4, 3)))
    X = np.arange(12.0).reshape(4, 3)
    np.testing.assert_array_equal(f.predict(X), 0.9 * X)
    bad = OneStepFunction(lambda x, u: np.zeros(5), state_dim=3).fit(X)
    with pytest.raises(DadbenchError, match="expected"):
        bad.predict(X)


def test_something_that_is_no_model_is_one_clear_error():
    with pytest.raises(DadbenchError, match="cannot score int"):
        dadbench.evaluate(42, "pendulum", trajectories=K)


def test_the_readme_example_runs(tmp_path, monkeypatch):
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    head = readme.split("## ", 1)[0]  # the example sits above the first section
    (code,) = re.findall(r"```python\n(.*?)```", head, flags=re.S)
    assert len(code.strip().splitlines()) <= 12
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    (rec,) = load_records(tmp_path / "my_runs")
    assert rec["config"]["learner"] == "dad" and rec["config"]["trajectories"] == 60


def test_show_prints_a_records_summary_and_rejects_other_files(tmp_path, capsys):
    rec = dadbench.evaluate(DaD(base="linear", iterations=1), "pendulum", trajectories=K,
                            out_dir=tmp_path)
    code, out, err = run_cli(["show", rec["path"]], capsys)
    assert code == 0, err
    assert f"{test_metrics(rec)['nrmse_pct']:.3f}" in out and rec["config_hash"] in out
    assert "best iteration:" in out and "dataset:" in out
    (tmp_path / "other.json").write_text('{"a": 1}')
    (tmp_path / "torn.json").write_text('{"config": ')
    for bad, words in ((tmp_path / "nope.json", "does not exist"),
                       (tmp_path / "other.json", "not a dadbench run record"),
                       (tmp_path / "torn.json", "not readable JSON")):
        code, _, err = run_cli(["show", bad], capsys)
        assert code == 2 and words in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1
