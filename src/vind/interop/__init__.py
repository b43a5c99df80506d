"""Outside formats: ROS 1/2 bags (rosbags), ASL/EuRoC CSV folders, range-beacon data sets (CMU
Plaza .mat, TU Chemnitz Labyrinth text), TUM trajectories.

Readers produce a :class:`Recording` of :class:`~vind.msg.MessageBatch` streams;
``open_recording`` picks the reader by the path.
"""

from vind.interop.recording import (
    GnssBatch,
    RangeBatch,
    Recording,
    open_recording,
    register_reader,
)
from vind.interop.tum import read_tum, write_tum

__all__ = [
    "GnssBatch",
    "RangeBatch",
    "Recording",
    "open_recording",
    "read_tum",
    "register_reader",
    "write_tum",
]
