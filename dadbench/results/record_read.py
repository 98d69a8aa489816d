"""Reading run records: the version first, then the fields every reader relies on.

A record file is trusted only after :func:`record_defect` found nothing wrong with it:

1. it is JSON (a file nested too deeply for the parser is a defect, not a crash);
2. its ``record_version`` is one this dadbench reads (:data:`RECORD_VERSION`); a newer
   one is skipped *by its version*, before any of its (possibly other) layout is read;
3. every field the readers and the accessors of :mod:`dadbench.results.records` use is
   there with its type (:data:`REQUIRED`): a config naming task, learner, base and seed,
   finite test, validation and baseline scores, ...

:func:`load_records` (the leaderboard's reader) skips a defective file with one warning
naming its version or its defect; :func:`checked_record` (``dadbench show``) raises it as
one line. Both warn once per distinct version pair when a record was made with another
simulator version than the installed one (:func:`warn_versions`): its dataset may not
regenerate bit for bit (``constraints.txt`` pins the versions of the committed records).
"""

from __future__ import annotations

import json
import math
import warnings
from importlib import metadata
from pathlib import Path
from typing import Any

from dadbench.errors import DadbenchError

#: The record layout this dadbench writes and reads.
RECORD_VERSION = 1

#: The file that pins the versions the committed records were made with.
CONSTRAINTS_FILE = "constraints.txt"


def _str(v) -> bool:
    return isinstance(v, str)


def _int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _dict(v) -> bool:
    return isinstance(v, dict)


#: (dotted path, check, what it must be): the fields a current record must have.
REQUIRED: list[tuple[str, Any, str]] = [
    ("config", _dict, "an object"),
    ("config.task_id", _str, "a string"),
    ("config.learner", _str, "a string"),
    ("config.base", _str, "a string"),
    ("config.seed", _int, "an integer"),
    ("task", _dict, "an object"),
    ("dataset", _dict, "an object"),
    ("metrics", _dict, "an object"),
    ("metrics.test", _dict, "an object"),
    ("metrics.test.nrmse_pct", _finite, "a finite number"),
    ("metrics.test.diverged_fraction", _finite, "a finite number"),
    ("metrics.test.n_trajectories", _int, "an integer"),
    ("metrics.scored_against", _str, "a string"),
    ("metrics.val", _dict, "an object"),
    ("metrics.val.nrmse_pct", _finite, "a finite number"),
    ("metrics.baseline", _dict, "an object"),
    ("metrics.baseline.source", _str, "a string"),
    ("metrics.baseline.test", _dict, "an object"),
    ("metrics.baseline.test.nrmse_pct", _finite, "a finite number"),
    ("metrics.relative_change", _finite, "a finite number"),
    ("timings", _dict, "an object"),
    ("timings.wall_seconds", _finite, "a finite number"),
]

#: Fields checked only where a record has their parent (a shifted split, a control score).
OPTIONAL: list[tuple[str, Any, str]] = [
    ("metrics.shift.nrmse_pct", _finite, "a finite number"),
    ("metrics.shift.n_trajectories", _int, "an integer"),
    ("metrics.baseline.shift.nrmse_pct", _finite, "a finite number"),
    ("control.method", _str, "a string"),
]

_MISSING = object()


def field(obj: Any, path: str) -> Any:
    """``obj["a"]["b"]`` for ``path = "a.b"``, or a sentinel when a part is missing.

    Parameters
    ----------
    obj : Any
        Parsed JSON.
    path : str
        Dotted keys.

    Returns
    -------
    Any
        The value, or the module's missing-field sentinel.
    """
    for part in path.split("."):
        if not isinstance(obj, dict) or part not in obj:
            return _MISSING
        obj = obj[part]
    return obj


def read_record(path: str | Path) -> Any:
    """The parsed JSON of one record file.

    Parameters
    ----------
    path : str or Path
        The record file.

    Returns
    -------
    Any
        The parsed JSON (not yet checked: :func:`record_defect`).

    Raises
    ------
    OSError, ValueError
        The file cannot be read, is not JSON, or is nested too deeply to parse.
    """
    text = Path(path).read_text()
    try:
        return json.loads(text)
    except RecursionError:
        raise ValueError("it is nested too deeply to be a run record") from None


def record_defect(obj: Any) -> str | None:
    """What makes ``obj`` (parsed JSON) unreadable as a run record, or ``None``.

    The version is checked first: a newer record is named by its version, whatever its
    layout. Then every :data:`REQUIRED` field.

    Parameters
    ----------
    obj : Any
        Parsed JSON.

    Returns
    -------
    str or None
        The defect in one phrase, or ``None`` for a readable record.
    """
    if not isinstance(obj, dict):
        return f"it is JSON {type(obj).__name__}, not a dadbench run record"
    if "record_version" not in obj:
        return "it has no record_version: not a dadbench run record"
    v = obj["record_version"]
    if not _int(v) or v < 1:
        return f"its record_version {v!r} is not a positive integer"
    if v > RECORD_VERSION:
        return (f"its record_version is {v}, newer than the {RECORD_VERSION} this dadbench "
                "reads: upgrade dadbench to read it")
    for path, ok, what in REQUIRED:
        got = field(obj, path)
        if got is _MISSING:
            return f"its {path} is missing"
        if not ok(got):
            return f"its {path} is {got!r}, not {what}"
    for path, ok, what in OPTIONAL:
        parent = field(obj, path.rpartition(".")[0])
        if parent is None or parent is _MISSING:
            continue
        got = field(obj, path)
        if got is _MISSING or not ok(got):
            return f"its {path} is {None if got is _MISSING else got!r}, not {what}"
    return None


def is_run_record(obj: Any) -> bool:
    """Whether parsed JSON looks like a run record (it has a config and metrics).

    Whether this dadbench can read it is :func:`record_defect`'s answer.

    Parameters
    ----------
    obj : Any
        Parsed JSON.

    Returns
    -------
    bool
    """
    return isinstance(obj, dict) and "config" in obj and "metrics" in obj


def checked_record(path: str | Path) -> dict:
    """The record at ``path``, checked; any problem is one :class:`DadbenchError` line.

    Parameters
    ----------
    path : str or Path
        The record file.

    Returns
    -------
    dict
        The record.

    Raises
    ------
    DadbenchError
        The file cannot be read or is no readable run record.
    """
    p = Path(path)
    if not p.exists():
        raise DadbenchError(f"record {str(p)!r} does not exist: pass a run record .json "
                            "(dadbench run writes one)")
    if not p.is_file():
        raise DadbenchError(f"record {str(p)!r} is not a regular file: pass a run record "
                            ".json (dadbench run writes one)")
    try:
        rec = read_record(p)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise DadbenchError(f"record {str(p)!r} is not readable JSON ({exc}): pass a run "
                            "record .json") from None
    why = record_defect(rec)
    if why is not None:
        fix = "upgrade dadbench" if "newer" in why else "pass a file from results/runs/"
        raise DadbenchError(f"record {str(p)!r} cannot be shown: {why}: {fix}")
    warn_versions([rec])
    rec.setdefault("path", str(p))
    return rec


def is_complete(record: Any, config_hash: str) -> bool:
    """Whether ``record`` is finished (it has metrics) and carries ``config_hash``.

    Parameters
    ----------
    record : Any
        Parsed JSON.
    config_hash : str
        The configuration hash the record must carry.

    Returns
    -------
    bool
    """
    return (isinstance(record, dict) and record.get("config_hash") == config_hash
            and "metrics" in record)


def is_complete_file(path: str | Path, config_hash: str) -> bool:
    """:func:`is_complete` for the record file at ``path`` (missing or torn: ``False``).

    Parameters
    ----------
    path : str or Path
        The record file.
    config_hash : str
        The configuration hash the record must carry.

    Returns
    -------
    bool
    """
    path = Path(path)
    if not path.is_file():
        return False
    try:
        return is_complete(read_record(path), config_hash)
    except (OSError, ValueError, UnicodeDecodeError):
        return False


def load_records(runs_dir: str | Path) -> list[dict]:
    """Every readable record in ``runs_dir``.

    Each other file is skipped with ONE warning naming its version or its defect
    (temporary ``.*`` files are ignored silently).

    Parameters
    ----------
    runs_dir : str or Path
        The runs folder.

    Returns
    -------
    list of dict
        The records, in file-name order, each with its ``path``.
    """
    out = []
    for p in sorted(Path(runs_dir).glob("*.json")):
        if p.name.startswith("."):
            continue
        try:
            rec = read_record(p)
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            warnings.warn(f"skipping unreadable record {p} ({exc})", stacklevel=2)
            continue
        why = record_defect(rec)
        if why is not None:
            fix = "" if "newer" in why else ": delete it and re-run the cell"
            warnings.warn(f"skipping {p}: {why}{fix}", stacklevel=2)
            continue
        rec.setdefault("path", str(p))
        out.append(rec)
    warn_versions(out)
    return out


# --------------------------------------------------------------------------------------
# simulator versions
# --------------------------------------------------------------------------------------
#: The simulators whose version decides a dataset: mujoco for every task, the others for
#: the tasks whose ``task.source`` starts with the prefix.
SIMULATORS = (("mujoco", ""), ("dm-control", "dm_control:"), ("gymnasium", "gymnasium:"))


def installed_version(package: str) -> str | None:
    """The installed version of ``package``.

    Parameters
    ----------
    package : str
        A distribution name.

    Returns
    -------
    str or None
        ``None`` when it is not installed.
    """
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def version_mismatches(records: list[dict]) -> dict[tuple[str, str, str | None], int]:
    """The simulator versions the records were made with that differ from this install.

    Parameters
    ----------
    records : list of dict
        Run records.

    Returns
    -------
    dict
        ``(package, recorded version, installed version) -> number of records``, for the
        simulators a record's dataset depends on, where the versions differ.
    """
    installed = {pkg: installed_version(pkg) for pkg, _ in SIMULATORS}
    out: dict[tuple[str, str, str | None], int] = {}
    for rec in records:
        versions = rec.get("versions") if isinstance(rec.get("versions"), dict) else {}
        task = rec.get("task") if isinstance(rec.get("task"), dict) else {}
        source = str(task.get("source") or "")
        for pkg, prefix in SIMULATORS:
            got = versions.get(pkg)
            if not prefix or source.startswith(prefix):
                if isinstance(got, str) and got != installed[pkg]:
                    key = (pkg, got, installed[pkg])
                    out[key] = out.get(key, 0) + 1
    return out


def warn_versions(records: list[dict]) -> None:
    """One warning per distinct (package, recorded, installed) version pair.

    Parameters
    ----------
    records : list of dict
        Run records (:func:`version_mismatches`).
    """
    for (pkg, got, have), n in sorted(version_mismatches(records).items()):
        warnings.warn(
            f"{n} record(s) were made with {pkg} {got}, and {pkg} {have or 'is not'} "
            f"{'is ' if have else ''}installed: their datasets may not regenerate bit for "
            f"bit; install the versions {CONSTRAINTS_FILE} pins (pip install -c "
            f"{CONSTRAINTS_FILE} -e .)", stacklevel=3)
