"""Sweeps: a resumable grid of (task, learner, base, seed) cells on processes or Ray.

A *cell* is one :func:`dadbench.results.runner.run_experiment` call. Its configuration
(:func:`dadbench.results.runner.run_config`) is hashed into the record's file name, so a cell
is done exactly when ``results/runs/<name>__<hash>.json`` exists and holds that hash.
Records are written atomically (``os.replace``), therefore:

* a rerun skips the finished cells and runs the rest;
* an interrupted sweep (Ctrl-C, a killed worker, a killed main process) loses only the
  cells that were running, and those rerun next time;
* a cell can never appear twice: a rerun of it replaces the same file.

Datasets are generated (or loaded from the cache) once per (task, seed, trajectories)
by the driver *before* their cells are dispatched, so parallel workers never race on a
cache file and no learner regenerates data. With Ray the driver puts each dataset into
the object store once and every cell of that (task, seed) receives the same object.

Library code does not print: pass a ``progress`` object (:mod:`dadbench.progress`).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import signal
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dadbench.errors import DadbenchError
from dadbench.results.records import record_filename

DEFAULT_RUNS = Path("results") / "runs"
DEFAULT_SEEDS = 5
#: The tree-based base regressor of the default sweep (DaD needs no gradients).
TREE_BASE = "sklearn.ensemble:ExtraTreesRegressor"
TREE_BASE_PARAMS: dict[str, Any] = {"n_estimators": 30, "min_samples_leaf": 3, "n_jobs": 1}
#: Learner parameters for the tree grid (applied only to learners that take them).
TREE_LEARNER_PARAMS: dict[str, Any] = {"max_aggregate": 50_000}
EXECUTORS = ("local", "ray")


# --------------------------------------------------------------------------------------
# the plan
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Cell:
    """One sweep cell: the arguments of one run and the config they hash to."""

    task_ref: str
    learner: str
    base: str
    seed: int
    trajectories: int | None
    iterations: int | None
    base_params: dict = field(default_factory=dict, hash=False)
    learner_params: dict = field(default_factory=dict, hash=False)
    config: dict = field(default_factory=dict, hash=False, compare=False)
    config_hash: str = ""

    @property
    def filename(self) -> str:
        return record_filename(self.config)

    @property
    def label(self) -> str:
        return f"{self.config['task_id']}/{self.learner}/{self.base}/seed{self.seed}"

    @property
    def dataset_key(self) -> tuple[str, int, int]:
        return (self.config["task_id"], self.config["seed"], self.config["trajectories"])

    def run_kwargs(self) -> dict:
        """Keyword arguments of :func:`run_experiment` (besides task and learner)."""
        return {"seed": self.seed, "trajectories": self.trajectories,
                "iterations": self.iterations, "base": self.base,
                "base_params": dict(self.base_params),
                "learner_params": dict(self.learner_params)}


@dataclass
class Grid:
    """A product of tasks x learners x bases x seeds with shared settings.

    ``tasks=None`` means every default task and ``learners=None`` every registered
    learner, both discovered when the plan is made (so new ones join automatically).
    ``learner_params`` and ``iterations`` go to the learners that accept them.
    """

    tasks: Sequence[str] | None = None
    learners: Sequence[str] | None = None
    bases: Sequence[str] = ("rff",)
    seeds: Sequence[int] = tuple(range(DEFAULT_SEEDS))
    trajectories: int | None = None
    iterations: int | None = None
    base_params: dict = field(default_factory=dict)
    learner_params: dict = field(default_factory=dict)


def default_task_ids() -> list[str]:
    """The tasks a default sweep covers: every bundled task except the ``-clean``
    variants (``pendulum-clean-v0`` repeats ``pendulum-v0`` without noise); name those
    with ``--tasks`` to include them."""
    from dadbench.tasks.task import discover_tasks

    return [t for t in discover_tasks() if not t.rsplit("-v", 1)[0].endswith("-clean")]


def registered_learners() -> list[str]:
    """Every learner that loads (a broken plugin is left out; ``dadbench list`` shows it)."""
    from dadbench.learners import available_learners

    return [n for n, c in available_learners().items()
            if not str(getattr(c, "description", "")).startswith("(failed to load")]


def default_grids(*, tasks: Sequence[str] | None = None, seeds: Sequence[int] | None = None,
                  trajectories: int | None = None, iterations: int | None = None,
                  learners: Sequence[str] | None = None) -> list[Grid]:
    """The default leaderboard: tasks x all learners x ``rff``, plus single-step and DaD
    over extremely randomized trees (:data:`TREE_BASE`)."""
    seeds = tuple(range(DEFAULT_SEEDS)) if seeds is None else tuple(seeds)
    names = list(learners) if learners is not None else registered_learners()
    common = {"tasks": tasks, "seeds": seeds, "trajectories": trajectories,
              "iterations": iterations}
    grids = [Grid(learners=names, bases=("rff",), **common)]
    tree_learners = [n for n in ("single-step", "dad") if n in names]
    if tree_learners:
        grids.append(Grid(learners=tree_learners, bases=(TREE_BASE,),
                          base_params=dict(TREE_BASE_PARAMS),
                          learner_params=dict(TREE_LEARNER_PARAMS), **common))
    return grids


def _accepted(cls, params: dict) -> dict:
    names = set(cls._get_param_names())
    return {k: v for k, v in params.items() if k in names}


def check_learner_params(learners: Iterable[str], params: dict) -> None:
    """Reject a ``--param`` that none of the grid's learners takes (a likely typo)."""
    from dadbench.learners import get_learner_class

    classes = [get_learner_class(n) for n in learners]
    for k in params:
        if not any(k in c._get_param_names() for c in classes):
            raise DadbenchError(f"no learner in the sweep has a parameter {k!r}: check the "
                                "--param name against 'dadbench list'")


def plan(grids: Grid | Iterable[Grid]) -> list[Cell]:
    """Expand grids into cells, seed-major (duplicates by config hash removed)."""
    from dadbench.learners import get_learner_class
    from dadbench.results.records import config_hash
    from dadbench.results.runner import run_config
    from dadbench.tasks.task import get_task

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


def is_done(cell: Cell, out_dir: str | Path) -> bool:
    """Whether ``cell``'s record exists, is complete JSON, and carries its config hash."""
    path = Path(out_dir) / cell.filename
    if not path.is_file():
        return False
    try:
        rec = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return False
    return rec.get("config_hash") == cell.config_hash and "metrics" in rec


# --------------------------------------------------------------------------------------
# workers
# --------------------------------------------------------------------------------------
def _set_parent_death_signal() -> None:
    """Linux: end this worker when the sweep's main process dies (no orphans)."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:  # pragma: no cover - not Linux
        pass


def _worker_init(blas_threads: int) -> None:
    """Process-pool initializer: pin BLAS threads, leave Ctrl-C to the main process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _set_parent_death_signal()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(blas_threads)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=int(blas_threads))


def run_cell(cell: Cell, *, out_dir: str | Path | None, cache: str | Path | None = None,
             command: str | None = None, dataset=None) -> dict:
    """Run one cell and return an outcome dict (never raises for a failing cell).

    ``{"status": "ok", "record": ...}`` or ``{"status": "failed", "error": ...,
    "traceback": ...}``. With ``out_dir`` the record is written there (atomically) by
    the worker itself, so a finished cell survives whatever happens to the driver.
    """
    from dadbench.results.runner import run_experiment

    t0 = time.perf_counter()
    try:
        rec = run_experiment(cell.task_ref, cell.learner, out_dir=out_dir, cache=cache,
                             command=command, dataset=dataset, **cell.run_kwargs())
        if rec["config_hash"] != cell.config_hash:  # the plan and the run must agree
            raise RuntimeError(f"record config hash {rec['config_hash']} differs from the "
                               f"planned {cell.config_hash}")
        return {"status": "ok", "record": rec, "seconds": time.perf_counter() - t0}
    except Exception as exc:
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(), "seconds": time.perf_counter() - t0}


def _pool_cell(cell: Cell, out_dir: str, cache, command) -> dict:
    res = run_cell(cell, out_dir=out_dir, cache=cache, command=command)
    if res["status"] == "ok":  # the record is on disk; send back only what the driver needs
        res = {"status": "ok", "path": res["record"].get("path"), "seconds": res["seconds"]}
    return res


# --------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------
@dataclass
class SweepResult:
    cells: int = 0
    skipped: int = 0
    done: int = 0
    failed: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    datasets_seconds: float = 0.0

    @property
    def ran(self) -> int:
        return self.done + len(self.failed)

    def as_dict(self) -> dict:
        return {"cells": self.cells, "skipped": self.skipped, "done": self.done,
                "failed": len(self.failed), "seconds": self.seconds,
                "datasets_seconds": self.datasets_seconds,
                "failures": [{k: f[k] for k in ("cell", "error")} for f in self.failed]}


class _Tracker:
    """Counts cells done / running / failed on a progress bar (with tqdm's ETA)."""

    def __init__(self, progress, total: int, result: SweepResult):
        self.progress, self.result, self.running = progress, result, 0
        self.bar = progress.task("sweep cells", total=total) if progress and total else None

    def _post(self):
        return {"done": self.result.done, "running": self.running,
                "failed": len(self.result.failed)}

    def started(self, n: int = 1):
        self.running += n
        if self.bar:
            self.bar.advance(0, **self._post())

    def finished(self, cell: Cell, res: dict):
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
        if self.bar:
            self.bar.close()


def _prepare_datasets(cells: list[Cell], cache, progress, *, keep: bool) -> dict[tuple, Any]:
    """Generate or load each (task, seed, trajectories) dataset once, in the driver.

    Returns ``{key: (dataset, cache info)}`` when ``keep``, else only fills the cache.
    """
    from dadbench.data.dataset import load_or_generate
    from dadbench.tasks.task import get_task

    keys: dict[tuple, Cell] = {}
    for c in cells:
        keys.setdefault(c.dataset_key, c)
    out = {}
    bar = progress.task("datasets", total=len(keys)) if progress and keys else None
    for key, c in keys.items():
        task = get_task(c.task_ref)
        got = load_or_generate(task, seed=c.seed, trajectories=c.config["trajectories"],
                               cache=cache)
        if keep:
            out[key] = got
        if bar:
            bar.advance(1, task=key[0], seed=key[1])
    if bar:
        bar.close()
    return out


def run_sweep(cells: Sequence[Cell], *, out_dir: str | Path = DEFAULT_RUNS,
              executor: str = "local", jobs: int | None = None,
              blas_threads: int | None = None, address: str | None = None,
              cache: str | Path | None = None, command: str | None = None,
              progress=None, max_crashes: int = 2) -> SweepResult:
    """Run every cell of ``cells`` that has no finished record in ``out_dir``.

    Parameters
    ----------
    cells : from :func:`plan`
    executor : ``"local"`` (a process pool of ``jobs`` workers; ``jobs=1`` runs in this
        process) or ``"ray"`` (Ray tasks, on the cluster at ``address`` or a local
        instance with ``jobs`` CPUs).
    blas_threads : BLAS threads per worker (default 1). More than one per worker only
        pays on an otherwise idle machine: on a busy one OpenBLAS threads spin against
        each other (one tiny cell here: 3.6 s with 1 thread, 45 s with 2 at load 9).
    max_crashes : a cell whose worker process dies this many times is reported failed.

    Returns
    -------
    SweepResult with counts, failures (cell label, error, traceback) and timings.
    """
    from dadbench.fileio import writable_dir

    if executor not in EXECUTORS:
        raise DadbenchError(f"executor must be one of {', '.join(EXECUTORS)}, got "
                            f"{executor!r}")
    out_dir = Path(out_dir)
    writable_dir(out_dir)
    t0 = time.perf_counter()
    result = SweepResult(cells=len(cells))
    todo = [c for c in cells if not is_done(c, out_dir)]
    result.skipped = len(cells) - len(todo)
    if not todo:
        result.seconds = time.perf_counter() - t0
        return result
    ncpu = os.cpu_count() or 1
    jobs = max(1, int(jobs or ncpu))
    blas_threads = max(1, int(blas_threads or 1))
    t1 = time.perf_counter()
    datasets = _prepare_datasets(todo, cache, progress, keep=executor == "ray")
    result.datasets_seconds = time.perf_counter() - t1
    tracker = _Tracker(progress, len(todo), result)
    try:
        if executor == "ray":
            _run_ray(todo, datasets, out_dir=out_dir, jobs=jobs, blas_threads=blas_threads,
                     address=address, command=command, tracker=tracker)
        elif jobs == 1:
            _run_serial(todo, out_dir=out_dir, blas_threads=blas_threads, cache=cache,
                        command=command, tracker=tracker)
        else:
            _run_pool(todo, out_dir=out_dir, jobs=jobs, blas_threads=blas_threads,
                      cache=cache, command=command, tracker=tracker, max_crashes=max_crashes)
    finally:
        tracker.close()
        result.seconds = time.perf_counter() - t0
    return result


def _run_serial(todo, *, out_dir, blas_threads, cache, command, tracker):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=blas_threads):
        for cell in todo:
            tracker.started()
            tracker.finished(cell, _pool_cell(cell, str(out_dir), cache, command))


def _kill_workers(pool: cf.ProcessPoolExecutor) -> None:
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        try:
            p.kill()
        except Exception:  # pragma: no cover - already gone
            pass
    pool.shutdown(wait=True, cancel_futures=True)


def _run_pool(todo, *, out_dir, jobs, blas_threads, cache, command, tracker, max_crashes):
    import multiprocessing as mp

    ctx = mp.get_context("spawn")  # no fork of a process that holds MuJoCo / BLAS threads
    queue = list(todo)
    crashes: dict[str, int] = {}
    while queue:
        pool = cf.ProcessPoolExecutor(max_workers=min(jobs, len(queue)), mp_context=ctx,
                                      initializer=_worker_init, initargs=(blas_threads,))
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


def _run_ray(todo, datasets, *, out_dir, jobs, blas_threads, address, command, tracker):
    try:
        import ray
    except ImportError:
        raise DadbenchError("the ray executor needs Ray: pip install 'dadbench[ray]' (or use "
                            "--executor local)") from None
    started_here = False
    if not ray.is_initialized():
        # a cluster: dadbench must be installed on every node (records come back here)
        kw = ({"address": address} if address else
              {"num_cpus": jobs, "include_dashboard": False})
        try:
            ray.init(log_to_driver=False, **kw)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise DadbenchError(f"cannot start or reach Ray ({type(exc).__name__}: "
                                f"{str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
                                "): check --address, or leave it out for a local "
                                "instance") from None
        started_here = True
    try:
        @ray.remote(num_cpus=1, max_retries=1)
        def ray_cell(cell, ds_with_info, threads):
            from threadpoolctl import threadpool_limits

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
        from dadbench.results.records import write_record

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


def parse_seeds(text: str | int) -> list[int]:
    """``"5"`` -> seeds 0..4; ``"0,3,7"`` -> those; ``"2-5"`` -> 2..5."""
    s = str(text).strip()
    try:
        if "," in s:
            return sorted({int(p) for p in s.split(",") if p.strip()})
        if "-" in s[1:]:
            a, b = s.split("-", 1)
            return list(range(int(a), int(b) + 1))
        n = int(s)
    except ValueError:
        raise DadbenchError(f"--seeds {text!r}: give a count (5), a list (0,3,7) or a range "
                            "(2-5)") from None
    if n < 1:
        raise DadbenchError(f"--seeds {text!r}: need at least one seed")
    return list(range(n))
