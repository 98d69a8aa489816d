"""Body poses of recorded states: state vector -> joint positions -> ``mj_kinematics``."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dadbench.errors import DadbenchError


def _channel_slices(task) -> list[tuple[object, slice]]:
    out, off = [], 0
    for ch in getattr(task, "channels", ()):  # a video task has PCA states, no joints
        out.append((ch, slice(off, off + ch.dim)))
        off += ch.dim
    return out


def states_to_qpos(task, states: np.ndarray) -> np.ndarray:
    """Joint positions implied by state vectors, through each channel's ``write_qpos``.

    Cos/sin pairs become an angle with ``atan2``, quaternions are normalized.

    Parameters
    ----------
    task : Task
        The task.
    states : (n, d) array
        State vectors in the task's channel layout.

    Returns
    -------
    (n, nq) array
        Joints no channel determines stay at ``model.qpos0``.

    Raises
    ------
    DadbenchError
        States of another width.
    """
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or task.channels_of(states.shape[1]) is None:
        raise DadbenchError(f"states must have shape (n, {task.state_dim}) for task "
                            f"{task.id}, got {states.shape}")
    qpos = np.tile(task.model.qpos0, (len(states), 1))
    for ch, sl in _channel_slices(task):
        ch.write_qpos(states[:, sl], qpos)
    return qpos


def trace_point(model: mujoco.MjModel) -> tuple[str, int, str]:
    """The point whose path is traced.

    A site named ``trace`` or ``tip`` wins; else the centre of mass of the subtree of the
    first body with a free joint (a floating body, e.g. the helicopter); else of body 1.

    Parameters
    ----------
    model : mujoco.MjModel
        The model.

    Returns
    -------
    kind : {"site", "com"}
    id : int
    label : str
        Describes the point.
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
    """Run ``mj_kinematics`` on every state and collect the body poses and the trace.

    Parameters
    ----------
    task : Task
        The task.
    states : (n, d) array
        State vectors.

    Returns
    -------
    Poses
    """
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
