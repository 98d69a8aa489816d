"""``dadbench show RECORD.json``: one run record's summary, readable in a terminal."""

from __future__ import annotations

import json
from pathlib import Path

from dadbench.results.records import (
    baseline_source,
    checked_record,
    config_of,
    dataset_info,
    learner_info,
    test_metrics,
    timings_of,
    val_metrics,
)
from dadbench.results.reporting.report import run_summary


def load_shown_record(path: str | Path) -> dict:
    """The record at ``path``, checked: its version first, then every field this reads.

    A missing, torn, foreign, future or defective file is one clear error.

    Parameters
    ----------
    path : str or Path
        The record file.

    Returns
    -------
    dict

    Raises
    ------
    DadbenchError
        The file is no readable run record.
    """
    return checked_record(path)


def format_record(rec: dict) -> str:
    """The run's table (as ``dadbench run`` prints it), then what defines and scores it.

    Parameters
    ----------
    rec : dict
        A checked record (:func:`load_shown_record`).

    Returns
    -------
    str
    """
    c, test = config_of(rec), test_metrics(rec)
    lrn, ds, tm = learner_info(rec), dataset_info(rec), timings_of(rec)
    lines = [run_summary(rec), ""]

    def kv(key, value):
        lines.append(f"{key + ':':<18}{value}")

    kv("config hash", rec.get("config_hash"))
    kv("learner params", json.dumps(c.get("learner_params", {}), sort_keys=True))
    kv("base params", json.dumps(c.get("base_params", {}), sort_keys=True, default=str))
    if lrn.get("base_params_used") is not None:
        kv("base used", json.dumps(lrn["base_params_used"], sort_keys=True, default=str))
    if lrn.get("best_iteration") is not None:
        kv("best iteration", lrn["best_iteration"])
    kv("baseline", f"single-step, {baseline_source(rec)}")
    kv("validation", f"{val_metrics(rec)['nrmse_pct']:.3f} %")
    chans = test.get("channel_nrmse") or {}
    if isinstance(chans, dict) and chans:
        kv("channel NRMSE", ", ".join(f"{k} {v:.3f}" if isinstance(v, int | float) else
                                      f"{k} {v}" for k, v in chans.items()))
    kv("dataset", f"hash {ds.get('hash')}, shape {ds.get('shape')}, split "
                  f"{ds.get('split_sizes')}")
    kv("timings", ", ".join(f"{k.removesuffix('_seconds')} {v:.1f} s" for k, v in tm.items()))
    kv("created", f"{rec.get('created')} at commit {rec.get('git_commit')}")
    if rec.get("command"):
        kv("command", rec["command"])
    return "\n".join(lines)
