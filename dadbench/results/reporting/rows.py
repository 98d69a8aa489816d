"""The leaderboard's rows: one typed :class:`Row` per task x learner x base x settings.

Computed once from the run records (:func:`build_rows`) and shared by the Markdown, the
CSV (:mod:`dadbench.results.reporting.report`) and the page
(:mod:`dadbench.results.reporting.html`). A row holds

* the per-seed test errors (normalized multi-step RMSE in %), keyed by seed, with their
  mean and 95 % Student-t interval (:func:`~dadbench.results.reporting.stats.t_interval`);
* the per-seed change against single-step *paired on the same dataset* (the
  ``single-step`` learner's record of the same task, seed, base and base parameters,
  dataset hash checked; without one, the record's own single-step baseline, DaD's
  iterate 0), with its interval;
* on a task with a shifted test split, the per-seed shifted-split errors;
* its readable configuration (:func:`config_label`): the parameters in which it
  differs from its learner's default grid (``dad (mlp, max_aggregate=50000,
  update=refit)``), never a hash;
* its rank on the task (:mod:`dadbench.results.reporting.ranking`) and the paper's number.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np

from dadbench.errors import DadbenchError
from dadbench.learners import get_learner_class
from dadbench.results.grids import default_grids
from dadbench.results.records import (
    RunRecord,
    base_label,
    baseline_metrics,
    config_hash,
    shift_metrics,
    task_info,
    test_metrics,
)
from dadbench.results.reporting.paper import paper_number
from dadbench.results.reporting.stats import CONFIDENCE, t_interval
from dadbench.tasks.task import get_task

__all__ = ["DOMAINS", "Row", "build_rows", "config_label", "pair_key", "paired_baseline",
           "settings_key"]

#: The overview's domains, in order: key -> heading.
DOMAINS: dict[str, str] = {
    "dynamics": "Paper dynamics (autonomous)",
    "controlled": "Controlled (inputs replayed)",
    "video": "Video textures (PCA coefficients)",
    "shifted": "Distribution shift (error on the shifted test split)",
}
_ORDER = {"single-step": 0, "dad": 1}


@dataclass(frozen=True)
class Row:
    """One leaderboard row (see the module docstring).

    Per-seed values are dicts keyed by seed; ``records`` maps each seed to its record file.
    """

    task: str
    domain: str
    learner: str
    base: str  # short label (``ExtraTreesRegressor``)
    base_full: str  # as configured (``sklearn.ensemble:ExtraTreesRegressor``)
    config: str  # readable differences from the default grid ("" at the default)
    settings: str  # the settings hash (CSV only, to find the records; never a name)
    several_settings: bool
    trajectories: int
    learner_params: dict
    base_params: dict
    values: dict[int, float]
    mean: float
    half: float
    lo: float
    hi: float
    baseline: dict[int, float]
    n_paired_baseline: int
    change: dict[int, float]
    change_mean: float
    change_half: float
    change_lo: float
    change_hi: float
    diverged_pct: float
    fit_seconds: float
    wall_seconds: float
    channel_nrmse: dict[str, float]
    dataset_hashes: dict[int, str]
    records: dict[int, str]
    paper: float | None = None
    pixel_rmse: float | None = None
    baseline_pixel_rmse: float | None = None
    shift: dict[int, float] = field(default_factory=dict)
    shift_mean: float = math.nan
    shift_half: float = math.nan
    n_inputs: int = 0
    inputs: tuple[str, ...] = ()
    source: str | None = None
    policy: str = "none"
    repeats: str | None = None  # the task whose row this one repeats (same numbers)
    rank: int | None = None  # tie-aware: 1 for the best and every entry tied with it
    best: bool = False
    tie_with_best: bool = False
    p_vs_best: float | None = None

    @property
    def seeds(self) -> list[int]:
        """The seeds with a test error, in order."""
        return sorted(self.values)

    @property
    def n_seeds(self) -> int:
        """How many seeds the row has."""
        return len(self.values)

    @property
    def name(self) -> str:
        """``learner (base, differences)``: ``dad (mlp, max_aggregate=50000)``."""
        return f"{self.learner} ({', '.join([self.base] + ([self.config] if self.config else []))})"

    @property
    def entry(self) -> tuple[str, str, str]:
        """What identifies the row across tasks: learner, base, readable configuration."""
        return (self.learner, self.base_full, self.config)

    @property
    def single_step(self) -> float:
        """The mean over seeds of the paired single-step baseline's test error."""
        return float(np.mean(list(self.baseline.values())))

    @property
    def score(self) -> dict[int, float]:
        """The per-seed errors the task is ranked on.

        The shifted split's on a shifted task, else the test errors.
        """
        return self.shift if self.domain == "shifted" else self.values

    @property
    def score_mean(self) -> float:
        """The mean of :attr:`score`."""
        return self.shift_mean if self.domain == "shifted" else self.mean

    @property
    def score_half(self) -> float:
        """The interval half-width of :attr:`score`."""
        return self.shift_half if self.domain == "shifted" else self.half

    def as_dict(self) -> dict:
        """The row under the keys of the CSV (and of the earlier dict rows).

        Returns
        -------
        dict
        """
        return {
            "task": self.task, "domain": self.domain, "learner": self.learner,
            "base": self.base, "base_full": self.base_full, "config": self.config,
            "name": self.name, "settings": self.settings,
            "several_settings": self.several_settings, "trajectories": self.trajectories,
            "learner_params": self.learner_params, "base_params": self.base_params,
            "n_seeds": self.n_seeds, "seeds": self.seeds,
            "test_values": {str(k): v for k, v in sorted(self.values.items())},
            "test_nrmse_pct": self.mean, "test_ci_lo": self.lo, "test_ci_hi": self.hi,
            "test_ci_half": self.half, "single_step_nrmse_pct": self.single_step,
            "baseline_from_single_step_records": self.n_paired_baseline,
            "rel_change_pct": self.change_mean, "rel_ci_lo": self.change_lo,
            "rel_ci_hi": self.change_hi, "rel_ci_half": self.change_half,
            "shift_nrmse_pct": self.shift_mean if self.shift else None,
            "shift_ci_half": self.shift_half if self.shift else None,
            "rank": self.rank, "tie_with_best": self.tie_with_best,
            "p_vs_best": self.p_vs_best, "repeats": self.repeats,
            "diverged_pct": self.diverged_pct, "fit_seconds": self.fit_seconds,
            "wall_seconds": self.wall_seconds, "channel_nrmse": self.channel_nrmse,
            "pixel_rmse": self.pixel_rmse, "baseline_pixel_rmse": self.baseline_pixel_rmse,
            "paper_nrmse_pct": self.paper,
            "dataset_hashes": [self.dataset_hashes[s] for s in self.seeds],
            "records": [self.records[s] for s in self.seeds if s in self.records],
            "n_inputs": self.n_inputs, "inputs": list(self.inputs), "source": self.source,
            "policy": self.policy,
        }


# --------------------------------------------------------------------------------------
# pairing with single-step
# --------------------------------------------------------------------------------------
def settings_key(config: dict) -> str:
    """Hash of a config without its seed: records that differ only in the seed share it.

    Parameters
    ----------
    config : dict
        A record's configuration.

    Returns
    -------
    str
    """
    return config_hash({k: v for k, v in config.items() if k != "seed"})[:8]


def pair_key(config: dict) -> str:
    """What a single-step record must share with a record to be its paired baseline.

    Parameters
    ----------
    config : dict
        A record's configuration.

    Returns
    -------
    str
    """
    keep = ("task_id", "spec_hash", "base", "base_params", "seed", "trajectories",
            "dataset_hash")
    return json.dumps({k: config.get(k) for k in keep}, sort_keys=True, default=str)


def paired_baseline(record: dict, ss_index: dict[str, dict]) -> tuple[float, str]:
    """The single-step test error to compare ``record`` with, and where it comes from.

    The ``single-step`` learner's record for the same task, base (and its parameters),
    seed and trajectory count, when one exists and its dataset hash matches: then every
    learner is measured against the same baseline. Otherwise the record's own baseline
    (DaD's iterate 0, or a separate single-step fit on the same dataset).

    Parameters
    ----------
    record : dict
        A run record.
    ss_index : dict
        The single-step records by :func:`pair_key`.

    Returns
    -------
    tuple
        ``(error in %, source)``.
    """
    ss = ss_index.get(pair_key(record["config"]))
    if ss is not None and ss.get("dataset", {}).get("hash") == record.get("dataset", {}).get(
            "hash"):
        return float(test_metrics(ss)["nrmse_pct"]), "single-step record"
    return float(baseline_metrics(record)["nrmse_pct"]), "own baseline"


# --------------------------------------------------------------------------------------
# readable configurations
# --------------------------------------------------------------------------------------
@cache
def _defaults(learner: str, base: str) -> tuple[str, str]:
    """The learner and base parameters of the default grid that runs ``learner`` over ``base``.

    As JSON, for the cache; ``{}`` for a pair no default grid runs.
    """
    try:
        names = set(get_learner_class(learner)._get_param_names())
        grids = default_grids(learners=[learner])
    except DadbenchError:  # a learner no longer registered: compare with no defaults
        return "{}", "{}"
    for g in grids:
        if base in g.bases:
            lp = {k: v for k, v in g.learner_params.items() if k in names}
            return json.dumps(lp, sort_keys=True), json.dumps(g.base_params, sort_keys=True)
    return "{}", "{}"


@cache
def _default_trajectories(task_id: str) -> int | None:
    try:
        return int(get_task(task_id).spec.simulation.trajectories)
    except DadbenchError:
        return None


def _fmt(v) -> str:
    return v if isinstance(v, str) else json.dumps(v, sort_keys=True, default=str)


def _diff(have: dict, want: dict, resolved: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(have) | set(want)):
        if k in have and (k not in want or have[k] != want[k]):
            out.append(f"{prefix}{k}={_fmt(have[k])}")
        elif k not in have:
            out.append(f"{prefix}{k}={_fmt(resolved.get(k, 'default'))}")
    return out


def config_label(config: dict, *, with_k: bool = True) -> str:
    """The parameters in which ``config`` differs from its learner's default grid.

    The default grid is :func:`dadbench.results.grids.default_grids`'s. ``"k=N"`` comes
    first when the run had another number of trajectories than the task's default (and
    ``with_k``: the leaderboard names k only on a task whose rows differ in it).

    Parameters
    ----------
    config : dict
        A record's configuration.
    with_k : bool
        Name a non-default trajectory count.

    Returns
    -------
    str
        ``""`` at the default.
    """
    dl, db = (json.loads(s) for s in _defaults(config["learner"], config["base"]))
    lp, bp = config.get("learner_params") or {}, config.get("base_params") or {}
    parts = []
    k = _default_trajectories(config["task_id"]) if with_k else None
    if k is not None and int(config["trajectories"]) != k:
        parts.append(f"k={config['trajectories']}")
    parts += _diff(lp, dl, config.get("resolved_params") or {})
    shared = set(lp) | set(dl)
    parts += [p if p.split("=", 1)[0] not in shared else f"base.{p}"
              for p in _diff(bp, db, {})]
    return ", ".join(parts)


def _flat(config: dict) -> dict[str, str]:
    out = {}
    for k, v in config.items():
        if k == "seed":
            continue
        if isinstance(v, dict):
            out.update({f"{k}.{kk}": _fmt(vv) for kk, vv in v.items()})
        else:
            out[k] = _fmt(v)
    return out


def _distinct_labels(configs: dict[str, dict], with_k: bool) -> dict[str, str]:
    """Settings key -> label, made distinct among one (task, learner, base)'s variants.

    Same-labelled variants get the keys in which they differ.
    """
    labels = {s: config_label(c, with_k=with_k) for s, c in configs.items()}
    by_label = defaultdict(list)
    for s, lab in labels.items():
        by_label[lab].append(s)
    for lab, keys in by_label.items():
        if len(keys) < 2:
            continue
        flats = {s: _flat(configs[s]) for s in keys}
        names = sorted({n for f in flats.values() for n in f})
        differ = [n for n in names if len({f.get(n) for f in flats.values()}) > 1]
        for i, s in enumerate(sorted(keys)):
            extra = [f"{n.removeprefix('resolved_params.')}={flats[s].get(n, '-')}"
                     for n in differ] or [f"variant {i + 1}"]
            labels[s] = ", ".join(([lab] if lab else []) + extra)
    return labels


# --------------------------------------------------------------------------------------
# building the rows
# --------------------------------------------------------------------------------------
def _domain(recs: list[RunRecord]) -> str:
    if any(shift_metrics(r) is not None for r in recs):
        return "shifted"
    if any(task_info(r).get("kind") == "video" for r in recs):
        return "video"
    return "controlled" if int(task_info(recs[0]).get("n_inputs", 0)) else "dynamics"


def _video_mean(recs: list[dict], key: str) -> float | None:
    """Mean over seeds of ``video[key]`` (``None`` unless every record has it)."""
    vals = [(r.get("video") or {}).get(key) for r in recs]
    return None if not vals or None in vals else float(np.mean(vals))


def _row(tid: str, domain: str, by_seed: dict[int, dict], skey: str, label: str,
         several: bool, ss_index: dict, confidence: float) -> Row:
    seeds = sorted(by_seed)
    recs = [by_seed[s] for s in seeds]
    cfg = recs[0]["config"]
    values = {s: float(test_metrics(r)["nrmse_pct"]) for s, r in zip(seeds, recs, strict=True)}
    pairs = {s: paired_baseline(r, ss_index) for s, r in zip(seeds, recs, strict=True)}
    baseline = {s: b for s, (b, _) in pairs.items()}
    change = {s: 100.0 * (values[s] - b) / b if b > 0 else 0.0 for s, b in baseline.items()}
    shift = {s: float(shift_metrics(r)["nrmse_pct"]) for s, r in zip(seeds, recs, strict=True)
             if shift_metrics(r) is not None}
    chans: dict[str, list[float]] = defaultdict(list)
    for r in recs:
        for name, v in test_metrics(r)["channel_nrmse"].items():
            chans[name].append(v)
    e, g, sh = (t_interval(list(d.values()), confidence) for d in (values, change, shift))
    info = task_info(recs[0])
    return Row(
        task=tid, domain=domain, learner=cfg["learner"], base=base_label(cfg["base"]),
        base_full=cfg["base"], config=label, settings=skey, several_settings=several,
        trajectories=int(cfg["trajectories"]), learner_params=cfg.get("learner_params", {}),
        base_params=cfg.get("base_params", {}), values=values, mean=e["mean"],
        half=e["half"], lo=e["lo"], hi=e["hi"], baseline=baseline,
        n_paired_baseline=sum(src == "single-step record" for _, src in pairs.values()),
        change=change, change_mean=g["mean"], change_half=g["half"], change_lo=g["lo"],
        change_hi=g["hi"],
        diverged_pct=100.0 * float(np.mean([test_metrics(r)["diverged_fraction"]
                                            for r in recs])),
        fit_seconds=float(np.mean([r["timings"]["fit_seconds"] for r in recs])),
        wall_seconds=float(np.mean([r["timings"]["wall_seconds"] for r in recs])),
        channel_nrmse={k: float(np.mean(v)) for k, v in chans.items()},
        dataset_hashes={s: str(r["dataset"]["hash"]) for s, r in zip(seeds, recs, strict=True)},
        records={s: r["path"] for s, r in zip(seeds, recs, strict=True) if r.get("path")},
        paper=None if label and several else paper_number(tid, cfg["learner"], cfg["base"]),
        pixel_rmse=_video_mean(recs, "pixel_rmse"),
        baseline_pixel_rmse=_video_mean(recs, "baseline_pixel_rmse"),
        shift=shift, shift_mean=sh["mean"], shift_half=sh["half"],
        # records made before tasks could carry inputs have none of these keys
        n_inputs=int(info.get("n_inputs", 0)), inputs=tuple(info.get("inputs", [])),
        source=info.get("source"), policy=info.get("policy", "none"))


def _mark_repeats(rows: list[Row]) -> list[Row]:
    """Mark a shifted task's row that repeats another task's row (``repeats``).

    Its test errors are the other row's: the same learner, base and configuration, seed
    by seed.
    """
    index = {(r.entry, tuple(sorted(r.values.items()))): r.task for r in rows
             if r.domain != "shifted"}
    out = []
    for r in rows:
        twin = index.get((r.entry, tuple(sorted(r.values.items())))) \
            if r.domain == "shifted" else None
        out.append(r if twin is None else replace(r, repeats=twin))
    return out


def build_rows(records: list[RunRecord], *, confidence: float = CONFIDENCE) -> list[Row]:
    """Group records by task x learner x base x settings and summarize over seeds.

    One :class:`Row` per group, sorted by task, then the paper's base (RFF) first, then
    learner (single-step, dad, the others by name), base and configuration; ranks are set
    afterwards (:func:`dadbench.results.reporting.ranking.rank_rows`). When a seed has
    several records (it cannot after a sweep: one file per cell) the newest is used.

    Parameters
    ----------
    records : list of RunRecord
        Run records (:func:`~dadbench.results.records.load_records`).
    confidence : float
        The intervals' confidence level.

    Returns
    -------
    list of Row
    """
    groups: dict[tuple, dict[int, dict]] = defaultdict(dict)
    for r in records:
        c = r["config"]
        key = (c["task_id"], c["learner"], c["base"], settings_key(c))
        old = groups[key].get(int(c["seed"]))
        if old is None or str(r.get("created", "")) >= str(old.get("created", "")):
            groups[key][int(c["seed"])] = r
    variants: dict[tuple, dict[str, dict]] = defaultdict(dict)
    by_task: dict[str, list[RunRecord]] = defaultdict(list)
    for (t, lrn, b, s), by_seed in groups.items():
        variants[(t, lrn, b)][s] = next(iter(by_seed.values()))["config"]
        by_task[t] += list(by_seed.values())
    ks: dict[str, set[int]] = defaultdict(set)
    for (t, _, _), cfgs in variants.items():
        ks[t] |= {int(c["trajectories"]) for c in cfgs.values()}
    labels = {k: _distinct_labels(v, len(ks[k[0]]) > 1) for k, v in variants.items()}
    domains = {t: _domain(recs) for t, recs in by_task.items()}
    ss_index = {pair_key(r["config"]): r for r in records
                if r["config"]["learner"] == "single-step"}
    rows = [_row(tid, domains[tid], by_seed, skey, labels[(tid, lrn, base)][skey],
                 len(variants[(tid, lrn, base)]) > 1, ss_index, confidence)
            for (tid, lrn, base, skey), by_seed in groups.items()]
    rows.sort(key=lambda r: (r.task, r.base_full != "rff", _ORDER.get(r.learner, 2),
                             r.learner, r.base_full, r.config))
    return _mark_repeats(rows)
