"""The stepping core: one recorded interval or one control period of the true system.

Every Python-level simulation loop (the plain references :func:`simulate_plain
<dadbench.sim.simulate.simulate_plain>` and :func:`closed_loop_plain
<dadbench.sim.closed_loop.closed_loop_plain>`, :func:`collect_gym
<dadbench.sim.simulate.collect_gym>` and :class:`~dadbench.envs.TaskEnv`) steps through
these functions, so the env and the reference that the fast paths are tested against
are one code path.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dadbench.tasks.controllers import Controller


def step_interval(model: mujoco.MjModel, data: mujoco.MjData, substeps: int, *,
                  ids: np.ndarray | None = None, u: np.ndarray | None = None,
                  qfrc: np.ndarray | None = None) -> None:
    """Step ``substeps`` MuJoCo steps with the commands and process forces held.

    Parameters
    ----------
    model : mujoco.MjModel
        The model.
    data : mujoco.MjData
        The simulation, stepped in place.
    substeps : int
        MuJoCo steps.
    ids : (n_u,) int array or None
        The driven actuators.
    u : (n_u,) array or None
        Their commands; the other actuators are set to 0. Without ``u``, ``data.ctrl`` is
        left as it is.
    qfrc : (nv,) array or None
        Generalized forces held in ``qfrc_applied`` (None: left as it is).
    """
    if u is not None:
        data.ctrl[:] = 0.0
        data.ctrl[ids] = u
    if qfrc is not None:
        data.qfrc_applied[:] = qfrc
    for _ in range(substeps):
        mujoco.mj_step(model, data)


def closed_loop_step(ctrl: Controller, model: mujoco.MjModel, data: mujoco.MjData,
                     z: np.ndarray, *, offset: np.ndarray | None = None,
                     qfrc: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One control period: the law on the current state, then its commands held.

    Parameters
    ----------
    ctrl : Controller
        The controller.
    model : mujoco.MjModel
        The model.
    data : mujoco.MjData
        The simulation, stepped in place.
    z : (1, state_dim) array
        Controller state before the period.
    offset : (1, n_c) array or None
        Added to the commands before saturation.
    qfrc : (nv,) array or None
        Generalized forces held over the period.

    Returns
    -------
    u : (n_c,) array
        The applied commands.
    z : (1, state_dim) array
        The controller state after the period.
    """
    x = (data.qpos[None].copy(), data.qvel[None].copy(), data.act[None].copy())
    u, z = ctrl.law(*x, z, offset)
    step_interval(model, data, ctrl.nsub, ids=ctrl.ctrl_ids, u=u[0], qfrc=qfrc)
    return u[0], z


def gym_step(env, action: np.ndarray, qfrc: np.ndarray | None = None) -> bool:
    """One ``env.step`` of a Gymnasium env, with ``qfrc`` held in ``qfrc_applied``.

    The action is cast to the env's action dtype first.

    Parameters
    ----------
    env : gymnasium.Env
        A MuJoCo env.
    action : array
        The action.
    qfrc : (nv,) array or None
        Generalized forces.

    Returns
    -------
    bool
        ``terminated``.
    """
    if qfrc is not None:
        env.unwrapped.data.qfrc_applied[:] = qfrc
    _, _, terminated, _, _ = env.step(np.asarray(action).astype(env.action_space.dtype))
    return bool(terminated)
