"""Gymnasium environments: every task's true system, and a learned model as a simulator.

:class:`TaskEnv` simulates a task's **true** MuJoCo system, one env step per recorded
interval ``dt``; its observation is the task's state vector (the same channels as the
dataset). :class:`LearnedDynamicsEnv` wraps a fitted one-step model the same way, so that
a policy can be trained or tested inside the learned simulator and then on the true one.

Importing this module registers every bundled task as ``dadbench/<CamelName>-v<k>``
(``pendulum-v0`` -> ``dadbench/Pendulum-v0``, ``helicopter-clean-v0`` ->
``dadbench/HelicopterClean-v0``). Gymnasium 1.x loads no plugin entry points, so::

    import gymnasium
    import dadbench.envs

    gymnasium.register_envs(dadbench.envs)   # a no-op that keeps linters quiet
    env = gymnasium.make("dadbench/Helicopter-v0")

or, without the import, ``gymnasium.make("dadbench.envs:dadbench/Helicopter-v0")``.

Action, per task kind (see ``docs/gymnasium.md``):

* **controlled** (a ``[policy]``, n_u > 0): the policy's inputs, ``Box(lo, hi)`` from
  :meth:`policy.bounds`, written into ``data.ctrl[actuator_ids]`` (other actuators 0) and
  held over the interval's ``task.substeps`` MuJoCo steps, as in
  :func:`~dadbench.sim.simulate.simulate_plain`; a ``gymnasium:`` source is stepped through its
  own ``gymnasium.make`` env, as in :func:`~dadbench.sim.simulate.collect_gym`.
* **closed loop** (a ``[controller]`` such as the helicopter's LQR): the action is an
  *additive offset* to the LQR command, ``Box(-w/2, w/2)`` with ``w`` the width of each
  controlled actuator's ctrlrange; the LQR runs inside the step exactly as in
  :func:`~dadbench.tasks.lqr.closed_loop_plain`, and its integrators are part of the state.
  A zero action reproduces the dataset's (noise-free) closed loop.
* **autonomous**: the actuators' ``ctrl`` (``Box`` from the ctrlrange; the data were
  collected with ``ctrl = 0``), or an empty ``Box`` of shape (0,) when the model has no
  actuators (pendulum, cartpole).

The env is noise-free: the task's process and sensor noise are not applied. Reward is
0.0 and ``terminated`` is False unless the hooks say otherwise; ``truncated`` becomes True
after ``max_steps`` steps (default ``simulation.steps - 1``, the dataset horizon).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from dadbench.errors import DadbenchError
from dadbench.sim.simulate import STATE_SPEC, sample_initial_state
from dadbench.tasks.channels import SimBatch
from dadbench.tasks.task import Task, discover_tasks, get_task

#: Namespace of the registered ids.
NAMESPACE = "dadbench"

RewardFn = Callable[[np.ndarray, np.ndarray, np.ndarray], float]
TerminationFn = Callable[[np.ndarray], bool]

__all__ = ["LearnedDynamicsEnv", "TaskEnv", "env_id", "register_envs"]


# --------------------------------------------------------------------------------------
# registration


def env_id(task_id: str) -> str:
    """The Gymnasium id of a task id: ``helicopter-clean-v0`` -> ``dadbench/HelicopterClean-v0``."""
    name, sep, version = task_id.rpartition("-v")
    if not sep or not version.isdigit():
        raise DadbenchError(f"task id {task_id!r} has no version suffix: name it like "
                            "'name-v0'")
    camel = "".join(p[:1].upper() + p[1:] for p in re.split(r"[-_.]+", name) if p)
    return f"{NAMESPACE}/{camel}-v{int(version)}"


def register_envs(folder: str | Path | None = None) -> list[str]:
    """Register every task in ``folder`` (default: the bundled tasks) with Gymnasium.

    Idempotent: an id already in the registry is left as it is. The entry point is lazy
    (``"dadbench.envs:TaskEnv"``, kwargs ``{"task": <id or TOML path>}``); nothing is built
    until ``gymnasium.make``.

    Returns
    -------
    The Gymnasium ids of the tasks found, in task-id order.
    """
    ids = []
    for tid, path in discover_tasks(None if folder is None else Path(folder)).items():
        try:
            gid = env_id(tid)
        except DadbenchError:
            continue  # a malformed task file is reported when it is loaded, not here
        if gid not in gymnasium.registry:
            ref = tid if folder is None else str(path)
            gymnasium.register(id=gid, entry_point="dadbench.envs:TaskEnv",
                               kwargs={"task": ref})
        ids.append(gid)
    return ids


# --------------------------------------------------------------------------------------
# shared helpers


def _obs_space(d: int) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape=(d,), dtype=np.float64)


def _box(lo: np.ndarray, hi: np.ndarray) -> spaces.Box:
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return spaces.Box(lo, hi, shape=lo.shape, dtype=np.float64)


def _action(action, n: int, where: str) -> np.ndarray:
    a = np.asarray(action, dtype=np.float64)
    if a.size != n:
        raise DadbenchError(f"{where}: the action has {a.size} values, the action space "
                            f"{n}: pass an array of shape ({n},)")
    return a.reshape(n)


def _reset_option(options: dict | None, key: str, owner: str):
    """The one reset option ``owner`` takes (or None); any other key is an error."""
    options = dict(options or {})
    value = options.pop(key, None)
    if options:
        raise DadbenchError(f"unknown reset option {next(iter(options))!r}: {owner} takes "
                            f"only {key!r}")
    return value


def _check_hooks(reward_fn, termination_fn) -> None:
    for name, fn in (("reward_fn", reward_fn), ("termination_fn", termination_fn)):
        if fn is not None and not callable(fn):
            raise DadbenchError(f"{name} must be a callable or None, got "
                                f"{type(fn).__name__}: pass a function")


def _check_max_steps(max_steps, default: int) -> int:
    if max_steps is None:
        return default
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) \
            or max_steps < 1:
        raise DadbenchError(f"max_steps must be a positive integer, got {max_steps!r}: "
                            "fix the value")
    return int(max_steps)


class _HookMixin:
    """Reward and termination hooks shared by both envs."""

    reward_fn: RewardFn | None
    termination_fn: TerminationFn | None

    def _reward(self, obs, action, next_obs) -> float:
        if self.reward_fn is None:
            return 0.0
        return float(self.reward_fn(obs.copy(), action.copy(), next_obs.copy()))

    def _terminated(self, next_obs) -> bool:
        if self.termination_fn is None:
            return False
        return bool(self.termination_fn(next_obs.copy()))


# --------------------------------------------------------------------------------------
# the true system


class TaskEnv(_HookMixin, gymnasium.Env):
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
        _check_hooks(reward_fn, termination_fn)
        self.task = get_task(task)
        self.render_mode = None
        self.reward_fn, self.termination_fn = reward_fn, termination_fn
        self.max_steps = _check_max_steps(max_steps, self.task.spec.simulation.steps - 1)
        t = self.task
        self.observation_space = _obs_space(t.state_dim)
        self._gym = None
        ctrl = t.controller
        if t.n_inputs:
            self.kind = "controlled"
            lo, hi = t.policy.bounds()
            self._ids = np.asarray(t.policy.actuator_ids, dtype=np.int64)
        elif ctrl.closed_loop:
            self.kind = "closed_loop"
            half = (ctrl.u_hi - ctrl.u_lo) / 2
            lo, hi = -half, half
            self._ids = np.asarray(ctrl.ctrl_ids, dtype=np.int64)
        else:
            self.kind = "autonomous"
            m = t.model
            lim = m.actuator_ctrllimited.astype(bool)
            lo = np.where(lim, m.actuator_ctrlrange[:, 0], -np.inf) if m.nu else np.zeros(0)
            hi = np.where(lim, m.actuator_ctrlrange[:, 1], np.inf) if m.nu else np.zeros(0)
            self._ids = np.arange(m.nu, dtype=np.int64)
        self.action_space = _box(lo, hi)
        if t.source.kind == "gymnasium":
            from dadbench.tasks.sources import make_gym_env

            self._gym = make_gym_env(t.source.name, where=str(t.path))
            self._model = self._gym.unwrapped.model
            self._model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
            self._data = self._gym.unwrapped.data
            self._gym_dtype = self._gym.action_space.dtype
        else:
            self._model = t.model
            self._data = mujoco.MjData(self._model)
        self._z = np.zeros((1, ctrl.state_dim))
        self._t = 0
        self._obs = None

    # ---- state ---------------------------------------------------------------------
    def physics_state(self) -> np.ndarray:
        """The current full-physics state (nstate,), ``mjSTATE_FULLPHYSICS`` layout."""
        out = np.empty(mujoco.mj_stateSize(self._model, STATE_SPEC))
        mujoco.mj_getState(self._model, self._data, out, STATE_SPEC)
        return out

    def _observe(self) -> np.ndarray:
        d = self._data
        batch = SimBatch(qpos=d.qpos[None].copy(), qvel=d.qvel[None].copy(),
                         act=d.act[None].copy(), controller=self._z.copy())
        return self.task.observe(batch)[0].astype(np.float64)

    def _set_state(self, state) -> None:
        nstate = mujoco.mj_stateSize(self._model, STATE_SPEC)
        s = np.asarray(state, dtype=np.float64)
        if s.shape != (nstate,):
            raise DadbenchError(f"task {self.task.id}: options['state'] has shape {s.shape}, "
                                f"the full-physics state ({nstate},): pass one row of "
                                "dadbench.sim.simulate.sample_initial_state")
        mujoco.mj_setState(self._model, self._data, s, STATE_SPEC)

    def _draw_start(self) -> np.ndarray:
        t, ctrl = self.task, self.task.controller
        if not ctrl.closed_loop:
            return sample_initial_state(t, self.np_random, 1)[0]
        from dadbench.tasks.lqr import closed_loop

        for _ in range(ctrl.spec.max_rounds):
            s = sample_initial_state(t, self.np_random, 1)
            _, final = closed_loop(ctrl, s, ctrl.check_periods, threads=1, record_until=0)
            if ctrl.converged(final)[0]:
                return s[0]
        raise DadbenchError(f"task {t.id}: no start converged in {ctrl.spec.max_rounds} "
                            "draws: shrink the initial-state ranges")

    # ---- gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; returns ``(obs (d,), info)``. See the class notes for options."""
        super().reset(seed=seed)
        state = _reset_option(options, "state", "TaskEnv")
        if self._gym is not None:
            self._gym.unwrapped.reset(seed=seed)
            if state is not None:
                self._set_state(state)
        else:
            mujoco.mj_resetData(self._model, self._data)
            self._set_state(self._draw_start() if state is None else state)
        self._z = np.zeros_like(self._z)
        self._t = 0
        self._obs = self._observe()
        return self._obs.copy(), {"step": 0}

    def step(self, action):
        """One recorded interval; returns ``(obs, reward, terminated, truncated, info)``."""
        if self._obs is None:
            raise DadbenchError("step() before reset(): call env.reset() first")
        a = _action(action, self.action_space.shape[0], f"task {self.task.id}")
        m, d = self._model, self._data
        info: dict[str, Any] = {}
        if self._gym is not None:
            self._gym.unwrapped.step(a.astype(self._gym_dtype))
        elif self.kind == "closed_loop":
            ctrl = self.task.controller
            for _ in range(ctrl.record_every):
                x = (d.qpos[None].copy(), d.qvel[None].copy(), d.act[None].copy())
                e = ctrl.error(*x)
                u = ctrl.command(e, self._z, a[None])[0]
                d.ctrl[ctrl.ctrl_ids] = u
                for _ in range(ctrl.nsub):
                    mujoco.mj_step(m, d)
                self._z = ctrl.integrate(self._z, e)
            info["command"] = u.copy()
        else:
            for _ in range(self.task.substeps):
                d.ctrl[:] = 0.0
                d.ctrl[self._ids] = a
                mujoco.mj_step(m, d)
        self._t += 1
        obs, nxt = self._obs, self._observe()
        self._obs = nxt
        reward = self._reward(obs, a, nxt)
        terminated = self._terminated(nxt)
        info["step"] = self._t
        return nxt.copy(), reward, terminated, self._t >= self.max_steps, info

    def close(self):
        if self._gym is not None:
            self._gym.close()
            self._gym = None


# --------------------------------------------------------------------------------------
# the learned simulator


class LearnedDynamicsEnv(_HookMixin, gymnasium.Env):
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
        _check_hooks(reward_fn, termination_fn)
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
        self.max_steps = _check_max_steps(max_steps, t.spec.simulation.steps - 1)
        self.observation_space = _obs_space(d)
        if n_u:
            self.action_space = _box(*t.policy.bounds())
        else:
            self.action_space = _box(np.zeros(0), np.zeros(0))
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
        """Start an episode; returns ``(obs (d,), info)``."""
        super().reset(seed=seed)
        x0 = _reset_option(options, "x0", "LearnedDynamicsEnv")
        if x0 is not None:
            x0 = np.asarray(x0, dtype=np.float64)
            if x0.shape != (self.task.state_dim,):
                raise DadbenchError(f"options['x0'] has shape {x0.shape}, the state "
                                    f"({self.task.state_dim},): pass one state vector")
        self._x = np.array(self._start() if x0 is None else x0, dtype=np.float64)
        self._t = 0
        return self._x.copy(), {"step": 0}

    def step(self, action):
        """One model step; returns ``(obs, reward, terminated, truncated, info)``."""
        if self._x is None:
            raise DadbenchError("step() before reset(): call env.reset() first")
        a = _action(action, self.n_inputs, "LearnedDynamicsEnv")
        x = self._x
        with np.errstate(over="ignore", invalid="ignore"):
            if self.n_inputs:
                u = np.clip(a, self.action_space.low, self.action_space.high)
                raw = self.model.predict(x[None], u[None])
            else:
                raw = self.model.predict(x[None])
        nxt = np.asarray(raw, dtype=np.float64).reshape(x.shape)
        finite = bool(np.all(np.isfinite(nxt)))
        inside = finite and (self.bounds is None or bool(
            np.all((nxt >= self.bounds[0]) & (nxt <= self.bounds[1]))))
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
        if self._true is not None:
            self._true.close()
            self._true = None


register_envs()
