"""Open-loop simulation of a task's true system.

:func:`sample_initial_state` draws starts from the task's distribution;
:func:`simulate_open_loop` steps uncontrolled and open-loop-policy tasks through
``mujoco.rollout`` in MuJoCo's C threads, with the policy's inputs and the process forces
held over each interval; :func:`simulate_plain` is the obviously-correct reference (a
Python loop over :func:`~dadbench.sim.step.step_interval`), and the tests assert that the
fast path equals it bit for bit. A ``gymnasium:`` source is stepped through its env
(:func:`collect_gym`). Closed loops are :mod:`dadbench.sim.closed_loop`.

The random streams a dataset draws from are :class:`dadbench.seeding.DatasetStreams`,
derived once per dataset and passed in.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from dadbench.sim.step import gym_step, step_interval
from dadbench.tasks.mjstate import STATE_SPEC, SimBatch, init_width, state_offsets
from dadbench.tasks.policies import full_ctrl

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

__all__ = ["STATE_SPEC", "collect_gym", "gym_seeds", "process_forces",
           "sample_initial_state", "simulate_open_loop", "simulate_plain"]


def sample_initial_state(task: Task, rng: np.random.Generator, n: int) -> np.ndarray:
    """Draw ``n`` initial full-physics states from the task's uniform ranges.

    Draws in the order the TOML lists them: ``qpos`` offsets, ``attitude`` rotations,
    ``qvel``, then actuator activations ``act`` (see
    :class:`~dadbench.tasks.spec.InitialStateSpec`).

    Parameters
    ----------
    task : Task
        The task.
    rng : numpy.random.Generator
        The init stream.
    n : int
        States.

    Returns
    -------
    (n, nstate) array
        In ``mjSTATE_FULLPHYSICS`` layout.
    """
    m = task.model
    data = mujoco.MjData(m)
    nstate = mujoco.mj_stateSize(m, STATE_SPEC)
    qpos = np.tile(m.qpos0, (n, 1))
    qvel = np.zeros((n, m.nv))
    act = np.zeros((n, m.na))
    init = task.spec.initial_state
    for part, ranges, arr in (("qpos", init.qpos, qpos), ("attitude", init.attitude, None),
                              ("qvel", init.qvel, qvel)):
        for joint, rng_ in ranges.items():
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
            width = init_width(m, jid, part)
            lo, hi = _bounds(rng_)
            draw = rng.uniform(lo, hi, size=(n, width))
            if part == "attitude":
                free = m.jnt_type[jid] == mujoco.mjtJoint.mjJNT_FREE
                adr = m.jnt_qposadr[jid] + (3 if free else 0)  # the quaternion
                for k in range(n):
                    mujoco.mju_quatIntegrate(qpos[k, adr : adr + 4], draw[k], 1.0)
            else:
                adr = m.jnt_qposadr[jid] if part == "qpos" else m.jnt_dofadr[jid]
                arr[:, adr : adr + width] += draw
    for name, rng_ in init.act.items():
        aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        lo, hi = _bounds(rng_)
        adr = m.actuator_actadr[aid]
        act[:, adr : adr + 1] = rng.uniform(lo, hi, size=(n, 1))
    out = np.empty((n, nstate))
    off = state_offsets(m)
    mujoco.mj_resetData(m, data)
    base = np.empty(nstate)
    mujoco.mj_getState(m, data, base, STATE_SPEC)
    out[:] = base
    out[:, off[mujoco.mjtState.mjSTATE_QPOS]] = qpos
    out[:, off[mujoco.mjtState.mjSTATE_QVEL]] = qvel
    if m.na:
        out[:, off[mujoco.mjtState.mjSTATE_ACT]] = act
    return out


def _bounds(r):
    if isinstance(r, list):
        a = np.asarray(r, dtype=float)
        return a[:, 0], a[:, 1]
    return r[0], r[1]


def process_forces(task: Task, rng: np.random.Generator, n: int,
                   intervals: int) -> np.ndarray | None:
    """Random generalized forces, one draw per interval (held over it): the one draw.

    An interval is a recorded one for an open loop and a control period for a closed
    loop.

    Parameters
    ----------
    task : Task
        The task (its ``[noise] process``).
    rng : numpy.random.Generator
        The process stream.
    n : int
        Trajectories.
    intervals : int
        Intervals per trajectory.

    Returns
    -------
    (n, intervals, nv) array or None
        ``None`` when the task has no process noise.
    """
    std = task.spec.noise.process
    if std == 0:
        return None
    return rng.normal(0.0, std, size=(n, intervals, task.model.nv))


def _controls(task: Task, forces: np.ndarray | None, inputs: np.ndarray | None):
    """``mujoco.rollout`` control array and spec for process forces and/or inputs.

    Returns ``(control, spec)``: control (n, (T-1) * substeps, nu + nv), or ``(None, 0)``.
    """
    parts, spec = [], 0
    if inputs is not None:
        parts.append(np.repeat(full_ctrl(task, inputs), task.substeps, axis=1))
        spec |= mujoco.mjtState.mjSTATE_CTRL
    if forces is not None:
        parts.append(np.repeat(forces, task.substeps, axis=1))
        spec |= mujoco.mjtState.mjSTATE_QFRC_APPLIED
    if not parts:
        return None, 0
    return (parts[0] if len(parts) == 1 else np.concatenate(parts, axis=2)), int(spec)


def simulate_open_loop(task: Task, initial_state: np.ndarray, forces: np.ndarray | None, *,
                       inputs: np.ndarray | None = None,
                       threads: int | None = None) -> np.ndarray:
    """Fast path: every trajectory through ``mujoco.rollout`` in C threads.

    Parameters
    ----------
    task : Task
        The task.
    initial_state : (n, nstate) array
        Full-physics states.
    forces : (n, T-1, nv) array or None
        Generalized forces, each held over its interval.
    inputs : (n, T-1, n_u) array or None
        The policy's inputs, each held over its interval.
    threads : int or None
        MuJoCo threads.

    Returns
    -------
    (n, T, nstate) array
        Recorded full-physics states, the initial state included.
    """
    m = task.model
    T, sub = task.spec.simulation.steps, task.substeps
    n = initial_state.shape[0]
    nthread = max(1, min(threads or os.cpu_count() or 1, n))
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    control, spec = _controls(task, forces, inputs)
    kwargs = {} if control is None else dict(control=control, control_spec=spec)
    nstep = (T - 1) * sub
    if nthread == 1:
        datas = datas[0]
    states, _ = mj_rollout.rollout(m, datas, initial_state, nstep=nstep, **kwargs)
    rec = np.empty((n, T, initial_state.shape[1]))
    rec[:, 0] = initial_state
    rec[:, 1:] = states[:, sub - 1 :: sub]
    return rec


def simulate_plain(task: Task, initial_state: np.ndarray, forces: np.ndarray | None, *,
                   inputs: np.ndarray | None = None) -> np.ndarray:
    """Reference: one interval at a time in Python. Same output as the fast path.

    Parameters
    ----------
    task : Task
        The task.
    initial_state : (n, nstate) array
        Full-physics states.
    forces : (n, T-1, nv) array or None
        Generalized forces.
    inputs : (n, T-1, n_u) array or None
        The policy's inputs.

    Returns
    -------
    (n, T, nstate) array
    """
    m = task.model
    d = mujoco.MjData(m)
    T, sub = task.spec.simulation.steps, task.substeps
    n, nstate = initial_state.shape
    rec = np.empty((n, T, nstate))
    ids = None if inputs is None else task.policy.actuator_ids
    for k in range(n):
        mujoco.mj_resetData(m, d)
        mujoco.mj_setState(m, d, initial_state[k], STATE_SPEC)
        rec[k, 0] = initial_state[k]
        for t in range(T - 1):
            step_interval(m, d, sub, ids=ids, u=None if inputs is None else inputs[k, t],
                          qfrc=None if forces is None else forces[k, t])
            mujoco.mj_getState(m, d, rec[k, t + 1], STATE_SPEC)
    return rec


def gym_seeds(rng: np.random.Generator, n: int) -> np.ndarray:
    """The ``reset(seed=...)`` of each of ``n`` trajectories of a gymnasium source.

    Parameters
    ----------
    rng : numpy.random.Generator
        The init stream.
    n : int
        Trajectories.

    Returns
    -------
    (n,) int array
    """
    return rng.integers(0, 2**31 - 1, size=n)


def collect_gym(task: Task, seeds: np.ndarray, inputs: np.ndarray | None,
                forces: np.ndarray | None, *, progress=None):
    """Trajectories of a ``gymnasium:`` source through its ``gymnasium.make`` env.

    Each trajectory starts from ``env.reset(seed=seeds[k])`` and applies ``inputs[k, t]``
    with :func:`~dadbench.sim.step.gym_step` (the env's frame skip), with the process
    forces ``forces[k, t]``, if any, held over the step. The env's ``terminated`` flag
    does not stop the trajectory (see :mod:`dadbench.tasks.sources`); the step at which it
    first fired is returned.

    Parameters
    ----------
    task : Task
        The task.
    seeds : (K,) int array
        Reset seeds.
    inputs : (K, T-1, n_u) array or None
        The policy's inputs.
    forces : (K, T-1, nv) array or None
        Process forces.
    progress : callable or None
        Progress callback.

    Returns
    -------
    batch : SimBatch
        Flattened over (K*T).
    terminated_at : (K,) int array
        -1: never.
    """
    env = task.gym_env
    data = env.unwrapped.data
    m = task.model
    K, T = len(seeds), task.spec.simulation.steps
    qpos, qvel = np.empty((K, T, m.nq)), np.empty((K, T, m.nv))
    act = np.empty((K, T, m.na))
    term = np.full(K, -1, dtype=np.int64)
    zero = np.zeros(env.action_space.shape)
    bar = progress.task(f"collecting {task.source.name}", K) if progress else None
    for k in range(K):
        env.reset(seed=int(seeds[k]))
        for t in range(T):
            qpos[k, t], qvel[k, t], act[k, t] = data.qpos, data.qvel, data.act
            if t == T - 1:
                break
            terminated = gym_step(env, zero if inputs is None else inputs[k, t],
                                  None if forces is None else forces[k, t])
            if terminated and term[k] < 0:
                term[k] = t + 1
        data.qfrc_applied[:] = 0.0
        if bar:
            bar.advance(1)
    if bar:
        bar.close()
    return SimBatch(qpos=qpos.reshape(K * T, -1), qvel=qvel.reshape(K * T, -1),
                    act=act.reshape(K * T, -1), controller=np.zeros((K * T, 0))), term

