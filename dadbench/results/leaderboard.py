"""The leaderboard's rows: run records aggregated over seeds.

:mod:`dadbench.results.report` renders the rows as ``results/leaderboard.{md,csv}``.
One row per task x learner x base (x settings, when records of one learner differ in
more than the seed):

* test normalized multi-step error, mean over seeds with a 95 % **Student-t interval on
  the per-seed values** (each seed is a fresh dataset and a fresh learner, so the seed
  values are the independent samples; :func:`t_interval`);
* the relative change against single-step *paired by seed on the same dataset*: the
  ``single-step`` learner's record of the same task, seed, base and base parameters
  (dataset hash checked), or, without one, the record's own single-step baseline (DaD's
  iterate 0); computed per seed, then averaged, with the same interval
  (:func:`paired_baseline`);
* per-channel NRMSE, the share of diverged test rollouts, fit time, number of seeds;
* for a video task, the pixel RMSE of the reconstructed test frames, the learner's and
  its own single-step baseline's (``video.pixel_rmse``, ``video.baseline_pixel_rmse``),
  mean over seeds (``None`` unless every seed's record has it);
* the paper's Table 1 beside our single-step and DaD rows (base ``rff``).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict

import numpy as np
from scipy import stats

from dadbench.errors import DadbenchError
from dadbench.results.records import (
    RunRecord,
    base_label,
    baseline_metrics,
    config_hash,
    task_info,
    test_metrics,
)
from dadbench.tasks.ids import task_name
from dadbench.tasks.task import get_task

#: Venkatraman et al. (2015), Table 1: normalized error in %, single-step -> DaD.
PAPER_TABLE1: dict[str, dict[str, float]] = {
    "pendulum": {"single-step": 6.00, "dad": 3.32},
    "cartpole": {"single-step": 19.7, "dad": 8.46},
    "helicopter": {"single-step": 44.2, "dad": 25.3},
}
CONFIDENCE = 0.95


def t_interval(values, confidence: float = CONFIDENCE) -> dict[str, float]:
    """Mean and two-sided Student-t confidence interval of ``values``.

    ``mean ± t_{(1+c)/2, n-1} · s / √n`` with ``s`` the sample standard deviation
    (``ddof=1``). With one value the interval is undefined (NaN bounds).

    Returns
    -------
    dict with ``mean``, ``lo``, ``hi``, ``half`` (half-width) and ``n``.
    """
    x = np.asarray([v for v in values if v is not None], dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return {"mean": math.nan, "lo": math.nan, "hi": math.nan, "half": math.nan, "n": 0}
    mean = float(x.mean())
    if n == 1:
        return {"mean": mean, "lo": math.nan, "hi": math.nan, "half": math.nan, "n": 1}
    half = float(stats.t.ppf(0.5 + confidence / 2.0, df=n - 1) * x.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "lo": mean - half, "hi": mean + half, "half": half, "n": n}


def current_records(records: list[RunRecord]) -> tuple[list[RunRecord], int]:
    """Keep the records made with the task spec as it is now; count the others."""
    hashes: dict[str, str | None] = {}
    keep, dropped = [], 0
    for r in records:
        tid = r["config"]["task_id"]
        if tid not in hashes:
            try:
                hashes[tid] = get_task(tid).spec_hash
            except DadbenchError:
                hashes[tid] = None
        if hashes[tid] is not None and hashes[tid] == r["config"].get("spec_hash"):
            keep.append(r)
        else:
            dropped += 1
    return keep, dropped


def settings_key(config: dict) -> str:
    """Hash of a config without its seed: records that differ only in the seed share it."""
    return config_hash({k: v for k, v in config.items() if k != "seed"})[:8]


def _pair_key(config: dict) -> str:
    """What a single-step record must share with a record to be its paired baseline."""
    keep = ("task_id", "spec_hash", "base", "base_params", "seed", "trajectories",
            "dataset_hash")
    return json.dumps({k: config.get(k) for k in keep}, sort_keys=True, default=str)


def paired_baseline(record: dict, ss_index: dict[str, dict]) -> tuple[float, str]:
    """The single-step test error to compare ``record`` with, and where it comes from.

    The ``single-step`` learner's record for the same task, base (and its parameters),
    seed and trajectory count, when one exists and its dataset hash matches: then every
    learner is measured against the same baseline. Otherwise the record's own baseline
    (DaD's iterate 0, or a separate single-step fit on the same dataset).
    """
    ss = ss_index.get(_pair_key(record["config"]))
    if ss is not None and ss.get("dataset", {}).get("hash") == record.get("dataset", {}).get(
            "hash"):
        return float(test_metrics(ss)["nrmse_pct"]), "single-step record"
    return float(baseline_metrics(record)["nrmse_pct"]), "own baseline"


# --------------------------------------------------------------------------------------
# aggregation
# --------------------------------------------------------------------------------------
def _video_mean(recs: list[dict], key: str) -> float | None:
    """Mean over seeds of a video record's ``video[key]`` (``None`` unless all have it)."""
    vals = [(r.get("video") or {}).get(key) for r in recs]
    return None if not vals or None in vals else float(np.mean(vals))


def aggregate(records: list[RunRecord], *, confidence: float = CONFIDENCE) -> list[dict]:
    """Group records by task x learner x base x settings and summarize over seeds.

    Returns one dict per row (see the module docstring), sorted by task, then learner
    with single-step first, then base. When a seed has several records (it cannot after
    a sweep: one file per cell) the newest is used.
    """
    groups: dict[tuple, dict[int, dict]] = defaultdict(dict)
    for r in records:
        c = r["config"]
        key = (c["task_id"], c["learner"], c["base"], settings_key(c))
        old = groups[key].get(int(c["seed"]))
        if old is None or str(r.get("created", "")) >= str(old.get("created", "")):
            groups[key][int(c["seed"])] = r
    variants = defaultdict(set)
    for t, lrn, b, s in groups:
        variants[(t, lrn, b)].add(s)
    ss_index = {_pair_key(r["config"]): r for r in records
                if r["config"]["learner"] == "single-step"}
    rows = []
    for (tid, learner, base, skey), by_seed in groups.items():
        seeds = sorted(by_seed)
        recs = [by_seed[s] for s in seeds]
        cfg = recs[0]["config"]
        test = [test_metrics(r)["nrmse_pct"] for r in recs]
        pairs = [paired_baseline(r, ss_index) for r in recs]
        basel = [b for b, _ in pairs]
        rel = [100.0 * (e - b) / b if b > 0 else 0.0 for e, b in zip(test, basel, strict=True)]
        n_paired = sum(src == "single-step record" for _, src in pairs)
        div = [test_metrics(r)["diverged_fraction"] for r in recs]
        fit = [r["timings"]["fit_seconds"] for r in recs]
        wall = [r["timings"]["wall_seconds"] for r in recs]
        chans: dict[str, list[float]] = defaultdict(list)
        for r in recs:
            for name, v in test_metrics(r)["channel_nrmse"].items():
                chans[name].append(v)
        e, g = t_interval(test, confidence), t_interval(rel, confidence)
        paper = PAPER_TABLE1.get(task_name(tid), {}).get(learner) if base == "rff" else None
        rows.append({
            "task": tid, "learner": learner, "base": base_label(base), "base_full": base,
            "settings": skey, "several_settings": len(variants[(tid, learner, base)]) > 1,
            "trajectories": cfg["trajectories"],
            "learner_params": cfg.get("learner_params", {}),
            "base_params": cfg.get("base_params", {}),
            "n_seeds": len(seeds), "seeds": seeds,
            "test_nrmse_pct": e["mean"], "test_ci_lo": e["lo"], "test_ci_hi": e["hi"],
            "test_ci_half": e["half"],
            "single_step_nrmse_pct": float(np.mean(basel)),
            "baseline_from_single_step_records": n_paired,
            "rel_change_pct": g["mean"], "rel_ci_lo": g["lo"], "rel_ci_hi": g["hi"],
            "rel_ci_half": g["half"],
            "diverged_pct": 100.0 * float(np.mean(div)),
            "fit_seconds": float(np.mean(fit)), "wall_seconds": float(np.mean(wall)),
            "channel_nrmse": {k: float(np.mean(v)) for k, v in chans.items()},
            "pixel_rmse": _video_mean(recs, "pixel_rmse"),
            "baseline_pixel_rmse": _video_mean(recs, "baseline_pixel_rmse"),
            "paper_nrmse_pct": paper,
            "dataset_hashes": [r["dataset"]["hash"] for r in recs],
            # records made before tasks could carry inputs have none of these keys
            "n_inputs": int(task_info(recs[0]).get("n_inputs", 0)),
            "inputs": list(task_info(recs[0]).get("inputs", [])),
            "source": task_info(recs[0]).get("source"),
            "policy": task_info(recs[0]).get("policy", "none"),
        })
    order = {"single-step": 0, "dad": 1}
    rows.sort(key=lambda r: (r["task"], r["base_full"] != "rff", order.get(r["learner"], 2),
                             r["learner"], r["base_full"], r["settings"]))
    return rows
