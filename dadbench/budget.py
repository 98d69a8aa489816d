"""Cost bounds before any long work: refuse a dataset that cannot fit or would run away.

One helper for every command that generates or fits data (``generate``, ``run``, ``sweep``,
``record``): :func:`check_dataset_budget` is called by :func:`dadbench.data.generate.generate`
and by the run preflight, before anything of the dataset's size is allocated or simulated.
It bounds every size a task can name:

* memory (:func:`check_dataset_memory`): 80 % of the machine's physical memory, or
  ``DADBENCH_MAX_MEMORY`` (gigabytes), which the commands' ``--max-memory GB`` flag sets;
* simulated MuJoCo steps (:func:`work_estimate`): trajectories x steps x substeps of a
  dynamics task (its ``[shift]`` split included); episodes x (warmup + recorded frames) x
  substeps of a video task. At most :data:`DEFAULT_MAX_STEPS`, or ``DADBENCH_MAX_STEPS``
  (``--max-steps N``);
* rendered frames of a video task: at most :data:`DEFAULT_MAX_FRAMES`, or
  ``DADBENCH_MAX_FRAMES`` (``--max-frames N``).

A refusal is one line naming the task's keys behind the estimate and the override. A video
task's loading (:meth:`VideoTask.validate`) checks the smallest dataset it can make
(``check_work(task, smallest=True)``), so a runaway key such as ``episodes.warmup = 1e9``
fails when the file is read.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING

from dadbench.errors import DadbenchError

if TYPE_CHECKING:
    from dadbench.tasks.task import Task

#: The environment variable (and the ``--max-memory`` flag) that sets the limit, in GB.
MEMORY_ENV = "DADBENCH_MAX_MEMORY"
#: Copies of one (K, T, 2d + n_u + full-physics state) float64 array a run holds at its
#: peak (simulator states, observations, the learner's aggregate). Measured: cartpole,
#: 3000 trajectories x 30 steps, dad over linear ridge, 2 iterations, peak RSS 68.5 MB
#: above a 12-trajectory run, 6.3 copies of 10.8 MB; rounded up to 8.
PEAK_FACTOR = 8

#: The environment variables (and ``--max-steps`` / ``--max-frames``) of the work bounds.
STEPS_ENV = "DADBENCH_MAX_STEPS"
FRAMES_ENV = "DADBENCH_MAX_FRAMES"
#: Default bounds: about 1700x the MuJoCo steps (5.8e5, cartpole-v0) and 250x the rendered
#: frames (4000, the video tasks) of the largest bundled task's dataset. 1e9 steps of a
#: small model take roughly half an hour here.
DEFAULT_MAX_STEPS = 1_000_000_000
DEFAULT_MAX_FRAMES = 1_000_000
#: Float64 copies of every rendered frame a video dataset holds at its peak (the pixels
#: scaled to [0, 1], centred for the PCA, its SVD's workspace), besides the uint8 frames.
VIDEO_PEAK_COPIES = 4
#: The largest seed: scikit-learn's ``random_state`` (the tree bases) takes at most
#: 2**32 - 1, so every seed is held to it.
MAX_SEED = 2**32 - 1


def check_seed(seed) -> None:
    """Refuse a seed above :data:`MAX_SEED`, naming ``--seed``.

    Parameters
    ----------
    seed : int
        The seed.

    Raises
    ------
    DadbenchError
        A seed above :data:`MAX_SEED`.
    """
    if int(seed) > MAX_SEED:
        raise DadbenchError(f"--seed {int(seed)} is above {MAX_SEED} (2**32 - 1, the largest "
                            "seed every base regressor takes): pass a smaller --seed")


def physical_memory() -> int:
    """Bytes of physical memory (0 when unknown)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0


def parse_count(text: str, *, where: str) -> float:
    """A positive, finite count (``1e9`` is fine), or a one-line error naming ``where``.

    Parameters
    ----------
    text : str
        The value.
    where : str
        The flag or variable, for the message.

    Returns
    -------
    float

    Raises
    ------
    DadbenchError
        Not a positive finite number.
    """
    try:
        n = float(text)
    except (TypeError, ValueError):
        n = float("nan")
    if not (math.isfinite(n) and n >= 1):
        raise DadbenchError(f"{where} = {text!r} is not a positive count: give e.g. 1e9")
    return n


def _limit(env: str, default: int) -> tuple[float, str]:
    text = os.environ.get(env)
    if text:
        return parse_count(text, where=env), f"{env}={text}"
    return float(default), "the default"


def parse_gigabytes(text: str, *, where: str) -> float:
    """A positive, finite number of gigabytes, or a one-line error naming ``where``.

    Parameters
    ----------
    text : str
        The value.
    where : str
        The flag or variable, for the message.

    Returns
    -------
    float

    Raises
    ------
    DadbenchError
        Not a positive finite number.
    """
    try:
        gb = float(text)
    except (TypeError, ValueError):
        gb = float("nan")
    if not (math.isfinite(gb) and gb > 0):
        raise DadbenchError(f"{where} = {text!r} is not a positive number of gigabytes: "
                            "give e.g. 16")
    return gb


def memory_limit() -> tuple[int, str]:
    """The limit in bytes, and where it comes from (for the message).

    Returns
    -------
    limit : int
    source : str
    """
    env = os.environ.get(MEMORY_ENV)
    if env:
        return int(parse_gigabytes(env, where=MEMORY_ENV) * 1e9), f"{MEMORY_ENV}={env}"
    phys = physical_memory()
    if phys <= 0:
        return 1 << 62, "no limit"
    return int(0.8 * phys), "80 % of this machine's memory"


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_memory(needed: float, what: str) -> None:
    """Refuse ``what`` when its estimate ``needed`` (bytes) exceeds the limit.

    Parameters
    ----------
    needed : float
        Estimated bytes.
    what : str
        What needs them, for the message.

    Raises
    ------
    DadbenchError
        Over the limit.
    """
    limit, source = memory_limit()
    if needed > limit:
        raise DadbenchError(
            f"{what} needs about {_gb(needed)} of memory, more than the {_gb(limit)} allowed "
            f"({source}): use fewer trajectories (-k) or steps, or allow it with "
            "--max-memory GB")


def dataset_bytes(task: Task, trajectories: int) -> float:
    """Estimated peak bytes of generating and fitting ``trajectories`` of ``task``.

    Parameters
    ----------
    task : Task
        The task.
    trajectories : int
        Trajectories.

    Returns
    -------
    float
    """
    import mujoco  # here, so that the command line's option parsing stays light

    T = int(task.spec.simulation.steps)
    try:
        full = mujoco.mj_stateSize(task.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    except Exception:  # a model that cannot be built fails later with its own message
        full = 0
    per_step = 8.0 * (2 * task.state_dim + task.n_inputs + full)
    shift = getattr(task.spec, "shift", None)  # a [shift] table adds its own trajectories
    K = float(trajectories) + float(getattr(shift, "trajectories", 0) or 0)
    return PEAK_FACTOR * K * T * per_step


def check_dataset_memory(task: Task, trajectories: int) -> None:
    """Refuse a dataset of ``trajectories`` x ``steps`` of ``task`` that cannot fit.

    Parameters
    ----------
    task : Task
        The task.
    trajectories : int
        Trajectories.

    Raises
    ------
    DadbenchError
        Over the memory limit.
    """
    check_memory(dataset_bytes(task, trajectories),
                 f"task {task.id} with {trajectories} trajectories x "
                 f"{task.spec.simulation.steps} steps")


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def work_estimate(task: Task, trajectories: int | None = None, *, smallest: bool = False
                  ) -> dict:
    """MuJoCo steps and rendered frames of ``trajectories`` of ``task``, with the terms.

    Parameters
    ----------
    task : Task
        The task.
    trajectories : int or None
        Trajectories (default: the task's count).
    smallest : bool
        The smallest dataset the task can make instead.

    Returns
    -------
    dict
        ``steps``, ``frames``, ``pixels`` (rendered frames x pixels per frame),
        ``terms`` (the product, spelled with the task's keys) and ``keys`` (the keys to
        lower, the largest contribution first).
    """
    s = task.spec
    sub = task.substeps
    if task.kind == "video":
        if smallest:
            E, N = 4, s.windows.steps
        else:
            E, N, _ = task.episode_plan(trajectories)
        fps, keep = float(s.frames.fps), int(s.frames.keep)
        warm = round(float(s.episodes.warmup) * fps)
        rec = float(N) * keep
        keys = ["episodes.warmup", "episodes.seconds"] if warm > rec else \
            ["episodes.seconds", "episodes.warmup"]
        keys += ["episodes.count (or -k)", "frames.fps"]
        terms = (f"{E} episodes x ({_fmt(warm)} warmup frames of episodes.warmup "
                 f"{_fmt(s.episodes.warmup)} s + {_fmt(rec)} recorded frames) x {sub} "
                 "substeps")
        r = s.render
        px = r.width * r.height * (3 if r.color == "rgb" else 1)
        return {"steps": float(E) * (warm + rec) * sub, "frames": float(E) * N,
                "pixels": float(E) * N * px, "terms": terms, "keys": keys}
    T = int(s.simulation.steps)
    K = 4 if smallest else float(trajectories or s.simulation.trajectories)
    shift = getattr(s, "shift", None)
    if shift is not None and not smallest:
        frac = shift.fraction if shift.fraction is not None else s.split.test
        K += max(1, round(frac * K))
    keys = sorted([("simulation.trajectories (or -k)", K), ("simulation.steps", T),
                   ("simulation.dt", sub)], key=lambda kv: -kv[1])
    terms = f"{_fmt(K)} trajectories x {T - 1} intervals x {sub} substeps (simulation.dt)"
    return {"steps": float(K) * (T - 1) * sub, "frames": 0.0, "pixels": 0.0,
            "terms": terms, "keys": [k for k, _ in keys]}


def check_work(task: Task, trajectories: int | None = None, *, smallest: bool = False) -> None:
    """Refuse a dataset of ``task`` whose MuJoCo steps or rendered frames exceed the bounds.

    Parameters
    ----------
    task : Task
        The task.
    trajectories : int or None
        Trajectories (default: the task's count).
    smallest : bool
        Check the smallest dataset the task can make.

    Raises
    ------
    DadbenchError
        Over a bound; the line names the task's keys and the override.
    """
    est = work_estimate(task, trajectories, smallest=smallest)
    what = f"{task.path}: the smallest dataset" if smallest else f"task {task.id}"
    lower = ", ".join(est["keys"])
    for n, env, default, flag, unit in (
            (est["steps"], STEPS_ENV, DEFAULT_MAX_STEPS, "--max-steps N", "MuJoCo steps"),
            (est["frames"], FRAMES_ENV, DEFAULT_MAX_FRAMES, "--max-frames N",
             "rendered frames")):
        limit, source = _limit(env, default)
        if n > limit:
            raise DadbenchError(
                f"{what} needs about {_fmt(n)} {unit} ({est['terms']}), more than the "
                f"{_fmt(limit)} allowed ({source}): lower {lower}, or allow it with {flag} "
                f"({env})")


def video_bytes(task: Task, trajectories: int | None = None) -> float:
    """Estimated peak bytes of generating a video task's dataset (its rendered frames).

    Parameters
    ----------
    task : VideoTask
        The task.
    trajectories : int or None
        Windows (default: the task's).

    Returns
    -------
    float
    """
    est = work_estimate(task, trajectories)
    return est["pixels"] * (1 + 8 * VIDEO_PEAK_COPIES)


def check_dataset_budget(task: Task, trajectories: int | None = None) -> None:
    """Every bound at once, before any work: MuJoCo steps, rendered frames and memory.

    Parameters
    ----------
    task : Task
        The task.
    trajectories : int or None
        Trajectories (default: the task's count).

    Raises
    ------
    DadbenchError
        Over a bound.
    """
    if task.kind == "video":
        check_work(task, trajectories)  # before the frame count is worth multiplying
        est = work_estimate(task, trajectories)
        check_memory(video_bytes(task, trajectories),
                     f"task {task.id} with {_fmt(est['frames'])} rendered frames")
    else:
        check_dataset_memory(task, int(trajectories or task.spec.simulation.trajectories))
        check_work(task, trajectories)
