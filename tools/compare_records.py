"""Behaviour check: re-run benchmark cells and compare their metrics bit for bit.

Two modes:

``records``  (the committed leaderboard)
    For every (task, learner, base) in ``results/runs`` re-run the committed cell with the
    lowest wall time (same seed, trajectory count, iterations and parameters) and compare
    its ``metrics`` and its per-iteration history (timings aside) with the record, bit for
    bit::

        python tools/compare_records.py records [--jobs 2] [--runs results/runs]

    ``--seed N`` takes each cell's seed-N record instead (the cells then share a dataset),
    ``--shared`` runs them as a sweep does, sharing the RFF tuning and single-step fit
    through an on-disk memo (:mod:`dadbench.model.tuning_cache`; a fresh temporary folder),
    and ``--only a,b`` keeps the cells whose label contains any of the substrings::

        python tools/compare_records.py records --seed 0 --shared --jobs 2 \
            --only pendulum-v0/single-step/rff,pendulum-v0/dad-paper

``golden``  (small, fast cells for refactoring)
    Run tiny cells (-k 30, 2 iterations) of every default task x learner and write their
    metrics to a JSON file, or compare with one written earlier::

        python tools/compare_records.py golden --write before.json
        python tools/compare_records.py golden --check before.json

Exit code 0 when everything compared is identical, 1 otherwise.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import sys
import tempfile
from pathlib import Path

_SKIP_KEYS = {"fit_seconds", "seconds", "wall_seconds"}


def _strip(obj):
    """Drop timing keys (they differ run to run) from nested dicts/lists."""
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in _SKIP_KEYS}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _run(task, learner, kwargs, cache, shared=None):
    from threadpoolctl import threadpool_limits

    from dadbench.model.tuning_cache import sharing
    from dadbench.results.running.runner import run_experiment

    with threadpool_limits(limits=1), sharing(shared):
        rec = run_experiment(task, learner, out_dir=None, cache=cache, **kwargs)
    return json.loads(json.dumps(_strip({"metrics": rec["metrics"],
                                         "history": rec["history"],
                                         "dataset_hash": rec["dataset"]["hash"]}),
                                 default=repr))


def _max_rel(a, b, path="") -> tuple[float, str]:
    """The largest relative difference |a - b| / max(|a|, |b|) between the numbers of two
    results of the same shape, and where it is (0.0, "" when all equal).
    """
    if isinstance(a, dict) and isinstance(b, dict):
        return max((_max_rel(a[k], b[k], f"{path}.{k}") for k in a.keys() & b.keys()),
                   default=(0.0, ""))
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return max((_max_rel(x, y, f"{path}[{i}]")
                    for i, (x, y) in enumerate(zip(a, b, strict=True))), default=(0.0, ""))
    if (isinstance(a, int | float) and isinstance(b, int | float) and a != b
            and not isinstance(a, bool)):
        return abs(a - b) / max(abs(a), abs(b)), path
    return 0.0, ""


def _diff(a, b, path="") -> list[str]:
    if type(a) is not type(b):
        return [f"{path}: {a!r} != {b!r}"]
    if isinstance(a, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{path}.{k}: only in {'new' if k in b else 'old'}")
            else:
                out += _diff(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _diff(x, y, f"{path}[{i}]")]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


GOLDEN_TASKS = ("pendulum-v0", "cartpole-v0", "helicopter-v0", "dmc-cartpole-v0",
                "gym-inverted-double-pendulum-v0")
GOLDEN_LEARNERS = (("single-step", "rff", {}), ("single-step-ms", "rff", {}),
                   ("dad", "rff", {}), ("dad-paper", "rff", {}),
                   ("lagged-error", "rff", {}), ("bptt", "rff", {"max_iter": 3}),
                   ("single-step", "sklearn.ensemble:ExtraTreesRegressor", {}),
                   ("dad", "sklearn.ensemble:ExtraTreesRegressor", {"max_aggregate": 2000}),
                   ("single-step", "ensemble", {}), ("dad", "ensemble", {}))
TREE_PARAMS = {"n_estimators": 5, "min_samples_leaf": 3, "n_jobs": 1}


def golden_cells():
    for task in GOLDEN_TASKS:
        for learner, base, lp in GOLDEN_LEARNERS:
            kw = {"seed": 1, "trajectories": 30, "base": base, "learner_params": dict(lp),
                  "base_params": dict(TREE_PARAMS) if base.startswith("sklearn.") else {}}
            if learner in ("dad", "dad-paper", "lagged-error"):
                kw["iterations"] = 2
            yield f"{task}/{learner}/{base}", task, learner, kw


def record_cells(runs: Path, seed: int | None = None):
    best = {}
    for p in sorted(runs.glob("*.json")):
        rec = json.loads(p.read_text())
        c = rec["config"]
        if seed is not None and c["seed"] != seed:
            continue
        key = (c["task_id"], c["learner"], c["base"])
        if key not in best or rec["timings"]["wall_seconds"] < best[key][0]["timings"][
                "wall_seconds"]:
            best[key] = (rec, p)
    for (task, learner, base), (rec, p) in sorted(best.items()):
        c = rec["config"]
        kw = {"seed": c["seed"], "trajectories": c["trajectories"], "base": base,
              "base_params": c["base_params"], "learner_params": c["learner_params"]}
        expect = json.loads(json.dumps(_strip({"metrics": rec["metrics"],
                                               "history": rec["history"],
                                               "dataset_hash": rec["dataset"]["hash"]})))
        yield f"{task}/{learner}/{base}/seed{c['seed']} ({p.name})", task, learner, kw, expect


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=["records", "golden"])
    ap.add_argument("--runs", default="results/runs")
    ap.add_argument("--write", help="golden: write the metrics to this JSON file")
    ap.add_argument("--check", help="golden: compare with this JSON file")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--only", default=None, help="comma-separated substrings: keep the "
                    "cells whose label contains one")
    ap.add_argument("--seed", type=int, default=None, help="records: the seed-N record of "
                    "each cell (default: the fastest one)")
    ap.add_argument("--shared", action="store_true", help="share tunings and single-step "
                    "fits across cells through an on-disk memo, as a sweep does")
    ap.add_argument("--cache", default=None, help="dataset cache (default: a temp folder "
                    "for golden, the user cache for records)")
    args = ap.parse_args(argv)
    if args.mode == "golden":
        cells = [(lbl, t, lr, kw, None) for lbl, t, lr, kw in golden_cells()]
        cache = args.cache or tempfile.mkdtemp(prefix="dadbench-golden-")
        expected = json.loads(Path(args.check).read_text()) if args.check else {}
    else:
        cells = list(record_cells(Path(args.runs), args.seed))
        cache = args.cache
        expected = {lbl: exp for lbl, _, _, _, exp in cells}
    if args.only:
        keep = [s for s in args.only.split(",") if s]
        cells = [c for c in cells if any(s in c[0] for s in keep)]
    shared = tempfile.mkdtemp(prefix="dadbench-shared-") if args.shared else None
    got, bad = {}, 0
    with cf.ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futs = {pool.submit(_run, t, lr, kw, cache, shared): lbl for lbl, t, lr, kw, _ in cells}
        for fut in cf.as_completed(futs):
            lbl = futs[fut]
            got[lbl] = fut.result()
            if lbl in expected:
                d = _diff(expected[lbl], got[lbl])
                bad += bool(d)
                rel, where = _max_rel(expected[lbl]["metrics"], got[lbl]["metrics"])
                t_old, t_new = (r["metrics"]["test"]["nrmse_pct"]
                                for r in (expected[lbl], got[lbl]))
                print(f"{'same' if not d else 'DIFF'}  {lbl}"
                      + ("" if not d else f"  ({len(d)} values; first: {d[0]}; metrics: "
                         f"max relative change {rel:.2g} at {where or '-'}; test NRMSE "
                         f"{t_old!r} -> {t_new!r} %)"), flush=True)
            else:
                print(f"ran   {lbl}", flush=True)
    if args.write:
        Path(args.write).write_text(json.dumps(dict(sorted(got.items())), indent=1))
    n = sum(lbl in expected for lbl in got)
    if n:
        print(f"{n - bad} of {n} cells identical bit for bit")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
