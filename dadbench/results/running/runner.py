"""One benchmark run: task -> dataset -> learner -> metrics -> record.

:func:`run_experiment` is the single implementation behind ``dadbench run``, every sweep
cell and (through :func:`run_many`) ``dadbench record``. It fits the requested learner,
obtains the single-step baseline *on the same data* (DaD's iterate 0 when the learner is
DaD, so it is not fit twice), scores both on the held-out test trajectories against the
clean simulator states, and writes one JSON record atomically
(:func:`dadbench.results.records.build_record`).
"""

from __future__ import annotations

import contextlib
import inspect
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import clone

from dadbench.budget import check_dataset_budget, check_seed
from dadbench.control import control_config
from dadbench.data.cache import load_or_generate
from dadbench.data.dataset import load_dataset, split_sizes, validate_dataset
from dadbench.errors import DadbenchError
from dadbench.fileio import output_dir, writable_dir
from dadbench.learners import SingleStep, get_learner_class, make_learner
from dadbench.learners.trial import check_base, check_learner, validate_learner
from dadbench.model.metrics import evaluate
from dadbench.paths import CACHE_FLAG, explicit_cache_dir
from dadbench.results.records import (
    RUNS_DIR,
    RunContext,
    RunRecord,
    build_record,
    check_record_name,
    write_record,
)
from dadbench.results.running.config import learner_spec, run_config
from dadbench.results.running.scorers import SCORERS, Scorer, channel_names
from dadbench.tasks.task import get_task


def preflight(task, learner, *, seed: Any, trajectories: Any = None,
              iterations: Any = None, base: Any = "rff", base_params: dict | None = None,
              learner_params: dict | None = None):
    """Check a run's whole configuration before any long work (data, fitting).

    Parameters
    ----------
    task : Task
        The task.
    learner : str or Learner
        A registered learner name, or an unfitted learner instance (its registered name
        and its parameters define the run, :func:`learner_spec`; it is cloned, not fitted
        in place).
    seed : int
        Seeds the dataset and the learner.
    trajectories : int, optional
        The dataset's trajectory count (default: the task's).
    iterations : int, optional
        An iterative learner's iterations (default: the learner's).
    base : str or estimator
        A learner name's base regressor: a name, an import path or an object (an
        instance carries its own).
    base_params : dict, optional
        The base regressor's parameters.
    learner_params : dict, optional
        The learner's parameters (``--param``).

    Returns
    -------
    Learner
        The unfitted learner to fit (an instance is cloned, never fitted in place).

    Raises
    ------
    DadbenchError
        Any problem, in one line.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or int(seed) < 0:
        raise DadbenchError(f"seed must be a non-negative integer, got {seed!r}: pass e.g. "
                            "--seed 0")
    check_seed(seed)  # above 2**32 - 1 a tree base would blame its random_state
    if trajectories is not None and (isinstance(trajectories, bool) or not isinstance(
            trajectories, int | np.integer) or int(trajectories) < 3):
        raise DadbenchError(f"trajectories must be an integer >= 3, got {trajectories!r}: "
                            "pass e.g. -k 100")
    if iterations is not None and (isinstance(iterations, bool) or not isinstance(
            iterations, int | np.integer) or int(iterations) < 0):
        raise DadbenchError(f"iterations must be an integer >= 0, got {iterations!r}: "
                            "pass e.g. -n 10")
    proto = None if isinstance(learner, str) else learner
    learner, base, base_params, learner_params = learner_spec(
        learner, base=base, base_params=base_params, learner_params=learner_params)
    config = run_config(task, learner, seed=seed, trajectories=trajectories,
                        iterations=iterations, base=base, base_params=base_params,
                        learner_params=learner_params)
    check_record_name(config)  # a record too long to name fails now, not after the run
    check_dataset_budget(task, config["trajectories"])  # memory and work, before any
    split_sizes(config["trajectories"], task.spec.split)
    _check_integral(get_learner_class(learner), learner, config["learner_params"])
    params = dict(config["learner_params"], base=base, base_params=config["base_params"],
                  random_state=int(seed))
    est = make_learner(learner, **params) if proto is None else clone(proto).set_params(**params)
    validate_learner(est, learner)
    if task.n_inputs and "train_inputs" not in inspect.signature(est.fit).parameters:
        raise DadbenchError(f"learner {learner!r} takes no exogenous inputs "
                            f"(fit(train, val, *, train_inputs=, val_inputs=)), and task "
                            f"{task.id} is controlled (n_u = {task.n_inputs}): choose an "
                            "autonomous task or a learner that takes inputs")
    check_base(base, config["base_params"], state_dim=task.state_dim, n_inputs=task.n_inputs,
               seed=int(seed))
    check_learner(est, learner, steps=task.spec.simulation.steps, state_dim=task.state_dim,
                  n_inputs=task.n_inputs)
    return est


def _check_integral(cls, learner: str, params: dict) -> None:
    """Refuse a fractional value for a parameter whose default is an integer.

    (``--param iterations=2.5`` was silently run as 2.)
    """
    defaults = cls().get_params(deep=False)
    for k, v in params.items():
        d = defaults.get(k)
        if isinstance(d, int) and not isinstance(d, bool) and isinstance(v, float) \
                and not v.is_integer():
            raise DadbenchError(f"learner {learner!r}: parameter {k} takes an integer, got "
                                f"{v!r}: check the --param values, e.g. {k}={int(v)}")


def check_supplied_dataset(task, dataset, *, source: str = "dataset") -> None:
    """Validate a user-supplied dataset against ``task``.

    Checks its shape, channel names, inputs and finiteness.

    Parameters
    ----------
    task : Task
        The task.
    dataset : Dataset
        The supplied dataset.
    source : str
        Where it came from, for the error message.

    Raises
    ------
    DadbenchError
        The dataset does not fit the task.
    """
    validate_dataset(dataset, source=source, n_inputs=task.n_inputs,
                     state_dim=task.state_dim if task.fixed_dim else None)
    own = task.channels_of(dataset.states.shape[2])  # [pca] variance: the data chose it
    names = dataset.meta.get("channels")
    if own is None or (names is not None and list(names) != own):
        raise DadbenchError(
            f"{source}: channels {list(names or [])} differ from task {task.id}'s "
            f"{own or task.channel_names}: use the dataset with its own task"
        )


def load_supplied_dataset(path: str | Path | None, *, trajectories: int | None = None):
    """The dataset file of ``dadbench run --dataset`` (``None`` without one).

    A file fixes the trajectories, so ``trajectories`` must be ``None``.

    Parameters
    ----------
    path : str or Path or None
        The dataset file.
    trajectories : int, optional
        Must be ``None`` with a file.

    Returns
    -------
    Dataset or None

    Raises
    ------
    DadbenchError
        Both a file and ``trajectories``, or an unreadable file.
    """
    if path is None:
        return None
    if trajectories is not None:
        raise DadbenchError("--trajectories cannot be combined with --dataset (the "
                            "dataset fixes the trajectories): drop one of them")
    return load_dataset(path)


def run_experiment(task_ref, learner, *, seed: int = 0, trajectories: int | None = None,
                   iterations: int | None = None, base: Any = "rff",
                   base_params: dict | None = None, learner_params: dict | None = None,
                   out_dir: str | Path | None = RUNS_DIR, cache: str | Path | None = None,
                   dataset=None, dataset_source: str | None = None,
                   scorers: Sequence[Scorer] | None = None, control: bool = False,
                   command: str | None = None, progress=None, on_iteration=None,
                   on_fitted=None) -> RunRecord:
    """Run one learner on one task and seed; return (and write) its record.

    Every input is checked (:func:`preflight`) before the dataset is generated or the
    learner fit, so a bad option fails in about a second, not after the long work. The
    ``out_dir`` folder and an explicit cache folder (``cache`` or ``DADBENCH_CACHE``) must
    be writable; a folder this run created is removed again if the run fails or is
    interrupted before it wrote anything there.

    Parameters
    ----------
    task_ref : str or Task
        A task id, a task file, or a loaded task.
    learner : str or Learner
        A registered learner name, or an unfitted learner instance (its registered name
        and its parameters define the run, :func:`learner_spec`; it is cloned, not fitted
        in place).
    seed : int
        Seeds the dataset and the learner.
    trajectories : int, optional
        The dataset's trajectory count (default: the task's).
    iterations : int, optional
        An iterative learner's iterations (default: the learner's).
    base : str or estimator
        A learner name's base regressor: a name, an import path or an object (an
        instance carries its own).
    base_params : dict, optional
        The base regressor's parameters.
    learner_params : dict, optional
        The learner's parameters (``--param``).
    out_dir : str or Path, optional
        Where the JSON record is written; ``None`` writes nothing.
    cache : str or Path, optional
        The dataset cache (default: ``DADBENCH_CACHE`` or the user cache).
    dataset : Dataset, optional
        Use this dataset instead of the cached / generated one (a sweep passes the
        generated one). It is validated against the task (state dimension, channel
        names, finite values).
    dataset_source : str, optional
        The file ``dataset`` was loaded from (``dadbench run --dataset``). Its hash and
        trajectory count then join the config, so the record never collides with those
        of generated data.
    scorers : list of Scorer, optional
        The extra scores to add (:mod:`dadbench.results.running.scorers`); default: every
        registered scorer that applies to the run.
    control : bool
        Also score the fitted model as a controller in the true system (the ``control``
        scorer: the record's ``control``, which holds its own settings and version). The
        config is unchanged: the record is the same sweep cell's, with the score added.
    command : str, optional
        The command line, kept in the record.
    progress : optional
        A progress reporter (:mod:`dadbench.progress`).
    on_iteration : callable, optional
        Passed to ``fit`` when the learner accepts it (DaD): ``on_iteration(it, model)``.
    on_fitted : callable, optional
        Called as ``on_fitted(task=, dataset=, learner=, baseline=)`` once the learner and
        its single-step baseline are fit (e.g. to record them); the record is unchanged.

    Returns
    -------
    RunRecord
        The record (with its ``path`` when it was written).
    """
    with contextlib.ExitStack() as stack:
        if out_dir is not None:
            stack.enter_context(output_dir(out_dir))
        explicit = explicit_cache_dir(cache)
        if explicit is not None and dataset is None:
            stack.enter_context(output_dir(explicit, flag=CACHE_FLAG))
        t_start = time.perf_counter()
        task = get_task(task_ref)
        opts = {"seed": seed, "trajectories": trajectories, "iterations": iterations,
                "base": base, "base_params": base_params, "learner_params": learner_params}
        est = preflight(task, learner, **opts)
        name, base, opts["base_params"], opts["learner_params"] = learner_spec(
            learner, base=base, base_params=base_params, learner_params=learner_params)
        config = run_config(task, name, **dict(opts, base=base))
        if control:  # a task without inputs or [cost] fails here, before the long work
            control_config(task)
        if dataset is not None:
            check_supplied_dataset(task, dataset, source=dataset_source or "dataset")
            if dataset_source is not None:  # a user's file: its content defines the run
                config["trajectories"] = int(dataset.shape[0])
                config["dataset_hash"] = dataset.hash
        if out_dir is not None:
            writable_dir(Path(out_dir))  # fail before the long work, not after it
        t0 = time.perf_counter()
        if dataset is None:
            if progress:
                progress.message(f"dataset: {task.id}, seed {seed}, "
                                 f"{config['trajectories']} trajectories")
            ds, cache_info = load_or_generate(task, seed=seed,
                                              trajectories=config["trajectories"],
                                              cache=cache, progress=progress)
        else:
            ds, cache_info = dataset, {"cache_hit": None, "cache_path": None,
                                       "supplied": dataset_source or True}
        t_data = time.perf_counter() - t0
        train, val = ds.part("train"), ds.part("val")
        test_clean = ds.part("test", clean=True)
        U_train, U_val, U_test = (ds.part_inputs(s) for s in ("train", "val", "test"))
        fit_inputs = {} if ds.inputs is None else {"train_inputs": U_train,
                                                   "val_inputs": U_val}

        if progress:
            progress.message(f"fitting {name} (base {config['base']})")
        t0 = time.perf_counter()
        hooks = {}
        if on_iteration is not None and "on_iteration" in inspect.signature(
                est.fit).parameters:
            hooks["on_iteration"] = on_iteration
        est.fit(train, val, progress=progress, **fit_inputs, **hooks)
        t_fit = time.perf_counter() - t0

        t0 = time.perf_counter()
        baseline_model, baseline_src = single_step_baseline(
            est, train, val, fit_inputs, base=base, base_params=config["base_params"],
            seed=seed)
        t_base = time.perf_counter() - t0
        if on_fitted is not None:
            on_fitted(task=task, dataset=ds, learner=est, baseline=baseline_model)

        names = channel_names(task, ds)
        m_test = evaluate(est, test_clean, inputs=U_test, channel_names=names)
        m_base = evaluate(baseline_model, test_clean, inputs=U_test, channel_names=names)
        m_val = evaluate(est, val, inputs=U_val, channel_names=names)
        example = example_rollout(est, baseline_model, test_clean, U_test)
        options = {"control": bool(control), "base": base, "est": est}
        extras: dict[str, Any] = {}
        for scorer in (SCORERS.get(n) for n in SCORERS.names()) if scorers is None \
                else scorers:
            if scorer.applies(task, ds, options=options):
                extras.update(scorer.score(est, baseline_model, ds, task, seed=seed,
                                           progress=progress))
        record = build_record(RunContext(
            config=config, est=est, learner=name, task=_described(task, names), dataset=ds,
            cache_info=cache_info, test=m_test, val=m_val, baseline=m_base,
            baseline_source=baseline_src, example_rollout=example, extras=extras,
            command=command), timings={
                "dataset_seconds": t_data, "fit_seconds": t_fit, "baseline_seconds": t_base,
                "wall_seconds": time.perf_counter() - t_start})
        if out_dir is not None:
            record["path"] = str(write_record(record, out_dir))
        return record


def _described(task, names: list[str]) -> dict:
    """The record's task entry: with the dimension the data chose (``[pca] variance``)."""
    out = task.describe()
    if not task.fixed_dim:
        out.update(state_dim=len(names), channels=list(names))
    return out


def single_step_baseline(est, train, val, fit_inputs: dict, *, base: Any,
                         base_params: dict, seed: int):
    """The single-step model to compare ``est`` with, and where it comes from.

    On the same data, with the same base and tuning: the learner itself (single-step),
    its iterate 0 (DaD: not fit twice), or a separate fit.

    Parameters
    ----------
    est : Learner
        The fitted learner.
    train : ndarray
        The training trajectories.
    val : ndarray
        The validation trajectories.
    fit_inputs : dict
        The recorded inputs for ``fit`` (a controlled task), else empty.
    base : str or estimator
        The base regressor.
    base_params : dict
        Its parameters.
    seed : int
        The separate fit's random state.

    Returns
    -------
    tuple
        ``(model, source)``; ``source`` is ``"itself"``, ``"iterate 0"`` or
        ``"separate fit"``.
    """
    if isinstance(est, SingleStep):
        return est.model_, "itself"
    if hasattr(est, "single_step_model_"):
        return est.single_step_model_, "iterate 0"
    ss = SingleStep(base=base, base_params=base_params,
                    tune=getattr(est, "tune", "one-step-cv"), random_state=int(seed))
    return ss.fit(train, val, **fit_inputs).model_, "separate fit"


def example_rollout(model, baseline, test_clean, test_inputs=None, *, index: int = 0) -> dict:
    """Test trajectory ``index`` as the leaderboard's example-rollout figure draws it.

    Parameters
    ----------
    model : DynamicsModel
        The learned model.
    baseline : DynamicsModel
        Its single-step baseline.
    test_clean : (n, T, d) array
        The clean test states.
    test_inputs : (n, T-1, n_u) array, optional
        The replayed inputs of a controlled task.
    index : int
        The test trajectory.

    Returns
    -------
    dict
        The truth, the model's and the baseline's rollouts (T, d), and the replayed
        inputs (T-1, n_u) of a controlled task, rounded to 6 significant digits.
    """
    truth = test_clean[index : index + 1]
    U = None if test_inputs is None else test_inputs[index : index + 1]

    def r(a):
        return [[float(f"{v:.6g}") for v in row] for row in a]

    out = {"test_index": int(index), "truth": r(truth[0]),
           "pred": r(model.simulate(truth, U).states[0]),
           "baseline_pred": r(baseline.simulate(truth, U).states[0])}
    if U is not None:
        out["inputs"] = r(U[0])
    return out


def n_test_trajectories(task, trajectories: int | None = None) -> int:
    """Size of the test split of ``task``'s dataset with ``trajectories`` trajectories.

    The split sizes follow from the trajectory count alone (not from the seed), so this
    is known before any data is generated.

    Parameters
    ----------
    task : Task
        The task.
    trajectories : int, optional
        The dataset's trajectory count (default: the task's).

    Returns
    -------
    int
    """
    K = int(trajectories or task.spec.simulation.trajectories)
    return split_sizes(K, task.spec.split)["test"]


def run_many(task_ref, learners: Sequence[str], *, seed: int = 0,
             trajectories: int | None = None, iterations: int | None = None,
             base: Any = "rff", base_params: dict | None = None,
             learner_params: dict | None = None, hooks: Sequence[Mapping] | None = None,
             ready=None, **kwargs) -> list[RunRecord]:
    """Run several learners on one task and seed (the same dataset), one after the other.

    Every learner's options are checked (:func:`preflight`) before the first dataset is
    generated or the first learner fit.

    Parameters
    ----------
    task_ref : str or Task
        A task id, a task file, or a loaded task.
    learners : sequence of str
        Registered learner names (a name may repeat).
    seed : int
        Seeds the dataset and the learner.
    trajectories : int, optional
        The dataset's trajectory count (default: the task's).
    iterations : int, optional
        An iterative learner's iterations (default: the learner's).
    base : str or estimator
        The base regressor: a name, an import path or an object.
    base_params : dict, optional
        The base regressor's parameters.
    learner_params : dict, optional
        The learner's parameters (``--param``).
    hooks : sequence of mapping, optional
        One mapping per learner of :func:`run_experiment` hooks (``on_iteration``,
        ``on_fitted``) for that learner's run.
    ready : callable, optional
        Called as ``ready(task)`` once every learner passed its checks, before the long
        work: the caller's own last checks (an output path, say).
    **kwargs
        The other :func:`run_experiment` arguments (``out_dir``, ``cache``, ...).

    Returns
    -------
    list of RunRecord
        One per learner, in order.
    """
    task = get_task(task_ref)
    common = {"seed": seed, "trajectories": trajectories, "iterations": iterations,
              "base": base, "base_params": base_params, "learner_params": learner_params}
    for name in learners:
        preflight(task, name, **common)
    if ready is not None:
        ready(task)
    hooks = list(hooks) if hooks is not None else [{}] * len(learners)
    return [run_experiment(task, name, **common, **kwargs, **dict(h))
            for name, h in zip(learners, hooks, strict=True)]
