"""Rerun recordings of true and predicted rollouts: a 3D scene from the task's MJCF, plus plots.

:func:`write_recording` writes one ``.rrd`` file (no display needed) that opens in the rerun
viewer with a sensible layout (a blueprint is sent with the data):

* **3D scene.** Each recorded state is mapped back to joint positions through the task's
  observation channels (:meth:`~dadbench.tasks.channels.Channel.write_qpos`: cos/sin to an angle
  with ``atan2``, quaternions normalized, unobserved joints at ``qpos0``), and
  ``mujoco.mj_kinematics`` gives the body poses. Every body is an entity with a
  time-varying :class:`rerun.Transform3D` (its world pose); its geoms are static children
  drawn as rerun primitives (capsules, boxes, spheres, cylinders, ellipsoids, meshes).
  The truth is drawn opaque in one colour, each learner as a translucent ghost in its own
  colour. The traced path of one point (a site named ``trace`` or ``tip``, else the
  centre of mass of the first free body, else of the first body) grows with time.
* **Time series.** Per channel: truth against each learner, the per-step error
  (prediction minus truth) and, per learner, the running normalized error
  ``100 * sqrt(sum_{s<=t} |x_hat_s - x_s|^2 / sum_{s<=t} |x_s|^2)`` (the paper's metric
  up to step t; at the last step it equals the trajectory's score).
* **DaD iterations.** For learners with per-iteration predictions, a ``dad_iteration``
  timeline: scrubbing it shows the predicted path of the same test trajectory for each
  iterate (0 = single-step), with the trajectory's error per iteration; the per-channel
  predictions of every iterate are also drawn as a fan of curves on the step timeline.

Timelines: ``time`` (simulation time, seconds), ``step`` (state index) and
``dad_iteration``. Everything time-varying is sent in bulk with :func:`rerun.send_columns`.

Entity layout (``<k>`` is the trajectory's index in the test split, ``<who>`` is
``truth`` or a learner label, ``<ch>`` a channel name made path-safe)::

    /world/<geom>                             static world geoms (floor, rails, ...)
    /traj_<k>/scene/<who>/<body>              body pose (Transform3D), per step
    /traj_<k>/scene/<who>/<body>/<geom>       geom primitive (static)
    /traj_<k>/scene/trace/<who>               traced path (LineStrips3D), per step
    /traj_<k>/series/<ch>                     channel value (Scalars), one series per
                                              source: truth, then each learner
    /traj_<k>/error/<ch>                      prediction - truth, one series per learner
    /traj_<k>/nrmse/<learner>                 running normalized error in % (Scalars)
    /traj_<k>/inputs/<u>                      a controlled task's replayed input u_t
                                              (Scalars, steps 0..T-2; absent when n_u = 0)
    /traj_<k>/dad/<learner>/path              predicted path per dad_iteration
    /traj_<k>/dad/<learner>/all_paths         every iterate's path (static, faint)
    /traj_<k>/dad/<learner>/nrmse             trajectory error per dad_iteration
    /traj_<k>/dad/<learner>/error_bars        the same as a bar chart (static)
    /traj_<k>/dad/<learner>/iterates/<ch>     truth, then every iterate (Scalars, step)
    /traj_<k>/dad/truth_path                  the true path (static)
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from dadbench.errors import DadbenchError
from dadbench.model.metrics import running_nrmse_pct

TRUTH = "truth"
#: The truth's colour (opaque); visible on the viewer's light and dark themes.
TRUTH_COLOR = (31, 100, 190, 255)
#: Learner colours, in order; ghosts use them with :data:`GHOST_ALPHA`.
PALETTE = [(255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (188, 189, 34), (23, 190, 207)]
GHOST_ALPHA = 110
#: MuJoCo's viewer shows geom groups 0-2 by default; higher groups are usually collision
#: geometry.
VISIBLE_GROUPS = 3
#: Test trajectories recorded when none are chosen.
DEFAULT_TRAJECTORIES = 3
_RESERVED = {TRUTH, "trace", "world"}


def has_display() -> bool:
    """Whether a viewer window can open here (macOS / Windows, or X11 / Wayland set)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def path_part(name: str) -> str:
    """``name`` as one entity-path part: ``cos(hinge)`` -> ``cos_hinge``."""
    s = re.sub(r"[^A-Za-z0-9_\-]+", "_", str(name)).strip("_")
    return s or "_"


def _dedupe(items: Sequence[str], sep: str) -> list[str]:
    """Make repeated strings unique by numbering the repeats: a, a{sep}1, a{sep}2."""
    out, seen = [], {}
    for it in items:
        if it in seen:
            seen[it] += 1
            it = f"{it}{sep}{seen[it]}"
        else:
            seen[it] = 0
        out.append(it)
    return out


def _unique_parts(names: Sequence[str]) -> list[str]:
    return _dedupe([path_part(n) for n in names], "_")


# -- kinematics ------------------------------------------------------------------------


def _channel_slices(task) -> list[tuple[object, slice]]:
    out, off = [], 0
    for ch in task.channels:
        out.append((ch, slice(off, off + ch.dim)))
        off += ch.dim
    return out


def states_to_qpos(task, states: np.ndarray) -> np.ndarray:
    """Joint positions implied by state vectors, through each channel's ``write_qpos``.

    Parameters
    ----------
    states : (n, d) state vectors in the task's channel layout

    Returns
    -------
    (n, nq) qpos; joints no channel determines stay at ``model.qpos0``.
    """
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != task.state_dim:
        raise DadbenchError(f"states must have shape (n, {task.state_dim}) for task "
                            f"{task.id}, got {states.shape}")
    qpos = np.tile(task.model.qpos0, (len(states), 1))
    for ch, sl in _channel_slices(task):
        ch.write_qpos(states[:, sl], qpos)
    return qpos


def trace_point(model: mujoco.MjModel) -> tuple[str, int, str]:
    """The point whose path is traced: ``(kind, id, label)``, kind ``"site"`` or ``"com"``.

    A site named ``trace`` or ``tip`` wins; else the centre of mass of the subtree of the
    first body with a free joint (a floating body, e.g. the helicopter); else of body 1.
    """
    for name in ("trace", "tip"):
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid >= 0:
            return "site", int(sid), f"site {name!r}"
    free = int(mujoco.mjtJoint.mjJNT_FREE)
    for j in range(model.njnt):
        if int(model.jnt_type[j]) == free:
            b = int(model.jnt_bodyid[j])
            return "com", b, f"centre of mass of {model.body(b).name or f'body {b}'!r}"
    b = 1 if model.nbody > 1 else 0
    return "com", b, f"centre of mass of {model.body(b).name or f'body {b}'!r}"


@dataclass
class Poses:
    """Body poses of a batch of states.

    Attributes
    ----------
    xpos : (n, nbody, 3) world positions (``data.xpos``)
    xquat : (n, nbody, 4) world orientations, (w, x, y, z) (``data.xquat``)
    trace : (n, 3) the traced point (see :func:`trace_point`)
    """

    xpos: np.ndarray
    xquat: np.ndarray
    trace: np.ndarray


def body_poses(task, states: np.ndarray) -> Poses:
    """Run ``mj_kinematics`` on every state (n, d) and collect body poses and the trace."""
    m = task.model
    qpos = states_to_qpos(task, states)
    d = mujoco.MjData(m)
    n = len(qpos)
    xpos = np.empty((n, m.nbody, 3))
    xquat = np.empty((n, m.nbody, 4))
    trace = np.empty((n, 3))
    kind, tid, _ = trace_point(m)
    for i in range(n):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(m, d)
        xpos[i] = d.xpos
        xquat[i] = d.xquat
        if kind == "site":
            trace[i] = d.site_xpos[tid]
        else:
            mujoco.mj_comPos(m, d)
            trace[i] = d.subtree_com[tid]
    return Poses(xpos=xpos, xquat=xquat, trace=trace)


# -- geometry --------------------------------------------------------------------------


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    return np.asarray(q_wxyz)[..., [1, 2, 3, 0]]


def geom_archetype(model: mujoco.MjModel, g: int, color):
    """The rerun primitive for geom ``g`` in its own frame, or ``None`` if not drawable."""
    import rerun as rr

    t = int(model.geom_type[g])
    size = model.geom_size[g]
    G = mujoco.mjtGeom
    col = [tuple(int(c) for c in color)]
    if t == G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=col, fill_mode="solid")
    if t == G.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size[:3]], colors=col, fill_mode="solid")
    if t == G.mjGEOM_CAPSULE:
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                             translations=[[0, 0, -size[1]]], colors=col)
    if t == G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[[0, 0, 0]],
                              colors=col, fill_mode="solid")
    if t == G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size[:3]], colors=col, fill_mode="solid")
    if t == G.mjGEOM_PLANE:
        hx = size[0] if size[0] > 0 else 5.0
        hy = size[1] if size[1] > 0 else 5.0
        return rr.Boxes3D(half_sizes=[[hx, hy, 0.002]], centers=[[0, 0, -0.002]], colors=col,
                          fill_mode="solid")
    if t == G.mjGEOM_MESH:
        mid = int(model.geom_dataid[g])
        if mid < 0:
            return None
        va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        fa, fn = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
        return rr.Mesh3D(vertex_positions=model.mesh_vert[va:va + vn],
                         triangle_indices=model.mesh_face[fa:fa + fn], albedo_factor=col[0])
    return None  # hfield, sdf, ...: not drawn


def _drawable_geoms(model: mujoco.MjModel, body: int) -> list[int]:
    out = []
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) != body:
            continue
        if int(model.geom_group[g]) >= VISIBLE_GROUPS or model.geom_rgba[g][3] <= 0:
            continue
        if int(model.geom_type[g]) in (mujoco.mjtGeom.mjGEOM_HFIELD, mujoco.mjtGeom.mjGEOM_SDF):
            continue
        out.append(g)
    return out


def _names(model, kind, n, prefix) -> list[str]:
    raw = [mujoco.mj_id2name(model, kind, i) or f"{prefix}{i}" for i in range(n)]
    return _unique_parts(raw)


# -- recording -------------------------------------------------------------------------


@dataclass
class DadIterations:
    """Per-iteration predictions of one iterative learner on the recorded trajectories.

    Attributes
    ----------
    iterations : (I,) iteration numbers (0 = single-step)
    states : (I, N, T, d) each iterate's rollout of the N recorded trajectories
    best : the returned iteration, or ``None``
    history : the learner's ``history_`` (train / val error per iteration), optional
    """

    iterations: np.ndarray
    states: np.ndarray
    best: int | None = None
    history: list = field(default_factory=list)


class IterationRecorder:
    """Collects a learner's iterates during ``fit`` (pass as ``on_iteration=``).

    DaD calls ``recorder(iteration, model)`` after each iteration; the model may be
    updated in place afterwards, so a deep copy is kept. Call :meth:`rollouts` afterwards.
    """

    def __init__(self):
        self.models: list[tuple[int, object]] = []

    def __call__(self, iteration: int, model) -> None:
        import copy

        self.models.append((int(iteration), copy.deepcopy(model)))

    def rollouts(self, truth: np.ndarray, *, inputs: np.ndarray | None = None,
                 best: int | None = None, history=None) -> DadIterations | None:
        """Roll every kept iterate out on ``truth`` (N, T, d) from its true start,
        replaying ``inputs`` (N, T-1, n_u) for a controlled task."""
        if not self.models:
            return None
        states = np.stack([m.simulate(truth, inputs).states for _, m in self.models])
        return DadIterations(iterations=np.array([i for i, _ in self.models]), states=states,
                             best=best, history=list(history or []))


class FitCollector:
    """An ``on_fitted=`` hook for :func:`dadbench.results.runner.run_experiment`: keeps the run's
    task, dataset, fitted learner and baseline in :attr:`got`."""

    def __init__(self):
        self.got: dict = {}

    def __call__(self, **kw) -> None:
        self.got.update(kw)


def _color(i: int, alpha: int = 255) -> tuple[int, int, int, int]:
    r, g, b = PALETTE[i % len(PALETTE)]
    return (r, g, b, alpha)


@dataclass
class RecordingInfo:
    path: Path
    bytes: int
    seconds: float
    trajectories: list[int]
    learners: list[str]
    entities: list[str]


def _check_inputs(task, truth, predictions, trajectory_ids, dad):
    truth = np.asarray(truth, dtype=np.float64)
    if truth.ndim != 3 or truth.shape[2] != task.state_dim:
        raise DadbenchError(f"truth must have shape (N, T, {task.state_dim}), got {truth.shape}")
    if not predictions:
        raise DadbenchError("nothing to record: pass at least one learner's predictions")
    preds = {}
    for name, p in predictions.items():
        if path_part(name) in _RESERVED:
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
    return truth, preds, ids


def write_recording(path: str | Path, task, truth: np.ndarray,
                    predictions: Mapping[str, np.ndarray], *,
                    trajectory_ids: Sequence[int] | None = None,
                    dad: Mapping[str, DadIterations] | None = None,
                    dt: float | None = None, spawn: bool = False,
                    application_id: str = "dadbench",
                    recording_name: str | None = None,
                    inputs: np.ndarray | None = None) -> RecordingInfo:
    """Write a rerun recording of true and predicted rollouts to ``path`` (.rrd).

    Parameters
    ----------
    path : output file (its folder is created)
    task : Task
    truth : (N, T, d) clean states of the recorded trajectories
    predictions : label -> (N, T, d) rollouts from ``truth[:, 0]``
    trajectory_ids : (N,) the trajectories' indices in the test split (entity names)
    dad : label -> :class:`DadIterations`, for the ``dad_iteration`` timeline
    dt : seconds between states (default: the task's ``simulation.dt``)
    spawn : open the viewer on the file afterwards; without a display, the file is
        written and a :class:`DadbenchError` says so.
    inputs : (N, T-1, n_u) the replayed inputs of a controlled task, logged beside the
        channels (``None`` for an autonomous task)

    Returns
    -------
    RecordingInfo (path, size in bytes, seconds spent, entity paths)
    """
    import rerun as rr
    import rerun.blueprint as rrb

    t0 = time.perf_counter()
    truth, preds, ids = _check_inputs(task, truth, predictions, trajectory_ids, dad)
    dad = dict(dad or {})
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DadbenchError(f"cannot create the folder of {str(path)!r} ({exc.strerror}): "
                            "choose a writable path") from None
    if path.exists() and path.is_dir():
        raise DadbenchError(f"{str(path)!r} is a folder: give a file name ending in .rrd")
    dt = float(task.spec.simulation.dt if dt is None else dt)
    m = task.model
    N, T, _ = truth.shape
    if inputs is not None:
        inputs = np.asarray(inputs, dtype=np.float64)
        if inputs.shape[:2] != (N, T - 1) or inputs.shape[-1] != task.n_inputs:
            raise DadbenchError(f"inputs must have shape ({N}, {T - 1}, {task.n_inputs}), got "
                                f"{inputs.shape}: pass the recorded inputs of the trajectories")
        if inputs.shape[-1] == 0:
            inputs = None
    in_names = list(task.input_names) if inputs is not None else []
    in_parts = _unique_parts(in_names)
    labels = list(preds)
    who_parts = {TRUTH: TRUTH, **dict(zip(labels, _unique_parts(labels), strict=True))}
    colors = {TRUTH: TRUTH_COLOR, **{n: _color(i) for i, n in enumerate(labels)}}
    ghost = {TRUTH: TRUTH_COLOR, **{n: _color(i, GHOST_ALPHA) for i, n in enumerate(labels)}}
    ch_names = list(task.channel_names)
    ch_parts = _unique_parts(ch_names)
    body_parts = _names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody, "body")
    geom_parts = _names(m, mujoco.mjtObj.mjOBJ_GEOM, m.ngeom, "geom")
    bodies = list(range(1, m.nbody))
    body_geoms = {b: _drawable_geoms(m, b) for b in bodies}
    entities: list[str] = []

    rec = rr.RecordingStream(application_id, recording_id=None)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    rec.save(tmp)
    try:
        if recording_name:
            rec.send_recording_name(recording_name)

        def static(ent, *arch):
            rec.log(ent, *arch, static=True)
            entities.append(ent)

        def columns(ent, idx, cols):
            rr.send_columns(ent, indexes=idx, columns=cols, recording=rec)
            entities.append(ent)

        static("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
        for g in _drawable_geoms(m, 0):
            rgba = tuple(int(round(255 * c)) for c in m.geom_rgba[g])
            if int(m.geom_type[g]) == mujoco.mjtGeom.mjGEOM_PLANE:
                rgba = (*rgba[:3], min(rgba[3], 90))
            arch = geom_archetype(m, g, rgba)
            if arch is not None:
                static(f"/world/{geom_parts[g]}",
                       rr.Transform3D(translation=m.geom_pos[g],
                                      quaternion=_xyzw(m.geom_quat[g])), arch)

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
                wp = who_parts[who]
                P = poses[who]
                for b in bodies:
                    ent = f"{root}/scene/{wp}/{body_parts[b]}"
                    columns(ent, step_idx, rr.Transform3D.columns(
                        translation=P.xpos[rows, b], quaternion=_xyzw(P.xquat[rows, b])))
                    for g in body_geoms[b]:
                        arch = geom_archetype(m, g, ghost[who])
                        if arch is not None:
                            static(f"{ent}/{geom_parts[g]}",
                                   rr.Transform3D(translation=m.geom_pos[g],
                                                  quaternion=_xyzw(m.geom_quat[g])), arch)
                tr = P.trace[rows]
                ent = f"{root}/scene/trace/{wp}"
                static(ent, rr.LineStrips3D.from_fields(colors=[colors[who]],
                                                        radii=[0.006 if who == TRUTH else 0.004],
                                                        labels=[f"{who}: {trace_label}"],
                                                        show_labels=False))
                columns(ent, step_idx, rr.LineStrips3D.columns(
                    strips=[tr[: t + 1] for t in range(T)]))

            # one entity per channel, one series (instance) per source: few, larger chunks
            vals = np.stack([truth[k]] + [preds[n][k] for n in labels], axis=-1)  # T, d, 1+L
            for c, cp in enumerate(ch_parts):
                ent = f"{root}/series/{cp}"
                static(ent, rr.SeriesLines(colors=[colors[w] for w in (TRUTH, *labels)],
                                           names=[TRUTH, *labels]))
                columns(ent, step_idx, _multi(rr, vals[:, c]))
                ent = f"{root}/error/{cp}"
                static(ent, rr.SeriesLines(colors=[colors[n] for n in labels],
                                           names=[f"{n} - truth" for n in labels]))
                columns(ent, step_idx, _multi(rr, vals[:, c, 1:] - vals[:, c, :1]))
            if inputs is not None:
                in_idx = [rr.TimeColumn("step", sequence=steps[:-1]),
                          rr.TimeColumn("time", duration=steps[:-1] * dt)]
                for j, ip in enumerate(in_parts):
                    ent = f"{root}/inputs/{ip}"
                    static(ent, rr.SeriesLines(colors=[TRUTH_COLOR],
                                               names=[f"{in_names[j]} (replayed)"]))
                    columns(ent, in_idx, rr.Scalars.columns(scalars=inputs[k, :, j]))
            for n in labels:
                ent = f"{root}/nrmse/{who_parts[n]}"
                static(ent, rr.SeriesLines(colors=[colors[n]], names=[f"{n} (%)"]))
                columns(ent, step_idx, rr.Scalars.columns(
                    scalars=running_nrmse_pct(preds[n][k], truth[k])))

            if dad:
                ent = f"{root}/dad/truth_path"
                static(ent, rr.LineStrips3D([poses[TRUTH].trace[rows]], colors=[TRUTH_COLOR],
                                            radii=[0.006]))
            for n, it in dad.items():
                _log_dad(rec, rr, columns, static, f"{root}/dad/{who_parts[n]}", task, it, k,
                         truth[k], colors[n], n, ch_names, ch_parts, step_idx)

        radius = max([float(m.geom_rbound[g]) for b in bodies for g in body_geoms[b]],
                     default=0.0)
        eyes = {tid: _eye(rrb, poses[TRUTH], slice(k * T, (k + 1) * T), radius)
                for k, tid in enumerate(ids)}
        rec.send_blueprint(_blueprint(rrb, ids, labels, who_parts, ch_names, ch_parts,
                                      dad, eyes, in_names, in_parts))
        rec.flush()
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)  # no half-written file left behind
        raise
    rec.disconnect()
    os.replace(tmp, path)
    info = RecordingInfo(path=path, bytes=path.stat().st_size,
                         seconds=time.perf_counter() - t0, trajectories=ids, learners=labels,
                         entities=entities)
    if spawn:
        open_viewer(path)
    return info


def _log_dad(rec, rr, columns, static, root, task, it: DadIterations, k, truth_k, color,
             label, ch_names, ch_parts, step_idx):
    n_it = len(it.iterations)
    T = truth_k.shape[0]
    iters = np.asarray(it.iterations, dtype=np.int64)
    idx = [rr.TimeColumn("dad_iteration", sequence=iters)]
    S = it.states[:, k]  # (n_it, T, d)
    P = body_poses(task, S.reshape(n_it * T, -1))
    strips = [P.trace[j * T:(j + 1) * T] for j in range(n_it)]
    shades = _shades(color, n_it)
    # every iterate's path, faint and static (visible on any timeline) ...
    static(f"{root}/all_paths", rr.LineStrips3D(strips, colors=[(*c, 90) for c in shades],
                                                radii=[0.002]))
    # ... and the current one, thick, on the dad_iteration timeline
    ent = f"{root}/path"
    static(ent, rr.LineStrips3D.from_fields(colors=[color], radii=[0.006]))
    columns(ent, idx, rr.LineStrips3D.columns(strips=strips))
    # per-iteration error of this trajectory, plus the learner's own train/val error
    err = np.array([100.0 * np.sqrt(np.mean(np.sum((S[j, 1:] - truth_k[1:]) ** 2, axis=-1))
                                    / max(np.mean(np.sum(truth_k[1:] ** 2, axis=-1)), 1e-24))
                    for j in range(n_it)])
    ent = f"{root}/nrmse"
    static(ent, rr.SeriesLines(colors=[color], names=[f"{label}: this trajectory (%)"]))
    columns(ent, idx, rr.Scalars.columns(scalars=err))
    static(f"{root}/error_bars", rr.BarChart(err, abscissa=iters, color=color))
    hist = {int(h["iteration"]): h for h in it.history if "iteration" in h}
    for key, shade in (("train_nrmse_pct", 0.45), ("val_nrmse_pct", 0.75)):
        vals = [(i, hist[i][key]) for i in iters.tolist() if i in hist and key in hist[i]]
        if vals:
            ent = f"{root}/{key}"
            static(ent, rr.SeriesLines(colors=[tuple(int(c * shade) for c in color[:3])],
                                       names=[f"{label}: {key.split('_')[0]} mean (%)"]))
            columns(ent, [rr.TimeColumn("dad_iteration", sequence=[v[0] for v in vals])],
                    rr.Scalars.columns(scalars=np.array([v[1] for v in vals], dtype=float)))
    if it.best is not None:
        static(f"{root}/best", rr.TextDocument(f"{label} returns iteration {it.best} "
                                               "(lowest validation error)"))
    # a fan of curves per channel on the step timeline: the truth, then iterate j in a
    # shade from grey toward `color`; the returned iterate drawn thicker
    shades, names, widths = [TRUTH_COLOR], [TRUTH], [2.0]
    for j, itn in enumerate(iters.tolist()):
        shades.append(_shades(color, n_it)[j])
        best = it.best is not None and itn == it.best
        names.append(f"iteration {itn}" + (" (returned)" if best else ""))
        widths.append(3.0 if best else 1.0)
    vals = np.concatenate([truth_k[:, None, :], np.moveaxis(S, 0, 1)], axis=1)  # T, 1+I, d
    for c, cp in enumerate(ch_parts):
        ent = f"{root}/iterates/{cp}"
        static(ent, rr.SeriesLines(colors=shades, names=names, widths=widths))
        columns(ent, step_idx, _multi(rr, vals[:, :, c]))


def _eye(rrb, poses: Poses, rows: slice, body_radius: float):
    """A camera that frames one true trajectory: from the front (-y), a little above (z up).

    ``body_radius`` is the largest bounding radius of a moving geom (``geom_rbound``).
    """
    pts = np.concatenate([poses.xpos[rows, 1:].reshape(-1, 3), poses.trace[rows]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    r = max(float(np.max(hi - lo)) / 2 + body_radius, 0.6)
    return rrb.EyeControls3D(position=centre + r * np.array([0.35, -2.6, 0.9]),
                             look_target=centre, eye_up=[0.0, 0.0, 1.0])


def _shades(color, n: int) -> list[tuple[int, int, int]]:
    """``n`` shades from grey (first) to ``color`` (last)."""
    out = []
    for j in range(n):
        w = 0.3 + 0.7 * (j / max(n - 1, 1))
        out.append(tuple(int(150 * (1 - w) + c * w) for c in color[:3]))
    return out


def _multi(rr, values: np.ndarray):
    """Scalars columns with ``values.shape[1]`` instances (series) per row: (T, n)."""
    T, n = values.shape
    return rr.Scalars.columns(scalars=np.ascontiguousarray(values).ravel()).partition([n] * T)


#: Channel plots show their legend up to this many channels (colours are the same in every
#: plot, and the running-error plot names the learners).
LEGEND_MAX_CHANNELS = 6


def _blueprint(rrb, ids, labels, who_parts, ch_names, ch_parts, dad, eyes, in_names=(),
               in_parts=()):
    tabs = []
    legend = rrb.PlotLegend(visible=len(ch_names) <= LEGEND_MAX_CHANNELS)
    for tid in ids:
        root = f"/traj_{tid}"
        scene = rrb.Spatial3DView(name=f"trajectory {tid}: truth (blue) and ghosts",
                                  origin="/", contents=["+ /world/**", f"+ {root}/scene/**"],
                                  eye_controls=eyes[tid])
        nrmse = rrb.TimeSeriesView(name="running normalized error (%)", origin=f"{root}/nrmse")
        values = rrb.Grid(*[rrb.TimeSeriesView(name=cn, origin=f"{root}/series/{cp}",
                                               plot_legend=legend)
                            for cn, cp in zip(ch_names, ch_parts, strict=True)],
                          name="channels")
        errors = rrb.Grid(*[rrb.TimeSeriesView(name=f"error {cn}", origin=f"{root}/error/{cp}",
                                               plot_legend=legend)
                            for cn, cp in zip(ch_names, ch_parts, strict=True)],
                          name="per-step error")
        if in_views := [rrb.TimeSeriesView(name=f"input {n} (replayed)",
                                           origin=f"{root}/inputs/{p}")
                        for n, p in zip(in_names, in_parts, strict=True)]:
            left = rrb.Vertical(scene, nrmse, *in_views, row_shares=[3, 1, *[1] * len(in_views)])
        else:
            left = rrb.Vertical(scene, nrmse, row_shares=[3, 1])
        tabs.append(rrb.Horizontal(left, rrb.Tabs(values, errors), column_shares=[1, 1],
                                   name=f"trajectory {tid}"))
    for n in dad:
        for tid in ids:
            root = f"/traj_{tid}/dad"
            wp = who_parts[n]
            scene = rrb.Spatial3DView(
                name=f"{n}: traced path of every iterate (timeline dad_iteration: one)",
                origin="/", contents=["+ /world/**", f"+ {root}/truth_path",
                                      f"+ {root}/{wp}/path", f"+ {root}/{wp}/all_paths"],
                eye_controls=eyes[tid])
            bars = rrb.BarChartView(name=f"{n}: this trajectory's error (%) per iteration",
                                    origin=f"{root}/{wp}/error_bars",
                                    plot_legend=rrb.PlotLegend(visible=False))
            err = rrb.TimeSeriesView(name=f"{n}: error per iteration (timeline dad_iteration)",
                                     origin=f"{root}/{wp}",
                                     contents=[f"+ {root}/{wp}/nrmse",
                                               f"+ {root}/{wp}/train_nrmse_pct",
                                               f"+ {root}/{wp}/val_nrmse_pct"])
            fan = rrb.Grid(*[rrb.TimeSeriesView(name=f"{cn}: truth and every iterate",
                                                origin=f"{root}/{wp}/iterates/{cp}",
                                                plot_legend=rrb.PlotLegend(visible=False))
                             for cn, cp in zip(ch_names, ch_parts, strict=True)])
            tabs.append(rrb.Horizontal(rrb.Vertical(scene, rrb.Horizontal(bars, err),
                                                    row_shares=[3, 2]), fan,
                                       name=f"{n} iterations, trajectory {tid}"))
    return rrb.Blueprint(rrb.Tabs(*tabs), rrb.TimePanel(timeline="time", state="collapsed"),
                         rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"), auto_views=False)


def open_viewer(path: Path) -> None:
    """Open the rerun viewer on ``path`` in the background; fail clearly without a display."""
    if not has_display():
        raise DadbenchError(
            f"wrote {path}, but --spawn needs a display and none is set (DISPLAY / "
            f"WAYLAND_DISPLAY): open the file where one exists with 'rerun {path}'")
    subprocess.Popen([sys.executable, "-m", "rerun", str(path)], start_new_session=True,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


# -- from fitted learners --------------------------------------------------------------


def pick_trajectories(n_test: int, chosen: Sequence[int] | None) -> list[int]:
    """Validate indices into the test split (default: the first few)."""
    if not chosen:
        return list(range(min(DEFAULT_TRAJECTORIES, n_test)))
    out = []
    for i in chosen:
        i = int(i)
        if not 0 <= i < n_test:
            raise DadbenchError(f"trajectory {i} is not in the test split, which has {n_test} "
                                f"trajectories: choose indices 0..{n_test - 1}")
        if i not in out:
            out.append(i)
    return out


@dataclass
class Fitted:
    """A fitted model to record: its label, anything with ``simulate(trajs)``, and
    optionally the iterates collected during its fit."""

    label: str
    model: object
    iterations: IterationRecorder | None = None
    best: int | None = None
    history: list = field(default_factory=list)


def record_models(path, task, dataset, fitted: Sequence[Fitted], *,
                  trajectories: Sequence[int] | None = None, spawn: bool = False,
                  recording_name: str | None = None) -> RecordingInfo:
    """Roll fitted models out on chosen test trajectories (clean states) and record them."""
    test = dataset.part("test", clean=True)
    ids = pick_trajectories(len(test), trajectories)
    truth = test[ids]
    U = dataset.part_inputs("test")
    U = None if U is None else U[ids]
    preds, dad = {}, {}
    labels = _unique_labels([f.label for f in fitted])
    for lab, f in zip(labels, fitted, strict=True):
        preds[lab] = f.model.simulate(truth, U).states
        if f.iterations is not None and len(f.iterations.models) > 1:
            dad[lab] = f.iterations.rollouts(truth, inputs=U, best=f.best, history=f.history)
    dt = float(dataset.meta.get("dt", task.spec.simulation.dt))
    return write_recording(path, task, truth, preds, trajectory_ids=ids, dad=dad, dt=dt,
                           spawn=spawn, recording_name=recording_name, inputs=U)


def _unique_labels(labels: Sequence[str]) -> list[str]:
    return _dedupe(labels, "-")


def fitted_from_run(learner_label: str, est, baseline, recorder: IterationRecorder | None,
                    *, include_baseline: bool = True) -> list[Fitted]:
    """What ``run --rerun`` records: the learner, and the single-step baseline if distinct."""
    out = [Fitted(learner_label, est, recorder, getattr(est, "best_iteration_", None),
                  list(getattr(est, "history_", [])))]
    if include_baseline and baseline is not getattr(est, "model_", None):
        out.insert(0, Fitted("single-step", baseline))
    return out

