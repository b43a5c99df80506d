"""A recording read into memory: named streams of message batches, plus raw GNSS fixes.

Every reader (ROS 1/2 bags, ASL/EuRoC CSV folders, Vind's simulator) produces a
:class:`Recording`; `vind replay` and `vind calibrate` consume it. Stream names are
``<source>#<part>``: a ROS ``sensor_msgs/Imu`` topic ``/imu/data`` gives ``/imu/data#gyro``
(Twist3D, angular part), ``/imu/data#accel`` (Accel3D, linear part: specific force) and
``/imu/data#orientation`` (Pose3D, orientation part, when the IMU provides one); an Odometry
topic gives ``#pose`` and ``#twist``; pose/twist/accel topics give one stream with the same
suffix; NavSatFix topics give a :class:`GnssBatch` named after the topic.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vind.errors import InteropError
from vind.msg import MessageBatch, merge_batches

__all__ = ["GnssBatch", "Recording", "open_recording", "register_reader"]


@dataclass(frozen=True, eq=False)
class GnssBatch:
    """Raw GNSS fixes (sensor_msgs/NavSatFix), before a producer turns them into positions.

    Attributes:
        stamps_ns: (N,) int64.
        lat_lon_alt: (N, 3): latitude [deg], longitude [deg], altitude [m] (WGS-84 ellipsoid).
        covariance_enu: (N, 3, 3) position covariance [m²] in east, north, up.
        status: (N,) int (−1 no fix, 0 fix, 1 SBAS, 2 GBAS).
        frame_id: antenna frame.
    """

    stamps_ns: NDArray[np.int64]
    lat_lon_alt: NDArray[np.float64]
    covariance_enu: NDArray[np.float64]
    status: NDArray[np.int64]
    frame_id: str = ""

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])


@dataclass(frozen=True, eq=False)
class Recording:
    """Named streams of one recording.

    Attributes:
        source: where it was read from.
        streams: message batches by stream name.
        gnss: raw GNSS fixes by stream name.
        receive_stamps_ns: for bag streams, the time the recorder received each message (the
            header stamp is in the batch), for delay diagnostics.
    """

    source: str
    streams: dict[str, MessageBatch] = field(default_factory=dict)
    gnss: dict[str, GnssBatch] = field(default_factory=dict)
    receive_stamps_ns: dict[str, NDArray[np.int64]] = field(default_factory=dict)

    def stream(self, name: str) -> MessageBatch:
        """A stream by name; ``InteropError`` listing what exists otherwise."""
        try:
            return self.streams[name]
        except KeyError:
            raise InteropError(
                f"{self.source}: no stream {name!r}; it has "
                + (", ".join(sorted(self.streams)) or "no message streams")
            ) from None

    @property
    def start_ns(self) -> int:
        firsts = [int(b.stamps_ns[0]) for b in self.streams.values() if len(b)]
        firsts += [int(g.stamps_ns[0]) for g in self.gnss.values() if len(g)]
        return min(firsts) if firsts else 0

    @property
    def end_ns(self) -> int:
        lasts = [int(b.stamps_ns[-1]) for b in self.streams.values() if len(b)]
        lasts += [int(g.stamps_ns[-1]) for g in self.gnss.values() if len(g)]
        return max(lasts) if lasts else 0

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9

    def merged(self, names: list[str] | None = None) -> Iterator[tuple[str, int]]:
        """(stream name, row) of the chosen message streams in time order."""
        chosen = sorted(self.streams) if names is None else names
        return merge_batches([(n, self.stream(n)) for n in chosen])

    def summary(self) -> list[tuple[str, str, int, float]]:
        """(stream, type, count, mean rate [Hz]) per stream."""
        rows: list[tuple[str, str, int, float]] = []
        for name, b in sorted(self.streams.items()):
            rows.append((name, b.kind.value, len(b), _rate(b.stamps_ns)))
        for name, g in sorted(self.gnss.items()):
            rows.append((name, "NavSatFix", len(g), _rate(g.stamps_ns)))
        return rows


def _rate(stamps: NDArray[np.int64]) -> float:
    if len(stamps) < 2 or stamps[-1] == stamps[0]:
        return 0.0
    return float((len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-9))


Reader = Callable[[Path], Recording]
_READERS: list[tuple[Callable[[Path], bool], Reader]] = []


def register_reader(accepts: Callable[[Path], bool], reader: Reader) -> None:
    """Plug in a recording format: ``accepts(path)`` says whether ``reader`` can read it."""
    _READERS.append((accepts, reader))


def open_recording(path: str | Path) -> Recording:
    """Read a recording of any registered format (ROS 1/2 bag, ASL CSV folder)."""
    p = Path(path)
    if not p.exists():
        raise InteropError(f"{p}: no such file or folder")
    _register_builtin()
    for accepts, reader in _READERS:
        if accepts(p):
            return reader(p)
    raise InteropError(
        f"{p}: not a recording Vind can read (expected a ROS 1 .bag, a ROS 2 bag folder with "
        "metadata.yaml, or an ASL/EuRoC folder of <sensor>/data.csv)"
    )


_BUILTIN_DONE: list[bool] = []


def _register_builtin() -> None:
    if _BUILTIN_DONE:
        return
    from vind.interop import asl, rosbag

    register_reader(rosbag.accepts, rosbag.read_bag)
    register_reader(asl.accepts, asl.read_asl)
    _BUILTIN_DONE.append(True)
