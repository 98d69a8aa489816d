"""A rerun recording of MPC episodes in the true simulator, with each step's plan as ghosts.

What ``dadbench record --mpc`` writes (episodes from
:func:`dadbench.control.mpc_episodes`). Per planner (a learner's model, or ``oracle``):

* **3D scene.** The executed episode's bodies, opaque, on the ``step`` / ``time``
  timelines; at every step the planner's predicted future as ghosts: translucent bodies at
  the plan's last predicted state and the traced path of the whole plan.
* **Time series.** Per channel the executed state; per input the applied input; the
  stage cost of each step.

Entity paths: ``/mpc/<planner>/episode_<e>/{scene,plan_path,series,inputs,cost}``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import mujoco
import numpy as np

from dadbench.errors import DadbenchError
from dadbench.fileio import atomic_path
from dadbench.viz.geometry import drawable_geoms, element_names
from dadbench.viz.kinematics import body_poses, trace_point
from dadbench.viz.layout import GHOST_ALPHA, TRUTH_COLOR, color, path_part, unique_parts
from dadbench.viz.recording import RecordingInfo, SceneLog, log_scene, log_world
from dadbench.viz.viewer import open_viewer

__all__ = ["write_mpc_recording"]

_KEYS = ("states", "inputs", "plans")


def _check(task, episodes: Mapping[str, dict]) -> None:
    if not episodes:
        raise DadbenchError("nothing to record: pass at least one planner's MPC episodes")
    for name, ep in episodes.items():
        missing = [k for k in _KEYS if k not in ep]
        if missing:
            raise DadbenchError(f"MPC episodes of {name!r} lack {missing}: make them with "
                                "dadbench.control.mpc_episodes")
        X, P = np.asarray(ep["states"]), np.asarray(ep["plans"])
        if X.ndim != 3 or X.shape[2] != task.state_dim or P.shape[:2] != (
                X.shape[0], X.shape[1] - 1) or P.shape[3] != task.state_dim:
            raise DadbenchError(f"MPC episodes of {name!r}: states {X.shape} and plans "
                                f"{P.shape} do not match (E, L + 1, {task.state_dim}) and "
                                f"(E, L, H, {task.state_dim})")


def write_mpc_recording(path: str | Path, task, episodes: Mapping[str, dict], *,
                        cost=None, spawn: bool = False,
                        application_id: str = "dadbench") -> RecordingInfo:
    """Write MPC episodes to a rerun file, atomically.

    Parameters
    ----------
    path : str or Path
        The ``.rrd`` file.
    task : Task
        The task.
    episodes : mapping
        Planner label -> :func:`~dadbench.control.mpc_episodes`'s dict.
    cost : QuadraticCost or None
        The task's cost (:class:`~dadbench.control.QuadraticCost`): adds each step's stage
        cost.
    spawn : bool
        Open the viewer on the file afterwards.
    application_id : str
        rerun's application id.

    Returns
    -------
    RecordingInfo

    Raises
    ------
    DadbenchError
        ``path`` is a folder.
    """
    import rerun as rr  # optional heavy dependency: loaded only to record
    import rerun.blueprint as rrb

    t0 = time.perf_counter()
    _check(task, episodes)
    path = Path(path)
    if path.exists() and path.is_dir():
        raise DadbenchError(f"{str(path)!r} is a folder: give a file name ending in .rrd")
    m = task.model
    labels = list(episodes)
    parts = dict(zip(labels, unique_parts([path_part(n) for n in labels]), strict=True))
    ch_parts = unique_parts(list(task.channel_names))
    in_parts = unique_parts(list(task.input_names))
    body_parts = element_names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody, "body")
    geom_parts = element_names(m, mujoco.mjtObj.mjOBJ_GEOM, m.ngeom, "geom")
    body_geoms = {b: drawable_geoms(m, b) for b in range(1, m.nbody)}
    _, _, trace_label = trace_point(m)
    views = []
    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(application_id, recording_id=None)
        rec.save(tmp)
        log = SceneLog(rec)
        try:
            log.static("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
            log_world(log, m, geom_parts)
            for i, name in enumerate(labels):
                ep = episodes[name]
                X, U = np.asarray(ep["states"], float), np.asarray(ep["inputs"], float)
                P = np.asarray(ep["plans"], float)
                E, L1, _ = X.shape
                H = P.shape[2]
                dt = float(ep.get("dt", task.spec.simulation.dt))
                rgba, ghost = color(i), color(i, GHOST_ALPHA)
                for e in range(E):
                    root = f"/mpc/{parts[name]}/episode_{e}"
                    steps = np.arange(L1)
                    idx = [rr.TimeColumn("step", sequence=steps),
                           rr.TimeColumn("time", duration=steps * dt)]
                    executed = body_poses(task, X[e])
                    log_scene(log, m, f"{root}/scene", "executed", "executed", executed,
                               slice(0, L1), body_parts, body_geoms, geom_parts, TRUTH_COLOR,
                               TRUTH_COLOR, trace_label, idx)
                    # the plan made at step t, drawn at step t (its last state as ghosts)
                    plan_idx = [rr.TimeColumn("step", sequence=steps[:-1]),
                                rr.TimeColumn("time", duration=steps[:-1] * dt)]
                    ends = body_poses(task, P[e, :, -1])
                    log_scene(log, m, f"{root}/scene", name, "plan_end", ends,
                               slice(0, L1 - 1), body_parts, body_geoms, geom_parts, rgba,
                               ghost, trace_label, plan_idx)
                    paths = body_poses(task, P[e].reshape((L1 - 1) * H, -1)).trace
                    ent = f"{root}/scene/plan_path"
                    log.static(ent, rr.LineStrips3D.from_fields(
                        colors=[rgba], radii=[0.004], labels=[f"{name}: planned {trace_label}"],
                        show_labels=False))
                    log.columns(ent, plan_idx, rr.LineStrips3D.columns(strips=[
                        np.vstack([executed.trace[t:t + 1], paths[t * H:(t + 1) * H]])
                        for t in range(L1 - 1)]))
                    for c, cp in enumerate(ch_parts):
                        ent = f"{root}/series/{cp}"
                        log.static(ent, rr.SeriesLines(colors=[rgba],
                                                       names=[task.channel_names[c]]))
                        log.columns(ent, idx, rr.Scalars.columns(scalars=X[e, :, c]))
                    for j, ip in enumerate(in_parts):
                        ent = f"{root}/inputs/{ip}"
                        log.static(ent, rr.SeriesLines(colors=[rgba],
                                                       names=[task.input_names[j]]))
                        log.columns(ent, plan_idx, rr.Scalars.columns(scalars=U[e, :, j]))
                    if cost is not None:
                        ent = f"{root}/cost"
                        stage = np.asarray(cost(X[e, 1:], U[e]), float)
                        log.static(ent, rr.SeriesLines(colors=[rgba], names=["stage cost"]))
                        log.columns(ent, plan_idx, rr.Scalars.columns(scalars=stage))
                    views.append(rrb.Horizontal(
                        rrb.Spatial3DView(name=f"{name}, episode {e}: executed (blue), "
                                               "plan (ghosts)", origin="/",
                                          contents=["+ /world/**", f"+ {root}/scene/**"]),
                        rrb.Vertical(*[rrb.TimeSeriesView(name=n, origin=f"{root}/{sub}")
                                       for n, sub in (("states", "series"),
                                                      ("inputs", "inputs"),
                                                      ("stage cost", "cost"))]),
                        name=f"{name} episode {e}"))
            rec.send_blueprint(rrb.Blueprint(rrb.Tabs(*views), rrb.TimePanel(timeline="time"),
                                             auto_views=False))
            rec.flush()
        finally:
            rec.disconnect()
    info = RecordingInfo(path=path, bytes=path.stat().st_size,
                         seconds=time.perf_counter() - t0, trajectories=list(range(E)),
                         learners=labels, entities=log.entities)
    if spawn:
        open_viewer(path)
    return info
