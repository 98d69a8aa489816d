"""Datasets and their files (a leaf below generation: no simulator here).

A :class:`Dataset` holds clean simulator states and the observations the learner sees
(noisy where the task adds sensor noise), both of shape (K, T, d), plus the split by
trajectory and provenance metadata. A controlled dataset also carries its exogenous
inputs ``U`` (K, T-1, n_u): ``U[:, t]`` is the action applied, noise-free, over the
interval from ``x_t`` to ``x_{t+1}``. An autonomous dataset has ``inputs = None``.

Files are open formats that load without dadbench: an uncompressed ``.npz`` (read with
``allow_pickle=False``) and a JSON sidecar with the metadata and the npz's SHA-256. The
cache is :mod:`dadbench.data.cache`.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dadbench.arrays import as_inputs
from dadbench.errors import DadbenchError, first_line
from dadbench.fileio import atomic_write_group, json_text, npz_bytes, to_jsonable

SPLITS = ("train", "val", "test")
#: The largest magnitude a dataset value may have: squared and summed over a trajectory it
#: stays far from float64 overflow (a simulator state beyond MuJoCo's 1e10 is refused anyway).
MAX_VALUE = 1e15
#: Splits a dataset may add: ``"shift"``, a test split drawn differently (a task's
#: ``[shift]`` table), appended after the in-distribution trajectories.
OPTIONAL_SPLITS = ("shift",)


@dataclass
class Dataset:
    """Trajectories of one task.

    Attributes
    ----------
    states : (K, T, d) float64
        Clean simulator states (what metrics score against by default).
    obs : (K, T, d) float64
        Observations the learner sees (``states`` plus sensor noise).
    splits : dict
        ``"train"``, ``"val"``, ``"test"`` -> sorted trajectory indices (and ``"shift"``,
        the shifted test split, where the task has a ``[shift]`` table).
    meta : dict
        Provenance: task id and spec hash, seed, generator version, channels, ...; for a
        controlled dataset also ``"inputs"`` (input names) and ``"policy"`` (type and
        parameters of the data-collection policy).
    inputs : (K, T-1, n_u) float64 or None
        The exact actions applied over each recorded interval (known to the learner
        without noise). ``None`` for an autonomous dataset; a (K, T-1, 0) array is
        stored as ``None``.
    """

    states: np.ndarray
    obs: np.ndarray
    splits: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    inputs: np.ndarray | None = None
    #: further named arrays saved beside the trajectories (a video task's PCA basis,
    #: frames and physics states, :mod:`dadbench.data.video`); not part of :attr:`hash`
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    #: a dataset read from a file: its sidecar's file fields (:data:`FILE_FIELDS`:
    #: checksums, the cache key); empty for a generated one
    file: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self):
        self.inputs = as_inputs(self.inputs)

    def part(self, name: str, *, clean: bool = False) -> np.ndarray:
        """The trajectories of split ``name`` (observations, or clean states).

        Parameters
        ----------
        name : str
            ``"train"``, ``"val"``, ``"test"`` or ``"shift"``.
        clean : bool
            The clean states instead of the observations.

        Returns
        -------
        (n, T, d) array
        """
        src = self.states if clean else self.obs
        return src[self.splits[name]]

    def part_inputs(self, name: str) -> np.ndarray | None:
        """The inputs of split ``name``, or ``None`` when autonomous.

        Parameters
        ----------
        name : str
            The split.

        Returns
        -------
        (n, T-1, n_u) array or None
        """
        return None if self.inputs is None else self.inputs[self.splits[name]]

    @property
    def n_inputs(self) -> int:
        """Input dimension ``n_u`` (0 when autonomous)."""
        return 0 if self.inputs is None else int(self.inputs.shape[2])

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(K, T, d)``."""
        return tuple(self.states.shape)  # type: ignore[return-value]

    @property
    def hash(self) -> str:
        """Content hash of the arrays and split (16 hex digits).

        The inputs are folded in only when present, so an autonomous dataset hashes as it
        did before datasets could carry inputs.
        """
        h = hashlib.sha256()
        extra = () if self.inputs is None else (self.inputs,)
        extra += tuple(self.splits[s] for s in OPTIONAL_SPLITS if s in self.splits)
        for a in (self.states, self.obs, *(self.splits[s] for s in SPLITS), *extra):
            a = np.ascontiguousarray(a)
            h.update(str(a.dtype).encode() + str(a.shape).encode())
            h.update(a.tobytes())
        return h.hexdigest()[:16]

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays of the dataset's ``.npz``, by their names in the file.

        Returns
        -------
        dict
        """
        out = {"states": self.states, "obs": self.obs}
        out.update({f"split_{s}": self.splits[s] for s in (*SPLITS, *OPTIONAL_SPLITS)
                    if s in self.splits})
        if self.inputs is not None:
            out["inputs"] = self.inputs
        out.update({f"extra_{k}": v for k, v in self.extra.items()})
        return out


def split_sizes(K: int, split) -> dict[str, int]:
    """The sizes of the train / val / test splits of ``K`` trajectories under ``split``.

    Nothing is drawn. They follow from ``K`` alone, so they are known before any data is
    generated.

    Parameters
    ----------
    K : int
        Trajectories.
    split : SplitSpec
        A task's ``[split]``.

    Returns
    -------
    dict
        Split name -> size.

    Raises
    ------
    DadbenchError
        A ``K`` too small to split.
    """
    if K < 3:
        raise DadbenchError(f"{K} trajectories leave too few to split train/val/test: "
                            "use more trajectories (tuning needs 2 for training)")
    n_val = max(1, int(round(split.val * K)))
    n_test = max(1, int(round(split.test * K)))
    n_train = K - n_val - n_test
    if n_train < 2:  # cross-validated tuning splits the training trajectories in folds
        raise DadbenchError(f"{K} trajectories leave {max(n_train, 0)} for training (the "
                            f"split gives {n_val} to val, {n_test} to test), and tuning "
                            "needs 2: use more trajectories")
    return {"train": n_train, "val": n_val, "test": n_test}


def make_splits(K: int, split, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Split ``K`` trajectory indices at random into train / val / test.

    The sizes are :func:`split_sizes`'s.

    Parameters
    ----------
    K : int
        Trajectories.
    split : SplitSpec
        A task's ``[split]``.
    rng : numpy.random.Generator
        The split stream.

    Returns
    -------
    dict
        Split name -> sorted indices.
    """
    sizes = split_sizes(K, split)
    n_train, n_val = sizes["train"], sizes["val"]
    perm = rng.permutation(K)  # after the size checks: a bad K allocates nothing
    return {
        "train": np.sort(perm[:n_train]),
        "val": np.sort(perm[n_train : n_train + n_val]),
        "test": np.sort(perm[n_train + n_val :]),
    }


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


#: Sidecar fields about the file rather than the data: written by :func:`save_dataset`,
#: checked and moved to :attr:`Dataset.file` by :func:`load_dataset`, so that a dataset's
#: ``meta`` is the same whether it was just generated or read back from a file.
FILE_FIELDS = ("dataset_hash", "npz_sha256", "shape", "cache_key", "meta_sha256")


def meta_checksum(meta: dict[str, Any]) -> str:
    """SHA-256 of a sidecar's content without its own ``meta_sha256`` (canonical JSON).

    Parameters
    ----------
    meta : dict
        The sidecar.

    Returns
    -------
    str
    """
    body = {k: v for k, v in to_jsonable(meta).items() if k != "meta_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def check_dataset_path(path: str | Path) -> Path:
    """Refuse a dataset path where a folder stands in place of the .npz or its sidecar.

    A rename over a folder fails with a misleading error. Cheap: ``dadbench generate``
    calls it before the long work too.

    Parameters
    ----------
    path : str or Path
        The .npz path.

    Returns
    -------
    Path
        The sidecar's path.

    Raises
    ------
    DadbenchError
        A folder in the way.
    """
    path = Path(path)
    side = path.with_suffix(".json")
    for p in (path, side):
        if p.is_dir():
            raise DadbenchError(f"a folder stands where the file goes ({p}): remove it, or "
                                "choose another path")
    return side


def save_dataset(ds: Dataset, path: str | Path, *, cache_key: str | None = None
                 ) -> tuple[Path, Path]:
    """Write ``path`` (.npz) and its JSON sidecar (``path`` with ``.json``) as one unit.

    The sidecar carries the npz's SHA-256, the dataset hash, the ``cache_key`` (a cache
    file: checked on load, so a file copied over another key's is caught) and its own
    checksum (``meta_sha256``: an edited channel name is caught). Both files are written
    to temporaries first and renamed together (:func:`~dadbench.fileio.atomic_write_group`):
    an error or interrupt leaves neither.

    Parameters
    ----------
    ds : Dataset
        The dataset.
    path : str or Path
        The .npz path.
    cache_key : str or None
        The cache key of a cache file.

    Returns
    -------
    npz : Path
    sidecar : Path

    Raises
    ------
    ValueError
        An object array.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
    for name, a in ds.arrays().items():
        if a.dtype == object:
            raise ValueError(f"array {name} has dtype object")
    data = npz_bytes(ds.arrays())
    meta = {k: v for k, v in ds.meta.items() if k not in FILE_FIELDS}
    meta["dataset_hash"] = ds.hash
    meta["npz_sha256"] = hashlib.sha256(data).hexdigest()
    meta["shape"] = list(ds.shape)
    if cache_key is not None:
        meta["cache_key"] = cache_key
    meta["meta_sha256"] = meta_checksum(meta)
    side = check_dataset_path(path)
    atomic_write_group({path: data, side: json_text(meta).encode("utf-8")})
    return path, side


def load_dataset(path: str | Path, *, verify: bool = True,
                 require_sidecar: bool = False) -> Dataset:
    """Load a dataset written by :func:`save_dataset` (no pickle involved).

    A plain ``.npz`` with the arrays ``states``, ``obs``, ``split_train``, ``split_val``,
    ``split_test`` loads too (no sidecar needed unless ``require_sidecar``). Object
    arrays are refused: they would need pickle, which can run code.

    Parameters
    ----------
    path : str or Path
        The .npz.
    verify : bool
        Check the checksums of the sidecar.
    require_sidecar : bool
        Refuse a file without its sidecar.

    Returns
    -------
    Dataset

    Raises
    ------
    CorruptCache
        The npz does not match the checksum in its sidecar, or cannot be read.
    DadbenchError
        Missing arrays, bad shapes, NaN / inf, or pickled content.
    """
    path = Path(path)
    side = path.with_suffix(".json")
    if not path.is_file():
        raise DadbenchError(f"dataset file {str(path)!r} does not exist: check the path")
    meta: dict[str, Any] = {}
    if side.is_file():
        try:
            meta = json.loads(side.read_text(encoding="utf-8"))
            if not isinstance(meta, dict):
                raise ValueError("not a JSON object")
        except (ValueError, UnicodeDecodeError) as exc:
            raise CorruptCache(f"{side}: metadata is not valid JSON ({exc})",
                               "regenerate the dataset, or delete the .json sidecar") from None
        if require_sidecar and not (meta.get("npz_sha256") and meta.get("meta_sha256")):
            raise CorruptCache(f"{side}: metadata has no npz_sha256 / meta_sha256 checksum "
                               "(an older or hand-made file)", "regenerate the dataset")
        if verify and meta.get("meta_sha256") and meta["meta_sha256"] != meta_checksum(meta):
            raise CorruptCache(f"{side}: the metadata does not match its checksum (the "
                               "sidecar was edited)", "regenerate the dataset, or remove "
                               "its meta_sha256 key to use the edited file unchecked")
        if verify and meta.get("npz_sha256") and meta["npz_sha256"] != _sha256_file(path):
            raise CorruptCache(f"{path}: checksum does not match its metadata (the file was "
                               "truncated or altered)", "regenerate it with 'dadbench generate'")
    elif require_sidecar:
        raise CorruptCache(f"{path}: its metadata sidecar {side.name} is missing",
                           "regenerate the dataset")
    if not zipfile.is_zipfile(path):  # np.load would take anything else for a pickle
        raise CorruptCache(f"{path}: is not an .npz (zip) archive",
                           "write it with numpy.savez or 'dadbench generate'")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except ValueError as exc:
        if "pickle" in str(exc):
            raise DadbenchError(
                f"{path}: holds object arrays, which need pickle; dadbench never loads "
                "pickle (it can run code): save plain numeric arrays"
            ) from None
        first = first_line(exc, "")
        raise CorruptCache(f"{path}: cannot be read as npz (ValueError: {first})",
                           "regenerate it with 'dadbench generate'") from None
    except Exception as exc:  # zipfile.BadZipFile, OSError, EOFError, ...
        raise CorruptCache(f"{path}: cannot be read as npz ({type(exc).__name__})",
                           "regenerate it with 'dadbench generate'") from None
    missing = {"states", "obs", "split_train", "split_val", "split_test"} - set(arrays)
    if missing:
        raise DadbenchError(
            f"{path}: missing arrays {sorted(missing)}: write it with 'dadbench generate'"
        )
    for k, a in arrays.items():
        if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
            raise DadbenchError(f"{path}: array {k!r} has dtype {a.dtype}, not real numbers: "
                                "save float or integer arrays")
        if k.startswith("split_") and not np.issubdtype(a.dtype, np.integer):
            raise DadbenchError(f"{path}: array {k!r} has dtype {a.dtype}: split arrays hold "
                                "trajectory indices, save them as integers")
    ds = Dataset(
        states=arrays["states"].astype(np.float64, copy=False),
        obs=arrays["obs"].astype(np.float64, copy=False),
        splits={s: arrays[f"split_{s}"].astype(np.int64).ravel()
                for s in (*SPLITS, *OPTIONAL_SPLITS) if f"split_{s}" in arrays},
        meta={k: v for k, v in meta.items() if k not in FILE_FIELDS},
        inputs=arrays.get("inputs"),
        file={k: meta[k] for k in FILE_FIELDS if k in meta},
        extra={k.removeprefix("extra_"): v for k, v in arrays.items()
               if k.startswith("extra_")},
    )
    validate_dataset(ds, source=str(path))
    if "dataset_hash" in ds.file and ds.file["dataset_hash"] != ds.hash:
        raise CorruptCache(f"{path}: its arrays hash to {ds.hash}, its metadata says "
                           f"{ds.file['dataset_hash']}", "regenerate it with 'dadbench generate'")
    return ds


def validate_dataset(ds: Dataset, *, source: str, state_dim: int | None = None,
                     n_inputs: int | None = None) -> None:
    """Reject a dataset with a bad shape or non-finite values, with a one-line error.

    Parameters
    ----------
    ds : Dataset
        The dataset.
    source : str
        Names it in errors.
    state_dim : int or None
        The task's state width, which the dataset's must match.
    n_inputs : int or None
        The task's input width, which the dataset's must match.

    Raises
    ------
    DadbenchError
        The first problem found.
    """
    for name in ("states", "obs"):
        a = getattr(ds, name)
        if a.ndim != 3:
            raise DadbenchError(
                f"{source}: array {name!r} has shape {a.shape}, expected (K, T, d): fix the file"
            )
        if not np.all(np.isfinite(a)):
            raise DadbenchError(
                f"{source}: array {name!r} contains NaN or inf: remove or repair those "
                "trajectories"
            )
        if a.size and float(np.max(np.abs(a))) > MAX_VALUE:
            raise DadbenchError(
                f"{source}: array {name!r} holds values up to {float(np.max(np.abs(a))):.3g}, "
                f"beyond +-{MAX_VALUE:g} (their squares would overflow the error metrics): "
                "rescale the data to physical units")
    if ds.states.shape != ds.obs.shape:
        raise DadbenchError(
            f"{source}: states {ds.states.shape} and obs {ds.obs.shape} differ in shape"
        )
    if ds.inputs is not None:
        K, T = ds.states.shape[:2]
        if ds.inputs.ndim != 3 or ds.inputs.shape[:2] != (K, T - 1):
            raise DadbenchError(
                f"{source}: array 'inputs' has shape {ds.inputs.shape}, expected "
                f"(K, T-1, n_u) = ({K}, {T - 1}, n_u) for states {ds.states.shape}: fix the "
                "file"
            )
        if not np.all(np.isfinite(ds.inputs)):
            raise DadbenchError(f"{source}: array 'inputs' contains NaN or inf: remove or "
                                "repair those trajectories")
    if state_dim is not None and ds.states.shape[2] != state_dim:
        raise DadbenchError(
            f"{source}: state dimension {ds.states.shape[2]} does not match the task's "
            f"{state_dim}: use the dataset with its own task"
        )
    if n_inputs is not None and ds.n_inputs != n_inputs:
        raise DadbenchError(
            f"{source}: the dataset has {ds.n_inputs} inputs but the task has {n_inputs}: "
            "use the dataset with its own task"
        )
    K, T = ds.states.shape[:2]
    if T < 3:
        raise DadbenchError(f"{source}: trajectories have {T} states, need at least 3: "
                            "use longer trajectories")
    seen: set[int] = set()
    for s in (*SPLITS, *(o for o in OPTIONAL_SPLITS if o in ds.splits)):
        idx = ds.splits[s]
        if idx.size == 0 or idx.min() < 0 or idx.max() >= K:
            raise DadbenchError(f"{source}: split {s!r} is empty or out of range 0..{K - 1}: "
                                "fix the split_* arrays")
        if seen & set(idx.tolist()) or len(set(idx.tolist())) != idx.size:
            raise DadbenchError(f"{source}: split {s!r} repeats trajectories or shares them "
                                "with another split: make the splits disjoint")
        seen |= set(idx.tolist())


class CorruptCache(DadbenchError):
    """A dataset file that fails its checksum or cannot be read.

    The cache regenerates such files with a warning; a user-supplied file is an error.

    Parameters
    ----------
    problem : str
        What is wrong.
    fix : str
        What to do, added to the message.
    """

    def __init__(self, problem: str, fix: str = "regenerate it"):
        super().__init__(f"{problem}: {fix}")
        self.problem = problem
