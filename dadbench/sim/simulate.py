"""Seeded trajectory generation.

:func:`generate` draws initial states from the task's distribution, simulates them
(uncontrolled tasks through ``mujoco.rollout`` in MuJoCo's C threads; closed-loop tasks
through their controller type), records every ``dt`` seconds, and adds sensor noise.
:func:`simulate_plain` is the obviously-correct reference (a Python ``mj_step`` loop); the
tests assert that the fast path equals it bit for bit.

Controlled tasks (a ``[policy]``, :mod:`dadbench.tasks.policies`) record their inputs ``U``
(K, T-1, n_u): open-loop policies are sampled up front and applied through
``mujoco.rollout``'s ``control`` argument (held over each interval's substeps), an ``lqr``
policy runs in the closed loop of :mod:`dadbench.tasks.lqr`, and a ``gymnasium:`` source is
stepped through its env (:func:`collect_gym`). :func:`replay` re-simulates a dataset from
its seed with the *recorded* inputs in place of the policy; the tests assert that it
reproduces the states bit for bit.

Random streams are spawned from one :class:`numpy.random.SeedSequence` per dataset, one
stream per purpose (initial states, process noise, sensor noise, split, policy), so
changing how one is used never shifts another; the policy stream was added last, so the
datasets of autonomous tasks are unchanged by it.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from dadbench.data.dataset import Dataset, make_splits
from dadbench.errors import DadbenchError, DivergenceError
from dadbench.tasks.channels import SimBatch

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
    ``qvel``, then actuator activations ``act`` (see :class:`~dadbench.tasks.task.InitialStateSpec`).

    Returns
    -------
    (n, nstate) array in ``mjSTATE_FULLPHYSICS`` layout.
    """
    from dadbench.tasks.task import init_width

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


def _controls(task, forces: np.ndarray | None, inputs: np.ndarray | None):
    """``mujoco.rollout`` control array and spec for process forces and/or inputs.

    Returns ``(control, spec)``: control (n, (T-1) * substeps, nu + nv), or ``(None, 0)``.
    """
    parts, spec = [], 0
    if inputs is not None:
        from dadbench.tasks.policies import full_ctrl

        parts.append(np.repeat(full_ctrl(task, inputs), task.substeps, axis=1))
        spec |= mujoco.mjtState.mjSTATE_CTRL
    if forces is not None:
        parts.append(forces)
        spec |= mujoco.mjtState.mjSTATE_QFRC_APPLIED
    if not parts:
        return None, 0
    return (parts[0] if len(parts) == 1 else np.concatenate(parts, axis=2)), int(spec)


def simulate_open_loop(task, initial_state: np.ndarray, forces: np.ndarray | None, *,
                       inputs: np.ndarray | None = None,
                       threads: int | None = None) -> np.ndarray:
    """Fast path: every trajectory through ``mujoco.rollout`` in C threads.

    Parameters
    ----------
    initial_state : (n, nstate) full-physics states.
    forces : (n, (T-1) * substeps, nv) generalized forces, or None.
    inputs : (n, T-1, n_u) the policy's inputs, each held over its interval, or None.

    Returns
    -------
    (n, T, nstate) recorded full-physics states, the initial state included.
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


def simulate_plain(task, initial_state: np.ndarray, forces: np.ndarray | None, *,
                   inputs: np.ndarray | None = None) -> np.ndarray:
    """Reference: one ``mj_step`` at a time in Python. Same output as the fast path."""
    m = task.model
    d = mujoco.MjData(m)
    T, sub = task.spec.simulation.steps, task.substeps
    n, nstate = initial_state.shape
    rec = np.empty((n, T, nstate))
    buf = np.empty(nstate)
    ids = None if inputs is None else task.policy.actuator_ids
    for k in range(n):
        mujoco.mj_resetData(m, d)
        mujoco.mj_setState(m, d, initial_state[k], STATE_SPEC)
        rec[k, 0] = initial_state[k]
        for i in range((T - 1) * sub):
            if forces is not None:
                d.qfrc_applied[:] = forces[k, i]
            if inputs is not None:
                d.ctrl[:] = 0.0
                d.ctrl[ids] = inputs[k, i // sub]
            mujoco.mj_step(m, d)
            if (i + 1) % sub == 0:
                mujoco.mj_getState(m, d, buf, STATE_SPEC)
                rec[k, (i + 1) // sub] = buf
    return rec


def gym_seeds(rng: np.random.Generator, n: int) -> np.ndarray:
    """The ``reset(seed=...)`` of each of ``n`` trajectories of a gymnasium source."""
    return rng.integers(0, 2**31 - 1, size=n)


def collect_gym(task, seeds: np.ndarray, inputs: np.ndarray | None,
                forces: np.ndarray | None, *, progress=None):
    """Trajectories of a ``gymnasium:`` source through its ``gymnasium.make`` env.

    Each trajectory starts from ``env.reset(seed=seeds[k])`` and applies ``inputs[k, t]``
    with ``env.step`` (the env's frame skip), with the process forces, if any, in
    ``data.qfrc_applied`` over the step. The env's ``terminated`` flag does not stop the
    trajectory (see :mod:`dadbench.tasks.sources`); the step at which it first fired is returned.

    Returns
    -------
    SimBatch flattened over (K*T), and terminated_at (K,) int (-1: never).
    """
    env = task.gym_env
    data = env.unwrapped.data
    m = task.model
    K, T = len(seeds), task.spec.simulation.steps
    qpos, qvel = np.empty((K, T, m.nq)), np.empty((K, T, m.nv))
    act = np.empty((K, T, m.na))
    term = np.full(K, -1, dtype=np.int64)
    dtype = env.action_space.dtype
    bar = progress.task(f"collecting {task.source.name}", K) if progress else None
    for k in range(K):
        env.reset(seed=int(seeds[k]))
        for t in range(T):
            qpos[k, t], qvel[k, t], act[k, t] = data.qpos, data.qvel, data.act
            if t == T - 1:
                break
            if forces is not None:
                data.qfrc_applied[:] = forces[k, t * task.substeps]
            a = (np.zeros(env.action_space.shape, dtype=dtype) if inputs is None
                 else inputs[k, t].astype(dtype))
            _, _, terminated, _, _ = env.step(a)
            if terminated and term[k] < 0:
                term[k] = t + 1
        data.qfrc_applied[:] = 0.0
        if bar:
            bar.advance(1)
    if bar:
        bar.close()
    return SimBatch(qpos=qpos.reshape(K * T, -1), qvel=qvel.reshape(K * T, -1),
                    act=act.reshape(K * T, -1), controller=np.zeros((K * T, 0))), term


def streams(seed: int):
    # spawn(5): the first four children are the streams of the earlier spawn(4), so
    # adding the policy stream shifted none of them
    ss = np.random.SeedSequence(int(seed))
    return [np.random.default_rng(s) for s in ss.spawn(5)]


def _simulate(task, K: int, seed: int, *, threads=None, progress=None, inputs=None):
    """The clean trajectories (SimBatch over K*T), the inputs (or None) and the metadata.

    ``inputs``, when given, replaces the policy's inputs (see :func:`replay`).
    """
    T = task.spec.simulation.steps
    rng_init, rng_proc, _, _, rng_policy = streams(seed)
    ctrl, policy = task.controller, task.policy
    gym = task.source.kind == "gymnasium"
    meta: dict = {}
    U = inputs
    if U is None and policy.n_inputs and not policy.closed_loop:
        U = policy.sample(rng_policy, K, T - 1)  # its own stream: draw order is free
        if gym:  # recorded as the env's action dtype, so recorded = applied, to the bit
            U = U.astype(task.gym_env.action_space.dtype).astype(np.float64)
    if gym:
        seeds = gym_seeds(rng_init, K)
        forces = process_forces(task, rng_proc, K)
        batch, term = collect_gym(task, seeds, U, forces, progress=progress)
        meta["termination"] = {
            "handling": "ignored: every trajectory runs its full length",
            "terminated_fraction": float(np.mean(term >= 0)),
            "terminated_at": term.tolist()}
        return batch, U, meta
    init = sample_initial_state(task, rng_init, K)
    if ctrl.closed_loop:
        batch, meta["controller"], _ = ctrl.simulate(
            init, rng_proc, threads=threads, progress=progress,
            resample=lambda n: sample_initial_state(task, rng_init, n))
        return batch, None, meta
    if policy.closed_loop:
        if inputs is not None:
            raise DadbenchError(
                f"task {task.id}: a dataset of a closed-loop (lqr) policy cannot be replayed "
                "from its seed (rejected starts are redrawn): replay an open-loop policy's "
                "dataset")
        batch, run_meta, U = policy.ctrl.simulate(
            init, rng_proc, threads=threads, progress=progress,
            offsets=policy.dither(rng_policy, K, T - 1),
            resample=lambda n: sample_initial_state(task, rng_init, n))
        meta["policy_starts"] = run_meta["starts"]
        return batch, U, meta
    forces = process_forces(task, rng_proc, K)
    full = simulate_open_loop(task, init, forces, inputs=U, threads=threads)
    meta["controller"] = ctrl.metadata()
    return split_state(task.model, full), U, meta


def generate(task, *, seed: int, trajectories: int | None = None, threads: int | None = None,
             progress=None) -> Dataset:
    """Generate a task's dataset.

    Parameters
    ----------
    task : Task
    seed : int
        Seeds every random draw (initial states, process and sensor noise, split, policy).
    trajectories : int, optional
        Overrides the task's trajectory count ``K``.

    Returns
    -------
    Dataset with ``states`` and ``obs`` of shape (K, T, d), and ``inputs`` (K, T-1, n_u)
    for a controlled task (``None`` for an autonomous one).
    """
    K = int(trajectories or task.spec.simulation.trajectories)
    T = task.spec.simulation.steps
    _, _, rng_sensor, rng_split, _ = streams(seed)
    batch, U, extra = _simulate(task, K, seed, threads=threads, progress=progress)
    clean = _observe_checked(task, batch, K, T)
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
        "controller": extra.pop("controller", task.controller.metadata()),
    }
    if task.source.kind != "mjcf":
        meta["source"] = task.source_text
    if U is not None:
        meta["inputs"] = task.input_names
        meta["policy"] = task.policy.metadata()
    meta.update(extra)
    return Dataset(states=clean, obs=obs, splits=splits, meta=meta, inputs=U)


def _observe_checked(task, batch, K: int, T: int) -> np.ndarray:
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
    return clean


def replay(task, dataset: Dataset) -> np.ndarray:
    """Re-simulate ``dataset``'s clean states (K, T, d) from its seed, applying its
    *recorded* inputs instead of the policy (the true simulator, not a model).

    For a dataset made by :func:`generate` this reproduces ``dataset.states`` bit for bit;
    an input array edited by hand gives that input's true response.
    """
    seed = dataset.meta.get("seed")
    if seed is None:
        raise DadbenchError("the dataset has no 'seed' in its metadata: replay needs a "
                            "dataset made by dadbench")
    K, T = dataset.states.shape[:2]
    if T != task.spec.simulation.steps:
        raise DadbenchError(f"the dataset has {T} states per trajectory, task {task.id} "
                            f"{task.spec.simulation.steps}: replay it with its own task")
    if dataset.n_inputs != task.n_inputs:
        raise DadbenchError(f"the dataset has {dataset.n_inputs} inputs, task {task.id} "
                            f"{task.n_inputs}: replay it with its own task")
    batch, _, _ = _simulate(task, K, int(seed), inputs=dataset.inputs)
    return _observe_checked(task, batch, K, T)
