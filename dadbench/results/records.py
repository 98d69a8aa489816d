"""Run records: one JSON file per run, with everything needed to trust and redo it.

This module owns the record's schema (:class:`RunRecord` and its parts), its one writer
(:func:`build_record`, :func:`write_record`) and the accessors the rest of the package
uses instead of string keys (:func:`test_metrics`, :func:`baseline_metrics`,
:func:`config_of`, ...). It re-exports the readers of :mod:`dadbench.results.record_read`
(:func:`read_record`, :func:`load_records`, :func:`checked_record`, :func:`is_complete`),
which check ``record_version`` first and then every field the accessors read.
It re-exports where results go by default (:data:`RESULTS_DIR`, :data:`RUNS_DIR`, from
:mod:`dadbench.paths`).

Records made before tasks could carry inputs have no ``n_inputs``, ``inputs``, ``source``
or ``policy`` in their ``task`` part; readers default them.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import subprocess
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, NotRequired, TypedDict

from threadpoolctl import threadpool_info

from dadbench.errors import DadbenchError
from dadbench.fileio import atomic_write_json, to_jsonable
from dadbench.paths import RESULTS_DIR, RUNS_DIR
from dadbench.results.record_read import (
    RECORD_VERSION,
    checked_record,
    is_complete,
    is_complete_file,
    is_run_record,
    load_records,
    read_record,
    record_defect,
)

__all__ = ["RECORD_VERSION", "RESULTS_DIR", "RUNS_DIR", "Baseline", "Config", "DatasetInfo",
           "LearnerInfo", "Metrics", "RunContext", "RunRecord", "SplitMetrics", "Timings", "base_label",
           "baseline_metrics", "baseline_source", "build_record", "check_record_name",
           "checked_record",
           "config_hash", "config_of", "control_result", "dataset_info", "git_commit",
           "learner_info", "record_defect", "timings_of",
           "is_complete", "is_complete_file", "is_run_record", "load_records",
           "machine_info", "now_iso", "package_versions", "read_record", "record_filename",
           "relative_change", "scored_against", "shift_metrics", "task_info",
           "test_metrics", "val_metrics",
           "write_record"]

_PACKAGES = ("dadbench", "mujoco", "numpy", "scipy", "scikit-learn", "control", "dm-control",
             "gymnasium", "rerun-sdk", "threadpoolctl")


# --------------------------------------------------------------------------------------
# the schema
# --------------------------------------------------------------------------------------
class Config(TypedDict, total=False):
    """What defines a run (and a sweep cell); hashed into the record's file name.

    ``dataset_hash`` is present only for a run on a user-supplied dataset.
    """

    task_id: str
    spec_hash: str
    learner: str
    base: str
    base_params: dict[str, Any]
    learner_params: dict[str, Any]
    resolved_params: dict[str, Any]
    dadbench_version: str
    seed: int
    trajectories: int
    dataset_hash: str


#: Scores of one model on one split (:func:`dadbench.model.metrics.evaluate`):
#: ``nrmse_pct``, ``per_trajectory_pct``, ``channel_nrmse``, ``horizon_rmse``,
#: ``diverged_fraction``, ``n_trajectories``, ...
SplitMetrics = dict[str, Any]


class Baseline(TypedDict):
    """The single-step baseline fit on the same data."""

    learner: str
    source: str  # "itself", "iterate 0" or "separate fit"
    test: SplitMetrics


class Metrics(TypedDict):
    """The record's scores: test, validation, the single-step baseline, the change."""

    scored_against: str
    test: SplitMetrics
    val: SplitMetrics  # nrmse_pct and diverged_fraction only
    baseline: Baseline  # also "shift" where the task has a shifted test split
    relative_change: float
    shift: NotRequired[SplitMetrics]  # the shifted test split ([shift]), where there is one


class Timings(TypedDict):
    """The run's timings in seconds: dataset, fit, baseline fit, wall."""

    dataset_seconds: float
    fit_seconds: float
    baseline_seconds: float
    wall_seconds: float


class DatasetInfo(TypedDict, total=False):
    """The dataset's hash, shape, split sizes and where it came from (cache, file)."""

    hash: str
    shape: list[int]
    split_sizes: dict[str, int]
    meta: dict[str, Any]
    cache_hit: bool | None
    cache_path: str | None
    cache_regenerated: bool
    supplied: str | bool


#: The fitted learner: name, ``module:Class``, parameters, the base parameters it used,
#: its tuning result and best iteration (``None`` where it has none).
LearnerInfo = TypedDict("LearnerInfo", {
    "name": str, "class": str, "params": dict[str, Any],
    "base_params_used": "dict[str, Any] | None", "tuning": "dict[str, Any] | None",
    "best_iteration": "int | None"})


class RunRecord(TypedDict, total=False):
    """One run's record, as written to ``<RUNS_DIR>/<name>__<hash>.json``.

    ``path`` is added in memory once the record is written (it is not in the file).
    """

    record_version: int
    config: Config
    config_hash: str
    command: str | None
    created: str
    task: dict[str, Any]  # Task.describe()
    dataset: DatasetInfo
    learner: LearnerInfo
    metrics: Metrics
    history: list[dict[str, Any]]
    example_rollout: dict[str, Any]
    timings: Timings
    versions: dict[str, str | None]
    git_commit: str | None
    machine: dict[str, Any]
    control: dict[str, Any]  # the control evaluation (dadbench run --control)
    path: str


# --------------------------------------------------------------------------------------
# provenance
# --------------------------------------------------------------------------------------
def package_versions() -> dict[str, str | None]:
    """Installed versions of dadbench and the packages its results depend on."""
    out = {}
    for p in _PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = None
    return out


def git_commit(root: str | Path | None = None) -> str | None:
    """The checkout's commit, ``-dirty`` with uncommitted changes, or ``None``.

    Changes under ``results/runs`` do not count: that is where runs write their records,
    so a re-run that rewrites a committed record (with its control part, say) would
    otherwise mark every later record of the same checkout dirty although no code changed.

    Parameters
    ----------
    root : str or Path, optional
        The checkout (default: the one this package is in).

    Returns
    -------
    str or None
        ``HEAD``'s hash, with ``-dirty`` appended where a tracked file outside
        ``results/runs`` differs from it; ``None`` outside a git checkout.
    """
    here = Path(root) if root is not None else Path(__file__).resolve().parent
    try:
        res = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    if res.returncode != 0:
        return None
    dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no",
                            "--", ":/", f":(top,exclude){RUNS_DIR.as_posix()}"],
                           capture_output=True, text=True, timeout=5, check=False).stdout.strip()
    return res.stdout.strip() + ("-dirty" if dirty else "")


def machine_info() -> dict[str, Any]:
    """Platform, Python, processor, CPU count and the BLAS libraries in use."""
    info = {"platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count()}
    try:
        info["blas"] = sorted(  # threadpoolctl's order varies between runs
            ({k: t.get(k) for k in ("internal_api", "num_threads", "version")}
             for t in threadpool_info()), key=lambda d: json.dumps(d, sort_keys=True))
    except Exception:  # pragma: no cover - informational only
        pass
    return info


def config_hash(config: dict[str, Any]) -> str:
    """Hash of a run's configuration (what defines a sweep cell).

    Parameters
    ----------
    config : dict
        A run's configuration (:func:`~dadbench.results.running.config.run_config`).

    Returns
    -------
    str
        12 hex digits of the SHA-256 of the configuration's canonical JSON.
    """
    text = json.dumps(to_jsonable(config), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def record_filename(config: dict[str, Any]) -> str:
    """The record's file name: ``<task>__<learner>__<base>__seed<n>__<hash>.json``.

    Parameters
    ----------
    config : dict
        A run's configuration (:func:`~dadbench.results.running.config.run_config`).

    Returns
    -------
    str
    """
    base = str(config.get("base", "rff")).replace(":", "-").replace("/", "-").replace(".", "-")
    return (f"{config['task_id']}__{config['learner']}__{base}__seed{config['seed']}"
            f"__{config_hash(config)}.json")


#: The longest file name most file systems take (bytes), and what the atomic writer's
#: temporary name adds to it (``.<name>.<8 random>.tmp``).
MAX_NAME_BYTES = 255
TEMP_NAME_EXTRA = 14


def check_record_name(config: dict[str, Any]) -> None:
    """Refuse, before any work, a config whose record file name is too long to write.

    Parameters
    ----------
    config : dict
        A run's configuration (:func:`~dadbench.results.running.config.run_config`).

    Raises
    ------
    DadbenchError
        The file name would be longer than :data:`MAX_NAME_BYTES` less
        :data:`TEMP_NAME_EXTRA` bytes.
    """
    name = record_filename(config)
    most = MAX_NAME_BYTES - TEMP_NAME_EXTRA
    if len(name.encode()) > most:
        tid = str(config.get("task_id"))
        shown = tid if len(tid) <= 40 else f"{tid[:30]}...{tid[-6:]}"
        raise DadbenchError(
            f"task id {shown!r} ({len(tid)} characters) makes the record's file name "
            f"{len(name.encode())} bytes, more than the {most} a record may have "
            f"({MAX_NAME_BYTES}, less {TEMP_NAME_EXTRA} for its temporary file): shorten the "
            "task's id (and the learner or base names)")


def now_iso() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


# --------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunContext:
    """What a run's record is built from (:func:`build_record`).

    The run's ``config``, the fitted ``est`` and its registered name ``learner``,
    ``Task.describe()``, the dataset and its ``cache_info``, the scores (``test``, ``val``,
    the single-step ``baseline`` and its source), the example rollout, and the scorers'
    ``extras`` (``shift``/``baseline_shift`` go to ``metrics``, ``control``/``video`` to the
    top level; :mod:`dadbench.results.running.scorers`).
    """

    config: Config
    est: Any
    learner: str
    task: dict[str, Any]
    dataset: Any
    cache_info: dict[str, Any]
    test: SplitMetrics
    val: SplitMetrics
    baseline: SplitMetrics
    baseline_source: str
    example_rollout: dict
    extras: dict[str, Any] = field(default_factory=dict)
    command: str | None = None


def build_record(ctx: RunContext, *, timings: Timings) -> RunRecord:
    """Assemble a run's record; provenance (versions, commit, machine) is added here.

    Parameters
    ----------
    ctx : RunContext
        What the run made.
    timings : Timings
        Its timings.

    Returns
    -------
    RunRecord
    """
    est, dataset, b = ctx.est, ctx.dataset, ctx.baseline["nrmse_pct"]
    rel = (ctx.test["nrmse_pct"] - b) / b if b > 0 else 0.0
    record: RunRecord = {
        "record_version": RECORD_VERSION,
        "config": ctx.config,
        "config_hash": config_hash(ctx.config),
        "command": ctx.command,
        "created": now_iso(),
        "task": ctx.task,
        "dataset": {
            "hash": dataset.hash,
            "shape": list(dataset.shape),
            "split_sizes": {k: int(len(v)) for k, v in dataset.splits.items()},
            "meta": {k: v for k, v in dataset.meta.items() if k != "channels"},
            **ctx.cache_info,
        },
        "learner": {
            "name": ctx.learner,
            "class": f"{type(est).__module__}:{type(est).__name__}",
            "params": est.get_params(deep=False),
            "base_params_used": getattr(est, "base_params_", None),
            "tuning": getattr(est, "tuning_", None),
            "best_iteration": getattr(est, "best_iteration_", None),
            "variant": getattr(est, "variant_", None),
            "variants": getattr(est, "variants_", None),
        },
        "metrics": {
            "scored_against": "clean simulator states; rollouts start from the true x_0",
            "test": ctx.test,
            "val": {k: ctx.val[k] for k in ("nrmse_pct", "diverged_fraction")},
            "baseline": {"learner": "single-step", "source": ctx.baseline_source,
                         "test": ctx.baseline},
            "relative_change": rel,
        },
        "history": getattr(est, "history_", []),
        "example_rollout": ctx.example_rollout,
        "timings": timings,
        "versions": package_versions(),
        "git_commit": git_commit(),
        "machine": machine_info(),
    }
    for key, value in ctx.extras.items():  # the shifted split's scores go to the metrics
        m = record["metrics"]
        {"shift": m, "baseline_shift": m["baseline"]}.get(key, record)[
            "shift" if key in ("shift", "baseline_shift") else key] = value
    return record


def write_record(record: RunRecord, out_dir: str | Path) -> Path:
    """Write ``record`` atomically into ``out_dir`` under :func:`record_filename`.

    Parameters
    ----------
    record : RunRecord
        The record to write.
    out_dir : str or Path
        The runs folder.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(out_dir) / record_filename(record["config"])
    return atomic_write_json(path, record)


# --------------------------------------------------------------------------------------
# accessors
# --------------------------------------------------------------------------------------
def test_metrics(record: RunRecord) -> SplitMetrics:
    """The learner's scores on the clean test states.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    SplitMetrics
    """
    return record["metrics"]["test"]


test_metrics.__test__ = False  # type: ignore[attr-defined]  # not a pytest test


def shift_metrics(record: RunRecord, *, baseline: bool = False) -> SplitMetrics | None:
    """The learner's (or the baseline's) scores on the shifted test split.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).
    baseline : bool
        The single-step baseline's scores instead of the learner's.

    Returns
    -------
    SplitMetrics or None
        ``None`` for a task without a shifted test split.
    """
    m = record["metrics"]["baseline"] if baseline else record["metrics"]
    return m.get("shift")


def control_result(record: RunRecord) -> dict[str, Any] | None:
    """The record's control evaluation (:mod:`dadbench.control`).

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    dict or None
        ``None`` for a run without a control score.
    """
    return record.get("control")


def val_metrics(record: RunRecord) -> SplitMetrics:
    """The learner's validation error and diverged share.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    SplitMetrics
    """
    return record["metrics"]["val"]


def baseline_metrics(record: RunRecord) -> SplitMetrics:
    """The single-step baseline's scores on the clean test states.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    SplitMetrics
    """
    return record["metrics"]["baseline"]["test"]


def baseline_source(record: RunRecord) -> str:
    """Where the record's own baseline came from.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    str
        ``"itself"``, ``"iterate 0"`` or ``"separate fit"``.
    """
    return record["metrics"]["baseline"]["source"]


def relative_change(record: RunRecord) -> float:
    """The change of the test error against the record's own baseline.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    float
        (test error - baseline error) / baseline error, as a fraction.
    """
    return record["metrics"]["relative_change"]


def scored_against(record: RunRecord) -> str:
    """What the test rollouts were scored against.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    str
    """
    return record["metrics"]["scored_against"]


def config_of(record: RunRecord) -> Config:
    """What defines the run (task, learner, base, seed, parameters).

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    Config
    """
    return record["config"]


def learner_info(record: RunRecord) -> dict[str, Any]:
    """The fitted learner's entry.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    dict
        Empty for records that lack it.
    """
    got = record.get("learner")
    return got if isinstance(got, dict) else {}


def dataset_info(record: RunRecord) -> DatasetInfo:
    """The dataset's hash, shape and split sizes.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    DatasetInfo
        Empty for records that lack it.
    """
    got = record.get("dataset")
    return got if isinstance(got, dict) else {}


def timings_of(record: RunRecord) -> dict[str, float]:
    """The run's timings, numbers only.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    dict of str to float
        Seconds.
    """
    got = record.get("timings")
    return {k: v for k, v in (got or {}).items() if isinstance(v, int | float)
            and not isinstance(v, bool)} if isinstance(got, dict) else {}


def task_info(record: RunRecord) -> dict[str, Any]:
    """The record's task description.

    Parameters
    ----------
    record : RunRecord
        A run record (:func:`read_record`, :func:`load_records`).

    Returns
    -------
    dict
        Empty for records that lack it.
    """
    return record.get("task", {})


def base_label(base: str) -> str:
    """Short display name of a base regressor.

    Parameters
    ----------
    base : str
        A base name or an import path (``sklearn.ensemble:ExtraTreesRegressor``).

    Returns
    -------
    str
        The part after the last ``:`` or ``.`` (``ExtraTreesRegressor``).
    """
    return base.replace(":", ".").rsplit(".", 1)[-1]
