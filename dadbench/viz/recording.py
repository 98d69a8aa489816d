"""A rerun recording (``.rrd``) of true and predicted rollouts: a 3D scene, plots, a layout.

The file opens in the rerun viewer with its own layout (a blueprint is sent with the data;
see :mod:`dadbench.viz.layout` for the entity paths):

* **3D scene.** Each state's body poses (:mod:`dadbench.viz.kinematics`) move the task's
  MJCF geoms (:mod:`dadbench.viz.geometry`). The truth is opaque, each learner a
  translucent ghost in its own colour; the traced path of one point grows with time.
* **Time series.** Per channel: truth against each learner and the per-step error; per
  learner, the running normalized error (:func:`dadbench.model.metrics.running_nrmse_pct`,
  at the last step the trajectory's score).
* **DaD iterations.** For learners with per-iteration predictions, a ``dad_iteration``
  timeline with each iterate's path and error, and a fan of every iterate's predictions.

Timelines: ``time`` (simulation time, seconds), ``step`` (state index) and
``dad_iteration``. Everything time-varying is sent in bulk with ``rerun.send_columns``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from dadbench.arrays import as_inputs
from dadbench.errors import DadbenchError
from dadbench.fileio import atomic_path
from dadbench.model.metrics import running_nrmse_pct, trajectory_nrmse
from dadbench.viz.geometry import drawable_geoms, element_names, geom_archetype, xyzw
from dadbench.viz.hooks import DadIterations
from dadbench.viz.kinematics import body_poses, trace_point
from dadbench.viz.layout import (
    GHOST_ALPHA,
    RESERVED,
    TRUTH,
    TRUTH_COLOR,
    blueprint,
    color,
    eye_controls,
    path_part,
    shades,
    unique_parts,
)
from dadbench.viz.viewer import open_viewer


@dataclass
class RecordingInfo:
    """What :func:`write_recording` wrote.

    Attributes
    ----------
    path : Path
        The ``.rrd`` file.
    bytes : int
        Its size.
    seconds : float
        Time spent writing it.
    trajectories : list of int
        The recorded trajectories' indices.
    learners : list of str
        The learner labels.
    entities : list of str
        Every entity path logged to.
    """

    path: Path
    bytes: int
    seconds: float
    trajectories: list[int]
    learners: list[str]
    entities: list[str]


class SceneLog:
    """Logs to one recording stream and keeps the entity paths logged to.

    Parameters
    ----------
    rec : rerun.RecordingStream
        The stream.
    """

    def __init__(self, rec):
        self.rec = rec
        self.entities: list[str] = []

    def static(self, ent, *arch):
        """Log archetypes ``arch`` to entity ``ent``, static.

        Parameters
        ----------
        ent : str
            Entity path.
        *arch
            rerun archetypes.
        """
        self.rec.log(ent, *arch, static=True)
        self.entities.append(ent)

    def columns(self, ent, idx, cols):
        """Send columns ``cols`` on the indexes ``idx`` to entity ``ent`` (``rerun.send_columns``).

        Parameters
        ----------
        ent : str
            Entity path.
        idx : list
            rerun time columns.
        cols : list
            rerun component columns.
        """
        import rerun as rr  # optional heavy dependency: loaded only to record

        rr.send_columns(ent, indexes=idx, columns=cols, recording=self.rec)
        self.entities.append(ent)


def _check_arrays(task, truth, predictions, trajectory_ids, dad, inputs):
    """The validated ``truth``, predictions, trajectory ids and inputs (``None``: none)."""
    truth = np.asarray(truth, dtype=np.float64)
    if truth.ndim != 3 or task.channels_of(truth.shape[2]) is None:
        raise DadbenchError(f"truth must have shape (N, T, {task.state_dim}), got {truth.shape}")
    if not predictions:
        raise DadbenchError("nothing to record: pass at least one learner's predictions")
    preds = {}
    for name, p in predictions.items():
        if path_part(name) in RESERVED:
            raise DadbenchError(f"learner label {name!r} is reserved: choose another label")
        p = np.asarray(p, dtype=np.float64)
        if p.shape != truth.shape:
            raise DadbenchError(f"predictions of {name!r} have shape {p.shape}, but the truth "
                                f"has {truth.shape}: roll out the same trajectories")
        preds[name] = p
    ids = list(range(len(truth))) if trajectory_ids is None else [int(i) for i in trajectory_ids]
    if len(ids) != len(truth) or len(set(ids)) != len(ids):
        raise DadbenchError(f"trajectory_ids must be {len(truth)} distinct numbers, got {ids}")
    for name, it in (dad or {}).items():
        if name not in preds:
            raise DadbenchError(f"DaD iterations given for {name!r}, which has no predictions")
        if it.states.shape[1:] != truth.shape:
            raise DadbenchError(f"DaD iterations of {name!r} have shape {it.states.shape}, "
                                f"expected (I, {', '.join(map(str, truth.shape))})")
    if inputs is None:
        return truth, preds, ids, None
    N, T, _ = truth.shape
    bad = DadbenchError(f"inputs must have shape ({N}, {T - 1}, {task.n_inputs}), got "
                        f"{np.shape(inputs)}: pass the recorded inputs of the trajectories")
    try:
        u = as_inputs(inputs, (N, T - 1))
    except ValueError:
        raise bad from None
    if (0 if u is None else u.shape[-1]) != task.n_inputs:
        raise bad
    return truth, preds, ids, u


def write_recording(path: str | Path, task, truth: np.ndarray,
                    predictions: Mapping[str, np.ndarray], *,
                    trajectory_ids: Sequence[int] | None = None,
                    dad: Mapping[str, DadIterations] | None = None,
                    dt: float | None = None, spawn: bool = False,
                    application_id: str = "dadbench",
                    recording_name: str | None = None,
                    inputs: np.ndarray | None = None,
                    per_trajectory: Callable | None = None) -> RecordingInfo:
    """Write a rerun recording of true and predicted rollouts to ``path`` (.rrd).

    The file is written atomically (a hidden temporary file, renamed when complete).

    Parameters
    ----------
    path : str or Path
        Output file (its folder is created).
    task : Task
        The task.
    truth : (N, T, d) array
        Clean states of the recorded trajectories.
    predictions : mapping
        Label -> (N, T, d) rollouts from ``truth[:, 0]``.
    trajectory_ids : (N,) sequence of int or None
        The trajectories' indices in the test split (entity names).
    dad : mapping or None
        Label -> :class:`~dadbench.viz.hooks.DadIterations`, for the ``dad_iteration``
        timeline.
    dt : float or None
        Seconds between states (default: the task's ``simulation.dt``).
    spawn : bool
        Open the viewer on the file afterwards; without a display, the file is written and
        a :class:`DadbenchError` says so.
    application_id : str
        rerun's application id.
    recording_name : str or None
        rerun's recording name.
    inputs : (N, T-1, n_u) array or None
        The replayed inputs of a controlled task, logged beside the channels (``None`` for
        an autonomous task).
    per_trajectory : callable or None
        ``hook(log, root, k)`` logging more of recorded trajectory ``k`` (a video task's
        frames, :mod:`dadbench.viz.video_frames`).

    Returns
    -------
    RecordingInfo

    Raises
    ------
    DadbenchError
        ``path`` is a folder (or, with ``spawn``, there is no display).
    """
    import rerun as rr  # optional heavy dependency: loaded only to record

    t0 = time.perf_counter()
    truth, preds, ids, inputs = _check_arrays(task, truth, predictions, trajectory_ids, dad,
                                              inputs)
    dad = dict(dad or {})
    path = Path(path)
    if path.exists() and path.is_dir():
        raise DadbenchError(f"{str(path)!r} is a folder: give a file name ending in .rrd")
    dt = float(task.spec.simulation.dt if dt is None else dt)
    m = task.model
    N, T, _ = truth.shape
    in_names = list(task.input_names) if inputs is not None else []
    in_parts = unique_parts(in_names)
    labels = list(preds)
    who_parts = {TRUTH: TRUTH, **dict(zip(labels, unique_parts(labels), strict=True))}
    colors = {TRUTH: TRUTH_COLOR, **{n: color(i) for i, n in enumerate(labels)}}
    ghost = {TRUTH: TRUTH_COLOR, **{n: color(i, GHOST_ALPHA) for i, n in enumerate(labels)}}
    ch_names = task.channels_of(truth.shape[2])  # [pca] variance: the data chose d
    ch_parts = unique_parts(ch_names)
    body_parts = element_names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody, "body")
    geom_parts = element_names(m, mujoco.mjtObj.mjOBJ_GEOM, m.ngeom, "geom")
    bodies = list(range(1, m.nbody))
    body_geoms = {b: drawable_geoms(m, b) for b in bodies}

    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(application_id, recording_id=None)
        rec.save(tmp)
        log = SceneLog(rec)
        try:
            if recording_name:
                rec.send_recording_name(recording_name)
            log.static("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
            log_world(log, m, geom_parts)
            steps = np.arange(T)
            step_idx = [rr.TimeColumn("step", sequence=steps),
                        rr.TimeColumn("time", duration=steps * dt)]
            _, _, trace_label = trace_point(m)

            # all kinematics at once per "who": (N*T) states
            poses = {TRUTH: body_poses(task, truth.reshape(N * T, -1))}
            for n in labels:
                poses[n] = body_poses(task, preds[n].reshape(N * T, -1))

            for k, tid in enumerate(ids):
                root = f"/traj_{tid}"
                rows = slice(k * T, (k + 1) * T)
                for who in [TRUTH, *labels]:
                    log_scene(log, m, f"{root}/scene", who, who_parts[who], poses[who], rows,
                               body_parts, body_geoms, geom_parts, colors[who], ghost[who],
                               trace_label, step_idx)
                _log_series(log, root, truth[k], [preds[n][k] for n in labels], labels, colors,
                            ch_parts, step_idx)
                if per_trajectory is not None:
                    per_trajectory(log, root, k)
                if inputs is not None:
                    in_idx = [rr.TimeColumn("step", sequence=steps[:-1]),
                              rr.TimeColumn("time", duration=steps[:-1] * dt)]
                    for j, ip in enumerate(in_parts):
                        ent = f"{root}/inputs/{ip}"
                        log.static(ent, rr.SeriesLines(colors=[TRUTH_COLOR],
                                                       names=[f"{in_names[j]} (replayed)"]))
                        log.columns(ent, in_idx, rr.Scalars.columns(scalars=inputs[k, :, j]))
                for n in labels:
                    ent = f"{root}/nrmse/{who_parts[n]}"
                    log.static(ent, rr.SeriesLines(colors=[colors[n]], names=[f"{n} (%)"]))
                    log.columns(ent, step_idx, rr.Scalars.columns(
                        scalars=running_nrmse_pct(preds[n][k], truth[k])))
                if dad:
                    log.static(f"{root}/dad/truth_path", rr.LineStrips3D(
                        [poses[TRUTH].trace[rows]], colors=[TRUTH_COLOR], radii=[0.006]))
                for n, it in dad.items():
                    _log_dad(log, f"{root}/dad/{who_parts[n]}", task, it, k, truth[k],
                             colors[n], n, ch_parts, step_idx)

            radius = max([float(m.geom_rbound[g]) for b in bodies for g in body_geoms[b]],
                         default=0.0)
            eyes = {tid: eye_controls(poses[TRUTH], slice(k * T, (k + 1) * T), radius)
                    for k, tid in enumerate(ids)}
            rec.send_blueprint(blueprint(ids, labels, who_parts, ch_names, ch_parts, dad, eyes,
                                         in_names, in_parts))
            rec.flush()
        finally:
            rec.disconnect()
    info = RecordingInfo(path=path, bytes=path.stat().st_size,
                         seconds=time.perf_counter() - t0, trajectories=ids, learners=labels,
                         entities=log.entities)
    if spawn:
        open_viewer(path)
    return info


def _log_geoms(log: SceneLog, m, ent: str, geoms, geom_parts, rgba) -> None:
    """Static geom primitives under ``ent``, each at its pose in the parent's frame."""
    import rerun as rr  # optional heavy dependency: loaded only to record

    for g in geoms:
        arch = geom_archetype(m, g, rgba)
        if arch is not None:
            log.static(f"{ent}/{geom_parts[g]}", rr.Transform3D(
                translation=m.geom_pos[g], quaternion=xyzw(m.geom_quat[g])), arch)


def log_scene(log: SceneLog, m, root, who, wp, P, rows, body_parts, body_geoms, geom_parts,
               rgba, ghost_rgba, trace_label, step_idx) -> None:
    """One source's bodies (a pose per step, static geoms) and its traced path.

    Parameters
    ----------
    log : SceneLog
        The recording.
    m : mujoco.MjModel
        The task's model.
    root : str
        The entity path of the scene (``/traj_<k>/scene``).
    who : str
        The source's label (``truth`` or a learner).
    wp : str
        Its entity-path part.
    P : Poses
        The body poses of every step.
    rows : slice or index
        The rows of ``P`` that are this source's trajectory.
    body_parts : dict
        Body id -> entity-path part.
    body_geoms : dict
        Body id -> its drawn geoms.
    geom_parts : dict
        Geom id -> entity-path part.
    rgba : tuple of int
        The traced path's colour.
    ghost_rgba : tuple of int
        The geoms' colour (opaque for the truth, a translucent ghost for a learner).
    trace_label : str
        What the traced point is.
    step_idx : list
        rerun's time columns of the steps.
    """
    import rerun as rr  # optional heavy dependency: loaded only to record

    for b, geoms in body_geoms.items():
        ent = f"{root}/{wp}/{body_parts[b]}"
        log.columns(ent, step_idx, rr.Transform3D.columns(
            translation=P.xpos[rows, b], quaternion=xyzw(P.xquat[rows, b])))
        _log_geoms(log, m, ent, geoms, geom_parts, ghost_rgba)
    tr = P.trace[rows]
    ent = f"{root}/trace/{wp}"
    log.static(ent, rr.LineStrips3D.from_fields(
        colors=[rgba], radii=[0.006 if who == TRUTH else 0.004],
        labels=[f"{who}: {trace_label}"], show_labels=False))
    log.columns(ent, step_idx, rr.LineStrips3D.columns(
        strips=[tr[: t + 1] for t in range(len(tr))]))


def log_world(log: SceneLog, m, geom_parts) -> None:
    """The world body's geoms; planes drawn translucent.

    Parameters
    ----------
    log : SceneLog
        The recording.
    m : mujoco.MjModel
        The task's model.
    geom_parts : dict
        Geom id -> entity-path part.
    """
    for g in drawable_geoms(m, 0):
        rgba = tuple(int(round(255 * c)) for c in m.geom_rgba[g])
        if int(m.geom_type[g]) == mujoco.mjtGeom.mjGEOM_PLANE:
            rgba = (*rgba[:3], min(rgba[3], 90))
        _log_geoms(log, m, "/world", [g], geom_parts, rgba)


def _log_series(log: SceneLog, root, truth_k, preds_k, labels, colors, ch_parts,
                step_idx) -> None:
    """Per channel, one entity with a series per source, and one of the per-step errors."""
    import rerun as rr  # optional heavy dependency: loaded only to record

    vals = np.stack([truth_k, *preds_k], axis=-1)  # T, d, 1+L
    for c, cp in enumerate(ch_parts):
        ent = f"{root}/series/{cp}"
        log.static(ent, rr.SeriesLines(colors=[colors[w] for w in (TRUTH, *labels)],
                                       names=[TRUTH, *labels]))
        log.columns(ent, step_idx, _multi(vals[:, c]))
        ent = f"{root}/error/{cp}"
        log.static(ent, rr.SeriesLines(colors=[colors[n] for n in labels],
                                       names=[f"{n} - truth" for n in labels]))
        log.columns(ent, step_idx, _multi(vals[:, c, 1:] - vals[:, c, :1]))


def _log_dad(log: SceneLog, root, task, it: DadIterations, k, truth_k, rgba, label, ch_parts,
             step_idx) -> None:
    """One learner's iterates on trajectory ``k``: paths, errors and a fan of predictions."""
    import rerun as rr  # optional heavy dependency: loaded only to record

    n_it = len(it.iterations)
    T = truth_k.shape[0]
    iters = np.asarray(it.iterations, dtype=np.int64)
    idx = [rr.TimeColumn("dad_iteration", sequence=iters)]
    S = it.states[:, k]  # (n_it, T, d)
    P = body_poses(task, S.reshape(n_it * T, -1))
    strips = [P.trace[j * T:(j + 1) * T] for j in range(n_it)]
    fade = shades(rgba, n_it)
    # every iterate's path, faint and static (visible on any timeline) ...
    log.static(f"{root}/all_paths", rr.LineStrips3D(strips, colors=[(*c, 90) for c in fade],
                                                    radii=[0.002]))
    # ... and the current one, thick, on the dad_iteration timeline
    ent = f"{root}/path"
    log.static(ent, rr.LineStrips3D.from_fields(colors=[rgba], radii=[0.006]))
    log.columns(ent, idx, rr.LineStrips3D.columns(strips=strips))
    # per-iteration error of this trajectory, plus the learner's own train/val error
    err = 100.0 * trajectory_nrmse(S, np.broadcast_to(truth_k, S.shape))
    ent = f"{root}/nrmse"
    log.static(ent, rr.SeriesLines(colors=[rgba], names=[f"{label}: this trajectory (%)"]))
    log.columns(ent, idx, rr.Scalars.columns(scalars=err))
    log.static(f"{root}/error_bars", rr.BarChart(err, abscissa=iters, color=rgba))
    hist = {int(h["iteration"]): h for h in it.history if "iteration" in h}
    for key, shade in (("train_nrmse_pct", 0.45), ("val_nrmse_pct", 0.75)):
        vals = [(i, hist[i][key]) for i in iters.tolist() if i in hist and key in hist[i]]
        if vals:
            ent = f"{root}/{key}"
            log.static(ent, rr.SeriesLines(colors=[tuple(int(c * shade) for c in rgba[:3])],
                                           names=[f"{label}: {key.split('_')[0]} mean (%)"]))
            log.columns(ent, [rr.TimeColumn("dad_iteration", sequence=[v[0] for v in vals])],
                        rr.Scalars.columns(scalars=np.array([v[1] for v in vals], dtype=float)))
    if it.best is not None:
        log.static(f"{root}/best", rr.TextDocument(f"{label} returns iteration {it.best} "
                                                   "(lowest validation error)"))
    # a fan of curves per channel on the step timeline: the truth, then iterate j in a
    # shade from grey toward `rgba`; the returned iterate drawn thicker
    fan, names, widths = [TRUTH_COLOR], [TRUTH], [2.0]
    for j, itn in enumerate(iters.tolist()):
        fan.append(fade[j])
        best = it.best is not None and itn == it.best
        names.append(f"iteration {itn}" + (" (returned)" if best else ""))
        widths.append(3.0 if best else 1.0)
    vals = np.concatenate([truth_k[:, None, :], np.moveaxis(S, 0, 1)], axis=1)  # T, 1+I, d
    for c, cp in enumerate(ch_parts):
        ent = f"{root}/iterates/{cp}"
        log.static(ent, rr.SeriesLines(colors=fan, names=names, widths=widths))
        log.columns(ent, step_idx, _multi(vals[:, :, c]))


def _multi(values: np.ndarray):
    """Scalars columns with ``values.shape[1]`` instances (series) per row: (T, n)."""
    import rerun as rr  # optional heavy dependency: loaded only to record

    T, n = values.shape
    return rr.Scalars.columns(scalars=np.ascontiguousarray(values).ravel()).partition([n] * T)
