"""The grid of a sweep: its cells, grids of cells and the default leaderboard's grids.

Both halves of :mod:`dadbench.results` speak these types: running plans a grid into
cells and runs them (:mod:`dadbench.results.running.sweep`, ``executors``,
``schedule``); reporting labels a row by how its configuration differs from its
learner's default grid (:func:`dadbench.results.reporting.rows.config_label`). A
:class:`Cell` holds the arguments of one run and the configuration they hash to; it is
filled in by :func:`dadbench.results.running.sweep.plan`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from dadbench.learners import available_learners, broken_learners
from dadbench.results.records import record_filename
from dadbench.tasks.ids import task_name
from dadbench.tasks.task import discover_tasks

__all__ = ["DEFAULT_SEEDS", "PEER_BASES", "TREE_BASE", "TREE_BASE_PARAMS",
           "TREE_LEARNER_PARAMS", "Cell", "Grid", "default_grids", "default_task_ids",
           "registered_learners"]

DEFAULT_SEEDS = 5
#: The tree-based base regressor of the default sweep (DaD needs no gradients).
TREE_BASE = "sklearn.ensemble:ExtraTreesRegressor"
TREE_BASE_PARAMS: dict[str, Any] = {"n_estimators": 30, "min_samples_leaf": 3, "n_jobs": 1}
#: Learner parameters for the tree grid (applied only to learners that take them): DaD
#: refits on at most 50k aggregate rows, and refits 6 of its 30 trees an iteration
#: (``refresh``, :func:`dadbench.learners.aggregate.refit`). What they cost and change
#: against a full refit, measured: ``docs/measured.md``.
TREE_LEARNER_PARAMS: dict[str, Any] = {"max_aggregate": 50_000, "refresh": 0.2}
#: The field's base regressors the default sweep runs single-step and DaD over.
PEER_BASES = ("sindy", "ensemble")


@dataclass(frozen=True)
class Cell:
    """One sweep cell: the arguments of one run and the config they hash to."""

    task_ref: str
    learner: str
    base: str
    seed: int
    trajectories: int | None
    iterations: int | None
    base_params: dict = field(default_factory=dict, hash=False)
    learner_params: dict = field(default_factory=dict, hash=False)
    config: dict = field(default_factory=dict, hash=False, compare=False)
    config_hash: str = ""

    @property
    def filename(self) -> str:
        """The cell's record file name (:func:`~dadbench.results.records.record_filename`)."""
        return record_filename(self.config)

    @property
    def label(self) -> str:
        """``<task id>/<learner>/<base>/seed<n>``, for progress and failures."""
        return f"{self.config['task_id']}/{self.learner}/{self.base}/seed{self.seed}"

    @property
    def dataset_key(self) -> tuple[str, int, int]:
        """``(task id, seed, trajectories)``: the cells of one key share a dataset."""
        return (self.config["task_id"], self.config["seed"], self.config["trajectories"])

    def run_kwargs(self) -> dict:
        """Keyword arguments of a run, besides task and learner.

        Returns
        -------
        dict
            For :func:`~dadbench.results.running.runner.run_experiment`.
        """
        return {"seed": self.seed, "trajectories": self.trajectories,
                "iterations": self.iterations, "base": self.base,
                "base_params": dict(self.base_params),
                "learner_params": dict(self.learner_params)}


@dataclass
class Grid:
    """A product of tasks x learners x bases x seeds with shared settings.

    ``tasks=None`` means every default task and ``learners=None`` every registered
    learner, both discovered when the plan is made (so new ones join automatically).
    ``learner_params`` and ``iterations`` go to the learners that accept them.
    """

    tasks: Sequence[str] | None = None
    learners: Sequence[str] | None = None
    bases: Sequence[str] = ("rff",)
    seeds: Sequence[int] = tuple(range(DEFAULT_SEEDS))
    trajectories: int | None = None
    iterations: int | None = None
    base_params: dict = field(default_factory=dict)
    learner_params: dict = field(default_factory=dict)


def default_task_ids() -> list[str]:
    """The tasks a default sweep covers: every bundled task except the ``-clean`` ones.

    ``pendulum-clean-v0`` repeats ``pendulum-v0`` without noise; name those with
    ``--tasks`` to include them.

    Returns
    -------
    list of str
    """
    return [t for t in discover_tasks() if not task_name(t).endswith("-clean")]


def registered_learners() -> list[str]:
    """Every learner that loads (a broken plugin is left out; ``dadbench list`` shows it).

    Returns
    -------
    list of str
    """
    broken = broken_learners()
    return [n for n in available_learners() if n not in broken]


def default_grids(*, tasks: Sequence[str] | None = None, seeds: Sequence[int] | None = None,
                  trajectories: int | None = None, iterations: int | None = None,
                  learners: Sequence[str] | None = None) -> list[Grid]:
    """The default leaderboard's grids.

    Tasks x all learners x ``rff``, plus single-step and DaD over extremely randomized
    trees (:data:`TREE_BASE`) and over the field's bases (:data:`PEER_BASES`: SINDy and a
    bootstrap ensemble of RFF ridge).

    Parameters
    ----------
    tasks : sequence of str, optional
        Task ids (default: :func:`default_task_ids`, when the plan is made).
    seeds : sequence of int, optional
        Seeds (default: ``range(DEFAULT_SEEDS)``).
    trajectories : int, optional
        Trajectories per dataset (default: each task's).
    iterations : int, optional
        An iterative learner's iterations (default: each learner's).
    learners : sequence of str, optional
        Learner names (default: :func:`registered_learners`).

    Returns
    -------
    list of Grid
    """
    seeds = tuple(range(DEFAULT_SEEDS)) if seeds is None else tuple(seeds)
    names = list(learners) if learners is not None else registered_learners()
    common = {"tasks": tasks, "seeds": seeds, "trajectories": trajectories,
              "iterations": iterations}
    grids = [Grid(learners=names, bases=("rff",), **common)]
    tree_learners = [n for n in ("single-step", "dad") if n in names]
    if tree_learners:
        grids.append(Grid(learners=tree_learners, bases=(TREE_BASE,),
                          base_params=dict(TREE_BASE_PARAMS),
                          learner_params=dict(TREE_LEARNER_PARAMS), **common))
        grids.append(Grid(learners=tree_learners, bases=PEER_BASES, **common))
    return grids
