"""The spread of an ensemble's rollouts and probabilistic scores of the truth under it.

:func:`member_rollouts` rolls every member of a
:class:`~dadbench.model.ensemble.BootstrapEnsemble` out on its own, each through the one
shared batched rollout (:meth:`DynamicsModel.simulate`, with the fitted model's target,
bound box and inputs), giving member trajectories (M, K, T, d). A member that diverges
holds its last in-bound state, as every rollout does.

:func:`probabilistic_scores` scores the true states under that spread, per channel in
the truth's standard deviations (each channel divided by its std over the test states,
as :func:`~dadbench.model.metrics.channel_nrmse` does, so channels of different units
weigh alike), then averaged over channels and trajectories, per horizon step t = 1..T-1
and over all steps:

``nll``
    Gaussian negative log-likelihood of the truth under ``N(mu, s^2)``, with ``mu`` the
    members' mean and ``s`` their standard deviation (``ddof=1``), floored at
    ``min_std`` (in channel stds), so that members that agree exactly give a large,
    finite score.
``crps``
    The ensemble CRPS, of the members' empirical distribution (no Gaussian assumption,
    no floor): ``mean_i |x_i - y| - 1/(2 M^2) sum_ij |x_i - x_j|``, which equals the
    integral of ``(F_M(z) - 1{z >= y})^2`` over z. With one member it is the absolute
    error.

Lower is better for both. ``tests/test_uncertainty.py`` checks them against
``scipy.stats.norm`` and a brute-force CRPS integral.
"""

from __future__ import annotations

import numpy as np

from dadbench.model.dynamics import DynamicsModel

#: Floor of the members' standard deviation in the Gaussian NLL, in channel stds.
MIN_STD = 1e-3


def ensemble_of(model):
    """The :class:`BootstrapEnsemble` regressor of a fitted model or learner, or ``None``.

    Parameters
    ----------
    model : DynamicsModel or learner
        A :class:`DynamicsModel`, or anything with a ``model_`` that is one.

    Returns
    -------
    BootstrapEnsemble or None
    """
    model = getattr(model, "model_", model)
    reg = getattr(model, "regressor", None)
    return reg if hasattr(reg, "members_") and hasattr(reg, "member_predictions") else None


def member_models(model: DynamicsModel) -> list[DynamicsModel]:
    """One :class:`DynamicsModel` per ensemble member.

    Each has ``model``'s target, bounds and input width.

    Parameters
    ----------
    model : DynamicsModel
        Over a bootstrap ensemble.

    Returns
    -------
    list of DynamicsModel

    Raises
    ------
    ValueError
        When the model's regressor is no bootstrap ensemble.
    """
    ens = ensemble_of(model)
    if ens is None:
        raise ValueError("the model's regressor is not a bootstrap ensemble")
    model = getattr(model, "model_", model)
    return [DynamicsModel(m, target=model.target, bounds=model.bounds,
                          n_inputs=model.n_inputs) for m in ens.members_]


def member_rollouts(model, trajs: np.ndarray, inputs: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Every member rolled out on its own from each trajectory's first state.

    Parameters
    ----------
    model : DynamicsModel or learner
        Fitted, over a bootstrap ensemble.
    trajs : (K, T, d) array
        Trajectories.
    inputs : (K, T-1, n_u) array or None
        Inputs of a controlled task.

    Returns
    -------
    states : (M, K, T, d) array
        Member trajectories.
    diverged_at : (M, K) int array
        Each rollout's divergence step (-1: none).
    """
    results = [m.simulate(trajs, inputs) for m in member_models(model)]
    return (np.stack([r.states for r in results]),
            np.stack([r.diverged_at for r in results]))


def gaussian_nll(y: np.ndarray, mu: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Elementwise ``-log N(y; mu, std^2)``.

    Parameters
    ----------
    y : array
        Values.
    mu : array
        Means.
    std : array
        Standard deviations.

    Returns
    -------
    array
    """
    z = (y - mu) / std
    return 0.5 * z * z + np.log(std) + 0.5 * np.log(2.0 * np.pi)


def ensemble_crps(members: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Elementwise CRPS of the empirical distribution of ``members`` at ``y``.

    It is ``mean_i |x_i - y| - 1/(2 M^2) sum_ij |x_i - x_j|``. The pair term is computed
    from the sorted members in O(M log M):
    ``sum_ij |x_i - x_j| = 2 sum_k (2k - M + 1) x_(k)`` (k = 0..M-1).

    Parameters
    ----------
    members : (M, ...) array
        Member values.
    y : (...) array
        The truth.

    Returns
    -------
    (...) array
    """
    M = members.shape[0]
    spread = np.abs(members - y[None]).mean(axis=0)
    xs = np.sort(members, axis=0)
    w = (2.0 * np.arange(M) - M + 1.0).reshape((M,) + (1,) * (members.ndim - 1))
    pair = 2.0 * np.sum(w * xs, axis=0)
    return spread - pair / (2.0 * M * M)


def probabilistic_scores(members: np.ndarray, truth: np.ndarray, *,
                         min_std: float = MIN_STD) -> dict:
    """NLL and CRPS of ``truth`` under member trajectories.

    Parameters
    ----------
    members : (M, K, T, d) array
        Member trajectories.
    truth : (K, T, d) array
        The true trajectories.
    min_std : float
        Floor of the spread, in channel stds (for the NLL).

    Returns
    -------
    dict
        JSON-friendly: ``nll`` and ``crps`` (averaged over steps 1..T-1),
        ``nll_per_step`` and ``crps_per_step`` (T-1,), ``spread_per_step`` (the members'
        mean std, in channel stds) and the channel scales used.

    Raises
    ------
    ValueError
        Shapes that do not match, or fewer than 2 members.
    """
    members = np.asarray(members, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if members.ndim != 4 or members.shape[1:] != truth.shape:
        raise ValueError(f"members {members.shape} do not match truth {truth.shape} "
                         "as (M, K, T, d) and (K, T, d)")
    if members.shape[0] < 2:
        raise ValueError("a spread needs at least 2 members")
    d = truth.shape[-1]
    scale = truth[:, 1:].reshape(-1, d).std(axis=0)
    scale = np.where(scale > 1e-12, scale, 1.0)
    Z = members[:, :, 1:] / scale  # (M, K, T-1, d)
    y = truth[:, 1:] / scale
    mu = Z.mean(axis=0)
    std = np.maximum(Z.std(axis=0, ddof=1), float(min_std))
    with np.errstate(over="ignore", invalid="ignore"):
        nll = gaussian_nll(y, mu, std).mean(axis=(0, 2))  # (T-1,)
        crps = ensemble_crps(Z, y).mean(axis=(0, 2))
    return {
        "nll": float(nll.mean()),
        "crps": float(crps.mean()),
        "nll_per_step": nll.tolist(),
        "crps_per_step": crps.tolist(),
        "spread_per_step": std.mean(axis=(0, 2)).tolist(),
        "channel_scale": scale.tolist(),
        "members": int(members.shape[0]),
        "min_std": float(min_std),
    }
