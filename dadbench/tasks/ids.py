"""The task-id grammar, in one place: ``<name>-v<version>`` (as Gymnasium versions env ids).

``pendulum-v0`` has name ``pendulum`` and version 0; an old task id keeps meaning the same
system after a change, which gets a new version.
"""

from __future__ import annotations

import re

from dadbench.errors import DadbenchError

#: A valid task id: lowercase name, then ``-v`` and a version number.
ID_RE = re.compile(r"^(?P<name>[a-z0-9][a-z0-9_.-]*)-v(?P<version>\d+)$")


def parse_task_id(task_id: str) -> tuple[str, int]:
    """``"cartpole-clean-v0"`` -> ``("cartpole-clean", 0)``; a malformed id is an error.

    Parameters
    ----------
    task_id : str
        The id.

    Returns
    -------
    name : str
    version : int

    Raises
    ------
    DadbenchError
        A malformed id.
    """
    m = ID_RE.match(str(task_id))
    if m is None:
        raise DadbenchError(f"task id {task_id!r} must look like 'name-v0' (lowercase, with "
                            "a version suffix): rename it")
    return m.group("name"), int(m.group("version"))


def task_name(task_id: str) -> str:
    """The name part of a task id (the id itself when it has no version suffix).

    Parameters
    ----------
    task_id : str
        The id.

    Returns
    -------
    str
    """
    m = ID_RE.match(str(task_id))
    return m.group("name") if m else str(task_id)


def task_version(task_id: str) -> int:
    """The version of a task id (0 when it has no version suffix).

    Parameters
    ----------
    task_id : str
        The id.

    Returns
    -------
    int
    """
    m = ID_RE.match(str(task_id))
    return int(m.group("version")) if m else 0
