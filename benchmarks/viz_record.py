"""What recording costs: 10 test trajectories, 3 learners, one .rrd file.

    python benchmarks/viz_record.py [--task helicopter] [-k 200] [-n 5] [--out DIR]

Fits single-step, dad and lagged-error once (fixed RFF parameters, no tuning: the fit is
not what is measured), then times

* the ``on_iteration`` hook during DaD's fit (a deep copy of each iterate), as fit time
  with the hook minus fit time without it;
* :func:`dadbench.viz.record_models`: rolling every learner (and every DaD iterate) out
  on the 10 trajectories, ``mj_kinematics`` on every state, logging, writing the file;
  split into its kinematics part and the rest;

and prints the file size. BLAS threads are pinned to 1 (threadpoolctl).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from dadbench import viz
from dadbench.results.running.runner import run_experiment
from dadbench.tasks import get_task

FIXED = {"n_features": 500, "sigma": 2.0, "alpha": 1e-3}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="helicopter")
    ap.add_argument("-k", "--trajectories", type=int, default=200)
    ap.add_argument("-n", "--iterations", type=int, default=5)
    ap.add_argument("--learners", default="single-step,dad,lagged-error")
    ap.add_argument("--record-trajectories", type=int, default=10)
    ap.add_argument("--out", default="/tmp/dadbench-viz-bench")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    task = get_task(a.task)
    fitted, rows, got = [], {}, viz.FitCollector()
    with threadpool_limits(1):
        for name in a.learners.split(","):
            rec = viz.IterationRecorder()
            r = run_experiment(task, name, trajectories=a.trajectories,
                               iterations=a.iterations, base_params=FIXED, out_dir=None,
                               on_iteration=rec, on_fitted=got)
            est = got.got["learner"]
            fitted += viz.fitted_from_run(name, est, None, rec, include_baseline=False)
            rows[name] = {"fit_seconds_with_hook": r["timings"]["fit_seconds"],
                          "iterates_kept": len(rec.models)}
            if rec.models:  # the hook's own cost: the same fit without it
                r0 = run_experiment(task, name, trajectories=a.trajectories,
                                    iterations=a.iterations, base_params=FIXED, out_dir=None)
                rows[name]["fit_seconds_without_hook"] = r0["timings"]["fit_seconds"]
        ds = got.got["dataset"]
        n_test = len(ds.splits["test"])
        ids = list(range(min(a.record_trajectories, n_test)))
        truth = ds.part("test", clean=True)[ids]
        times, sizes = [], []
        for i in range(a.repeats):
            t0 = time.perf_counter()
            info = viz.record_models(out / f"{task.name}_{i}.rrd", task, ds, fitted,
                                     trajectories=ids)
            times.append(time.perf_counter() - t0)
            sizes.append(info.bytes)
        # the kinematics part alone: every state of truth, predictions and DaD iterates
        n_states = truth.size // truth.shape[-1] * (1 + len(fitted))
        n_states += sum(len(f.iterations.models) * truth.size // truth.shape[-1]
                        for f in fitted if f.iterations is not None and
                        len(f.iterations.models) > 1)
        t0 = time.perf_counter()
        viz.body_poses(task, np.tile(truth.reshape(-1, truth.shape[-1]),
                                     (n_states // (truth.size // truth.shape[-1]), 1)))
        t_kin = time.perf_counter() - t0
    print(json.dumps({
        "task": task.id, "trajectories_recorded": len(ids), "steps": int(truth.shape[1]),
        "state_dim": int(truth.shape[2]), "learners": rows,
        "record_seconds": times, "record_seconds_median": float(np.median(times)),
        "kinematics_seconds": t_kin, "kinematics_states": n_states,
        "rrd_bytes": sizes[-1], "rrd_megabytes": sizes[-1] / 1e6, "blas_threads": 1,
    }, indent=2))


if __name__ == "__main__":
    main()
