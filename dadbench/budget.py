"""Memory estimates before big allocations: refuse a run that cannot fit, with the estimate.

One helper for every command that generates or fits data (``generate``, ``run``, ``sweep``,
``record``): :func:`check_dataset_memory` is called by :func:`dadbench.data.generate.generate`
and by the run preflight, before anything of the dataset's size is allocated. The limit is
80 % of the machine's physical memory, or ``DADBENCH_MAX_MEMORY`` (gigabytes), which the
commands' ``--max-memory GB`` flag sets.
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


def physical_memory() -> int:
    """Bytes of physical memory (0 when unknown)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0


def parse_gigabytes(text: str, *, where: str) -> float:
    """A positive, finite number of gigabytes, or a one-line error naming ``where``."""
    try:
        gb = float(text)
    except (TypeError, ValueError):
        gb = float("nan")
    if not (math.isfinite(gb) and gb > 0):
        raise DadbenchError(f"{where} = {text!r} is not a positive number of gigabytes: "
                            "give e.g. 16")
    return gb


def memory_limit() -> tuple[int, str]:
    """The limit in bytes, and where it comes from (for the message)."""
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
    """Refuse ``what`` when its estimate ``needed`` (bytes) exceeds the limit."""
    limit, source = memory_limit()
    if needed > limit:
        raise DadbenchError(
            f"{what} needs about {_gb(needed)} of memory, more than the {_gb(limit)} allowed "
            f"({source}): use fewer trajectories (-k) or steps, or allow it with "
            "--max-memory GB")


def dataset_bytes(task: Task, trajectories: int) -> float:
    """Estimated peak bytes of generating and fitting ``trajectories`` of ``task``."""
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
    """Refuse a dataset of ``trajectories`` x ``steps`` of ``task`` that cannot fit."""
    check_memory(dataset_bytes(task, trajectories),
                 f"task {task.id} with {trajectories} trajectories x "
                 f"{task.spec.simulation.steps} steps")
