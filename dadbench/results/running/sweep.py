"""Sweeps: a resumable grid of (task, learner, base, seed) cells on processes or Ray.

A *cell* is one :func:`dadbench.results.running.runner.run_experiment` call. Its configuration
(:func:`dadbench.results.running.runner.run_config`) is hashed into the record's file name, so a
cell is done exactly when ``<runs>/<name>__<hash>.json`` exists and holds that hash
(:func:`dadbench.results.records.is_complete`).
Records are written atomically (``os.replace``), therefore:

* a rerun skips the finished cells and runs the rest;
* an interrupted sweep (Ctrl-C, a killed worker, a killed main process) loses only the
  cells that were running, and those rerun next time;
* a cell can never appear twice: a rerun of it replaces the same file.

Datasets are generated (or loaded from the cache) once per (task, seed, trajectories)
by the driver *before* their cells are dispatched, so parallel workers never race on a
cache file and no learner regenerates data. With Ray the driver puts each dataset into
the object store once and every cell of that (task, seed) receives the same object.

This module plans (:func:`plan` expands the grids of :mod:`dadbench.results.grids` into
cells; :func:`preflight`) and drives (:func:`run_sweep`);
:mod:`dadbench.results.running.executors` runs the cells. Library code does not print:
pass a ``progress`` object (:mod:`dadbench.progress`).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from dadbench.data.cache import cache_path, load_or_generate
from dadbench.errors import DadbenchError
from dadbench.fileio import writable_dir
from dadbench.learners import get_learner_class
from dadbench.paths import CACHE_FLAG, explicit_cache_dir
from dadbench.results.grids import (
    DEFAULT_SEEDS,
    Cell,
    Grid,
    default_grids,
    default_task_ids,
    registered_learners,
)
from dadbench.results.records import RUNS_DIR, config_hash
from dadbench.results.running.executors import (
    SweepResult,
    Tracker,
    generate_datasets,
    is_done,
    run_pool,
    run_ray,
    run_serial,
)
from dadbench.results.running.runner import preflight as preflight_run
from dadbench.results.running.runner import run_config
from dadbench.results.running.schedule import order_cells, recorded_costs
from dadbench.tasks.task import TASK_KINDS, get_task

__all__ = ["EXECUTORS", "check_learner_params", "format_status", "make_grids", "plan",
           "preflight", "run_sweep", "status"]

EXECUTORS = ("local", "ray")


# --------------------------------------------------------------------------------------
# the plan
# --------------------------------------------------------------------------------------
def _accepted(cls, params: dict) -> dict:
    names = set(cls._get_param_names())
    return {k: v for k, v in params.items() if k in names}


def check_learner_params(learners: Iterable[str], params: dict) -> None:
    """Reject a ``--param`` that none of the grid's learners takes (a likely typo).

    Parameters
    ----------
    learners : iterable of str
        The grid's learner names.
    params : dict
        The learner parameters (``--param``).

    Raises
    ------
    DadbenchError
        A parameter no learner takes.
    """
    classes = [get_learner_class(n) for n in learners]
    for k in params:
        if not any(k in c._get_param_names() for c in classes):
            raise DadbenchError(f"no learner in the sweep has a parameter {k!r}: check the "
                                "--param name against 'dadbench list'")


def plan(grids: Grid | Iterable[Grid]) -> list[Cell]:
    """Expand grids into cells, seed-major (duplicates by config hash removed).

    Parameters
    ----------
    grids : Grid or iterable of Grid
        The grids (:mod:`dadbench.results.grids`).

    Returns
    -------
    list of Cell
    """
    if isinstance(grids, Grid):
        grids = [grids]
    cells: list[Cell] = []
    seen: set[str] = set()
    tasks_cache: dict[str, Any] = {}
    for g in grids:
        task_refs = list(g.tasks) if g.tasks is not None else default_task_ids()
        learners = list(g.learners) if g.learners is not None else registered_learners()
        if not task_refs or not learners or not g.bases or not len(g.seeds):
            continue
        for ref in task_refs:
            if ref not in tasks_cache:
                tasks_cache[ref] = get_task(ref)
            task = tasks_cache[ref]
            for learner in learners:
                cls = get_learner_class(learner)
                lp = _accepted(cls, g.learner_params)
                for base in g.bases:
                    for seed in g.seeds:
                        cfg = run_config(task, learner, seed=int(seed),
                                         trajectories=g.trajectories, iterations=g.iterations,
                                         base=base, base_params=g.base_params,
                                         learner_params=lp)
                        h = config_hash(cfg)
                        if h in seen:
                            continue
                        seen.add(h)
                        cells.append(Cell(task_ref=str(ref), learner=learner, base=str(base),
                                          seed=int(seed), trajectories=g.trajectories,
                                          iterations=g.iterations,
                                          base_params=dict(g.base_params),
                                          learner_params=lp, config=cfg, config_hash=h))
    # seed-major: a sweep cut short still covers every row, with fewer seeds
    order = {c.config_hash: i for i, c in enumerate(cells)}
    cells.sort(key=lambda c: (c.seed, order[c.config_hash]))
    return cells


def status(cells: Iterable[Cell], out_dir: str | Path) -> list[dict]:
    """``{"cell", "hash", "done"}`` for each cell (``dadbench sweep --dry-run``).

    Parameters
    ----------
    cells : iterable of Cell
        Cells from :func:`plan`.
    out_dir : str or Path
        The runs folder.

    Returns
    -------
    list of dict
    """
    return [{"cell": c.label, "hash": c.config_hash, "done": is_done(c, out_dir)}
            for c in cells]


def format_status(rows: list[dict]) -> str:
    """:func:`status` as text: one line per cell, then the counts.

    Parameters
    ----------
    rows : list of dict
        :func:`status`'s rows.

    Returns
    -------
    str
    """
    lines = [f"{'done' if r['done'] else 'todo'}  {r['cell']}  {r['hash']}" for r in rows]
    return "\n".join([*lines, f"{len(rows)} cells, {sum(r['done'] for r in rows)} done"])


def make_grids(*, tasks: Sequence[str] | None = None, learners: Sequence[str] | None = None,
               bases: Sequence[str] | None = None, seeds: Sequence[int] | None = None,
               trajectories: int | None = None, iterations: int | None = None,
               base_params: dict | None = None,
               learner_params: dict | None = None) -> list[Grid]:
    """The grids of ``dadbench sweep``.

    :func:`~dadbench.results.grids.default_grids` without ``bases``, else one
    :class:`~dadbench.results.grids.Grid` of those bases.

    Parameters
    ----------
    tasks : sequence of str, optional
        Task ids (default: every default task).
    learners : sequence of str, optional
        Learner names (default: every registered learner).
    bases : sequence of str, optional
        Base regressors (default: the default grids' bases).
    seeds : sequence of int, optional
        Seeds (default: ``range(DEFAULT_SEEDS)``).
    trajectories : int, optional
        Trajectories per dataset (default: each task's).
    iterations : int, optional
        An iterative learner's iterations (default: each learner's).
    base_params : dict, optional
        The base regressor's parameters (needs ``bases``).
    learner_params : dict, optional
        Learner parameters, for the learners that take them.

    Returns
    -------
    list of Grid

    Raises
    ------
    DadbenchError
        ``base_params`` without ``bases``, or a learner parameter no learner takes.
    """
    bp, lp = dict(base_params or {}), dict(learner_params or {})
    if bp and bases is None:
        raise DadbenchError("--base-param needs --bases (the default sweep has several "
                            "base regressors): name the base, e.g. --bases rff")
    if lp:
        check_learner_params(learners or registered_learners(), lp)
    seeds = tuple(range(DEFAULT_SEEDS)) if seeds is None else tuple(seeds)
    if bases is None:
        grids = default_grids(tasks=tasks, seeds=seeds, trajectories=trajectories,
                              iterations=iterations, learners=learners)
        for g in grids:
            g.learner_params.update(lp)
        return grids
    return [Grid(tasks=tasks, learners=learners, bases=list(bases) or ["rff"], seeds=seeds,
                 trajectories=trajectories, iterations=iterations, base_params=bp,
                 learner_params=lp)]


def preflight(cells: Iterable[Cell]) -> None:
    """Check every distinct configuration of ``cells`` (seeds aside) before any data.

    Each goes through :func:`dadbench.results.running.runner.preflight`, so a bad base or
    parameter fails the whole sweep at once.

    Parameters
    ----------
    cells : iterable of Cell
        Cells from :func:`plan`.

    Raises
    ------
    DadbenchError
        The first bad configuration.
    """
    tasks, seen = {}, set()
    for c in cells:
        if c.task_ref not in tasks:
            tasks[c.task_ref] = get_task(c.task_ref)
        t = tasks[c.task_ref]
        key = (t.state_dim, c.learner, c.base, c.iterations, c.trajectories,
               json.dumps(c.base_params, sort_keys=True, default=str),
               json.dumps(c.learner_params, sort_keys=True, default=str))
        if key not in seen:
            seen.add(key)
            preflight_run(t, c.learner, seed=c.seed, trajectories=c.trajectories,
                          iterations=c.iterations, base=c.base, base_params=c.base_params,
                          learner_params=c.learner_params)


# --------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------
def _prepare_datasets(cells: list[Cell], cache, progress, *, keep: bool, jobs: int = 1,
                      blas_threads: int = 1) -> dict[tuple, Any]:
    """Generate or load each (task, seed, trajectories) dataset once, before the cells.

    The missing datasets of a kind whose generation does not keep every core busy (video:
    its physics runs on threads, its rendering on one) are made side by side on ``jobs``
    worker processes
    (:func:`~dadbench.results.running.executors.generate_datasets`); the others in the
    driver, whose generation already runs MuJoCo on every core. Returns ``{key: (dataset,
    cache info)}`` when ``keep``, else only fills the cache.
    """
    keys: dict[tuple, Cell] = {}
    for c in cells:
        keys.setdefault(c.dataset_key, c)
    out = {}
    bar = progress.task("datasets", total=len(keys)) if progress and keys else None
    side: dict[tuple, Cell] = {}
    if jobs > 1:
        for key, c in keys.items():
            task = get_task(c.task_ref)
            if (not TASK_KINDS.get(task.kind).generation_uses_all_cores and not
                    cache_path(task, seed=c.seed, trajectories=c.config["trajectories"],
                               cache=cache).is_file()):
                side[key] = c
    if len(side) > 1:
        def made(item):
            if bar:
                bar.advance(1, task=item[0], seed=item[1])

        generate_datasets([(c.task_ref, c.seed, c.config["trajectories"])
                           for c in side.values()], jobs=jobs, blas_threads=blas_threads,
                          cache=cache, done=made)
    else:
        side = {}
    for key, c in keys.items():
        if key in side and not keep:
            continue  # in the cache now; each cell loads it
        task = get_task(c.task_ref)
        got = load_or_generate(task, seed=c.seed, trajectories=c.config["trajectories"],
                               cache=cache)
        if keep:
            out[key] = got
        if bar and key not in side:
            bar.advance(1, task=key[0], seed=key[1])
    if bar:
        bar.close()
    return out


def run_sweep(cells: Sequence[Cell], *, out_dir: str | Path = RUNS_DIR,
              executor: str = "local", jobs: int | None = None,
              blas_threads: int | None = None, address: str | None = None,
              cache: str | Path | None = None, command: str | None = None,
              progress=None, max_crashes: int = 2) -> SweepResult:
    """Run every cell of ``cells`` that has no finished record in ``out_dir``.

    The cells are dispatched in :func:`dadbench.results.running.schedule.order_cells`
    order (seed major, one dataset's cells together, longest first); they share each
    dataset's RFF tuning and single-step fit through ``<cache>/shared`` (bit-identical
    records).

    Parameters
    ----------
    cells : sequence of Cell
        Cells from :func:`plan`.
    out_dir : str or Path
        The runs folder.
    executor : str
        ``"local"`` (a process pool of ``jobs`` workers; ``jobs=1`` runs in this process)
        or ``"ray"`` (Ray tasks, on the cluster at ``address`` or a local instance with
        ``jobs`` CPUs).
    jobs : int, optional
        Workers (default: the CPU count).
    blas_threads : int, optional
        BLAS threads per worker (default 1). More than one per worker only pays on an
        otherwise idle machine: on a busy one OpenBLAS threads spin against each other
        (``docs/measured.md``).
    address : str, optional
        A Ray cluster's address.
    cache : str or Path, optional
        The dataset cache (default: ``DADBENCH_CACHE`` or the user cache).
    command : str, optional
        The command line, kept in each record.
    progress : optional
        A progress reporter (:mod:`dadbench.progress`).
    max_crashes : int
        A cell whose worker process dies this many times is reported failed.

    Returns
    -------
    SweepResult
        Counts, failures (cell label, error, traceback) and timings.

    Raises
    ------
    DadbenchError
        An unknown executor, or an output or cache folder that cannot be written.
    """
    if executor not in EXECUTORS:
        raise DadbenchError(f"executor must be one of {', '.join(EXECUTORS)}, got "
                            f"{executor!r}")
    out_dir = Path(out_dir)
    new_out = not out_dir.exists()
    writable_dir(out_dir)
    if explicit_cache_dir(cache) is not None:  # a chosen cache must be writable
        try:
            writable_dir(explicit_cache_dir(cache), flag=CACHE_FLAG)
        except DadbenchError:
            if new_out:
                out_dir.rmdir()  # nothing left behind
            raise
    t0 = time.perf_counter()
    result = SweepResult(cells=len(cells))
    todo = [c for c in cells if not is_done(c, out_dir)]
    result.skipped = len(cells) - len(todo)
    # one dataset's cells together (they share tuning), longest first (a short tail)
    todo = order_cells(todo, recorded_costs(out_dir))
    if not todo:
        result.seconds = time.perf_counter() - t0
        return result
    ncpu = os.cpu_count() or 1
    jobs = max(1, int(jobs or ncpu))
    blas_threads = max(1, int(blas_threads or 1))
    t1 = time.perf_counter()
    datasets = _prepare_datasets(todo, cache, progress, keep=executor == "ray",
                                 jobs=1 if executor == "ray" else jobs,
                                 blas_threads=blas_threads)
    result.datasets_seconds = time.perf_counter() - t1
    tracker = Tracker(progress, len(todo), result)
    try:
        if executor == "ray":
            run_ray(todo, datasets, out_dir=out_dir, jobs=jobs, blas_threads=blas_threads,
                    address=address, command=command, tracker=tracker)
        elif jobs == 1:
            run_serial(todo, out_dir=out_dir, blas_threads=blas_threads, cache=cache,
                       command=command, tracker=tracker)
        else:
            run_pool(todo, out_dir=out_dir, jobs=jobs, blas_threads=blas_threads,
                     cache=cache, command=command, tracker=tracker, max_crashes=max_crashes)
    finally:
        tracker.close()
        result.seconds = time.perf_counter() - t0
    return result
