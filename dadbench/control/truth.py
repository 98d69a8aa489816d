"""The true system for control: starts, batched true rollouts, and the true model.

Control episodes run on the task's own MjModel (for a ``gymnasium:`` source, the env's
model, stepped ``dt / timestep`` steps per interval with the command held, which is what
the env's ``step`` does). :class:`TrueSystem` rolls many copies of one full-physics
state forward under candidate inputs through ``mujoco.rollout`` (the oracle planner's
model). :class:`TrueModel` wraps the simulator as a state-vector model with the
interface of a learned :class:`~dadbench.model.dynamics.DynamicsModel` (the tests'
"perfect learner", and, with wrong parameters, a deliberately wrong one).
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

import dadbench.seeding as seeding
from dadbench.errors import DadbenchError
from dadbench.model.rollout import RolloutResult
from dadbench.sim.simulate import sample_initial_state
from dadbench.tasks.mjstate import STATE_SPEC, split_state, state_offsets
from dadbench.tasks.policies import full_ctrl
from dadbench.tasks.shift import apply_model_changes

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

__all__ = ["TrueModel", "TrueSystem", "start_states"]


def start_states(task: Task, n: int, seed: int) -> np.ndarray:
    """``n`` episode starts from the task's start distribution.

    A ``gymnasium:`` source starts from its env's seeded ``reset``; any other from the
    task's ``[initial_state]`` ranges.

    Parameters
    ----------
    task : Task
        The task.
    n : int
        Starts.
    seed : int
        The control evaluation's own.

    Returns
    -------
    (n, nstate) array
    """
    rng = seeding.rng(seed, "control", "starts")
    if task.source.kind != "gymnasium":
        return sample_initial_state(task, rng, n)
    env, m = task.gym_env, task.model
    out = np.empty((n, mujoco.mj_stateSize(m, STATE_SPEC)))
    for k, s in enumerate(rng.integers(0, 2**31 - 1, size=n)):
        env.reset(seed=int(s))
        mujoco.mj_getState(m, env.unwrapped.data, out[k], STATE_SPEC)
    return out


class TrueSystem:
    """Batched true rollouts of one task: full-physics states under interval inputs.

    Parameters
    ----------
    task : Task
        A controlled task.
    model : mujoco.MjModel or None
        Default ``task.model`` (a changed copy makes a wrong system).
    threads : int
        MuJoCo threads for :meth:`roll`.
    """

    def __init__(self, task: Task, *, model: mujoco.MjModel | None = None, threads: int = 1):
        self.task = task
        self.model = task.model if model is None else model
        self.sub = task.substeps
        self.datas = [mujoco.MjData(self.model) for _ in range(max(1, int(threads)))]

    def roll(self, states: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Full-physics states at the end of each interval.

        Parameters
        ----------
        states : (N, nstate) or (nstate,) array
            Start(s).
        U : (N, H, n_u) array
            Inputs held per interval.

        Returns
        -------
        (N, H, nstate) array
        """
        N, H = U.shape[:2]
        init = np.broadcast_to(states, (N, states.shape[-1]))
        ctrl = np.repeat(full_ctrl(self.task, U), self.sub, axis=1)
        datas = self.datas if len(self.datas) > 1 else self.datas[0]
        out, _ = mj_rollout.rollout(self.model, datas, np.ascontiguousarray(init),
                                    np.ascontiguousarray(ctrl),
                                    control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
                                    nstep=H * self.sub)
        return out[:, self.sub - 1 :: self.sub]

    def observe(self, states: np.ndarray) -> np.ndarray:
        """State vectors of full-physics states.

        Parameters
        ----------
        states : (..., nstate) array
            Full-physics states.

        Returns
        -------
        (..., d) array
        """
        lead = states.shape[:-1]
        return self.task.observe(split_state(self.model, states.reshape(-1, states.shape[-1]))
                                 ).reshape(*lead, -1)


class TrueModel:
    """The simulator as a state-vector model, like a learned ``DynamicsModel``.

    It has ``rollout(x0, steps, inputs=)`` as
    :class:`~dadbench.model.dynamics.DynamicsModel` does. A state vector is mapped back to a
    full-physics state through the channels (joint positions by each channel's
    ``write_qpos``, velocities by ``joint_vel`` channels), so the task's channels must
    determine every position and velocity.

    Parameters
    ----------
    task : Task
        The task.
    changes : dict or None
        ``{"<element>.<name>.<attribute>": value}`` applied to a copy of the model
        (:func:`~dadbench.tasks.shift.apply_model_changes`): a wrong model.

    Raises
    ------
    DadbenchError
        Channels that do not determine every position and velocity.
    """

    def __init__(self, task: Task, changes: dict[str, Any] | None = None):
        m = task.model
        if changes:
            m = mujoco.MjModel.from_xml_string(task.xml.decode()) if (
                task.source.kind == "mjcf") else _copy_model(m)
            m.opt.disableflags = task.model.opt.disableflags
            apply_model_changes(m, changes, where="TrueModel: key 'changes")
        self.system = TrueSystem(task, model=m)
        self.task, self.n_inputs = task, task.n_inputs
        covered = np.zeros(m.nv, bool)
        for ch in task.channels:
            if ch.kind == "joint_vel":
                covered[ch.vadr] = True
        if m.na or not covered.all():
            raise DadbenchError(f"task {task.id}: its channels do not determine every "
                                "velocity (or it has actuator activations), so it has no "
                                "true state-vector model: use a task whose state holds "
                                "every joint velocity")
        self._base = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
        d = mujoco.MjData(m)
        mujoco.mj_getState(m, d, self._base, STATE_SPEC)
        self._off = state_offsets(m)

    def full_state(self, X: np.ndarray) -> np.ndarray:
        """Full-physics states of state vectors X.

        Parameters
        ----------
        X : (N, d) array
            State vectors.

        Returns
        -------
        (N, nstate) array
        """
        m = self.system.model
        qpos, qvel = np.tile(m.qpos0, (len(X), 1)), np.zeros((len(X), m.nv))
        i = 0
        for ch in self.task.channels:
            n = len(ch.names())
            ch.write_qpos(X[:, i : i + n], qpos)
            if ch.kind == "joint_vel":
                qvel[:, ch.vadr] = X[:, i]
            i += n
        out = np.tile(self._base, (len(X), 1))
        out[:, self._off[mujoco.mjtState.mjSTATE_QPOS]] = qpos
        out[:, self._off[mujoco.mjtState.mjSTATE_QVEL]] = qvel
        return out

    def rollout(self, x0: np.ndarray, steps: int, *, inputs=None, out=None) -> RolloutResult:
        """Rollout from state vectors x0 under inputs.

        Parameters
        ----------
        x0 : (N, d) array
            Start state vectors.
        steps : int
            Intervals.
        inputs : (N, steps, n_u) array or None
            Inputs.
        out : array or None
            Unused (the interface of ``DynamicsModel.rollout``).

        Returns
        -------
        RolloutResult
            States (N, steps + 1, d).
        """
        x0 = np.asarray(x0, dtype=np.float64)
        full = self.system.roll(self.full_state(x0), inputs)
        states = np.concatenate([x0[:, None], self.system.observe(full)], axis=1)
        return RolloutResult(states=states, diverged_at=np.full(len(x0), -1, np.int64))


def _copy_model(m: mujoco.MjModel) -> mujoco.MjModel:
    return copy.copy(m)
