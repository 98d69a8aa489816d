"""Trial fits: a learner and its base regressor on tiny synthetic data before the long work.

The long work is dataset generation and fitting, so that a bad option fails at once
(how fast: ``docs/measured.md``).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from sklearn.base import clone

from dadbench.errors import DadbenchError, first_line
from dadbench.learners.base import Learner
from dadbench.model.regressors import base_name, make_regressor


def validate_learner(est, learner: str) -> None:
    """Check the learner's declared parameter constraints (:meth:`Learner._validate_params`).

    The error is one line naming the learner and the fix. A plugin that does not subclass
    :class:`Learner` is checked by its trial fit only.

    Parameters
    ----------
    est : Learner
        The learner instance.
    learner : str
        Its name, for the message.

    Raises
    ------
    DadbenchError
        A parameter outside its constraints.
    """
    if not isinstance(est, Learner):
        return
    try:
        est._validate_params()
    except (DadbenchError, ValueError, TypeError) as exc:
        raise DadbenchError(f"learner {learner!r}: {exc}: check the --param values "
                            "(and --iterations)") from None


#: Rows of the synthetic trial fit with which :func:`check_base` tests a base regressor.
TRIAL_ROWS = 256
#: Batch sizes whose predictions the trial fits check: one row, a few, all of them.
PREDICT_ROWS = (1, 4, 7, TRIAL_ROWS)


def check_base(base: Any, params: dict | None, *, state_dim: int, n_inputs: int = 0,
               seed: int = 0) -> None:
    """Build the base regressor and fit it on a small synthetic problem.

    A bad ``--base`` / ``--base-param`` then fails *before* the long work.

    Parameters
    ----------
    base : str or estimator
        The base regressor.
    params : dict or None
        Its parameters.
    state_dim : int
        State width d of the task.
    n_inputs : int
        Input width n_u of the task.
    seed : int
        The regressor's ``random_state``.

    Raises
    ------
    DadbenchError
        Naming the regressor and what it rejected.
    """
    name = base_name(base)
    reg = make_regressor(base, params, random_state=int(seed))
    rng = np.random.default_rng(0)
    X = rng.standard_normal((TRIAL_ROWS, state_dim + n_inputs))  # [x, u]
    Y = 0.9 * X[:, :state_dim] + 0.1 * rng.standard_normal((TRIAL_ROWS, state_dim))
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            reg.fit(X, Y)
            # several batch sizes: a predict that returns a fixed number of rows passes one
            preds = [(n, np.asarray(reg.predict(X[:n]), dtype=np.float64))
                     for n in PREDICT_ROWS]
    except DadbenchError as exc:
        raise DadbenchError(f"base regressor {name!r}: {exc}: check the --base-param "
                            "values") from None
    except Exception as exc:  # sklearn's InvalidParameterError, TypeError, ValueError, ...
        first = first_line(exc, "")
        raise DadbenchError(
            f"base regressor {name!r} with parameters {dict(params or {})} fails a trial fit "
            f"({type(exc).__name__}: {first}): check --base and the --base-param values"
        ) from None
    for n, P in preds:  # exactly (n, d): a (d, n) of the same size would be reshaped
        if P.shape != (n, state_dim) and not (state_dim == 1 and P.shape == (n,)):
            raise DadbenchError(
                f"base regressor {name!r}: predict returned shape {P.shape} for {n} inputs "
                f"of dimension {state_dim + n_inputs}, expected ({n}, {state_dim}): use a "
                "multi-output regressor that predicts one row per input"
            )


def trial_trajectories(K: int, T: int, d: int, *, seed: int = 0) -> np.ndarray:
    """Smooth, stable synthetic trajectories for trial fits.

    A damped rotation of each pair of channels plus a little noise.

    Parameters
    ----------
    K : int
        Trajectories.
    T : int
        Length.
    d : int
        State width.
    seed : int
        Seeds the start states and the noise.

    Returns
    -------
    (K, T, d) array
    """
    rng = np.random.default_rng(seed)
    A = 0.95 * np.eye(d)
    for i in range(0, d - 1, 2):
        c, s_ = np.cos(0.3), np.sin(0.3)
        A[i:i + 2, i:i + 2] = 0.95 * np.array([[c, -s_], [s_, c]])
    X = np.empty((K, T, d))
    X[:, 0] = rng.uniform(-1.0, 1.0, size=(K, d))
    for t in range(1, T):
        X[:, t] = X[:, t - 1] @ A.T + 0.01 * rng.standard_normal((K, d))
    return X


def trial_inputs(K: int, T: int, n_u: int, *, seed: int = 0) -> np.ndarray | None:
    """Random synthetic inputs for trial fits, or None when n_u = 0.

    Parameters
    ----------
    K : int
        Trajectories.
    T : int
        Length of the trajectories (the inputs have T-1 steps).
    n_u : int
        Input width.
    seed : int
        Seeds the draw.

    Returns
    -------
    (K, T-1, n_u) array or None
    """
    if n_u == 0:
        return None
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(K, T - 1, n_u))


def check_learner(est, name: str, *, steps: int, state_dim: int, n_inputs: int = 0) -> None:
    """Fit a copy of the learner, with its :meth:`~Learner.trial_params`, on small data.

    One iteration, no tuning, a small base, on small synthetic trajectories
    (:func:`trial_trajectories`), so that a parameter only the fit reads fails before the
    long work.

    Parameters
    ----------
    est : Learner
        The learner (not changed; a clone is fit).
    name : str
        Its name, for messages.
    steps : int
        The task's trajectory length (the trial data's is clipped to 3..30).
    state_dim : int
        State width d.
    n_inputs : int
        Input width n_u.

    Raises
    ------
    DadbenchError
        The fit fails, or its model predicts the wrong shape.
    """
    trial = clone(est)
    if isinstance(trial, Learner):
        trial.set_params(**trial.trial_params(trial.get_params(deep=False)))
    T = max(3, min(int(steps), 30))
    train = trial_trajectories(8, T, state_dim, seed=1)
    val = trial_trajectories(4, T, state_dim, seed=2)
    inputs = {}
    if n_inputs:
        inputs = {"train_inputs": trial_inputs(8, T, n_inputs, seed=3),
                  "val_inputs": trial_inputs(4, T, n_inputs, seed=4)}
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            trial.fit(train, val, **inputs)
    except DadbenchError as exc:
        raise DadbenchError(f"learner {name!r}: {exc}: check the --param values") from None
    except Exception as exc:
        first = first_line(exc, "")
        raise DadbenchError(
            f"learner {name!r} fails a trial fit on synthetic trajectories "
            f"({type(exc).__name__}: {first}): check the --param values"
        ) from None
    check_prediction_shape(trial, name, train, inputs.get("train_inputs"))


def check_prediction_shape(model, name: str, trajs: np.ndarray,
                           inputs: np.ndarray | None = None) -> None:
    """Straight after a trial fit: ``model.predict`` of n states (n, d) must give (n, d).

    Checked for several n, so that a model predicting another shape fails here, before the
    data are made, not in the scoring after the long fit.

    Parameters
    ----------
    model : DynamicsModel or alike
        The trial fit's model.
    name : str
        The learner's name, for messages.
    trajs : (K, T, d) array
        Trial trajectories (their states are predicted).
    inputs : (K, T-1, n_u) array or None
        Their inputs.

    Raises
    ------
    DadbenchError
        A prediction that fails or has another shape.
    """
    d = trajs.shape[-1]
    X = trajs[:, :-1].reshape(-1, d)
    U = None if inputs is None else inputs.reshape(-1, inputs.shape[-1])
    for n in PREDICT_ROWS:
        n = min(n, len(X))
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                P = model.predict(X[:n]) if U is None else model.predict(X[:n], U[:n])
            shape = np.shape(P)
        except DadbenchError as exc:
            raise DadbenchError(f"learner {name!r}: {exc}: check --base and the --param "
                                "values") from None
        except Exception as exc:
            shape = f"an error ({type(exc).__name__}: {first_line(exc, '')})"
        if shape != (n, d):
            raise DadbenchError(
                f"learner {name!r} passes its trial fit, then predicts {shape} for {n} "
                f"states of dimension {d}, not ({n}, {d}): use a base regressor whose "
                "predict returns one row of the state's width per input")
