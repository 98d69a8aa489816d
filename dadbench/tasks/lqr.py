"""Controller type ``lqr``: a discrete LQR with integral action, applied in closed loop.

The design, from the task's ``[controller]`` table and the MuJoCo model alone:

1. **Trim.** Solve for the commands of the controlled actuators (and, for a free-joint
   body, its roll and pitch) at which the body hovers at its ``qpos0`` position with zero
   velocity: ``qacc = 0`` with every activation equal to its command (Gauss-Newton on a
   finite-difference Jacobian).
2. **Linearization.** ``mujoco.mjd_transitionFD`` at the trim gives the one-substep
   discrete ``A`` (tangent space: ``[dqpos (nv), dqvel (nv), dact (na)]``) and ``B``, with
   the integrator the task simulates with (it rejects RK4). Holding the command over the
   ``N = period / timestep`` substeps of a control period gives ``A_N = A^N`` and
   ``B_N = sum_i A^i B``.
3. **Integral action.** Integrator states ``z_{k+1} = z_k + period * e_k[integrate]`` on
   chosen tangent position errors (for the helicopter: x, y, z and yaw) augment the state.
4. **Gain.** ``control.dlqr(A_aug, B_aug, diag(Q), diag(R))``.

The law, at every control step: ``u = clip(u_trim - K [e; z], ctrlrange)``, where ``e`` is
the error in the linearization's tangent coordinates, except that an orientation error is
``2 sign(w) vec(q_trim^-1 q)``, which equals the rotation vector to first order (so the
linear design is unchanged) and needs only products and sums: the law is then the same
bits for one trajectory and for a batch. The gain product is an explicit, fixed-order sum
(no BLAS), for the same reason.

This module is the definition (spec, trim, design, law). Stepping the closed loop is
:mod:`dadbench.sim.closed_loop`: starts that do not converge to the trim within
``check_horizon`` seconds (noise-free) are rejected there and redrawn from the task's
initial-state distribution; the rejection rate goes into the dataset metadata.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from dadbench.errors import DadbenchError
from dadbench.tasks.controllers import CONTROLLERS
from dadbench.tasks.mjstate import BALL, FREE
from dadbench.tasks.spec import validate_table

if TYPE_CHECKING:
    from dadbench.tasks.task import Task


class LQRSpec(BaseModel):
    """The ``[controller]`` table of ``type = "lqr"``."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    period: float = Field(gt=0, description="seconds between control updates")
    actuators: list[str] = Field(min_length=1, description="the controlled actuators")
    integrate: list[int] = Field(
        default_factory=list,
        description="tangent position-error indices (0..nv-1) that get an integrator")
    Q: list[float] = Field(description="diagonal state weights, 2*nv + na + len(integrate)")
    R: list[float] = Field(description="diagonal control weights, one per actuator")
    trim_attitude: bool = Field(
        True, description="solve the free joint's roll and pitch as part of the trim")
    check_horizon: float = Field(20.0, gt=0, description="seconds a start has to converge")
    check_tol: float = Field(1e-2, gt=0, description="tangent error norm counted as converged")
    max_rounds: int = Field(50, ge=1, description="redraw rounds for rejected starts")
    fd_eps: float = Field(1e-6, gt=0)


# --------------------------------------------------------------------------------------
# quaternion helpers (numpy, elementwise products and sums only)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z), broadcast over leading axes.

    Parameters
    ----------
    a : (..., 4) array
        Left factor.
    b : (..., 4) array
        Right factor.

    Returns
    -------
    (..., 4) array
    """
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_error(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """``2 sign(w) vec(q_ref^-1 q)``: the body-frame attitude error.

    Equal to the rotation vector ``mj_differentiatePos`` gives, to first order.

    Parameters
    ----------
    q : (N, 4) array
        Orientations.
    q_ref : (4,) or (N, 4) array
        The reference orientation.

    Returns
    -------
    (N, 3) array
    """
    conj = q_ref * np.array([1.0, -1.0, -1.0, -1.0])
    rel = quat_mul(np.broadcast_to(conj, q.shape), q)
    sign = np.where(rel[:, :1] < 0, -2.0, 2.0)
    return sign * rel[:, 1:]


# --------------------------------------------------------------------------------------


@CONTROLLERS.register("lqr", description="discrete LQR with integral action around a trim")
class LQRController:
    """``type = "lqr"``: discrete LQR with integral action around a trim (see module doc).

    Parameters
    ----------
    task : Task
        The task.
    params : dict
        Its ``[controller]`` (or ``[policy]``) table, checked against :class:`LQRSpec`.
    key : str
        The table it is read from: ``"controller"``, or ``"policy"`` when an ``lqr``
        policy drives the data collection.
    """

    type = "lqr"
    closed_loop = True

    def __init__(self, task: Task, params: dict[str, Any], *, key: str = "controller"):
        kind = "policy" if key == "policy" else "controller"
        self.spec = validate_table(LQRSpec, params, task=task, key=key,
                                   owner=f"{kind} type 'lqr'")
        self.task = task
        self.key = key
        self.state_dim = len(self.spec.integrate)
        self._check_sizes()

    # ---- validation ----------------------------------------------------------------
    def _err(self, key, text):
        return DadbenchError(f"{self.task.path}: key '{self.key}.{key}': {text}")

    def _check_sizes(self):
        m, sp = self.task.model, self.spec
        ids = []
        for name in sp.actuators:
            aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if aid < 0:
                names = ", ".join(m.actuator(i).name for i in range(m.nu))
                raise self._err("actuators", f"the model has no actuator {name!r}: use one "
                                f"of {names}")
            ids.append(aid)
        self.ctrl_ids = np.array(ids, dtype=int)
        nx = 2 * m.nv + m.na
        if any(not 0 <= i < m.nv for i in sp.integrate):
            raise self._err("integrate", f"indices must lie in 0..{m.nv - 1} (the tangent "
                            "position error)")
        if len(sp.Q) != nx + len(sp.integrate):
            raise self._err("Q", f"needs {nx + len(sp.integrate)} diagonal weights "
                            f"(2*nv + na = {nx}, plus {len(sp.integrate)} integrators), got "
                            f"{len(sp.Q)}")
        if len(sp.R) != len(ids):
            raise self._err("R", f"needs {len(ids)} weights (one per actuator), got "
                            f"{len(sp.R)}")
        if not (np.all(np.isfinite(sp.Q)) and min(sp.Q) >= 0):
            raise self._err("Q", "weights must be finite and >= 0: fix them")
        if not (np.all(np.isfinite(sp.R)) and min(sp.R) > 0):
            raise self._err("R", "weights must be finite and > 0: fix them")
        if m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
            raise DadbenchError(f"{self.task.model_path or self.task.path}: mjd_transitionFD does not support "
                                "the RK4 integrator: use Euler or implicitfast")
        n = sp.period / m.opt.timestep
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise self._err("period", f"{sp.period} is not a whole multiple of the model "
                            f"timestep {m.opt.timestep}")
        self.nsub = int(round(n))
        r = self.task.spec.simulation.dt / sp.period
        if abs(r - round(r)) > 1e-6 or round(r) < 1:
            raise self._err("period", f"simulation.dt = {self.task.spec.simulation.dt} must "
                            f"be a whole multiple of the control period {sp.period}, so that "
                            "the recorded state stays Markov")
        self.record_every = int(round(r))
        lo = np.where(m.actuator_ctrllimited[self.ctrl_ids], m.actuator_ctrlrange[ids, 0],
                      -np.inf)
        hi = np.where(m.actuator_ctrllimited[self.ctrl_ids], m.actuator_ctrlrange[ids, 1],
                      np.inf)
        self.u_lo, self.u_hi = lo, hi

    # ---- design --------------------------------------------------------------------
    @cached_property
    def _joints(self):
        m = self.task.model
        return [(int(m.jnt_type[j]), int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]))
                for j in range(m.njnt)]

    def _set(self, d, qpos, u):
        m = self.task.model
        mujoco.mj_resetData(m, d)
        d.qpos[:] = qpos
        d.ctrl[:] = 0.0
        d.ctrl[self.ctrl_ids] = u
        for i, aid in enumerate(self.ctrl_ids):
            if m.actuator_actnum[aid]:
                d.act[m.actuator_actadr[aid]] = u[i]

    def _trim_qpos(self, tilt):
        m = self.task.model
        q = m.qpos0.copy()
        free = [j for j in self._joints if j[0] == FREE]
        if free and self.spec.trim_attitude:
            adr = free[0][1] + 3
            qr = np.array([np.cos(tilt[0] / 2), np.sin(tilt[0] / 2), 0.0, 0.0])
            qp = np.array([np.cos(tilt[1] / 2), 0.0, np.sin(tilt[1] / 2), 0.0])
            q[adr : adr + 4] = quat_mul(quat_mul(q[adr : adr + 4], qp), qr)
        return q

    @cached_property
    def trim(self) -> dict[str, np.ndarray]:
        """Hover trim: ``qpos`` and the commands ``ctrl`` of the controlled actuators."""
        m = self.task.model
        d = mujoco.MjData(m)
        free = any(j[0] == FREE for j in self._joints) and self.spec.trim_attitude
        nu = len(self.ctrl_ids)
        x = np.zeros(nu + (2 if free else 0))

        def resid(x):
            self._set(d, self._trim_qpos(x[nu:]), x[:nu])
            mujoco.mj_forward(m, d)
            return np.concatenate([d.qacc, d.act_dot])

        r = resid(x)
        for _ in range(50):
            J = np.empty((r.size, x.size))
            for i in range(x.size):
                dx = np.zeros_like(x)
                dx[i] = 1e-7
                J[:, i] = (resid(x + dx) - resid(x - dx)) / 2e-7
            x = x - np.linalg.lstsq(J, r, rcond=None)[0]
            r = resid(x)
            if np.max(np.abs(r)) < 1e-12:
                break
        if np.max(np.abs(r)) > 1e-8:
            raise DadbenchError(f"{self.task.path}: no hover trim found (residual "
                                f"{np.max(np.abs(r)):.2e}): check the model and "
                                "'controller.actuators'")
        u = x[:nu]
        if np.any(u < self.u_lo) or np.any(u > self.u_hi):
            raise DadbenchError(f"{self.task.path}: the trim commands {u} lie outside the "
                                "actuators' ctrlrange: widen the range or check the model")
        act = np.zeros(m.na)
        for i, aid in enumerate(self.ctrl_ids):
            if m.actuator_actnum[aid]:
                act[m.actuator_actadr[aid]] = u[i]
        return {"qpos": self._trim_qpos(x[nu:]), "ctrl": u, "act": act,
                "residual": float(np.max(np.abs(r)))}

    @cached_property
    def design(self) -> dict[str, np.ndarray]:
        """Linearization, gain and closed-loop eigenvalues (all at the control period)."""
        import control  # heavy import (python-control): only tasks that design an LQR pay it

        m, sp = self.task.model, self.spec
        t = self.trim
        d = mujoco.MjData(m)
        self._set(d, t["qpos"], t["ctrl"])
        nx = 2 * m.nv + m.na
        A1 = np.zeros((nx, nx))
        B1 = np.zeros((nx, m.nu))
        mujoco.mjd_transitionFD(m, d, sp.fd_eps, True, A1, B1, None, None)
        B1 = B1[:, self.ctrl_ids]
        An, Bn = np.eye(nx), np.zeros_like(B1)
        for _ in range(self.nsub):
            Bn = A1 @ Bn + B1  # sum_i A^i B, held command
            An = A1 @ An
        ni = len(sp.integrate)
        C = np.zeros((ni, nx))
        C[np.arange(ni), sp.integrate] = 1.0
        A = np.block([[An, np.zeros((nx, ni))], [sp.period * C, np.eye(ni)]])
        B = np.vstack([Bn, np.zeros((ni, Bn.shape[1]))])
        Q, R = np.diag(sp.Q), np.diag(sp.R)
        K, S, E = control.dlqr(A, B, Q, R)
        K = np.asarray(K)
        eig = np.linalg.eigvals(A - B @ K)
        return {"A_substep": A1, "B_substep": B1, "A": A, "B": B, "Q": Q, "R": R,
                "K": K, "S": np.asarray(S), "eigenvalues": eig,
                "spectral_radius": float(np.max(np.abs(eig)))}

    # ---- the law -------------------------------------------------------------------
    def error(self, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray) -> np.ndarray:
        """Tangent-space error from the trim.

        Parameters
        ----------
        qpos : (N, nq) array
            Joint positions.
        qvel : (N, nv) array
            Joint velocities.
        act : (N, na) array
            Activations.

        Returns
        -------
        (N, 2*nv + na) array
        """
        t = self.trim
        m = self.task.model
        n = qpos.shape[0]
        dq = np.empty((n, m.nv))
        for jt, qa, va in self._joints:
            if jt == FREE:
                dq[:, va : va + 3] = qpos[:, qa : qa + 3] - t["qpos"][qa : qa + 3]
                dq[:, va + 3 : va + 6] = quat_error(qpos[:, qa + 3 : qa + 7],
                                                    t["qpos"][qa + 3 : qa + 7])
            elif jt == BALL:
                dq[:, va : va + 3] = quat_error(qpos[:, qa : qa + 4], t["qpos"][qa : qa + 4])
            else:
                dq[:, va] = qpos[:, qa] - t["qpos"][qa]
        return np.concatenate([dq, qvel, act - t["act"]], axis=1)

    def command(self, e: np.ndarray, z: np.ndarray,
                offset: np.ndarray | None = None) -> np.ndarray:
        """Saturated commands ``clip(u_trim - K [e; z] + offset)``, a fixed-order sum.

        Parameters
        ----------
        e : (N, 2*nv + na) array
            Tangent error (:meth:`error`).
        z : (N, state_dim) array
            Integrators.
        offset : (N, nu) array or None
            An excitation or an env's action.

        Returns
        -------
        (N, nu) array
        """
        K = self.design["K"]
        s = np.concatenate([e, z], axis=1)
        u = np.broadcast_to(self.trim["ctrl"], (s.shape[0], K.shape[0])).copy()
        for j in range(K.shape[1]):
            u -= s[:, j : j + 1] * K[:, j]
        if offset is not None:
            u += offset
        return np.clip(u, self.u_lo, self.u_hi)

    @property
    def check_periods(self) -> int:
        """Control periods a start is simulated, noise-free, before the convergence check.

        The record's length or ``check_horizon``, whichever is longer.
        """
        nrec = (self.task.spec.simulation.steps - 1) * self.record_every
        return max(nrec, int(np.ceil(self.spec.check_horizon / self.spec.period)))

    def integrate(self, z: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The integrators after one period: ``z + period * e[:, integrate]``.

        Parameters
        ----------
        z : (N, state_dim) array
            Integrators.
        e : (N, 2*nv + na) array
            Tangent error.

        Returns
        -------
        (N, state_dim) array
        """
        return z + self.spec.period * e[:, self.spec.integrate]

    def law(self, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray, z: np.ndarray,
            offset: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Commands for the coming period and the integrators after it.

        Parameters
        ----------
        qpos : (N, nq) array
            Joint positions.
        qvel : (N, nv) array
            Joint velocities.
        act : (N, na) array
            Activations.
        z : (N, state_dim) array
            Integrators.
        offset : (N, nu) array or None
            An additive command offset.

        Returns
        -------
        ctrl : (N, nu) array
        z_next : (N, state_dim) array
        """
        e = self.error(qpos, qvel, act)
        return self.command(e, z, offset), self.integrate(z, e)

    def act_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """An additive command offset's range: +-half of each actuator's ctrlrange."""
        half = (self.u_hi - self.u_lo) / 2
        return -half, half

    def reset_state(self, n: int) -> np.ndarray:
        """Integrators at the start of a trajectory: zero.

        Parameters
        ----------
        n : int
            Trajectories.

        Returns
        -------
        (n, state_dim) array
        """
        return np.zeros((n, self.state_dim))

    @property
    def max_rounds(self) -> int:
        """Redraw rounds for starts that do not converge (``max_rounds`` of the table)."""
        return self.spec.max_rounds

    @property
    def check_horizon(self) -> float:
        """The shortest convergence check, in seconds (``check_horizon`` of the table)."""
        return self.spec.check_horizon

    def criterion(self) -> str:
        """The convergence check in words, for the dataset's metadata."""
        return (f"noise-free tangent error norm < {self.spec.check_tol} after "
                f"{self.check_periods * self.spec.period:g} s")

    # ---- what the simulator reports ------------------------------------------------
    def metadata(self) -> dict[str, Any]:
        """The design as plain lists (JSON-able)."""
        ds, t = self.design, self.trim
        m = self.task.model
        return {
            "type": "lqr",
            "period": self.spec.period,
            "substeps_per_period": self.nsub,
            "periods_per_record": self.record_every,
            "integrator": mujoco.mjtIntegrator(m.opt.integrator).name,
            "actuators": list(self.spec.actuators),
            "ctrlrange": [self.u_lo.tolist(), self.u_hi.tolist()],
            "integrate": list(self.spec.integrate),
            "state_layout": "[dqpos tangent (nv), qvel (nv), dact (na), integrators]",
            "trim": {"qpos": t["qpos"].tolist(), "ctrl": t["ctrl"].tolist(),
                     "act": t["act"].tolist(), "residual": t["residual"]},
            "A": ds["A"].tolist(), "B": ds["B"].tolist(),
            "Q": ds["Q"].tolist(), "R": ds["R"].tolist(), "K": ds["K"].tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in ds["eigenvalues"]],
            "spectral_radius": ds["spectral_radius"],
            "check_horizon": self.spec.check_horizon, "check_tol": self.spec.check_tol,
        }

    def converged(self, final: dict[str, np.ndarray]) -> np.ndarray:
        """Finite, and the tangent error norm below ``check_tol``.

        Parameters
        ----------
        final : dict
            ``qpos``, ``qvel``, ``act``, ``z`` of the final states.

        Returns
        -------
        (n,) bool array
        """
        e = self.error(final["qpos"], final["qvel"], final["act"])
        fin = np.all(np.isfinite(e), axis=1) & np.all(np.isfinite(final["z"]), axis=1)
        with np.errstate(invalid="ignore"):
            return fin & (np.linalg.norm(np.where(np.isfinite(e), e, np.inf), axis=1)
                          < self.spec.check_tol)
