"""(e) End-to-end wall time of ``dadbench run --task helicopter --learner dad``."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from . import TARGETS
from .common import child_env, loadavg


def end_to_end_figure(task_ref: str, *, threads: int, K: int | None = None,
                      N: int | None = None) -> dict[str, Any]:
    """Wall time of the CLI run, default configuration (``K``, ``N``: fewer trajectories
    and iterations, for the smoke run): first with a fresh dataset cache (a user's first
    run, which generates the dataset; this one is held to the target), then again with
    that cache warm."""
    from dadbench.results.records import baseline_metrics, read_record, test_metrics

    runs = []
    with tempfile.TemporaryDirectory(prefix="dadbench-bench-") as tmp:
        env = child_env(threads, Path(tmp) / "cache")
        for i in range(2):
            cmd = [sys.executable, "-m", "dadbench.cli", "run", "--task", task_ref,
                   "--learner", "dad", "--json", "-o", str(Path(tmp) / f"runs{i}")]
            if K is not None:
                cmd += ["-k", str(int(K))]
            if N is not None:
                cmd += ["-n", str(int(N))]
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            res = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
            wall = time.perf_counter() - t0
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            if res.returncode != 0:
                raise RuntimeError(f"dadbench run failed: {res.stderr.strip()[-2000:]}")
            row = json.loads(res.stdout.strip().splitlines()[-1])  # the --json summary row
            rec = read_record(row["record"])  # the run record it wrote
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            runs.append({"wall_s": wall, "cpu_s": cpu, "record_timings": rec.get("timings"),
                         "test_nrmse_pct": test_metrics(rec)["nrmse_pct"],
                         "single_step_nrmse_pct": baseline_metrics(rec)["nrmse_pct"]})
    first, warm = runs
    shown = ["dadbench", *cmd[3:8], *cmd[11:]]
    return {"task": task_ref, "command": " ".join(shown), "trajectories": K, "iterations": N,
            "blas_threads": int(threads), **first, "cached_dataset_run": warm,
            "loadavg_after": loadavg(), "target": TARGETS["end_to_end"],
            # the target is about the default configuration; a smoke run (K given) never
            # counts as meeting it
            "met": bool(K is None and N is None and first["wall_s"] <= 60.0)}
