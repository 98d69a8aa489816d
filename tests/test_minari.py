"""Minari export: ``dadbench generate --format minari`` and ``minari.load_dataset`` read
the same arrays back (Minari is the optional extra ``dadbench[minari]``)."""

import json

import numpy as np
import pytest
from _cli_helper import run_cli

from dadbench.data.generate import generate
from dadbench.data.minari_export import dataset_id, export_minari
from dadbench.tasks.task import get_task

minari = pytest.importorskip("minari", reason='Minari is an extra: pip install '
                                              '"dadbench[minari]"')
pytest.importorskip("h5py", reason='Minari needs h5py: pip install "dadbench[minari]"')


@pytest.mark.parametrize("task_ref", ["pendulum", "dmc-cartpole"])  # autonomous, controlled
def test_round_trip_keeps_every_array_and_the_split(task_ref, tmp_path, monkeypatch):
    task = get_task(task_ref)
    ds = generate(task, seed=3, trajectories=6)
    did, folder = export_minari(ds, task, tmp_path, seed=3)
    assert did == dataset_id(task.id, 3) and folder.is_dir()
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    m = minari.load_dataset(did)
    eps = list(m.iterate_episodes())
    assert [e.id for e in eps] == list(range(6))
    n_u = 0 if ds.inputs is None else ds.inputs.shape[-1]
    for k, e in enumerate(eps):
        np.testing.assert_array_equal(e.observations, ds.obs[k])  # noisy observations
        np.testing.assert_array_equal(e.infos["state"], ds.states[k])  # clean states
        assert e.actions.shape == (ds.shape[1] - 1, n_u)
        if n_u:
            np.testing.assert_array_equal(e.actions, ds.inputs[k])
        assert e.truncations[-1] and not e.terminations.any()
    md = m.storage.metadata
    assert json.loads(md["dadbench_splits"]) == {k: v.tolist() for k, v in ds.splits.items()}
    assert md["dadbench_seed"] == 3 and md["dadbench_hash"] == ds.hash
    assert json.loads(md["dadbench_task"])["id"] == task.id


def test_cli_writes_a_minari_dataset_once(tmp_path, monkeypatch, capsys):
    code, out, err = run_cli(["generate", "--task", "pendulum", "-k", "4", "--format",
                              "minari", "--out", tmp_path], capsys)
    assert code == 0, err
    did = dataset_id("pendulum-v0", 0)
    assert did in out
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    assert minari.load_dataset(did).total_episodes == 4
    code, _, err = run_cli(["generate", "--task", "pendulum", "-k", "4", "--format",
                            "minari", "--out", tmp_path], capsys)
    assert code == 2 and "exists already" in err and "Traceback" not in err
