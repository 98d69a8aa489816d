"""rerun recordings of true and predicted rollouts.

Modules: :mod:`~dadbench.viz.kinematics` (states to body poses),
:mod:`~dadbench.viz.geometry` (MJCF geoms to rerun primitives),
:mod:`~dadbench.viz.layout` (entity names, colours, the viewer layout),
:mod:`~dadbench.viz.hooks` (what a fit keeps for a recording),
:mod:`~dadbench.viz.recording` (:func:`write_recording`),
:mod:`~dadbench.viz.fitted` (fitted models to a recording) and
:mod:`~dadbench.viz.viewer` (opening the viewer). ``rerun`` itself is imported only
when a recording is written.
"""

from dadbench.viz.fitted import (
    DEFAULT_TRAJECTORIES,
    Fitted,
    fitted_from_run,
    pick_trajectories,
    record_models,
)
from dadbench.viz.geometry import VISIBLE_GROUPS, geom_archetype
from dadbench.viz.hooks import DadIterations, FitCollector, IterationRecorder
from dadbench.viz.kinematics import Poses, body_poses, states_to_qpos, trace_point
from dadbench.viz.layout import (
    GHOST_ALPHA,
    LEGEND_MAX_CHANNELS,
    PALETTE,
    TRUTH,
    TRUTH_COLOR,
    path_part,
)
from dadbench.viz.recording import RecordingInfo, write_recording
from dadbench.viz.viewer import has_display, open_viewer

__all__ = [
    "DEFAULT_TRAJECTORIES", "GHOST_ALPHA", "LEGEND_MAX_CHANNELS", "PALETTE", "TRUTH",
    "TRUTH_COLOR", "VISIBLE_GROUPS", "DadIterations", "FitCollector", "Fitted",
    "IterationRecorder", "Poses", "RecordingInfo", "body_poses", "fitted_from_run",
    "geom_archetype", "has_display", "open_viewer", "path_part", "pick_trajectories",
    "record_models", "states_to_qpos", "trace_point", "write_recording",
]
