"""Minari export: a dadbench dataset as a Minari (Farama) offline dataset.

``dadbench generate --format minari --out DIR`` writes one Minari episode per trajectory
(every split), under the Minari datasets root ``DIR`` (what ``MINARI_DATASETS_PATH``
names when reading it back):

* ``observations`` (T, d): the noisy observations the learners see;
* ``actions`` (T-1, n_u): the recorded exogenous inputs (width 0 on an autonomous task);
* ``infos["state"]`` (T, d): the clean simulator states the metrics score against;
* ``rewards`` 0, ``terminations`` False, ``truncations`` True at the last step (a
  trajectory ends because the recording does);
* the dataset's metadata: ``dadbench_splits`` (JSON: split name -> trajectory indices,
  i.e. episode ids), ``dadbench_task`` (``Task.describe()``, JSON), ``dadbench_seed``,
  ``dadbench_hash`` and ``dadbench_meta`` (the dataset's provenance, JSON).

Minari is an optional extra (``pip install "dadbench[minari]"``)::

    MINARI_DATASETS_PATH=DIR python -c "import minari; minari.load_dataset('dadbench/pendulum/seed0-v0')"
"""

from __future__ import annotations

import json
import os
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from gymnasium import spaces

from dadbench.data.dataset import Dataset
from dadbench.data.generate import generate
from dadbench.errors import DadbenchError
from dadbench.fileio import output_dir, to_jsonable
from dadbench.tasks.ids import task_name, task_version

INSTALL_HINT = 'pip install "dadbench[minari]"'


def _minari():
    # lazy: minari is an optional extra, and the rest of dadbench works without it
    try:
        import minari
        from minari.data_collector import EpisodeBuffer
    except ImportError:
        raise DadbenchError(f"--format minari needs the minari package: {INSTALL_HINT}") \
            from None
    try:  # minari's HDF5 storage, its [hdf5] extra: a bare `pip install minari` lacks it
        import h5py  # noqa: F401
    except ImportError:
        raise DadbenchError("--format minari needs minari's HDF5 storage (h5py is not "
                            f"installed): {INSTALL_HINT}") from None
    return minari, EpisodeBuffer


def dataset_id(task_id: str, seed: int) -> str:
    """``dadbench/<task name>/seed<seed>-v<task version>``.

    Minari's ``namespace/env_name/dataset_name-vN`` syntax (``pendulum-v0``, seed 3 ->
    ``dadbench/pendulum/seed3-v0``).

    Parameters
    ----------
    task_id : str
        The task id.
    seed : int
        The dataset seed.

    Returns
    -------
    str
    """
    return f"dadbench/{task_name(task_id)}/seed{int(seed)}-v{task_version(task_id)}"


@contextmanager
def _datasets_root(root: Path):
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def generate_minari(task, root: str | Path, *, seed: int = 0,
                    trajectories: int | None = None) -> str:
    """``dadbench generate --format minari``: generate ``task``'s dataset and export it.

    It goes under the Minari datasets root ``root``. Minari, the dataset id and the folder
    are checked before the long work.

    Parameters
    ----------
    task : Task
        The task.
    root : str or Path
        The Minari datasets root.
    seed : int
        The dataset seed.
    trajectories : int or None
        Overrides the task's trajectory count.

    Returns
    -------
    str
        The line the command prints.

    Raises
    ------
    DadbenchError
        Minari is missing, or a dataset of that id exists there already.
    """
    _minari()
    root = Path(root)
    did = dataset_id(task.id, seed)
    if (root / did).exists():
        raise DadbenchError(f"Minari dataset {did!r} exists already in {root}: remove "
                            f"{root / did} or choose another --out")
    with output_dir(root):
        ds = generate(task, seed=seed, trajectories=trajectories)
        did, folder = export_minari(ds, task, root, seed=seed)
    return (f"wrote Minari dataset {did!r} to {folder}: {ds.shape[0]} episodes x "
            f"{ds.shape[1]} observations x {ds.shape[2]} channels, dadbench hash {ds.hash}; "
            f"read it with MINARI_DATASETS_PATH={root} and minari.load_dataset({did!r})")


def export_minari(ds: Dataset, task, root: str | Path, *, seed: int) -> tuple[str, Path]:
    """Write ``ds`` (of ``task``) as a Minari dataset under the datasets root ``root``.

    Parameters
    ----------
    ds : Dataset
        The dataset.
    task : Task
        Its task.
    root : str or Path
        The Minari datasets root.
    seed : int
        The dataset seed.

    Returns
    -------
    dataset_id : str
    folder : Path

    Raises
    ------
    DadbenchError
        Minari is missing, or a dataset of that id exists there already.
    """
    minari, EpisodeBuffer = _minari()
    root = Path(root)
    did = dataset_id(task.id, seed)
    folder = root / did
    if folder.exists():
        raise DadbenchError(f"Minari dataset {did!r} exists already in {root}: remove "
                            f"{folder} or choose another --out")
    K, T, d = ds.obs.shape
    U = ds.inputs if ds.inputs is not None else np.zeros((K, T - 1, 0))
    obs_space = spaces.Box(-np.inf, np.inf, shape=(d,), dtype=np.float64)
    act_space = spaces.Box(-np.inf, np.inf, shape=(U.shape[-1],), dtype=np.float64)
    buffers = [EpisodeBuffer(id=k, seed=None, observations=ds.obs[k].copy(),
                             actions=U[k].copy(), rewards=[0.0] * (T - 1),
                             terminations=[False] * (T - 1),
                             truncations=[False] * (T - 2) + [True],
                             infos={"state": ds.states[k].copy()})
               for k in range(K)]
    splits = {k: [int(i) for i in v] for k, v in ds.splits.items()}
    with _datasets_root(root), warnings.catch_warnings():
        # Minari warns about what a simulated dataset has no use for (an env spec, an
        # evaluation env, a code permalink, an email)
        warnings.simplefilter("ignore", UserWarning)
        minari.create_dataset_from_buffers(
            dataset_id=did, buffer=buffers, observation_space=obs_space,
            action_space=act_space, algorithm_name="dadbench generate", author="dadbench",
            description=f"dadbench task {task.id}, seed {seed}: {K} trajectories of {T} "
                        f"states; observations are noisy, infos['state'] the clean states; "
                        "the train/val/test split is in the metadata (dadbench_splits)")
        out = minari.load_dataset(did)
        out.storage.update_metadata({
            "dadbench_splits": json.dumps(splits),
            "dadbench_task": json.dumps(to_jsonable(task.describe()), sort_keys=True),
            "dadbench_seed": int(seed), "dadbench_hash": ds.hash,
            "dadbench_meta": json.dumps(to_jsonable(ds.meta), sort_keys=True)})
    return did, folder
