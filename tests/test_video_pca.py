"""``[pca] variance`` of video tasks: the fewest components reaching a share of variance.

Tiny frames (16 x 16), five short episodes. Without ``variance`` (the bundled scenes) the
states are bit-identical to the plain PCA code path and the spec hash is unchanged.
"""

import hashlib
import json
import warnings

import numpy as np
import pytest
from _cli_helper import run_cli

from dadbench.data import generate
from dadbench.data.cache import load_or_generate
from dadbench.data.video import components_for
from dadbench.envs.learned import LearnedDynamicsEnv
from dadbench.errors import DadbenchError
from dadbench.learners import make_learner
from dadbench.paths import models_dir
from dadbench.results.running.runner import check_supplied_dataset, run_experiment
from dadbench.tasks import get_task, load_task
from dadbench.viz.fitted import Fitted, record_models

TOML = """
id = "{id}"
kind = "video"
model = "{model}"
[render]
camera = "front"
width = 16
height = 16
[episodes]
count = 5
seconds = 6
warmup = 0.4
[windows]
steps = 6
[pca]
{pca}
[[drive]]
target = "wind"
mean = [6.0, 0.0, 0.0]
std = [2.0, 3.0, 1.0]
"""


def _toml(pca: str, id: str = "pcaflag-v0") -> str:
    return TOML.format(id=id, model=models_dir() / "video_flag.xml", pca=pca)


def _task(tmp_path, pca: str, name: str = "t.toml"):
    p = tmp_path / name
    p.write_text(_toml(pca))
    return load_task(p).validate()


def _plain_states(ds, k: int) -> np.ndarray:
    """The plain code path: PCA of the training episodes' frames, k components."""
    fr = ds.extra["video_frames"]
    E, N = fr.shape[:2]
    X = fr.reshape(E, N, -1).astype(np.float64) / 255.0
    tr = X[ds.meta["episode_split"]["train"]].reshape(-1, X.shape[-1])
    mean = tr.mean(axis=0)
    _, _, vt = np.linalg.svd(tr - mean, full_matrices=False)
    basis = vt[:k]
    basis = basis * np.sign(basis[np.arange(k), np.abs(basis).argmax(axis=1)])[:, None]
    coeffs = (X - mean) @ basis.T
    T = ds.states.shape[1]
    return np.stack([coeffs[e, st:st + T] for e, st in ds.extra["video_window"]])


def _shares(ds) -> np.ndarray:
    fr = ds.extra["video_frames"]
    X = fr.reshape(*fr.shape[:2], -1).astype(np.float64) / 255.0
    tr = X[ds.meta["episode_split"]["train"]].reshape(-1, X.shape[-1])
    sv = np.linalg.svd(tr - tr.mean(axis=0), compute_uv=False)
    return np.cumsum(sv**2) / np.sum(sv**2)


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    task = _task(tmp_path_factory.mktemp("p"), "components = 8")
    return task, generate(task, seed=0)


def test_without_variance_states_are_the_plain_code_path(plain):
    task, ds = plain
    assert task.fixed_dim and ds.states.shape[2] == task.state_dim == 8
    np.testing.assert_array_equal(ds.states, _plain_states(ds, 8))
    assert "pca_variance" not in ds.meta and ds.meta["channels"] == task.channel_names


def test_without_variance_the_spec_hash_is_unchanged(plain):
    task, _ = plain
    spec = task.spec.model_dump(mode="json")
    assert spec["pca"].pop("variance") is None  # the hash as before the key existed
    h = hashlib.sha256(json.dumps(spec, sort_keys=True).encode() + b"\0" + task.xml)
    assert task.spec_hash == h.hexdigest()[:16]
    assert get_task("flag").fixed_dim and "pca_variance" not in get_task("flag").describe()


def test_variance_keeps_the_fewest_components_reaching_the_share(plain, tmp_path):
    _, ref = plain
    share = _shares(ref)
    v = float((share[2] + share[3]) / 2)  # 3 components fall short, 4 reach it
    task = _task(tmp_path, f"components = 8\nvariance = {v!r}")
    assert not task.fixed_dim and task.state_dim == 8 and task.spec_hash != plain[0].spec_hash
    ds = generate(task, seed=0)
    assert ds.states.shape[2] == 4 and ds.extra["video_basis"].shape[0] == 4
    assert ds.meta["channels"] == ["pc1", "pc2", "pc3", "pc4"]
    assert ds.meta["pca_variance"] == v and ds.meta["explained_variance"] >= v
    # the same frames, so the same states as the plain path with k = 4
    np.testing.assert_array_equal(ds.extra["video_frames"], ref.extra["video_frames"])
    np.testing.assert_array_equal(ds.states, _plain_states(ds, 4))
    assert task.channels_of(4) == ["pc1", "pc2", "pc3", "pc4"] and task.channels_of(9) is None
    assert plain[0].channels_of(4) is None  # a fixed dimension takes only its own


def test_components_for_edges():
    sv = np.sqrt([6.0, 3.0, 1.0])  # shares 0.6, 0.9, 1.0
    assert [components_for(sv, 3, v) for v in (0.1, 0.6, 0.61, 0.9, 0.95, 1.0)] == [
        1, 1, 2, 2, 3, 3]
    with pytest.raises(DadbenchError, match=r"'pca.variance' = 0.95: the 2 components .* "
                                            r"explain only 0.9 .*raise pca.components"):
        components_for(sv, 2, 0.95, where="t.toml")
    for bad in (0.0, -1.0, 1.5, float("nan"), float("inf")):
        with pytest.raises(DadbenchError, match="pca.variance"):
            components_for(sv, 3, bad)


def test_variable_dimension_runs_caches_and_checks_supplied_data(plain, tmp_path):
    _, ref = plain
    share = _shares(ref)
    task = _task(tmp_path, f"components = 8\nvariance = {float(share[1]):.12f}")
    cache = tmp_path / "cache"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a cache hit, not "corrupt; regenerating"
        ds, info = load_or_generate(task, seed=0, cache=cache)
        again, info2 = load_or_generate(task, seed=0, cache=cache)
    assert not info["cache_hit"] and info2["cache_hit"]
    k = ds.states.shape[2]
    assert k == 2 and again.hash == ds.hash
    check_supplied_dataset(task, ds)
    with pytest.raises(DadbenchError, match="state dimension 2 does not match the task's 8"):
        check_supplied_dataset(plain[0], ds)  # a fixed task of 8 refuses 2 channels
    ds.meta["channels"] = ["pc2", "pc1"]
    with pytest.raises(DadbenchError, match="channels"):
        check_supplied_dataset(task, ds)
    ds.meta["channels"] = ["pc1", "pc2"]
    rec = run_experiment(task, "single-step", seed=0, dataset=ds, out_dir=None,
                         base="linear")
    assert rec["task"]["state_dim"] == k and rec["task"]["channels"] == ["pc1", "pc2"]
    assert list(rec["metrics"]["test"]["channel_nrmse"]) == ["pc1", "pc2"]
    assert 0 < rec["video"]["pixel_rmse"] < 1
    # a learned env and a recording take the dimension the data chose
    ss = make_learner("single-step", base="linear").fit(ds.part("train"), ds.part("val"))
    env = LearnedDynamicsEnv(ss, task, initial_states=ds.states[:, 0])
    x, _ = env.reset(seed=0)
    assert x.shape == (k,) == env.observation_space.shape
    assert env.step(np.zeros(0))[0].shape == (k,)
    info = record_models(tmp_path / "v.rrd", task, ds, [Fitted("ss", ss)], trajectories=[0])
    assert info.path.stat().st_size > 0


BAD = [
    ("zero", "components = 4\nvariance = 0", ["pca.variance", "greater than 0"]),
    ("negative", "components = 4\nvariance = -0.5", ["pca.variance"]),
    ("over-one", "components = 4\nvariance = 1.5", ["pca.variance", "less than or equal"]),
    ("nan", "components = 4\nvariance = nan", ["pca.variance"]),
    ("inf", "components = 4\nvariance = inf", ["pca.variance"]),
    ("string", 'components = 4\nvariance = "most"', ["pca.variance"]),
    ("unreachable", "components = 1\nvariance = 0.9999",
     ["pca.variance", "explain only", "raise pca.components"]),
]


@pytest.mark.parametrize("pca,words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_variance_is_one_line(tmp_path, capsys, pca, words):
    p = tmp_path / "task.toml"
    p.write_text(_toml(pca))
    code, _, err = run_cli(["generate", "--task", p, "-k", "5", "--out", tmp_path / "d.npz"],
                           capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dadbench: error: "), err
    assert "Traceback" not in err and str(p) in lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
