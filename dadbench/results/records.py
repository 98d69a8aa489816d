"""Run records: one JSON file per run, with everything needed to trust and redo it."""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

from dadbench.fileio import atomic_write_json, to_jsonable

RECORD_VERSION = 1
_PACKAGES = ("dadbench", "mujoco", "numpy", "scipy", "scikit-learn", "control", "dm-control",
             "gymnasium", "rerun-sdk", "threadpoolctl")


def package_versions() -> dict[str, str | None]:
    out = {}
    for p in _PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = None
    return out


def git_commit() -> str | None:
    here = Path(__file__).resolve().parent.parent
    try:
        res = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    if res.returncode != 0:
        return None
    dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True, timeout=5, check=False).stdout.strip()
    return res.stdout.strip() + ("-dirty" if dirty else "")


def machine_info() -> dict[str, Any]:
    import os

    info = {"platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count()}
    try:
        from threadpoolctl import threadpool_info

        info["blas"] = [{k: t.get(k) for k in ("internal_api", "num_threads", "version")}
                        for t in threadpool_info()]
    except Exception:  # pragma: no cover - informational only
        pass
    return info


def config_hash(config: dict[str, Any]) -> str:
    """Hash of a run's configuration (what defines a sweep cell), 12 hex digits."""
    text = json.dumps(to_jsonable(config), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def record_filename(config: dict[str, Any]) -> str:
    base = str(config.get("base", "rff")).replace(":", "-").replace("/", "-").replace(".", "-")
    return (f"{config['task_id']}__{config['learner']}__{base}__seed{config['seed']}"
            f"__{config_hash(config)}.json")


def now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def write_record(record: dict[str, Any], out_dir: str | Path) -> Path:
    path = Path(out_dir) / record_filename(record["config"])
    return atomic_write_json(path, record)
