"""MuJoCo state facts shared by every stage (a leaf: mujoco and numpy only).

The full-physics state layout (:data:`STATE_SPEC`) and how to cut it into parts, the
:class:`SimBatch` that observation channels read, the joint-type constants, and how
many components an ``initial_state`` range covers per joint type.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

#: The state layout of every stored or exchanged simulator state.
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS

FREE = int(mujoco.mjtJoint.mjJNT_FREE)
BALL = int(mujoco.mjtJoint.mjJNT_BALL)
SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)

#: Joint type to its name in messages.
JOINT_NAMES = {FREE: "free", BALL: "ball", SLIDE: "slide", HINGE: "hinge"}

_BITS = [1 << i for i in range(15)]


@dataclass
class SimBatch:
    """A batch of simulator states, each array with a leading batch axis ``N``.

    Attributes
    ----------
    qpos : (N, nq)
    qvel : (N, nv)
    act : (N, na)
    controller : (N, nc) controller state (``nc`` may be 0)
    """

    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    controller: np.ndarray


def state_offsets(model: mujoco.MjModel, spec: int = STATE_SPEC) -> dict[int, slice]:
    """Slices of each ``mjtState`` component inside a state vector of layout ``spec``.

    Parameters
    ----------
    model : mujoco.MjModel
        The model.
    spec : int
        The ``mjtState`` layout.

    Returns
    -------
    dict
        Component -> slice.
    """
    out, off = {}, 0
    for bit in _BITS:
        if spec & bit:
            n = mujoco.mj_stateSize(model, bit)
            out[bit] = slice(off, off + n)
            off += n
    return out


def state_parts(model: mujoco.MjModel,
                states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(qpos, qvel, act)`` views of full-physics state vectors.

    Parameters
    ----------
    model : mujoco.MjModel
        The model.
    states : (..., nstate) array
        Full-physics states.

    Returns
    -------
    qpos, qvel, act : arrays
    """
    off = state_offsets(model)
    S = mujoco.mjtState
    return (states[..., off[S.mjSTATE_QPOS]], states[..., off[S.mjSTATE_QVEL]],
            states[..., off[S.mjSTATE_ACT]])


def split_state(model: mujoco.MjModel, states: np.ndarray) -> SimBatch:
    """Split full-physics state vectors into a :class:`SimBatch` (flattened).

    Parameters
    ----------
    model : mujoco.MjModel
        The model.
    states : (..., nstate) array
        Full-physics states.

    Returns
    -------
    SimBatch
    """
    flat = states.reshape(-1, states.shape[-1])
    q, v, a = state_parts(model, flat)
    return SimBatch(qpos=q, qvel=v, act=a, controller=np.zeros((flat.shape[0], 0)))


def data_batch(data: mujoco.MjData, controller: np.ndarray) -> SimBatch:
    """One ``MjData`` as a :class:`SimBatch` of one row (copies).

    Parameters
    ----------
    data : mujoco.MjData
        The simulation.
    controller : array
        The controller state.

    Returns
    -------
    SimBatch
    """
    return SimBatch(qpos=data.qpos[None].copy(), qvel=data.qvel[None].copy(),
                    act=data.act[None].copy(), controller=np.array(controller, copy=True))


def init_width(m: mujoco.MjModel, jid: int, part: str) -> int:
    """Components of joint ``jid`` that an ``initial_state.<part>`` range covers (0: none).

    Parameters
    ----------
    m : mujoco.MjModel
        The model.
    jid : int
        The joint.
    part : {"qpos", "qvel", "attitude"}
        The table.

    Returns
    -------
    int
    """
    jt = int(m.jnt_type[jid])
    if part == "qpos":
        return {FREE: 3, BALL: 0}.get(jt, 1)
    if part == "qvel":
        return {FREE: 6, BALL: 3}.get(jt, 1)
    return 3 if jt in (FREE, BALL) else 0  # attitude
