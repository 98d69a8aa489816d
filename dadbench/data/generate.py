"""Datasets from the simulator: observe, check, add sensor noise, split.

:func:`generate` simulates a task (:func:`~dadbench.sim.trajectories.simulate_task`),
maps the states through the task's observation channels, refuses a diverged simulation,
adds sensor noise and draws the split. :func:`replay` re-simulates a dataset from its seed
with the *recorded* inputs in place of the policy; the tests assert that it reproduces
the states bit for bit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from dadbench.budget import check_dataset_budget
from dadbench.data.dataset import Dataset, make_splits, split_sizes
from dadbench.data.video import generate_video
from dadbench.errors import DadbenchError, DivergenceError
from dadbench.seeding import DatasetStreams
from dadbench.sim import mjlog
from dadbench.sim.trajectories import simulate_task
from dadbench.tasks.mjstate import SimBatch
from dadbench.tasks.shift import shift_seed, shifted_task

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

#: Bump when generation changes in a way that alters datasets; part of the cache key.
GENERATOR_VERSION = 1


def generate(task: Task, *, seed: int, trajectories: int | None = None, threads: int | None = None,
             progress=None) -> Dataset:
    """Generate a task's dataset.

    Parameters
    ----------
    task : Task
        The task.
    seed : int
        Seeds every random draw (initial states, process and sensor noise, split, policy).
    trajectories : int, optional
        Overrides the task's trajectory count ``K``.
    threads : int or None
        MuJoCo threads.
    progress : callable or None
        Progress callback.

    Returns
    -------
    Dataset
        ``states`` and ``obs`` of shape (K, T, d), and ``inputs`` (K, T-1, n_u) for a
        controlled task (``None`` for an autonomous one).
    """
    check_dataset_budget(task, trajectories)  # memory, steps, frames: before any work
    if task.kind == "video":  # rendered frames -> PCA coefficients (dadbench.data.video)
        return generate_video(task, seed=seed, trajectories=trajectories, progress=progress)
    K = int(trajectories or task.spec.simulation.trajectories)
    T = task.spec.simulation.steps
    split_sizes(K, task.spec.split)  # the split sizes work
    streams = DatasetStreams.of(seed)
    with mjlog.captured():  # MuJoCo's warnings: one line, or none beside an error
        batch, U, extra = simulate_task(task, K, streams, threads=threads,
                                        progress=progress)
        clean = observe_checked(task, batch, K, T)
    obs = clean.copy()
    sensor = task.spec.noise.sensor
    if sensor > 0:
        scale = clean.reshape(-1, clean.shape[-1]).std(axis=0)
        obs = clean + streams.sensor.normal(size=clean.shape) * (sensor * scale)
    splits = make_splits(K, task.spec.split, streams.split)
    if task.spec.shift is not None:  # the shifted test split, appended after the K
        clean, obs, U, splits["shift"] = append_shift(task, seed, clean, obs, U,
                                                      threads=threads)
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
    if task.spec.shift is not None:
        meta["shift"] = dict(task.spec.shift.model_dump(mode="json"),
                             seed=shift_seed(seed))
    return Dataset(states=clean, obs=obs, splits=splits, meta=meta, inputs=U)


def append_shift(task: Task, seed: int, clean: np.ndarray, obs: np.ndarray,
                 U: np.ndarray | None, *, threads: int | None = None):
    """Simulate ``task``'s shifted twin and append its trajectories.

    The twin is :func:`~dadbench.tasks.shift.shifted_task`'s. Its sensor noise has the
    in-distribution channel scale (the same sensor), drawn from the shifted seed's own
    stream.

    Parameters
    ----------
    task : Task
        The task (with a ``[shift]`` table).
    seed : int
        The dataset seed.
    clean : (K, T, d) array
        Clean states so far.
    obs : (K, T, d) array
        Observations so far.
    U : (K, T-1, n_u) array or None
        Inputs so far.
    threads : int or None
        MuJoCo threads.

    Returns
    -------
    clean, obs, U : arrays
        With the shifted trajectories appended.
    shift : int array
        The shift split's indices.
    """
    twin = shifted_task(task)
    sh = task.spec.shift
    frac = sh.fraction if sh.fraction is not None else task.spec.split.test
    Ks, T = max(1, int(round(frac * clean.shape[0]))), clean.shape[1]
    shifted = DatasetStreams.of(shift_seed(seed))
    batch, U2, _ = simulate_task(twin, Ks, shifted, threads=threads)
    clean2 = observe_checked(twin, batch, Ks, T)
    obs2 = clean2.copy()
    if task.spec.noise.sensor > 0:
        scale = clean.reshape(-1, clean.shape[-1]).std(axis=0)
        obs2 = clean2 + shifted.sensor.normal(size=clean2.shape) * (
            task.spec.noise.sensor * scale)
    idx = np.arange(clean.shape[0], clean.shape[0] + Ks)
    U_all = None if U is None else np.concatenate([U, U2], axis=0)
    return (np.concatenate([clean, clean2]), np.concatenate([obs, obs2]), U_all, idx)


def observe_checked(task: Task, batch: SimBatch, K: int, T: int) -> np.ndarray:
    """The task's state vectors of ``batch``; non-finite or huge values are an error.

    Parameters
    ----------
    task : Task
        The task.
    batch : SimBatch
        Simulator states over K*T.
    K : int
        Trajectories.
    T : int
        States per trajectory.

    Returns
    -------
    (K, T, d) array

    Raises
    ------
    DivergenceError
        Non-finite or huge values.
    """
    clean = task.observe(batch).reshape(K, T, -1)
    # MuJoCo calls a value beyond mjMAXVAL (1e10) unstable; auto-reset is off (Task.model)
    sane = np.isfinite(clean) & (np.abs(clean) < mujoco.mjMAXVAL)
    if not np.all(sane):
        bad = int(np.sum(~np.all(sane, axis=(1, 2))))
        raise DivergenceError(
            f"task {task.id}: the simulation became unstable (NaN, inf or beyond 1e10) in "
            f"{bad} of {K} trajectories: lower the initial-state ranges or the time step in "
            "the task file"
        )
    return clean


def replay(task: Task, dataset: Dataset) -> np.ndarray:
    """Re-simulate ``dataset``'s clean states from its seed, applying its *recorded* inputs.

    The inputs replace the policy (the true simulator, not a model). For a dataset made by
    :func:`generate` this reproduces ``dataset.states`` bit for bit; an input array edited
    by hand gives that input's true response.

    Parameters
    ----------
    task : Task
        The dataset's task.
    dataset : Dataset
        The dataset.

    Returns
    -------
    (K, T, d) array

    Raises
    ------
    DadbenchError
        No seed in the metadata, or a length or input width other than the task's.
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
    shift = dataset.splits.get("shift")
    Ks = 0 if shift is None else len(shift)  # the shifted split: its twin, its own seed
    U = dataset.inputs
    with mjlog.captured():
        batch, _, _ = simulate_task(task, K - Ks, DatasetStreams.of(int(seed)),
                                    inputs=None if U is None else U[: K - Ks])
        out = observe_checked(task, batch, K - Ks, T)
        if Ks:
            batch, _, _ = simulate_task(shifted_task(task), Ks,
                                        DatasetStreams.of(shift_seed(int(seed))),
                                        inputs=None if U is None else U[K - Ks:])
            out = np.concatenate([out, observe_checked(task, batch, Ks, T)])
        return out
