"""DaD over the bootstrap ensemble: the exact fast paths against the code before them.

    nice python -m benchmarks.ensemble_speed [--baseline DIR] [--cells pendulum:60 ...]
        [--repeats 1] [--learner dad] [--with-rff]

Each cell (``task:trajectories``) is one ``run_experiment`` of ``--learner`` over
``--base ensemble`` (5 RFF members, the defaults), run in a fresh child process with one
BLAS thread, once per arm and repeat, the arms alternating so that both see the same
load: *before* is the checkout at ``--baseline`` (a ``git worktree`` of the commit before
the fast paths, put first on the child's ``PYTHONPATH``) or, without it, this checkout
with the fast paths switched off (:func:`use_plain_paths`); *after* is this checkout.

Reported per cell: each arm's run wall seconds (the minimum over repeats), the ratios of
the wall, CPU and fit seconds (``timings.fit_seconds``: the learner's fit alone), and
whether the two arms' records have the same numbers (metrics, history without its
timings, uncertainty scores, variant curves), which the script requires (exit 1
otherwise). With ``--with-rff`` the same cell over ``--base rff`` (this checkout) is timed
too, and the ensemble's fit seconds are given as a multiple of its: with 5 members, each
a full Gram update on as many rows as the single RFF model's, about 5x is the floor of
the exact paths. Times are this machine's under its load at the time; only the ratios
carry.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

#: Default cells: (task, trajectories), small enough to run in a few minutes.
CELLS = ("pendulum:60", "helicopter:120")

_CHILD = r"""
import json, sys, time
from threadpoolctl import threadpool_limits
args = json.loads(sys.argv[1])
if args["plain"]:
    from benchmarks.ensemble_speed import use_plain_paths
    use_plain_paths()
import dadbench
from dadbench.results.running.runner import run_experiment
with threadpool_limits(limits=1):
    w0, c0 = time.perf_counter(), time.process_time()
    rec = run_experiment(args["task"], args["learner"], seed=0, base=args["base"],
                         trajectories=args["k"], out_dir=None)
    w, c = time.perf_counter() - w0, time.process_time() - c0
hist = [{k: v for k, v in h.items() if k != "fit_seconds"} for h in rec["history"]]
numbers = {"metrics": rec["metrics"], "history": hist,
           "uncertainty": rec.get("uncertainty"), "variants": rec["learner"].get("variants")}
print(json.dumps({"wall": w, "cpu": c, "fit": rec["timings"]["fit_seconds"],
                  "dadbench": dadbench.__file__, "numbers": numbers}))
"""


def use_plain_paths() -> None:
    """Switch this process's fast paths of DaD over an ensemble off (the *before* arm).

    The rollout calls the checked ``predict`` at every step, the Gram split is the
    ``triu`` sum, and the preflight trial fits full-size ensemble members.
    """
    import numpy as np

    from dadbench.learners import base
    from dadbench.model import regressors
    from dadbench.model.dynamics import DynamicsModel

    def plain_symmetric(U):
        G = np.triu(U)
        G += np.triu(G, 1).T
        return G

    small = base.small_base_params
    DynamicsModel.step_function = lambda self, x0, inputs=None: self.predict
    regressors.symmetric_from_upper = plain_symmetric
    base.small_base_params = lambda b, p: None if b == "ensemble" else small(b, p)


def run_arm(task: str, k: int, learner: str, *, baseline: str | None, plain: bool,
            base: str = "ensemble") -> dict:
    """One cell in a child process; its times and its record's numbers."""
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "disable"))
    env["PYTHONPATH"] = os.pathsep.join([p for p in (baseline, str(root)) if p])
    arg = json.dumps({"task": task, "k": k, "learner": learner, "plain": plain, "base": base})
    out = subprocess.run([sys.executable, "-c", _CHILD, arg], env=env, cwd=baseline or root,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", help="checkout of the code before (default: this one "
                    "with the fast paths off)")
    ap.add_argument("--cells", nargs="+", default=list(CELLS), help="task:trajectories")
    ap.add_argument("--learner", default="dad")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--with-rff", action="store_true", help="also time the cell over the "
                    "rff base (this checkout), for the ensemble's cost against one member's")
    a = ap.parse_args(argv)
    before = f"baseline {a.baseline}" if a.baseline else "fast paths off"
    print(f"{a.learner} --base ensemble, 1 BLAS thread, loadavg {os.getloadavg()[0]:.1f}; "
          f"before = {before}")
    print(f"{'cell':18s} {'before s':>9s} {'after s':>9s} {'ratio':>6s} "
          f"{'cpu ratio':>9s} {'fit ratio':>9s}  same numbers"
          + (f" {'rff s':>6s} {'ens/rff fit':>11s}" if a.with_rff else ""))
    ok = True
    for cell in a.cells:
        task, k = cell.split(":")
        runs = {"before": [], "after": []}
        for _ in range(a.repeats):
            runs["before"].append(run_arm(task, int(k), a.learner, baseline=a.baseline,
                                          plain=a.baseline is None))
            runs["after"].append(run_arm(task, int(k), a.learner, baseline=None, plain=False))
        if a.baseline:
            assert runs["before"][0]["dadbench"].startswith(str(Path(a.baseline).resolve()))
        same = all(r["numbers"] == runs["after"][0]["numbers"]
                   for r in runs["before"] + runs["after"])
        ok &= same
        wb, wa = (min(r["wall"] for r in runs[s]) for s in ("before", "after"))
        cb, ca = (min(r["cpu"] for r in runs[s]) for s in ("before", "after"))
        fb, fa = (min(r["fit"] for r in runs[s]) for s in ("before", "after"))
        extra = ""
        if a.with_rff:
            rff = run_arm(task, int(k), a.learner, baseline=None, plain=False, base="rff")
            extra = f" {rff['wall']:6.1f} {fa / rff['fit']:10.2f}x"
        print(f"{task + '/K=' + k:18s} {wb:9.1f} {wa:9.1f} {wb / wa:5.2f}x {cb / ca:8.2f}x "
              f"{fb / fa:8.2f}x  {'yes' if same else 'NO':12s}{extra}")
    print(f"loadavg at the end {os.getloadavg()[0]:.1f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
