"""The video leaderboard pieces on synthetic data: the Fig. 6 curves (distance from the
mean frame), the record's ``video.mean_distance`` and the Table 2 pixel-RMSE columns."""

from types import SimpleNamespace

import numpy as np
import pytest

from dadbench.data.dataset import Dataset
from dadbench.data.video import mean_distance, video_scores
from dadbench.results.reporting.leaderboard import aggregate, leaderboard_rows
from dadbench.results.reporting.table2 import table2_section
from dadbench.results.reporting.video_figures import fig6_blocks, fig6_curves, fig6_mean_distance


def _video_ds(K=6, T=5, k=3, side=4, seed=0) -> Dataset:
    """A dataset shaped like a video task's (no rendering): random frames, an
    orthonormal basis, states the frames' coefficients."""
    rng = np.random.default_rng(seed)
    P = side * side
    frames = rng.integers(0, 256, size=(K, T, side, side), dtype=np.uint8)
    X = frames.reshape(K, T, P) / 255.0
    mean = X.reshape(-1, P).mean(axis=0)
    basis = np.linalg.qr(rng.standard_normal((P, k)))[0].T
    states = (X - mean) @ basis.T
    win = np.stack([np.arange(K), np.zeros(K, dtype=np.int64)], axis=1)
    splits = {"train": np.arange(0, 3), "val": np.array([3]), "test": np.array([4, 5])}
    return Dataset(states=states, obs=states.copy(), splits=splits,
                   meta={"frame_shape": [side, side], "explained_variance": 0.5},
                   extra={"video_mean": mean, "video_basis": basis, "video_frames": frames,
                          "video_window": win})


class _Const:
    """A 'model' whose rollout is ``fill`` after the true x_0."""

    def __init__(self, fill=0.0):
        self.fill = fill

    def simulate(self, truth):
        out = np.full_like(truth, self.fill)
        out[:, 0] = truth[:, 0]
        return SimpleNamespace(states=out)


def test_mean_distance_is_the_norm_of_the_coefficients():
    c = np.zeros((2, 4, 3))
    c[0, :, 0] = [3, 0, 1, 2]
    c[1, :, 1] = [4, 2, 1, 0]
    np.testing.assert_allclose(mean_distance(c), [3.5, 1.0, 1.0, 1.0])
    assert not mean_distance(np.zeros((3, 5, 2))).any()
    c[1, 2, 0] = np.nan  # a diverged window is left out
    np.testing.assert_allclose(mean_distance(c), [3, 0, 1, 2])


def test_video_scores_curves_zero_model_and_truth():
    ds = _video_ds()
    truth = ds.states[ds.splits["test"]]
    v = video_scores(ds, _Const(0.0), SimpleNamespace(simulate=lambda t: SimpleNamespace(
        states=t)))
    cur = v["mean_distance"]
    want = np.linalg.norm(truth, axis=-1).mean(axis=0)
    np.testing.assert_allclose(cur["truth"], want, rtol=1e-5)
    np.testing.assert_allclose(cur["baseline"], want, rtol=1e-5)  # the perfect "model"
    np.testing.assert_allclose(cur["model"][1:], 0.0)  # zeros after x_0: the mean frame
    assert cur["model"][0] == pytest.approx(want[0], rel=1e-5)
    assert v["baseline_pixel_rmse"] == pytest.approx(v["projection_pixel_rmse"])
    assert v["pixel_rmse"] > v["baseline_pixel_rmse"]


def _rec(seed, curves=None, ex=None):
    r = {"config": {"learner": "dad", "base": "rff", "seed": seed, "spec_hash": "x",
                    "trajectories": 6, "task_id": "flag-v0"},
         "task": {"kind": "video"}, "example_rollout": ex or {
             "truth": [[1.0, 0.0]] * 4, "baseline_pred": [[0.5, 0.0]] * 4,
             "pred": [[0.0, 2.0]] * 4}}
    if curves is not None:
        r["video"] = {"mean_distance": curves}
    return r


def test_fig6_curves_average_over_seeds_or_fall_back_to_the_example(tmp_path):
    a = _rec(0, {"truth": [2, 2, 2], "baseline": [2, 1, 0], "model": [2, 2, None]})
    b = _rec(1, {"truth": [4, 4, 4], "baseline": [2, 1, 0], "model": [2, 2, 1]})
    cur, what = fig6_curves([a, b])
    np.testing.assert_allclose(cur["truth"], [3, 3, 3])
    np.testing.assert_allclose(cur["single-step"], [2, 1, 0])
    np.testing.assert_allclose(cur["DaD"], [2, 2, 1])  # the diverged seed is left out
    assert "test windows of 2 seed" in what
    cur, what = fig6_curves([a, _rec(1)])  # one record lacks the curves: examples
    np.testing.assert_allclose(cur["truth"], [1, 1, 1, 1])
    np.testing.assert_allclose(cur["single-step"], [0.5] * 4)
    np.testing.assert_allclose(cur["DaD"], [2, 2, 2, 2])
    assert "example" in what
    p = fig6_mean_distance("flag-v0", [a, b], tmp_path / "f6.png")
    assert p is not None and p.stat().st_size > 1000
    assert fig6_mean_distance("pendulum-v0", [dict(a, task={"kind": "dynamics"})],
                              tmp_path / "g.png") is None


def _fake(learner, seed, test, base_err, video=None):
    r = {"config": {"task_id": "flag-v0", "spec_hash": "x", "learner": learner, "base": "rff",
                    "base_params": {}, "learner_params": {}, "seed": seed,
                    "trajectories": 50},
         "config_hash": f"{learner}{seed}", "created": "2026-01-01T00:00:00+00:00",
         "dataset": {"hash": f"d{seed}"},
         "metrics": {"test": {"nrmse_pct": test, "diverged_fraction": 0.0,
                              "channel_nrmse": {"pc1": test / 100}},
                     "baseline": {"test": {"nrmse_pct": base_err}}},
         "timings": {"fit_seconds": 2.0, "wall_seconds": 3.0}}
    if video is not None:
        r["video"] = {"pixel_rmse": video[0], "baseline_pixel_rmse": video[1]}
    return r


def test_table2_pixel_rmse_columns():
    recs = [_fake("single-step", s, 80.0, 80.0, (0.10 + s / 100, 0.10 + s / 100))
            for s in (0, 1)]
    recs += [_fake("dad", s, 60.0, 80.0, (0.05 + s / 100, 0.2)) for s in (0, 1)]
    rows = leaderboard_rows(recs)
    by = {(r.task, r.learner): r for r in rows}
    assert by[("flag-v0", "single-step")].pixel_rmse == pytest.approx(0.105)
    assert by[("flag-v0", "dad")].pixel_rmse == pytest.approx(0.055)
    assert by[("flag-v0", "dad")].baseline_pixel_rmse == pytest.approx(0.2)
    md = table2_section(by, ["flag-v0"])
    assert "| single-step px | DaD px |" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| flag-v0 |"))
    assert "| 0.1050 | 0.0550 |" in row
    # without single-step records: DaD's iterate 0's pixel RMSE, said so
    md = table2_section({("flag-v0", "dad"): by[("flag-v0", "dad")]}, ["flag-v0"])
    assert "0.2000 (DaD's iterate 0) | 0.0550 |" in md
    # a seed without a video entry (an older record): no mean, a dash
    rows = leaderboard_rows(recs[:1] + [_fake("single-step", 1, 80.0, 80.0)])
    assert rows[0].pixel_rmse is None and aggregate(recs[:1])[0]["pixel_rmse"] is not None
    assert "| — | — |" in table2_section({("flag-v0", "single-step"): rows[0]}, ["flag-v0"])


def test_fig6_uses_dad_over_rff_only_and_its_numbers_are_the_curves():
    """A task with dad over other bases (the flag has sindy's and the ensemble's): Fig. 6
    and its table read only dad over RFF, the paper's base."""
    from dadbench.results.reporting.doc import markdown

    a = _rec(0, {"truth": [2, 2, 2, 2, 2], "baseline": [2, 1, 0.5, 0, 0],
                 "model": [2, 2, 2, 1, 1]})
    b = _rec(1, {"truth": [4, 4, 4, 4, 4], "baseline": [2, 1, 0.5, 0, 0],
                 "model": [2, 2, 2, 3, 3]})
    other = _rec(2, {"truth": [9] * 5, "baseline": [9] * 5, "model": [9] * 5})
    other["config"]["base"] = "ensemble"
    md = markdown(fig6_blocks([a, b, other]))
    # halfway is step 2 of 4: truth 3, single-step 0.5 (17 %), DaD 2 (67 %); last: 0 %, 67 %
    row = next(line for line in md.splitlines() if line.startswith("| flag-v0"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1:3] == ["rff", "test windows of 2 seed(s)"]
    assert cells[3:7] == ["2 of 4", "3.00", "17", "67"]
    assert cells[7:11] == ["4 of 4", "3.00", "0", "67"]
    assert "single-step on 1 of 1 scenes, DaD on 0 of 1" in md
    # without RFF records, one other base, never a mix
    row = next(ln for ln in markdown(fig6_blocks([other])).splitlines()
               if ln.startswith("| flag-v0"))
    assert row.split("|")[2].strip() == "ensemble" and "9.00" in row
