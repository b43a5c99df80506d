"""What a recording reader is: :class:`ReaderSpec`, the self-description every reader gives.

A leaf module (standard library only), so that the reader modules describe themselves with it
and the registry (:mod:`vind.interop.readers`) imports them, never the other way round.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vind.interop.recording import Recording

__all__ = ["ReaderSpec"]


@dataclass(frozen=True)
class ReaderSpec:
    """A recording format and how to read it.

    Attributes:
        name: the format's short name (``rosbag1``, ``asl``, ...), unique among the readers.
        opens: what it opens, in a few words, for error texts and help (``a ROS 1 .bag file``).
        probe: ``probe(path)`` says whether ``path`` (which exists) is in this format; it reads
            as little as it needs (a magic number, a file name) and raises nothing for a path
            of another format.
        read: ``read(path)`` reads the whole recording; raises
            :class:`~vind.errors.InteropError` naming the file and what is wrong.
    """

    name: str
    opens: str
    probe: Callable[[Path], bool]
    read: Callable[[Path], Recording]

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("-", "").replace("_", "").isalnum():
            raise ValueError(f"ReaderSpec.name: expected a short name, got {self.name!r}")
        if not callable(self.probe) or not callable(self.read):
            raise TypeError(f"ReaderSpec {self.name}: probe and read must be callables")
