"""Stage 4, the learned model.

Base regressors, their tuning, the one batched rollout and the multi-step metrics.
"""

from dadbench.model import ensemble as _ensemble  # noqa: F401  (registers the ``ensemble`` base)
from dadbench.model import neural as _neural  # noqa: F401  (registers the ``mlp`` base)
from dadbench.model import sindy as _sindy  # noqa: F401  (registers the ``sindy`` base)
