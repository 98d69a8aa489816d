"""dadbench: a MuJoCo benchmark for multi-step prediction of learned dynamics models.

The package is the pipeline, one subpackage per stage, each importing only from the
stages before it (``tests/test_architecture.py`` checks this)::

    tasks/     what to simulate: TOML spec, channels, sources, controllers, policies
    sim/       stepping the true system: one interval, closed loops, start redraws
    data/      datasets: generation (noise, split), files, the content-hashed cache
    model/     the learned model: base regressors, tuning, the batched rollout, metrics
    learners/  single-step, DaD, lagged-error, BPTT and their registry
    control/   a learned model as a controller in the true system: costs, MPC, LQR
    results/   run records and sweep grids, shared by its two halves:
      running/    one run (its config, its scorers), sweeps, executors
      reporting/  the leaderboard: rows, ranks, Markdown, CSV, HTML, figures
    api        ``dadbench.evaluate``: score your own regressor, learner or f(x, u)
    viz/       rerun recordings;  envs/  Gymnasium envs;  cli  the command line

Below them sit leaf modules every stage shares: ``errors``, ``registry``, ``arrays``,
``fileio``, ``paths``, ``progress``, ``threads``, ``budget``, ``seeding`` (the named
random streams).
"""

from dadbench._version import __version__
from dadbench.errors import DadbenchError

__all__ = ["DadbenchError", "LearnedDynamicsEnv", "__version__", "evaluate"]


def __getattr__(name):
    # lazy, so that ``import dadbench`` does not import gymnasium (dadbench.envs)
    if name == "LearnedDynamicsEnv":
        from dadbench.envs import LearnedDynamicsEnv

        return LearnedDynamicsEnv
    if name == "evaluate":  # lazy: the whole pipeline (mujoco, the learners) loads with it
        from dadbench.api import evaluate

        return evaluate
    raise AttributeError(f"module 'dadbench' has no attribute {name!r}")
