"""The runner's explicit signature: a learner by name or instance, extra scores as scorer
objects (dadbench.results.running.scorers), and the run configuration's hash-neutral table."""

import json

import pytest

from dadbench.errors import DadbenchError
from dadbench.learners import DaD
from dadbench.paths import RUNS_DIR
from dadbench.results.records import config_hash
from dadbench.results.running.config import HASH_NEUTRAL, hash_neutral, run_config
from dadbench.results.running.runner import run_experiment
from dadbench.results.running.scorers import SCORERS, Scorer
from dadbench.tasks.task import get_task

K = 12


def test_the_registered_scorers_follow_the_protocol_in_order():
    assert SCORERS.names() == ["shift", "control", "video", "uncertainty"]
    for name in SCORERS.names():
        s = SCORERS.get(name)
        assert isinstance(s, Scorer) and s.name == name


class _Mine:
    name = "mine"

    def __init__(self):
        self.calls = []

    def applies(self, task, dataset, *, options):
        return True

    def score(self, est, baseline, dataset, task, *, seed, progress=None):
        self.calls.append((type(est).__name__, seed))
        return {"mine": {"n_test": len(dataset.splits["test"])}}


def test_scorers_fill_their_keys_and_default_to_those_that_apply(tmp_path):
    kw = dict(seed=1, trajectories=K, base="linear", out_dir=None, cache=tmp_path)
    default = run_experiment("pendulum-shift", "single-step", **kw)
    assert "shift" in default["metrics"] and "shift" in default["metrics"]["baseline"]
    assert "control" not in default and "video" not in default  # they do not apply
    mine = _Mine()
    rec = run_experiment("pendulum-shift", "single-step", scorers=[mine], **kw)
    assert rec["mine"] == {"n_test": rec["dataset"]["split_sizes"]["test"]}
    assert mine.calls == [("SingleStep", 1)]
    assert "shift" not in rec["metrics"]  # only the scorers given
    assert rec["metrics"]["test"] == default["metrics"]["test"]


def test_a_learner_instance_runs_as_its_name_and_is_not_fitted_in_place(tmp_path):
    kw = dict(seed=0, trajectories=K, out_dir=None, cache=tmp_path)
    inst = DaD(base="linear", iterations=1, patience=2)
    a = run_experiment("pendulum", inst, **kw)
    b = run_experiment("pendulum", "dad", base="linear", iterations=1,
                       learner_params={"patience": 2}, **kw)
    assert a["config"] == b["config"] and a["config_hash"] == b["config_hash"]
    assert a["metrics"] == b["metrics"] and a["learner"]["params"] == b["learner"]["params"]
    assert not hasattr(inst, "model_")
    with pytest.raises(DadbenchError, match="instance carries its own"):
        run_experiment("pendulum", inst, base="linear", **kw)


def test_a_parameter_is_left_out_of_the_config_only_at_its_neutral_default():
    task = get_task("pendulum")
    plain = run_config(task, "dad")["resolved_params"]
    assert "solver" not in plain and "refresh" not in plain
    other = run_config(task, "dad", learner_params={"solver": "pairs"})["resolved_params"]
    assert other["solver"] == "pairs"
    assert hash_neutral(DaD, "solver", "auto") and not hash_neutral(DaD, "solver", "pairs")
    assert all(isinstance(cls, type) for cls, _ in HASH_NEUTRAL)


@pytest.mark.parametrize("name", [
    "cartpole-v0__dad__sklearn-ensemble-ExtraTreesRegressor__seed0__cc27de85b7c5.json",
    "cartpole-v0__dad__mlp__seed0__984eb6167ed1.json",
    "cartpole-v0__dad-paper__rff__seed0__d83ac1de3e26.json",
    "cartpole-v0__lagged-error__rff__seed0__0e4e0fe5c051.json",
    "cartpole-v0__bptt__rff__seed0__5e85a5ed1bd7.json",
])
def test_committed_config_hashes_are_reproduced(name):
    path = RUNS_DIR / name
    if not path.exists():
        pytest.skip("the committed records are not in this checkout")
    rec = json.loads(path.read_text())
    c = rec["config"]
    cfg = run_config(get_task(c["task_id"]), c["learner"], seed=c["seed"],
                     trajectories=c["trajectories"], base=c["base"],
                     base_params=c["base_params"], learner_params=c["learner_params"])
    assert cfg == c and config_hash(cfg) == rec["config_hash"]
