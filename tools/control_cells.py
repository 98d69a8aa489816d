"""The leaderboard's control scores: ``run --control`` for every controlled task with a
control score x the four learners x 5 seeds (or ``--tasks``, ``--learners``, ``--base``),
written into ``results/runs``.

Each record is the same cell ``dadbench sweep`` makes (same config hash, same file name)
with its ``control`` part added, so a sweep afterwards finds the cells done. One process
per (task, seed) runs the four learners on one dataset, so the oracle and floor episodes
(memoised per process) are paid once per task and seed, not once per learner.

Usage, from the repository root at a clean commit::

    python tools/control_cells.py [-j 2] [--seeds 0-4] [--out results/runs]
        [--tasks A,B] [--learners A,B] [--base rff]
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import sys
import time

TASKS = ("dmc-cartpole-v0", "gym-inverted-double-pendulum-v0", "helicopter-inputs-v0")
LEARNERS = ("single-step", "dad", "lagged-error", "bptt")


def _cell(task: str, seed: int, out: str, learners=LEARNERS, base: str = "rff") -> str:
    from dadbench.results.running.runner import run_many
    from dadbench.threads import pin_blas

    t0 = time.perf_counter()
    with pin_blas(1):
        recs = run_many(task, list(learners), seed=seed, base=base, out_dir=out,
                        control=True)
    scores = ", ".join(f"{r['config']['learner']} {r['control']['score']:.3f}" for r in recs)
    return f"{task} seed {seed} {base} ({time.perf_counter() - t0:.0f} s): {scores}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--seeds", default="0-4", help="e.g. 0-4 or 0,2")
    ap.add_argument("--out", default="results/runs")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--learners", default=",".join(LEARNERS))
    ap.add_argument("--base", default="rff")
    a = ap.parse_args(argv)
    tasks = [t for t in a.tasks.split(",") if t]
    learners = tuple(n for n in a.learners.split(",") if n)
    lo, _, hi = a.seeds.partition("-")
    seeds = (list(range(int(lo), int(hi) + 1)) if hi
             else [int(s) for s in a.seeds.split(",")])
    jobs = [(t, s) for s in seeds for t in tasks]
    with cf.ProcessPoolExecutor(max_workers=a.jobs) as pool:
        futs = [pool.submit(_cell, t, s, a.out, learners, a.base) for t, s in jobs]
        for f in cf.as_completed(futs):
            print(f.result(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
