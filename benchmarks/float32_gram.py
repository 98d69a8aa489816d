"""Experiment (issue 19's roofline item): float32 Gram blocks accumulated in float64.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python benchmarks/float32_gram.py \
        [--tasks pendulum,cartpole,helicopter] [--seed 0] [--cache DIR]

Each ``gram_block`` call (one symmetric rank-k update of a block of at most
``GRAM_CHUNK`` rows of ``gain * [features | targets]``) is done in float32 (``ssyrk`` on
the block cast to float32) and the block's (q, q) result added to the float64 Gram.
Prints (1) the speed of one block update, float64 ``dsyrk`` against cast + ``ssyrk`` +
float64 add, alternated, CPU time; (2) per task, the default ``dad`` run (seed 0, default
K) both ways: fit CPU seconds and the test / validation headline errors, with their
relative change. The package is not changed: the float32 update is patched in here only.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np
from scipy.linalg.blas import dsyrk, ssyrk
from threadpoolctl import threadpool_limits

from dadbench.model import regressors
from dadbench.results.records import test_metrics
from dadbench.results.running.runner import run_experiment

_PLAIN = regressors.NormalEquationRidge.gram_block


def gram_block32(self, blk, A=None):
    """``gram_block`` with the block's product in float32, accumulated in float64."""
    if A is None:
        A = np.zeros((blk.shape[1], blk.shape[1]), order="F")
    S = ssyrk(np.float32(1.0 / (self.gain * self.gain)), blk.astype(np.float32).T,
              trans=0, lower=0)
    A += S
    return A


def block_speed(rows=2048, q=1022, repeats=8):
    rng = np.random.default_rng(0)
    blk = rng.standard_normal((rows, q))
    A = np.zeros((q, q), order="F")
    t64, t32 = [], []
    for _ in range(repeats):
        c = time.process_time()
        dsyrk(1.0, blk.T, beta=1.0, c=A, trans=0, lower=0, overwrite_c=1)
        t64.append(time.process_time() - c)
        c = time.process_time()
        A += ssyrk(np.float32(1.0), blk.astype(np.float32).T, trans=0, lower=0)
        t32.append(time.process_time() - c)
    return {"rows": rows, "q": q, "float64_s": float(np.median(t64)),
            "float32_s": float(np.median(t32)),
            "speedup": float(np.median(t64) / np.median(t32))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="pendulum,cartpole,helicopter")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", default=None)
    args = ap.parse_args()
    out = {"block": None, "tasks": {}}
    with threadpool_limits(limits=1), tempfile.TemporaryDirectory() as tmp:
        out["block"] = block_speed()
        print(json.dumps(out["block"]), flush=True)
        for task in args.tasks.split(","):
            res = {}
            for mode in ("float64", "float32"):
                regressors.NormalEquationRidge.gram_block = (
                    _PLAIN if mode == "float64" else gram_block32)
                try:
                    c = time.process_time()
                    rec = run_experiment(task, "dad", seed=args.seed, out_dir=None,
                                         cache=args.cache or tmp)
                    cpu = time.process_time() - c
                finally:
                    regressors.NormalEquationRidge.gram_block = _PLAIN
                t = test_metrics(rec)
                res[mode] = {"cpu_s": cpu, "fit_s": rec["timings"]["fit_seconds"],
                             "test_pct": t["nrmse_pct"],
                             "val_pct": rec["metrics"]["val"]["nrmse_pct"],
                             "per_traj": t["per_trajectory_pct"],
                             "variant": rec["learner"].get("variant"),
                             "best_iteration": rec["learner"]["best_iteration"]}
            a, b = res["float64"], res["float32"]
            row = {"fit_speedup": a["fit_s"] / b["fit_s"],
                   "test_rel_change": abs(b["test_pct"] - a["test_pct"]) / a["test_pct"],
                   "val_rel_change": abs(b["val_pct"] - a["val_pct"]) / a["val_pct"],
                   "per_traj_max_rel": float(np.max(np.abs(np.array(b["per_traj"])
                                                           - np.array(a["per_traj"]))
                                                    / np.array(a["per_traj"]))),
                   "same_choice": (a["variant"], a["best_iteration"]) ==
                                  (b["variant"], b["best_iteration"])}
            for r in res.values():
                r.pop("per_traj")
            out["tasks"][task] = {**res, **row}
            print(task, json.dumps(out["tasks"][task]), flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
