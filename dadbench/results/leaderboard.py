"""The leaderboard: aggregate run records into ``results/leaderboard.{md,csv}``.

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
* the paper's Table 1 beside our single-step and DaD rows (base ``rff``).

The file is generated, never hand-edited; its header says how (command, versions,
machine, git commit).
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from dadbench.fileio import atomic_write_text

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
    from scipy import stats

    x = np.asarray([v for v in values if v is not None], dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return {"mean": math.nan, "lo": math.nan, "hi": math.nan, "half": math.nan, "n": 0}
    mean = float(x.mean())
    if n == 1:
        return {"mean": mean, "lo": math.nan, "hi": math.nan, "half": math.nan, "n": 1}
    half = float(stats.t.ppf(0.5 + confidence / 2.0, df=n - 1) * x.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "lo": mean - half, "hi": mean + half, "half": half, "n": n}


# --------------------------------------------------------------------------------------
# reading records
# --------------------------------------------------------------------------------------
def load_records(runs_dir: str | Path) -> list[dict]:
    """Every complete record in ``runs_dir`` (temporary and unreadable files skipped)."""
    runs_dir = Path(runs_dir)
    out = []
    for p in sorted(runs_dir.glob("*.json")):
        if p.name.startswith("."):
            continue
        try:
            rec = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            warnings.warn(f"skipping unreadable record {p} ({exc})", stacklevel=2)
            continue
        if not isinstance(rec, dict) or "config" not in rec or "metrics" not in rec:
            warnings.warn(f"skipping {p}: not a dadbench run record", stacklevel=2)
            continue
        rec.setdefault("path", str(p))
        out.append(rec)
    return out


def current_records(records: list[dict]) -> tuple[list[dict], int]:
    """Keep the records made with the task spec as it is now; count the others."""
    from dadbench.errors import DadbenchError
    from dadbench.tasks.task import get_task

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
    from dadbench.results.records import config_hash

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
        return float(ss["metrics"]["test"]["nrmse_pct"]), "single-step record"
    return float(record["metrics"]["baseline"]["test"]["nrmse_pct"]), "own baseline"


def task_name(task_id: str) -> str:
    return task_id.rsplit("-v", 1)[0]


def base_label(base: str) -> str:
    """Short display name: ``sklearn.ensemble:ExtraTreesRegressor`` -> ``ExtraTreesRegressor``."""
    return base.replace(":", ".").rsplit(".", 1)[-1]


# --------------------------------------------------------------------------------------
# aggregation
# --------------------------------------------------------------------------------------
def aggregate(records: list[dict], *, confidence: float = CONFIDENCE) -> list[dict]:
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
        test = [r["metrics"]["test"]["nrmse_pct"] for r in recs]
        pairs = [paired_baseline(r, ss_index) for r in recs]
        basel = [b for b, _ in pairs]
        rel = [100.0 * (e - b) / b if b > 0 else 0.0 for e, b in zip(test, basel, strict=True)]
        n_paired = sum(src == "single-step record" for _, src in pairs)
        div = [r["metrics"]["test"]["diverged_fraction"] for r in recs]
        fit = [r["timings"]["fit_seconds"] for r in recs]
        wall = [r["timings"]["wall_seconds"] for r in recs]
        chans: dict[str, list[float]] = defaultdict(list)
        for r in recs:
            for name, v in r["metrics"]["test"]["channel_nrmse"].items():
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
            "paper_nrmse_pct": paper,
            "dataset_hashes": [r["dataset"]["hash"] for r in recs],
            # records made before tasks could carry inputs have none of these keys
            "n_inputs": int(recs[0].get("task", {}).get("n_inputs", 0)),
            "inputs": list(recs[0].get("task", {}).get("inputs", [])),
            "source": recs[0].get("task", {}).get("source"),
            "policy": recs[0].get("task", {}).get("policy", "none"),
        })
    order = {"single-step": 0, "dad": 1}
    rows.sort(key=lambda r: (r["task"], r["base_full"] != "rff", order.get(r["learner"], 2),
                             r["learner"], r["base_full"], r["settings"]))
    return rows


# --------------------------------------------------------------------------------------
# rendering
# --------------------------------------------------------------------------------------
def _f(v, fmt=".2f", empty="—") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return empty
    return format(v, fmt)


def _pm(mean, half, fmt=".2f") -> str:
    if mean is None or not math.isfinite(mean):
        return "—"
    if half is None or not math.isfinite(half):
        return f"{format(mean, fmt)} (n=1)"
    return f"{format(mean, fmt)} ± {format(half, fmt.replace('+', ''))}"


def _learner_cell(r: dict) -> str:
    if not r["several_settings"]:
        return r["learner"]
    extra = {**r["learner_params"], **{f"base.{k}": v for k, v in r["base_params"].items()}}
    desc = ", ".join(f"{k}={v}" for k, v in extra.items())
    return f"{r['learner']} [{r['settings']}: k={r['trajectories']}{', ' + desc if desc else ''}]"


def provenance(command: str | None, records: list[dict], runs_dir: str | Path) -> dict:
    """Who made the leaderboard: command, versions, machine, commits."""
    from dadbench.results.records import git_commit, machine_info, now_iso, package_versions

    vers = package_versions()
    try:
        from importlib import metadata

        vers["matplotlib"] = metadata.version("matplotlib")
    except Exception:  # pragma: no cover
        pass
    m = machine_info()
    commits = sorted({str(r.get("git_commit")) for r in records})
    rec_machines = sorted({f"{r.get('machine', {}).get('platform')}, "
                           f"{r.get('machine', {}).get('cpus')} CPUs" for r in records})
    return {"command": command or "dadbench leaderboard", "generated": now_iso(),
            "git_commit": git_commit(), "versions": vers,
            "machine": f"{m.get('platform')}, {m.get('processor')}, {m.get('cpus')} CPUs, "
                       f"Python {platform.python_version()}",
            "records": len(records), "runs_dir": str(runs_dir),
            "record_commits": commits, "record_machines": rec_machines}


def render_markdown(rows: list[dict], prov: dict, *, figures: list[dict] | None = None,
                    dropped: int = 0, confidence: float = CONFIDENCE) -> str:
    """The leaderboard as Markdown (header, main table, paper comparison, channels)."""
    pc = int(round(100 * confidence))
    out = io.StringIO()
    w = out.write
    w("# dadbench leaderboard\n\n")
    w("<!-- generated by `dadbench leaderboard`; do not edit by hand -->\n\n")
    w(f"- command: `{prov['command']}`\n")
    w(f"- generated: {prov['generated']} at git commit `{prov['git_commit']}`\n")
    w(f"- records: {prov['records']} from `{prov['runs_dir']}` (made at commit(s) "
      f"{', '.join(f'`{c}`' for c in prov['record_commits']) or '—'}; on "
      f"{'; '.join(prov['record_machines']) or '—'})\n")
    if dropped:
        w(f"- ignored: {dropped} record(s) made with an older version of their task spec\n")
    w(f"- machine: {prov['machine']}\n")
    w("- versions: " + ", ".join(f"{k} {v}" for k, v in prov["versions"].items() if v) + "\n\n")
    w("Test error: the paper's normalized multi-step RMSE in % (per test trajectory, RMSE "
      "of the rollout from the true x_0 divided by the trajectory's signal power, averaged "
      "over trajectories), scored against the clean simulator states. "
      f"`± h`: half-width of the {pc} % Student-t interval over seeds "
      "(mean ± t_{0.975,n-1}·s/√n on the per-seed values; each seed is a new dataset and "
      "a new learner). *single-step %* and *vs single-step*: the `single-step` learner's "
      "test error on the same dataset (same task, seed, base regressor and parameters; "
      "dataset hashes checked), and the relative change against it computed per seed, then "
      "averaged (same interval); without such a record, the run's own single-step baseline "
      "(DaD's iterate 0). *diverged*: share of test rollouts that left the data "
      "bounds. *fit s*: mean fit time per seed. *paper*: Table 1 of Venkatraman et al. "
      "(2015), same task and learner, RFF base only.\n\n")
    if not rows:
        w("_No records yet: run `dadbench sweep`._\n")
        return out.getvalue()
    w("## Results\n\n")
    w("| task | learner | base | seeds | test error % | single-step % | vs single-step % "
      "| diverged % | fit s | paper % |\n")
    w("|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n")
    for r in rows:
        w(f"| {r['task']} | {_learner_cell(r)} | {r['base']} | {r['n_seeds']} "
          f"| {_pm(r['test_nrmse_pct'], r['test_ci_half'])} "
          f"| {_f(r['single_step_nrmse_pct'])} "
          f"| {_pm(r['rel_change_pct'], r['rel_ci_half'], '+.1f')} "
          f"| {_f(r['diverged_pct'], '.1f')} | {_f(r['fit_seconds'], '.1f')} "
          f"| {_f(r['paper_nrmse_pct'])} |\n")
    controlled = {r["task"]: r for r in rows if r["n_inputs"]}
    if controlled:
        w("\nControlled tasks (the learners fit x_{t+1} = f(x_t, u_t) and every rollout "
          "replays the recorded inputs): "
          + "; ".join(f"{t}: n_u = {r['n_inputs']} ({', '.join(r['inputs'])}), policy "
                      f"`{r['policy']}`, source `{r['source']}`"
                      for t, r in sorted(controlled.items())) + ".\n")
    # paper comparison
    by = {(r["task"], r["learner"]): r for r in rows
          if r["base_full"] == "rff" and not r["several_settings"]}
    tasks = sorted({r["task"] for r in rows if task_name(r["task"]) in PAPER_TABLE1})
    if tasks:
        w("\n## Beside the paper's Table 1 (base: RFF ridge)\n\n")
        w("| task | paper single-step % | ours single-step % | paper DaD % | ours DaD % "
          "| paper change % | ours change % |\n|---|---:|---:|---:|---:|---:|---:|\n")
        for t in tasks:
            p = PAPER_TABLE1[task_name(t)]
            ss, dd = by.get((t, "single-step")), by.get((t, "dad"))
            pch = 100.0 * (p["dad"] - p["single-step"]) / p["single-step"]
            w(f"| {t} | {_f(p['single-step'])} "
              f"| {_pm(ss['test_nrmse_pct'], ss['test_ci_half']) if ss else '—'} "
              f"| {_f(p['dad'])} | {_pm(dd['test_nrmse_pct'], dd['test_ci_half']) if dd else '—'} "
              f"| {pch:+.1f} "
              f"| {_pm(dd['rel_change_pct'], dd['rel_ci_half'], '+.1f') if dd else '—'} |\n")
        missing = sorted(set(PAPER_TABLE1) - {task_name(t) for t in tasks})
        if missing:
            w(f"\nNo records yet for the paper's {', '.join(missing)}.\n")
    if controlled:  # the tasks beyond the paper: single-step against DaD
        w("\n## Controlled tasks: single-step against DaD (base: RFF ridge)\n\n")
        w("| task | source | n_u | single-step % | DaD % | change % |\n"
          "|---|---|---:|---:|---:|---:|\n")
        for t, r in sorted(controlled.items()):
            ss, dd = by.get((t, "single-step")), by.get((t, "dad"))
            w(f"| {t} | `{r['source']}` | {r['n_inputs']} "
              f"| {_pm(ss['test_nrmse_pct'], ss['test_ci_half']) if ss else '—'} "
              f"| {_pm(dd['test_nrmse_pct'], dd['test_ci_half']) if dd else '—'} "
              f"| {_pm(dd['rel_change_pct'], dd['rel_ci_half'], '+.1f') if dd else '—'} |\n")
    # per-channel NRMSE, one table per task
    w("\n## Per-channel NRMSE (rollout RMSE / channel std, mean over seeds)\n")
    for t in sorted({r["task"] for r in rows}):
        trs = [r for r in rows if r["task"] == t]
        names = list(dict.fromkeys(n for r in trs for n in r["channel_nrmse"]))
        w(f"\n### {t}\n\n| learner | base | " + " | ".join(names) + " |\n")
        w("|---|---|" + "---:|" * len(names) + "\n")
        for r in trs:
            w(f"| {_learner_cell(r)} | {r['base']} | "
              + " | ".join(_f(r["channel_nrmse"].get(n), ".3f") for n in names) + " |\n")
    if figures:
        w("\n## Figures\n\n")
        for f in figures:
            w(f"- [{f['caption']}]({f['href']})\n")
        imgs = [f for f in figures if f.get("kind") == "dad_iterations"]
        for f in imgs:
            w(f"\n![{f['caption']}]({f['href']})\n")
    return out.getvalue()


CSV_COLUMNS = ["task", "learner", "base", "base_full", "settings", "trajectories", "n_seeds",
               "seeds", "test_nrmse_pct", "test_ci_lo", "test_ci_hi", "test_ci_half",
               "single_step_nrmse_pct", "baseline_from_single_step_records", "rel_change_pct",
               "rel_ci_lo", "rel_ci_hi",
               "rel_ci_half", "diverged_pct", "fit_seconds", "wall_seconds", "paper_nrmse_pct",
               "channel_nrmse", "learner_params", "base_params"]


def render_csv(rows: list[dict]) -> str:
    """One line per row; dicts and lists as JSON, missing numbers empty."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(CSV_COLUMNS)
    for r in rows:
        line = []
        for c in CSV_COLUMNS:
            v = r[c]
            if isinstance(v, dict | list):
                v = json.dumps(v, sort_keys=True)
            elif v is None or (isinstance(v, float) and not math.isfinite(v)):
                v = ""
            elif isinstance(v, float):
                v = f"{v:.6g}"
            line.append(v)
        wr.writerow(line)
    return buf.getvalue()


def write_leaderboard(runs_dir: str | Path = Path("results") / "runs",
                      out_dir: str | Path = Path("results"), *, command: str | None = None,
                      figures: bool = True, progress=None) -> dict[str, Any]:
    """Aggregate ``runs_dir`` into ``out_dir``/leaderboard.md, .csv and figures/.

    Returns
    -------
    dict with ``markdown``, ``csv`` (paths), ``figures`` (list), ``rows``, ``records``.
    """
    out_dir = Path(out_dir)
    records, dropped = current_records(load_records(runs_dir))
    rows = aggregate(records)
    figs: list[dict] = []
    if figures and records:
        from dadbench.results.figures import make_figures

        figs = make_figures(records, out_dir / "figures", progress=progress)
        for f in figs:
            f["href"] = str(Path(f["path"]).resolve().relative_to(out_dir.resolve()))
    prov = provenance(command, records, runs_dir)
    md = atomic_write_text(out_dir / "leaderboard.md",
                           render_markdown(rows, prov, figures=figs, dropped=dropped))
    cs = atomic_write_text(out_dir / "leaderboard.csv", render_csv(rows))
    return {"markdown": md, "csv": cs, "figures": figs, "rows": rows,
            "records": len(records), "dropped": dropped}
