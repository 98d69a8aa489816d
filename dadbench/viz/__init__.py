"""rerun recordings of true and predicted rollouts."""

from dadbench.viz.recording import *  # noqa: F403
from dadbench.viz.recording import (  # noqa: F401  (names the CLI and tests use)
    FitCollector,
    Fitted,
    IterationRecorder,
    fitted_from_run,
    pick_trajectories,
    record_models,
    write_recording,
)
