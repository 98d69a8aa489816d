"""Multi-step prediction metrics.

The headline number is the paper's (Performance Evaluation section): for each test
trajectory ``k`` rolled out from its true ``x_0`` over its remaining ``T-1`` states,

    e_k = sqrt(1/(T-1) sum_{t=1}^{T-1} ||x_hat_t - x_t||^2)
    p_k = sqrt(1/(T-1) sum_{t=1}^{T-1} ||x_t||^2)

and the reported error is ``100 * mean_k e_k / p_k`` (%). Scores compare against the
clean simulator states by default.

Divergence is scored, not dropped. A rollout that leaves the model's bound box (a
non-finite value, or beyond ``rollout.DIVERGENCE_FACTOR`` = 10 times the training data's
range around its centre, per channel) is stopped at that step and holds its last in-bound
prediction for the rest of the horizon; ``e_k`` is computed on that held trajectory, so
it stays finite and large. :func:`evaluate` reports the share of diverged test rollouts
(``diverged_fraction``), the step at which each left the bound (``divergence_steps``: the
index ``t`` of the first out-of-bound prediction, -1 for none) and their mean
(``mean_divergence_step``).
"""

from __future__ import annotations

import numpy as np


def trajectory_nrmse(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-trajectory normalized RMSE e_k / p_k (a fraction), over t = 1..T-1.

    Parameters
    ----------
    pred : (K, T, d) array
        Predicted trajectories.
    truth : (K, T, d) array
        True trajectories.

    Returns
    -------
    (K,) array
    """
    err = np.sqrt(np.mean(np.sum((pred[:, 1:] - truth[:, 1:]) ** 2, axis=2), axis=1))
    power = np.sqrt(np.mean(np.sum(truth[:, 1:] ** 2, axis=2), axis=1))
    return err / np.maximum(power, 1e-12)


def normalized_error_pct(pred: np.ndarray, truth: np.ndarray) -> float:
    """The paper's mean normalized multi-step RMSE, in percent.

    Parameters
    ----------
    pred : (K, T, d) array
        Predicted trajectories.
    truth : (K, T, d) array
        True trajectories.

    Returns
    -------
    float
    """
    return float(100.0 * np.mean(trajectory_nrmse(pred, truth)))


def running_nrmse_pct(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Running normalized error of one trajectory, in %; 0 at t = 0.

    Parameters
    ----------
    pred : (T, d) array
        Predicted trajectory.
    truth : (T, d) array
        True trajectory.

    Returns
    -------
    (T,) array
    """
    err = np.cumsum(np.sum((pred - truth) ** 2, axis=-1)[1:])
    power = np.cumsum(np.sum(truth**2, axis=-1)[1:])
    return np.concatenate([[0.0], 100.0 * np.sqrt(err / np.maximum(power, 1e-24))])


def channel_nrmse(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-channel RMSE over all predicted steps, divided by the channel's std.

    Parameters
    ----------
    pred : (K, T, d) array
        Predicted trajectories.
    truth : (K, T, d) array
        True trajectories.

    Returns
    -------
    (d,) array
    """
    diff = (pred[:, 1:] - truth[:, 1:]).reshape(-1, truth.shape[-1])
    rmse = np.sqrt(np.mean(diff**2, axis=0))
    std = truth[:, 1:].reshape(-1, truth.shape[-1]).std(axis=0)
    return rmse / np.maximum(std, 1e-12)


def horizon_rmse(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """RMSE of the state vector at each horizon step t = 0..T-1, over trajectories.

    Parameters
    ----------
    pred : (K, T, d) array
        Predicted trajectories.
    truth : (K, T, d) array
        True trajectories.

    Returns
    -------
    (T,) array
    """
    return np.sqrt(np.mean(np.sum((pred - truth) ** 2, axis=2), axis=0))


def evaluate(model, truth: np.ndarray, *, inputs: np.ndarray | None = None,
             channel_names: list[str] | None = None) -> dict:
    """Score ``model`` on trajectories ``truth``, rolled out from ``truth[:, 0]``.

    Parameters
    ----------
    model : DynamicsModel or alike
        Anything with ``simulate`` and ``predict``.
    truth : (K, T, d) array
        The test trajectories.
    inputs : (K, T-1, n_u) array or None
        A controlled task's recorded inputs, replayed along the rollout (``None`` for an
        autonomous task).
    channel_names : list of str or None
        Names of the d channels (default ``x0, x1, ...``).

    Returns
    -------
    dict
        JSON-friendly: ``nrmse_pct`` (the headline), its per-trajectory values,
        per-channel NRMSE and fit %, error against horizon, one-step RMSE and divergence.
    """
    ro = model.simulate(truth, inputs)
    pred = ro.states
    per_traj = 100.0 * trajectory_nrmse(pred, truth)
    ch = channel_nrmse(pred, truth)
    d = truth.shape[-1]
    X = truth[:, :-1].reshape(-1, d)
    U = None if inputs is None else np.asarray(inputs).reshape(X.shape[0], -1)
    with np.errstate(over="ignore", invalid="ignore"):
        one = model.predict(X, U).reshape(truth[:, 1:].shape)
        one_rmse = float(np.sqrt(np.mean(np.sum((one - truth[:, 1:]) ** 2, axis=2))))
    names = channel_names or [f"x{i}" for i in range(d)]
    div = ro.diverged_at
    # a non-finite score is a divergence too (from step 1), never a silent NaN
    div = np.where(~np.isfinite(per_traj) & (div < 0), 1, div)
    return {
        "nrmse_pct": float(per_traj.mean()),
        "nrmse_pct_median": float(np.median(per_traj)),
        "per_trajectory_pct": per_traj.tolist(),
        "channel_nrmse": dict(zip(names, ch.tolist(), strict=True)),
        "channel_fit_pct": dict(zip(names, (100.0 * (1.0 - ch)).tolist(), strict=True)),
        "horizon_rmse": horizon_rmse(pred, truth).tolist(),
        "one_step_rmse": one_rmse,
        "diverged_fraction": float(np.mean(div >= 0)),
        "divergence_steps": div.tolist(),
        "mean_divergence_step": float(div[div >= 0].mean()) if np.any(div >= 0) else None,
        "n_trajectories": int(truth.shape[0]),
    }
