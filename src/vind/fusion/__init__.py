"""Fusion: asynchronous sensor streams into one filter's belief (pure: numpy and numba).

One event model with two drivers. :class:`FusionCore` keeps the history (save, revert, expire)
and applies each event with the compiled step of :mod:`vind.fusion.step`; its
:meth:`~FusionCore.run_sequence` (:mod:`vind.fusion.batch`) runs the same step in one compiled
loop over a whole recording. :mod:`vind.fusion.plan` turns a configuration's filter into a core.
"""

from vind.fusion.codes import MIN_VARIANCE, FilterKind, Outcome, Pre, Role
from vind.fusion.core import FusionCore
from vind.fusion.poses import pose_view
from vind.fusion.streams import (
    InputPart,
    InputStream,
    MeasurementStream,
    RangeColumns,
    RangeReading,
    RangeStream,
    SequenceOutput,
    StreamStats,
)

__all__ = [
    "MIN_VARIANCE",
    "FilterKind",
    "FusionCore",
    "InputPart",
    "InputStream",
    "MeasurementStream",
    "Outcome",
    "Pre",
    "RangeColumns",
    "RangeReading",
    "RangeStream",
    "Role",
    "SequenceOutput",
    "StreamStats",
    "pose_view",
]
