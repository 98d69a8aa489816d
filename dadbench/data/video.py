"""Video-texture datasets: rendered frames -> PCA coefficients -> windows, split by episode.

:func:`generate_video` renders ``E`` continuous episodes
(:func:`~dadbench.sim.render.simulate_episodes`), draws the train / val / test split
*over episodes*, fits PCA on the training episodes' frames only, and cuts every episode
into windows of ``windows.steps`` kept frames (``stride`` apart). A window never
straddles two splits: all windows of an episode share its split.

The dataset's states are the PCA coefficients (K windows, T steps, k components; with
``[pca] variance`` the fewest components reaching that share on the training frames,
:func:`components_for`, and ``meta["channels"]`` names them). Its
``extra`` arrays keep what is needed to look at frames again, compactly:

``video_mean`` (P,) and ``video_basis`` (k, P)   the PCA (pixels scaled to [0, 1])
``video_frames`` (E, N, H, W[, 3]) uint8          every kept frame
``video_qpos`` (E, N, nq) float64                 the physics state of every kept frame
``video_window`` (K, 2) int64                     each window's (episode, first frame)

:func:`frames_of` reconstructs frames from coefficients (the Fig. 3 analogue and the
recordings), :func:`pixel_rmse` scores predicted frames against the rendered ones and
:func:`mean_distance` measures how far they stay from the mean frame (Fig. 6).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from threadpoolctl import threadpool_limits

import dadbench.seeding as seeding
from dadbench.data.dataset import Dataset, make_splits
from dadbench.errors import DadbenchError
from dadbench.sim.render import simulate_episodes

if TYPE_CHECKING:
    from dadbench.tasks.video_spec import VideoTask

#: Bump when video generation changes in a way that alters datasets.
VIDEO_GENERATOR_VERSION = 1


def plan(task: VideoTask, trajectories: int | None = None) -> tuple[int, int, int]:
    """``(episodes E, kept frames per episode N, windows K)`` for ``trajectories`` windows.

    :meth:`~dadbench.tasks.video_spec.VideoTask.episode_plan`, which the cost bound of
    :mod:`dadbench.budget` reads too.

    Parameters
    ----------
    task : VideoTask
        The task.
    trajectories : int or None
        Windows wanted.

    Returns
    -------
    tuple of int
    """
    return task.episode_plan(trajectories)


def window_index(E: int, N: int, T: int, stride: int, K: int) -> np.ndarray:
    """``(episode, start)`` of the windows, taken round-robin over episodes.

    So every episode has one once ``K >= E``; sorted by episode then start.

    Parameters
    ----------
    E : int
        Episodes.
    N : int
        Kept frames per episode.
    T : int
        Window length.
    stride : int
        Frames between window starts.
    K : int
        Windows.

    Returns
    -------
    (K, 2) int array

    Raises
    ------
    DadbenchError
        More windows than fit.
    """
    starts = range(0, N - T + 1, stride)
    allw = [(e, st) for st in starts for e in range(E)]
    if K > len(allw):
        raise DadbenchError(f"{K} windows asked for, {len(allw)} fit in {E} episodes: "
                            "ask for fewer trajectories")
    return np.array(sorted(allw[:K]), dtype=np.int64).reshape(K, 2)


def fit_pca(X: np.ndarray, k: int, *, where: str = "task",
            variance: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """PCA of the rows of ``X``: a mean and orthonormal basis rows.

    Each component's sign is fixed so that its largest-magnitude entry is positive. With
    ``variance``, ``k`` is the most: the basis has the fewest components whose explained
    share of the variance of ``X`` is at least ``variance`` (:func:`components_for`).

    Parameters
    ----------
    X : (n, P) array
        Rows.
    k : int
        Components (the most, with ``variance``).
    where : str
        Names the task in errors.
    variance : float or None
        The share of variance to keep.

    Returns
    -------
    mean : (P,) array
    basis : (k, P) array

    Raises
    ------
    DadbenchError
        More components than the data allow.
    """
    n, P = X.shape
    if k > min(n, P):
        raise DadbenchError(f"{where}: key 'pca.components' = {k} is more than the "
                            f"{n} training frames or {P} pixels allow: lower it")
    mean = X.mean(axis=0)
    _, sv, vt = np.linalg.svd(X - mean, full_matrices=False)
    if variance is not None:
        k = components_for(sv, k, variance, where=where)
    basis = vt[:k]
    sign = np.sign(basis[np.arange(k), np.abs(basis).argmax(axis=1)])
    return mean, basis * sign[:, None]


def components_for(sv: np.ndarray, most: int, variance: float, *,
                   where: str = "task") -> int:
    """The fewest leading components (at most ``most``) reaching a share of the variance.

    The share comes from the singular values ``sv`` of the centred data.

    Parameters
    ----------
    sv : array
        Singular values.
    most : int
        Most components.
    variance : float
        The share, in (0, 1].
    where : str
        Names the task in errors.

    Returns
    -------
    int

    Raises
    ------
    DadbenchError
        A share outside (0, 1], or one that ``most`` components do not reach.
    """
    v = float(variance)
    if not (math.isfinite(v) and 0 < v <= 1):
        raise DadbenchError(f"{where}: key 'pca.variance' = {variance!r} is not a share in "
                            "(0, 1]: give e.g. 0.95")
    e = np.asarray(sv, dtype=np.float64) ** 2
    total = float(e.sum())
    share = np.cumsum(e) / total if total > 0 else np.ones_like(e)
    k = int(np.searchsorted(share, v - 1e-12)) + 1  # share is non-decreasing
    if k > most:
        raise DadbenchError(
            f"{where}: key 'pca.variance' = {v:g}: the {most} components of "
            f"'pca.components' explain only {share[most - 1]:.4g} of the training frames' "
            "variance: lower pca.variance or raise pca.components")
    return k


def generate_video(task: VideoTask, *, seed: int, trajectories: int | None = None,
                   progress=None) -> Dataset:
    """A video task's dataset: states (K, T, k) PCA coefficients of windows.

    Parameters
    ----------
    task : VideoTask
        The task.
    seed : int
        The dataset seed.
    trajectories : int, optional
        The number of windows K (default: all windows of the task's episodes).
    progress : callable or None
        Progress callback.

    Returns
    -------
    Dataset

    Raises
    ------
    DadbenchError
        A split without a window.
    """
    E, N, _ = plan(task, trajectories)
    frames, qpos = simulate_episodes(task, E, N, seed=seed, progress=progress)
    return dataset_from_frames(task, frames, qpos, seed=seed, trajectories=trajectories)


def dataset_from_frames(task: VideoTask, frames: np.ndarray, qpos: np.ndarray, *,
                        seed: int, trajectories: int | None = None) -> Dataset:
    """A video task's dataset from frames already rendered.

    :func:`generate_video` after its stepping and rendering: the split over episodes, the
    PCA and the windows.

    Parameters
    ----------
    task : VideoTask
        The task; its ``[pca]``, ``[windows]`` and ``[split]`` may differ from those of
        the task that rendered the frames (a study sharing one rendering between PCA
        settings), its scene, ``[render]``, ``[frames]`` and ``[episodes]`` not.
    frames : (E, N, H, W) or (E, N, H, W, 3) uint8 array
        The kept frames, as :func:`~dadbench.sim.render.simulate_episodes` returns them
        for ``task`` and ``seed`` (a dataset's ``extra["video_frames"]``).
    qpos : (E, N, nq) array
        Their physics states (``extra["video_qpos"]``).
    seed : int
        The dataset seed (it draws the split): the seed the frames were rendered with.
    trajectories : int, optional
        The number of windows K (default: all windows of the task's episodes).

    Returns
    -------
    Dataset
        Equal to ``generate_video(task, seed=seed, trajectories=trajectories)`` when the
        frames are that seed's (tested).

    Raises
    ------
    DadbenchError
        Frames of another episode count, length or frame size than the task plans, or a
        split without a window.

    Notes
    -----
    The PCA and the projection run on one BLAS thread whatever the caller's limit: with
    two, OpenBLAS rounds the SVD differently (states differ by ~1e-16, tested), so the
    cached dataset of a (task, seed) would depend on which command made it (``dadbench
    run`` pins its ``--blas-threads``, a sweep's driver pinned nothing).
    """
    with threadpool_limits(limits=1):
        return _dataset_from_frames(task, frames, qpos, seed=seed, trajectories=trajectories)


def _dataset_from_frames(task: VideoTask, frames: np.ndarray, qpos: np.ndarray, *,
                         seed: int, trajectories: int | None) -> Dataset:
    s = task.spec
    E, N, K = plan(task, trajectories)
    T, k = s.windows.steps, s.pca.components
    want = (E, N, *task.frame_shape)
    if tuple(frames.shape) != want or tuple(qpos.shape[:2]) != (E, N):
        raise DadbenchError(f"{task.path}: frames of shape {tuple(frames.shape)} given, the "
                            f"task renders {want} (episodes, kept frames, pixels): render "
                            "them with the same [render], [frames] and [episodes]")
    split_rng = seeding.rng(seed, "video", "split")
    ep_split = make_splits(E, s.split, split_rng)
    X = frames.reshape(E, N, -1).astype(np.float64) / 255.0
    mean, basis = fit_pca(X[ep_split["train"]].reshape(-1, X.shape[-1]), k,
                          where=str(task.path), variance=s.pca.variance)
    k = basis.shape[0]  # [pca] variance: the data chose k <= components
    coeffs = (X - mean) @ basis.T  # (E, N, k)
    win = window_index(E, N, T, s.stride, K)
    states = np.stack([coeffs[e, st:st + T] for e, st in win])
    of_ep = {int(e): name for name, eps in ep_split.items() for e in eps}
    splits = {name: np.flatnonzero([of_ep[int(e)] == name for e in win[:, 0]])
              for name in ep_split}
    for name, idx in splits.items():
        if idx.size == 0:
            raise DadbenchError(f"{task.path}: split {name!r} has no window: ask for at "
                                f"least {E} trajectories or more episodes")
    meta = {
        "task_id": task.id, "spec_hash": task.spec_hash, "seed": int(seed),
        "trajectories": K, "steps": T, "dt": s.dt, "channels": task.channel_names[:k],
        "generator_version": VIDEO_GENERATOR_VERSION, "mujoco_version": mujoco.__version__,
        "sensor_noise": 0.0, "process_noise": 0.0, "controller": {"type": "none"},
        "kind": "video", "episodes": E, "frames_per_episode": N,
        "episode_split": {n: v.tolist() for n, v in ep_split.items()},
        "frame_shape": list(task.frame_shape),
        "explained_variance": float(_explained(X[ep_split["train"]], mean, basis)),
    }
    if s.pca.variance is not None:  # only then: the bundled scenes' datasets are unchanged
        meta["pca_variance"] = float(s.pca.variance)
    extra = {"video_mean": mean, "video_basis": basis, "video_frames": frames,
             "video_qpos": qpos, "video_window": win}
    return Dataset(states=states, obs=states.copy(), splits=splits, meta=meta, extra=extra)


def _explained(X: np.ndarray, mean: np.ndarray, basis: np.ndarray) -> float:
    Xc = X.reshape(-1, X.shape[-1]) - mean
    total = float(np.sum(Xc * Xc))
    return float(np.sum((Xc @ basis.T) ** 2)) / total if total > 0 else 1.0


def frames_of(ds: Dataset, coeffs: np.ndarray) -> np.ndarray:
    """Frames in [0, 1] reconstructed from coefficients.

    Parameters
    ----------
    ds : Dataset
        A video dataset (its PCA).
    coeffs : (..., k) array
        Coefficients.

    Returns
    -------
    (..., H, W) or (..., H, W, 3) array
    """
    mean, basis = ds.extra["video_mean"], ds.extra["video_basis"]
    flat = np.clip(mean + np.asarray(coeffs) @ basis, 0.0, 1.0)
    return flat.reshape(*np.shape(coeffs)[:-1], *ds.meta["frame_shape"])


def true_frames(ds: Dataset, windows: np.ndarray) -> np.ndarray:
    """The rendered frames in [0, 1] of windows ``windows`` (indices).

    Parameters
    ----------
    ds : Dataset
        A video dataset.
    windows : (n,) int array
        Window indices.

    Returns
    -------
    (n, T, H, W) or (n, T, H, W, 3) array
    """
    win, T = ds.extra["video_window"][windows], ds.states.shape[1]
    fr = ds.extra["video_frames"]
    return np.stack([fr[e, st:st + T] for e, st in win]).astype(np.float64) / 255.0


def pixel_rmse(ds: Dataset, windows: np.ndarray, pred: np.ndarray) -> float:
    """RMSE over pixels of frames reconstructed from predicted coefficients, steps 1..T-1.

    Intensities in [0, 1], against the rendered frames.

    Parameters
    ----------
    ds : Dataset
        A video dataset.
    windows : (n,) int array
        Window indices.
    pred : (n, T, k) array
        Predicted coefficients.

    Returns
    -------
    float
    """
    truth = true_frames(ds, windows)[:, 1:]
    guess = frames_of(ds, pred[:, 1:])
    return float(np.sqrt(np.mean((guess - truth) ** 2)))


def mean_distance(coeffs: np.ndarray) -> np.ndarray:
    """The distance of frames from the PCA mean frame at each step, mean over windows.

    ``||c_t||`` of coefficients ``coeffs``, the L2 distance in pixels (the basis is
    orthonormal) of the reconstruction before clipping. A rollout that decays to the mean
    frame (the paper's Fig. 6) falls to zero; non-finite windows are left out.

    Parameters
    ----------
    coeffs : (n, T, k) array
        Coefficients.

    Returns
    -------
    (T,) array
    """
    d = np.linalg.norm(np.asarray(coeffs, dtype=np.float64), axis=-1)  # (n, T)
    d = d.reshape(-1, d.shape[-1])
    ok = np.all(np.isfinite(d), axis=1)
    return d[ok].mean(axis=0) if ok.any() else np.full(d.shape[-1], np.nan)


def video_scores(ds: Dataset, model, baseline) -> dict:
    """The record's ``video`` entry, from rollouts of ``model`` and ``baseline``.

    Pixel RMSE of the test frames reconstructed from the rollouts (anything with
    ``simulate(x0s).states``), the PCA's own share of explained variance, and each
    rollout's :func:`mean_distance` against the step (``mean_distance``: ``truth``,
    ``model``, ``baseline``).

    Parameters
    ----------
    ds : Dataset
        A video dataset.
    model : DynamicsModel or alike
        The learned model.
    baseline : DynamicsModel or alike
        The single-step baseline.

    Returns
    -------
    dict
    """
    idx = ds.splits["test"]
    truth = ds.states[idx]
    pred, base = model.simulate(truth).states, baseline.simulate(truth).states
    curves = {n: [float(f"{v:.6g}") for v in mean_distance(c)]
              for n, c in (("truth", truth), ("model", pred), ("baseline", base))}
    return {"pixel_rmse": pixel_rmse(ds, idx, pred),
            "baseline_pixel_rmse": pixel_rmse(ds, idx, base),
            "projection_pixel_rmse": pixel_rmse(ds, idx, truth),
            "explained_variance": ds.meta.get("explained_variance"),
            "mean_distance": curves}
