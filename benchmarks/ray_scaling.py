"""Ray with 2 workers against 1, and against the local process pool, on one grid.

Each configuration runs the same ``dadbench sweep`` grid into a fresh output folder, with
one warm dataset cache (and its shared tuning memo) filled by an untimed first run, in
alternated repeats. Reported: wall time per configuration (best and median), the ratio
Ray(1) / Ray(2) and Ray(2) / local(2), and whether every configuration wrote the same
records (same files, same test errors).

Each time is split in two: the whole ``dadbench sweep`` process (start-up, imports, the
executor's start and shutdown included) and its cells' span (``cells_seconds`` of
``--json``: the first cell's dispatch to the last cell's end). The difference between the
two is the fixed cost a sweep pays once; on the default grid (hundreds of cells, an hour
or more) only the span's ratio remains.

Usage (Ray installed: ``pip install ".[ray]"``)::

    python -m benchmarks.ray_scaling [--repeats 2] [--seeds 4] [--out results/bench/ray_scaling.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dadbench.fileio import atomic_write_json

GRID = ["--tasks", "pendulum,cartpole", "--learners", "single-step,dad", "--bases", "rff",
        "--seeds", "4", "-k", "200", "-q", "--json"]
CONFIGS = {"ray-1": ["--executor", "ray", "-j", "1"], "ray-2": ["--executor", "ray", "-j", "2"],
           "local-2": ["-j", "2"]}


def _sweep(extra: list[str], out: Path, env: dict, grid: list[str]) -> tuple[float, float]:
    """(the process's wall seconds, its cells' span in seconds)."""
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "dadbench.cli", "sweep", *grid, *extra,
                          "-o", str(out)], env=env, check=True, stdout=subprocess.PIPE,
                         text=True)
    wall = time.perf_counter() - t0
    return wall, float(json.loads(res.stdout)["cells_seconds"])


def _scores(out: Path) -> dict[str, float]:
    return {p.name: json.loads(p.read_text())["metrics"]["test"]["nrmse_pct"]
            for p in sorted(out.glob("*.json"))}


def measure(*, repeats: int = 2, seeds: int = 4, trajectories: int = 200,
            progress=print) -> dict:
    """Ray(1), Ray(2) and the local pool(2) on the grid, alternated (module docstring)."""
    grid = list(GRID)
    grid[grid.index("--seeds") + 1] = str(seeds)
    grid[grid.index("-k") + 1] = str(trajectories)
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, DADBENCH_CACHE=str(Path(tmp) / "cache"), MUJOCO_GL="disable")
        warm, _ = _sweep(CONFIGS["local-2"], Path(tmp) / "warm", env, grid)
        progress(f"warm-up (local-2, fills the dataset cache and tuning memo): {warm:.1f} s")
        ref = _scores(Path(tmp) / "warm")
        times: dict[str, list[float]] = {k: [] for k in CONFIGS}
        spans: dict[str, list[float]] = {k: [] for k in CONFIGS}
        same = True
        for r in range(repeats):
            for name, extra in CONFIGS.items():
                out = Path(tmp) / f"{name}-{r}"
                wall, span = _sweep(extra, out, env, grid)
                times[name].append(wall)
                spans[name].append(span)
                same &= _scores(out) == ref
                progress(f"repeat {r}: {name} {wall:.1f} s (cells {span:.1f} s)")
    best = {k: min(v) for k, v in times.items()}
    best_span = {k: min(v) for k, v in spans.items()}
    fixed = {k: statistics.median(w - c for w, c in zip(times[k], spans[k], strict=True))
             for k in CONFIGS}
    return {"grid": grid, "cells": len(ref), "repeats": repeats, "seconds": times,
            "cells_seconds": spans, "best_s": best, "best_cells_s": best_span,
            "median_s": {k: statistics.median(v) for k, v in times.items()},
            "fixed_cost_s": fixed,
            "ray2_speedup_vs_ray1": best["ray-1"] / best["ray-2"],
            "ray2_vs_local2": best["ray-2"] / best["local-2"],
            "ray2_cells_speedup_vs_ray1": best_span["ray-1"] / best_span["ray-2"],
            "ray2_cells_vs_local2": best_span["ray-2"] / best_span["local-2"],
            "records_identical": same,
            "load_average": list(os.getloadavg()), "cpus": os.cpu_count(),
            "python": platform.python_version()}


def summary(res: dict) -> str:
    """One line: both ratios, the fixed costs and whether the records agree."""
    return (f"{res['cells']} cells: Ray 2 workers {res['ray2_speedup_vs_ray1']:.2f}x one "
            f"worker (cells' span: {res['ray2_cells_speedup_vs_ray1']:.2f}x); Ray(2) takes "
            f"{res['ray2_vs_local2']:.2f}x the local pool's time (span: "
            f"{res['ray2_cells_vs_local2']:.2f}x); fixed cost per sweep (median, s): "
            + ", ".join(f"{k} {v:.1f}" for k, v in res["fixed_cost_s"].items())
            + f"; records identical: {res['records_identical']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", default=None, help="also write the result as JSON here")
    ap.add_argument("--seeds", type=int, default=4,
                    help="seeds of the grid (cells = 4 x seeds)")
    a = ap.parse_args(argv)
    res = measure(repeats=a.repeats, seeds=a.seeds,
                  progress=lambda s: print(s, flush=True))
    print(summary(res))
    if a.out:
        atomic_write_json(a.out, res)
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
