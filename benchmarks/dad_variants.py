"""DaD variants measured, not assumed: the table behind DaD's defaults.

Runs every variant below over several seeds on each task, through the project's own
:func:`dadbench.results.running.runner.run_experiment` (the same code as ``dadbench run``), scores the
test trajectories against the clean states, and writes ``results/dad_variants.md``.
Each finished run is appended to a JSONL file first, so an interrupted sweep resumes
where it stopped and sweeps on several processes can be merged.

    OMP_NUM_THREADS=1 python benchmarks/dad_variants.py --tasks pendulum cartpole \\
        --seeds 0 1 2 3 4 --trajectories 300 --iterations 10 --jobs 2

Variants (all over RFF ridge, sigma/lambda tuned by one-step CV unless said otherwise):
``single-step`` tuned both ways (the two baselines), the naive Algorithm 1 (``x_0`` only,
whole horizon) with and without truncation, restarts from every step with horizon
1/3/5/10, stride 2, truncation, residual targets, and the lagged-error and BPTT learners.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

# every DaD row spells out all its options, so the table stays true when defaults change
_D = {"starts": "every", "stride": 1, "horizon": 5, "truncate": None, "target": "next",
      "tune": "one-step-cv", "variants": None, "patience": None}


def _dad(**kw):
    return {**_D, **kw}


# (label, learner, learner params, what it tests)
VARIANTS = [
    ("SS one-step-cv", "single-step", {"tune": "one-step-cv"}, "baseline, paper's tuning"),
    ("SS multi-step-val", "single-step", {"tune": "multi-step-val"}, "baseline, strong tuning"),
    ("SS delta", "single-step", {"target": "delta"}, "residual targets, no DaD"),
    ("DaD first, H=T (naive Alg. 1)", "dad", _dad(starts="first", horizon=None),
     "Algorithm 1 as written"),
    ("DaD first, H=T, trunc 3", "dad", _dad(starts="first", horizon=None, truncate=3.0),
     "truncation"),
    ("DaD every, H=3", "dad", _dad(horizon=3), "restart, horizon"),
    ("DaD every, H=3, trunc 3", "dad", _dad(horizon=3, truncate=3.0), "truncation"),
    ("DaD every, H=5", "dad", _dad(horizon=5), "restart, horizon"),
    ("DaD every, H=10", "dad", _dad(horizon=10), "restart, horizon"),
    ("DaD every, H=5, stride 2", "dad", _dad(stride=2), "fewer starts"),
    ("DaD every, H=5, trunc 3", "dad", _dad(truncate=3.0), "truncation"),
    ("DaD every, H=5, delta", "dad", _dad(target="delta"), "residual targets"),
    ("DaD every, H=5, tune ms", "dad", _dad(tune="multi-step-val"), "DaD on the strong start"),
    ("lagged-error (H=5, delta)", "lagged-error", {"horizon": 5, "target": "delta"},
     "Abbeel et al."),
    ("BPTT (H=5)", "bptt", {"horizon": 5}, "gradient through the rollout"),
]


def _one(job):
    task, seed, K, label, learner, params, iterations, cache = job
    from threadpoolctl import threadpool_limits

    from dadbench.data import load_or_generate
    from dadbench.results.records import baseline_metrics, test_metrics, val_metrics
    from dadbench.results.running.runner import run_experiment
    from dadbench.tasks import get_task

    with threadpool_limits(1):
        t = get_task(task)
        ds, _ = load_or_generate(t, seed=seed, trajectories=K, cache=cache)
        lp = dict(params)
        if learner in ("dad", "lagged-error") and iterations is not None:
            lp["iterations"] = iterations
        t0 = time.perf_counter()
        rec = run_experiment(t, learner, seed=seed, trajectories=K, learner_params=lp,
                             out_dir=None, dataset=ds)
        wall = time.perf_counter() - t0
    hist = rec["history"]
    return {
        "task": t.id, "seed": seed, "trajectories": K, "label": label, "learner": learner,
        "params": lp, "test_pct": test_metrics(rec)["nrmse_pct"],
        "baseline_test_pct": baseline_metrics(rec)["nrmse_pct"],
        "val_pct": val_metrics(rec)["nrmse_pct"],
        "diverged": test_metrics(rec)["diverged_fraction"],
        "best_iteration": rec["learner"]["best_iteration"],
        "n_iterations": len(hist) - 1 if hist else 0,
        "fit_seconds": rec["timings"]["fit_seconds"], "wall_seconds": wall,
        "tuned": (rec["learner"]["tuning"] or {}).get("best"),
        "dataset_hash": rec["dataset"]["hash"], "versions": rec["versions"],
        "git_commit": rec["git_commit"],
    }


def _key(r):
    return (r["task"], r["seed"], r["trajectories"], r["label"])


def load_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def write_table(rows: list[dict], out: Path, command: str, threads: int) -> None:
    tasks = sorted({r["task"] for r in rows})
    labels = [v[0] for v in VARIANTS if any(r["label"] == v[0] for r in rows)]
    what = {v[0]: v[3] for v in VARIANTS}
    Ks = sorted({r["trajectories"] for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    v = rows[0]["versions"] if rows else {}
    lines = [
        "# DaD variants, measured",
        "",
        f"Test normalized multi-step RMSE (%), mean ± std over seeds {seeds}, scored against "
        "the clean simulator states, rollouts from the true x_0 (the paper's metric). "
        f"**Reduced data: {', '.join(map(str, Ks))} trajectories per task** (80/10/10 split; "
        "the tasks' default is 1000), to fit a shared 2-core machine. "
        "RFF ridge base (m = 500), sigma/lambda tuned by one-step CV unless the row says "
        "'tune ms' (multi-step validation error). DaD's iterations are capped as in "
        "the command; 'best it' is the validation-selected iteration (mean / max), and "
        "'fit s' the mean fit time of the learner alone, "
        f"{threads} BLAS thread per run, several runs in parallel on a loaded machine. "
        "'vs SS' is the mean of the per-seed relative change against the one-step-cv "
        "single-step baseline on the same data. 'val err' is scored against the noisy "
        "observations the learner sees (what DaD selects on), hence above the test error. "
        "'n' is the number of seeds in the row.",
        "",
        "Command(s): " + "; ".join(f"`{c}`" for c in sorted({r.get("command", command)
                                                              for r in rows})),
        "",
        f"Versions: dadbench {v.get('dadbench')}, numpy {v.get('numpy')}, scikit-learn "
        f"{v.get('scikit-learn', v.get('sklearn'))}, mujoco {v.get('mujoco')}; "
        + (f"git: first run at {rows[0]['git_commit']}, last at {rows[-1]['git_commit']} "
         "(HEAD of the shared checkout when each record was written; each sweep process "
         "loads the code once, at its start)" if rows else "git: -")
        + f"; python {platform.python_version()}.",
        "",
    ]
    for task in tasks:
        tr = [r for r in rows if r["task"] == task]
        base = {r["seed"]: r["test_pct"] for r in tr if r["label"] == "SS one-step-cv"}
        lines += [f"## {task}", "",
                  "| variant | test err % | vs SS | val err % | best it (mean/max) | "
                  "diverged | fit s | n | tests |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for lab in labels:
            rr = [r for r in tr if r["label"] == lab]
            if not rr:
                continue
            te = np.array([r["test_pct"] for r in rr])
            va = np.array([r["val_pct"] for r in rr])
            rel = [100 * (r["test_pct"] - base[r["seed"]]) / base[r["seed"]] for r in rr
                   if r["seed"] in base]
            bi = [r["best_iteration"] for r in rr if r["best_iteration"] is not None]
            its = (f"{np.mean(bi):.1f} / {max(bi)} of {max(r['n_iterations'] for r in rr)}"
                   if bi else "-")
            lines.append(
                f"| {lab} | {te.mean():.2f} ± {te.std(ddof=1) if len(te) > 1 else 0:.2f} | "
                f"{np.mean(rel):+.0f} % | {va.mean():.2f} | {its} | "
                f"{np.mean([r['diverged'] for r in rr]):.2f} | "
                f"{np.mean([r['fit_seconds'] for r in rr]):.1f} | {len(rr)} | {what[lab]} |")
        lines.append("")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=["pendulum", "cartpole"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    ap.add_argument("--trajectories", type=int, default=300)
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--only", nargs="*", help="variant labels (substring match)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--raw", default="results/dad_variants.jsonl")
    ap.add_argument("--out", default="results/dad_variants.md")
    ap.add_argument("--table-only", action="store_true", help="rewrite the table from --raw")
    ap.add_argument("--cache-dir", default=None)
    a = ap.parse_args(argv)
    raw, out = Path(a.raw), Path(a.out)
    command = "python benchmarks/dad_variants.py " + " ".join(sys.argv[1:] if argv is None
                                                               else argv)
    if not a.table_only:
        done = {_key(r) for r in load_rows(raw)}
        variants = [v for v in VARIANTS if not a.only or any(o in v[0] for o in a.only)]
        jobs = []
        from dadbench.tasks import get_task

        for seed in a.seeds:  # seed-major: an interrupted sweep has every task and variant
            for task in a.tasks:
                tid = get_task(task).id
                for label, learner, params, _ in variants:
                    if (tid, seed, a.trajectories, label) not in done:
                        jobs.append((task, seed, a.trajectories, label, learner, params,
                                     a.iterations, a.cache_dir))
        # warm the dataset cache once per (task, seed) before fanning out
        from dadbench.data import load_or_generate
        from dadbench.results.running.runner import run_experiment  # noqa: F401  (imported before forking)
        from dadbench.tasks import get_task

        for task, seed in {(j[0], j[1]) for j in jobs}:
            load_or_generate(get_task(task), seed=seed, trajectories=a.trajectories,
                             cache=a.cache_dir)
        raw.parent.mkdir(parents=True, exist_ok=True)
        with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as ex:
            futs = [ex.submit(_one, j) for j in jobs]
            for fut in as_completed(futs):
                r = fut.result()
                r["command"] = command
                with raw.open("a") as fh:
                    fh.write(json.dumps(r) + "\n")
                print(f"{r['task']:<14} seed {r['seed']} {r['label']:<32} test "
                      f"{r['test_pct']:7.2f} %  fit {r['fit_seconds']:6.1f} s", flush=True)
    write_table(load_rows(raw), out, command, threads=1)


if __name__ == "__main__":
    main()
