"""Video-texture tasks: the paper's second domain (Table 2), as data.

A video task is an MJCF scene plus a TOML file with ``kind = "video"``. The scene is
stepped under a random *drive* (gusty wind, drifting motor speeds), rendered offscreen,
and the frames are reduced by PCA; the state a learner sees is the PCA coefficients of
each kept frame. Its tables:

``[render]``   ``camera``, ``width``, ``height``, ``color`` (``"gray"`` or ``"rgb"``)
``[frames]``   ``fps`` (rendered frame rate of the video) and ``keep`` (every n-th frame
               is kept): the recorded step is ``keep / fps`` seconds
``[episodes]`` ``count`` continuous runs of ``seconds`` each, after ``warmup`` seconds
``[windows]``  ``steps`` per training trajectory (the paper: 16-26) and ``stride``
``[pca]``      ``components``: the state dimension; fitted on training episodes only.
               With ``variance`` (a share in (0, 1]), ``components`` is the most: the
               dataset keeps the fewest components whose explained share of the
               training frames' variance is at least ``variance``
``[split]``    the train / val / test fractions, drawn *by episode*
``[[drive]]``  an Ornstein-Uhlenbeck signal (``mean``, ``std``, ``tau`` seconds) fed to
               ``target``: ``"wind"`` (3 components) or ``"ctrl:<actuator>"`` (a list
               of them gets the same value)

:class:`VideoTask` is a :class:`~dadbench.tasks.task.Task` beside the dynamics one (a peer,
:data:`~dadbench.tasks.task.TASK_KINDS`): it has a camera, frames and PCA states, and no
observation channels, controller, policy or noise; every stage downstream of the data
(learners, metrics, records) takes it unchanged.

With ``[pca] variance`` the state dimension ``k`` is known only once the training frames
are rendered (it may differ between seeds), so :attr:`VideoTask.fixed_dim` is False:
``state_dim`` and ``channel_names`` give the most (``components``), and the consumers of
a dataset read its own ``meta["channels"]`` (``pc1`` .. ``pck``, a prefix of the task's,
:meth:`~dadbench.tasks.task.Task.channels_of`). Without ``variance`` (the bundled scenes)
nothing changes: ``k = components``, and the spec hash is the same as before the key.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Any

import mujoco
from pydantic import Field, model_validator

from dadbench.budget import check_work
from dadbench.errors import DadbenchError
from dadbench.tasks.ids import ID_RE
from dadbench.tasks.kinds import TASK_KINDS, Kind
from dadbench.tasks.spec import (
    SimulationSpec,
    SplitSpec,
    Strict,
)
from dadbench.tasks.task import Task

#: The longest window the paper uses (Sec. 5.2: trajectories of 16-26 steps).
MAX_WINDOW = 26


class RenderSpec(Strict):
    """``[render]``: camera, image size and colour."""

    camera: str
    width: int = Field(32, gt=0, le=4096)
    height: int = Field(32, gt=0, le=4096)
    color: str = Field("gray", pattern="^(gray|rgb)$")


class FramesSpec(Strict):
    """``[frames]``: the rendered frame rate and which frames are kept."""

    fps: float = Field(25.0, gt=0, description="rendered frames per second of the video")
    keep: int = Field(5, ge=1, description="keep every n-th frame (the paper: 5)")


class EpisodesSpec(Strict):
    """``[episodes]``: the continuous runs, their length and warm-up."""

    count: int = Field(20, ge=4, description="continuous runs; the split is drawn over them")
    seconds: float = Field(40.0, gt=0, description="recorded length of each run")
    warmup: float = Field(2.0, ge=0, description="seconds simulated before recording")


class WindowsSpec(Strict):
    """``[windows]``: steps per training trajectory and their stride."""

    steps: int = Field(20, ge=3, le=MAX_WINDOW)
    stride: int | None = Field(None, ge=1, description="default: steps (no overlap)")


class PCASpec(Strict):
    """``[pca]``: the state dimension, or the share of variance it keeps."""

    components: int = Field(16, ge=1, description="the state dimension (with variance: "
                            "the most)")
    variance: float | None = Field(None, gt=0, le=1, allow_inf_nan=False,
                                   description="keep the fewest components explaining "
                                   "this share of the training frames' variance")


class DriveSpec(Strict):
    """One ``[[drive]]`` table: an Ornstein-Uhlenbeck signal fed to its target."""

    target: str | list[str]
    mean: float | list[float] = 0.0
    std: float | list[float] = Field(0.0)
    tau: float = Field(1.0, gt=0, description="correlation time of the signal, seconds")

    @model_validator(mode="after")
    def _check(self):
        for v in (self.std if isinstance(self.std, list) else [self.std]):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"std {v} must be finite and >= 0")
        return self

    @property
    def targets(self) -> list[str]:
        """The targets as a list."""
        return [self.target] if isinstance(self.target, str) else list(self.target)

    @property
    def width(self) -> int:
        """Components of the signal: 3 for ``wind``, else 1."""
        return 3 if self.targets == ["wind"] else 1


class VideoTaskSpec(Strict):
    """A video task file (``kind = "video"``): every table above."""

    id: str
    kind: str = Field(pattern="^video$")
    model: str
    description: str = ""
    render: RenderSpec
    frames: FramesSpec = FramesSpec()
    episodes: EpisodesSpec = EpisodesSpec()
    windows: WindowsSpec = WindowsSpec()
    pca: PCASpec = PCASpec()
    split: SplitSpec = SplitSpec()
    drive: list[DriveSpec] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check_id(self):
        if not ID_RE.match(self.id):
            raise ValueError(
                f"id {self.id!r} must look like 'name-v0' (lowercase, with a version suffix)"
            )
        return self

    # --- the sampling, derived from the frames, episodes and windows ---------------------
    @property
    def dt(self) -> float:
        """Seconds between recorded (kept) frames: ``keep / fps``."""
        return self.frames.keep / self.frames.fps

    @property
    def stride(self) -> int:
        """Frames between window starts (default: the window length)."""
        return self.windows.stride or self.windows.steps

    @property
    def frames_per_episode(self) -> int:
        """Kept frames of one full episode."""
        return int(round(self.episodes.seconds / self.dt))

    @property
    def windows_per_episode(self) -> int:
        """Windows that fit in one full episode."""
        n = self.frames_per_episode - self.windows.steps
        return 0 if n < 0 else n // self.stride + 1

    @property
    def simulation(self) -> SimulationSpec:
        """The sampling as a :class:`SimulationSpec`."""
        return SimulationSpec(dt=self.dt, steps=self.windows.steps,
                              trajectories=max(3, self.episodes.count * self.windows_per_episode))


class VideoTask(Task):
    """A video-texture task: the state is the PCA coefficients of the rendered frames."""

    kind = "video"

    @property
    def fixed_dim(self) -> bool:
        """False with ``[pca] variance``: the training frames decide the dimension."""
        return self.spec.pca.variance is None

    @property
    def channel_names(self) -> list[str]:
        """``pc1`` .. ``pc<components>``."""
        return [f"pc{i + 1}" for i in range(self.spec.pca.components)]

    @property
    def state_dim(self) -> int:
        """``components`` (the most, with ``[pca] variance``)."""
        return self.spec.pca.components

    @property
    def frame_shape(self) -> tuple[int, ...]:
        """``(height, width)``, or ``(height, width, 3)`` in colour."""
        r = self.spec.render
        return (r.height, r.width) + ((3,) if r.color == "rgb" else ())

    @cached_property
    def substeps(self) -> int:
        """MuJoCo steps per *rendered* frame (``1 / (fps * timestep)``, an integer)."""
        ts = float(self.model.opt.timestep)
        n = 1.0 / (self.spec.frames.fps * ts)
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise DadbenchError(
                f"{self.path}: key 'frames.fps' = {self.spec.frames.fps:g}: one frame "
                f"(1/fps s) is not a whole multiple of the model timestep {ts:g}: choose "
                "an fps that divides 1/timestep")
        return int(round(n))

    def episode_plan(self, trajectories: int | None = None) -> tuple[int, int, int]:
        """``(episodes E, kept frames per episode N, windows K)`` for ``trajectories``.

        The default is the task's ``episodes.count`` runs of ``episodes.seconds``. Fewer
        (or more) windows take ``E = max(4, ceil(K / w))`` episodes (``w`` windows fit in
        one), each only as long as its windows need, so that a small test dataset is cheap.

        Parameters
        ----------
        trajectories : int or None
            Windows wanted (default: the task's).

        Returns
        -------
        tuple of int
        """
        s = self.spec
        w, T, stride = s.windows_per_episode, s.windows.steps, s.stride
        if trajectories is None or int(trajectories) == s.episodes.count * w:
            return s.episodes.count, s.frames_per_episode, s.episodes.count * w
        K = int(trajectories)
        E = max(4, math.ceil(K / w))  # make_splits: >= 2 train, 1 val, 1 test
        per = math.ceil(K / E)
        return E, (per - 1) * stride + T, K

    def validate(self) -> VideoTask:
        """Check the camera, the drives and the PCA size against the model.

        Returns
        -------
        VideoTask
            self.

        Raises
        ------
        DadbenchError
            The first problem found, as one line naming the file and key.
        """
        s, m, where = self.spec, self.model, self.path
        _ = self.substeps
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, s.render.camera) < 0:
            names = ", ".join(m.camera(i).name for i in range(m.ncam)) or "(none)"
            raise DadbenchError(f"{where}: key 'render.camera': the model has no camera "
                                f"{s.render.camera!r}: use one of {names}")
        vis = m.vis.global_
        for key, size, buf, attr in (("width", s.render.width, vis.offwidth, "offwidth"),
                                     ("height", s.render.height, vis.offheight, "offheight")):
            if size > buf:
                raise DadbenchError(
                    f"{where}: key 'render.{key}' = {size} exceeds the model's offscreen "
                    f"buffer ({buf}): lower it or set <visual><global {attr}=\"{size}\"/> "
                    "in the XML")
        if s.windows_per_episode < 1:
            raise DadbenchError(
                f"{where}: key 'windows.steps' = {s.windows.steps} is longer than an episode "
                f"({s.frames_per_episode} kept frames = episodes.seconds / (keep / fps)): "
                "shorten the windows or lengthen episodes.seconds")
        for i, d in enumerate(s.drive):
            for t in d.targets:
                if t == "wind":
                    if len(d.targets) != 1:
                        raise DadbenchError(f"{where}: key 'drive[{i}].target': 'wind' "
                                            "cannot share a drive with actuators: split it")
                    continue
                name = t.removeprefix("ctrl:")
                if not t.startswith("ctrl:") or mujoco.mj_name2id(
                        m, mujoco.mjtObj.mjOBJ_ACTUATOR, name) < 0:
                    acts = ", ".join(f"ctrl:{m.actuator(j).name}" for j in range(m.nu))
                    raise DadbenchError(f"{where}: key 'drive[{i}].target': {t!r} is not "
                                        f"'wind' or an actuator: use one of wind, {acts}")
            for key in ("mean", "std"):
                v = getattr(d, key)
                if isinstance(v, list) and len(v) != d.width:
                    raise DadbenchError(f"{where}: key 'drive[{i}].{key}': {len(v)} values "
                                        f"for a signal of width {d.width}: give 1 or {d.width}")
        check_work(self, smallest=True)  # a runaway warmup fails here, not after hours
        n_train = max(1, int(round(s.split.train * s.episodes.count))) * s.frames_per_episode
        if s.pca.components > min(n_train, math.prod(self.frame_shape)):
            raise DadbenchError(
                f"{where}: key 'pca.components' = {s.pca.components} exceeds the training "
                f"samples ({n_train} frames) or pixels ({math.prod(self.frame_shape)}): "
                "lower it")
        return self

    def describe(self) -> dict[str, Any]:
        """As :meth:`Task.describe`, with the frame, the episodes and the PCA share."""
        out = super().describe()
        r = self.spec.render
        out.update(kind="video", source=f"video:{self.model_path.name}",
                   frame=f"{r.width}x{r.height} {r.color}", episodes=self.spec.episodes.count)
        if not self.fixed_dim:  # state_dim / channels: the most; a dataset has its own
            out["pca_variance"] = self.spec.pca.variance
        return out


TASK_KINDS.register("video", Kind("video", VideoTaskSpec, VideoTask, environment=False,
                        generation_uses_all_cores=False),
                   description="rendered frames of a scene, reduced to PCA states")
