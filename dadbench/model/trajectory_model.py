"""The trajectory model of Lambert, Wilcox, Zhang, Pister & Calandra (CDC 2021).

"Learning Accurate Long-term Dynamics for Model-based Reinforcement Learning": a base
regressor maps the start state, the time index and the inputs so far directly to the
state ``t`` steps later, with no feedback loop::

    x_hat_t = f(x_0, t, u_0 .. u_{t-1})            t = 1 .. horizon

What the regressor sees (:func:`trajectory_features`): ``[x_0, t, u_0, .., u_{t-1}, 0, ..,
0]``, the inputs zero-padded to ``horizon`` steps (``horizon * n_u`` columns; none for an
autonomous task). The whole input sequence, not a summary: a controlled task's future
depends on every input in order, and a fixed-width padded sequence is what a generic
regressor can use; the time index ``t`` tells a padded zero from a recorded one. Lambert
et al. condition on the parameters of the closed-loop policy instead; with recorded
open-loop inputs the inputs are those parameters.

:class:`TrajectoryModel` has the interface of :class:`~dadbench.model.dynamics.DynamicsModel`
(``predict``, ``rollout``, ``simulate``, ``bounds``, ``n_inputs``), so the metrics,
records, example rollouts and the control evaluation use it unchanged:

* ``rollout(x0, steps)`` predicts every step from ``x0`` in one batched call of the
  regressor. Beyond ``horizon`` steps it restarts from its own prediction at step
  ``horizon`` (the only feedback, every ``horizon`` steps).
* ``predict(x, u)``, the one-step prediction, is honestly ``f(x, 1, u)``.
* Divergence follows the shared rule (:func:`~dadbench.model.rollout.in_bounds`): from
  the first prediction that leaves the bound box, the rollout holds the last in-bound
  state and reports the step.
"""

from __future__ import annotations

import numpy as np

from dadbench.arrays import check_input_width
from dadbench.model.rollout import RolloutResult, in_bounds


def trajectory_features(x0: np.ndarray, t: np.ndarray, U: np.ndarray | None,
                        horizon: int) -> np.ndarray:
    """Regressor inputs ``[x_0, t, u_<t zero-padded to horizon steps]``.

    Parameters
    ----------
    x0 : (n, d) array
        Start states.
    t : (n,) int array
        Offsets in 1..horizon.
    U : (n, >= max t, n_u) array or None
        The inputs from ``x_0`` on (only ``U[i, :t[i]]`` is used).
    horizon : int
        The padded input length.

    Returns
    -------
    (n, d + 1 + horizon * n_u) array
    """
    x0 = np.asarray(x0, dtype=np.float64)
    t = np.asarray(t)
    cols = [x0, t.astype(np.float64)[:, None]]
    if U is not None and U.shape[-1]:
        n, L, n_u = U.shape
        pad = np.zeros((n, horizon, n_u))
        L = min(L, horizon)
        keep = np.arange(L)[None, :] < t[:, None]  # (n, L): steps before t
        pad[:, :L] = np.where(keep[..., None], U[:, :L], 0.0)
        cols.append(pad.reshape(n, horizon * n_u))
    return np.concatenate(cols, axis=1)


def trajectory_targets(x0: np.ndarray, xt: np.ndarray, target: str) -> np.ndarray:
    """``x_t`` (``target="next"``) or the displacement ``x_t - x_0`` (``"delta"``).

    Parameters
    ----------
    x0 : (n, d) array
        Start states.
    xt : (n, d) array
        States t steps later.
    target : {"next", "delta"}
        Which target.

    Returns
    -------
    (n, d) array
    """
    if target == "next":
        return xt
    if target == "delta":
        return xt - x0
    raise ValueError(f"target must be 'next' or 'delta', got {target!r}")


def trajectory_pairs(trajs: np.ndarray, inputs: np.ndarray | None, *, starts: np.ndarray,
                     horizon: int):
    """Every (start s, offset t) pair of trajectories with ``s + t <= T-1``.

    Parameters
    ----------
    trajs : (K, T, d) array
        Trajectories.
    inputs : (K, T-1, n_u) array or None
        Their inputs.
    starts : (S,) int array
        The start indices s.
    horizon : int
        Largest offset t.

    Returns
    -------
    X : (n, d + 1 + horizon * n_u) array
        Regressor inputs.
    x_s : (n, d) array
        The start states.
    x_st : (n, d) array
        The states ``x_{s+t}``.
    traj : (n,) int array
        The trajectory index of each row (for folds split by trajectory).
    """
    K, T, d = trajs.shape
    ss, tt = [], []
    for s in np.asarray(starts):
        t = np.arange(1, min(horizon, T - 1 - int(s)) + 1)
        ss.append(np.full(len(t), int(s)))
        tt.append(t)
    s = np.concatenate(ss)
    t = np.concatenate(tt)
    m = len(s)
    x0 = trajs[:, s].reshape(K * m, d)
    xt = trajs[:, s + t].reshape(K * m, d)
    traj = np.repeat(np.arange(K), m)
    t_all = np.tile(t, K)
    U = None
    if inputs is not None and inputs.shape[-1]:
        idx = np.minimum(s[:, None] + np.arange(horizon)[None, :], T - 2)  # (m, horizon)
        U = inputs[:, idx].reshape(K * m, horizon, -1)
    return trajectory_features(x0, t_all, U, horizon), x0, xt, traj


class TrajectoryModel:
    """A fitted trajectory model ``x_t = f(x_0, t, u_<t)`` (see the module docstring).

    Parameters
    ----------
    regressor : object
        Fitted, with ``predict`` on :func:`trajectory_features` rows.
    horizon : int
        The largest ``t`` it was fitted on (the padded input length).
    target : {"next", "delta"}
        The regressor predicts ``x_t`` or ``x_t - x_0``.
    bounds : (lo, hi) or None
        The divergence bound box.
    n_inputs : int
        The width n_u of the exogenous input.
    """

    def __init__(self, regressor, *, horizon: int, target: str = "next",
                 bounds: tuple[np.ndarray, np.ndarray] | None = None, n_inputs: int = 0):
        self.regressor = regressor
        self.horizon = int(horizon)
        self.target = target
        self.bounds = bounds
        self.n_inputs = int(n_inputs)

    def _raw(self, x0: np.ndarray, t: np.ndarray, U: np.ndarray | None) -> np.ndarray:
        Z = trajectory_features(x0, t, U, self.horizon)
        Y = np.asarray(self.regressor.predict(Z), dtype=np.float64).reshape(x0.shape)
        return x0 + Y if self.target == "delta" else Y

    def predict(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        """One-step prediction ``f(x, 1, u)``.

        Parameters
        ----------
        X : (n, d) array
            States.
        U : (n, n_u) array or None
            Inputs.

        Returns
        -------
        (n, d) array
        """
        X = np.asarray(X, dtype=np.float64)
        U = check_input_width(U, self.n_inputs, X.shape[:-1])
        return self._raw(X, np.ones(len(X), dtype=np.int64),
                         None if U is None else U[:, None, :])

    def _block(self, x0: np.ndarray, steps: int, U: np.ndarray | None) -> np.ndarray:
        """Predictions (N, steps, d) at t = 1..steps <= horizon, in one regressor call."""
        N, d = x0.shape
        t = np.tile(np.arange(1, steps + 1), N)
        X0 = np.repeat(x0, steps, axis=0)
        UU = None if U is None else np.repeat(U, steps, axis=0)
        with np.errstate(over="ignore", invalid="ignore"):
            return self._raw(X0, t, UU).reshape(N, steps, d)

    def rollout(self, x0: np.ndarray, steps: int, *, inputs=None, out=None) -> RolloutResult:
        """Predictions from ``x0`` at t = 0..steps.

        Parameters
        ----------
        x0 : (N, d) array
            Start states.
        steps : int
            Number of predicted steps.
        inputs : (N, steps, n_u) array or None
            Inputs.
        out : (N, steps + 1, d) array or None
            Preallocated output buffer.

        Returns
        -------
        RolloutResult
        """
        x0 = np.asarray(x0, dtype=np.float64)
        N, d = x0.shape
        inputs = check_input_width(inputs, self.n_inputs, (N, steps))
        if out is None:
            out = np.empty((N, steps + 1, d))
        out[:, 0] = x0
        start, done = x0, 0
        while done < steps:  # one block per horizon; the next starts from its last state
            n = min(self.horizon, steps - done)
            U = None if inputs is None else inputs[:, done:done + n]
            out[:, done + 1:done + n + 1] = self._block(start, n, U)
            start, done = out[:, done + n], done + n
        ok = in_bounds(out[:, 1:].reshape(-1, d), self.bounds).reshape(N, steps)
        diverged_at = np.where(ok.all(axis=1), -1, np.argmin(ok, axis=1) + 1)
        if np.any(diverged_at >= 0):  # from the divergence step on: the last in-bound state
            step = np.arange(steps + 1)[None, :]
            held = (diverged_at[:, None] >= 0) & (step >= diverged_at[:, None])
            src = np.where(held, diverged_at[:, None] - 1, step)
            out[:] = np.take_along_axis(out, src[..., None], axis=1)
        return RolloutResult(states=out, diverged_at=diverged_at.astype(np.int64))

    def simulate(self, trajs: np.ndarray, inputs: np.ndarray | None = None) -> RolloutResult:
        """Predictions from each trajectory's first state over its length.

        Parameters
        ----------
        trajs : (K, T, d) array
            Trajectories.
        inputs : (K, T-1, n_u) array or None
            Their inputs.

        Returns
        -------
        RolloutResult
        """
        return self.rollout(trajs[:, 0], trajs.shape[1] - 1, inputs=inputs)
