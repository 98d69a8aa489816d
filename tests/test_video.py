"""Video-texture tasks (dadbench.tasks.video_spec, dadbench.sim.render, dadbench.data.video).

Tiny frames (16 x 16) and a few short episodes keep these fast; every bundled video task
is also covered by the generic task tests (tests/test_tasks.py) through discovery.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dadbench.data import generate, load_dataset, save_dataset
from dadbench.data.video import fit_pca, frames_of, pixel_rmse, plan, true_frames, window_index
from dadbench.paths import models_dir
from dadbench.results.running.runner import run_experiment
from dadbench.sim.render import render_qpos
from dadbench.tasks import discover_tasks, get_task, load_task

VIDEO = sorted(t for t in discover_tasks() if get_task(t).kind == "video")

TINY = """
id = "tinyflag-v0"
kind = "video"
model = "{model}"
[render]
camera = "front"
width = 16
height = 16
color = "{color}"
[frames]
fps = 25
keep = 5
[episodes]
count = 5
seconds = 8
warmup = 0.4
[windows]
steps = {steps}
[pca]
components = 4
[[drive]]
target = "wind"
mean = [6.0, 0.0, 0.0]
std = [2.0, 3.0, 1.0]
tau = 1.0
"""


def tiny(tmp_path: Path, *, color="gray", steps=8, name="tiny.toml"):
    p = tmp_path / name
    p.write_text(TINY.format(model=models_dir() / "video_flag.xml", color=color, steps=steps))
    return load_task(p).validate()


@pytest.fixture(scope="module")
def flag_ds(tmp_path_factory):
    task = tiny(tmp_path_factory.mktemp("v"))
    return task, generate(task, seed=0)


def test_bundled_video_tasks_are_discovered():
    assert {"flag-v0"} <= set(VIDEO)
    assert get_task("flag").id == "flag-v0"


def test_plan_and_windows_round_robin():
    assert window_index(4, 10, 4, 3, 8).tolist() == [
        [0, 0], [0, 3], [1, 0], [1, 3], [2, 0], [2, 3], [3, 0], [3, 3]]
    win = window_index(4, 10, 4, 3, 5)  # every episode has a window once K >= E
    assert sorted(set(win[:, 0].tolist())) == [0, 1, 2, 3]


def test_default_plan_is_the_spec(tmp_path):
    task = tiny(tmp_path)
    s = task.spec
    assert plan(task) == (5, 40, 5 * 5)  # 8 s / 0.2 s = 40 frames, windows of 8: 5 each
    assert task.spec.simulation.trajectories == 25 and s.simulation.steps == 8
    E, N, K = plan(task, 6)
    assert (E, K) == (4, 6) and N == 2 * 8


def test_split_by_episode_and_pca_on_train_only(flag_ds):
    task, ds = flag_ds
    win = ds.extra["video_window"]
    ep = ds.meta["episode_split"]
    assert sorted(np.concatenate(list(ds.splits.values())).tolist()) == list(range(len(win)))
    for name, idx in ds.splits.items():  # every window lies in its episode's split
        assert set(win[idx, 0].tolist()) <= set(ep[name])
        assert set(win[idx, 0].tolist()).isdisjoint(
            {e for o, v in ep.items() if o != name for e in v})
    X = ds.extra["video_frames"].reshape(ds.meta["episodes"], -1, 256) / 255.0
    mean, basis = fit_pca(X[ep["train"]].reshape(-1, 256), 4)
    np.testing.assert_allclose(ds.extra["video_mean"], mean)
    np.testing.assert_allclose(ds.extra["video_basis"], basis)
    np.testing.assert_allclose(basis @ basis.T, np.eye(4), atol=1e-12)
    # the states are the coefficients of the rendered frames of each window
    T = ds.states.shape[1]
    e, st = win[3]
    coef = (X[e, st:st + T] - mean) @ basis.T
    np.testing.assert_allclose(ds.states[3], coef, atol=1e-12)
    assert ds.shape == (25, 8, 4) and task.state_dim == 4


def test_same_seed_byte_identical_frames_other_seed_differs(tmp_path):
    task = tiny(tmp_path)
    a, b, c = (generate(task, seed=s, trajectories=5) for s in (2, 2, 3))
    np.testing.assert_array_equal(a.extra["video_frames"], b.extra["video_frames"])
    np.testing.assert_array_equal(a.states, b.states)
    assert a.hash == b.hash != c.hash


def test_fewer_windows_are_a_prefix_of_the_same_episodes(tmp_path):
    task = tiny(tmp_path)
    full, small = generate(task, seed=1, trajectories=8), generate(task, seed=1, trajectories=4)
    n = small.extra["video_frames"].shape[1]
    np.testing.assert_array_equal(full.extra["video_frames"][:4, :n], small.extra["video_frames"])


def test_reconstruction_and_pixel_rmse(flag_ds):
    _, ds = flag_ds
    idx = ds.splits["test"]
    truth = true_frames(ds, idx)
    recon = frames_of(ds, ds.states[idx])
    assert recon.shape == truth.shape == (len(idx), 8, 16, 16)
    err = pixel_rmse(ds, idx, ds.states[idx])  # the PCA's own projection error
    assert 0 < err < 0.2
    assert pixel_rmse(ds, idx, np.zeros_like(ds.states[idx])) > err


def test_rgb_frames(tmp_path):
    ds = generate(tiny(tmp_path, color="rgb"), seed=0, trajectories=4)
    assert ds.extra["video_frames"].shape[-3:] == (16, 16, 3)


def test_save_load_round_trip_keeps_basis_frames_and_states(flag_ds, tmp_path):
    _, ds = flag_ds
    path, side = save_dataset(ds, tmp_path / "v.npz")
    back = load_dataset(path)
    assert back.hash == ds.hash
    for k, v in ds.extra.items():
        np.testing.assert_array_equal(back.extra[k], v)
    assert json.loads(side.read_text())["kind"] == "video"


def test_qpos_re_renders_the_frames(flag_ds):
    task, ds = flag_ds
    again = render_qpos(task, ds.extra["video_qpos"][:2, :6])
    np.testing.assert_array_equal(again, ds.extra["video_frames"][:2, :6])


_PLAIN = """
import os, sys, json, numpy as np, mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1]); d = mujoco.MjData(m)
q = np.load(sys.argv[2]); out = []
r = mujoco.Renderer(m, 16, 16)
for x in q:
    d.qpos[:] = x; mujoco.mj_forward(m, d); r.update_scene(d, "front")
    rgb = r.render(); out.append(np.rint(rgb @ np.array([0.299, 0.587, 0.114])))
np.save(sys.argv[3], np.array(out).astype(np.uint8))
"""


def test_fast_renderer_equals_plain_mujoco_renderer(flag_ds, tmp_path):
    """FrameRenderer (own EGL context, low-level mjr calls) = mujoco.Renderer under
    MUJOCO_GL=egl, in a child process (this one has MUJOCO_GL=disable)."""
    task, ds = flag_ds
    q = ds.extra["video_qpos"][0, :4]
    np.save(tmp_path / "q.npy", q)
    env = dict(os.environ, MUJOCO_GL="egl")
    subprocess.run([sys.executable, "-c", _PLAIN, str(task.model_path), str(tmp_path / "q.npy"),
                    str(tmp_path / "f.npy")], check=True, env=env, timeout=120)
    plain = np.load(tmp_path / "f.npy")
    np.testing.assert_array_equal(render_qpos(task, q[None])[0], plain)


@pytest.mark.parametrize("learner", ["single-step", "dad"])
def test_learners_run_unchanged(flag_ds, learner):
    task, ds = flag_ds
    rec = run_experiment(task, learner, seed=0, dataset=ds, out_dir=None, iterations=2,
                         base="linear")
    assert np.isfinite(rec["metrics"]["test"]["nrmse_pct"])
    assert rec["config"]["task_id"] == "tinyflag-v0"
    px = rec["video"]
    assert 0 < px["pixel_rmse"] < 1 and 0 < px["baseline_pixel_rmse"] < 1


def test_leaderboard_table2_section_and_fig3(tmp_path):
    """Records of the bundled flag (tiny: 12 windows, linear base) -> the Table 2 section
    and the Fig. 3 analogue."""
    from dadbench.results.records import load_records
    from dadbench.results.reporting.report import write_leaderboard

    runs = tmp_path / "runs"
    for learner in ("single-step", "dad"):
        run_experiment("flag", learner, seed=0, trajectories=12, iterations=2,
                       base="linear", out_dir=runs)
    res = write_leaderboard(runs, tmp_path / "lb")
    md = Path(res["markdown"]).read_text()
    assert "## Beside the paper's Table 2" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| flag-v0 | Flag |"))
    assert "80.7 → 67.2" in row
    recs = {r["config"]["learner"]: r for r in load_records(runs)}
    assert "| single-step px | DaD px |" in md  # (RFF rows only: tests/test_video_figures)
    for kind in ("fig3", "fig6"):
        fig = [f for f in res["figures"] if f["kind"] == kind]
        assert len(fig) == 1 and Path(fig[0]["path"]).stat().st_size > 1000
    curves = recs["dad"]["video"]["mean_distance"]
    assert len(curves["truth"]) == len(curves["model"]) == len(
        recs["dad"]["example_rollout"]["truth"])


def test_recording_has_predicted_frames_beside_true_ones(flag_ds, tmp_path):
    from rerun.chunk import RrdReader

    from dadbench.learners import make_learner
    from dadbench.viz.fitted import Fitted, record_models

    task, ds = flag_ds
    ss = make_learner("single-step", base="linear").fit(ds.part("train"), ds.part("val"))
    info = record_models(tmp_path / "v.rrd", task, ds, [Fitted("single-step", ss)],
                         trajectories=[0, 1])
    paths = set(RrdReader(info.path).store().schema().entity_paths())
    for k in (0, 1):
        assert {f"/traj_{k}/frames/truth", f"/traj_{k}/frames/single-step"} <= paths
        assert f"/traj_{k}/series/pc1" in paths


def test_threaded_physics_equals_one_thread(tmp_path):
    """The fast path (episodes over 2 threads, each with a model copy) = plain 1 thread."""
    from dadbench.sim.render import simulate_episodes

    task = tiny(tmp_path)
    f1, q1 = simulate_episodes(task, 3, 10, seed=4, threads=1)
    f2, q2 = simulate_episodes(task, 3, 10, seed=4, threads=2)
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(task.model.opt.wind, [6, 0, 0])  # the XML's, restored


def test_a_video_dataset_does_not_depend_on_the_callers_blas_threads(tmp_path):
    """The PCA runs on one BLAS thread whatever the caller's limit: at two, OpenBLAS
    rounded the flag's SVD differently (states 2.8e-16 apart before the fix), so a cached
    dataset depended on which command made it."""
    from threadpoolctl import threadpool_limits

    from benchmarks.video_calibrate import write_variant
    from dadbench.data.video import dataset_from_frames

    task = get_task(str(write_variant("flag", "episodes.count=4", tmp_path / "f.toml")))
    E, N, _ = plan(task)
    rng = np.random.default_rng(0)
    frames = np.clip(rng.integers(0, 255, size=(1, 1, 32, 32))
                     + rng.integers(-30, 30, size=(E, N, 32, 32)), 0, 255).astype(np.uint8)
    qpos = np.zeros((E, N, task.model.nq))
    with threadpool_limits(limits=1):
        one = dataset_from_frames(task, frames, qpos, seed=0)
    with threadpool_limits(limits=2):
        two = dataset_from_frames(task, frames, qpos, seed=0)
    np.testing.assert_array_equal(one.states, two.states)
    np.testing.assert_array_equal(one.extra["video_basis"], two.extra["video_basis"])
