"""Where dadbench finds its bundled data, keeps its cache and writes its results.

``models/`` and ``tasks/`` sit at the top of the source tree. A wheel ships them inside
the package as ``dadbench/_data/{models,tasks}`` (see ``pyproject.toml``), so an installed
dadbench finds them from any working directory; an editable install or a source checkout
uses the top-level folders.
"""

from __future__ import annotations

import os
from pathlib import Path

import platformdirs

_PKG = Path(__file__).resolve().parent

#: Default folder of the leaderboard files (``leaderboard.md``, ``.csv``) and ``figures/``,
#: relative to the working directory.
RESULTS_DIR = Path("results")
#: Default folder of the run records, one JSON file per run (``sweep``, ``leaderboard``).
RUNS_DIR = RESULTS_DIR / "runs"
#: Default folder of ``dadbench run``'s record: gitignored, so that a user's run never
#: overwrites a committed leaderboard record under ``results/runs/`` (pass ``--out
#: results/runs`` to add it to the leaderboard's input).
SCRATCH_RUNS_DIR = RESULTS_DIR / "scratch" / "runs"


def _data_dir(name: str) -> Path:
    bundled = _PKG / "_data" / name
    if bundled.is_dir():
        return bundled
    return _PKG.parent / name


def models_dir() -> Path:
    """Folder with the bundled MJCF models."""
    return _data_dir("models")


def tasks_dir() -> Path:
    """Folder with the bundled task TOML files."""
    return _data_dir("tasks")


#: Environment variable: extra task folders (``os.pathsep``-separated), searched first.
TASKS_ENV = "DADBENCH_TASKS"


def task_dirs() -> list[Path]:
    """The folders searched for task TOML files, in precedence order.

    The first file with a given id wins: each folder of ``$DADBENCH_TASKS``, then
    ``./tasks`` in the working directory (so "drop a TOML into tasks/" works for an
    installed package too), then the bundled tasks. A folder is listed once.

    Returns
    -------
    list of Path
    """
    out: list[Path] = []
    env = os.environ.get(TASKS_ENV, "")
    cands = [Path(p) for p in env.split(os.pathsep) if p.strip()]
    cands += [Path.cwd() / "tasks", tasks_dir()]
    for p in cands:
        if p.is_dir() and all(p.resolve() != q.resolve() for q in out):
            out.append(p)
    return out


#: How an explicit cache folder is named in messages.
CACHE_FLAG = "--cache-dir (or DADBENCH_CACHE)"


def explicit_cache_dir(override: str | os.PathLike | None = None) -> Path | None:
    """The cache folder when the user chose it (``--cache-dir`` or ``DADBENCH_CACHE``).

    ``None`` otherwise. A chosen folder that cannot be written is an error before any
    work; the default user cache dir only warns (the cache is an optimisation).

    Parameters
    ----------
    override : str, os.PathLike or None
        The ``--cache-dir`` flag.

    Returns
    -------
    Path or None

    Raises
    ------
    DadbenchError
        A chosen folder that cannot be written.
    """
    if override is not None or os.environ.get("DADBENCH_CACHE"):
        return cache_dir(override)
    return None


def cache_dir(override: str | os.PathLike | None = None) -> Path:
    """The dataset cache folder.

    Precedence: the explicit ``override`` (the ``--cache-dir`` flag), then the
    ``DADBENCH_CACHE`` environment variable, then the user cache dir.

    Parameters
    ----------
    override : str, os.PathLike or None
        The ``--cache-dir`` flag.

    Returns
    -------
    Path
    """
    if override is not None:
        return Path(override)
    env = os.environ.get("DADBENCH_CACHE")
    if env:
        return Path(env)
    return Path(platformdirs.user_cache_dir("dadbench"))
