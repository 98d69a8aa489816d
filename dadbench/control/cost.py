"""The stage cost a controller minimises: the task's quadratic ``[cost]`` table.

``c(x, u) = sum_i w_i (x_i - x*_i)^2 + r ||u||^2`` on the task's state channels (the
vector a learned model predicts), so the planner can score a learned model's predictions
and the true simulator's with one function. The dm_control and Gymnasium rewards are
functions of the physics (site positions, the env's own terms), not of the channel
vector a learned model predicts, so controlled tasks declare a quadratic cost instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dadbench.errors import DadbenchError, unknown_name

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

__all__ = ["QuadraticCost", "task_cost"]


@dataclass(frozen=True)
class QuadraticCost:
    """``c(x, u) = sum_i weights_i (x_i - target_i)^2 + input_weight ||u||^2``.

    Parameters
    ----------
    weights : (d,) array
        Weight of each state channel.
    target : (d,) array
        Target of each state channel.
    input_weight : float
        Weight of the squared input norm.
    """

    weights: np.ndarray
    target: np.ndarray
    input_weight: float = 0.0

    def __call__(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Stage costs of states X reached under inputs U.

        Parameters
        ----------
        X : (..., d) array
            States.
        U : (..., n_u) array
            Inputs.

        Returns
        -------
        (...) array
        """
        e = X - self.target
        return np.sum(self.weights * e * e, axis=-1) + self.input_weight * np.sum(U * U, axis=-1)

    def describe(self) -> dict:
        """The cost as plain lists (JSON-able)."""
        return {"weights": self.weights.tolist(), "target": self.target.tolist(),
                "input_weight": float(self.input_weight)}


def task_cost(task: Task) -> QuadraticCost:
    """The task's ``[cost]`` as a :class:`QuadraticCost`.

    Parameters
    ----------
    task : Task
        A controlled task.

    Returns
    -------
    QuadraticCost

    Raises
    ------
    DadbenchError
        The task has no inputs or no ``[cost]`` table, or the table names a channel the
        task does not have (one line, with the fix).
    """
    if task.n_inputs == 0:
        raise DadbenchError(f"task {task.id} has no inputs (n_u = 0), so there is nothing to "
                            "control: ask for a control score on a controlled task (a task "
                            "with a [policy], e.g. dmc-cartpole)")
    spec = task.spec.cost
    if spec is None:
        raise DadbenchError(f"{task.path}: task {task.id} has no [cost] table: add one, e.g. "
                            "[cost] state = { \"cos(hinge)\" = 1.0 } target = { ... } "
                            "input = 0.01")
    names = task.channel_names
    w, t = np.zeros(len(names)), np.zeros(len(names))
    for part, arr in (("state", w), ("target", t)):
        for key, value in getattr(spec, part).items():
            if key not in names:
                raise DadbenchError(f"{task.path}: key 'cost.{part}.{key}': "
                                    f"{unknown_name('state channel', key, names)}")
            if not np.isfinite(value) or (part == "state" and value < 0):
                raise DadbenchError(f"{task.path}: key 'cost.{part}.{key}' = {value}: give a "
                                    "finite" + (" non-negative" if part == "state" else "")
                                    + " number")
            arr[names.index(key)] = float(value)
    if not np.any(w > 0):
        raise DadbenchError(f"{task.path}: key 'cost.state' weighs no channel: give at least "
                            "one positive weight")
    return QuadraticCost(weights=w, target=t, input_weight=float(spec.input))
