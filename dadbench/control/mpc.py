"""Sampling-based MPC (the cross-entropy method), replanning every step in the true system.

:func:`cem_plan` optimises an input sequence (H, n_u) against any batched predictor
``predict(U) -> X`` (S, H, d): the learned model through the shared batched rollout
(:meth:`~dadbench.model.dynamics.DynamicsModel.rollout`), or the true simulator from a
copied full-physics state (:class:`~dadbench.control.truth.TrueSystem`, the oracle).
:func:`run_episodes` executes the first planned input in the true system, replans from
the new state, and returns each episode's summed cost. Model, oracle and floor see the
same starts and the same random draws (common random numbers), so their costs differ
only by the model used to plan.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

import dadbench.seeding as seeding
from dadbench.control.cost import QuadraticCost
from dadbench.control.truth import TrueSystem

__all__ = ["MPCSettings", "cem_plan", "run_episodes"]


@dataclass(frozen=True)
class MPCSettings:
    """The planner and the episodes (the defaults are the benchmark's).

    Parameters
    ----------
    horizon : int
        Planned intervals.
    samples : int
        Candidate sequences per iteration.
    iterations : int
        CEM iterations per step.
    elites : int
        Sequences refit on.
    init_std : float
        First sampling std, as a fraction of the input half range.
    episodes : int
        Control episodes per evaluation.
    steps : int
        Intervals per episode.
    """

    horizon: int = 12
    samples: int = 32
    iterations: int = 3
    elites: int = 6
    init_std: float = 0.5
    episodes: int = 10
    steps: int = 30

    def describe(self) -> dict:
        """The settings as a dict."""
        return asdict(self)


def cem_plan(predict: Callable[[np.ndarray], np.ndarray], cost: QuadraticCost,
             mean: np.ndarray, *, lo: np.ndarray, hi: np.ndarray, settings: MPCSettings,
             rng: np.random.Generator) -> np.ndarray:
    """Cross-entropy method: the input sequence of lowest predicted cost.

    Parameters
    ----------
    predict : callable
        U (S, H, n_u) -> predicted states (S, H, d) after each interval.
    cost : QuadraticCost
        The stage cost.
    mean : (H, n_u) array
        The warm start (last plan shifted by one).
    lo : (n_u,) array
        Lower input bounds (finite).
    hi : (n_u,) array
        Upper input bounds (finite).
    settings : MPCSettings
        The planner's settings.
    rng : numpy.random.Generator
        The planner's draws.

    Returns
    -------
    (H, n_u) array
    """
    half = (hi - lo) / 2
    std = np.broadcast_to(settings.init_std * half, mean.shape).copy()
    S, E = settings.samples, settings.elites
    for _ in range(settings.iterations):
        U = mean + std * rng.standard_normal((S, *mean.shape))
        U[0] = mean  # the incumbent always competes
        U = np.clip(U, lo, hi)
        X = predict(U)
        J = cost(X, U).sum(axis=1)
        J = np.where(np.isfinite(J), J, np.inf)
        elite = U[np.argsort(J, kind="stable")[:E]]
        mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.01 * half
    return mean


def run_episodes(system: TrueSystem, starts: np.ndarray, planner: str | Callable, cost:
                 QuadraticCost, *, lo: np.ndarray, hi: np.ndarray, settings: MPCSettings,
                 seed: int, bar=None, keep_plans: bool = False) -> dict:
    """Control episodes in the true system; the summed cost of each.

    Parameters
    ----------
    system : TrueSystem
        The true system the inputs are applied to.
    starts : (E, nstate) array
        Full-physics start of each episode.
    planner : str or callable
        ``"oracle"`` (CEM on the true system from the current full state), ``"zero"``
        (the floor: no input) or ``make(x) -> predict`` for a learned model, where x (d,)
        is the observed state vector and ``predict(U) -> X`` as in :func:`cem_plan`.
    cost : QuadraticCost
        The stage cost.
    lo : (n_u,) array
        Lower input bounds.
    hi : (n_u,) array
        Upper input bounds.
    settings : MPCSettings
        The planner's settings.
    seed : int
        The planners' random draws (the same for every planner).
    bar : progress bar or None
        Advanced once per episode.
    keep_plans : bool
        Also return, per step, the states the planner predicted for its chosen input
        sequence (one more prediction per step; the episodes are unchanged: the
        prediction draws no random numbers).

    Returns
    -------
    dict
        ``costs`` (E,) summed stage costs, ``states`` (E, steps + 1, d) and ``inputs``
        (E, steps, n_u) of the executed episodes; with ``keep_plans``, ``plans``
        (E, steps, horizon, d) and ``planned_inputs`` (E, steps, horizon, n_u) (NaN for the
        floor, which plans nothing).
    """
    H, n_u = settings.horizon, len(lo)
    E, L = len(starts), settings.steps
    costs = np.zeros(E)
    xs = np.empty((E, L + 1, system.observe(starts[:1]).shape[-1]))
    us = np.zeros((E, L, n_u))
    if keep_plans:
        plans = np.full((E, L, H, xs.shape[-1]), np.nan)
        plan_u = np.full((E, L, H, n_u), np.nan)
    for e in range(E):
        rng = seeding.rng(seed, "control", "mpc", "episode", e)
        state = starts[e]
        mean = np.zeros((H, n_u))
        xs[e, 0] = system.observe(state[None])[0]
        for t in range(L):
            if planner == "zero":
                u = np.zeros(n_u)
            else:
                if planner == "oracle":
                    def predict(U, s=state):
                        return system.observe(system.roll(s, U))
                else:
                    predict = planner(xs[e, t])
                mean = cem_plan(predict, cost, mean, lo=lo, hi=hi, settings=settings,
                                rng=rng)
                if keep_plans:
                    plans[e, t], plan_u[e, t] = predict(mean[None])[0], mean
                u = mean[0].copy()
                mean = np.concatenate([mean[1:], mean[-1:]])
            state = system.roll(state, u[None, None])[0, -1]
            xs[e, t + 1] = system.observe(state[None])[0]
            us[e, t] = u
            costs[e] += float(cost(xs[e, t + 1], u))
        if bar is not None:
            bar.advance(1)
    out = {"costs": costs, "states": xs, "inputs": us}
    if keep_plans:
        out.update(plans=plans, planned_inputs=plan_u)
    return out
