"""Closed-loop simulation of a task's true system under its controller.

Fast path: :func:`closed_loop` steps all trajectories in MuJoCo's C threads with
``mujoco.batch.Batch`` and applies the vectorized law between control periods.
:func:`closed_loop_plain` is the reference: one ``MjData`` and one
:func:`~dadbench.sim.step.closed_loop_step` at a time; the tests assert both give the
same bits. :func:`draw_converged` redraws starts until they pass the controller's
convergence check (the dataset and :class:`~dadbench.envs.TaskEnv` both use it), and
:func:`simulate_closed_loop` records the accepted starts' trajectories.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from dadbench.errors import DivergenceError
from dadbench.sim.simulate import process_forces
from dadbench.sim.step import closed_loop_step
from dadbench.tasks.controllers import Controller
from dadbench.tasks.mjstate import STATE_SPEC, SimBatch, state_parts

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

_KEYS = ("qpos", "qvel", "act", "z")


def _buffers(m: mujoco.MjModel, ctrl: Controller, n: int, T: int) -> dict[str, np.ndarray]:
    return {"qpos": np.empty((n, T, m.nq)), "qvel": np.empty((n, T, m.nv)),
            "act": np.empty((n, T, m.na)), "z": np.empty((n, T, ctrl.state_dim))}


def closed_loop(ctrl: Controller, initial_state: np.ndarray, nctrl: int, *,
                forces: np.ndarray | None = None, threads: int | None = None,
                record_until: int | None = None, offsets: np.ndarray | None = None):
    """Fast path: ``nctrl`` control periods of every start in ``mujoco.batch``.

    Parameters
    ----------
    ctrl : Controller
        The closed loop's controller.
    initial_state : (n, nstate) array
        Full-physics states.
    nctrl : int
        Control periods to simulate.
    forces : (n, nctrl, nv) array or None
        Generalized forces held over each period.
    threads : int or None
        MuJoCo threads (default: the machine's share).
    record_until : int or None
        Record the states at control steps 0, r, 2r, ... up to this one (default
        ``nctrl``), r = periods per recorded interval.
    offsets : (n, nctrl, n_c) array or None
        Added to the commands before saturation.

    Returns
    -------
    rec : dict
        (n, T, ...) arrays ``qpos``, ``qvel``, ``act``, ``z`` (controller state), and ``u``
        (n, record_until, n_c): the applied command of each period.
    final : dict
        (n, ...) arrays, the state after ``nctrl`` periods.
    """
    # mujoco.batch is a submodule `import mujoco` does not load; only this fast path needs it
    from mujoco import batch as mj_batch

    m = ctrl.task.model
    n = initial_state.shape[0]
    r = ctrl.record_every
    record_until = nctrl if record_until is None else record_until
    nthread = max(1, min(threads or os.cpu_count() or 1, n))
    b = mj_batch.Batch(m, nsim=n, nthread=nthread)
    qpos, qvel, act, cbuf = b.bind("qpos"), b.bind("qvel"), b.bind("act"), b.bind("ctrl")
    qfrc = b.bind("qfrc_applied") if forces is not None else None
    q0, v0, a0 = state_parts(m, initial_state)
    qpos[:], qvel[:] = q0, v0
    if m.na:
        act[:] = a0
    cbuf[:] = 0.0
    z = ctrl.reset_state(n)
    rec = _buffers(m, ctrl, n, record_until // r + 1)
    U = np.empty((n, record_until, len(ctrl.ctrl_ids)))
    with np.errstate(all="ignore"):
        for k in range(nctrl + 1):
            if k <= record_until and k % r == 0:
                i = k // r
                rec["qpos"][:, i], rec["qvel"][:, i] = qpos, qvel
                rec["act"][:, i], rec["z"][:, i] = act, z
            if k == nctrl:
                break
            u, z = ctrl.law(qpos, qvel, act, z, None if offsets is None else offsets[:, k])
            if k < record_until:
                U[:, k] = u
            cbuf[:, ctrl.ctrl_ids] = u
            if qfrc is not None:
                qfrc[:] = forces[:, k]
            b.step(nstep=ctrl.nsub)
    final = {"qpos": np.array(qpos), "qvel": np.array(qvel), "act": np.array(act), "z": z}
    rec["u"] = U
    return rec, final


def closed_loop_plain(ctrl: Controller, initial_state: np.ndarray, nctrl: int, *,
                      forces: np.ndarray | None = None, record_until: int | None = None,
                      offsets: np.ndarray | None = None):
    """Reference for :func:`closed_loop`: one trajectory and one period at a time.

    Parameters
    ----------
    ctrl : Controller
        The controller.
    initial_state : (n, nstate) array
        Full-physics states.
    nctrl : int
        Control periods.
    forces : (n, nctrl, nv) array or None
        Generalized forces.
    record_until : int or None
        As :func:`closed_loop`.
    offsets : (n, nctrl, n_c) array or None
        Command offsets.

    Returns
    -------
    rec, final : dict
        As :func:`closed_loop`.
    """
    m = ctrl.task.model
    d = mujoco.MjData(m)
    n = initial_state.shape[0]
    r = ctrl.record_every
    record_until = nctrl if record_until is None else record_until
    rec = _buffers(m, ctrl, n, record_until // r + 1)
    final = {k: v[:, 0].copy() for k, v in _buffers(m, ctrl, n, 1).items()}
    rec["u"] = np.empty((n, record_until, len(ctrl.ctrl_ids)))
    with np.errstate(all="ignore"):
        for j in range(n):
            mujoco.mj_resetData(m, d)
            mujoco.mj_setState(m, d, initial_state[j], STATE_SPEC)
            z = ctrl.reset_state(1)
            for k in range(nctrl + 1):
                if k <= record_until and k % r == 0:
                    for key, v in zip(_KEYS, (d.qpos, d.qvel, d.act, z[0]), strict=True):
                        rec[key][j, k // r] = v
                if k == nctrl:
                    break
                u, z = closed_loop_step(
                    ctrl, m, d, z, offset=None if offsets is None else offsets[j : j + 1, k],
                    qfrc=None if forces is None else forces[j, k])
                if k < record_until:
                    rec["u"][j, k] = u
            for key, v in zip(_KEYS, (d.qpos, d.qvel, d.act, z[0]), strict=True):
                final[key][j] = v
    return rec, final


def draw_converged(ctrl: Controller, states: np.ndarray,
                   resample: Callable[[int], np.ndarray] | None, *, where: str,
                   record_until: int = 0, threads: int | None = None, progress=None):
    """Redraw starts until every one converges under the noise-free closed loop.

    Parameters
    ----------
    ctrl : Controller
        The controller.
    states : (K, nstate) array
        First draws (not modified).
    resample : callable or None
        ``n -> (n, nstate)`` fresh draws, or None (a non-converging start is then an
        error).
    where : str
        Names the task in errors.
    record_until : int
        Control periods recorded of the check run (see :func:`closed_loop`).
    threads : int or None
        MuJoCo threads.
    progress : callable or None
        Progress callback.

    Returns
    -------
    states : (K, nstate) array
        The accepted starts.
    rec : dict
        The check run's records of the accepted starts (see :func:`closed_loop`).
    drawn : int
        Starts drawn in all.
    rejected : int
        Starts rejected in all.

    Raises
    ------
    DivergenceError
        A start that does not converge without ``resample``, or too many redraw rounds.
    """
    states = states.copy()
    K = states.shape[0]
    todo = np.arange(K)
    out = None
    drawn, rejected = K, 0
    bar = progress.task("simulating closed loop", K) if progress else None
    for _ in range(ctrl.max_rounds):
        rec, final = closed_loop(ctrl, states[todo], ctrl.check_periods, threads=threads,
                                 record_until=record_until)
        ok = ctrl.converged(final)
        if out is None:
            out = {k: np.empty((K,) + v.shape[1:]) for k, v in rec.items()}
        for k, v in rec.items():
            out[k][todo[ok]] = v[ok]
        if bar:
            bar.advance(int(ok.sum()))
        bad = todo[~ok]
        if bad.size == 0:
            break
        rejected += bad.size
        if resample is None:
            raise DivergenceError(
                f"{where}: {bad.size} of {K} starts do not converge to the trim within "
                f"{ctrl.check_horizon} s: shrink the initial-state ranges")
        states[bad] = resample(bad.size)
        drawn += bad.size
        todo = bad
    else:
        raise DivergenceError(
            f"{where}: {todo.size} starts still diverge after {ctrl.max_rounds} redraws: "
            "shrink the initial-state ranges")
    if bar:
        bar.close()
    return states, out, drawn, rejected


def simulate_closed_loop(task: Task, ctrl: Controller, initial_state: np.ndarray,
                         rng: np.random.Generator, *,
                         resample: Callable[[int], np.ndarray] | None = None,
                         threads: int | None = None, progress=None,
                         offsets: np.ndarray | None = None
                         ) -> tuple[SimBatch, dict[str, Any], np.ndarray]:
    """Closed-loop trajectories from ``initial_state``, redrawing starts that diverge.

    Parameters
    ----------
    task : Task
        The task.
    ctrl : Controller
        The task's controller, or an ``lqr`` policy's.
    initial_state : (K, nstate) array
        Full-physics states.
    rng : numpy.random.Generator
        Process-noise stream.
    resample : callable or None
        ``n -> (n, nstate)`` fresh starts (see :func:`draw_converged`).
    threads : int or None
        MuJoCo threads.
    progress : callable or None
        Progress callback.
    offsets : (K, (T-1) * periods_per_record, n_c) array or None
        Added to every command (an lqr policy's excitation); the convergence check of
        the starts is run without them, as without process noise.

    Returns
    -------
    batch : SimBatch
        Flattened over (K*T) in (k, t) order.
    meta : dict
        The metadata.
    commands : (K, (T-1) * periods_per_record, n_c) array
        The applied commands.
    """
    T = task.spec.simulation.steps
    K = initial_state.shape[0]
    nrec = (T - 1) * ctrl.record_every
    states, out, drawn, rejected = draw_converged(
        ctrl, initial_state, resample, where=f"task {task.id}", record_until=nrec,
        threads=threads, progress=progress)
    forces = process_forces(task, rng, K, nrec)
    if forces is not None or offsets is not None:  # record with the noise, accepted starts
        out, _ = closed_loop(ctrl, states, nrec, forces=forces, threads=threads,
                             offsets=offsets)
    meta = ctrl.metadata()
    meta["starts"] = {"drawn": int(drawn), "rejected": int(rejected),
                      "rejection_rate": rejected / drawn,
                      "criterion": ctrl.criterion()}
    commands = out.pop("u")
    flat = {k: v.reshape(K * T, -1) for k, v in out.items()}
    return SimBatch(qpos=flat["qpos"], qvel=flat["qvel"], act=flat["act"],
                    controller=flat["z"]), meta, commands
