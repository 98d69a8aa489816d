"""One control evaluation: MPC on a learned model, scored against the oracle and the floor.

``score = (J_model - J_floor) / (J_oracle - J_floor)`` on summed episode costs (lower is
better), so 1 is as good as planning with the true simulator and 0 is no better than
applying no input. The oracle and the floor depend only on the task, the settings and
the seed, so they are computed once per process and reused for every model.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

from dadbench.control.cost import task_cost
from dadbench.control.learned_lqr import fly, learned_gain
from dadbench.control.mpc import MPCSettings, run_episodes
from dadbench.control.truth import TrueSystem, start_states
from dadbench.errors import DadbenchError

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

__all__ = ["CONTROL_VERSION", "check_mpc_task", "control_config", "evaluate_control",
           "evaluate_lqr", "mpc_episodes", "references", "score"]

#: Bump when the planner or the episodes change in a way that alters control scores.
CONTROL_VERSION = 1

_REFS: dict[tuple, dict[str, Any]] = {}


def score(j_model: float, j_oracle: float, j_floor: float) -> float:
    """``(J_model - J_floor) / (J_oracle - J_floor)``.

    NaN when the oracle is no better than the floor (nothing to normalise by).

    Parameters
    ----------
    j_model : float
        The model's summed cost.
    j_oracle : float
        The oracle's.
    j_floor : float
        The floor's.

    Returns
    -------
    float
    """
    gap = j_oracle - j_floor
    return float((j_model - j_floor) / gap) if abs(gap) > 1e-12 else float("nan")


#: Flights and control periods of an LQR evaluation (10 s at the helicopter's 10 Hz).
LQR_EPISODES, LQR_STEPS = 10, 100
#: A flight costs at most this many times the worst hover-trim (floor) flight.
LQR_CAP = 10.0


def _is_lqr(task: Task) -> bool:
    return task.policy.type == "lqr"


def _setup(task: Task):
    cost = task_cost(task)  # also refuses a task without inputs
    if task.policy.closed_loop:
        raise DadbenchError(f"task {task.id}: MPC drives open-loop inputs, and its policy "
                            f"{task.policy.type!r} is a closed loop: score it with the LQR "
                            "evaluation (dadbench.control.learned_lqr) instead")
    lo, hi = task.policy.bounds()
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise DadbenchError(f"task {task.id}: MPC samples inputs within each actuator's "
                            "ctrlrange, and an input has none: set ctrlrange in the model")
    return cost, lo, hi


def control_config(task: Task, settings: MPCSettings = MPCSettings()) -> dict[str, Any]:
    """What defines a control evaluation of ``task`` (joins a run's config).

    It checks first that the task can be controlled (inputs, a ``[cost]``, bounded
    inputs).

    Parameters
    ----------
    task : Task
        The task.
    settings : MPCSettings
        The planner's settings.

    Returns
    -------
    dict

    Raises
    ------
    DadbenchError
        A task that cannot be controlled.
    """
    if _is_lqr(task):
        return {"version": CONTROL_VERSION, "method": "lqr-learned-linearization",
                "episodes": LQR_EPISODES, "steps": LQR_STEPS, "cap": LQR_CAP}
    cost = _setup(task)[0]
    return {"version": CONTROL_VERSION, "method": "mpc-cem", "settings": settings.describe(),
            "cost": cost.describe()}


def references(task: Task, *, seed: int = 0, settings: MPCSettings = MPCSettings(),
               progress=None) -> dict[str, Any]:
    """The oracle's and the floor's episode costs (memoised per task, settings, seed).

    Parameters
    ----------
    task : Task
        The task.
    seed : int
        The control evaluation's seed.
    settings : MPCSettings
        The planner's settings.
    progress : callable or None
        Progress callback.

    Returns
    -------
    dict
    """
    key = (task.id, task.spec_hash, repr(task.spec.cost), settings, int(seed))
    if key not in _REFS:
        cost, lo, hi = _setup(task)
        system = TrueSystem(task, threads=min(2, os.cpu_count() or 1))
        starts = start_states(task, settings.episodes, seed)
        bar = progress.task("control: oracle", settings.episodes) if progress else None
        oracle = run_episodes(system, starts, "oracle", cost, lo=lo, hi=hi,
                              settings=settings, seed=seed, bar=bar)
        if bar is not None:
            bar.close()
        floor = run_episodes(system, starts, "zero", cost, lo=lo, hi=hi, settings=settings,
                             seed=seed)
        _REFS[key] = {"oracle": oracle["costs"], "floor": floor["costs"]}
    return _REFS[key]


def _planner(model, H: int):
    """``make(x) -> predict(U)`` for :func:`run_episodes`: plan with ``model`` from ``x``.

    ``model`` is anything with ``rollout(x0, steps, inputs=)``; ``x`` the observed state.
    """
    def make(x):
        def predict(U):
            x0 = np.broadcast_to(x, (len(U), len(x)))
            return model.rollout(x0, H, inputs=U).states[:, 1:]
        return predict
    return make


def check_mpc_task(task: Task):
    """The task's (cost, lo, hi) for MPC, or the one-line error.

    An LQR-scored task plans nothing, and a task without inputs, ``[cost]`` or input
    bounds cannot be planned on.

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    cost : QuadraticCost
    lo, hi : (n_u,) arrays
        The input bounds.

    Raises
    ------
    DadbenchError
        A task that cannot be planned on.
    """
    if _is_lqr(task):
        raise DadbenchError(f"task {task.id} is scored with an LQR designed on the learned "
                            "model, which plans nothing: record MPC episodes of an MPC task "
                            "(dmc-cartpole, gym-inverted-double-pendulum)")
    return _setup(task)


def mpc_episodes(task: Task, model, *, seed: int = 0, episodes: int = 1,
                 settings: MPCSettings = MPCSettings()) -> dict[str, Any]:
    """The first ``episodes`` MPC episodes of a control evaluation, with every step's plan.

    The same starts and draws as :func:`evaluate_control`: what ``dadbench record --mpc``
    shows.

    Parameters
    ----------
    task : Task
        The task.
    model : DynamicsModel or None
        The learned model; ``None`` plans with the true simulator (the oracle).
    seed : int
        The control evaluation's seed.
    episodes : int
        Episodes, 1 to ``settings.episodes``.
    settings : MPCSettings
        The planner's settings.

    Returns
    -------
    dict
        :func:`run_episodes`'s, with ``keep_plans`` (``states``, ``inputs``, ``costs``,
        ``plans``, ``planned_inputs``), and ``dt``, the seconds per interval.

    Raises
    ------
    DadbenchError
        An episode count out of range.
    """
    cost, lo, hi = check_mpc_task(task)
    if not 1 <= int(episodes) <= settings.episodes:
        raise DadbenchError(f"episodes = {episodes}: choose 1 to {settings.episodes} (the "
                            "control evaluation's episodes)")
    starts = start_states(task, settings.episodes, seed)[:int(episodes)]
    planner = "oracle" if model is None else _planner(model, settings.horizon)
    out = run_episodes(TrueSystem(task), starts, planner, cost, lo=lo, hi=hi,
                       settings=settings, seed=seed, keep_plans=True)
    out["dt"] = float(task.spec.simulation.dt)
    return out


def evaluate_control(task: Task, model, *, seed: int = 0,
                     settings: MPCSettings = MPCSettings(), progress=None) -> dict[str, Any]:
    """Control score of ``model`` (anything with ``rollout(x0, steps, inputs=)``).

    Parameters
    ----------
    task : Task
        The task.
    model : DynamicsModel or alike
        The learned model.
    seed : int
        The control evaluation's seed.
    settings : MPCSettings
        The planner's settings.
    progress : callable or None
        Progress callback.

    Returns
    -------
    dict
        The record's ``control`` part: the score, the mean summed costs of the model, the
        oracle and the floor, each episode's costs, the settings, the cost and the seed.
    """
    if _is_lqr(task):
        return evaluate_lqr(task, model, seed=seed)
    cost, lo, hi = _setup(task)
    ref = references(task, seed=seed, settings=settings, progress=progress)
    system = TrueSystem(task)
    starts = start_states(task, settings.episodes, seed)
    bar = progress.task("control: MPC episodes", settings.episodes) if progress else None
    res = run_episodes(system, starts, _planner(model, settings.horizon), cost, lo=lo, hi=hi,
                       settings=settings, seed=seed, bar=bar)
    if bar is not None:
        bar.close()
    j = {"model": float(res["costs"].mean()), "oracle": float(ref["oracle"].mean()),
         "floor": float(ref["floor"].mean())}
    return {
        "method": "mpc-cem",
        "score": score(j["model"], j["oracle"], j["floor"]),
        "cost_model": j["model"], "cost_oracle": j["oracle"], "cost_floor": j["floor"],
        "episode_costs": {"model": res["costs"].tolist(), "oracle": ref["oracle"].tolist(),
                          "floor": ref["floor"].tolist()},
        "settings": settings.describe(), "cost": cost.describe(), "seed": int(seed),
        "floor": "zero input", "control_version": CONTROL_VERSION,
    }


def evaluate_lqr(task: Task, model, *, seed: int = 0, episodes: int = LQR_EPISODES,
                 steps: int = LQR_STEPS) -> dict[str, Any]:
    """Control score of an LQR designed on ``model``'s linearization at hover.

    See :mod:`dadbench.control.learned_lqr`; it is flown on the true system from the
    task's starts.

    Parameters
    ----------
    task : Task
        A task whose policy is ``lqr``.
    model : DynamicsModel or alike
        The learned model.
    seed : int
        The control evaluation's seed.
    episodes : int
        Flights.
    steps : int
        Control periods per flight.

    Returns
    -------
    dict
        The record's ``control`` part.
    """
    starts = start_states(task, episodes, seed)
    key = ("lqr", task.id, task.spec_hash, episodes, steps, int(seed))
    if key not in _REFS:
        floor = fly(task, None, starts, steps)
        cap = LQR_CAP * float(np.max(floor[np.isfinite(floor)], initial=1.0))
        _REFS[key] = {"oracle": fly(task, task.policy.ctrl.design["K"], starts, steps,
                                    cap=cap), "floor": np.minimum(floor, cap), "cap": cap}
    ref = _REFS[key]
    design = learned_gain(task, model)
    costs = fly(task, design["K"], starts, steps, cap=ref["cap"])
    j = {"model": float(costs.mean()), "oracle": float(ref["oracle"].mean()),
         "floor": float(ref["floor"].mean())}
    return {
        "method": "lqr-learned-linearization",
        "score": score(j["model"], j["oracle"], j["floor"]),
        "cost_model": j["model"], "cost_oracle": j["oracle"], "cost_floor": j["floor"],
        "episode_costs": {"model": costs.tolist(), "oracle": ref["oracle"].tolist(),
                          "floor": ref["floor"].tolist()},
        "cost_ratio": j["oracle"] / j["model"] if j["model"] > 0 else float("nan"),
        "capped_flights": int(np.sum(costs >= ref["cap"])), "cap": ref["cap"],
        "spectral_radius_learned": design["spectral_radius_learned"],
        "gain": np.asarray(design["K"]).tolist(),
        "settings": {"episodes": episodes, "steps": steps, "cap_factor": LQR_CAP},
        "seed": int(seed), "floor": "hover trim held open loop",
        "control_version": CONTROL_VERSION,
    }
