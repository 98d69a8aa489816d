"""Sweeps: planning, skipping finished cells, surviving kills, failures, Ray parity."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _cli_helper import default_sigint

from dadbench.cli_types import parse_seeds
from dadbench.results.grids import Grid, default_grids, default_task_ids
from dadbench.results.running.executors import is_done, run_cell
from dadbench.results.running.sweep import plan, run_sweep

TINY = {"trajectories": 20, "iterations": 2}


def _records(folder: Path) -> list[Path]:
    return sorted(p for p in Path(folder).glob("*.json") if not p.name.startswith("."))


def _tiny_grid(**kw) -> Grid:
    g = {"tasks": ["pendulum"], "learners": ["single-step", "dad"], "bases": ["rff"],
         "seeds": [0, 1], **TINY}
    g.update(kw)
    return Grid(**g)


# ---------------------------------------------------------------------------- planning
def test_parse_seeds():
    assert parse_seeds("3") == [0, 1, 2]
    assert parse_seeds("0,3,7") == [0, 3, 7]
    assert parse_seeds("2-4") == [2, 3, 4]
    from dadbench.errors import DadbenchError

    for bad in ("x", "0"):
        with pytest.raises(DadbenchError):
            parse_seeds(bad)


def test_plan_is_seed_major_deduplicated_and_hashes_match_the_runner():
    from dadbench.results.records import config_hash

    cells = plan([_tiny_grid(), _tiny_grid()])  # the same grid twice: no duplicate cells
    assert len(cells) == 4
    assert [c.seed for c in cells] == [0, 0, 1, 1]
    assert len({c.config_hash for c in cells}) == 4
    for c in cells:
        assert c.config_hash == config_hash(c.config)
        assert c.filename.endswith(f"__{c.config_hash}.json")
    single = [c for c in cells if c.learner == "single-step"][0]
    assert "iterations" not in single.config["learner_params"]  # only learners that take it
    dad = [c for c in cells if c.learner == "dad"][0]
    assert dad.config["learner_params"]["iterations"] == 2


def test_default_grid_discovers_learners_at_run_time(monkeypatch):
    import dadbench.learners as learners
    from dadbench.learners import SingleStep
    from dadbench.registry import Registry

    class Newcomer(SingleStep):
        name = "newcomer-test"
        description = "registered by a test"

    reg = Registry("learner")  # the built-ins plus the newcomer, for this test only
    for n, c in learners.LEARNERS.items():
        reg.register(n, c)
    reg.register(Newcomer.name, Newcomer)
    monkeypatch.setattr(learners, "LEARNERS", reg)
    cells = plan(default_grids(tasks=["pendulum"], seeds=[0], **TINY))
    names = {(c.learner, c.base) for c in cells}
    assert ("newcomer-test", "rff") in names
    assert ("dad", "sklearn.ensemble:ExtraTreesRegressor") in names
    assert ("single-step", "sklearn.ensemble:ExtraTreesRegressor") in names
    for base in ("sindy", "ensemble"):  # DaD over the field's bases, beside single-step
        assert {("dad", base), ("single-step", base)} <= names
    tree = [c for c in cells if c.base != "rff" and c.learner == "dad"][0]
    assert tree.config["learner_params"]["max_aggregate"] == 50_000
    assert all(not t.rsplit("-v", 1)[0].endswith("-clean") for t in default_task_ids())


def test_make_grids_and_preflight_check_before_any_work(tmp_path):
    from dadbench.errors import DadbenchError
    from dadbench.results.running.sweep import format_status, make_grids, preflight, status

    with pytest.raises(DadbenchError, match="--base-param needs --bases"):
        make_grids(tasks=["pendulum"], base_params={"n_features": 10})
    with pytest.raises(DadbenchError, match="no learner in the sweep has a parameter"):
        make_grids(tasks=["pendulum"], learners=["single-step"], learner_params={"bogus": 1})
    (g,) = make_grids(tasks=["pendulum"], learners=["dad"], bases=[], seeds=[0, 1], **TINY)
    assert list(g.bases) == ["rff"] and list(g.seeds) == [0, 1]
    # rff, plus the trees and the field's bases (sindy, ensemble)
    assert len(make_grids(tasks=["pendulum"], seeds=[0])) == 3
    cells = plan(make_grids(tasks=["pendulum"], learners=["single-step"], bases=["linear"],
                            seeds=[0, 1], base_params={"no_such_param": 1}, **TINY))
    with pytest.raises(DadbenchError, match="does not accept"):
        preflight(cells)
    rows = status(cells, tmp_path)
    assert [r["done"] for r in rows] == [False, False]
    assert format_status(rows).splitlines()[-1] == "2 cells, 0 done"
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ running / skipping
def test_sweep_skips_finished_cells_and_reports_a_failing_one(tmp_path):
    good = _tiny_grid(learners=["single-step"])
    bad = Grid(tasks=["pendulum"], learners=["single-step"], bases=["linear"], seeds=[0],
               base_params={"no_such_param": 1}, **TINY)
    cells = plan([bad, good])
    res = run_sweep(cells, out_dir=tmp_path, jobs=1)
    assert (res.cells, res.done, len(res.failed), res.skipped) == (3, 2, 1, 0)
    assert "linear" in res.failed[0]["cell"] and res.failed[0]["error"]
    # the cells' span: dispatch of the first to the end of the last, inside the whole run
    assert 0.0 < res.cells_seconds <= res.seconds - res.datasets_seconds
    assert res.as_dict()["cells_seconds"] == res.cells_seconds
    assert len(_records(tmp_path)) == 2
    assert [is_done(c, tmp_path) for c in cells] == [False, True, True]
    again = run_sweep(plan(good), out_dir=tmp_path, jobs=1)
    assert (again.skipped, again.ran) == (2, 0)


def test_a_record_with_another_hash_or_truncated_is_not_done(tmp_path):
    cell = plan(_tiny_grid(learners=["single-step"], seeds=[0]))[0]
    path = tmp_path / cell.filename
    path.write_text('{"config_hash": "')  # a torn write (cannot happen with atomic writes)
    assert not is_done(cell, tmp_path)
    path.write_text(json.dumps({"config_hash": "0" * 12, "metrics": {}}))
    assert not is_done(cell, tmp_path)
    path.write_text(json.dumps({"config_hash": cell.config_hash, "metrics": {}}))
    assert is_done(cell, tmp_path)


# --------------------------------------------------------------- interruption (real kill)
#: dad's cells run all 30 iterations (patience = iterations), so that cells are still
#: running when the first record appears, even on a quiet machine.
SWEEP_ARGS = ["sweep", "--tasks", "pendulum", "--learners", "single-step,dad", "--bases",
              "rff,linear", "--seeds", "2", "-k", "20", "-n", "30", "--param", "patience=30",
              "-q"]
N_CELLS = 8


def _env(tmp_path):
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               DADBENCH_CACHE=str(tmp_path / "cache"))
    return env


def _start(tmp_path, out, *extra):
    return subprocess.Popen([sys.executable, "-m", "dadbench.cli", *SWEEP_ARGS, "-o", str(out),
                             *extra], env=_env(tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)


def _wait_for_records(proc, out, n, timeout=120.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if len(_records(out)) >= n:
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.02)
    raise AssertionError(f"no {n} records after {timeout} s")


def _check_exactly_once(out):
    recs = [json.loads(p.read_text()) for p in _records(out)]  # every file is complete JSON
    keys = [(r["config"]["learner"], r["config"]["base"], r["config"]["seed"]) for r in recs]
    assert len(keys) == len(set(keys))
    assert all(p.name.endswith(f"__{r['config_hash']}.json")
               for p, r in zip(_records(out), recs, strict=True))
    return recs


def test_interrupted_sweep_resumes_with_nothing_lost_or_duplicated(tmp_path):
    out = tmp_path / "runs"
    # 1. Ctrl-C (SIGINT) to a 2-worker pool after the first record: exit 130, finished
    #    records kept, workers ended
    p = _start(tmp_path, out, "-j", "2")
    assert _wait_for_records(p, out, 1), p.communicate()
    workers = _children(p.pid)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    _wait_gone(workers)
    n1 = len(_records(out))
    assert p.returncode == 130, err
    assert "interrupted" in err
    assert 1 <= n1 < N_CELLS
    _check_exactly_once(out)
    # 2. SIGKILL of the main process of a 2-worker pool, part-way
    p = _start(tmp_path, out, "-j", "2")
    assert _wait_for_records(p, out, n1 + 1), p.communicate()
    workers = _children(p.pid)
    p.kill()
    p.communicate(timeout=60)
    _wait_gone(workers)  # orphaned workers end with their parent (PR_SET_PDEATHSIG)
    n2 = len(_records(out))
    assert n1 < n2 < N_CELLS, "the kill came too late to test anything"
    _check_exactly_once(out)
    # 3. resume: every cell ends up exactly once
    p = _start(tmp_path, out, "-j", "2", "--json")
    so, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    summary = json.loads(so)
    assert summary["skipped"] >= n2 and summary["failed"] == 0
    assert summary["skipped"] + summary["done"] == N_CELLS
    recs = _check_exactly_once(out)
    assert len(recs) == N_CELLS
    # 4. a second sweep runs zero cells
    p = _start(tmp_path, out, "-j", "2", "--json")
    so, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert json.loads(so)["done"] == 0 and json.loads(so)["skipped"] == N_CELLS


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has ended


def _wait_gone(pids, timeout=20.0):
    t0 = time.time()
    while any(_alive(q) for q in pids):
        if time.time() - t0 > timeout:
            raise AssertionError(f"worker processes {[q for q in pids if _alive(q)]} "
                                 "outlived the sweep")
        time.sleep(0.1)


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(x) for x in text.split()]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_a_killed_worker_costs_only_its_cell(tmp_path):
    out = tmp_path / "runs"
    p = _start(tmp_path, out, "-j", "2", "--json")
    assert _wait_for_records(p, out, 1), p.communicate()
    workers = [c for c in _children(p.pid)
               if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text(errors="ignore")]
    assert workers, "no pool worker found"
    os.kill(workers[0], signal.SIGKILL)
    so, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    summary = json.loads(so)
    assert summary["failed"] == 0 and summary["done"] == N_CELLS
    assert len(_check_exactly_once(out)) == N_CELLS


# ---------------------------------------------------------------------------- Ray parity
#: ``shared`` says whether a cell's tuning came from the memo of an earlier cell: which
#: cell computes it depends on the executor's order, never the result (test_sharing.py)
VOLATILE = {"created", "timings", "path", "machine", "command", "cache_hit", "cache_path",
            "cache_regenerated", "seconds", "fit_seconds", "git_commit", "shared"}


def _stable(obj):
    """A record without timings, timestamps, paths and machine details."""
    if isinstance(obj, dict):
        return {k: _stable(v) for k, v in obj.items()
                if k not in VOLATILE and not k.endswith("_seconds")}
    if isinstance(obj, list):
        return [_stable(v) for v in obj]
    return obj


def test_run_cell_reports_failures_instead_of_raising(tmp_path):
    cell = plan(Grid(tasks=["pendulum"], learners=["single-step"], bases=["linear"],
                     seeds=[0], base_params={"no_such_param": 1}, **TINY))[0]
    res = run_cell(cell, out_dir=tmp_path)
    assert res["status"] == "failed" and "Traceback" in res["traceback"]


def test_ray_executor_gives_the_same_records_as_local(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'dadbench[ray]')")
    cells = plan(_tiny_grid())
    loc = run_sweep(cells, out_dir=tmp_path / "local", jobs=1, blas_threads=1)
    ray_res = run_sweep(cells, out_dir=tmp_path / "ray", executor="ray", jobs=2,
                        blas_threads=1)
    assert loc.done == ray_res.done == len(cells) and not ray_res.failed
    a, b = _records(tmp_path / "local"), _records(tmp_path / "ray")
    assert [p.name for p in a] == [p.name for p in b]
    for pa, pb in zip(a, b, strict=True):
        ra, rb = json.loads(pa.read_text()), json.loads(pb.read_text())
        assert _stable(ra) == _stable(rb), pa.name
    again = run_sweep(cells, out_dir=tmp_path / "ray", executor="ray", jobs=2)
    assert again.skipped == len(cells) and again.ran == 0
    assert 0.0 < ray_res.cells_seconds <= ray_res.seconds and again.cells_seconds == 0.0
