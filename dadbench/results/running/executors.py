"""Where sweep cells run: in this process, on a process pool, or as Ray tasks.

:func:`dadbench.results.running.sweep.run_sweep` picks the executor. Every executor reports each
finished cell to a :class:`Tracker` and never raises for a failing cell (the failure is
reported); a worker that dies (killed, out of memory, a segfault) costs only the cells
it was running, which are rerun at most ``max_crashes`` times.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing as mp
import os
import signal
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from threadpoolctl import threadpool_limits

from dadbench.data.cache import load_or_generate
from dadbench.errors import DadbenchError, first_line
from dadbench.model.tuning_cache import sharing
from dadbench.paths import cache_dir
from dadbench.results.records import is_complete_file, write_record
from dadbench.results.running.runner import run_experiment
from dadbench.tasks.task import get_task
from dadbench.threads import pin_blas

if TYPE_CHECKING:
    from dadbench.results.grids import Cell


# --------------------------------------------------------------------------------------
# one cell
# --------------------------------------------------------------------------------------
def run_cell(cell: Cell, *, out_dir: str | Path | None, cache: str | Path | None = None,
             command: str | None = None, dataset=None) -> dict:
    """Run one cell and return an outcome dict (never raises for a failing cell).

    With ``out_dir`` the record is written there (atomically) by the worker itself, so a
    finished cell survives whatever happens to the driver. The cells of one dataset share
    their RFF tuning and single-step fit through ``<cache dir>/shared``
    (:mod:`dadbench.model.tuning_cache`); records are bit-identical to unshared runs.

    Parameters
    ----------
    cell : Cell
        The cell (:class:`~dadbench.results.grids.Cell`).
    out_dir : str or Path or None
        The runs folder; ``None`` writes nothing.
    cache : str or Path, optional
        The dataset cache (default: ``DADBENCH_CACHE`` or the user cache).
    command : str, optional
        The command line, kept in each record.
    dataset : Dataset, optional
        The cell's dataset, when the driver made it (Ray).

    Returns
    -------
    dict
        ``{"status": "ok", "record": ...}`` or ``{"status": "failed", "error": ...,
        "traceback": ...}``.
    """
    t0 = time.perf_counter()
    try:
        with sharing(shared_dir(cache)):
            rec = run_experiment(cell.task_ref, cell.learner, out_dir=out_dir, cache=cache,
                                 command=command, dataset=dataset, **cell.run_kwargs())
        if rec["config_hash"] != cell.config_hash:  # the plan and the run must agree
            raise RuntimeError(f"record config hash {rec['config_hash']} differs from the "
                               f"planned {cell.config_hash}")
        return {"status": "ok", "record": rec, "seconds": time.perf_counter() - t0}
    except Exception as exc:
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(), "seconds": time.perf_counter() - t0}


def shared_dir(cache: str | Path | None = None) -> Path:
    """The folder of the work the cells of a dataset share (tunings, single-step fits).

    Parameters
    ----------
    cache : str or Path, optional
        The dataset cache (default: ``DADBENCH_CACHE`` or the user cache).

    Returns
    -------
    Path
        ``<cache dir>/shared``.
    """
    return cache_dir(cache) / "shared"


def _pool_cell(cell: Cell, out_dir: str, cache, command) -> dict:
    res = run_cell(cell, out_dir=out_dir, cache=cache, command=command)
    if res["status"] == "ok":  # the record is on disk; send back only what the driver needs
        res = {"status": "ok", "path": res["record"].get("path"), "seconds": res["seconds"]}
    return res


def is_done(cell: Cell, out_dir: str | Path) -> bool:
    """Whether ``cell``'s record exists, is complete JSON, and carries its config hash.

    Parameters
    ----------
    cell : Cell
        The cell (:class:`~dadbench.results.grids.Cell`).
    out_dir : str or Path
        The runs folder the records go to.

    Returns
    -------
    bool
    """
    return is_complete_file(Path(out_dir) / cell.filename, cell.config_hash)


# --------------------------------------------------------------------------------------
# counting
# --------------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What a sweep did: cell counts, failures (cell label, error, traceback), timings."""

    cells: int = 0
    skipped: int = 0
    done: int = 0
    failed: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    datasets_seconds: float = 0.0
    #: From the first cell's dispatch to the last cell's end, as the driver saw them:
    #: ``seconds`` less dataset preparation and the executor's start-up and shutdown.
    cells_seconds: float = 0.0

    @property
    def ran(self) -> int:
        """The cells that ran: those that finished and those that failed."""
        return self.done + len(self.failed)

    def as_dict(self) -> dict:
        """The result as plain data (``dadbench sweep --json``).

        Returns
        -------
        dict
        """
        return {"cells": self.cells, "skipped": self.skipped, "done": self.done,
                "failed": len(self.failed), "seconds": self.seconds,
                "datasets_seconds": self.datasets_seconds,
                "cells_seconds": self.cells_seconds,
                "failures": [{k: f[k] for k in ("cell", "error")} for f in self.failed]}

    def summary(self, out_dir: str | Path) -> str:
        """One line: what ran, what was skipped or failed, how long it took.

        Parameters
        ----------
        out_dir : str or Path
            The runs folder the records go to.

        Returns
        -------
        str
        """
        return (f"{self.cells} cells: {self.skipped} already done, {self.done} ran, "
                f"{len(self.failed)} failed, in {self.seconds:.1f} s (datasets "
                f"{self.datasets_seconds:.1f} s); records in {out_dir}")


class Tracker:
    """Counts cells done / running / failed on a progress bar (with tqdm's ETA).

    Parameters
    ----------
    progress : optional
        A progress reporter (:mod:`dadbench.progress`); ``None`` shows nothing.
    total : int
        The cells to run.
    result : SweepResult
        Where finished and failed cells are counted.
    """

    def __init__(self, progress, total: int, result: SweepResult):
        self.progress, self.result, self.running = progress, result, 0
        self._first: float | None = None
        self.bar = progress.task("sweep cells", total=total) if progress and total else None

    def _post(self):
        return {"done": self.result.done, "running": self.running,
                "failed": len(self.result.failed)}

    def started(self, n: int = 1):
        """Count ``n`` cells as running.

        Parameters
        ----------
        n : int
            Cells dispatched.
        """
        if self._first is None:
            self._first = time.perf_counter()
        self.running += n
        if self.bar:
            self.bar.advance(0, **self._post())

    def finished(self, cell: Cell, res: dict):
        """Count ``cell`` as finished or failed, by its outcome.

        Parameters
        ----------
        cell : Cell
            The cell.
        res : dict
            Its outcome (:func:`run_cell`).
        """
        if self._first is not None:
            self.result.cells_seconds = time.perf_counter() - self._first
        self.running = max(0, self.running - 1)
        if res["status"] == "ok":
            self.result.done += 1
        else:
            self.result.failed.append({"cell": cell.label, "error": res["error"],
                                       "traceback": res.get("traceback", "")})
            if self.progress:
                self.progress.message(f"cell failed: {cell.label}: {res['error']}")
        if self.bar:
            self.bar.advance(1, **self._post())

    def close(self):
        """Close the progress bar."""
        if self.bar:
            self.bar.close()


# --------------------------------------------------------------------------------------
# in this process
# --------------------------------------------------------------------------------------
def run_serial(todo, *, out_dir, blas_threads, cache, command, tracker) -> None:
    """One cell after the other, in this process.

    Parameters
    ----------
    todo : sequence of Cell
        The cells to run, in order.
    out_dir : str or Path
        The runs folder the records go to.
    blas_threads : int
        BLAS threads per worker.
    cache : str or Path, optional
        The dataset cache (default: ``DADBENCH_CACHE`` or the user cache).
    command : str, optional
        The command line, kept in each record.
    tracker : Tracker
        Counts the cells and collects failures.
    """
    with threadpool_limits(limits=blas_threads):
        for cell in todo:
            tracker.started()
            tracker.finished(cell, _pool_cell(cell, str(out_dir), cache, command))


# --------------------------------------------------------------------------------------
# a process pool
# --------------------------------------------------------------------------------------
def _set_parent_death_signal() -> None:
    """Linux: end this worker when the sweep's main process dies (no orphans)."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:  # pragma: no cover - not Linux
        pass


def worker_init(blas_threads: int) -> None:
    """Process-pool initializer: pin BLAS threads, leave Ctrl-C to the main process.

    Parameters
    ----------
    blas_threads : int
        BLAS threads in this worker.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _set_parent_death_signal()
    pin_blas(blas_threads)


def _kill_workers(pool: cf.ProcessPoolExecutor) -> None:
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        try:
            p.kill()
        except Exception:  # pragma: no cover - already gone
            pass
    pool.shutdown(wait=True, cancel_futures=True)


def run_pool(todo, *, out_dir, jobs, blas_threads, cache, command, tracker,
             max_crashes) -> None:
    """At most ``jobs`` cells at a time on spawned worker processes.

    Parameters
    ----------
    todo : sequence of Cell
        The cells to run, in order.
    out_dir : str or Path
        The runs folder the records go to.
    jobs : int
        Worker processes.
    blas_threads : int
        BLAS threads per worker.
    cache : str or Path, optional
        The dataset cache (default: ``DADBENCH_CACHE`` or the user cache).
    command : str, optional
        The command line, kept in each record.
    tracker : Tracker
        Counts the cells and collects failures.
    max_crashes : int
        A cell whose worker dies this many times is reported failed.
    """
    ctx = mp.get_context("spawn")  # no fork of a process that holds MuJoCo / BLAS threads
    queue = list(todo)
    crashes: dict[str, int] = {}
    while queue:
        pool = cf.ProcessPoolExecutor(max_workers=min(jobs, len(queue)), mp_context=ctx,
                                      initializer=worker_init, initargs=(blas_threads,))
        running: dict[cf.Future, Cell] = {}
        broken = False
        try:
            # keep at most `jobs` cells submitted, so "running" means running
            while (queue or running) and not broken:
                while queue and len(running) < jobs:
                    cell = queue.pop(0)
                    running[pool.submit(_pool_cell, cell, str(out_dir), cache, command)] = cell
                    tracker.started()
                finished, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    cell = running.pop(fut)
                    try:
                        res = fut.result()
                    except cf.process.BrokenProcessPool:
                        broken = True
                        running[fut] = cell  # handled below with the others in flight
                        continue
                    tracker.finished(cell, res)
        except BaseException:
            _kill_workers(pool)
            raise
        if not broken:
            pool.shutdown(wait=True)
            break
        # a worker died (killed, out of memory, segfault): every cell in flight is lost;
        # rerun those without a record, blaming each at most `max_crashes` times
        _kill_workers(pool)
        retry = []
        for cell in running.values():
            if is_done(cell, out_dir):
                tracker.finished(cell, {"status": "ok"})
                continue
            crashes[cell.config_hash] = crashes.get(cell.config_hash, 0) + 1
            if crashes[cell.config_hash] >= max_crashes:
                tracker.finished(cell, {"status": "failed", "error": (
                    f"its worker process died {crashes[cell.config_hash]} times (killed, out "
                    "of memory or crashed)")})
            else:
                tracker.running = max(0, tracker.running - 1)  # started again on resubmit
                retry.append(cell)
        queue = retry + queue


def _generate_into_cache(task_ref: str, seed: int, trajectories: int | None,
                        cache: str | None) -> int:
    load_or_generate(get_task(task_ref), seed=seed, trajectories=trajectories, cache=cache)
    return os.getpid()


def generate_datasets(items, *, jobs: int, blas_threads: int, cache=None,
                      done=None) -> list[int]:
    """Generate datasets into the cache side by side, on at most ``jobs`` spawned workers.

    The sweep's driver uses it for the datasets whose generation does not keep every core
    busy (a video task renders on one thread). Measured with
    ``benchmarks/sweep_datasets.py`` (4 datasets of 8 episodes, 2 workers on 2 cores):
    1.85x on the windfarm, whose rendering dominates, 0.95x on the flag, whose cloth
    physics dominates and already runs on both cores. Each worker calls
    :func:`~dadbench.data.cache.load_or_generate` exactly as the driver would, so the
    cache files are the ones a serial generation writes (tested).

    Parameters
    ----------
    items : sequence of tuple
        ``(task_ref, seed, trajectories)`` per dataset, each a different one.
    jobs : int
        Worker processes (at most one per item).
    blas_threads : int
        BLAS threads per worker.
    cache : str or Path, optional
        The dataset cache (default: ``DADBENCH_CACHE`` or the user cache).
    done : callable, optional
        Called with each item as it finishes.

    Returns
    -------
    list of int
        The process id that made each item, in the items' order.

    Raises
    ------
    DadbenchError
        A dataset that cannot be generated (the first to fail; the others are stopped).
    """
    items = list(items)
    pids = [0] * len(items)
    if not items:
        return pids
    ctx = mp.get_context("spawn")  # no fork of a process that holds MuJoCo / BLAS threads
    pool = cf.ProcessPoolExecutor(max_workers=max(1, min(jobs, len(items))), mp_context=ctx,
                                  initializer=worker_init, initargs=(blas_threads,))
    try:
        futs = {pool.submit(_generate_into_cache, ref, seed, k,
                            None if cache is None else str(cache)): i
                for i, (ref, seed, k) in enumerate(items)}
        for fut in cf.as_completed(futs):
            pids[futs[fut]] = fut.result()
            if done is not None:
                done(items[futs[fut]])
    except BaseException:
        _kill_workers(pool)
        raise
    pool.shutdown(wait=True)
    return pids


# --------------------------------------------------------------------------------------
# Ray
# --------------------------------------------------------------------------------------
def require_ray():
    """The ``ray`` module, or the one-line error that says how to get it.

    A sweep calls this before it generates any data.

    Returns
    -------
    module
        ``ray``.

    Raises
    ------
    DadbenchError
        Ray is not installed.
    """
    try:
        import ray  # optional dependency: pip install "dadbench[ray]"
    except ImportError:
        raise DadbenchError("the ray executor needs Ray: pip install 'dadbench[ray]' (or use "
                            "--executor local)") from None
    return ray


def run_ray(todo, datasets: dict[tuple, Any], *, out_dir, jobs, blas_threads, address,
            command, tracker) -> None:
    """Ray tasks on the cluster at ``address`` (or a local instance with ``jobs`` CPUs).

    Each dataset goes into the object store once. The driver writes the records (workers
    may be remote).

    Parameters
    ----------
    todo : sequence of Cell
        The cells to run, in order.
    datasets : dict
        Each cell's dataset key to ``(dataset, cache info)``.
    out_dir : str or Path
        The runs folder the records go to.
    jobs : int
        CPUs of a local instance.
    blas_threads : int
        BLAS threads per worker.
    address : str, optional
        A Ray cluster's address (default: a local instance).
    command : str, optional
        The command line, kept in each record.
    tracker : Tracker
        Counts the cells and collects failures.
    """
    ray = require_ray()
    started_here = False
    if not ray.is_initialized():
        # a cluster: dadbench must be installed on every node (records come back here)
        kw = ({"address": address} if address else
              {"num_cpus": jobs, "include_dashboard": False})
        try:
            ray.init(log_to_driver=False, **kw)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise DadbenchError(f"cannot start or reach Ray ({type(exc).__name__}: "
                                f"{first_line(exc, '')}): check --address, or leave it out "
                                "for a local instance") from None
        started_here = True
    try:
        @ray.remote(num_cpus=1, max_retries=1)
        def ray_cell(cell, ds_with_info, threads):
            ds, info = ds_with_info
            with threadpool_limits(limits=threads):
                res = run_cell(cell, out_dir=None, command=command, dataset=ds)
            if res["status"] == "ok":  # the dataset came from the driver's cache
                res["record"]["dataset"].pop("supplied", None)
                res["record"]["dataset"].update(info)
            return res

        refs = {key: ray.put(val) for key, val in datasets.items()}
        pending = {}
        for cell in todo:
            pending[ray_cell.remote(cell, refs[cell.dataset_key], blas_threads)] = cell
            tracker.started()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                cell = pending.pop(ref)
                try:
                    res = ray.get(ref)
                except Exception as exc:  # worker died beyond its retries, ...
                    res = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
                if res["status"] == "ok":  # the driver writes: workers may be remote
                    rec = res["record"]
                    rec["path"] = str(write_record(rec, out_dir))
                tracker.finished(cell, res)
    except BaseException:
        for ref in list(locals().get("pending", {})):
            try:
                ray.cancel(ref, force=True)
            except Exception:  # pragma: no cover
                pass
        raise
    finally:
        if started_here:
            ray.shutdown()
