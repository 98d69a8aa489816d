"""What can be benchmarked: the tasks, learners and base regressors (``dadbench list``).

Building the listing loads every task's model (mujoco, dm_control, Gymnasium) and every
learner (scikit-learn): seconds, where the listing itself is a few kilobytes. So the
listing of the discovered tasks and of the learners and bases is kept in the cache folder
(``<cache>/listing/<key>.json``) under a key that hashes everything it is made from:
dadbench's own source files, every task file found (:func:`dadbench.paths.task_dirs`) and
the model file it names (with the sizes and times of that file's folder, for includes
and assets), the installed versions of the libraries that build models and learners, and
Python's version. A hit imports none of those libraries, so ``dadbench list`` starts at
once; the warnings that loading the tasks gave are kept and shown again. Nothing is kept
while a task file is invalid or while a learner plugin (an entry point) is installed,
since their code is not in the key. :mod:`dadbench.results.reporting.catalogue_build` builds the
listing; this module imports it only on a miss, or for files named with ``--task``, which
are always loaded. Only ``dataset_hash=True`` (``--hash``) generates a dataset.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tomllib
import warnings
from importlib.metadata import PackageNotFoundError, entry_points, version
from pathlib import Path
from typing import Any

from dadbench.errors import DadbenchError
from dadbench.paths import cache_dir, models_dir, task_dirs

#: Entry-point groups whose plugins the listing shows (a plugin turns the cache off).
PLUGIN_GROUPS = ("dadbench.learners",)
#: Installed distributions whose version is part of the key.
LIBRARIES = ("mujoco", "dm_control", "gymnasium", "scikit-learn", "scipy", "numpy",
             "pydantic", "torch")
#: Listings kept in the cache folder (one per state of the inputs; the oldest go first).
KEEP = 8
_PKG = Path(__file__).resolve().parents[1]


def _model_files(toml: Path, text: str) -> list[Path]:
    """The files a task file's ``model`` key may name (the places ``load_task`` looks)."""
    try:
        model = tomllib.loads(text).get("model")
    except tomllib.TOMLDecodeError:
        return []
    if not isinstance(model, str):
        return []
    m = Path(model)
    cands = [m] if m.is_absolute() else [toml.parent / m, toml.parent.parent / "models" / m,
                                         models_dir() / m]
    return [c for c in cands if c.is_file()]


def listing_key() -> str | None:
    """The cache key of the listing as it would be built now.

    ``None`` while a plugin is installed (its code is outside the key, so the listing is
    built every time).

    Returns
    -------
    str or None
    """
    if any(entry_points(group=g) for g in PLUGIN_GROUPS):
        return None
    h = hashlib.sha256()

    def add(*parts) -> None:
        for p in parts:
            h.update(p if isinstance(p, bytes) else str(p).encode())
            h.update(b"\0")

    for p in sorted(_PKG.rglob("*.py")):
        add(p.relative_to(_PKG).as_posix(), p.read_bytes())
    for d in task_dirs():
        for p in sorted(d.glob("*.toml")):
            data = p.read_bytes()
            add(p.resolve(), data)
            for m in _model_files(p, data.decode("utf-8", "replace")):
                add(m.resolve(), m.read_bytes())
                for sib in sorted(m.parent.iterdir()):
                    st = sib.stat()
                    add(sib.name, st.st_size, st.st_mtime_ns)
    for lib in LIBRARIES:
        try:
            add(lib, version(lib))
        except PackageNotFoundError:
            add(lib, "-")
    add(sys.version)
    return h.hexdigest()[:32]


def _read(path: Path) -> dict[str, Any] | None:
    try:
        got = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    ok = (isinstance(got, dict) and isinstance(got.get("warnings"), list)
          and isinstance(got.get("catalogue"), dict)
          and all(isinstance(got["catalogue"].get(k), dict)
                  for k in ("tasks", "learners", "bases")))
    return got if ok else None


def _store(path: Path, listing: dict[str, Any]) -> None:
    """Keep ``listing`` at ``path`` and drop all but the newest :data:`KEEP`.

    The cache is an optimisation, so a folder that cannot be written is not an error.
    """
    from dadbench.fileio import atomic_write_json  # numpy: only on a miss

    try:
        atomic_write_json(path, listing)
        old = sorted(path.parent.glob("*.json"), key=lambda p: p.stat().st_mtime_ns)
        for p in old[:-KEEP]:
            p.unlink(missing_ok=True)
    except (DadbenchError, OSError):
        pass


def cached_listing(*, use_cache: bool = True) -> dict[str, Any]:
    """The discovered tasks, the learners and the bases, from the cache when its key matches.

    Else built (and kept).

    Parameters
    ----------
    use_cache : bool
        ``False`` builds the listing without reading or writing the cache.

    Returns
    -------
    dict
        ``{"catalogue": ..., "warnings": [...], "valid": bool}``.
    """
    key = listing_key() if use_cache else None
    path = None if key is None else cache_dir() / "listing" / f"{key}.json"
    got = None if path is None else _read(path)
    if got is None:
        from dadbench.results.reporting.catalogue_build import build_listing  # the slow part

        got = build_listing()
        if path is not None and got["valid"]:
            _store(path, got)
    return got


def catalogue(task_files=(), *, dataset_hash: bool = False,
              use_cache: bool = True) -> dict[str, dict]:
    """What ``dadbench list`` lists: the tasks, the learners and the base regressors.

    Parameters
    ----------
    task_files : sequence of path
        Further task TOML paths to list (``dadbench list --task FILE``), each with its
        sampling and spec hash; a missing or unreadable one is an error.
    dataset_hash : bool
        Also their split sizes and the hash of their seed-0 dataset, which is generated
        into the cache if it is not there yet (seconds to minutes).
    use_cache : bool
        ``False`` builds the listing without reading or writing the cache.

    Returns
    -------
    dict
        ``{"tasks": {id: description}, "learners": {name: description}, "bases": {...}}``.
    """
    files = []
    if task_files:  # first: a bad file fails before the listing is kept
        from dadbench.results.reporting.catalogue_build import file_entry  # loads the task

        files = [file_entry(f, dataset_hash=dataset_hash) for f in task_files]
    got = cached_listing(use_cache=use_cache)
    for text in got["warnings"]:
        warnings.warn(text, stacklevel=2)
    cat = got["catalogue"]
    cat["tasks"].update(files)
    return cat


def format_catalogue(cat: dict[str, dict]) -> str:
    """:func:`catalogue` as text, one entry a line (channels and inputs indented below).

    Parameters
    ----------
    cat : dict
        :func:`catalogue`'s result.

    Returns
    -------
    str
    """
    out = ["Tasks:"]
    for tid, t in cat["tasks"].items():
        out.append(f"  {tid:<28} d={t['state_dim']!s:<3} {t['description']}")
        if t["channels"]:
            out.append(f"  {'':<28}       channels: {', '.join(t['channels'])}")
        if t["n_inputs"]:
            out.append(f"  {'':<28}       inputs (n_u={t['n_inputs']}, policy "
                       f"{t['policy']}): {', '.join(t['inputs'])}; source {t['source']}")
        if t.get("spec_hash"):
            out.append(f"  {'':<28}       sampling: dt {t['dt']:g} s, {t['trajectories']} "
                       f"trajectories x {t['steps']} steps; spec hash {t['spec_hash']}")
        if t.get("splits"):
            sizes = ", ".join(f"{k} {n}" for k, n in t["splits"].items())
            out.append(f"  {'':<28}       splits: {sizes}; seed-0 dataset hash "
                       f"{t['dataset_hash']}")
    for title, names in (("Learners:", cat["learners"]),
                         ("Base regressors (--base):", cat["bases"])):
        out.append(title)
        out += [f"  {n:<28} {d}" for n, d in names.items()]
    return "\n".join(out)
