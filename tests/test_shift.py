"""Distribution-shift test splits (a task's ``[shift]`` table): data, records, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from _cli_helper import run_cli

from dadbench.data.dataset import load_dataset, save_dataset
from dadbench.data.generate import generate, replay
from dadbench.errors import DadbenchError
from dadbench.paths import tasks_dir
from dadbench.results.records import shift_metrics
from dadbench.results.running.runner import run_experiment
from dadbench.tasks.shift import shift_seed, shifted_task
from dadbench.tasks.task import get_task, load_task

PEND = (tasks_dir() / "pendulum-shift-v0.toml").read_text()


def _task(tmp_path, text, name="t.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _small(tmp_path, text=PEND):
    return get_task(str(_task(tmp_path, text.replace("\nfraction = 0.1 ", "\nfraction = 0.2 "))))


def test_shifted_starts_lie_outside_the_training_ranges(tmp_path):
    task = _small(tmp_path)
    ds = generate(task, seed=3, trajectories=30)
    assert sorted(ds.splits) == ["shift", "test", "train", "val"] and len(ds.splits["shift"]) == 6  # 0.2 x 30
    vel = task.channel_names.index("vel(hinge)")
    inside = np.concatenate([ds.part(s, clean=True)[:, 0, vel] for s in ("train", "val", "test")])
    shifted = ds.part("shift", clean=True)[:, 0, vel]
    assert np.all(np.abs(inside) <= 2.0)                  # training box: qvel in [-2, 2]
    assert np.all((shifted >= 2.0) & (shifted <= 4.0))   # the shift: [2, 4], disjoint
    # the in-distribution part is the plain task's dataset, to the bit
    plain = generate(get_task("pendulum-v0"), seed=3, trajectories=30)
    assert np.array_equal(ds.states[:30], plain.states)
    assert np.array_equal(ds.obs[:30], plain.obs)
    assert all(np.array_equal(ds.splits[s], plain.splits[s]) for s in ("train", "val", "test"))


def test_changed_parameter_changes_the_twin_only():
    task = get_task("cartpole-shift-v0")
    twin = shifted_task(task)
    assert twin.model.joint("hinge").damping[0] == pytest.approx(0.1)
    assert twin.model.joint("slider").damping[0] == pytest.approx(1.0)
    assert task.model.joint("hinge").damping[0] == pytest.approx(0.02)
    assert twin.spec.shift is None and twin.channel_names == task.channel_names
    assert shift_seed(0) != shift_seed(1) and shift_seed(0) == shift_seed(0)


def test_changed_policy_drives_the_same_inputs():
    task = get_task("dmc-cartpole-shift-v0")
    twin = shifted_task(task)
    assert (task.policy.type, twin.policy.type) == ("filtered", "chirp")
    assert twin.input_names == task.input_names


def test_replay_and_file_round_trip_keep_the_shift(tmp_path):
    task = _small(tmp_path, (tasks_dir() / "dmc-cartpole-shift-v0.toml").read_text())
    ds = generate(task, seed=1, trajectories=10)
    assert ds.inputs.shape[0] == 12  # 10 + 0.2 x 10
    assert np.array_equal(replay(task, ds), ds.states)
    npz, _ = save_dataset(ds, tmp_path / "d.npz")
    back = load_dataset(npz)
    assert np.array_equal(back.splits["shift"], ds.splits["shift"]) and back.hash == ds.hash
    no_shift = type(ds)(states=ds.states, obs=ds.obs, inputs=ds.inputs,
                        splits={k: v for k, v in ds.splits.items() if k != "shift"})
    assert no_shift.hash != ds.hash


def test_record_holds_in_distribution_and_shifted_scores(tmp_path):
    task = _small(tmp_path)
    rec = run_experiment(task, "single-step", trajectories=20, base="linear", out_dir=None)
    s, b = shift_metrics(rec), shift_metrics(rec, baseline=True)
    assert s["n_trajectories"] == 4 and b["n_trajectories"] == 4  # 0.2 x 20
    assert np.isfinite(s["nrmse_pct"]) and s["nrmse_pct"] != rec["metrics"]["test"]["nrmse_pct"]
    assert rec["dataset"]["split_sizes"]["shift"] == 4
    plain = run_experiment("pendulum-v0", "single-step", trajectories=20, base="linear",
                           out_dir=None)
    assert shift_metrics(plain) is None
    assert plain["metrics"]["test"]["nrmse_pct"] == rec["metrics"]["test"]["nrmse_pct"]


@pytest.mark.parametrize("edit, words", [
    (("qvel = { hinge = [2.0, 4.0] }", "qvel = { nope = [2.0, 4.0] }"),
     ["shift.initial_state.qvel.nope", "hinge"]),
    (("initial_state = { qvel = { hinge = [2.0, 4.0] } }", 'model = { "joint.nope.damping" = 1 }'),
     ["shift.model.joint.nope.damping", "no joint 'nope'", "hinge"]),
    (("initial_state = { qvel = { hinge = [2.0, 4.0] } }", 'model = { "joint.hinge.mass" = 1 }'),
     ["shift.model.joint.hinge.mass", "damping"]),
    (("initial_state = { qvel = { hinge = [2.0, 4.0] } }", 'model = { "hinge" = 1 }'),
     ["shift.model.hinge", "joint.hinge.damping"]),
    (("\nfraction = 0.1 ", "\nbogus = 1\nfraction = 0.1 "), ["shift.bogus"]),
])
def test_bad_shift_is_one_line_with_the_fix(tmp_path, capsys, edit, words):
    path = _task(tmp_path, PEND.replace(*edit))
    with pytest.raises(DadbenchError) as exc:
        load_task(path).validate()
    msg = str(exc.value)
    assert "\n" not in msg and all(w in msg for w in words), msg
    code, out, err = run_cli(["run", "-t", path, "-l", "single-step", "-k", "12"], capsys)
    assert code != 0 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
