"""The one multi-step rollout, batched over trajectories and shared by every learner.

Multi-step prediction feeds the model's output back as its input::

    x_hat[0] = x0;   x_hat[t+1] = model(x_hat[t])            (autonomous, n_u = 0)
    x_hat[0] = x0;   x_hat[t+1] = model(x_hat[t], u[t])      (controlled: recorded inputs)

A controlled task's exogenous inputs ``U`` (K, T-1, n_u), ``U[:, t]`` applied from ``x_t``
to ``x_{t+1}``, are *replayed*: the model predicts the states, never the inputs. The base
regressor sees ``[x, u]`` (:func:`dadbench.model.dynamics.model_input`). Autonomous data has ``inputs=None``
everywhere (an (K, T-1, 0) array is accepted and treated the same).

:func:`rollout` does this for a whole batch at once, into a preallocated buffer, and
stops a row the moment it *diverges*: leaves the model's bound box (non-finite, or beyond
``DIVERGENCE_FACTOR`` times the training data's range around its centre). A diverged row
holds its last in-bound prediction for the rest of the horizon, so scores stay finite and
comparable, and its divergence step is reported. :func:`rollout_plain` is the plain
reference used by the tests.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dadbench.arrays import as_inputs

#: A rollout diverges once a state leaves centre +/- DIVERGENCE_FACTOR * (max - min) of the
#: training data, per channel (or becomes non-finite).
DIVERGENCE_FACTOR = 10.0


@dataclass
class RolloutResult:
    """Result of a batched rollout.

    Attributes
    ----------
    states : (N, steps + 1, d)  predictions, ``states[:, 0]`` is the start
    diverged_at : (N,) int      first step that left the bound, or -1
    """

    states: np.ndarray
    diverged_at: np.ndarray

    @property
    def diverged(self) -> np.ndarray:
        """Which rollouts left the bound: (N,) bool."""
        return self.diverged_at >= 0


def data_bounds(trajs: np.ndarray, factor: float = DIVERGENCE_FACTOR) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """Bound box ``centre +/- factor * range`` of the data, per channel.

    Parameters
    ----------
    trajs : (..., d) array
        The data.
    factor : float
        Multiple of the range on each side of the centre.

    Returns
    -------
    lo, hi : (d,) arrays
    """
    flat = trajs.reshape(-1, trajs.shape[-1])
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    centre, width = (lo + hi) / 2, np.maximum(hi - lo, 1e-6)
    return centre - factor * width, centre + factor * width


def in_bounds(X: np.ndarray, bounds: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """Rows of predictions X that have not diverged: finite and inside the bound box.

    The one divergence rule of every rollout.

    Parameters
    ----------
    X : (n, d) array
        Predictions.
    bounds : (lo, hi) or None
        The bound box; ``None``: finite only.

    Returns
    -------
    (n,) bool array
    """
    ok = np.all(np.isfinite(X), axis=1)
    if bounds is not None:
        ok &= np.all((X >= bounds[0]) & (X <= bounds[1]), axis=1)
    return ok


def held_steps(diverged_at: np.ndarray, steps: int) -> np.ndarray:
    """Which of steps 1..``steps`` of each rollout only hold its last in-bound state.

    Those steps are no predictions, and no learner fits on them.

    Parameters
    ----------
    diverged_at : (...) int array
        From :class:`RolloutResult`.
    steps : int
        Steps of the rollouts.

    Returns
    -------
    (..., steps) bool array
        True from a diverged rollout's divergence step on.
    """
    div = np.asarray(diverged_at)[..., None]
    return (div >= 0) & (np.arange(1, steps + 1) >= div)


def rollout(predict: Callable[..., np.ndarray], x0: np.ndarray, steps: int, *,
            inputs: np.ndarray | None = None,
            bounds: tuple[np.ndarray, np.ndarray] | None = None,
            out: np.ndarray | None = None) -> RolloutResult:
    """Roll ``predict`` forward ``steps`` times from every row of ``x0``.

    Parameters
    ----------
    predict : callable
        One-step model applied to the still-active rows only: ``predict(x)`` (n, d) ->
        (n, d), or ``predict(x, u)`` with u (n, n_u) when ``inputs`` are given.
    x0 : (N, d)
        Start states.
    steps : int
        Number of predicted steps.
    inputs : (N, steps, n_u), optional
        Exogenous inputs replayed along the rollout: ``inputs[:, t]`` drives step t -> t+1.
    bounds : (lo, hi), optional
        Per-channel bound box; leaving it (or a non-finite value) stops the row.
    out : (N, steps + 1, d), optional
        Preallocated output buffer.

    Returns
    -------
    RolloutResult
    """
    x0 = np.asarray(x0, dtype=np.float64)
    N, d = x0.shape
    inputs = as_inputs(inputs, (N, steps))
    if out is None:
        out = np.empty((N, steps + 1, d))
    out[:, 0] = x0
    diverged_at = np.full(N, -1, dtype=np.int64)
    active = np.arange(N)
    cur = x0
    for t in range(1, steps + 1):
        if active.size == 0:
            out[:, t] = out[:, t - 1]
            continue
        with np.errstate(over="ignore", invalid="ignore"):  # divergence is data, not noise
            raw = predict(cur) if inputs is None else predict(cur, inputs[active, t - 1])
            nxt = np.asarray(raw, dtype=np.float64).reshape(len(active), d)
        ok = in_bounds(nxt, bounds)
        out[:, t] = out[:, t - 1]  # diverged rows hold their last in-bound state
        out[active[ok], t] = nxt[ok]
        if not ok.all():
            diverged_at[active[~ok]] = t
            active = active[ok]
            cur = nxt[ok]
        else:
            cur = nxt
    return RolloutResult(states=out, diverged_at=diverged_at)


def rollout_plain(predict, x0, steps, *, inputs=None, bounds=None) -> RolloutResult:
    """Reference implementation: one trajectory and one step at a time.

    Parameters
    ----------
    predict : callable
        As in :func:`rollout`.
    x0 : (N, d) array
        Start states.
    steps : int
        Number of predicted steps.
    inputs : (N, steps, n_u) array or None
        Exogenous inputs.
    bounds : (lo, hi) or None
        Per-channel bound box.

    Returns
    -------
    RolloutResult
    """
    x0 = np.asarray(x0, dtype=np.float64)
    N, d = x0.shape
    inputs = as_inputs(inputs, (N, steps))
    states = np.empty((N, steps + 1, d))
    div = np.full(N, -1, dtype=np.int64)
    for k in range(N):
        x = x0[k]
        states[k, 0] = x
        stopped = False
        for t in range(1, steps + 1):
            if not stopped:
                with np.errstate(over="ignore", invalid="ignore"):
                    args = (x[None, :],) if inputs is None else (x[None, :],
                                                                 inputs[k, t - 1][None, :])
                    y = np.asarray(predict(*args), dtype=np.float64).reshape(d)
                bad = not np.all(np.isfinite(y))
                if bounds is not None and not bad:
                    bad = bool(np.any(y < bounds[0]) or np.any(y > bounds[1]))
                if bad:
                    stopped = True
                    div[k] = t
                else:
                    x = y
            states[k, t] = x
    return RolloutResult(states=states, diverged_at=div)
