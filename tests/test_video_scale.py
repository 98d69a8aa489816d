"""The video-scale study (benchmarks/video_scale.py, issue 27) at its smoke scale, and the
study's scales rendering a tiny slice.

The smoke scale (:data:`benchmarks.video_scale.QUICK`) renders 8 x 8 and 16 x 16 frames
of 4-6 episodes of 20 kept frames, with ``dad`` at 1 iteration and 50 RFF features.
"""

import json
import re
from pathlib import Path

import numpy as np
import pytest

import dadbench.data.video as video
from benchmarks import video_scale as vs
from dadbench.data.generate import generate
from dadbench.errors import DadbenchError
from dadbench.results.running.runner import run_experiment
from dadbench.sim.render import physics_episode, render_qpos
from dadbench.tasks.task import load_task


@pytest.fixture
def counted(monkeypatch):
    """Counts the renderings (one per generated dataset)."""
    calls = []
    real = video.simulate_episodes

    def counting(task, *a, **k):
        calls.append(task.spec.render.width)
        return real(task, *a, **k)

    monkeypatch.setattr(video, "simulate_episodes", counting)
    return calls


def _table(md: str) -> list[list[str]]:
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and not ln.startswith("| scene")
            and not ln.startswith("| dataset")]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in rows if "/e" not in ln]


def test_smoke_run_writes_table_and_figure_and_renders_each_dataset_once(tmp_path, counted):
    out = tmp_path / "video_scale.md"
    cellglob = ["flag/e4/*", "pumpjack/*"]
    assert vs.main(["--quick", "--cells", *cellglob, "--out", str(out)]) == 0
    # flag/e4: 8 px and 16 px, each with 2 PCA variants; pumpjack/e4 at 8 px: 3 datasets
    assert sorted(counted) == [8, 8, 16]
    md = out.read_text()
    assert "python -m benchmarks.video_scale --quick --cells" in md
    assert "dadbench " in md and "mujoco " in md and "The study's seeds: 0..0" in md
    header = next(ln for ln in md.splitlines() if ln.startswith("| scene"))
    for col in ("kept frames", "test windows", "single-step %", "dad %", "change %",
                "split (episodes)", "PCA"):
        assert col in header
    rows = _table(md)
    assert len(rows) == 5
    by = {(r[0], r[2], r[3].split()[0]): r for r in rows}
    assert set(by) == {("flag", "8 x 8", "4"), ("flag", "8 x 8", "0.95"),
                       ("flag", "16 x 16", "4"), ("flag", "16 x 16", "0.95"),
                       ("pumpjack", "8 x 8", "4")}
    for r in rows:
        assert r[1] == "4" and r[4] == "80"          # 4 episodes x 20 kept frames
        assert r[5] == "2 / 1 / 1" and r[6] == "4"   # one test episode of 4 windows
        ss, dad, change = float(r[8]), float(r[9]), float(r[10])
        assert change == pytest.approx(100 * (dad - ss) / ss, abs=0.3)
    assert re.search(r"0\.95 share \(k = \d+\)", md)
    assert "## The rule for the new defaults" in md and "never read" in md
    assert (tmp_path / "figures" / "video_scale.png").stat().st_size > 1000
    lines = (tmp_path / "video_scale.jsonl").read_text().splitlines()
    assert len(lines) == 5
    rec = json.loads(lines[0])
    assert rec["baseline_source"] == "iterate 0" and rec["rendered"] is True
    assert "commit" in rec
    assert sum(rec["windows"].values()) == 16


def test_resume_skips_finished_cells(tmp_path, counted):
    out = tmp_path / "v.md"
    assert vs.main(["--quick", "--cells", "pumpjack/*", "--out", str(out)]) == 0
    assert counted == [8]
    log = tmp_path / "v.jsonl"
    first = log.read_text()
    assert vs.main(["--quick", "--cells", "pumpjack/*", "--out", str(out)]) == 0
    assert counted == [8] and log.read_text() == first  # nothing run again
    # a second seed runs only that seed: the cached dataset of seed 0 is not rendered
    assert vs.main(["--quick", "--cells", "pumpjack/*", "--seeds", "2", "--out",
                    str(out)]) == 0
    assert counted == [8, 8]
    seeds = [json.loads(ln)["seed"] for ln in log.read_text().splitlines()]
    assert seeds == [0, 1]
    assert "| pumpjack | 4 | 8 x 8 | 4 | 80 | 2 / 1 / 1 | 4 | 2 |" in out.read_text()


def test_single_step_is_dads_iterate_zero(tmp_path):
    """The study reads single-step from dad's record: the same as the learner alone."""
    task = vs.cell_task(vs.QUICK, vs.Cell("flag", 4, 8, "k4"), tmp_path)
    ds = generate(task, seed=1)
    opts = {"seed": 1, "dataset": ds, "out_dir": None, "base_params": {"n_features": 50}}
    dad = run_experiment(task, "dad", iterations=1, **opts)
    ss = run_experiment(task, "single-step", **opts)
    assert dad["metrics"]["baseline"]["source"] == "iterate 0"
    assert dad["metrics"]["baseline"]["test"]["nrmse_pct"] == \
        ss["metrics"]["test"]["nrmse_pct"]


def test_dataset_from_frames_equals_generating_it(tmp_path):
    """The PCA variant from shared frames equals rendering its own dataset."""
    k = vs.cell_task(vs.QUICK, vs.Cell("flag", 4, 8, "k4"), tmp_path)
    v = vs.cell_task(vs.QUICK, vs.Cell("flag", 4, 8, "v0.95"), tmp_path)
    assert k.spec_hash != v.spec_hash
    shared = generate(k, seed=2)
    got = video.dataset_from_frames(v, shared.extra["video_frames"],
                                    shared.extra["video_qpos"], seed=2)
    ref = generate(v, seed=2)
    np.testing.assert_array_equal(got.states, ref.states)
    assert got.meta == ref.meta and got.states.shape[2] > 4
    for name in ref.splits:
        np.testing.assert_array_equal(got.splits[name], ref.splits[name])
    for name in ref.extra:
        np.testing.assert_array_equal(got.extra[name], ref.extra[name])
    with pytest.raises(DadbenchError, match="frames of shape"):
        video.dataset_from_frames(v, shared.extra["video_frames"][:3],
                                  shared.extra["video_qpos"][:3], seed=2)


def test_estimate_prints_per_dataset_costs_and_a_total(tmp_path, capsys):
    out = tmp_path / "e.md"
    assert vs.main(["--quick", "--estimate", "--seeds", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    body = json.loads((tmp_path / "e.estimate.json").read_text())
    n_datasets = len({c.dataset for c in vs.cells(vs.QUICK)})
    assert len(body["datasets"]) == n_datasets and body["seeds"] == 2
    assert body["cells"] == len(vs.cells(vs.QUICK))
    table = [ln for ln in text.splitlines() if ln.startswith("| ") and "scene" not in ln]
    assert len(table) == n_datasets
    for d in body["datasets"]:
        assert d["render_cpu_s"] > 0 and d["fit_cpu_s"] > 0
        assert d["cpu_s"] == pytest.approx(2 * (d["render_cpu_s"] + d["cells"] * (
            d["pca_cpu_s"] + d["fit_cpu_s"])))
    assert body["total_cpu_s"] == pytest.approx(sum(d["cpu_s"] for d in body["datasets"]))
    for scene in vs.QUICK.scenes:
        rates = body["rates"]["scenes"][scene]
        assert rates["steps_per_cpu_s"] > 0 and rates["frames_per_cpu_s"]["8"] > 0
    assert "16" in body["rates"]["scenes"]["flag"]["frames_per_cpu_s"]  # the deep scene
    assert "one flag/e4/8px/k4 dataset" in body["rates"]["fit"]["source"]
    assert re.search(r"^total: [\d.]+ CPU s = [\d.]+ CPU h for \d+ cells x 2 seeds",
                     text, re.M)
    assert not (tmp_path / "e.jsonl").exists()  # nothing was run
    # the report quotes the estimate, and says the study is partial
    assert vs.main(["--quick", "--cells", "pumpjack/*", "--out", str(out)]) == 0
    md = out.read_text()
    n = len(vs.cells(vs.QUICK))
    assert f"**Partial: 1 of the study's {n} (cell, seed) runs are done" in md
    assert f"CPU h** ({body['total_cpu_s']:.0f} CPU s" in md and "not yet run." in md
    assert "## The estimate" in md and md.count("| flag | 4 | 16 | 80 | 2 |") == 1


def test_bad_cells_and_seeds_are_one_line(tmp_path, capsys):
    assert vs.main(["--quick", "--cells", "nope/*", "--out", str(tmp_path / "x.md")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --cells nope/* matches none") and err.count("\n") == 1
    assert vs.main(["--quick", "--seeds", "0", "--out", str(tmp_path / "x.md")]) == 2


def test_cells_cover_the_issues_axes():
    labels = {c.label for c in vs.cells(vs.FULL)}
    for scene in vs.SCENES:
        assert {f"{scene}/e20/32px/k16", f"{scene}/e60/32px/k16"} <= labels
    for scene in ("flag", "pumpjack"):
        for e in (20, 60, 120):
            for r in (32, 64):
                assert {f"{scene}/e{e}/{r}px/k16", f"{scene}/e{e}/{r}px/v0.95"} <= labels
    assert not any(c.startswith(("chain/e120", "fire/e120", "windfarm/e120")) for c in labels)
    assert len(labels) == len(vs.cells(vs.FULL)) == 3 * 2 + 2 * 12


@pytest.mark.parametrize("scene", vs.SCENES)
def test_the_new_scales_render_tiny(scene, tmp_path):
    """A 64-px, 60-episode override of every scene loads and renders a slice of it."""
    cell = vs.Cell(scene, 60, 64, "k16")
    task = vs.cell_task(vs.FULL, cell, tmp_path)
    assert task.spec.episodes.count == 60 and task.frame_shape == (64, 64)
    E, N, K = video.plan(task)
    assert (E, N, K) == (60, 200, 600)
    qpos = physics_episode(task, task.model, 0, 3, seed=0)
    frames = render_qpos(task, qpos)
    assert frames.shape == (3, 64, 64) and frames.dtype == np.uint8
    assert frames.std() > 0  # the scene is in view, not a blank frame


ROOT = Path(__file__).resolve().parents[1]
VIDEO_TASKS = sorted(p for p in (ROOT / "tasks").glob("*.toml")
                     if 'kind = "video"' in p.read_text())


def test_every_committed_video_task_holds_the_papers_volume():
    """Issue 27's floor: >= 10,000 kept frames, >= 9 validation and test episodes, >= 90
    test windows per dataset (split sizes follow from the counts; nothing is rendered)."""
    from benchmarks.video_scale_report import MIN_KEPT_FRAMES, MIN_SPLIT_EPISODES
    from dadbench.data.dataset import split_sizes

    assert {p.stem for p in VIDEO_TASKS} == set(vs.SCENES)
    for path in VIDEO_TASKS:
        task = load_task(path).validate()
        E, N, K = video.plan(task)
        sizes = split_sizes(E, task.spec.split)
        assert E * N >= MIN_KEPT_FRAMES, path.name
        assert min(sizes["val"], sizes["test"]) >= MIN_SPLIT_EPISODES, (path.name, sizes)
        assert sizes["test"] * task.spec.windows_per_episode >= 90, path.name


def test_the_committed_defaults_are_the_studys_choice():
    """Each scene's task file holds the cell that the study's rule chose from the committed
    runs (results/video_scale.jsonl), so a rerun that moved the choice fails here."""
    from benchmarks.video_scale_report import aggregate, chosen

    rows = [r for r in map(json.loads, (ROOT / "results" / "video_scale.jsonl")
                           .read_text().splitlines())
            if r["fingerprint"] == vs.FULL.fingerprint]
    picks = chosen(aggregate(rows))
    for scene in vs.SCENES:
        pick = picks[scene]
        assert pick is not None, scene
        r = pick["agg"]["first"]
        spec = load_task(ROOT / "tasks" / f"{scene}.toml").validate().spec
        assert spec.episodes.count == r["episodes"], scene
        assert (spec.render.width, spec.render.height) == (r["resolution"],) * 2, scene
        assert r["pca"] == f"k{spec.pca.components}" and spec.pca.variance is None, scene


def _agg(scene, episodes, ss, val=9, px=32, pca="k16"):
    first = {"scene": scene, "episodes": episodes, "resolution": px, "pca": pca,
             "cell": f"{scene}/e{episodes}/{px}px/{pca}", "kept_frames": episodes * 200,
             "split_episodes": {"train": episodes - 2 * val, "val": val, "test": val}}
    return {"first": first, "ss": ss, "dad": [0.0] * len(ss), "seeds": list(range(len(ss)))}


def test_the_rule_falls_back_to_the_volume_when_no_cell_is_in_range():
    from benchmarks.video_scale_report import chosen

    aggs = [_agg("a", 20, [50.0], val=3), _agg("a", 60, [500.0]), _agg("a", 120, [400.0]),
            _agg("b", 60, [95.0]), _agg("b", 120, [50.0]), _agg("b", 60, [60.0], px=64),
            _agg("c", 20, [50.0], val=3)]
    picks = chosen(aggs)
    # a: nothing in range -> the smallest with the volume and the split, flagged
    assert picks["a"]["agg"]["first"]["episodes"] == 60 and not picks["a"]["in_range"]
    # b: in range beats smaller out of range; then kept frames before pixels
    assert picks["b"]["agg"]["first"]["resolution"] == 64 and picks["b"]["in_range"]
    # c: the 20-episode cell is in range but has 3-episode splits: nothing qualifies
    assert picks["c"] is None
