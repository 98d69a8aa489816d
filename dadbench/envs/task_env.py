"""A task's true (noise-free) system as a Gymnasium env, stepped by the simulator's core.

Every step goes through :mod:`dadbench.sim.step`, the functions the plain references of
the dataset generator use, and a closed-loop reset through
:func:`~dadbench.sim.closed_loop.draw_converged`: an episode is the dataset's trajectory
from the same start and inputs, bit for bit (noise aside).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import mujoco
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
from dadbench.errors import DadbenchError
from dadbench.sim.closed_loop import draw_converged
from dadbench.sim.simulate import sample_initial_state
from dadbench.sim.step import closed_loop_step, gym_step, step_interval
from dadbench.tasks.mjstate import STATE_SPEC, data_batch
from dadbench.tasks.sources import make_gym_env
from dadbench.tasks.task import TASK_KINDS, Task, get_task


class TaskEnv(HookMixin, gymnasium.Env):
    """A task's true (noise-free) MuJoCo system as a Gymnasium env.

    Parameters
    ----------
    task : str or Task
        Task id (``"pendulum-v0"``), bare name, TOML path or a loaded :class:`Task`.
    render_mode : None
        Rendering is not supported (only ``None``).
    reward_fn : callable ``(obs, action, next_obs) -> float``, optional
        The reward of a step, each argument a copy: obs, next_obs (d,), action (n_a,).
        Default: 0.0.
    termination_fn : callable ``(next_obs) -> bool``, optional
        ``terminated`` of a step. Default: never.
    max_steps : int, optional
        Steps until ``truncated`` (default ``simulation.steps - 1``, the dataset horizon).

    Attributes
    ----------
    task : Task
    observation_space : Box (d,) float64, the task's state vector
    action_space : Box (n_a,) float64; see the module docstring per task kind
    kind : {"controlled", "closed_loop", "autonomous"}

    Notes
    -----
    ``reset(seed=..., options={"state": s})`` starts from the full-physics state ``s``
    (nstate,), in ``mjSTATE_FULLPHYSICS`` layout as :func:`~dadbench.sim.simulate.sample_initial_state`
    returns it, instead of a draw (a closed loop's integrators start at 0, as in the data).
    Without it, ``reset`` draws from the task's initial-state distribution with the env's
    seeded ``np_random``; for a closed-loop task only starts that pass the controller's
    convergence check are kept, as in the dataset; a ``gymnasium:`` source uses its env's own
    seeded reset (``reset(seed=s)`` gives the start of a dataset trajectory whose
    :func:`~dadbench.sim.simulate.gym_seeds` seed is ``s``).
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str | Task = "pendulum-v0", render_mode: str | None = None, *,
                 reward_fn: RewardFn | None = None,
                 termination_fn: TerminationFn | None = None,
                 max_steps: int | None = None):
        if render_mode is not None:
            raise DadbenchError(f"render_mode {render_mode!r} is not supported by dadbench "
                                "envs: pass render_mode=None (use dadbench.viz.recording to visualise)")
        check_hooks(reward_fn, termination_fn)
        self.task = get_task(task)
        if not TASK_KINDS.get(self.task.kind).environment:
            raise DadbenchError(f"task {self.task.id} is a {self.task.kind} task, which has no "
                                "system to step as an environment: use a dynamics task")
        self.render_mode = None
        self.reward_fn, self.termination_fn = reward_fn, termination_fn
        self.max_steps = check_max_steps(max_steps, self.task.spec.simulation.steps - 1)
        t = self.task
        self.observation_space = obs_space(t.state_dim)
        self._gym = None
        ctrl = t.controller
        if t.n_inputs:
            self.kind = "controlled"
            lo, hi = t.policy.bounds()
            self._ids = np.asarray(t.policy.actuator_ids, dtype=np.int64)
        elif ctrl.closed_loop:
            self.kind = "closed_loop"
            lo, hi = ctrl.act_bounds()
            self._ids = np.asarray(ctrl.ctrl_ids, dtype=np.int64)
        else:
            self.kind = "autonomous"
            m = t.model
            lim = m.actuator_ctrllimited.astype(bool)
            lo = np.where(lim, m.actuator_ctrlrange[:, 0], -np.inf) if m.nu else np.zeros(0)
            hi = np.where(lim, m.actuator_ctrlrange[:, 1], np.inf) if m.nu else np.zeros(0)
            self._ids = np.arange(m.nu, dtype=np.int64)
        self.action_space = box(lo, hi)
        if t.source.kind == "gymnasium":
            self._gym = make_gym_env(t.source.name, where=str(t.path))
            self._model = self._gym.unwrapped.model
            self._model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
            self._data = self._gym.unwrapped.data
        else:
            self._model = t.model
            self._data = mujoco.MjData(self._model)
        self._z = ctrl.reset_state(1)
        self._t = 0
        self._obs = None

    # ---- state ---------------------------------------------------------------------
    def physics_state(self) -> np.ndarray:
        """The current full-physics state (nstate,), ``mjSTATE_FULLPHYSICS`` layout."""
        out = np.empty(mujoco.mj_stateSize(self._model, STATE_SPEC))
        mujoco.mj_getState(self._model, self._data, out, STATE_SPEC)
        return out

    def _observe(self) -> np.ndarray:
        return self.task.observe(data_batch(self._data, self._z))[0].astype(np.float64)

    def _set_state(self, state) -> None:
        nstate = mujoco.mj_stateSize(self._model, STATE_SPEC)
        s = np.asarray(state, dtype=np.float64)
        if s.shape != (nstate,):
            raise DadbenchError(f"task {self.task.id}: options['state'] has shape {s.shape}, "
                                f"the full-physics state ({nstate},): pass one row of "
                                "dadbench.sim.simulate.sample_initial_state")
        mujoco.mj_setState(self._model, self._data, s, STATE_SPEC)

    def _draw_start(self) -> np.ndarray:
        """A start from the task's distribution; under a controller, one that converges."""
        t, ctrl = self.task, self.task.controller
        first = sample_initial_state(t, self.np_random, 1)
        if not ctrl.closed_loop:
            return first[0]
        states, _, _, _ = draw_converged(
            ctrl, first, lambda n: sample_initial_state(t, self.np_random, n),
            where=f"task {t.id}", threads=1)
        return states[0]

    # ---- gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode. See the class notes for the options.

        Parameters
        ----------
        seed : int or None
            Seeds ``np_random`` (the start draw).
        options : dict or None
            ``{"state": s}`` starts from the full-physics state ``s``.

        Returns
        -------
        obs : (d,) array
        info : dict
        """
        super().reset(seed=seed)
        state = reset_option(options, "state", "TaskEnv")
        if self._gym is not None:
            self._gym.unwrapped.reset(seed=seed)
            if state is not None:
                self._set_state(state)
        else:
            mujoco.mj_resetData(self._model, self._data)
            self._set_state(self._draw_start() if state is None else state)
        self._z = self.task.controller.reset_state(1)  # integrators start at 0
        self._t = 0
        self._obs = self._observe()
        return self._obs.copy(), {"step": 0}

    def step(self, action):
        """One recorded interval.

        Parameters
        ----------
        action : array-like
            The action (see the module docstring per task kind).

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
        if self._obs is None:
            raise DadbenchError("step() before reset(): call env.reset() first")
        a = check_action(action, self.action_space.shape[0], f"task {self.task.id}")
        info: dict[str, Any] = {}
        if self._gym is not None:
            gym_step(self._gym.unwrapped, a)
        elif self.kind == "closed_loop":
            ctrl = self.task.controller
            for _ in range(ctrl.record_every):
                u, self._z = closed_loop_step(ctrl, self._model, self._data, self._z,
                                              offset=a[None])
            info["command"] = u.copy()
        else:
            step_interval(self._model, self._data, self.task.substeps, ids=self._ids, u=a)
        self._t += 1
        obs, self._obs = self._obs, self._observe()
        info["step"] = self._t
        return (self._obs.copy(), self._reward(obs, a, self._obs), self._terminated(self._obs),
                self._t >= self.max_steps, info)

    def close(self):
        """Close the ``gymnasium:`` source's env, if one was made."""
        if self._gym is not None:
            self._gym.close()
            self._gym = None
