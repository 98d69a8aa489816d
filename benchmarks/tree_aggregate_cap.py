"""Tree DaD's two cost levers against the committed leaderboard cells (issue 19): a smaller
aggregate cap (``--cap``) and a partial forest refit (``--refresh``).

The default sweep's tree DaD (``dad`` over ExtraTreesRegressor) refits its forest from
scratch on at most ``max_aggregate = 50_000`` rows every iteration
(:data:`dadbench.results.grids.TREE_LEARNER_PARAMS`); the forest's fit is most of its
time. ``--refresh R`` refits only that share of the trees each iteration
(:func:`dadbench.learners.aggregate.refit`). This script runs the same cells with the
other setting through ``dadbench sweep`` (into
``--out``; finished cells there are kept, so a rerun only reports) and sets each beside
the committed record of the same task and seed: test error, the paired change with its
95 % interval, and wall seconds. The committed records' wall times were taken under
another load of the shared machine, so the time column is a rough ratio.

Usage (the three tables in ``results/bench``, against the full refit committed before
refresh 0.2: its records are those of commit fb13a10)::

    mkdir -p /tmp/fullrefit && git archive fb13a10 results/runs | tar -x -C /tmp/fullrefit
    python -m benchmarks.tree_aggregate_cap --cap 20000 --refresh 1 --out /tmp/cap20k \\
        --baseline-refresh 1 --runs /tmp/fullrefit/results/runs \\
        --md results/bench/tree_aggregate_cap.md
    python -m benchmarks.tree_aggregate_cap --refresh 0.34 --out /tmp/refresh34 \\
        --baseline-refresh 1 --runs /tmp/fullrefit/results/runs \\
        --md results/bench/tree_refresh34.md
    python -m benchmarks.tree_aggregate_cap --refresh 0.2 --out /tmp/refresh20 \\
        --baseline-refresh 1 --runs /tmp/fullrefit/results/runs \\
        --md results/bench/tree_refresh20.md

The last line of each table sums the paired cells' wall seconds. Without
``--baseline-refresh`` the script compares with whatever the tree grid commits
(:data:`COMMITTED`).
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
from dadbench.results.grids import TREE_BASE, TREE_BASE_PARAMS, TREE_LEARNER_PARAMS
from dadbench.results.records import load_records

TASKS = "pendulum,cartpole,helicopter,dmc-cartpole,gym-inverted-double-pendulum"


#: The tree grid's committed setting (the tables in results/bench were measured against the
#: full refit, refresh 1, before refresh 0.2 was adopted).
COMMITTED = {"max_aggregate": TREE_LEARNER_PARAMS["max_aggregate"],
             "refresh": float(TREE_LEARNER_PARAMS.get("refresh", 1.0))}


def _tree_dad(folder: Path, cap: int, refresh: float) -> dict[tuple[str, int], dict]:
    out = {}
    for r in load_records(folder):
        c = r["config"]
        lp = c.get("learner_params") or {}
        if (c["learner"] == "dad" and c["base"] == TREE_BASE
                and lp.get("max_aggregate") == cap
                and float(lp.get("refresh", 1.0)) == float(refresh)):
            out[(c["task_id"], int(c["seed"]))] = r
    return out


def _setting(cap: int, refresh: float) -> str:
    return f"{cap:,} rows" + ("" if refresh == 1.0 else f", refresh {refresh:g}")


def table(new: dict, old: dict, cap: int, refresh: float = 1.0,
          baseline: dict | None = None) -> tuple[str, list[dict]]:
    """The per-task table and its rows; the last line sums every paired cell's wall time."""
    baseline = baseline or _committed_args()
    rows, by_task = [], defaultdict(list)
    for key, r in sorted(new.items()):
        if key in old:
            by_task[key[0]].append((old[key], r))
    lines = [f"| task | seeds | test % at {_setting(**baseline)} | "
             f"at {_setting(cap, refresh)} | change [95 % CI] | wall s, committed -> now |",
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
    sa = sum(r["old_wall_s"] * r["seeds"] for r in rows)
    sb = sum(r["new_wall_s"] * r["seeds"] for r in rows)
    if rows:
        lines.append(f"| all ({sum(r['seeds'] for r in rows)} cells, wall s summed) | | | | | "
                     f"{sa:.0f} -> {sb:.0f} ({sa / sb:.1f}x) |")
    return "\n".join(lines), rows


def _commit(folder: Path) -> str:
    """The commit(s) the records in ``folder`` name."""
    names = {str(r.get("git_commit", "?"))[:7] for r in load_records(folder)}
    return ", ".join(sorted(names)) or "?"


def _committed_args() -> dict:
    return {"cap": COMMITTED["max_aggregate"], "refresh": COMMITTED["refresh"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cap", type=int, default=COMMITTED["max_aggregate"])
    ap.add_argument("--refresh", type=float, default=COMMITTED["refresh"])
    ap.add_argument("--out", required=True, help="folder of the capped cells' records")
    ap.add_argument("--runs", default="results/runs", help="the committed records")
    ap.add_argument("--baseline-refresh", type=float, default=COMMITTED["refresh"],
                    help="the refresh of the records in --runs to compare with (the tables "
                         "in results/bench: 1, the full refit committed before 0.2)")
    ap.add_argument("--seeds", default="5")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--md", default=None, help="also write the table here (markdown)")
    a = ap.parse_args(argv)
    cmd = [sys.executable, "-m", "dadbench.cli", "sweep", "--tasks", TASKS,
           "--learners", "dad", "--bases", TREE_BASE, "--seeds", a.seeds,
           *[x for k, v in TREE_BASE_PARAMS.items() for x in ("--base-param", f"{k}={v}")],
           "--param", f"max_aggregate={a.cap}",
           "--param", f"refresh={a.refresh:g}",
           "-j", str(a.jobs), "-q", "--out", a.out]
    base = {"cap": COMMITTED["max_aggregate"], "refresh": a.baseline_refresh}
    if (a.cap, a.refresh) == (base["cap"], base["refresh"]):
        ap.error("that is the baseline's setting: pass another --cap or --refresh")
    subprocess.run(cmd, check=True, env=dict(os.environ, MUJOCO_GL="disable"))
    md, rows = table(_tree_dad(Path(a.out), a.cap, a.refresh),
                     _tree_dad(Path(a.runs), **base), a.cap, a.refresh, base)
    print(md)
    if a.md:
        flags = (f"--cap {a.cap}" if a.cap != COMMITTED["max_aggregate"] else "") + (
            f" --refresh {a.refresh:g}") + (
            f" --baseline-refresh {a.baseline_refresh:g} --runs {a.runs}"
            if a.baseline_refresh != COMMITTED["refresh"] else "")
        head = (f"# Tree DaD at {_setting(a.cap, a.refresh)} against "
                f"{_setting(**base)}\n\nMade by `python -m "
                f"benchmarks.tree_aggregate_cap {flags.strip()} --out DIR --md {a.md}` "
                f"(seeds {a.seeds}; test error in %, lower is better; change = "
                "this setting minus the baseline, paired by seed; cells swept at "
                f"{_commit(Path(a.out))}).\n\n")
        atomic_write_text(a.md, head + md + "\n")
        atomic_write_text(Path(a.md).with_suffix(".json"), json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
