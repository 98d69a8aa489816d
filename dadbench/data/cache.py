"""The dataset cache: one file per (task spec, seed, trajectory count, generator).

The cache key is a content hash of the model XML, the task spec, the seed, the
trajectory count and the generator version. A cache file whose checksum does not match
is regenerated with a warning.
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dadbench.data.dataset import (
    CorruptCache,
    Dataset,
    load_dataset,
    save_dataset,
    validate_dataset,
)
from dadbench.data.generate import GENERATOR_VERSION, generate
from dadbench.errors import DadbenchError
from dadbench.paths import cache_dir

if TYPE_CHECKING:
    from dadbench.tasks.task import Task


def cache_key(task: Task, seed: int, trajectories: int) -> str:
    """The cache file name of a dataset: spec hash, seed, count and generator version.

    Parameters
    ----------
    task : Task
        The task.
    seed : int
        The dataset seed.
    trajectories : int
        The trajectory count K.

    Returns
    -------
    str
    """
    h = hashlib.sha256()
    h.update(task.spec_hash.encode())
    h.update(f"|seed={int(seed)}|K={int(trajectories)}|gen={GENERATOR_VERSION}".encode())
    return h.hexdigest()[:20]


def cache_path(task: Task, *, seed: int, trajectories: int | None = None,
               cache: str | Path | None = None) -> Path:
    """Where the cache keeps the task's dataset for ``seed`` (it may not be there yet).

    Parameters
    ----------
    task : Task
        The task.
    seed : int
        The dataset seed.
    trajectories : int or None
        Overrides the task's trajectory count.
    cache : str, Path or None
        The cache folder (default: :func:`dadbench.paths.cache_dir`).

    Returns
    -------
    Path
        ``<cache>/<task id>/<cache key>.npz``.
    """
    K = int(trajectories or task.spec.simulation.trajectories)
    return cache_dir(cache) / task.id / f"{cache_key(task, seed, K)}.npz"


def load_or_generate(task: Task, *, seed: int, trajectories: int | None = None,
                     cache: str | Path | None = None, use_cache: bool = True,
                     progress=None) -> tuple[Dataset, dict[str, Any]]:
    """Return the task's dataset for ``seed``, from the cache when it is there.

    Parameters
    ----------
    task : Task
        The task.
    seed : int
        The dataset seed.
    trajectories : int or None
        Overrides the task's trajectory count.
    cache : str, Path or None
        The cache folder (default: :func:`dadbench.paths.cache_dir`).
    use_cache : bool
        Read and write the cache (False: always generate, write nothing).
    progress : callable or None
        Progress callback.

    Returns
    -------
    dataset : Dataset
    info : dict
        Whether it was a cache hit (or regenerated) and where it lives.
    """
    K = int(trajectories or task.spec.simulation.trajectories)
    path = cache_path(task, seed=seed, trajectories=K, cache=cache)
    folder, key = path.parent, path.stem
    info = {"cache_path": str(path), "cache_hit": False}
    if use_cache and path.is_file():
        try:
            ds = load_dataset(path, require_sidecar=True)
            if ds.file.get("cache_key") != key:
                raise CorruptCache(f"{path}: it holds the dataset of cache key "
                                   f"{ds.file.get('cache_key')!r}, not {key!r} (copied over "
                                   "another file?)")
            validate_dataset(ds, source=str(path), n_inputs=task.n_inputs,
                             state_dim=task.state_dim if task.fixed_dim else None)
            if task.channels_of(ds.states.shape[2]) is None:
                raise CorruptCache(f"{path}: state dimension {ds.states.shape[2]} is more "
                                   f"than the task's {task.state_dim}")
            info["cache_hit"] = True
            return ds, info
        except DadbenchError as exc:  # the cache is disposable: any bad file is rebuilt
            warnings.warn(f"dataset cache file is corrupt ({getattr(exc, 'problem', exc)}); "
                          "regenerating it", stacklevel=2)
            info["cache_regenerated"] = True
    ds = generate(task, seed=seed, trajectories=K, progress=progress)
    if use_cache:
        made, p = [], folder  # the folders this write creates, deepest first
        while not p.exists() and p != p.parent:
            made.append(p)
            p = p.parent
        try:
            save_dataset(ds, path, cache_key=key)
        except DadbenchError as exc:
            drop_entry(path, made)
            warnings.warn(f"could not write the dataset cache ({exc}); continuing", stacklevel=2)
    return ds, info


def drop_entry(path: Path, made: list[Path] = ()) -> None:
    """After a failed write (a full disk), leave no entry of ``path``.

    Neither a pair that only looks complete nor the old (corrupt) one it was to replace is
    left, and the folders the write created (``made``, deepest first) are removed while
    empty.

    Parameters
    ----------
    path : Path
        The entry's .npz.
    made : list of Path
        Folders the write created.
    """
    for p in (path, path.with_suffix(".json")):
        try:
            if p.is_file() or p.is_symlink():
                p.unlink()
        except OSError:
            pass
    for d in made:
        try:
            d.rmdir()
        except OSError:
            break
