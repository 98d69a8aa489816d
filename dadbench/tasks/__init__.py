"""Stage 1, tasks: what to simulate.

A task is a TOML spec plus an MJCF model (or a dm_control / Gymnasium source): its
sampling, initial states, observation channels, noise, controller and data-collection
policy. Task kinds are peers in :data:`TASK_KINDS`: ``dynamics`` (:class:`DynamicsTask`)
and ``video`` (:class:`VideoTask`), each with what it has. Everything here is a
*definition*; stepping the system is :mod:`dadbench.sim`.
"""

from dadbench.tasks.task import (
    TASK_KINDS,
    DynamicsTask,
    Task,
    TaskKind,
    TaskSpec,
    discover_tasks,
    get_task,
    load_task,
    resolve_task_id,
    task_kind,
)
from dadbench.tasks.video_spec import VideoTask  # registers the task kind 'video'

__all__ = ["TASK_KINDS", "DynamicsTask", "Task", "TaskKind", "TaskSpec", "VideoTask",
           "discover_tasks", "get_task", "load_task", "resolve_task_id", "task_kind"]
