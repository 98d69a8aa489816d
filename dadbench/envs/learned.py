"""A fitted one-step model of a task as a Gymnasium env (a learned simulator)."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from dadbench.envs._common import (
    HookMixin,
    RewardFn,
    TerminationFn,
    box,
    check_action,
    check_hooks,
    check_max_steps,
    obs_space,
    reset_option,
)
from dadbench.envs.task_env import TaskEnv
from dadbench.errors import DadbenchError
from dadbench.model.rollout import in_bounds
from dadbench.tasks.task import Task, get_task


class LearnedDynamicsEnv(HookMixin, gymnasium.Env):
    """A fitted one-step model of a task as a Gymnasium env (a learned simulator).

    ``step(u)`` returns ``x_next = model.predict(x[None], u[None])[0]`` (without ``u`` for
    an autonomous model), so an episode's states equal ``model.rollout(x0[None], n,
    inputs=U[None]).states[0]`` until it terminates.

    Parameters
    ----------
    model : fitted learner or DynamicsModel
        Anything with ``predict(X, U=None)``, ``n_inputs`` and ``bounds``.
    task : str or Task
        The task the model was fitted on (spaces, start distribution, horizon).
    reward_fn : callable ``(obs, action, next_obs) -> float``, optional
        Default: 0.0.
    termination_fn : callable ``(next_obs) -> bool``, optional
        Replaces the default rule: terminate when the prediction leaves the model's bound
        box ``model.bounds`` (the rollout's divergence rule). A non-finite prediction
        always terminates (the env then holds the last finite state).
    initial_states : (N, d) array, optional
        Starts; ``reset`` picks a row with ``np_random``. Default: a draw from the task's
        initial-state distribution through :class:`TaskEnv` (the true system's start,
        observed noise-free).
    max_steps : int, optional
        Steps until ``truncated`` (default ``simulation.steps - 1``).

    Attributes
    ----------
    observation_space : Box (d,) float64
    action_space : Box (n_u,) float64 over the policy's bounds; actions are clipped to it,
        as MuJoCo clamps ``ctrl`` to the ctrlrange. Shape (0,) for an autonomous task
        (the helicopter's closed loop included: the model never saw the offsets).

    Notes
    -----
    ``reset(options={"x0": x})`` starts from the state vector ``x`` (d,). ``info`` carries
    ``"step"`` and ``"in_bounds"`` (whether the prediction lies in ``model.bounds``).
    """

    metadata = {"render_modes": []}

    def __init__(self, model, task: str | Task, *, reward_fn: RewardFn | None = None,
                 termination_fn: TerminationFn | None = None,
                 initial_states: np.ndarray | None = None,
                 max_steps: int | None = None):
        if not callable(getattr(model, "predict", None)):
            raise DadbenchError(f"model must be a fitted learner or DynamicsModel, got "
                                f"{type(model).__name__}: fit the learner first")
        try:
            n_u = int(model.n_inputs)
            bounds = model.bounds
        except AttributeError:
            raise DadbenchError(f"{type(model).__name__} has no fitted model (no n_inputs / "
                                "bounds): fit the learner first") from None
        check_hooks(reward_fn, termination_fn)
        self.task = get_task(task)
        self.model = model
        self.render_mode = None
        self.reward_fn, self.termination_fn = reward_fn, termination_fn
        t = self.task
        if n_u != t.n_inputs:
            raise DadbenchError(f"the model takes {n_u} inputs, task {t.id} has {t.n_inputs}: "
                                "wrap a model fitted on this task")
        self.n_inputs = n_u
        d = t.state_dim
        self.bounds = None if bounds is None else (np.asarray(bounds[0], dtype=np.float64),
                                                   np.asarray(bounds[1], dtype=np.float64))
        if not t.fixed_dim:  # [pca] variance: the model's data chose the dimension
            seen = (self.bounds[0].size if self.bounds is not None else
                    np.shape(initial_states)[-1] if initial_states is not None else d)
            d = seen if t.channels_of(seen) is not None else d
        self.state_dim = d
        if self.bounds is not None and self.bounds[0].shape != (d,):
            raise DadbenchError(f"the model's bounds have {self.bounds[0].size} channels, task "
                                f"{t.id} {d}: wrap a model fitted on this task")
        if initial_states is not None:
            initial_states = np.asarray(initial_states, dtype=np.float64)
            if initial_states.ndim != 2 or initial_states.shape[1] != d \
                    or initial_states.shape[0] == 0:
                raise DadbenchError(f"initial_states must have shape (N, {d}) with N >= 1, got "
                                    f"{initial_states.shape}: pass states of task {t.id}")
        self.initial_states = initial_states
        self.max_steps = check_max_steps(max_steps, t.spec.simulation.steps - 1)
        self.observation_space = obs_space(d)
        if n_u:
            self.action_space = box(*t.policy.bounds())
        else:
            self.action_space = box(np.zeros(0), np.zeros(0))
        self._true: TaskEnv | None = None
        self._x = None
        self._t = 0

    def _start(self) -> np.ndarray:
        if self.initial_states is not None:
            return self.initial_states[int(self.np_random.integers(len(self.initial_states)))]
        if self._true is None:
            self._true = TaskEnv(self.task)
        x, _ = self._true.reset(seed=int(self.np_random.integers(2**31 - 1)))
        return x

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode.

        Parameters
        ----------
        seed : int or None
            Seeds ``np_random`` (the start draw).
        options : dict or None
            ``{"x0": x}`` starts from the state vector ``x`` (d,).

        Returns
        -------
        obs : (d,) array
        info : dict

        Raises
        ------
        DadbenchError
            An ``x0`` of the wrong shape, or another option.
        """
        super().reset(seed=seed)
        x0 = reset_option(options, "x0", "LearnedDynamicsEnv")
        if x0 is not None:
            x0 = np.asarray(x0, dtype=np.float64)
            if x0.shape != (self.state_dim,):
                raise DadbenchError(f"options['x0'] has shape {x0.shape}, the state "
                                    f"({self.state_dim},): pass one state vector")
        self._x = np.array(self._start() if x0 is None else x0, dtype=np.float64)
        self._t = 0
        return self._x.copy(), {"step": 0}

    def step(self, action):
        """One model step.

        Parameters
        ----------
        action : array-like
            The input (n_u,), clipped to the action space.

        Returns
        -------
        obs : (d,) array
        reward : float
        terminated : bool
        truncated : bool
        info : dict

        Raises
        ------
        DadbenchError
            ``step`` before ``reset``, or an action of the wrong size.
        """
        if self._x is None:
            raise DadbenchError("step() before reset(): call env.reset() first")
        a = check_action(action, self.n_inputs, "LearnedDynamicsEnv")
        x = self._x
        with np.errstate(over="ignore", invalid="ignore"):
            if self.n_inputs:
                u = np.clip(a, self.action_space.low, self.action_space.high)
                raw = self.model.predict(x[None], u[None])
            else:
                raw = self.model.predict(x[None])
        nxt = np.asarray(raw, dtype=np.float64).reshape(x.shape)
        finite = bool(np.all(np.isfinite(nxt)))
        inside = bool(in_bounds(nxt[None], self.bounds)[0])  # the rollout's one rule
        if not finite:
            nxt = x.copy()  # hold the last finite state, as the rollout does
        self._t += 1
        reward = self._reward(x, a, nxt)
        if self.termination_fn is None:
            terminated = not inside
        else:
            terminated = (not finite) or self._terminated(nxt)
        self._x = nxt
        info = {"step": self._t, "in_bounds": inside}
        return nxt.copy(), reward, terminated, self._t >= self.max_steps, info

    def close(self):
        """Close the true-system env used for start draws, if one was made."""
        if self._true is not None:
            self._true.close()
            self._true = None
