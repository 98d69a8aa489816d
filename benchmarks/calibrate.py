"""Calibrate a task's difficulty with the single-step learner only.

For each combination of overrides (time step, initial-velocity scale, sensor noise) this
writes a temporary variant of the task file, generates the dataset, fits the tuned
single-step RFF baseline and prints its test normalized error. DaD is never looked at.

    python benchmarks/calibrate.py pendulum --dt 0.1 0.2 --vel 1 2 --sensor 0 0.02
    python benchmarks/calibrate.py dmc-cartpole --dt 0.05 0.1 --amplitude 0.3 0.5 --cutoff 1

For a controlled task ``--amplitude`` / ``--cutoff`` override its ``[policy]`` and the
learner is fit and scored with the recorded inputs.

The chosen values and the measured error go into the task file's comments.
"""

from __future__ import annotations

import argparse
import itertools
import json
import tempfile
import tomllib
from pathlib import Path

from dadbench.data.generate import generate
from dadbench.learners import make_learner
from dadbench.model.metrics import evaluate
from dadbench.tasks import get_task, resolve_task_id


def dump_toml(d, prefix=""):
    """``d`` (a parsed task file) as TOML text: scalars first, then its tables and arrays of
    tables (``[prefix.key]``, ``[[prefix.key]]``); also used by ``helicopter_calibrate`` and
    ``video_calibrate``."""
    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    for k, v in tables:
        name = f"{prefix}{k}"
        if isinstance(v, list):
            for item in v:
                lines.append(f"\n[[{name}]]")
                lines += [f"{kk} = {json.dumps(vv)}" for kk, vv in item.items()]
        elif all(not isinstance(x, dict) for x in v.values()):
            lines.append(f"\n[{name}]")
            lines += [f"{kk} = {json.dumps(vv)}" for kk, vv in v.items()]
        else:
            lines.append(f"\n[{name}]")
            for kk, vv in v.items():
                inner = ", ".join(f'"{a}" = {json.dumps(b)}' for a, b in vv.items())
                lines.append(f"{kk} = {{ {inner} }}")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("task")
    ap.add_argument("--dt", type=float, nargs="+")
    ap.add_argument("--vel", type=float, nargs="+", help="scale of the qvel ranges")
    ap.add_argument("--sensor", type=float, nargs="+")
    ap.add_argument("--process", type=float, nargs="+")
    ap.add_argument("--amplitude", type=float, nargs="+", help="policy amplitude")
    ap.add_argument("--cutoff", type=float, nargs="+", help="policy cutoff [Hz]")
    ap.add_argument("--steps", type=int, nargs="+", help="states per trajectory")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trajectories", type=int)
    a = ap.parse_args(argv)
    path = resolve_task_id(a.task)
    raw = tomllib.loads(path.read_text())
    pol = raw.get("policy", {})
    grid = itertools.product(a.dt or [raw["simulation"]["dt"]], a.vel or [1.0],
                             a.sensor or [raw.get("noise", {}).get("sensor", 0.0)],
                             a.process or [raw.get("noise", {}).get("process", 0.0)],
                             a.amplitude or [pol.get("amplitude")],
                             a.cutoff or [pol.get("cutoff")],
                             a.steps or [raw["simulation"]["steps"]])
    print("dt\tvel\tsensor\tprocess\tamplitude\tcutoff\tsteps\tSS_test_nrmse_pct\tsigma"
          "\talpha")
    for dt, vel, sensor, process, amp, cutoff, steps in grid:
        r = json.loads(json.dumps(raw))
        r["simulation"]["dt"] = dt
        r["simulation"]["steps"] = steps
        if "qvel" in r.get("initial_state", {}):
            r["initial_state"]["qvel"] = {j: [lo * vel, hi * vel] for j, (lo, hi)
                                          in r["initial_state"]["qvel"].items()}
        for key, val in (("amplitude", amp), ("cutoff", cutoff)):
            if val is not None:
                r["policy"][key] = val
        r.setdefault("noise", {})
        r["noise"]["sensor"] = sensor
        r["noise"]["process"] = process
        if "model" in r:
            r["model"] = str((path.parent.parent / "models" / r["model"]).resolve())
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "variant.toml"
            p.write_text(dump_toml(r))
            task = get_task(str(p))
            ds = generate(task, seed=a.seed, trajectories=a.trajectories)
        ss = make_learner("single-step", random_state=a.seed).fit(
            ds.part("train"), ds.part("val"), train_inputs=ds.part_inputs("train"),
            val_inputs=ds.part_inputs("val"))
        ev = evaluate(ss, ds.part("test", clean=True), inputs=ds.part_inputs("test"))
        b = ss.tuning_["best"]
        print(f"{dt}\t{vel}\t{sensor}\t{process}\t{amp}\t{cutoff}\t{steps}\t"
              f"{ev['nrmse_pct']:.3f}\t{b['sigma']:.3g}\t{b['alpha']:.0e}", flush=True)


if __name__ == "__main__":
    main()
