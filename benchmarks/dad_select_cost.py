"""Cost and test error of the default ``dad`` (variant selection) against the previous
default (restarts, horizon 3, 10 iterations: ``variants=null iterations=10
patience=null``), ``dad-paper`` (with and without the release's off-by-one) and
single-step, on the paper tasks (seed 0, the task's K).

    nice python -m benchmarks.dad_select_cost [--tasks pendulum cartpole helicopter]
        [--seed 0] [--trajectories K] [--tree] [--cells 1 2 ...]
        [--out results/dad_select_cost.md]

Each cell is one ``run_experiment`` (no record written); seconds are the whole run's
CPU time (``time.process_time``, BLAS pinned to 1 thread, so the count does
not depend on what else shares the machine), data generation excluded (cached first).
"""

from __future__ import annotations

import argparse
import time

from threadpoolctl import threadpool_limits

from dadbench.learners.dad_paper import DaDPaper
from dadbench.results.running.runner import run_experiment

CELLS = [
    ("single-step", "single-step", {}),
    ("dad (previous: restart-3, 10 it.)", "dad",
     {"variants": None, "iterations": 10, "patience": None}),
    ("dad (new: selection)", "dad", {}),
    ("dad-paper", "dad-paper", {}),
    ("dad-paper, release off-by-one", "dad-paper", {}),
]


#: ``--tree``: the leaderboard's tree grid (ExtraTrees, refit from scratch every iteration)
TREE = ("sklearn.ensemble:ExtraTreesRegressor",
        {"n_estimators": 30, "min_samples_leaf": 3, "n_jobs": 1}, {"max_aggregate": 50_000})
TREE_CELLS = [CELLS[0], CELLS[1], CELLS[2]]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["pendulum", "cartpole", "helicopter"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--trajectories", type=int, default=None, help="K (default: the task's)")
    ap.add_argument("--tree", action="store_true",
                    help="over the leaderboard's ExtraTrees base instead of RFF ridge")
    ap.add_argument("--cells", type=int, nargs="+", default=None,
                    help="indices of the rows to run (0 = single-step, always run first)")
    a = ap.parse_args(argv)
    base, bp, extra = TREE if a.tree else ("rff", None, {})
    cells = TREE_CELLS if a.tree else CELLS
    if a.cells is not None:
        cells = [cells[0]] + [cells[i] for i in a.cells if i != 0]
    lines = [f"Base `{base}` {bp or ''} {extra or ''}; K = {a.trajectories or 'the task default'}"
             f", seed {a.seed}; CPU seconds of the whole run (BLAS 1 thread).", "",
             "| task | learner | test NRMSE % | change vs single-step % | variant / "
             "best iterate | CPU s |", "|---|---|---|---|---|---|"]
    for task in a.tasks:
        ss = None
        for label, learner, params in cells:
            DaDPaper._released_offset = 1 if "off-by-one" in label else 0
            with threadpool_limits(1):
                if ss is None:  # generate / cache the dataset outside the timing
                    run_experiment(task, "single-step", seed=a.seed, out_dir=None,
                                   trajectories=a.trajectories)
                lp = {**extra, **params} if learner == "dad" else params
                t = time.process_time()
                rec = run_experiment(task, learner, seed=a.seed, learner_params=lp,
                                     out_dir=None, trajectories=a.trajectories, base=base,
                                     base_params=bp)
            sec = time.process_time() - t
            DaDPaper._released_offset = 0
            err = rec["metrics"]["test"]["nrmse_pct"]
            ss = err if learner == "single-step" else ss
            ch = 100.0 * (err - ss) / ss
            var = rec["learner"].get("variant")
            win = f"{var or '-'} / {rec['learner'].get('best_iteration')}"
            lines.append(f"| {task} | {label} | {err:.2f} | {ch:+.1f} | {win} | {sec:.0f} |")
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if a.out:
        with open(a.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
