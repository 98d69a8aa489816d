"""Seeded trajectory generation.

:func:`generate` draws initial states from the task's distribution, simulates them
(uncontrolled tasks through ``mujoco.rollout`` in MuJoCo's C threads; closed-loop tasks
through their controller type), records every ``dt`` seconds, and adds sensor noise.
:func:`simulate_plain` is the obviously-correct reference (a Python ``mj_step`` loop); the
tests assert that the fast path equals it bit for bit.

Random streams are spawned from one :class:`numpy.random.SeedSequence` per dataset, one
stream per purpose (initial states, process noise, sensor noise, split), so changing how
one is used never shifts another.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from dadbench.channels import SimBatch
from dadbench.data import Dataset, make_splits
from dadbench.errors import DivergenceError

#: Bump when generation changes in a way that alters datasets; part of the cache key.
GENERATOR_VERSION = 1

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS

_BITS = [1 << i for i in range(15)]


def state_offsets(model: mujoco.MjModel, spec: int = STATE_SPEC) -> dict[int, slice]:
    """Slices of each ``mjtState`` component inside a state vector of layout ``spec``."""
    out, off = {}, 0
    for bit in _BITS:
        if spec & bit:
            n = mujoco.mj_stateSize(model, bit)
            out[bit] = slice(off, off + n)
            off += n
    return out


def split_state(model: mujoco.MjModel, states: np.ndarray) -> SimBatch:
    """Split full-physics state vectors (..., nstate) into a :class:`SimBatch` (flattened)."""
    off = state_offsets(model)
    flat = states.reshape(-1, states.shape[-1])
    n = flat.shape[0]
    q = flat[:, off[mujoco.mjtState.mjSTATE_QPOS]]
    v = flat[:, off[mujoco.mjtState.mjSTATE_QVEL]]
    a = flat[:, off[mujoco.mjtState.mjSTATE_ACT]]
    return SimBatch(qpos=q, qvel=v, act=a, controller=np.zeros((n, 0)))


def sample_initial_state(task, rng: np.random.Generator, n: int) -> np.ndarray:
    """Draw ``n`` initial full-physics states from the task's uniform ranges.

    Draws in the order the TOML lists them: ``qpos`` offsets, ``attitude`` rotations,
    ``qvel``, then actuator activations ``act`` (see :class:`~dadbench.tasks.InitialStateSpec`).

    Returns
    -------
    (n, nstate) array in ``mjSTATE_FULLPHYSICS`` layout.
    """
    from dadbench.tasks import init_width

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


def process_forces(task, rng: np.random.Generator, n: int) -> np.ndarray | None:
    """Random generalized forces, one draw per recorded interval, held over its substeps.

    Returns
    -------
    (n, (T-1) * substeps, nv) array, or ``None`` when the task has no process noise.
    """
    std = task.spec.noise.process
    if std == 0:
        return None
    T = task.spec.simulation.steps
    f = rng.normal(0.0, std, size=(n, T - 1, task.model.nv))
    return np.repeat(f, task.substeps, axis=1)


def simulate_open_loop(task, initial_state: np.ndarray, forces: np.ndarray | None, *,
                       threads: int | None = None) -> np.ndarray:
    """Fast path: every trajectory through ``mujoco.rollout`` in C threads.

    Returns
    -------
    (n, T, nstate) recorded full-physics states, the initial state included.
    """
    m = task.model
    T, sub = task.spec.simulation.steps, task.substeps
    n = initial_state.shape[0]
    nthread = max(1, min(threads or os.cpu_count() or 1, n))
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    kwargs = {}
    if forces is not None:
        kwargs = dict(control=forces, control_spec=mujoco.mjtState.mjSTATE_QFRC_APPLIED)
    nstep = (T - 1) * sub
    if nthread == 1:
        datas = datas[0]
    states, _ = mj_rollout.rollout(m, datas, initial_state, nstep=nstep, **kwargs)
    rec = np.empty((n, T, initial_state.shape[1]))
    rec[:, 0] = initial_state
    rec[:, 1:] = states[:, sub - 1 :: sub]
    return rec


def simulate_plain(task, initial_state: np.ndarray, forces: np.ndarray | None) -> np.ndarray:
    """Reference: one ``mj_step`` at a time in Python. Same output as the fast path."""
    m = task.model
    d = mujoco.MjData(m)
    T, sub = task.spec.simulation.steps, task.substeps
    n, nstate = initial_state.shape
    rec = np.empty((n, T, nstate))
    buf = np.empty(nstate)
    for k in range(n):
        mujoco.mj_resetData(m, d)
        mujoco.mj_setState(m, d, initial_state[k], STATE_SPEC)
        rec[k, 0] = initial_state[k]
        for i in range((T - 1) * sub):
            if forces is not None:
                d.qfrc_applied[:] = forces[k, i]
            mujoco.mj_step(m, d)
            if (i + 1) % sub == 0:
                mujoco.mj_getState(m, d, buf, STATE_SPEC)
                rec[k, (i + 1) // sub] = buf
    return rec


def _streams(seed: int):
    ss = np.random.SeedSequence(int(seed))
    return [np.random.default_rng(s) for s in ss.spawn(4)]


def generate(task, *, seed: int, trajectories: int | None = None, threads: int | None = None,
             progress=None) -> Dataset:
    """Generate a task's dataset.

    Parameters
    ----------
    task : Task
    seed : int
        Seeds every random draw (initial states, process and sensor noise, split).
    trajectories : int, optional
        Overrides the task's trajectory count ``K``.

    Returns
    -------
    Dataset with ``states`` and ``obs`` of shape (K, T, d).
    """
    K = int(trajectories or task.spec.simulation.trajectories)
    T = task.spec.simulation.steps
    rng_init, rng_proc, rng_sensor, rng_split = _streams(seed)
    init = sample_initial_state(task, rng_init, K)
    ctrl = task.controller
    if ctrl.closed_loop:
        states, controller_meta = ctrl.simulate(
            init, rng_proc, threads=threads, progress=progress,
            resample=lambda n: sample_initial_state(task, rng_init, n))
        batch = states  # controller returns a SimBatch flattened over (K*T)
    else:
        forces = process_forces(task, rng_proc, K)
        full = simulate_open_loop(task, init, forces, threads=threads)
        batch = split_state(task.model, full)
        controller_meta = ctrl.metadata()
    clean = task.observe(batch).reshape(K, T, -1)
    # MuJoCo calls a value beyond mjMAXVAL (1e10) unstable; auto-reset is off (tasks.py)
    sane = np.isfinite(clean) & (np.abs(clean) < mujoco.mjMAXVAL)
    if not np.all(sane):
        bad = int(np.sum(~np.all(sane, axis=(1, 2))))
        raise DivergenceError(
            f"task {task.id}: the simulation became unstable (NaN, inf or beyond 1e10) in "
            f"{bad} of {K} trajectories: lower the initial-state ranges or the time step in "
            "the task file"
        )
    obs = clean.copy()
    sensor = task.spec.noise.sensor
    if sensor > 0:
        scale = clean.reshape(-1, clean.shape[-1]).std(axis=0)
        obs = clean + rng_sensor.normal(size=clean.shape) * (sensor * scale)
    splits = make_splits(K, task.spec.split, rng_split)
    meta = {
        "task_id": task.id,
        "spec_hash": task.spec_hash,
        "seed": int(seed),
        "trajectories": K,
        "steps": T,
        "dt": task.spec.simulation.dt,
        "channels": task.channel_names,
        "generator_version": GENERATOR_VERSION,
        "mujoco_version": mujoco.__version__,
        "sensor_noise": sensor,
        "process_noise": task.spec.noise.process,
        "controller": controller_meta,
    }
    return Dataset(states=clean, obs=obs, splits=splits, meta=meta)
