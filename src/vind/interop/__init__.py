"""Outside formats: ROS 1/2 bags (rosbags), ASL/EuRoC CSV folders, range-beacon data sets (CMU
Plaza .mat, TU Chemnitz Labyrinth text), TUM trajectories.

Readers produce a :class:`Recording` of :class:`~vind.msg.MessageBatch` streams. Each reader
describes itself with a :class:`ReaderSpec`; :func:`open_recording` picks the reader by the path
from the registry (:func:`reader_specs`: the built-in formats, :func:`register_reader`, and the
entry point group ``vind.readers``).
"""

from vind.interop.reader_spec import ReaderSpec
from vind.interop.readers import formats_text, open_recording, reader_specs, register_reader
from vind.interop.recording import GnssBatch, RangeBatch, Recording
from vind.interop.tum import read_tum, write_tum

__all__ = [
    "GnssBatch",
    "RangeBatch",
    "ReaderSpec",
    "Recording",
    "formats_text",
    "open_recording",
    "read_tum",
    "reader_specs",
    "register_reader",
    "write_tum",
]
