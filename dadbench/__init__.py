"""dadbench: a MuJoCo benchmark for multi-step prediction of learned dynamics models.

The pipeline (see README):

    Task --simulate--> Dataset --Learner.fit--> model --rollout/metrics--> RunRecord
"""

from dadbench._version import __version__
from dadbench.errors import DadbenchError

__all__ = ["DadbenchError", "LearnedDynamicsEnv", "__version__"]


def __getattr__(name):
    # lazy, so that ``import dadbench`` does not import gymnasium (dadbench.envs)
    if name == "LearnedDynamicsEnv":
        from dadbench.envs import LearnedDynamicsEnv

        return LearnedDynamicsEnv
    raise AttributeError(f"module 'dadbench' has no attribute {name!r}")
