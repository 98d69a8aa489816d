"""Stage 1, tasks: what to simulate.

A task is a TOML spec plus an MJCF model (or a dm_control / Gymnasium source): its
sampling, initial states, observation channels, noise, controller and data-collection
policy. Everything here is a *definition*; stepping the system is :mod:`dadbench.sim`.
"""

from dadbench.tasks.task import (
    Task,
    TaskSpec,
    discover_tasks,
    get_task,
    load_task,
    resolve_task_id,
)
from dadbench.tasks.video_spec import VideoTask  # registers the task kind 'video'

__all__ = ["Task", "TaskSpec", "VideoTask", "discover_tasks", "get_task", "load_task", "resolve_task_id"]
