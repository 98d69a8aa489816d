"""Gymnasium environments: every task's true system, and a learned model as a simulator.

:class:`TaskEnv` simulates a task's **true** MuJoCo system, one env step per recorded
interval ``dt``; its observation is the task's state vector (the same channels as the
dataset). :class:`LearnedDynamicsEnv` wraps a fitted one-step model the same way, so that
a policy can be trained or tested inside the learned simulator and then on the true one.

Importing this module registers every bundled task that can be an environment (a
dynamics task; a video task has frames, not a system to step) as ``dadbench/<CamelName>-v<k>``
(``pendulum-v0`` -> ``dadbench/Pendulum-v0``, ``helicopter-clean-v0`` ->
``dadbench/HelicopterClean-v0``). Gymnasium 1.x loads no plugin entry points, so::

    import gymnasium
    import dadbench.envs

    gymnasium.register_envs(dadbench.envs)   # a no-op that keeps linters quiet
    env = gymnasium.make("dadbench/Helicopter-v0")

or, without the import, ``gymnasium.make("dadbench.envs:dadbench/Helicopter-v0")``.

Action, per task kind (see ``docs/gymnasium.md``):

* **controlled** (a ``[policy]``, n_u > 0): the policy's inputs, ``Box(lo, hi)`` from
  :meth:`policy.bounds`, written into ``data.ctrl[actuator_ids]`` (other actuators 0) and
  held over the interval's ``task.substeps`` MuJoCo steps
  (:func:`~dadbench.sim.step.step_interval`, as in
  :func:`~dadbench.sim.simulate.simulate_plain`); a ``gymnasium:`` source is stepped
  through its own ``gymnasium.make`` env (:func:`~dadbench.sim.step.gym_step`, as in
  :func:`~dadbench.sim.simulate.collect_gym`).
* **closed loop** (a ``[controller]`` such as the helicopter's LQR): the action is an
  *additive offset* to the LQR command, ``Box(-w/2, w/2)`` with ``w`` the width of each
  controlled actuator's ctrlrange (the controller's ``act_bounds()``); the controller runs
  inside the step (:func:`~dadbench.sim.step.closed_loop_step`, as in
  :func:`~dadbench.sim.closed_loop.closed_loop_plain`), and its integrators are part of
  the state.
  A zero action reproduces the dataset's (noise-free) closed loop.
* **autonomous**: the actuators' ``ctrl`` (``Box`` from the ctrlrange; the data were
  collected with ``ctrl = 0``), or an empty ``Box`` of shape (0,) when the model has no
  actuators (pendulum, cartpole).

The env is noise-free: the task's process and sensor noise are not applied. Reward is
0.0 and ``terminated`` is False unless the hooks say otherwise; ``truncated`` becomes True
after ``max_steps`` steps (default ``simulation.steps - 1``, the dataset horizon).
"""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium

from dadbench.envs.learned import LearnedDynamicsEnv
from dadbench.envs.task_env import TaskEnv
from dadbench.errors import DadbenchError
from dadbench.tasks.ids import parse_task_id
from dadbench.tasks.task import discover_tasks, task_kind

#: Namespace of the registered ids.
NAMESPACE = "dadbench"

__all__ = ["NAMESPACE", "LearnedDynamicsEnv", "TaskEnv", "env_id", "register_envs"]


def env_id(task_id: str) -> str:
    """The Gymnasium id of a task id: ``helicopter-clean-v0`` -> ``dadbench/HelicopterClean-v0``.

    Parameters
    ----------
    task_id : str
        The task id.

    Returns
    -------
    str
    """
    name, version = parse_task_id(task_id)
    camel = "".join(p[:1].upper() + p[1:] for p in re.split(r"[-_.]+", name) if p)
    return f"{NAMESPACE}/{camel}-v{version}"


def register_envs(folder: str | Path | None = None) -> list[str]:
    """Register with Gymnasium every task in ``folder`` that can be an environment.

    That is a task whose kind has ``environment`` (a dynamics task, not a video task).
    Idempotent: an id already in the registry is left as it is. The entry point is lazy
    (``"dadbench.envs:TaskEnv"``, kwargs ``{"task": <id or TOML path>}``); nothing is built
    until ``gymnasium.make``.

    Parameters
    ----------
    folder : str, Path or None
        Where the task files are (default: the bundled tasks).

    Returns
    -------
    list of str
        The Gymnasium ids of the tasks found, in task-id order.
    """
    ids = []
    for tid, path in discover_tasks(None if folder is None else Path(folder)).items():
        try:
            gid = env_id(tid)
            if not task_kind(path).environment:
                continue  # a video task has frames, not a system to step
        except DadbenchError:
            continue  # a malformed task file is reported when it is loaded, not here
        if gid not in gymnasium.registry:
            ref = tid if folder is None else str(path)
            gymnasium.register(id=gid, entry_point="dadbench.envs:TaskEnv",
                               kwargs={"task": ref})
        ids.append(gid)
    return ids


register_envs()
