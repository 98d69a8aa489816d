"""Bring your own model: :func:`evaluate` scores it on a task and returns its run record.

It takes what a researcher has in a notebook:

* a scikit-learn regressor (any object with ``fit``/``predict``; cloned, then fit on the
  task's training pairs ``[x_t, u_t] -> x_{t+1}`` as the ``single-step`` learner's base);
* a dadbench learner, as an instance (``DaD(base=MyRegressor())``) or a registered name;
* a plain one-step function ``f(x, u) -> x_next`` (used as it is, nothing is fit).

Every case goes through :func:`dadbench.results.running.runner.run_experiment`, the code of
``dadbench run`` and of every sweep cell, so the record is the CLI's: same data for the
seed, same metrics, same schema. Pass ``out_dir="results/runs"`` (the default runs
folder, :data:`dadbench.paths.RUNS_DIR`) and ``dadbench leaderboard`` lists it.
"""

from __future__ import annotations

import hashlib
import inspect
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin

from dadbench.errors import DadbenchError
from dadbench.learners import Learner
from dadbench.results.records import RunRecord, config_hash, write_record
from dadbench.results.running.runner import run_experiment
from dadbench.tasks.task import get_task

__all__ = ["OneStepFunction", "evaluate"]


class OneStepFunction(RegressorMixin, BaseEstimator):
    """A fixed one-step model ``f(x, u) -> x_next`` as a base regressor (``fit`` learns nothing).

    ``f`` gets a batch ``x`` (n, d) and ``u`` (n, n_u), or ``u = None`` on an autonomous
    task; a function written for one state (d,) is called row by row.

    Parameters
    ----------
    function : callable
        The model ``f(x, u) -> x_next``.
    state_dim : int
        d: the first d columns of the regressor input are ``x``, the rest ``u``.
    """

    def __init__(self, function=None, *, state_dim: int = 1):
        self.function = function
        self.state_dim = state_dim

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    def fit(self, X, Y=None):
        """Nothing to learn; checks that ``function`` is callable.

        Parameters
        ----------
        X : array
            Ignored.
        Y : array or None
            Ignored.

        Returns
        -------
        OneStepFunction
            self.

        Raises
        ------
        DadbenchError
            ``function`` is not callable.
        """
        if not callable(self.function):
            raise DadbenchError(f"evaluate: {self.function!r} is not callable: pass a "
                                "function f(x, u) -> x_next")
        self.n_features_in_ = np.shape(X)[1]
        return self

    def _call(self, x, u):
        return np.asarray(self.function(x, u), dtype=np.float64)

    def predict(self, X):
        """Next states for regressor inputs ``[x, u]``.

        Parameters
        ----------
        X : (n, d + n_u) array
            Regressor inputs.

        Returns
        -------
        (n, d) array

        Raises
        ------
        DadbenchError
            ``f`` returns another shape per state.
        """
        X = np.asarray(X, dtype=np.float64)
        d = int(self.state_dim)
        x, u = X[:, :d], (X[:, d:] if X.shape[1] > d else None)
        try:
            out = self._call(x, u)
            if out.shape == x.shape:
                return out
        except Exception:  # noqa: BLE001 - a per-state function; retried row by row
            pass
        rows = [self._call(x[i], None if u is None else u[i]) for i in range(len(x))]
        out = np.asarray(rows, dtype=np.float64).reshape(len(x), -1)
        if out.shape != x.shape:
            raise DadbenchError(f"evaluate: f(x, u) returned {out.shape[1:]} per state, "
                                f"expected ({d},): return the next state")
        return out


def _simple(v) -> bool:
    if isinstance(v, list | tuple):
        return all(_simple(x) for x in v)
    return v is None or isinstance(v, str | int | float | bool)


def evaluate(model_or_learner: Any, task: Any, *, seed: int = 0,
             trajectories: int | None = None, out_dir: str | Path | None = None,
             cache: str | Path | None = None) -> RunRecord:
    """Score a model on ``task`` and return its run record (the CLI's).

    Parameters
    ----------
    model_or_learner : regressor, Learner, str or callable
        A regressor, a learner instance or name, or a function ``f(x, u)``; see the
        module docstring.
    task : str, Path or Task
        A task id / name (``"pendulum"``), a TOML path, or a Task.
    seed : int
        Seeds the dataset (and the learner).
    trajectories : int, optional
        Dataset size (default: the task's).
    out_dir : str or Path, optional
        Write the record there (``"results/runs"`` for the leaderboard); ``None``: don't.
    cache : str or Path, optional
        The dataset cache folder.

    Returns
    -------
    RunRecord
        ``record["metrics"]["test"]["nrmse_pct"]`` is the headline test error.

    Raises
    ------
    DadbenchError
        An object that is none of the above.
    """
    m = model_or_learner
    common = {"seed": seed, "trajectories": trajectories, "cache": cache}
    if isinstance(m, str | Learner):
        return run_experiment(task, m, **common, out_dir=out_dir)
    if callable(getattr(m, "fit", None)) and callable(getattr(m, "predict", None)):
        bp = ({k: v for k, v in m.get_params(deep=False).items() if _simple(v)}
              if hasattr(m, "get_params") else None)
        return run_experiment(task, "single-step", base=m, base_params=bp, **common,
                              out_dir=out_dir)
    if callable(m):
        return _evaluate_function(m, task, common, out_dir)
    raise DadbenchError(f"evaluate: cannot score {type(m).__name__}: pass a regressor "
                        "(fit/predict), a dadbench learner or a function f(x, u) -> x_next")


def _evaluate_function(f, task, common: dict, out_dir) -> RunRecord:
    """A fixed function through the single-step learner.

    Its record names the function (``module:qualname``) as the base, so that two
    functions never share a record.
    """
    from_task = get_task(task)
    base = OneStepFunction(f, state_dim=from_task.state_dim)
    rec = run_experiment(from_task, "single-step", base=base, **common, out_dir=None)
    name = f"{getattr(f, '__module__', None) or 'function'}:" \
           f"{getattr(f, '__qualname__', type(f).__name__)}"
    rec["config"]["base"] = name.replace("<", "").replace(">", "")
    rec["config"]["base_params"] = {"source_lines": _source_hash(f)}
    rec["config_hash"] = config_hash(rec["config"])
    if out_dir is not None:
        rec["path"] = str(write_record(rec, out_dir))
    return rec


def _source_hash(f) -> str | None:
    """A short hash of the function's source (two versions of a function differ)."""
    try:
        src = inspect.getsource(f)
    except (OSError, TypeError):
        return None
    return hashlib.sha256(src.encode()).hexdigest()[:12]
