"""Work shared by the cells of one dataset, memoized on disk.

That is the RFF tuning and the single-step (iterate 0) ridge fit.

Every RFF learner of a sweep starts the same way on a dataset: the same sigma / lambda
search (:func:`~dadbench.model.tuning.tune_rff`) and the same single-step fit.
The cells run in separate worker processes, so the share lives on disk, in the folder
given to :func:`sharing` (a sweep passes ``<cache dir>/shared``). Outside a
:func:`sharing` block nothing is memoized: a library user's ``fit`` is the plain path.

Keys
----
A SHA-256 of the arrays the result depends on (their dtype, shape and bytes: the
training, validation and input trajectories, or the regression pairs), of the other
arguments (target, criterion, fixed base parameters, random state, grids), of
:data:`MEMO_VERSION` and of the source text of the modules that compute the result. A
change of data, parameters or code therefore never reuses an entry.

Safety
------
Entries are sealed files (:func:`dadbench.fileio.write_sealed_json` /
:func:`~dadbench.fileio.write_sealed_npz`): written atomically, with a SHA-256 of their
content and of their key. An entry that is edited, truncated, copied over another key's
or unreadable is detected when it is read, recomputed and rewritten, with one warning
naming the file: a memo never changes a result silently. A folder that cannot be
written only turns the memo off. A per-entry lock file
(``fcntl.flock``, where available) makes a second process asking for the same entry wait
for the first instead of computing it again; an unreadable entry is recomputed. The
result restored from an entry is bit-identical to the computed one (tested in
``tests/test_sharing.py``): floats go through JSON ``repr`` (exact) and arrays through
``.npz``.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import importlib
import inspect
import json
import os
import warnings
from pathlib import Path

import numpy as np

from dadbench.errors import DadbenchError
from dadbench.fileio import (
    BrokenSeal,
    read_sealed_json,
    read_sealed_npz,
    write_sealed_json,
    write_sealed_npz,
)
from dadbench.model import dynamics, metrics, regressors, rollout, tuning
from dadbench.model.regressors import NormalEquationRidge

try:  # POSIX; elsewhere two processes may compute the same entry (still correct)
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None

#: Bump when the stored format changes (2: sealed entries).
MEMO_VERSION = 2
#: The modules whose code the memoized results depend on (their source is hashed).
_CODE_MODULES = (tuning, regressors, dynamics, metrics, rollout)

_FOLDER: contextvars.ContextVar[Path | None] = contextvars.ContextVar(
    "dadbench_shared_folder", default=None)
_CODE_HASH: list[str] = []


@contextlib.contextmanager
def sharing(folder: str | os.PathLike | None):
    """Memoize tunings and single-step fits in ``folder`` inside the ``with`` block.

    Parameters
    ----------
    folder : str, os.PathLike or None
        The memo's folder; ``None``: no memo.
    """
    token = _FOLDER.set(None if folder is None else Path(folder))
    try:
        yield
    finally:
        _FOLDER.reset(token)


def active_folder() -> Path | None:
    """The folder of the enclosing :func:`sharing` block, or ``None``."""
    return _FOLDER.get()


def code_hash() -> str:
    """SHA-256 (16 hex digits) of the source of the modules the memoized results use."""
    if not _CODE_HASH:
        h = hashlib.sha256()
        for mod in _CODE_MODULES:
            h.update(Path(mod.__file__).read_bytes())
        _CODE_HASH.append(h.hexdigest()[:16])
    return _CODE_HASH[0]


def memo_key(kind: str, arrays: dict[str, np.ndarray | None], params: dict) -> str:
    """The entry name of a result of ``kind`` computed from ``arrays`` and ``params``.

    Parameters
    ----------
    kind : str
        The result's kind (its name's prefix).
    arrays : dict
        Name -> array (or None) the result depends on.
    params : dict
        The other arguments, JSON-serialized into the key.

    Returns
    -------
    str
    """
    h = hashlib.sha256(f"{kind}|memo={MEMO_VERSION}|code={code_hash()}".encode())
    for name in sorted(arrays):
        a = arrays[name]
        if a is None:
            h.update(f"|{name}=None".encode())
            continue
        a = np.ascontiguousarray(a)
        h.update(f"|{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(memoryview(a).cast("B"))
    h.update(json.dumps(params, sort_keys=True, default=repr).encode())
    return f"{kind}-{h.hexdigest()[:32]}"


@contextlib.contextmanager
def _locked(folder: Path, key: str):
    """Hold the entry's lock for the ``with`` block.

    None where the folder cannot be written: the memo is an optimisation, never a reason
    for a cell to fail.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fh = None if fcntl is None else open(folder / f".{key}.lock", "a+b")  # noqa: SIM115
    except OSError:
        fh = None
    try:
        if fh is not None:
            fcntl.flock(fh, fcntl.LOCK_EX)
        yield
    finally:
        if fh is not None:
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()


def _save(write, path: Path, obj, key: str) -> None:
    try:
        write(path, obj, key=key)
    except (OSError, DadbenchError):
        pass  # a read-only or full cache: the result is still returned, just not shared


def _distrust(exc: BrokenSeal) -> None:
    """Warn about a memo entry that cannot be trusted (an absent one is no news)."""
    if exc.problem != "no such file":
        warnings.warn(f"shared-work memo entry {exc.path} cannot be trusted ({exc.problem}); "
                      "recomputing it", stacklevel=3)


def _bounds_arrays(bounds) -> dict:
    if bounds is None:
        return {"bounds_lo": None, "bounds_hi": None}
    return {"bounds_lo": np.asarray(bounds[0]), "bounds_hi": np.asarray(bounds[1])}


def shared_tune(train: np.ndarray, *, val=None, train_inputs=None, val_inputs=None,
                bounds=None, **kw) -> tuple[dict, list, bool]:
    """:func:`~dadbench.model.tuning.tune_rff` through the memo of the enclosing block.

    The block is :func:`sharing`'s.

    Parameters
    ----------
    train : (K, T, d) array
        Training trajectories.
    val : (K_val, T, d) array or None
        Validation trajectories.
    train_inputs : (K, T-1, n_u) array or None
        Inputs of the training trajectories.
    val_inputs : (K_val, T-1, n_u) array or None
        Inputs of the validation trajectories.
    bounds : (lo, hi) or None
        Divergence bound box.
    **kw
        The other arguments of ``tune_rff``.

    Returns
    -------
    best, table
        As ``tune_rff``.
    hit : bool
        Whether they came from the memo.
    """
    args = dict(val=val, train_inputs=train_inputs, val_inputs=val_inputs, bounds=bounds, **kw)
    folder = active_folder()
    if folder is None:
        return *tuning.tune_rff(train, **args), False
    key = memo_key("tune", {"train": train, "val": val, "train_inputs": train_inputs,
                            "val_inputs": val_inputs, **_bounds_arrays(bounds)}, kw)
    return _memo_tuning(folder, key, lambda: tuning.tune_rff(train, **args))


def _memo_tuning(folder: Path, key: str, compute) -> tuple[dict, list, bool]:
    """A tuning's (best, table) from the sealed entry ``key``, or ``compute()``d and stored.

    The flag says whether it came from the memo.
    """
    path = folder / f"{key}.json"
    with _locked(folder, key):
        try:
            got = read_sealed_json(path, key=key)
            return got["best"], got["table"], True
        except BrokenSeal as exc:
            _distrust(exc)  # absent, edited or unreadable: compute (and overwrite)
        except (KeyError, TypeError):
            _distrust(BrokenSeal(path, "not a tuning entry"))
        best, table = compute()
        _save(write_sealed_json, path, {"best": best, "table": table}, key)
    return best, table, False


def _state(reg) -> dict | None:
    """The fitted state of a :class:`NormalEquationRidge` as npz arrays, or ``None``.

    ``None`` where an attribute is not an array or a plain scalar.
    """
    out = {"__meta__": {}}
    for k, v in vars(reg).items():
        if isinstance(v, np.ndarray) and v.dtype != object:
            out[f"a.{k}"] = v
        elif isinstance(v, np.generic):
            out[f"s.{k}"] = np.asarray(v)
        elif v is None or isinstance(v, bool | int | float | str):
            out["__meta__"][k] = v
        else:
            return None
    out["__meta__"] = np.frombuffer(json.dumps(out["__meta__"]).encode(), dtype=np.uint8)
    return out


def _restore(reg, path: Path, key: str) -> None:
    arrays = read_sealed_npz(path, key=key)
    if "__meta__" not in arrays:
        raise BrokenSeal(path, "not a fit entry")
    state = json.loads(arrays.pop("__meta__").tobytes().decode())
    for name, a in arrays.items():
        kind, attr = name.split(".", 1)
        state[attr] = a if kind == "a" else a[()]
    reg.__dict__.update(state)


def shared_fit(reg, X: np.ndarray, Y: np.ndarray):
    """``reg.fit(X, Y)`` through the memo of the enclosing :func:`sharing` block.

    Only a :class:`NormalEquationRidge` (RFF, linear ridge) is memoized (its fitted state is
    arrays and scalars); any other regressor is fit.

    Parameters
    ----------
    reg : estimator
        The regressor.
    X : (n, d_in) array
        Inputs.
    Y : (n, d_out) array
        Targets.

    Returns
    -------
    estimator
        The fitted ``reg``.
    """
    folder = active_folder()
    if folder is None or not isinstance(reg, NormalEquationRidge):
        return reg.fit(X, Y)
    params = {"class": f"{type(reg).__module__}:{type(reg).__qualname__}",
              **reg.get_params(deep=False)}
    key = memo_key("fit", {"X": X, "Y": Y}, params)
    path = folder / f"{key}.npz"
    with _locked(folder, key):
        try:
            _restore(reg, path, key)
            return reg
        except BrokenSeal as exc:
            _distrust(exc)
        except (ValueError, KeyError, UnicodeDecodeError):
            _distrust(BrokenSeal(path, "not a fit entry"))
        for k in list(vars(reg)):  # a partly restored state: start again
            if k.endswith("_") and not k.startswith("__"):
                delattr(reg, k)
        reg.fit(X, Y)
        state = _state(reg)
        if state is not None:
            _save(write_sealed_npz, path, state, key)
    return reg


def shared_tune_grid(base: str, train: np.ndarray, *, val=None, train_inputs=None,
                     val_inputs=None, bounds=None, **kw) -> tuple[dict, list, bool]:
    """:func:`~dadbench.model.tuning.tune_grid` through the memo of the enclosing block.

    For a base that declares its grid (e.g. ``sindy``), as :func:`shared_tune` for RFF;
    the block is :func:`sharing`'s. The key holds the base's name and the source of its
    module and of the modules its class names in ``memo_sources`` (besides the modules
    of :data:`_CODE_MODULES`).

    Parameters
    ----------
    base : str
        The base's registered name.
    train : (K, T, d) array
        Training trajectories.
    val : (K_val, T, d) array or None
        Validation trajectories.
    train_inputs : (K, T-1, n_u) array or None
        Inputs of the training trajectories.
    val_inputs : (K_val, T-1, n_u) array or None
        Inputs of the validation trajectories.
    bounds : (lo, hi) or None
        Divergence bound box.
    **kw
        The other arguments of ``tune_grid``.

    Returns
    -------
    best, table
        As ``tune_grid``.
    hit : bool
        Whether they came from the memo.
    """
    args = dict(val=val, train_inputs=train_inputs, val_inputs=val_inputs, bounds=bounds, **kw)
    folder = active_folder()
    if folder is None:
        return *tuning.tune_grid(base, train, **args), False
    cls = regressors.REGRESSORS.get(base)
    h = hashlib.sha256(Path(inspect.getsourcefile(cls)).read_bytes())
    for name in getattr(cls, "memo_sources", ()):  # modules its fits depend on
        h.update(Path(importlib.import_module(name).__file__).read_bytes())
    src = h.hexdigest()[:16]
    key = memo_key("tune-grid", {"train": train, "val": val, "train_inputs": train_inputs,
                                 "val_inputs": val_inputs, **_bounds_arrays(bounds)},
                   {**kw, "base": base, "base_source": src})
    return _memo_tuning(folder, key, lambda: tuning.tune_grid(base, train, **args))
