"""Fit time of ``--base sindy``: the Gram solver (default) against pysindy's own fit.

    python -m benchmarks.sindy_speed [--tasks pendulum,cartpole] [--seed 0] [-n 2]
                                     [--modes single-step,dad-n,dad] [--plain single-step,dad-n]
    python -m benchmarks.sindy_speed --agreement [--tasks ...] [--degrees 1,2,3]

For each task at its full trajectory count (seed 0's dataset), each mode is fit with
``solver="gram"`` and, where ``--plain`` names the mode, with ``solver="pysindy"`` (the
plain path: every fit is ``DiscreteSINDy.fit`` on the rows, and DaD refits it on its
aggregate, capped at ``max_aggregate`` rows):

- ``single-step``: the tuned single-step model (threshold x degree, one-step CV);
- ``dad-n``: DaD's restart variant (horizon 3) for ``-n`` iterations, no early stopping.
  With ``-n 2`` the aggregate stays under DaD's 200,000-row cap on the paper tasks, so
  both solvers fit the same pairs and the test errors should agree;
- ``dad``: the registered ``dad`` (variant selection, up to 30 iterations each). The
  plain path refits on a reservoir of at most 200,000 rows; the Gram path adds every
  pair (as the RFF base does), so its test error may differ.

``--agreement`` instead fits both solvers on each task's one-step training pairs (target
``next``) at each degree (those within ``MAX_TERMS``) and the thresholds 1e-4 and 1e-2, and
prints the largest coefficient difference relative to the largest coefficient, the
same-sparsity check, the iteration counts and the two fit times.

Each run goes through ``dadbench.evaluate`` (what ``dadbench run`` does, no record
written): the times are the record's fit seconds (wall) with BLAS pinned to one thread,
the test error its ``test_nrmse_pct``. The machine's rates
(``benchmarks.perf.machine_rates``) are probed before and after.
"""

from __future__ import annotations

import argparse
import time

from threadpoolctl import threadpool_limits

from dadbench.learners import DaD, SingleStep
from dadbench.tasks import get_task

MODES = ("single-step", "dad-n", "dad")


def learner(mode: str, solver: str, iterations: int, seed: int):
    bp = {"solver": solver}
    if mode == "single-step":
        return SingleStep(base="sindy", base_params=bp, random_state=seed)
    if mode == "dad-n":
        return DaD(base="sindy", base_params=bp, variants=None, iterations=iterations,
                   patience=None, random_state=seed)
    return DaD(base="sindy", base_params=bp, random_state=seed)


def measure(task, mode: str, solver: str, iterations: int, seed: int) -> dict:
    """One run through ``dadbench.evaluate`` (the path of ``dadbench run``, no record
    written): its fit seconds, test error and the tuned degree and threshold."""
    import dadbench

    rec = dadbench.evaluate(learner(mode, solver, iterations, seed), task, seed=seed)
    used = rec["learner"].get("base_params_used") or {}
    return {"seconds": rec["timings"]["fit_seconds"],
            "test": rec["metrics"]["test"]["nrmse_pct"],
            "params": {k: used[k] for k in ("degree", "threshold") if k in used}}


def agreement(names, degrees, seed: int) -> None:
    import numpy as np

    from dadbench.data import generate
    from dadbench.model.dynamics import make_targets, one_step_pairs
    from dadbench.model.sindy import MAX_TERMS, SINDyRegressor, n_library_terms

    print("| task | rows | degree | threshold | terms | coef max rel diff | same support "
          "| iterations | gram s | pysindy s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        ds = generate(get_task(name), seed=seed)
        X, Xn = one_step_pairs(ds.part("train"), ds.part_inputs("train"))
        Y = make_targets(X, Xn, "next")
        for deg in degrees:
            if n_library_terms(X.shape[1], deg) > min(MAX_TERMS, len(X)):
                continue
            for thr in (1e-4, 1e-2):
                fits, secs = [], []
                for solver in ("gram", "pysindy"):
                    t0 = time.perf_counter()
                    fits.append(SINDyRegressor(degree=deg, threshold=thr, solver=solver).fit(X, Y))
                    secs.append(time.perf_counter() - t0)
                a, b = fits
                rel = np.abs(a.coef_ - b.coef_).max() / max(np.abs(b.coef_).max(), 1e-300)
                print(f"| {name} | {len(X)} | {deg} | {thr:g} | {a.n_terms_} | {rel:.1e} | "
                      f"{np.array_equal(a.coef_ != 0, b.coef_ != 0)} | {a.n_iter_}/{b.n_iter_} "
                      f"| {secs[0]:.2f} | {secs[1]:.2f} |", flush=True)


def rates() -> str:
    try:
        from benchmarks.perf.machine_rates import MachineProbe, short
    except Exception as exc:  # the probe needs mujoco's bundled model
        return f"(no probe: {exc})"
    return short(MachineProbe().sample())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default="pendulum,cartpole")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("-n", "--iterations", type=int, default=2)
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--plain", default="single-step,dad-n",
                    help="modes also fit with solver='pysindy' ('' for none)")
    ap.add_argument("--agreement", action="store_true",
                    help="compare the two solvers' coefficients instead of timing runs")
    ap.add_argument("--degrees", default="1,2,3")
    args = ap.parse_args(argv)
    if args.agreement:
        with threadpool_limits(1):
            agreement(args.tasks.split(","), [int(d) for d in args.degrees.split(",")],
                      args.seed)
        return
    modes = [m for m in args.modes.split(",") if m]
    plain = {m for m in args.plain.split(",") if m}
    with threadpool_limits(1):
        print(f"rates before: {rates()}", flush=True)
        print("| task | mode | pysindy fit s | gram fit s | speed-up | pysindy test % | "
              "gram test % | gram's degree, threshold |")
        print("|---|---|---|---|---|---|---|---|")
        for name in args.tasks.split(","):
            task = get_task(name)
            for mode in modes:
                label = f"dad, {args.iterations} it." if mode == "dad-n" else mode
                new = measure(task, mode, "gram", args.iterations, args.seed)
                old = measure(task, mode, "pysindy", args.iterations, args.seed) \
                    if mode in plain else None
                o_s = f"{old['seconds']:.1f}" if old else "-"
                o_t = f"{old['test']:.3f}" if old else "-"
                ratio = f"{old['seconds'] / new['seconds']:.1f}x" if old else "-"
                print(f"| {task.id} | {label} | {o_s} | {new['seconds']:.1f} | {ratio} | "
                      f"{o_t} | {new['test']:.3f} | {new['params']} |", flush=True)
        print(f"rates after: {rates()}")


if __name__ == "__main__":
    main()
