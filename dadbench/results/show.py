"""``dadbench show RECORD.json``: one run record's summary, readable in a terminal."""

from __future__ import annotations

import json
from pathlib import Path

from dadbench.errors import DadbenchError
from dadbench.results.records import (
    baseline_source,
    is_run_record,
    read_record,
    test_metrics,
    val_metrics,
)
from dadbench.results.report import run_summary


def load_shown_record(path: str | Path) -> dict:
    """The record at ``path``; a missing, torn or foreign file is one clear error."""
    p = Path(path)
    if not p.is_file():
        raise DadbenchError(f"record {str(p)!r} does not exist: pass a run record .json "
                            "(dadbench run writes one)")
    try:
        rec = read_record(p)
    except (OSError, ValueError) as exc:
        raise DadbenchError(f"record {str(p)!r} is not readable JSON ({exc}): pass a run "
                            "record .json") from None
    if not is_run_record(rec):
        raise DadbenchError(f"{str(p)!r} is not a dadbench run record (no config and "
                            "metrics): pass a file from results/runs/")
    rec.setdefault("path", str(p))
    return rec


def format_record(rec: dict) -> str:
    """The run's table (as ``dadbench run`` prints it), then what defines and scores it."""
    c, test = rec["config"], test_metrics(rec)
    lrn, ds, tm = rec.get("learner", {}), rec.get("dataset", {}), rec.get("timings", {})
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
    if chans:
        kv("channel NRMSE", ", ".join(f"{k} {v:.3f}" for k, v in chans.items()))
    kv("dataset", f"hash {ds.get('hash')}, shape {ds.get('shape')}, split "
                  f"{ds.get('split_sizes')}")
    kv("timings", ", ".join(f"{k.removesuffix('_seconds')} {v:.1f} s"
                            for k, v in tm.items() if isinstance(v, int | float)))
    kv("created", f"{rec.get('created')} at commit {rec.get('git_commit')}")
    if rec.get("command"):
        kv("command", rec["command"])
    return "\n".join(lines)
