"""Dataset files are open (npz without pickle + JSON) and the cache is content-keyed."""

import json

import numpy as np
import pytest

from dadbench.data import generate, load_dataset, load_or_generate, save_dataset
from dadbench.tasks import get_task


def test_save_load_roundtrip_without_dadbench_format(tmp_path):
    ds = generate(get_task("pendulum"), seed=1, trajectories=10)
    npz, side = save_dataset(ds, tmp_path / "d.npz")
    with np.load(npz, allow_pickle=False) as z:  # plain numpy can read it
        np.testing.assert_array_equal(z["obs"], ds.obs)
        assert set(z.files) >= {"states", "obs", "split_train", "split_val", "split_test"}
    meta = json.loads(side.read_text())
    assert meta["dataset_hash"] == ds.hash and meta["seed"] == 1
    back = load_dataset(npz)
    assert back.hash == ds.hash


def test_cache_hit_and_key(tmp_path):
    task = get_task("pendulum")
    a, ia = load_or_generate(task, seed=2, trajectories=10, cache=tmp_path)
    b, ib = load_or_generate(task, seed=2, trajectories=10, cache=tmp_path)
    c, ic = load_or_generate(task, seed=3, trajectories=10, cache=tmp_path)
    assert not ia["cache_hit"] and ib["cache_hit"] and not ic["cache_hit"]
    assert a.hash == b.hash != c.hash
    assert ia["cache_path"] == ib["cache_path"] != ic["cache_path"]


def test_env_var_sets_cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("DADBENCH_CACHE", str(tmp_path / "envcache"))
    _, info = load_or_generate(get_task("pendulum"), seed=0, trajectories=6)
    assert info["cache_path"].startswith(str(tmp_path / "envcache"))


def test_altered_cache_file_is_regenerated_with_warning(tmp_path):
    task = get_task("pendulum")
    ds, info = load_or_generate(task, seed=0, trajectories=8, cache=tmp_path)
    path = info["cache_path"]
    raw = bytearray(open(path, "rb").read())
    raw[-200] ^= 0xFF
    open(path, "wb").write(bytes(raw))
    with pytest.warns(UserWarning, match="checksum"):
        again, info2 = load_or_generate(task, seed=0, trajectories=8, cache=tmp_path)
    assert not info2["cache_hit"] and again.hash == ds.hash
    third, info3 = load_or_generate(task, seed=0, trajectories=8, cache=tmp_path)
    assert info3["cache_hit"]
