"""Task kinds: the ``kind`` key of a task file names one, and each is a peer.

A kind (:class:`TaskKind`) names its TOML schema, the :class:`~dadbench.tasks.task.Task`
subclass that loads it, and whether it can be stepped as a Gymnasium environment.
:data:`TASK_KINDS` holds them: ``dynamics`` (the default, registered by
:mod:`dadbench.tasks.task`) and ``video`` (:mod:`dadbench.tasks.video_spec`). A caller asks
the kind what a task has (:func:`task_kind` reads it from the file without loading it).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from dadbench.registry import Registry

__all__ = ["TASK_KINDS", "Kind", "TaskKind", "task_kind"]


class TaskKind(Protocol):
    """A kind of task: the ``kind`` key of its TOML file names it."""

    name: str           # the TOML ``kind`` ("dynamics" when the key is absent)
    schema: type        # the pydantic model of its TOML file
    task_class: type    # the Task subclass that loads it
    environment: bool   # whether it can be stepped as a Gymnasium env (dadbench.envs)
    #: whether generating one dataset already keeps every core busy (MuJoCo's batch
    #: threads); a sweep generates the missing datasets of the other kinds (video: its
    #: rendering runs on one thread) side by side in worker processes
    generation_uses_all_cores: bool


@dataclass(frozen=True)
class Kind:
    """A :class:`TaskKind` as plain data."""

    name: str
    schema: type
    task_class: type
    environment: bool
    generation_uses_all_cores: bool = True
    description: str = ""


#: The task kinds, by their TOML ``kind`` key.
TASK_KINDS: Registry[TaskKind] = Registry("task kind")


def task_kind(path: str | Path) -> TaskKind:
    """The kind of the task file ``path`` (its ``kind`` key), read without loading it.

    Parameters
    ----------
    path : str or Path
        The task file.

    Returns
    -------
    TaskKind
    """
    try:
        kind = tomllib.loads(Path(path).read_text(encoding="utf-8")).get("kind", "dynamics")
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError):
        kind = "dynamics"  # load_task reports the problem
    return TASK_KINDS.get(str(kind))
