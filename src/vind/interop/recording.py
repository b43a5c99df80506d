"""A recording read into memory: named streams of message batches, plus raw GNSS fixes.

Every reader (:mod:`vind.interop.readers` lists them) produces a :class:`Recording`;
``vind replay`` and ``vind calibrate`` consume it. Stream names are ``<source>#<part>``: a ROS
``sensor_msgs/Imu`` topic ``/imu/data`` gives ``/imu/data#gyro`` (Twist3D, angular part),
``/imu/data#accel`` (Accel3D, linear part: specific force) and ``/imu/data#orientation``
(Pose3D, orientation part, when the IMU provides one); an Odometry topic gives ``#pose`` and
``#twist``; pose/twist/accel topics give one stream with the same suffix; NavSatFix topics give
a :class:`GnssBatch` named after the topic. Ranges to beacons (radio/UWB data sets, see
:mod:`vind.interop.ranges`) are a :class:`RangeBatch` named after their source; those readers
also give the odometry as ``<name>#twist`` and the ground truth as ``<name>#truth``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vind.errors import InteropError
from vind.msg import MessageBatch

__all__ = ["GnssBatch", "RangeBatch", "Recording"]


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
class RangeBatch:
    """Ranges from the robot's radio to beacons at known positions, one beacon per range.

    Build it with :meth:`build` (validated, sorted by stamp).

    Attributes:
        stamps_ns: (N,) int64, non-decreasing.
        range_m: (N,) measured ranges [m], as the radio reports them (biases included).
        variance_m2: (N,) their variances [m²]; NaN = not given (the sensor's configured noise
            applies).
        beacon_id: (N,) int64 id of the beacon each range is to.
        beacons: beacon id -> position in the world frame [m]: ``(x, y)`` for data sets that
            survey the beacons in the plane only (their height is then the sensor's
            configuration's business), else ``(x, y, z)``.
        frame_id: the radio's frame.
    """

    stamps_ns: NDArray[np.int64]
    range_m: NDArray[np.float64]
    variance_m2: NDArray[np.float64]
    beacon_id: NDArray[np.int64]
    beacons: Mapping[int, tuple[float, ...]] = field(default_factory=dict)
    frame_id: str = ""

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    @staticmethod
    def build(
        stamps_ns: NDArray[np.integer],
        range_m: NDArray[np.floating],
        variance_m2: NDArray[np.floating] | float,
        beacon_id: NDArray[np.integer],
        beacons: Mapping[int, tuple[float, ...] | list[float] | NDArray[np.float64]],
        *,
        frame_id: str = "",
        source: str = "ranges",
    ) -> RangeBatch:
        """A validated batch, sorted by stamp (stable); ``variance_m2`` may be one number.

        Raises:
            InteropError: naming ``source``, the field and the first bad row.
        """
        t = np.asarray(stamps_ns)
        if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
            raise InteropError(
                f"{source}: stamps_ns: expected a 1-D array of integer nanoseconds, got shape "
                f"{t.shape} of {t.dtype}"
            )
        n = t.shape[0]
        r = np.asarray(range_m, dtype=np.float64).reshape(-1)
        v = np.broadcast_to(np.asarray(variance_m2, dtype=np.float64), (n,)).copy()
        ids = np.asarray(beacon_id)
        integral = np.issubdtype(ids.dtype, np.integer) or (
            np.all(np.isfinite(ids)) and np.all(ids == np.round(ids))
        )
        if ids.size and not integral:
            raise InteropError(f"{source}: beacon_id: expected integer ids, got {ids[:5]}")
        ids = ids.astype(np.int64).reshape(-1)
        for what, a in (("range_m", r), ("beacon_id", ids)):
            if a.shape != (n,):
                raise InteropError(f"{source}: {what}: expected {n} values, got {a.shape[0]}")
        if n and t.min() < 0:
            i = int(np.argmin(t))
            raise InteropError(f"{source}: stamps_ns[{i}]: expected a time ≥ 0 ns, got {t[i]}")
        bad = np.flatnonzero(~np.isfinite(r) | (r < 0))
        if bad.size:
            i = int(bad[0])
            raise InteropError(f"{source}: range_m[{i}]: expected a finite range ≥ 0 m, got {r[i]}")
        bad = np.flatnonzero(~(v >= 0) & ~np.isnan(v))
        if bad.size:
            i = int(bad[0])
            raise InteropError(
                f"{source}: variance_m2[{i}]: expected a variance ≥ 0 m² (or NaN = not given), "
                f"got {v[i]}"
            )
        where: dict[int, tuple[float, ...]] = {}
        for key, pos in beacons.items():
            p = tuple(float(c) for c in np.asarray(pos, dtype=np.float64).reshape(-1))
            if len(p) not in (2, 3) or not all(np.isfinite(p)):
                raise InteropError(
                    f"{source}: beacon {key}: expected a finite position (x, y) or (x, y, z) "
                    f"[m], got {p}"
                )
            where[int(key)] = p
        order = np.argsort(t, kind="stable")
        return RangeBatch(
            t[order].astype(np.int64), r[order], v[order], ids[order], where, frame_id
        )

    def slice(self, start: int, stop: int) -> RangeBatch:
        return RangeBatch(
            self.stamps_ns[start:stop],
            self.range_m[start:stop],
            self.variance_m2[start:stop],
            self.beacon_id[start:stop],
            self.beacons,
            self.frame_id,
        )


@dataclass(frozen=True, eq=False)
class Recording:
    """Named streams of one recording.

    Attributes:
        source: where it was read from.
        streams: message batches by stream name.
        gnss: raw GNSS fixes by stream name.
        ranges: ranges to beacons by stream name.
        receive_stamps_ns: for bag streams, the time the recorder received each message (the
            header stamp is in the batch), for delay diagnostics.
        incomplete: why the file ended before its end ("" if it did not): a killed recorder's
            file, read up to its last complete chunk.
    """

    source: str
    streams: dict[str, MessageBatch] = field(default_factory=dict)
    gnss: dict[str, GnssBatch] = field(default_factory=dict)
    receive_stamps_ns: dict[str, NDArray[np.int64]] = field(default_factory=dict)
    ranges: dict[str, RangeBatch] = field(default_factory=dict)
    incomplete: str = ""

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
        firsts += [int(r.stamps_ns[0]) for r in self.ranges.values() if len(r)]
        return min(firsts) if firsts else 0

    @property
    def end_ns(self) -> int:
        lasts = [int(b.stamps_ns[-1]) for b in self.streams.values() if len(b)]
        lasts += [int(g.stamps_ns[-1]) for g in self.gnss.values() if len(g)]
        lasts += [int(r.stamps_ns[-1]) for r in self.ranges.values() if len(r)]
        return max(lasts) if lasts else 0

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9

    def summary(self) -> list[tuple[str, str, int, float]]:
        """(stream, type, count, mean rate [Hz]) per stream."""
        rows: list[tuple[str, str, int, float]] = []
        for name, b in sorted(self.streams.items()):
            rows.append((name, b.kind.value, len(b), _rate(b.stamps_ns)))
        for name, g in sorted(self.gnss.items()):
            rows.append((name, "NavSatFix", len(g), _rate(g.stamps_ns)))
        for name, r in sorted(self.ranges.items()):
            rows.append((name, "Range", len(r), _rate(r.stamps_ns)))
        return rows


def _rate(stamps: NDArray[np.int64]) -> float:
    if len(stamps) < 2 or stamps[-1] == stamps[0]:
        return 0.0
    return float((len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-9))
