"""Regime study: where does DaD help? single-step, ``dad-paper`` and ``dad`` over the
dynamics, sampling, start energy and noise of pendulum and cart-pole, plus the
helicopter's noise axis.

    nice python -m benchmarks.regimes [--trajectories 1000] [--seeds 5] [--full] [-j 2]
        [--only pendulum cartpole helicopter] [--cells GLOB ...] [--out results/regimes.md]
        [--report]

Each cell is a task written as TOML (and, for the dynamics axis, an MJCF beside it) into
a temporary folder, derived from the bundled ``-v0`` task by changing one or two
settings. By default the study is a **partial factorial**: every axis is varied alone
around the ``-v0`` base (plus "both noises"), which is what the committed
``results/regimes.md`` holds; ``--full`` runs the whole cross product of the axes (about
40x the compute). Dynamics:

* ``damped``: the bundled model (joint damping as in ``models/*.xml``);
* ``undamped``: every joint's damping set to 0;
* ``limit-cycle``: a van der Pol-like pump on the hinge, a general actuator with no
  control whose bias force is ``+k * qvel`` (negative damping) clamped to ``+-F``
  (``forcerange``), against a larger hinge damping: small motions grow, large ones decay,
  so every trajectory is drawn to one periodic orbit.

Scores are the test split's normalized multi-step error (%), and the change of each DaD
learner against single-step on the same seed; intervals are 95 % Student-t over seeds
(:func:`dadbench.results.reporting.leaderboard.t_interval`). Results are appended to
``<out>.jsonl`` as cells finish, so an interrupted run resumes where it stopped; ``-j``
runs that many cells at once (one process each, one BLAS thread each: the same numbers as
``-j 1``, since each cell's seeds and learners run in order in its own process), and
``--cells`` (``fnmatch`` patterns on ``"task: cell"``) runs a subset; ``--report`` only
rewrites the table from the log. Within a cell the
three learners share each seed's dataset (generated once, in the cell's cache) and the
base's tuning (memoised per dataset).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import fnmatch
import itertools
import json
import re
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from dadbench.paths import models_dir, tasks_dir
from dadbench.results.reporting.leaderboard import t_interval
from dadbench.results.running.runner import run_experiment
from dadbench.tasks.task import load_task

LEARNERS = ("single-step", "dad-paper", "dad")
#: the pump of the limit-cycle dynamics: (joint, hinge damping, k, F)
#: (measured: the spread of the final swing amplitude over trajectories falls from ~1.3
#: to ~0.3 rad/s within the 30 recorded steps for both)
PUMP = {"pendulum": ("hinge", 2.0, 10.0, 6.0), "cartpole": ("hinge", 0.05, 0.5, 0.15)}
#: per task: axis -> {level name: settings}; the first level of each axis is the base
AXES = {
    "pendulum": {
        "dynamics": {"damped": {}, "undamped": {"dynamics": "undamped"},
                     "limit-cycle": {"dynamics": "limit-cycle"}},
        "dt": {"0.1": {}, "0.2": {"dt": 0.2}},
        "start energy": {"qvel +-2": {}, "low (angle +-0.5, qvel +-0.5)":
                         {"qpos": [-0.5, 0.5], "qvel": [-0.5, 0.5]},
                         "high (qvel +-6)": {"qvel": [-6.0, 6.0]}},
        "noise": {"sensor 0.025": {}, "sensor 0.05": {"sensor": 0.05},
                  "process only 0.5": {"sensor": 0.0, "process": 0.5},
                  "both (0.025, 0.5)": {"process": 0.5}},
    },
    "cartpole": {
        "dynamics": {"damped": {}, "undamped": {"dynamics": "undamped"},
                     "limit-cycle": {"dynamics": "limit-cycle"}},
        "dt": {"0.2": {}, "0.1": {"dt": 0.1}},
        "start energy": {"hinge qvel +-12": {}, "slow (hinge +-2, slider +-1)":
                         {"qvel": [-2.0, 2.0], "qvel_slider": [-1.0, 1.0]}},
        "noise": {"sensor 0.1": {}, "sensor 0.2": {"sensor": 0.2},
                  "process only 0.3": {"sensor": 0.0, "process": 0.3},
                  "both (0.1, 0.3)": {"process": 0.3}},
    },
    "helicopter": {
        "noise": {"sensor 0.25, process 0.5": {}, "sensor 0.1": {"sensor": 0.1},
                  "process only 0.5": {"sensor": 0.0}, "sensor only 0.25": {"process": 0.0}},
    },
}


def cells(task: str, full: bool) -> list[tuple[str, dict]]:
    """(label, settings) of the cells of ``task``: one axis at a time, or the product."""
    axes = AXES[task]
    if full:
        out = []
        for combo in itertools.product(*[list(v.items()) for v in axes.values()]):
            label = "; ".join(f"{a}={n}" for a, (n, _) in zip(axes, combo, strict=True))
            out.append((label, {k: v for _, s in combo for k, v in s.items()}))
        return out
    out = [("base", {})]
    for axis, levels in axes.items():
        out += [(f"{axis}: {name}", s) for name, s in list(levels.items())[1:]]
    return out


def _xml(task: str, dynamics: str) -> str:
    xml = (models_dir() / f"{task}.xml").read_text()
    if dynamics == "undamped":
        return re.sub(r'damping="[^"]*"', 'damping="0"', xml)
    joint, damp, k, F = PUMP[task]
    xml = re.sub(rf'(<joint name="{joint}"[^>]*?)\s*damping="[^"]*"', r"\1", xml)
    xml = xml.replace(f'<joint name="{joint}"', f'<joint name="{joint}" damping="{damp}"')
    pump = (f'  <actuator>\n    <general name="pump" joint="{joint}" '
            f'biastype="affine" biasprm="0 0 {k}" forcelimited="true" forcerange="-{F} {F}"/>\n'
            f'  </actuator>\n</mujoco>')
    return xml.replace("</mujoco>", pump)


def write_task(task: str, label: str, s: dict, folder: Path, trajectories: int) -> Path:
    """The cell's TOML (and MJCF) in ``folder``; returns the TOML path."""
    text = (tasks_dir() / f"{task}.toml").read_text()
    slug = re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")
    text = re.sub(r'^id = ".*"$', f'id = "regime-{task}-{slug}-v0"', text, flags=re.M)
    if "dynamics" in s:
        (folder / f"{slug}.xml").write_text(_xml(task, s["dynamics"]))
        text = re.sub(r'^model = ".*"$', f'model = "{slug}.xml"', text, flags=re.M)
    subs = {"dt": ("dt", s.get("dt")), "trajectories": ("trajectories", trajectories),
            "sensor": ("sensor", s.get("sensor")), "process": ("process", s.get("process"))}
    for key, (_, v) in subs.items():
        if v is not None:
            text = re.sub(rf"^{key} = .*$", f"{key} = {v}", text, flags=re.M)
    joint = "hinge"
    if "qpos" in s:
        text = re.sub(rf"{joint} = \[-3\.14159265, 3\.14159265\]",
                      f"{joint} = {s['qpos']}", text)
    if "qvel" in s:
        text = re.sub(rf"(qvel = \{{.*?){joint} = \[[^\]]*\]", rf"\g<1>{joint} = {s['qvel']}",
                      text)
    if "qvel_slider" in s:
        text = re.sub(r"(qvel = \{.*?)slider = \[[^\]]*\]", rf"\g<1>slider = {s['qvel_slider']}",
                      text)
    path = folder / f"{slug}.toml"
    path.write_text(text)
    return path


def run_cell(path: Path, seeds: int, cache: Path) -> dict:
    """Every learner on every seed of the cell's task; errors, variants, CPU seconds."""
    task = load_task(path).validate()
    errs = {n: [] for n in LEARNERS}
    info = {"variant": [], "best_iteration": {n: [] for n in LEARNERS[1:]}}
    t0 = time.process_time()
    for seed in range(seeds):
        for n in LEARNERS:
            rec = run_experiment(task, n, seed=seed, out_dir=None, cache=cache)
            errs[n].append(rec["metrics"]["test"]["nrmse_pct"])
            if n != "single-step":
                info["best_iteration"][n].append(rec["learner"]["best_iteration"])
            if n == "dad":
                info["variant"].append(rec["learner"]["variant"])
    return {"errors": errs, **info, "cpu_seconds": time.process_time() - t0}


def cell_job(task: str, label: str, st: dict, trajectories: int, seeds: int) -> dict:
    """One cell in its own temporary folder (task files and dataset cache): a job of
    ``-j``, and the same call ``-j 1`` makes."""
    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(1):
        folder = Path(tmp)
        path = write_task(task, label, st, folder, trajectories)
        return {"task": task, "cell": label, "trajectories": trajectories, "seeds": seeds,
                **run_cell(path, seeds, folder / "cache")}


def _ci(vals) -> str:
    c = t_interval(vals)
    return f"{c['mean']:+.1f} [{c['lo']:+.1f}, {c['hi']:+.1f}]" if c["n"] > 1 else \
        f"{c['mean']:+.1f}"


def verdict(change) -> str:
    """``better`` / ``worse`` when the change's 95 % interval excludes 0, else
    ``inconclusive``; ``no change`` when every seed's change is 0 (validation kept the
    single-step iterate), and ``one seed`` with fewer than 2 seeds."""
    c = t_interval(change)
    if c["n"] < 2:
        return "one seed"
    if np.all(np.asarray(change, dtype=float) == 0):
        return "no change"
    return "better" if c["hi"] < 0 else "worse" if c["lo"] > 0 else "inconclusive"


def _half(change) -> float:
    c = t_interval(change)
    return (c["hi"] - c["lo"]) / 2 if c["n"] > 1 else float("nan")


def summary(results: list[dict], target: float = 10.0) -> list[str]:
    """The study's generated conclusions: per learner, the cells where DaD is better or
    worse than single-step (the interval excludes 0) and the inconclusive ones, and how
    many cells reach the target half-width."""
    out = ["## What the study can say", ""]
    for n in LEARNERS[1:]:
        groups = {"better": [], "worse": [], "inconclusive": [], "no change": [],
                  "one seed": []}
        halves = []
        for r in results:
            ss = np.array(r["errors"]["single-step"])
            ch = 100 * (np.array(r["errors"][n]) - ss) / ss
            groups[verdict(ch)].append(f"{r['task']} {r['cell']} ({_ci(ch)})")
            halves.append(_half(ch))
        ok = sum(h <= target for h in halves)
        line = (f"- **`{n}`** against single-step, {len(results)} cells: better in "
                f"{len(groups['better'])}, worse in {len(groups['worse'])}, inconclusive in "
                f"{len(groups['inconclusive'])} (the 95 % interval of the change includes 0), "
                f"unchanged in {len(groups['no change'])} (single-step's iterate kept on "
                "every seed); "
                f"{ok} of {len(results)} cells reach a half-width <= {target:g} points.")
        for g in ("worse", "inconclusive"):
            if groups[g]:
                line += f" {g.capitalize()}: " + "; ".join(groups[g]) + "."
        out.append(line)
    out += ["", "**Against the base regime.** Each cell's `dad` change minus its task's base "
            "cell's (points; mean [95 % Welch interval], the cells' seeds independent since "
            "their datasets differ) and Welch's t-test at 5 %: a regime differs from the "
            "base only where the interval excludes 0.", "",
            "| task | cell | dad change - base's | p | verdict |", "|---|---|---:|---:|---|"]
    rows = compare_to_base(results)
    out += [f"| {c['task']} | {c['cell']} | {c['diff']:+.1f} [{c['lo']:+.1f}, {c['hi']:+.1f}] "
            f"| {c['p']:.2g} | {c['verdict']} |" for c in rows]
    sep = [c for c in rows if c["verdict"] != "not separated"]
    out += ["", f"{len(sep)} of {len(rows)} regimes differ from their task's base regime "
            "in `dad`'s change" + (": " + "; ".join(
                f"{c['task']} {c['cell']} ({c['verdict']}, {c['diff']:+.1f} "
                f"[{c['lo']:+.1f}, {c['hi']:+.1f}])" for c in sep) if sep else "")
            + "; the others are not separated from it by this study."]
    return out


def compare_to_base(results: list[dict], learner: str = "dad") -> list[dict]:
    """Every non-base cell's change against its task's base cell's: Welch's t-test."""
    from scipy import stats

    def change(r):
        ss = np.array(r["errors"]["single-step"])
        return 100 * (np.array(r["errors"][learner]) - ss) / ss

    base = {r["task"]: change(r) for r in results if r["cell"] == "base"}
    out = []
    for r in results:
        if r["cell"] == "base" or r["task"] not in base:
            continue
        a, b = change(r), base[r["task"]]
        if len(a) < 2 or len(b) < 2:
            continue
        t = stats.ttest_ind(a, b, equal_var=False)
        ci = t.confidence_interval(0.95)
        d = float(a.mean() - b.mean())
        verdict = ("not separated" if t.pvalue >= 0.05 else
                   "DaD helps more" if d < 0 else "DaD helps less")
        out.append({"task": r["task"], "cell": r["cell"], "diff": d, "lo": float(ci.low),
                    "hi": float(ci.high), "p": float(t.pvalue), "verdict": verdict})
    return out


def render(results: list[dict], args, missing=()) -> str:
    lines = ["# Regime study: where DaD helps", "",
             "Generated by `nice python -m benchmarks.regimes -j 2 "
             f"--trajectories {args.trajectories} --seeds {args.seeds}"
             + (" --full" if args.full else "") + "` (do not edit by hand).", "",
             ("**Full factorial.**" if args.full else
              "**Partial factorial**: each axis is varied alone around the bundled `-v0` "
              "task (the first row of each task); `--full` runs the whole grid."),
             f"K = {args.trajectories} trajectories per cell (80/10/10 split), seeds "
             f"0..{args.seeds - 1}; test error of single-step (%), and the change of "
             "`dad-paper` / `dad` against single-step on the same seed (%, mean [95 % "
             "interval over seeds]; negative = DaD better), its half-width (points), and "
             "whether the interval excludes 0. `dad` variant: which of its family won, per "
             "seed.", "",
             "| task | cell | single-step % | dad-paper change % | dad change % | "
             "dad +- | dad | dad variant | CPU s |",
             "|---|---|---:|---:|---:|---:|---|---|---:|"]
    for r in results:
        e = r["errors"]
        ss = np.array(e["single-step"])
        ch = {n: 100 * (np.array(e[n]) - ss) / ss for n in LEARNERS[1:]}
        lines.append(f"| {r['task']} | {r['cell']} | {ss.mean():.2f} "
                     f"| {_ci(ch['dad-paper'])} | {_ci(ch['dad'])} "
                     f"| {_half(ch['dad']):.1f} | {verdict(ch['dad'])} "
                     f"| {', '.join(r['variant'])} | {r['cpu_seconds']:.0f} |")
    if missing:
        lines += ["", f"**Not run yet** ({len(missing)} cells; rerun the command to resume "
                  "from `results/regimes.jsonl`): " + "; ".join(missing) + "."]
    if results:
        lines += [""] + summary(results)
    lines += ["", "![DaD's change against single-step per cell](figures/regimes.png)"]
    return "\n".join(lines) + "\n"


def figure(results: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 0.32 * len(results) + 1.5))
    y = np.arange(len(results))[::-1]
    for k, (n, col) in enumerate((("dad-paper", "C1"), ("dad", "C0"))):
        m, lo, hi = [], [], []
        for r in results:
            ss = np.array(r["errors"]["single-step"])
            c = t_interval(100 * (np.array(r["errors"][n]) - ss) / ss)
            m.append(c["mean"])
            lo.append(c["mean"] - (c["lo"] if c["n"] > 1 else c["mean"]))
            hi.append((c["hi"] if c["n"] > 1 else c["mean"]) - c["mean"])
        ax.errorbar(m, y + (0.15 if k else -0.15), xerr=[lo, hi], fmt="o", color=col,
                    label=n, ms=4, capsize=2)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_yticks(y, [f"{r['task']}: {r['cell']}" for r in results], fontsize=7)
    ax.set_xlabel("change of test multi-step error against single-step, % (95 % interval)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trajectories", type=int, default=1000)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--full", action="store_true", help="the whole cross product")
    ap.add_argument("--only", nargs="+", default=list(AXES), choices=list(AXES))
    ap.add_argument("--cells", nargs="+", default=None, metavar="GLOB",
                    help="only the cells whose 'task: cell' name matches")
    ap.add_argument("-j", "--jobs", type=int, default=1, help="cells run at once")
    ap.add_argument("--report", action="store_true",
                    help="only rewrite the table and figure from <out>.jsonl; run nothing")
    ap.add_argument("--out", default="results/regimes.md")
    args = ap.parse_args(argv)
    if args.jobs < 1 or args.seeds < 1 or args.trajectories < 10:
        raise SystemExit("error: -j and --seeds must be >= 1 and --trajectories >= 10")
    out = Path(args.out)
    log = out.with_suffix(".jsonl")
    done = {}
    if log.exists():
        for line in log.read_text().splitlines():
            r = json.loads(line)
            done[(r["task"], r["cell"], r["trajectories"], r["seeds"])] = r
    todo = [(task, label, st) for task in args.only for label, st in cells(task, args.full)]
    # the base cells first, then one axis at a time across the tasks, so that an
    # interrupted run has published the most informative cells
    rank = {"base": 0, "dynamics": 1, "noise": 2, "start energy": 3, "dt": 4}
    todo.sort(key=lambda c: rank.get(c[1].split(":")[0], 5))
    if args.cells:
        todo = [c for c in todo
                if any(fnmatch.fnmatch(f"{c[0]}: {c[1]}", g) for g in args.cells)]
        if not todo:
            raise SystemExit(f"error: no cell matches --cells {' '.join(args.cells)}; "
                             "cells are named 'task: cell', e.g. 'pendulum: base'")
    fig = out.parent / "figures" / "regimes.png"
    fig.parent.mkdir(parents=True, exist_ok=True)

    def key(c):
        return (c[0], c[1], args.trajectories, args.seeds)

    def publish() -> None:
        # after every cell: the table says which cells have not run yet
        results = [done[key(c)] for c in todo if key(c) in done]
        missing = [f"{t}: {lb}" for t, lb, _ in todo if key((t, lb)) not in done]
        out.write_text(render(results, args, missing))
        figure(results, fig)

    def finished(r: dict) -> None:
        with log.open("a") as f:
            f.write(json.dumps(r) + "\n")
        done[key((r["task"], r["cell"]))] = r
        print(r["task"], r["cell"], f"{r['cpu_seconds']:.0f} CPU s", flush=True)
        publish()

    pending = [c for c in todo if key(c) not in done]
    if args.report:
        pending = []
    if args.jobs <= 1:
        for task, label, st in pending:
            finished(cell_job(task, label, st, args.trajectories, args.seeds))
    else:
        with cf.ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futs = [pool.submit(cell_job, t, lb, st, args.trajectories, args.seeds)
                    for t, lb, st in pending]
            for f in cf.as_completed(futs):
                finished(f.result())
    publish()


if __name__ == "__main__":
    main()
