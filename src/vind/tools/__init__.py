"""Evaluation and plotting tools: trajectories against a reference, figures of the results.

- :mod:`vind.tools.evaluate` — the evaluation pipeline over :mod:`~vind.tools.association`
  (by time), :mod:`~vind.tools.alignment` (SE(3)/SE(2)/origin), :mod:`~vind.tools.metrics`
  (ATE, RPE, mean squared error, heading error) and :mod:`~vind.tools.consistency` (NEES),
  pure numpy;
- :mod:`vind.tools.io` — TUM files, ASL/EuRoC pose CSVs and ``vind replay`` outputs as
  :class:`PoseTrajectory`;
- :mod:`vind.tools.plot` — matplotlib figures (the optional ``plot`` extra, imported only by
  that module's functions): trajectories, errors over time, covariance ellipses.

The metric definitions are in ``docs/tools.md``.
"""

from vind.tools.alignment import Alignment, AlignMethod, align_trajectory, fit_alignment, umeyama
from vind.tools.association import Association, AssociationMethod, associate
from vind.tools.consistency import NeesResult, covariance_from_sigmas, nees, nees_test
from vind.tools.errors import EvaluationError, PlotUnavailable
from vind.tools.evaluate import Evaluation, evaluate
from vind.tools.io import (
    StateTable,
    read_asl_poses,
    read_state_csv,
    read_trajectories,
    read_trajectory,
    state_csv_for,
    trajectory_files,
)
from vind.tools.metrics import (
    AteResult,
    ErrorStats,
    HeadingResult,
    RpeResult,
    RpeUnit,
    absolute_trajectory_error,
    heading_error,
    mean_squared_error,
    relative_pose_error,
    squared_position_errors,
)
from vind.tools.trajectory import PoseTrajectory

__all__ = [
    "AlignMethod",
    "Alignment",
    "Association",
    "AssociationMethod",
    "AteResult",
    "ErrorStats",
    "Evaluation",
    "EvaluationError",
    "HeadingResult",
    "NeesResult",
    "PlotUnavailable",
    "PoseTrajectory",
    "RpeResult",
    "RpeUnit",
    "StateTable",
    "absolute_trajectory_error",
    "align_trajectory",
    "associate",
    "covariance_from_sigmas",
    "evaluate",
    "fit_alignment",
    "heading_error",
    "mean_squared_error",
    "nees",
    "nees_test",
    "read_asl_poses",
    "read_state_csv",
    "read_trajectories",
    "read_trajectory",
    "relative_pose_error",
    "squared_position_errors",
    "state_csv_for",
    "trajectory_files",
    "umeyama",
]
