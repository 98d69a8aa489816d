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
#: Default folder of the run records, one JSON file per run.
RUNS_DIR = RESULTS_DIR / "runs"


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


def cache_dir(override: str | os.PathLike | None = None) -> Path:
    """The dataset cache folder.

    Precedence: the explicit ``override`` (the ``--cache-dir`` flag), then the
    ``DADBENCH_CACHE`` environment variable, then the user cache dir.
    """
    if override is not None:
        return Path(override)
    env = os.environ.get("DADBENCH_CACHE")
    if env:
        return Path(env)
    return Path(platformdirs.user_cache_dir("dadbench"))
