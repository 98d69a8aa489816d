"""LQR on a learned model's linearization at hover, flown on the true system.

For a task whose data-collection policy is the ``lqr`` type (``helicopter-inputs-v0``):

1. :func:`linearize` takes central differences of the learned one-step model
   ``x_{t+1} = f(x_t, u_t)`` at the hover state vector and trim commands;
2. :func:`tangent_map` maps MuJoCo's tangent space (2 nv + na: position, rotation vector,
   velocities, activations) to the state channels at hover, so the learned matrices are
   brought to the coordinates of the task's own design (``P^+ A P``, ``P^+ B``);
3. :func:`augment` adds the task's integrators exactly as
   :attr:`~dadbench.tasks.lqr.LQRController.design` does, and :func:`design_gain` calls
   ``control.dlqr`` with the task's Q and R;
4. :func:`fly` flies a gain on the true MJCF system from the task's starts (noise-free,
   no gusts) and sums ``s' Q s + du' R du`` per period.

The oracle is the task's own LQR (designed on MuJoCo's linearization), the floor holds the
hover trim commands open loop; the score is (J_model - J_floor) / (J_oracle - J_floor).
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from dadbench.sim.step import closed_loop_step
from dadbench.tasks.mjstate import STATE_SPEC, split_state

if TYPE_CHECKING:
    from dadbench.tasks.lqr import LQRController
    from dadbench.tasks.task import Task

__all__ = ["augment", "design_gain", "fly", "learned_gain", "linearize", "tangent_map"]


def linearize(model, x0: np.ndarray, u0: np.ndarray, *, eps: float = 1e-4
              ) -> tuple[np.ndarray, np.ndarray]:
    """``A = df/dx`` and ``B = df/du`` of ``model.predict`` at (x0, u0), by central differences.

    One batched predict call.

    Parameters
    ----------
    model : DynamicsModel or alike
        The learned model.
    x0 : (d,) array
        The state.
    u0 : (n_u,) array
        The input.
    eps : float
        The difference step.

    Returns
    -------
    A : (d, d) array
    B : (d, n_u) array
    """
    d, nu = len(x0), len(u0)
    Z = np.tile(np.concatenate([x0, u0]), (2 * (d + nu), 1))
    for i in range(d + nu):
        Z[2 * i, i] += eps
        Z[2 * i + 1, i] -= eps
    Y = model.predict(Z[:, :d], Z[:, d:])
    J = ((Y[0::2] - Y[1::2]) / (2 * eps)).T
    return J[:, :d], J[:, d:]


def _hover_state(ctrl: LQRController) -> np.ndarray:
    m = ctrl.task.model
    d = mujoco.MjData(m)
    t = ctrl.trim
    d.qpos[:], d.act[:] = t["qpos"], t["act"]
    s = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
    mujoco.mj_getState(m, d, s, STATE_SPEC)
    return s


def _observe_tangent(task: Task, ctrl: LQRController, e: np.ndarray) -> np.ndarray:
    """State vectors (n, d) of hover perturbed by tangent vectors e (n, 2 nv + na)."""
    m = task.model
    t = ctrl.trim
    nv = m.nv
    qpos = np.tile(t["qpos"], (len(e), 1))
    for k in range(len(e)):
        mujoco.mj_integratePos(m, qpos[k], e[k, :nv], 1.0)
    base = _hover_state(ctrl)
    full = np.tile(base, (len(e), 1))
    batch = split_state(m, full)
    batch.qpos[:] = qpos
    batch.qvel[:] = e[:, nv : 2 * nv]
    batch.act[:] = t["act"] + e[:, 2 * nv :]
    return task.observe(batch)


def tangent_map(task: Task, ctrl: LQRController, *, eps: float = 1e-6
                ) -> tuple[np.ndarray, np.ndarray]:
    """The hover state vector x* and ``P = dx/de`` at hover.

    Parameters
    ----------
    task : Task
        The task.
    ctrl : LQRController
        Its policy's controller.
    eps : float
        The difference step.

    Returns
    -------
    x_star : (d,) array
    P : (d, 2 nv + na) array
    """
    n = 2 * task.model.nv + task.model.na
    E = np.concatenate([np.eye(n) * eps, -np.eye(n) * eps])
    X = _observe_tangent(task, ctrl, E)
    x_star = _observe_tangent(task, ctrl, np.zeros((1, n)))[0]
    return x_star, ((X[:n] - X[n:]) / (2 * eps)).T


def augment(An: np.ndarray, Bn: np.ndarray, integrate: list[int], period: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """The period's (A, B) with integrators of the tangent errors ``integrate`` appended.

    As :attr:`~dadbench.tasks.lqr.LQRController.design` builds them.

    Parameters
    ----------
    An : array
        The period's A in tangent coordinates.
    Bn : array
        The period's B.
    integrate : list of int
        The integrated tangent errors.
    period : float
        The control period.

    Returns
    -------
    A : array
    B : array
    """
    nx, ni = An.shape[0], len(integrate)
    C = np.zeros((ni, nx))
    C[np.arange(ni), integrate] = 1.0
    A = np.block([[An, np.zeros((nx, ni))], [period * C, np.eye(ni)]])
    B = np.vstack([Bn, np.zeros((ni, Bn.shape[1]))])
    return A, B


def design_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``K`` of ``control.dlqr(A, B, Q, R)`` (the task's own design call).

    Parameters
    ----------
    A : array
        State matrix.
    B : array
        Input matrix.
    Q : array
        State weights.
    R : array
        Input weights.

    Returns
    -------
    array
    """
    import control  # heavy import (python-control), as in dadbench.tasks.lqr

    return np.asarray(control.dlqr(A, B, Q, R)[0])


def learned_gain(task: Task, model) -> dict[str, Any]:
    """The LQR gain designed on ``model``'s linearization at hover, with the task's Q, R.

    Parameters
    ----------
    task : Task
        The task.
    model : DynamicsModel or alike
        The learned model.

    Returns
    -------
    dict
        ``K``, the tangent-space ``A``, ``B`` (period, integrators appended) and the
        spectral radius of ``A - B K`` on the learned matrices.
    """
    ctrl = task.policy.ctrl
    x_star, P = tangent_map(task, ctrl)
    A_d, B_d = linearize(model, x_star, ctrl.trim["ctrl"])
    Pinv = np.linalg.pinv(P)
    A, B = augment(Pinv @ A_d @ P, Pinv @ B_d, ctrl.spec.integrate, ctrl.spec.period)
    K = design_gain(A, B, ctrl.design["Q"], ctrl.design["R"])
    rho = float(np.max(np.abs(np.linalg.eigvals(A - B @ K))))
    return {"K": K, "A": A, "B": B, "spectral_radius_learned": rho}


def fly(task: Task, K: np.ndarray | None, starts: np.ndarray, steps: int, *,
        cap: float | None = None) -> np.ndarray:
    """Summed cost of flying ``u = trim - K [e; z]`` on the true system, noise-free.

    A flight whose cost is not finite or exceeds ``cap`` counts as ``cap``.

    Parameters
    ----------
    task : Task
        The task.
    K : array or None
        The gain (``None``: hold the trim).
    starts : (E, nstate) array
        Full-physics starts.
    steps : int
        Control periods.
    cap : float or None
        The most a flight counts.

    Returns
    -------
    (E,) array
    """
    ctrl = task.policy.ctrl
    law = copy.copy(ctrl)  # same trim and design, another gain
    gain = np.zeros_like(ctrl.design["K"]) if K is None else np.asarray(K)
    law.__dict__["design"] = {**ctrl.design, "K": gain}
    m = task.model
    Q, R, u_trim = ctrl.design["Q"], ctrl.design["R"], ctrl.trim["ctrl"]
    d = mujoco.MjData(m)
    out = np.zeros(len(starts))
    for k, s0 in enumerate(starts):
        mujoco.mj_setState(m, d, s0, STATE_SPEC)
        z = ctrl.reset_state(1)
        J = 0.0
        with np.errstate(all="ignore"):
            for _ in range(steps):
                e = ctrl.error(d.qpos[None], d.qvel[None], d.act[None])
                u, z_next = closed_loop_step(law, m, d, z)
                s = np.concatenate([e, z], axis=1)[0]
                du = u - u_trim
                J += float(s @ Q @ s + du @ R @ du)
                z = z_next
                if not np.isfinite(J) or (cap is not None and J > cap):
                    J = np.inf
                    break
        out[k] = J if np.isfinite(J) else (cap if cap is not None else np.inf)
    return out
