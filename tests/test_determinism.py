"""Determinism (issue 7, part 3).

* The same seed and configuration give bit-identical datasets (arrays, npz bytes,
  sidecar), metrics and run records -- apart from timings, timestamps and paths -- in two
  separate processes.
* The number of BLAS threads changes results only within a documented tolerance:
  :data:`BLAS_RTOL` = 1e-4, relative, on every normalized error in the record. Measured
  with ``benchmarks/blas_threads.py`` (numpy's OpenBLAS, threadpoolctl limits 1 vs 2, DaD
  over RFF ridge, 7 configurations on pendulum and cartpole): at most 6.1e-6 relative
  per trajectory, 9e-7 on the headline number; datasets, the tuned sigma / lambda and the
  chosen DaD iterate identical. An ill-conditioned fit of a diverging model moved by
  1.3e-3 in an earlier measurement (see docs/reliability.md).
* The number of sweep workers changes nothing: 1 and 2 local workers give identical
  records (Ray against local is in ``tests/test_sweep.py``).

Killing a real sweep and resuming it is tested in ``tests/test_sweep.py`` (the sweep's
own tests); the record-level atomicity it relies on is tested in ``tests/test_atomic.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

#: Relative tolerance within which the BLAS thread count may change a run's errors.
BLAS_RTOL = 1e-4

#: Record keys that legitimately differ between two identical runs.
# "shared": whether the tuning came from the cross-cell memo (provenance, like cache_hit)
VOLATILE = {"created", "timings", "path", "command", "machine", "cache_path", "cache_hit",
            "shared"}


def _strip(obj):
    """Drop timings, timestamps and paths, recursively."""
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items()
                if k not in VOLATILE and "seconds" not in k}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _env(tmp: Path) -> dict:
    return dict(os.environ, DADBENCH_CACHE=str(tmp / "cache"), OMP_NUM_THREADS="1",
                OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", MUJOCO_GL="disable")


def _cli(args, tmp: Path):
    res = subprocess.run([sys.executable, "-m", "dadbench.cli", *map(str, args)],
                         capture_output=True, text=True, env=_env(tmp), timeout=300,
                         check=False)
    assert res.returncode == 0, res.stderr
    return res


RUN = ["run", "-t", "pendulum", "-l", "dad", "-k", "16", "-n", "2", "--seed", "3",
       "--base-param", "n_features=60", "--quiet"]


def test_same_seed_gives_bit_identical_records_in_two_processes(tmp_path):
    recs = []
    for name in ("a", "b"):
        d = tmp_path / name
        _cli([*RUN, "--out", d / "runs", "--cache-dir", d / "cache"], d)
        (p,) = (d / "runs").glob("*.json")
        recs.append((p.name, json.loads(p.read_text())))
    (name_a, a), (name_b, b) = recs
    assert name_a == name_b  # same config hash, same file name
    assert a["dataset"]["hash"] == b["dataset"]["hash"]
    assert a["metrics"] == b["metrics"]  # bit-identical floats (JSON keeps 17 digits)
    assert a["history"][0].keys() == b["history"][0].keys()
    assert _strip(a) == _strip(b)
    # the volatile parts really are only timings, timestamps and paths
    assert a["timings"].keys() == b["timings"].keys()


def test_same_seed_gives_bit_identical_dataset_files_in_two_processes(tmp_path):
    for task in ("pendulum", "cartpole"):
        outs = []
        for name in ("a", "b"):
            out = tmp_path / name / f"{task}.npz"
            _cli(["generate", "-t", task, "-k", "12", "--seed", "5", "--out", out],
                 tmp_path / name)
            outs.append(out)
        a, b = outs
        assert a.read_bytes() == b.read_bytes()  # same npz bytes (fixed zip timestamps)
        assert a.with_suffix(".json").read_text() == b.with_suffix(".json").read_text()


def test_another_seed_gives_another_dataset(tmp_path):
    from dadbench.data import load_or_generate
    from dadbench.tasks import get_task

    t = get_task("pendulum")
    a, _ = load_or_generate(t, seed=0, trajectories=12, cache=tmp_path)
    b, _ = load_or_generate(t, seed=1, trajectories=12, cache=tmp_path)
    assert a.hash != b.hash and not np.array_equal(a.states, b.states)


BLAS_CASES = [
    ("pendulum", 30, {"n_features": 200, "sigma": 6.93, "alpha": 1e-8}),
    ("cartpole", 20, {"n_features": 100, "sigma": 8.94, "alpha": 1e-6}),
]


@pytest.mark.parametrize("task, K, base_params", BLAS_CASES, ids=[c[0] for c in BLAS_CASES])
def test_blas_thread_count_changes_results_only_within_tolerance(task, K, base_params,
                                                                 tmp_path):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from dadbench.results.running.runner import run_experiment

    recs = {}
    for n in (1, 2):
        with threadpoolctl.threadpool_limits(limits=n, user_api="blas"):
            recs[n] = run_experiment(task, "dad", seed=1, trajectories=K, iterations=2,
                                     base_params=base_params, out_dir=None,
                                     cache=tmp_path / "cache")
    a, b = recs[1], recs[2]
    assert a["dataset"]["hash"] == b["dataset"]["hash"]
    assert a["config_hash"] == b["config_hash"]
    assert a["learner"]["best_iteration"] == b["learner"]["best_iteration"]
    for part in ("test",):
        ma, mb = a["metrics"][part], b["metrics"][part]
        np.testing.assert_allclose(mb["nrmse_pct"], ma["nrmse_pct"], rtol=BLAS_RTOL)
        np.testing.assert_allclose(mb["per_trajectory_pct"], ma["per_trajectory_pct"],
                                   rtol=BLAS_RTOL)
        assert mb["diverged_fraction"] == ma["diverged_fraction"]
    np.testing.assert_allclose(b["metrics"]["baseline"]["test"]["nrmse_pct"],
                               a["metrics"]["baseline"]["test"]["nrmse_pct"], rtol=BLAS_RTOL)
    np.testing.assert_allclose([h["val_nrmse_pct"] for h in b["history"]],
                               [h["val_nrmse_pct"] for h in a["history"]], rtol=BLAS_RTOL)


def test_sweep_worker_count_does_not_change_records(tmp_path):
    """1 worker (in this process) and 2 pool workers give the same records, bit for bit."""
    from dadbench.results.grids import Grid
    from dadbench.results.running.sweep import plan, run_sweep

    cells = plan(Grid(tasks=["pendulum"], learners=["single-step", "dad"], bases=["rff"],
                      seeds=[0], trajectories=12, iterations=1,
                      base_params={"n_features": 40}))
    out = {}
    for jobs in (1, 2):
        res = run_sweep(cells, out_dir=tmp_path / f"j{jobs}", jobs=jobs, blas_threads=1,
                        cache=tmp_path / f"cache{jobs}")
        assert res.done == len(cells) == 2 and not res.failed
        out[jobs] = {p.name: _strip(json.loads(p.read_text()))
                     for p in (tmp_path / f"j{jobs}").glob("*.json")}
    assert out[1].keys() == out[2].keys() and len(out[1]) == 2
    for name in out[1]:
        assert out[1][name] == out[2][name], name
