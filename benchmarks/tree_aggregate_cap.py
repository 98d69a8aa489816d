"""Tree DaD with a smaller aggregate cap, against the committed leaderboard cells (issue 19).

The default sweep's tree DaD (``dad`` over ExtraTreesRegressor) refits its forest from
scratch on at most ``max_aggregate = 50_000`` rows every iteration
(:data:`dadbench.results.sweep.TREE_LEARNER_PARAMS`); the forest's fit is most of its
time. This script runs the same cells with another cap through ``dadbench sweep`` (into
``--out``; finished cells there are kept, so a rerun only reports) and sets each beside
the committed record of the same task and seed: test error, the paired change with its
95 % interval, and wall seconds. The committed records' wall times were taken under
another load of the shared machine, so the time column is a rough ratio.

Usage::

    python -m benchmarks.tree_aggregate_cap --cap 20000 --out /tmp/cap20k \\
        --md results/bench/tree_aggregate_cap.md
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats

from dadbench.fileio import atomic_write_text
from dadbench.results.sweep import TREE_BASE, TREE_BASE_PARAMS, TREE_LEARNER_PARAMS

TASKS = "pendulum,cartpole,helicopter,dmc-cartpole,gym-inverted-double-pendulum"


def _tree_dad(folder: Path, cap: int) -> dict[tuple[str, int], dict]:
    out = {}
    for p in sorted(Path(folder).glob("*.json")):
        r = json.loads(p.read_text())
        c = r["config"]
        if (c["learner"] == "dad" and c["base"] == TREE_BASE
                and (c.get("learner_params") or {}).get("max_aggregate") == cap):
            out[(c["task_id"], int(c["seed"]))] = r
    return out


def table(new: dict, old: dict, cap: int) -> tuple[str, list[dict]]:
    rows, by_task = [], defaultdict(list)
    for key, r in sorted(new.items()):
        if key in old:
            by_task[key[0]].append((old[key], r))
    lines = [f"| task | seeds | test % at {TREE_LEARNER_PARAMS['max_aggregate']:,} rows | "
             f"at {cap:,} | change [95 % CI] | wall s, committed -> now |",
             "|---|---:|---:|---:|---|---|"]
    for task, pairs in by_task.items():
        a = np.array([o["metrics"]["test"]["nrmse_pct"] for o, _ in pairs])
        b = np.array([n["metrics"]["test"]["nrmse_pct"] for _, n in pairs])
        ta = np.array([o["timings"]["wall_seconds"] for o, _ in pairs])
        tb = np.array([n["timings"]["wall_seconds"] for _, n in pairs])
        d = b - a
        half = (float(stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d)))
                if len(d) > 1 else float("nan"))
        rows.append({"task": task, "seeds": len(d), "old_pct": float(a.mean()),
                     "new_pct": float(b.mean()), "change": float(d.mean()),
                     "ci95": [float(d.mean() - half), float(d.mean() + half)],
                     "old_wall_s": float(ta.mean()), "new_wall_s": float(tb.mean())})
        lines.append(f"| {task} | {len(d)} | {a.mean():.2f} | {b.mean():.2f} | "
                     f"{d.mean():+.2f} [{d.mean() - half:+.2f}, {d.mean() + half:+.2f}] | "
                     f"{ta.mean():.1f} -> {tb.mean():.1f} ({ta.mean() / tb.mean():.1f}x) |")
    return "\n".join(lines), rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cap", type=int, default=20_000)
    ap.add_argument("--out", required=True, help="folder of the capped cells' records")
    ap.add_argument("--runs", default="results/runs", help="the committed records")
    ap.add_argument("--seeds", default="5")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--md", default=None, help="also write the table here (markdown)")
    a = ap.parse_args(argv)
    cmd = [sys.executable, "-m", "dadbench.cli", "sweep", "--tasks", TASKS,
           "--learners", "dad", "--bases", TREE_BASE, "--seeds", a.seeds,
           *[x for k, v in TREE_BASE_PARAMS.items() for x in ("--base-param", f"{k}={v}")],
           "--param", f"max_aggregate={a.cap}", "-j", str(a.jobs), "-q", "--out", a.out]
    subprocess.run(cmd, check=True, env=dict(os.environ, MUJOCO_GL="disable"))
    md, rows = table(_tree_dad(Path(a.out), a.cap),
                     _tree_dad(Path(a.runs), TREE_LEARNER_PARAMS["max_aggregate"]), a.cap)
    print(md)
    if a.md:
        head = (f"# Tree DaD with a {a.cap:,}-row aggregate cap against the committed "
                f"{TREE_LEARNER_PARAMS['max_aggregate']:,}\n\nMade by `python -m "
                f"benchmarks.tree_aggregate_cap --cap {a.cap} --out DIR --md {a.md}` "
                f"(seeds {a.seeds}; test error in %, lower is better; change = capped "
                "minus committed, paired by seed).\n\n")
        atomic_write_text(a.md, head + md + "\n")
        atomic_write_text(Path(a.md).with_suffix(".json"), json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
