"""Atomic file writes: a temporary file in the same folder, then ``os.replace``.

A reader (or a process killed mid-write) therefore sees either the complete old file,
the complete new file, or nothing -- never a truncated one.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from dadbench.errors import DadbenchError


def writable_dir(path: Path, *, flag: str = "--out") -> None:
    """Create ``path`` if needed and prove a file can be written there (a probe file).

    ``os.access`` is not enough: root passes it everywhere, and folders like ``/proc``
    pass it but refuse new files. Call this before long work, so it fails early.

    Parameters
    ----------
    path : Path
        The folder.
    flag : str
        The option it came from, for messages.

    Raises
    ------
    DadbenchError
        A folder that cannot be created or written.
    """
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DadbenchError(
            f"cannot create output folder {str(path)!r} ({exc.strerror or exc}): "
            f"choose a writable folder with {flag}"
        ) from None
    try:
        fd, probe = tempfile.mkstemp(dir=path, prefix=".dadbench-probe.", suffix=".tmp")
    except OSError as exc:
        raise DadbenchError(
            f"output folder {str(path)!r} is not writable ({exc.strerror or exc}): "
            f"choose a writable folder with {flag}"
        ) from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass


@contextlib.contextmanager
def output_dir(path: str | os.PathLike, *, flag: str = "--out"):
    """Create ``path`` for writing (see :func:`writable_dir`) for the ``with`` block.

    If the block fails, the folders this created are removed, as long as they are still
    empty.

    Parameters
    ----------
    path : str or os.PathLike
        The folder.
    flag : str
        The option it came from, for messages.
    """
    path = Path(path)
    created, p = [], path
    while not p.exists() and p != p.parent:
        created.append(p)
        p = p.parent
    writable_dir(path, flag=flag)
    try:
        yield path
    except BaseException:
        for d in created:  # deepest first
            try:
                d.rmdir()
            except OSError:
                break
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path.

    The bytes go to a hidden temporary file (``.<name>.<random>.tmp``) in the same folder,
    are flushed to disk, and the file is renamed over ``path``. On any error or interrupt
    the temporary file is removed; only a SIGKILL or power loss can leave one behind, and
    readers ignore such dot files. The file gets the usual ``0o666 & ~umask`` mode.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    data : bytes
        Its content.

    Returns
    -------
    Path

    Raises
    ------
    DadbenchError
        The folder cannot be written, or the write fails.
    """
    path = Path(path)
    writable_dir(path.parent)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise DadbenchError(
            f"cannot write {str(path)!r} ({exc.strerror or exc}): choose a writable folder"
        ) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise DadbenchError(
                f"cannot write {str(path)!r} ({exc.strerror or exc}): free some space or "
                "choose a writable folder"
            ) from None
        raise
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a hidden temporary path beside ``path`` for a writer that takes a file name.

    The folder is created (see :func:`writable_dir`). When the ``with`` block succeeds, the
    temporary file is renamed over ``path``; when it fails, it is removed. The temporary
    name (``.<name>.<pid>.<random>.tmp``) is not created here: the writer creates it.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Yields
    ------
    Path
        The temporary file to write.

    Raises
    ------
    DadbenchError
        The rename fails.
    """
    path = Path(path)
    writable_dir(path.parent)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    try:
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise DadbenchError(
            f"cannot write {str(path)!r} ({exc.strerror or exc}): choose a writable path"
        ) from None


def _read_umask() -> int:
    mask = os.umask(0o022)  # read once at import (os.umask is process-wide, not thread-safe)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write_bytes`).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    text : str
        Its content.

    Returns
    -------
    Path
    """
    return atomic_write_bytes(path, text.encode("utf-8"))


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars / arrays (recursively) to plain JSON types.

    Non-finite floats become ``None`` (NaN) or ``"inf"`` / ``"-inf"``; other objects their
    ``repr`` (classes ``module:Name``), so the output always passes ``allow_nan=False``.

    Parameters
    ----------
    obj : object
        The value.

    Returns
    -------
    object
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None if np.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str | int | float | bool):
        return obj
    # anything else (a base-regressor object, a class): a readable description, so that
    # a record can always be written and never fails at the end of a long run
    if isinstance(obj, type):
        return f"{obj.__module__}:{obj.__qualname__}"
    if type(obj).__repr__ is object.__repr__:  # its repr would hold a memory address
        return f"{type(obj).__module__}:{type(obj).__qualname__}"
    return repr(obj)


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as dadbench's JSON text (:func:`json_text`) to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    obj : object
        The value.

    Returns
    -------
    Path
    """
    return atomic_write_text(path, json_text(obj))


def atomic_write_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> Path:
    """Write an uncompressed ``.npz`` atomically (loadable with ``allow_pickle=False``).

    Unlike ``np.savez``, the zip entries carry a fixed timestamp, so the same arrays give
    the same bytes (and the same SHA-256) in every process. Object arrays are refused:
    they would need pickle to load.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    arrays : dict
        Name -> array.

    Returns
    -------
    Path
    """
    return atomic_write_bytes(path, npz_bytes(arrays))


def json_text(obj: Any) -> str:
    """``obj`` as the JSON text every dadbench file uses (2-space indent, no NaN).

    Parameters
    ----------
    obj : object
        The value (through :func:`to_jsonable`).

    Returns
    -------
    str
    """
    return json.dumps(to_jsonable(obj), indent=2, sort_keys=False, allow_nan=False) + "\n"


def atomic_write_group(files: dict[str | os.PathLike, bytes]) -> list[Path]:
    """Write several files as one unit: all of them, or (on an error or interrupt) none.

    Every file is first written to a hidden temporary beside its target and fsynced; only
    then are they renamed over their targets, in order. If a rename fails or is
    interrupted, the targets already replaced get their old content back (kept as hard
    links) or are removed. Only a SIGKILL between two renames (microseconds) can leave a
    mixed pair, which the readers' checksums then detect.

    Parameters
    ----------
    files : dict
        Path -> bytes.

    Returns
    -------
    list of Path

    Raises
    ------
    DadbenchError
        A write or rename fails.
    """
    paths = [Path(p) for p in files]
    tmps: list[Path] = []
    backups: dict[Path, Path | None] = {}
    try:
        for p, data in zip(paths, files.values(), strict=True):
            writable_dir(p.parent)
            tmp = p.with_name(f".{p.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
            tmps.append(tmp)
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~_UMASK)
        for p, tmp in zip(paths, tmps, strict=True):
            backup = None
            if p.exists():
                backup = p.with_name(f".{p.name}.{os.getpid()}.old.tmp")
                backup.unlink(missing_ok=True)
                os.link(p, backup)
            backups[p] = backup
            os.replace(tmp, p)
    except BaseException as exc:
        for p, backup in backups.items():  # undo the renames done so far
            try:
                if backup is not None:
                    os.replace(backup, p)
                    # a rename between two links of one file does nothing (POSIX): the
                    # backup of the file whose rename failed is still there
                    backup.unlink(missing_ok=True)
                else:
                    p.unlink(missing_ok=True)
            except OSError:
                pass
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise DadbenchError(
                f"cannot write {', '.join(map(str, paths))} ({exc.strerror or exc}): free "
                "some space or choose a writable folder") from None
        raise
    for backup in backups.values():
        if backup is not None:
            backup.unlink(missing_ok=True)
    return paths


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """The bytes of an uncompressed ``.npz`` of ``arrays`` with fixed zip timestamps.

    Parameters
    ----------
    arrays : dict
        Name -> array.

    Returns
    -------
    bytes
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, val in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_STORED
            info.external_attr = 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(val), allow_pickle=False)
    return buf.getvalue()


# --------------------------------------------------------------------------------------
# sealed files: the one checksummed, keyed format for a file dadbench writes and later
# trusts without recomputing it
# --------------------------------------------------------------------------------------
#: The seal's layout version (bump when :func:`_digest` changes).
SEAL_VERSION = 1
#: The npz entry holding an npz file's seal.
_SEAL_ENTRY = "__seal__"


class BrokenSeal(DadbenchError):
    """A sealed file that is absent, unreadable, edited or holds another key's content.

    A reader of a disposable file (a memo) recomputes it.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    problem : str
        Which of those it is.
    """

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path = str(path)
        super().__init__(f"{self.path}: {problem}")
        self.problem = problem


def _digest(key: str, parts: list[tuple[str, bytes]]) -> str:
    h = hashlib.sha256(f"dadbench-seal/{SEAL_VERSION}|key={key}".encode())
    for name, data in parts:
        h.update(f"|{name}:{len(data)}|".encode())
        h.update(data)
    return h.hexdigest()


def _canonical(body: Any) -> bytes:
    return json.dumps(to_jsonable(body), sort_keys=True, allow_nan=False,
                      separators=(",", ":")).encode("utf-8")


def write_sealed_json(path: str | os.PathLike, body: Any, *, key: str) -> Path:
    """Write ``body`` as JSON with a seal: its SHA-256 together with ``key``.

    ``key`` says what the file is the result of, so :func:`read_sealed_json` detects an
    edit, a truncation, or a file copied over another key's.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    body : object
        JSON-able content.
    key : str
        What the file is the result of.

    Returns
    -------
    Path
    """
    seal = {"version": SEAL_VERSION, "key": key,
            "sha256": _digest(key, [("body", _canonical(body))])}
    return atomic_write_json(path, {"seal": seal, "body": body})


def read_sealed_json(path: str | os.PathLike, *, key: str) -> Any:
    """The body of a file written by :func:`write_sealed_json` under ``key``.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    key : str
        The key it must be sealed with.

    Returns
    -------
    object

    Raises
    ------
    BrokenSeal
        The file is absent or unreadable, has no seal, or its seal does not match its
        content or ``key``.
    """
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (FileNotFoundError, NotADirectoryError):
        raise BrokenSeal(path, "no such file") from None
    except (OSError, ValueError, RecursionError) as exc:
        raise BrokenSeal(path, f"unreadable ({type(exc).__name__})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("seal"), dict) or "body" not in doc:
        raise BrokenSeal(path, "no seal")
    seal, body = doc["seal"], doc["body"]
    _check_seal(path, seal, key, lambda: [("body", _canonical(body))])
    return body


def _check_seal(path, seal: dict, key: str, parts) -> None:
    if seal.get("version") != SEAL_VERSION:
        raise BrokenSeal(path, f"seal version {seal.get('version')!r}, not {SEAL_VERSION}")
    if seal.get("key") != key:
        raise BrokenSeal(path, f"it holds the result of key {seal.get('key')!r}, not {key!r}")
    try:
        digest = _digest(key, parts())
    except (TypeError, ValueError) as exc:
        raise BrokenSeal(path, f"unreadable content ({type(exc).__name__})") from None
    if seal.get("sha256") != digest:
        raise BrokenSeal(path, "its content does not match its checksum (edited or damaged)")


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asanyarray(a), allow_pickle=False)
    return buf.getvalue()


def write_sealed_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray], *,
                     key: str) -> Path:
    """Write ``arrays`` as an uncompressed npz with a seal entry over every array and ``key``.

    See :func:`atomic_write_npz`.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    arrays : dict
        Name -> array.
    key : str
        What the file is the result of.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        An array named as the seal's own entry.
    """
    if _SEAL_ENTRY in arrays:
        raise ValueError(f"{_SEAL_ENTRY!r} is the seal's own entry name")
    parts = [(name, _npy(arrays[name])) for name in sorted(arrays)]
    seal = {"version": SEAL_VERSION, "key": key, "sha256": _digest(key, parts)}
    seal_arr = np.frombuffer(json.dumps(seal).encode("utf-8"), dtype=np.uint8)
    return atomic_write_npz(path, {**arrays, _SEAL_ENTRY: seal_arr})


def read_sealed_npz(path: str | os.PathLike, *, key: str) -> dict[str, np.ndarray]:
    """The arrays of a file written by :func:`write_sealed_npz` under ``key``.

    They are loaded with ``allow_pickle=False``.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    key : str
        The key it must be sealed with.

    Returns
    -------
    dict
        Name -> array.

    Raises
    ------
    BrokenSeal
        As :func:`read_sealed_json`.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            arrays = {n[:-4]: np.lib.format.read_array(io.BytesIO(zf.read(n)),
                                                       allow_pickle=False)
                      for n in zf.namelist() if n.endswith(".npy")}
    except (FileNotFoundError, NotADirectoryError):
        raise BrokenSeal(path, "no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise BrokenSeal(path, f"unreadable ({type(exc).__name__})") from None
    raw = arrays.pop(_SEAL_ENTRY, None)
    try:
        seal = json.loads(raw.tobytes().decode("utf-8")) if raw is not None else None
    except (ValueError, UnicodeDecodeError):
        seal = None
    if not isinstance(seal, dict):
        raise BrokenSeal(path, "no seal")
    _check_seal(path, seal, key, lambda: [(n, _npy(arrays[n])) for n in sorted(arrays)])
    return arrays
