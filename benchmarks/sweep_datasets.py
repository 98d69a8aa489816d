"""A sweep's video datasets made side by side on its workers against one after another.

``dadbench sweep -j N`` makes the missing datasets of a video task on N worker processes
(:func:`dadbench.results.running.executors.generate_datasets`) before its cells; the
driver used to make them one after another. This script times both in one run, on the
same datasets (a scene with fewer episodes, each seed its own dataset), alternating which
goes first, and checks that both give the same arrays::

    nice python -m benchmarks.sweep_datasets [--scene flag] [--episodes 8] [--seeds 4]
        [-j 2] [--repeats 2] [--out results/bench/sweep_datasets.json]

It prints and writes the wall times, their ratio and the load average: on a machine
busy with other work the ratio says less than 2 workers can give.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.video_calibrate import write_variant
from dadbench.data.cache import load_or_generate
from dadbench.errors import DadbenchError
from dadbench.results.records import git_commit
from dadbench.results.running.executors import generate_datasets
from dadbench.tasks.task import load_task


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="flag")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", default="results/bench/sweep_datasets.json")
    a = ap.parse_args(argv)
    if min(a.episodes, a.seeds, a.jobs, a.repeats) < 1:
        print("error: --episodes, --seeds, -j and --repeats must be at least 1", file=sys.stderr)
        return 2
    commit = git_commit()
    runs = {"serial": [], "side by side": []}
    with tempfile.TemporaryDirectory() as tmp:
        path = write_variant(a.scene, f"episodes.count={a.episodes}", Path(tmp) / "t.toml",
                             id=f"{a.scene}-bench-v0")
        try:
            task = load_task(path).validate()
        except DadbenchError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        load = [os.getloadavg()[0]]
        for rep in range(a.repeats):
            order = ["serial", "side by side"][::1 if rep % 2 == 0 else -1]
            for how in order:
                cache = Path(tmp) / f"{how.replace(' ', '_')}{rep}"
                t0 = time.perf_counter()
                if how == "serial":
                    for s in range(a.seeds):
                        load_or_generate(task, seed=s, cache=cache)
                else:
                    generate_datasets([(str(path), s, None) for s in range(a.seeds)],
                                      jobs=a.jobs, blas_threads=1, cache=cache)
                runs[how].append(time.perf_counter() - t0)
        load.append(os.getloadavg()[0])
        same = all(np.array_equal(
            load_or_generate(task, seed=s, cache=Path(tmp) / "serial0")[0].states,
            load_or_generate(task, seed=s, cache=Path(tmp) / "side_by_side0")[0].states)
            for s in range(a.seeds))
    med = {k: statistics.median(v) for k, v in runs.items()}
    out = {"command": "python -m benchmarks.sweep_datasets " + " ".join(sys.argv[1:]
                                                                        if argv is None
                                                                        else argv),
           "commit": commit, "scene": a.scene, "episodes": a.episodes, "datasets": a.seeds,
           "jobs": a.jobs, "cpus": os.cpu_count(), "wall_s": runs, "median_s": med,
           "ratio": med["serial"] / med["side by side"], "same_arrays": bool(same),
           "load_average": load}
    print(f"{a.seeds} {a.scene} datasets of {a.episodes} episodes: serial "
          f"{med['serial']:.1f} s, side by side on {a.jobs} workers "
          f"{med['side by side']:.1f} s ({out['ratio']:.2f}x); same arrays: {same}; "
          f"load average {load[0]:.1f} -> {load[1]:.1f}")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(out, indent=1) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
