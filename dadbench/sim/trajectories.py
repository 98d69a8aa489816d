"""A task's clean trajectories from a seed, whatever its kind: the simulation stage's output.

:func:`simulate_task` picks the path (a ``gymnasium:`` source through its env, a closed
loop under the task's controller or an ``lqr`` policy, or an open loop through
``mujoco.rollout``) and returns the raw simulator states, the recorded inputs and the
metadata; :mod:`dadbench.data.generate` turns them into a dataset.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from dadbench.errors import DadbenchError
from dadbench.sim.closed_loop import simulate_closed_loop
from dadbench.sim.simulate import (
    collect_gym,
    gym_seeds,
    process_forces,
    sample_initial_state,
    simulate_open_loop,
)
from dadbench.tasks.mjstate import SimBatch, split_state

if TYPE_CHECKING:
    from dadbench.seeding import DatasetStreams
    from dadbench.tasks.task import Task


def simulate_task(task: Task, K: int, streams: DatasetStreams, *, threads: int | None = None, progress=None,
                  inputs: np.ndarray | None = None
                  ) -> tuple[SimBatch, np.ndarray | None, dict[str, Any]]:
    """The clean trajectories, the inputs and the metadata of ``K`` trajectories of ``task``.

    Parameters
    ----------
    task : Task
        The task.
    K : int
        Trajectories.
    streams : DatasetStreams
        The dataset's (its ``init``, ``process`` and ``policy`` are drawn from here).
    threads : int or None
        MuJoCo threads.
    progress : callable or None
        Progress callback.
    inputs : (K, T-1, n_u) array or None
        When given, replaces the policy's inputs (see
        :func:`~dadbench.data.generate.replay`).

    Returns
    -------
    batch : SimBatch
        Over K*T.
    inputs : array or None
        The recorded inputs.
    meta : dict
        The metadata.

    Raises
    ------
    DadbenchError
        Replayed inputs for a closed-loop (lqr) policy, whose starts are redrawn.
    """
    T = task.spec.simulation.steps
    rng_init, rng_proc, rng_policy = streams.init, streams.process, streams.policy
    ctrl, policy = task.controller, task.policy
    gym = task.source.kind == "gymnasium"
    meta: dict[str, Any] = {}
    U = inputs
    if U is None and policy.n_inputs and not policy.closed_loop:
        U = policy.sample(rng_policy, K, T - 1)  # its own stream: draw order is free
        if gym:  # recorded as the env's action dtype, so recorded = applied, to the bit
            U = U.astype(task.gym_env.action_space.dtype).astype(np.float64)
    if gym:
        seeds = gym_seeds(rng_init, K)
        forces = process_forces(task, rng_proc, K, T - 1)
        batch, term = collect_gym(task, seeds, U, forces, progress=progress)
        meta["termination"] = {
            "handling": "ignored: every trajectory runs its full length",
            "terminated_fraction": float(np.mean(term >= 0)),
            "terminated_at": term.tolist()}
        return batch, U, meta
    init = sample_initial_state(task, rng_init, K)

    def resample(n: int) -> np.ndarray:
        return sample_initial_state(task, rng_init, n)

    if ctrl.closed_loop:
        batch, meta["controller"], _ = simulate_closed_loop(
            task, ctrl, init, rng_proc, threads=threads, progress=progress,
            resample=resample)
        return batch, None, meta
    if policy.closed_loop:
        if inputs is not None:
            raise DadbenchError(
                f"task {task.id}: a dataset of a closed-loop (lqr) policy cannot be replayed "
                "from its seed (rejected starts are redrawn): replay an open-loop policy's "
                "dataset")
        batch, run_meta, U = simulate_closed_loop(
            task, policy.ctrl, init, rng_proc, threads=threads, progress=progress,
            offsets=policy.dither(rng_policy, K, T - 1), resample=resample)
        meta["policy_starts"] = run_meta["starts"]
        return batch, U, meta
    forces = process_forces(task, rng_proc, K, T - 1)
    full = simulate_open_loop(task, init, forces, inputs=U, threads=threads)
    meta["controller"] = ctrl.metadata()
    return split_state(task.model, full), U, meta
