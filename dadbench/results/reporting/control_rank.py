"""The control section's ranking score: the cost ratio ``J_oracle / J_model`` per seed.

Also its interval over seeds, the tie-aware rank, and which pairs a paired test
separates.

Why this score and not the normalised ``(J_model - J_floor) / (J_oracle - J_floor)``: on
``helicopter-inputs-v0`` the floor's cost (the hover trim held open loop, ~3e5) is three
orders of magnitude above the oracle's (~1e2), so every learner that flies at all scores
1.000 and one that does not scores far below 0; the ratio is free of the floor and
separates them (``results/control_separation.md``, ``docs/control.md``).

* :func:`cost_ratio`: ``J_oracle / J_model`` on the mean summed episode costs of one
  record's control part (``cost_oracle``, ``cost_model``): 1 is the oracle's cost, above 1
  a model that controlled better than the oracle's plan (MPC's sampling can), towards 0
  worse. A **diverged** controller, whose ``J_model`` is infinite or undefined (``inf`` /
  ``nan``, stored as ``"inf"`` / ``null``), has ratio **0**: as far from the oracle as a
  ratio goes. The ratio is undefined (NaN, the seed left out) where the oracle's cost is
  not a finite non-negative number, where the part has no ``cost_model`` at all, or where
  ``J_model = 0 < J_oracle`` (impossible with a positive-definite cost); ``J_model =
  J_oracle = 0`` is 1.
* :func:`control_entries`: the records grouped per task x learner x base (x settings),
  one :class:`ControlEntry` each, with the per-seed ratios, their mean and 95 % Student-t
  interval (:func:`~dadbench.results.reporting.stats.t_interval`) and the overview's
  tie-aware rank (:func:`~dadbench.results.reporting.ranking.rank_rows`, applied to the
  negated ratio: higher is better), so a rank here means what it means in the overview.
* :func:`pair_tests` / :func:`separation_paragraph`: every pair of a task's entries under
  the overview's paired t-test over the seeds they share on the same datasets
  (:func:`~dadbench.results.reporting.ranking.compare`), and one generated sentence per
  task saying which pairs it separates and which it cannot.

``benchmarks/control_separation.py`` uses the same ratio, interval and test.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from dataclasses import dataclass

from dadbench.results.records import RunRecord, base_label, control_result
from dadbench.results.reporting.ranking import compare, rank_rows
from dadbench.results.reporting.rows import config_label, settings_key
from dadbench.results.reporting.stats import ALPHA, Paired, t_interval

__all__ = ["PARAGRAPH_START", "RATIO", "ControlEntry", "as_cost", "control_entries", "cost_ratio",
           "fmt_ratio", "pair_tests", "separation_paragraph"]

#: The ranking score's name, as the tables head it.
RATIO = "J_oracle/J_model"
#: Each paragraph starts with this (``tools/update_readme.py`` copies those lines).
PARAGRAPH_START = "Control ranking on "


def as_cost(v) -> float:
    """A stored cost as a float: ``None`` (a NaN written to JSON) is NaN, ``"inf"`` inf.

    Parameters
    ----------
    v : float or str or None
        The stored cost.

    Returns
    -------
    float
    """
    if v is None:
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def cost_ratio(control: dict) -> float:
    """``J_oracle / J_model`` of one control part.

    See the module docstring for the diverged and undefined cases.

    Parameters
    ----------
    control : dict
        A record's control part.

    Returns
    -------
    float
        0 for a diverged controller, NaN where undefined.
    """
    if "cost_model" not in control:  # no evaluation to rank, not a diverged one
        return math.nan
    j_model, j_oracle = as_cost(control["cost_model"]), as_cost(control.get("cost_oracle"))
    if not math.isfinite(j_oracle) or j_oracle < 0:
        return math.nan
    if not math.isfinite(j_model):
        return 0.0  # a diverged controller
    if j_model <= 0:
        return 1.0 if j_oracle == 0 else math.nan
    return j_oracle / j_model


def fmt_ratio(v: float) -> str:
    """A ratio for reading: 4 significant digits (``0.9955``, ``2.872e-05``).

    Parameters
    ----------
    v : float
        The ratio.

    Returns
    -------
    str
    """
    return "—" if v is None or not math.isfinite(v) else format(v, ".4g")


@dataclass(frozen=True)
class ControlEntry:
    """One task x learner x base (x settings) of the control section.

    ``ratio``: seed -> :func:`cost_ratio` (seeds with a control part and a defined ratio);
    ``normalised``: seed -> the records' ``(J_model - J_floor) / (J_oracle - J_floor)``;
    ``records``: seed -> record (every seed, with or without a control part);
    ``dataset_hashes``: seed -> the record's dataset hash (pairs only equal datasets).
    ``rank`` / ``best`` / ``tie_with_best`` / ``p_vs_best`` as in the overview.
    """

    task: str
    learner: str
    base: str
    config: str
    ratio: dict[int, float]
    normalised: dict[int, float]
    records: dict[int, RunRecord]
    dataset_hashes: dict[int, str]
    mean: float = math.nan
    half: float = math.nan
    rank: int | None = None
    best: bool = False
    tie_with_best: bool = False
    p_vs_best: float | None = None
    diverged: int = 0  # seeds whose controller diverged (ratio 0)

    @property
    def name(self) -> str:
        """``learner (base[, configuration])``, as the overview names its rows."""
        parts = [base_label(self.base)] + ([self.config] if self.config else [])
        return f"{self.learner} ({', '.join(parts)})"

    # what ranking.rank_rows / compare read: a lower-is-better score per seed
    @property
    def score(self) -> dict[int, float]:
        """The per-seed values the rank is computed on: the negated ratios (lower is better)."""
        return {s: -v for s, v in self.ratio.items()}

    @property
    def score_mean(self) -> float:
        """The mean of :attr:`score`."""
        return -self.mean


def _entry(task: str, by_seed: dict[int, RunRecord], config: str) -> ControlEntry:
    cfg = next(iter(by_seed.values()))["config"]
    ratio, normalised, diverged = {}, {}, 0
    for s, r in sorted(by_seed.items()):
        c = control_result(r)
        if not c:
            continue
        v = cost_ratio(c)
        if math.isfinite(v):
            ratio[s] = v
            if not math.isfinite(as_cost(c.get("cost_model"))):
                diverged += 1
        n = as_cost(c.get("score"))
        if math.isfinite(n):
            normalised[s] = n
    ci = t_interval(list(ratio.values()))
    return ControlEntry(
        task=task, learner=cfg["learner"], base=cfg["base"], config=config, ratio=ratio,
        normalised=normalised, records=dict(sorted(by_seed.items())),
        dataset_hashes={s: str((r.get("dataset") or {}).get("hash")) for s, r in
                        by_seed.items()},
        mean=ci["mean"], half=ci["half"], diverged=int(diverged))


def control_entries(records: list[RunRecord]) -> dict[str, list[ControlEntry]]:
    """Task -> its entries, best first (rank, then mean ratio; unranked entries last).

    Records are grouped by task, learner, base and settings (the config without its seed;
    a learner with several settings on a task is named by what differs from its default
    grid); a seed with several records keeps the newest. Entries whose records have no
    control part keep an empty ``ratio`` and no rank.

    Parameters
    ----------
    records : list of RunRecord
        Run records.

    Returns
    -------
    dict of str to list of ControlEntry
    """
    groups: dict[tuple, dict[int, RunRecord]] = defaultdict(dict)
    for r in records:
        c = r["config"]
        key = (c["task_id"], c["learner"], c["base"], settings_key(c))
        old = groups[key].get(int(c["seed"]))
        if old is None or str(r.get("created", "")) >= str(old.get("created", "")):
            groups[key][int(c["seed"])] = r
    variants: dict[tuple, int] = defaultdict(int)
    for t, lrn, b, _ in groups:
        variants[(t, lrn, b)] += 1
    entries = [_entry(t, by_seed, config_label(next(iter(by_seed.values()))["config"])
                      if variants[(t, lrn, b)] > 1 else "")
               for (t, lrn, b, _), by_seed in groups.items()]
    ranked = rank_rows(entries)  # the overview's rule, on the negated ratio
    out: dict[str, list[ControlEntry]] = defaultdict(list)
    for e in ranked:
        out[e.task].append(e)
    return {t: sorted(es, key=lambda e: (e.rank is None, e.rank or 0,
                                         -e.mean if math.isfinite(e.mean) else 0.0, e.name))
            for t, es in sorted(out.items())}


def pair_tests(entries: list[ControlEntry]) -> list[tuple[ControlEntry, ControlEntry, Paired]]:
    """Every pair of entries with ratios, ``(a, b, test)`` with ``a`` ranked above ``b``.

    ``test.diff`` is ``b``'s mean ratio minus ``a``'s over their common seeds (negative:
    ``a`` is the better controller).

    Parameters
    ----------
    entries : list of ControlEntry
        One task's entries (:func:`control_entries`).

    Returns
    -------
    list of tuple
    """
    have = [e for e in entries if e.ratio]
    return [(a, b, compare(a, b)) for a, b in itertools.combinations(have, 2)]


def _pairs(n: int) -> str:
    return "1 pair" if n == 1 else f"{n} pairs"


def _grouped(pairs, word: str) -> str:
    """``a word b (p) or c (p); b word c (p)``: the pairs grouped by their first entry."""
    by: dict[str, list[str]] = {}
    for a, b, t in pairs:
        by.setdefault(a.name, []).append(f"`{b.name}` (p = {t.p:.2g})")
    return "; ".join(f"`{a}` {word} " + " or ".join(bs) for a, bs in by.items())


def separation_paragraph(task: str, entries: list[ControlEntry]) -> str:
    """One paragraph: the task's entries in rank order, and the pairs the test separates.

    Each entry with its ratio; which pairs the paired t-test over seeds separates (or
    cannot).

    Parameters
    ----------
    task : str
        The task id.
    entries : list of ControlEntry
        One task's entries (:func:`control_entries`).

    Returns
    -------
    str
    """
    have = [e for e in entries if e.ratio]
    if not have:
        return f"{PARAGRAPH_START}{task}: no record has a control score."
    seeds = sorted({len(e.ratio) for e in have})
    order = "; ".join(
        f"{'#' + str(e.rank) if e.rank is not None else 'unranked'} `{e.name}` "
        f"{fmt_ratio(e.mean)}" + (f" ± {e.half:.2g}" if math.isfinite(e.half) else " (n=1)")
        + (f", {e.diverged} diverged" if e.diverged else "") for e in have)
    text = (f"{PARAGRAPH_START}{task} ({RATIO}, higher is better, 1 is the oracle; "
            f"{'/'.join(map(str, seeds))} seeds): {order}.")
    if len(have) < 2:
        return text + " Only one learner has a control score here: nothing to separate."
    tests = pair_tests(have)
    tested = [(a, b, t) for a, b, t in tests if t.tested]
    sep = [(a, b, t) for a, b, t in tested if t.separable(ALPHA)]
    unsep = [(a, b, t) for a, b, t in tested if not t.separable(ALPHA)]
    n = len(tested)
    head = f" A paired t-test over seeds ({int(100 * ALPHA)} %, same datasets) "
    if not tested:
        text += head + "has no pair with two common seeds to test."
    elif not sep:
        text += (head + f"separates none of the {_pairs(n)}: on this task, at these seeds "
                 "and episodes, no entry can be told apart from another.")
    elif not unsep:
        text += head + f"separates {'the' if n == 1 else 'all'} {_pairs(n)}."
    elif len(unsep) <= len(sep):
        text += (head + f"separates {len(sep)} of the {n} pairs; it cannot separate "
                 + _grouped(unsep, "from") + ".")
    else:
        won = [(a, b, t) if t.diff < 0 else (b, a, t) for a, b, t in sep]  # winner first
        text += (head + f"separates only {len(sep)} of the {n} pairs: "
                 + _grouped(won, "above") + f"; it cannot separate the other {len(unsep)}.")
    untested = len(tests) - n
    if untested:
        text += (f" {untested} pair(s) share fewer than two seeds on the same datasets and "
                 "are not tested.")
    return text
