"""Calibrate the helicopter task's difficulty with the single-step learner only.

Like ``benchmarks/calibrate.py`` but for the helicopter's initial-state tables (per-
component ranges, attitude, activations): for each combination of recorded interval
``--dt``, initial-range scale ``--scale`` (position, attitude and velocity ranges),
sensor noise and process noise, write a temporary task variant, generate it, fit the tuned
single-step RFF baseline and print its test normalized error and the start rejection rate.
DaD is never looked at.

    python benchmarks/helicopter_calibrate.py --dt 0.1 0.3 --process 0 1 -k 200 --seeds 0 1
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from dadbench.data.generate import generate
from dadbench.learners import make_learner
from dadbench.model.metrics import evaluate
from dadbench.tasks import get_task, resolve_task_id

sys.path.insert(0, str(Path(__file__).parent))
from calibrate import dump_toml  # noqa: E402


def _scale(r, s):
    if isinstance(r[0], list):
        return [[lo * s, hi * s] for lo, hi in r]
    return [r[0] * s, r[1] * s]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="helicopter")
    ap.add_argument("--dt", type=float, nargs="+")
    ap.add_argument("--scale", type=float, nargs="+", default=[1.0])
    ap.add_argument("--sensor", type=float, nargs="+")
    ap.add_argument("--process", type=float, nargs="+")
    ap.add_argument("--steps", type=int, nargs="+")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("-k", "--trajectories", type=int, default=200)
    a = ap.parse_args(argv)
    path = resolve_task_id(a.task)
    raw = tomllib.loads(path.read_text())
    sim, noise = raw["simulation"], raw.get("noise", {})
    grid = itertools.product(a.dt or [sim["dt"]], a.scale, a.sensor or [noise.get("sensor", 0)],
                             a.process or [noise.get("process", 0)], a.steps or [sim["steps"]])
    print("dt\tscale\tsensor\tprocess\tsteps\tseed\tSS_test_nrmse_pct\trejection\tsigma\talpha"
          "\tgen_s", flush=True)
    for dt, scale, sensor, process, steps in grid:
        r = json.loads(json.dumps(raw))
        r["simulation"].update(dt=dt, steps=steps)
        init = r["initial_state"]
        for part in ("qpos", "attitude", "qvel"):
            init[part] = {j: _scale(v, scale) for j, v in init.get(part, {}).items()}
        r.setdefault("noise", {}).update(sensor=sensor, process=process)
        r["model"] = str((path.parent.parent / "models" / r["model"]).resolve())
        errs = []
        for seed in a.seeds:
            with tempfile.TemporaryDirectory() as tmp:
                p = Path(tmp) / "variant.toml"
                p.write_text(dump_toml(r))
                task = get_task(str(p))
                t0 = time.perf_counter()
                ds = generate(task, seed=seed, trajectories=a.trajectories)
                gen_s = time.perf_counter() - t0
            ss = make_learner("single-step", random_state=seed).fit(ds.part("train"),
                                                                    ds.part("val"))
            ev = evaluate(ss, ds.part("test", clean=True))
            b = ss.tuning_["best"]
            rej = ds.meta["controller"]["starts"]["rejection_rate"]
            errs.append(ev["nrmse_pct"])
            print(f"{dt}\t{scale}\t{sensor}\t{process}\t{steps}\t{seed}\t{ev['nrmse_pct']:.3f}\t"
                  f"{rej:.4f}\t{b['sigma']:.3g}\t{b['alpha']:.0e}\t{gen_s:.1f}", flush=True)
        if len(errs) > 1:
            print(f"# mean over seeds {a.seeds}: {np.mean(errs):.3f} +- {np.std(errs):.3f}",
                  flush=True)


if __name__ == "__main__":
    main()
