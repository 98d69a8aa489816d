"""Video tasks: step a scene under its random drive and render the kept frames offscreen.

Rendering needs an OpenGL context. MuJoCo picks its backend from ``MUJOCO_GL`` when it is
imported, and the test suite, CI and dm_control tasks set ``MUJOCO_GL=disable``; so
:class:`FrameRenderer` does not rely on it: it makes its own EGL context (headless; mesa's
CPU rasteriser where there is no GPU) through ``mujoco.egl`` (or OSMesa when
``MUJOCO_GL=osmesa``) and renders with MuJoCo's low-level ``mjr_*`` calls, the same
calls ``mujoco.Renderer`` makes. A machine with neither is one line naming ``MUJOCO_GL``.

:func:`simulate_episodes` is the one stepping loop: episode ``e`` of seed ``s`` depends
only on ``(s, e)`` and is identical whatever the number of episodes asked for.
"""

from __future__ import annotations

import copy
import os
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import mujoco
import numpy as np

import dadbench.seeding as seeding
from dadbench.errors import DadbenchError, DivergenceError, first_line

if TYPE_CHECKING:
    from dadbench.tasks.video_spec import VideoTask

_CONTEXT: dict[str, object] = {}


def gl_backend() -> str:
    """``"osmesa"`` when ``MUJOCO_GL=osmesa``, else ``"egl"`` (whatever MuJoCo itself uses)."""
    return "osmesa" if os.environ.get("MUJOCO_GL", "").lower() == "osmesa" else "egl"


def gl_context():
    """The process's offscreen GL context (made once, then made current again).

    Returns
    -------
    object
        The ``mujoco.egl`` or ``mujoco.osmesa`` context.

    Raises
    ------
    DadbenchError
        When no offscreen GL is available (the line names ``MUJOCO_GL``).
    """
    backend = gl_backend()
    ctx = _CONTEXT.get(backend)
    if ctx is None:
        try:
            if backend == "osmesa":
                from mujoco.osmesa import GLContext
            else:
                from mujoco.egl import GLContext
            ctx = GLContext(64, 64)
        except Exception as exc:  # ImportError, RuntimeError, OpenGL errors, ...
            raise DadbenchError(
                f"video tasks need offscreen OpenGL and the {backend.upper()} backend failed "
                f"({type(exc).__name__}: {first_line(exc)}): install libEGL / mesa "
                "(apt install libegl1 libgl1-mesa-dri) and set MUJOCO_GL=egl, or set "
                "MUJOCO_GL=osmesa with libOSMesa installed") from None
        _CONTEXT[backend] = ctx
    ctx.make_current()
    return ctx


class FrameRenderer:
    """Offscreen frames of one camera: ``render(data)`` -> uint8 (H, W) or (H, W, 3).

    Gray frames are the ITU-R 601 luma of the RGB frame, rounded.

    Parameters
    ----------
    model : mujoco.MjModel
        The scene.
    camera : str
        The camera's name.
    width : int
        Frame width.
    height : int
        Frame height.
    color : {"gray", "rgb"}
        Frame colour.
    """

    def __init__(self, model: mujoco.MjModel, *, camera: str, width: int, height: int,
                 color: str = "gray"):
        gl_context()
        self.model, self.width, self.height, self.color = model, int(width), int(height), color
        self.scene = mujoco.MjvScene(model, maxgeom=max(1000, 4 * model.ngeom + 100))
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), np.uint8)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The frame of ``data``'s current state.

        Parameters
        ----------
        data : mujoco.MjData
            The simulation.

        Returns
        -------
        (H, W) or (H, W, 3) uint8 array
        """
        mujoco.mjv_updateScene(self.model, data, self.option, None, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        mujoco.mjr_render(self.rect, self.scene, self.context)
        mujoco.mjr_readPixels(self._rgb, None, self.rect, self.context)
        rgb = self._rgb[::-1]  # OpenGL's rows run bottom-up
        if self.color == "rgb":
            return rgb.copy()
        luma = rgb @ np.array([0.299, 0.587, 0.114])
        return np.rint(luma).astype(np.uint8)


class Drive:
    """The scene's random drive: Ornstein-Uhlenbeck signals held over each rendered frame.

    ``x_{k+1} = mean + a (x_k - mean) + std sqrt(1 - a^2) n_k`` with
    ``a = exp(-h / tau)``, ``h = 1 / fps``: stationary, std ``std``, correlation time
    ``tau``; the first value is drawn from the stationary law.

    Parameters
    ----------
    task : VideoTask
        The task (its ``[[drive]]`` tables).
    rng : numpy.random.Generator
        The episode's stream.
    model : mujoco.MjModel or None
        The model the wind is written to (default: the task's).
    """

    def __init__(self, task: VideoTask, rng: np.random.Generator, *,
                 model: mujoco.MjModel | None = None):
        m, h = (task.model if model is None else model), 1.0 / task.spec.frames.fps
        self.model, self.rng, self.parts = m, rng, []
        for d in task.spec.drive:
            mean = np.broadcast_to(np.asarray(d.mean, float), (d.width,)).copy()
            std = np.broadcast_to(np.asarray(d.std, float), (d.width,)).copy()
            ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, t.removeprefix("ctrl:"))
                   for t in d.targets if t != "wind"]
            a = float(np.exp(-h / d.tau))
            x = mean + std * rng.normal(size=d.width)
            self.parts.append([mean, std, a, ids, x])

    def apply(self, data: mujoco.MjData) -> None:
        """Set the current values (wind, controls) on ``model`` / ``data``.

        Parameters
        ----------
        data : mujoco.MjData
            The simulation (its controls).
        """
        for _mean, _std, _a, ids, x in self.parts:
            if ids:
                data.ctrl[ids] = x[0]
            else:
                self.model.opt.wind[:] = x

    def advance(self) -> None:
        """Step every signal by one rendered frame."""
        for part in self.parts:
            mean, std, a, _ids, x = part
            part[4] = mean + a * (x - mean) + std * np.sqrt(1 - a * a) * self.rng.normal(
                size=x.shape)


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    """The drive's stream of episode ``episode`` of dataset seed ``seed``.

    Parameters
    ----------
    seed : int
        Dataset seed.
    episode : int
        Episode index.

    Returns
    -------
    numpy.random.Generator
    """
    return seeding.rng(seed, "video", "episode", int(episode))


def physics_episode(task: VideoTask, model: mujoco.MjModel, episode: int, frames: int, *,
                    seed: int) -> np.ndarray:
    """Step episode ``episode`` of seed ``seed`` on ``model``; the qpos of its kept frames.

    ``model`` is the task's model or a copy: the drive writes ``model.opt.wind``.

    Parameters
    ----------
    task : VideoTask
        The task.
    model : mujoco.MjModel
        The model stepped.
    episode : int
        Episode index.
    frames : int
        Kept frames.
    seed : int
        Dataset seed.

    Returns
    -------
    (N, nq) array

    Raises
    ------
    DivergenceError
        When the scene becomes unstable.
    """
    s = task.spec
    sub, keep = task.substeps, s.frames.keep
    warm = int(round(s.episodes.warmup * s.frames.fps))
    qpos = np.empty((frames, model.nq))
    d = mujoco.MjData(model)
    drive = Drive(task, episode_rng(seed, episode), model=model)
    for k in range(warm + frames * keep):
        drive.apply(d)
        mujoco.mj_step(model, d, nstep=sub)
        drive.advance()
        j, r = divmod(k - warm, keep)
        if k >= warm and r == keep - 1:
            qpos[j] = d.qpos
    if not np.all(np.isfinite(qpos)):
        raise DivergenceError(f"task {task.id}: the scene became unstable in episode "
                              f"{episode}: lower the drive's std or the model timestep in "
                              f"{task.model_path.name}")
    return qpos


def simulate_episodes(task: VideoTask, episodes: int, frames: int, *, seed: int,
                      threads: int | None = None, progress=None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Step and render ``episodes`` runs of ``frames`` kept frames each.

    The physics runs first, episodes spread over ``threads`` threads (default: the CPU
    count, at most 2; each thread has its own model copy, and the bindings release the
    GIL in ``mj_step``), then every kept frame is rendered from its stored qpos
    (:func:`render_qpos`). Episode ``e`` depends only on ``(seed, e)``, so the result is
    the same for any thread count (tested against ``threads=1``).

    Parameters
    ----------
    task : VideoTask
        The task.
    episodes : int
        Episodes E.
    frames : int
        Kept frames per episode N.
    seed : int
        Dataset seed.
    threads : int or None
        Physics threads.
    progress : callable or None
        Progress callback.

    Returns
    -------
    frames : (E, N, H, W) or (E, N, H, W, 3) uint8 array
    qpos : (E, N, nq) float64 array
        The physics state of every kept frame.
    """
    n = max(1, min(int(threads or min(2, os.cpu_count() or 1)), episodes))
    models = [task.model] + [copy.copy(task.model) for _ in range(n - 1)]
    wind0 = task.model.opt.wind.copy()

    def lane(i: int) -> list[tuple[int, np.ndarray]]:
        return [(e, physics_episode(task, models[i], e, frames, seed=seed))
                for e in range(i, episodes, n)]

    try:
        if n == 1:
            done = lane(0)
        else:
            with ThreadPoolExecutor(n) as ex:
                done = [x for part in ex.map(lane, range(n)) for x in part]
    finally:
        task.model.opt.wind[:] = wind0
    qpos = np.empty((episodes, frames, task.model.nq))
    for e, q in done:
        qpos[e] = q
    if progress:
        progress.message(f"stepped {episodes} episodes; rendering {episodes * frames} frames")
    return render_qpos(task, qpos), qpos


def render_qpos(task: VideoTask, qpos: np.ndarray) -> np.ndarray:
    """Re-render frames from stored physics states ``qpos``.

    Parameters
    ----------
    task : VideoTask
        The task.
    qpos : (..., nq) array
        Physics states.

    Returns
    -------
    (..., H, W) or (..., H, W, 3) uint8 array
    """
    s, m = task.spec, task.model
    rend = FrameRenderer(m, camera=s.render.camera, width=s.render.width,
                         height=s.render.height, color=s.render.color)
    d = mujoco.MjData(m)
    flat = qpos.reshape(-1, m.nq)
    out = np.empty((len(flat), *task.frame_shape), np.uint8)
    for i, q in enumerate(flat):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        out[i] = rend.render(d)
    return out.reshape(*qpos.shape[:-1], *task.frame_shape)
