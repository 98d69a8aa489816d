"""The one multi-step rollout, batched over trajectories and shared by every learner.

Multi-step prediction feeds the model's output back as its input::

    x_hat[0] = x0;   x_hat[t+1] = model(x_hat[t])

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

#: A rollout diverges once a state leaves centre +/- DIVERGENCE_FACTOR * (max - min) of the
#: training data, per channel (or becomes non-finite).
DIVERGENCE_FACTOR = 10.0


@dataclass
class Rollout:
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
        return self.diverged_at >= 0


def data_bounds(trajs: np.ndarray, factor: float = DIVERGENCE_FACTOR) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """Bound box ``centre +/- factor * range`` of the data (..., d), per channel."""
    flat = trajs.reshape(-1, trajs.shape[-1])
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    centre, width = (lo + hi) / 2, np.maximum(hi - lo, 1e-6)
    return centre - factor * width, centre + factor * width


def rollout(predict: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, steps: int, *,
            bounds: tuple[np.ndarray, np.ndarray] | None = None,
            out: np.ndarray | None = None) -> Rollout:
    """Roll ``predict`` forward ``steps`` times from every row of ``x0``.

    Parameters
    ----------
    predict : callable
        One-step model, (n, d) -> (n, d), applied to the still-active rows only.
    x0 : (N, d)
        Start states.
    steps : int
        Number of predicted steps.
    bounds : (lo, hi), optional
        Per-channel bound box; leaving it (or a non-finite value) stops the row.
    out : (N, steps + 1, d), optional
        Preallocated output buffer.

    Returns
    -------
    Rollout
    """
    x0 = np.asarray(x0, dtype=np.float64)
    N, d = x0.shape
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
            nxt = np.asarray(predict(cur), dtype=np.float64).reshape(len(active), d)
        ok = np.all(np.isfinite(nxt), axis=1)
        if bounds is not None:
            ok &= np.all((nxt >= bounds[0]) & (nxt <= bounds[1]), axis=1)
        out[:, t] = out[:, t - 1]  # diverged rows hold their last in-bound state
        out[active[ok], t] = nxt[ok]
        if not ok.all():
            diverged_at[active[~ok]] = t
            active = active[ok]
            cur = nxt[ok]
        else:
            cur = nxt
    return Rollout(states=out, diverged_at=diverged_at)


def rollout_plain(predict, x0, steps, *, bounds=None) -> Rollout:
    """Reference implementation: one trajectory and one step at a time."""
    x0 = np.asarray(x0, dtype=np.float64)
    N, d = x0.shape
    states = np.empty((N, steps + 1, d))
    div = np.full(N, -1, dtype=np.int64)
    for k in range(N):
        x = x0[k]
        states[k, 0] = x
        stopped = False
        for t in range(1, steps + 1):
            if not stopped:
                with np.errstate(over="ignore", invalid="ignore"):
                    y = np.asarray(predict(x[None, :]), dtype=np.float64).reshape(d)
                bad = not np.all(np.isfinite(y))
                if bounds is not None and not bad:
                    bad = bool(np.any(y < bounds[0]) or np.any(y > bounds[1]))
                if bad:
                    stopped = True
                    div[k] = t
                else:
                    x = y
            states[k, t] = x
    return Rollout(states=states, diverged_at=div)


class DynamicsModel:
    """A fitted one-step model: a base regressor plus its target convention.

    ``target="next"`` predicts ``x_{t+1} = f(x_t)`` (paper eq. 8); ``target="delta"``
    predicts the residual, ``x_{t+1} = x_t + f(x_t)``.

    Parameters
    ----------
    regressor : fitted object with ``predict``
    target : {"next", "delta"}
    bounds : (lo, hi)
        Divergence bound box (from the training data).
    """

    def __init__(self, regressor, *, target: str = "next",
                 bounds: tuple[np.ndarray, np.ndarray] | None = None):
        self.regressor = regressor
        self.target = target
        self.bounds = bounds

    def predict(self, X: np.ndarray) -> np.ndarray:
        """One-step prediction, (n, d) -> (n, d)."""
        X = np.asarray(X, dtype=np.float64)
        Y = np.asarray(self.regressor.predict(X), dtype=np.float64).reshape(X.shape)
        return X + Y if self.target == "delta" else Y

    def rollout(self, x0: np.ndarray, steps: int, *, out=None) -> Rollout:
        return rollout(self.predict, x0, steps, bounds=self.bounds, out=out)

    def simulate(self, trajs: np.ndarray) -> Rollout:
        """Roll out from each trajectory's first state over its length: (K, T, d)."""
        return self.rollout(trajs[:, 0], trajs.shape[1] - 1)


def make_targets(X: np.ndarray, Xnext: np.ndarray, target: str) -> np.ndarray:
    if target == "next":
        return Xnext
    if target == "delta":
        return Xnext - X
    raise ValueError(f"target must be 'next' or 'delta', got {target!r}")


def one_step_pairs(trajs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All (x_t, x_{t+1}) pairs of (K, T, d) trajectories, as (K*(T-1), d) arrays."""
    X = trajs[:, :-1].reshape(-1, trajs.shape[-1])
    Y = trajs[:, 1:].reshape(-1, trajs.shape[-1])
    return X, Y
