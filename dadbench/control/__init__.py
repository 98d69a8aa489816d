"""Control with the learned model: MPC, its oracle and floor, and the control score.

- :mod:`~dadbench.control.cost`: the task's quadratic ``[cost]`` on the state channels;
- :mod:`~dadbench.control.truth`: episode starts, batched true rollouts (the oracle's
  model) and the simulator as a state-vector model;
- :mod:`~dadbench.control.mpc`: the cross-entropy-method planner and the episodes;
- :mod:`~dadbench.control.evaluate`: the score
  ``(J_model - J_floor) / (J_oracle - J_floor)`` that run records carry.
"""

from dadbench.control.cost import QuadraticCost, task_cost
from dadbench.control.evaluate import (
    CONTROL_VERSION,
    check_mpc_task,
    control_config,
    evaluate_control,
    mpc_episodes,
    references,
    score,
)
from dadbench.control.mpc import MPCSettings, cem_plan, run_episodes
from dadbench.control.truth import TrueModel, TrueSystem, start_states

__all__ = ["CONTROL_VERSION", "MPCSettings", "QuadraticCost", "TrueModel", "TrueSystem",
           "cem_plan", "check_mpc_task", "control_config", "evaluate_control", "mpc_episodes", "references",
           "run_episodes", "score", "start_states", "task_cost"]
