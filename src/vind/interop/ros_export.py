"""Writing ROS 1 bags, ROS 2 bags and Vind recordings from a :class:`Recording`: ``vind convert``.

The conversions are the inverse of the bag reader's (:data:`vind.interop.rosbag.ROS_CONVERSIONS`),
so that ROS → Vind → ROS → Vind keeps every stream to the bit:

==========================================  =====================================================
Vind streams of one source ``S``            ROS message on topic ``S``
==========================================  =====================================================
``S#gyro``, ``S#accel``, ``S#orientation``  ``sensor_msgs/Imu``: angular velocity from the
                                            Twist3D's angular part, linear acceleration from the
                                            Accel3D's linear part, orientation (x, y, z, w) from
                                            the Pose3D's quaternion; a part that is absent or
                                            masked out gets covariance[0] = −1 ("not given")
``S#pose`` and ``S#twist``                  ``nav_msgs/Odometry`` (frame = the pose's frame,
                                            child frame = the twist's)
``S#pose`` / ``S#twist`` / ``S#accel``      ``geometry_msgs/PoseWithCovarianceStamped`` /
                                            ``TwistWithCovarianceStamped`` /
                                            ``AccelWithCovarianceStamped``
GNSS fixes ``S``                            ``sensor_msgs/NavSatFix``
a filter's estimates on topic ``E``         ``nav_msgs/Odometry`` on ``E`` and a transform
                                            frame → child frame on ``/tf``
==========================================  =====================================================

A covariance Vind holds as all zeros stays all zeros (ROS's "unknown covariance"); a message
masked out entirely gets −1 as its covariance's first element. A pose whose orientation is
masked out gets the quaternion (0, 0, 0, 0), as ROS drivers that give position only write it.
Masks finer than a whole part (a wheel odometry's vx only) have no ROS form: the values and
covariance are written as they are, and the mask is lost. 2-D messages become their 3-D ROS
forms (z = 0, yaw as a quaternion about z). Range messages have no ROS form and are left out.
Values that are NaN (masked components) are written as 0.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from vind.errors import InteropError
from vind.interop.outputs import refuse_existing
from vind.interop.recording import GnssBatch, Recording
from vind.msg import EstimateData, MessageBatch, MessageKind

__all__ = [
    "FORMATS",
    "ConvertReport",
    "OdometryFields",
    "RosFormat",
    "convert",
    "format_of",
    "odometry_from_estimate",
    "ros_messages",
    "write_recording",
]

RosFormat = Literal["vind", "ros1", "ros2", "ros2-mcap"]
#: ``--to`` values: what each writes.
FORMATS: dict[str, str] = {
    "vind": "a Vind recording (.mcap, protobuf)",
    "ros1": "a ROS 1 bag (.bag, format 2.0)",
    "ros2": "a ROS 2 bag folder, sqlite3 storage",
    "ros2-mcap": "a ROS 2 bag folder, mcap storage",
}

_IMU_PARTS = frozenset({"gyro", "accel", "orientation"})


def format_of(path: Path, to: str | None = None) -> RosFormat:
    """The output format: ``to`` if given, else from the name (``.mcap`` → Vind recording,
    ``.bag`` → ROS 1, anything else → a ROS 2 bag folder with sqlite3 storage)."""
    if to is not None:
        if to not in FORMATS:
            raise InteropError(f"--to: expected one of {', '.join(FORMATS)}, got {to!r}")
        return to  # type: ignore[return-value]
    if path.suffix == ".mcap":
        return "vind"
    if path.suffix == ".bag":
        return "ros1"
    return "ros2"


# --- estimates as odometry --------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class OdometryFields:
    """The fields of a ``nav_msgs/Odometry`` (and its transform), as plain numbers.

    Attributes:
        stamp_ns: header stamp.
        frame_id, child_frame_id: world and body frames.
        position: (x, y, z) [m]; orientation_xyzw: ROS's quaternion order.
        pose_covariance: 36 values, row-major (x, y, z, rotation about x, y, z); first −1 if
            not given.
        twist: (vx, vy, vz, wx, wy, wz) in the child frame; twist_covariance: 36 values.
    """

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    position: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    pose_covariance: tuple[float, ...]
    twist: tuple[float, ...]
    twist_covariance: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        return {
            "stamp_ns": self.stamp_ns,
            "frame_id": self.frame_id,
            "child_frame_id": self.child_frame_id,
            "position": list(self.position),
            "orientation_xyzw": list(self.orientation_xyzw),
            "pose_covariance": list(self.pose_covariance),
            "twist": list(self.twist),
            "twist_covariance": list(self.twist_covariance),
        }


_NOT_GIVEN = (-1.0,) + (0.0,) * 35


def _finite(v: Sequence[float] | NDArray[np.float64]) -> tuple[float, ...]:
    return tuple(float(x) if math.isfinite(x) else 0.0 for x in np.asarray(v).reshape(-1))


def odometry_from_estimate(est: EstimateData) -> OdometryFields | None:
    """The odometry of an estimate's pose and twist views; None if it has no pose view."""
    pose = est.pose
    if pose is None:
        return None
    v = pose.values
    twist = est.twist
    return OdometryFields(
        est.stamp_ns,
        est.frame_id or pose.frame_id,
        est.child_frame_id,
        (float(v[0]), float(v[1]), float(v[2])),
        (float(v[4]), float(v[5]), float(v[6]), float(v[3])),
        _finite(pose.covariance),
        _finite(twist.values) if twist is not None else (0.0,) * 6,
        _finite(twist.covariance) if twist is not None else _NOT_GIVEN,
    )


# --- Vind streams as ROS messages ---------------------------------------------------------------


def _align(parts: Mapping[str, MessageBatch]) -> tuple[NDArray[np.int64], dict[str, list[int]]]:
    """Stamps of the messages the parts make together, and per part the row of each (−1: that
    part has none at the stamp). Rows of equal stamps pair up in order."""
    batches = list(parts.values())
    first = batches[0].stamps_ns
    if all(np.array_equal(b.stamps_ns, first) for b in batches[1:]):
        rows = list(range(len(first)))
        return first, {p: rows for p in parts}
    keys: dict[tuple[int, int], dict[str, int]] = defaultdict(dict)
    for part, b in parts.items():
        count: dict[int, int] = defaultdict(int)
        for i, t in enumerate(b.stamps_ns.tolist()):
            keys[(t, count[t])][part] = i
            count[t] += 1
    ordered = sorted(keys)
    stamps = np.array([t for t, _ in ordered], dtype=np.int64)
    return stamps, {p: [keys[k].get(p, -1) for k in ordered] for p in parts}


def _as_3d(b: MessageBatch) -> MessageBatch:
    """A 2-D batch as its 3-D kind (z = 0, yaw about z); 3-D batches as they are."""
    if b.kind not in (MessageKind.POSE2D, MessageKind.TWIST2D, MessageKind.ACCEL2D):
        return b
    n = len(b)
    cov = np.zeros((n, 6, 6))
    idx = [0, 1, 5]  # x, y, rotation about z
    cov[:, np.ix_(idx, idx)[0], np.ix_(idx, idx)[1]] = b.covariance
    m2 = b.mask
    mask = (m2 & 1) | ((m2 >> 1 & 1) << 1) | ((m2 >> 2 & 1) << 5)
    if b.kind is MessageKind.POSE2D:
        yaw = b.values[:, 2]
        values = np.column_stack(
            [
                b.values[:, 0],
                b.values[:, 1],
                np.zeros(n),
                np.cos(yaw / 2),
                0 * yaw,
                0 * yaw,
                np.sin(yaw / 2),
            ]
        )
        # a 2-D pose fixes z, roll and pitch at 0: they are known, not masked out
        mask = np.where(mask != 0, mask | 0b011100, 0)
        kind = MessageKind.POSE3D
    else:
        values = np.column_stack(
            [b.values[:, 0], b.values[:, 1], np.zeros(n), np.zeros(n), np.zeros(n), b.values[:, 2]]
        )
        kind = MessageKind.TWIST3D if b.kind is MessageKind.TWIST2D else MessageKind.ACCEL3D
    return MessageBatch(kind, b.stamps_ns, values, cov, mask, b.frame_id, b.source_id, b.seq)


class _Types:
    """Message constructors of one rosbags type store (ROS 1 Noetic or ROS 2 Humble)."""

    def __init__(self, ros1: bool) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.ros1 = ros1
        self.store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        self.t = self.store.types

    def header(self, stamp_ns: int, frame: str, seq: int) -> Any:
        stamp = self.t["builtin_interfaces/msg/Time"](
            sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)
        )
        if self.ros1:
            return self.t["std_msgs/msg/Header"](seq=seq % (1 << 32), stamp=stamp, frame_id=frame)
        return self.t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def vec(self, v: Sequence[float]) -> Any:
        return self.t["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=v[2])

    def quat(self, xyzw: Sequence[float]) -> Any:
        return self.t["geometry_msgs/msg/Quaternion"](x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3])

    def pose(
        self, p: Sequence[float], xyzw: Sequence[float], cov: Sequence[float] | NDArray[np.float64]
    ) -> Any:
        t = self.t
        return t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                orientation=self.quat(xyzw),
            ),
            covariance=np.asarray(cov, dtype=np.float64),
        )

    def vec6(
        self, name: str, v: Sequence[float], cov: Sequence[float] | NDArray[np.float64]
    ) -> Any:
        inner = self.t[f"geometry_msgs/msg/{name}"](
            linear=self.vec(v[0:3]), angular=self.vec(v[3:6])
        )
        fields: dict[str, Any] = {name.lower(): inner}
        fields["covariance"] = np.asarray(cov, dtype=np.float64)
        return self.t[f"geometry_msgs/msg/{name}WithCovariance"](**fields)

    def odometry(self, o: OdometryFields, seq: int) -> Any:
        return self.t["nav_msgs/msg/Odometry"](
            header=self.header(o.stamp_ns, o.frame_id, seq),
            child_frame_id=o.child_frame_id,
            pose=self.pose(o.position, o.orientation_xyzw, o.pose_covariance),
            twist=self.vec6("Twist", o.twist, o.twist_covariance),
        )

    def tf(self, o: OdometryFields, seq: int) -> Any:
        t = self.t
        transform = t["geometry_msgs/msg/TransformStamped"](
            header=self.header(o.stamp_ns, o.frame_id, seq),
            child_frame_id=o.child_frame_id,
            transform=t["geometry_msgs/msg/Transform"](
                translation=self.vec(o.position), rotation=self.quat(o.orientation_xyzw)
            ),
        )
        return t["tf2_msgs/msg/TFMessage"](transforms=[transform])


def _part(
    b: MessageBatch, i: int, lo: int, values_at: slice
) -> tuple[list[float], NDArray[np.float64]]:
    """(3 values, 9 covariance) of one 3-component part of row ``i`` (−1 first if masked)."""
    if i < 0 or not (int(b.mask[i]) >> lo) & 0b111:
        return [0.0, 0.0, 0.0], np.array([-1.0] + [0.0] * 8)
    v = [float(x) if math.isfinite(x) else 0.0 for x in b.values[i, values_at]]
    return v, np.ascontiguousarray(b.covariance[i, lo : lo + 3, lo : lo + 3]).reshape(-1)


def _pose_row(b: MessageBatch, i: int) -> tuple[list[float], list[float], NDArray[np.float64]]:
    """(position, orientation x y z w, covariance 36) of a Pose3D row, ROS's conventions."""
    v = b.values[i]
    mask = int(b.mask[i])
    p = [float(x) if math.isfinite(x) else 0.0 for x in v[0:3]]
    q_ok = mask & 0b111000 and all(math.isfinite(x) for x in v[3:7])
    q = [float(v[4]), float(v[5]), float(v[6]), float(v[3])] if q_ok else [0.0, 0.0, 0.0, 0.0]
    cov = np.ascontiguousarray(b.covariance[i]).reshape(-1).copy()
    if mask == 0:
        cov[0] = -1.0
    return p, q, cov


def _vec6_row(b: MessageBatch, i: int) -> tuple[list[float], NDArray[np.float64]]:
    v = [float(x) if math.isfinite(x) else 0.0 for x in b.values[i]]
    cov = np.ascontiguousarray(b.covariance[i]).reshape(-1).copy()
    if int(b.mask[i]) == 0:
        cov[0] = -1.0
    return v, cov


@dataclass
class ConvertReport:
    """What a conversion wrote.

    Attributes:
        output: the file or folder written; format: its format (a key of :data:`FORMATS`).
        topics: topic -> (type, messages written).
        left_out: stream -> why it was not written.
    """

    output: str
    format: str
    topics: dict[str, tuple[str, int]] = field(default_factory=dict)
    left_out: dict[str, str] = field(default_factory=dict)

    @property
    def messages(self) -> int:
        return sum(n for _, n in self.topics.values())


def ros_messages(
    rec: Recording,
    *,
    ros1: bool,
    estimates: Mapping[str, Sequence[EstimateData]] | None = None,
    report: ConvertReport | None = None,
) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, ROS type, log time [ns], message object) of every message a recording makes,
    per topic in stamp order (see the module's table).

    Args:
        rec: the recording.
        ros1: build ROS 1 (Noetic) messages, else ROS 2 (Humble).
        estimates: a filter's estimates by topic, written as Odometry plus ``/tf``.
        report: gets the streams left out and why.
    """
    T = _Types(ros1)
    groups: dict[str, dict[str, MessageBatch]] = defaultdict(dict)
    for name, batch in rec.streams.items():
        src, _, part = name.partition("#")
        if batch.kind is MessageKind.RANGE:
            if report is not None:
                report.left_out[name] = "Range has no ROS message type"
            continue
        groups[src][part or batch.kind.value.lower()[:-2]] = _as_3d(batch)
    for src, parts in sorted(groups.items()):
        # bag readers keep receive times per topic, a Vind recording's reader per stream
        recv = rec.receive_stamps_ns.get(src)
        if recv is None:
            recv = next(
                (
                    rec.receive_stamps_ns[f"{src}#{p}"]
                    for p in sorted(parts)
                    if f"{src}#{p}" in rec.receive_stamps_ns
                ),
                None,
            )
        # gyro or orientation make an IMU; an accel stream alone is an
        # AccelWithCovarianceStamped (an IMU whose gyro is never given is rare)
        if set(parts) & {"gyro", "orientation"}:
            imu = {p: b for p, b in parts.items() if p in _IMU_PARTS}
            yield from _imu_messages(T, src, imu, recv)
            rest = {p: b for p, b in parts.items() if p not in _IMU_PARTS}
            for p in rest:
                if report is not None:
                    report.left_out[f"{src}#{p}"] = f"beside an IMU's streams on {src}"
            continue
        if set(parts) == {"pose", "twist"} and parts["pose"].kind is MessageKind.POSE3D:
            yield from _odometry_messages(T, src, parts["pose"], parts["twist"], recv)
            continue
        for part, b in sorted(parts.items()):
            topic = src if len(parts) == 1 else f"{src}/{part}"
            yield from _single_messages(T, topic, b, recv if len(parts) == 1 else None)
    for topic, g in sorted(rec.gnss.items()):
        yield from _gnss_messages(T, topic, g, rec.receive_stamps_ns.get(topic))
    for topic, ests in sorted((estimates or {}).items()):
        ros_topic = topic if topic.startswith("/") else f"/{topic}"
        n = 0
        for est in ests:
            o = odometry_from_estimate(est)
            if o is None:
                continue
            yield ros_topic, "nav_msgs/msg/Odometry", o.stamp_ns, T.odometry(o, n)
            yield "/tf", "tf2_msgs/msg/TFMessage", o.stamp_ns, T.tf(o, n)
            n += 1
        if n < len(ests) and report is not None:
            report.left_out[topic] = f"{len(ests) - n} estimates without a pose view"


def _log_times(recv: NDArray[np.int64] | None, stamps: NDArray[np.int64]) -> list[int]:
    if recv is not None and len(recv) == len(stamps):
        return [int(x) for x in recv]
    return [int(x) for x in stamps]


def _imu_messages(
    T: _Types, topic: str, parts: dict[str, MessageBatch], recv: NDArray[np.int64] | None
) -> Iterator[tuple[str, str, int, Any]]:
    stamps, rows = _align(parts)
    logs = _log_times(recv, stamps)
    frame = next(iter(parts.values())).frame_id
    gyro, accel, ori = parts.get("gyro"), parts.get("accel"), parts.get("orientation")
    for k, t in enumerate(stamps.tolist()):
        w, wcov = _part(gyro, rows["gyro"][k], 3, slice(3, 6)) if gyro else _part_none()
        a, acov = _part(accel, rows["accel"][k], 0, slice(0, 3)) if accel else _part_none()
        q, qcov = [0.0, 0.0, 0.0, 0.0], np.array([-1.0] + [0.0] * 8)
        i = rows["orientation"][k] if ori is not None else -1
        if ori is not None and i >= 0 and int(ori.mask[i]) & 0b111000:
            v = ori.values[i]
            if all(math.isfinite(x) for x in v[3:7]):
                q = [float(v[4]), float(v[5]), float(v[6]), float(v[3])]
                qcov = np.ascontiguousarray(ori.covariance[i, 3:6, 3:6]).reshape(-1)
        msg = T.t["sensor_msgs/msg/Imu"](
            header=T.header(t, frame, k),
            orientation=T.quat(q),
            orientation_covariance=qcov,
            angular_velocity=T.vec(w),
            angular_velocity_covariance=wcov,
            linear_acceleration=T.vec(a),
            linear_acceleration_covariance=acov,
        )
        yield topic, "sensor_msgs/msg/Imu", logs[k], msg


def _part_none() -> tuple[list[float], NDArray[np.float64]]:
    return [0.0, 0.0, 0.0], np.array([-1.0] + [0.0] * 8)


def _odometry_messages(
    T: _Types,
    topic: str,
    pose: MessageBatch,
    twist: MessageBatch,
    recv: NDArray[np.int64] | None,
) -> Iterator[tuple[str, str, int, Any]]:
    stamps, rows = _align({"pose": pose, "twist": twist})
    logs = _log_times(recv, stamps)
    for k, t in enumerate(stamps.tolist()):
        i, j = rows["pose"][k], rows["twist"][k]
        p, q, pcov = _pose_row(pose, i) if i >= 0 else ([0.0] * 3, [0.0] * 4, _NOT_GIVEN)
        v, tcov = _vec6_row(twist, j) if j >= 0 else ([0.0] * 6, _NOT_GIVEN)
        o = OdometryFields(
            t,
            pose.frame_id,
            twist.frame_id,
            (p[0], p[1], p[2]),
            (q[0], q[1], q[2], q[3]),
            tuple(float(x) for x in pcov),
            tuple(v),
            tuple(float(x) for x in tcov),
        )
        yield topic, "nav_msgs/msg/Odometry", logs[k], T.odometry(o, k)


_SINGLE = {
    MessageKind.POSE3D: "geometry_msgs/msg/PoseWithCovarianceStamped",
    MessageKind.TWIST3D: "geometry_msgs/msg/TwistWithCovarianceStamped",
    MessageKind.ACCEL3D: "geometry_msgs/msg/AccelWithCovarianceStamped",
}


def _single_messages(
    T: _Types, topic: str, b: MessageBatch, recv: NDArray[np.int64] | None
) -> Iterator[tuple[str, str, int, Any]]:
    msgtype = _SINGLE[b.kind]
    logs = _log_times(recv, b.stamps_ns)
    cls = T.t[msgtype]
    for i, t in enumerate(b.stamps_ns.tolist()):
        header = T.header(t, b.frame_id, i)
        if b.kind is MessageKind.POSE3D:
            p, q, cov = _pose_row(b, i)
            msg = cls(header=header, pose=T.pose(p, q, cov))
        else:
            v, cov = _vec6_row(b, i)
            name = "Twist" if b.kind is MessageKind.TWIST3D else "Accel"
            msg = cls(header=header, **{name.lower(): T.vec6(name, v, cov)})
        yield topic, msgtype, logs[i], msg


def _gnss_messages(
    T: _Types, topic: str, g: GnssBatch, recv: NDArray[np.int64] | None
) -> Iterator[tuple[str, str, int, Any]]:
    logs = _log_times(recv, g.stamps_ns)
    status_cls = T.t["sensor_msgs/msg/NavSatStatus"]
    for i, t in enumerate(g.stamps_ns.tolist()):
        cov = np.ascontiguousarray(g.covariance_enu[i]).reshape(-1)
        lat, lon, alt = (float(x) for x in g.lat_lon_alt[i])
        msg = T.t["sensor_msgs/msg/NavSatFix"](
            header=T.header(t, g.frame_id, i),
            # the service is not kept by the reader; GPS (1) is the common one
            status=status_cls(status=int(g.status[i]), service=1),
            latitude=lat,
            longitude=lon,
            altitude=alt,
            position_covariance=cov,
            # COVARIANCE_TYPE_KNOWN (3), or UNKNOWN (0) for all zeros
            position_covariance_type=3 if np.any(cov != 0) else 0,
        )
        yield topic, "sensor_msgs/msg/NavSatFix", logs[i], msg


# --- writers ------------------------------------------------------------------------------------


def _sorted_messages(
    rec: Recording,
    ros1: bool,
    estimates: Mapping[str, Sequence[EstimateData]] | None,
    report: ConvertReport,
) -> list[tuple[str, str, int, Any]]:
    out = list(ros_messages(rec, ros1=ros1, estimates=estimates, report=report))
    out.sort(key=lambda m: m[2])  # stable: each topic keeps its order at equal log times
    return out


def _write_ros1(
    rec: Recording,
    path: Path,
    estimates: Mapping[str, Sequence[EstimateData]] | None,
    report: ConvertReport,
) -> None:
    from rosbags.rosbag1 import Writer

    msgs = _sorted_messages(rec, True, estimates, report)
    store = _Types(True).store
    writer = Writer(path)
    writer.set_compression(Writer.CompressionFormat.LZ4)
    with writer:
        conns: dict[str, Any] = {}
        for topic, msgtype, log_ns, msg in msgs:
            conn = conns.get(topic)
            if conn is None:
                conn = conns[topic] = writer.add_connection(
                    topic, msgtype, typestore=store, callerid="/vind_convert"
                )
            writer.write(conn, log_ns, store.serialize_ros1(msg, msgtype))
            _count(report, topic, msgtype)


def _write_ros2(
    rec: Recording,
    path: Path,
    storage: Literal["sqlite3", "mcap"],
    estimates: Mapping[str, Sequence[EstimateData]] | None,
    report: ConvertReport,
) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    msgs = _sorted_messages(rec, False, estimates, report)
    store = _Types(False).store
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns: dict[str, Any] = {}
        for topic, msgtype, log_ns, msg in msgs:
            conn = conns.get(topic)
            if conn is None:
                conn = conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conn, log_ns, store.serialize_cdr(msg, msgtype))
            _count(report, topic, msgtype)


def _count(report: ConvertReport, topic: str, msgtype: str) -> None:
    _, n = report.topics.get(topic, (msgtype, 0))
    report.topics[topic] = (msgtype, n + 1)


def _mcap_topic(name: str, parts_of_source: int) -> str:
    """The Vind topic a stream ``S#part`` is recorded on: ``S/part``, or ``S`` for a source's
    only stream of a pose, twist or accel (``S#pose`` alone)."""
    src, _, part = name.partition("#")
    if part in _IMU_PARTS or parts_of_source > 1 or not part:
        return f"{src}/{part}" if part else src
    return src


def _write_vind(rec: Recording, path: Path, report: ConvertReport) -> None:
    from vind.interop.mcap_file import RecordingWriter
    from vind.msg import encode, proto_class, schema_of, sensor_message

    per_source: dict[str, int] = defaultdict(int)
    for name in rec.streams:
        per_source[name.partition("#")[0]] += 1
    rows: list[tuple[int, int, bytes, int, int]] = []  # (log time, channel, payload, seq, stamp)
    with RecordingWriter(path) as w:
        for name, b in sorted(rec.streams.items()):
            topic = _mcap_topic(name, per_source[name.partition("#")[0]])
            schema = schema_of(proto_class(b.kind))
            cid = w.channel(topic, b.kind.full_name, schema, "vind convert", 0, stream=name)
            recv = rec.receive_stamps_ns.get(
                name, rec.receive_stamps_ns.get(name.partition("#")[0])
            )
            logs = _log_times(recv, b.stamps_ns)
            for i in range(len(b)):
                m = b.message(i)
                rows.append((logs[i], cid, encode(m), m.seq, m.stamp_ns))
            report.topics[topic] = (b.kind.full_name, len(b))
        if rec.gnss:
            T = _Types(False)
            msgdef, _ = T.store.generate_msgdef("sensor_msgs/msg/NavSatFix", ros_version=2)
            for topic, g in sorted(rec.gnss.items()):
                cid = w.foreign_channel(
                    topic,
                    "sensor_msgs/msg/NavSatFix",
                    "ros2msg",
                    msgdef.encode(),
                    "cdr",
                    {"publisher": "vind convert", "stream": topic},
                )
                for i, (_, _, log, msg) in enumerate(
                    _gnss_messages(T, topic, g, rec.receive_stamps_ns.get(topic))
                ):
                    payload = bytes(T.store.serialize_cdr(msg, "sensor_msgs/msg/NavSatFix"))
                    rows.append((log, cid, payload, i, int(g.stamps_ns[i])))
                report.topics[topic] = ("sensor_msgs/msg/NavSatFix", len(g))
        schema = schema_of(proto_class(MessageKind.RANGE))
        for topic, rb in sorted(rec.ranges.items()):
            # as Range messages on the recording's range topic, each with its beacon's surveyed
            # position where the recording has one (reading them back gives the same ranges)
            cid = w.channel(
                topic, MessageKind.RANGE.full_name, schema, "vind convert", 0, beacons=rb.beacons
            )
            logs = _log_times(rec.receive_stamps_ns.get(topic), rb.stamps_ns)
            for i in range(len(rb)):
                # a message carries a 3D position only: a beacon surveyed in the plane is in the
                # channel's metadata alone (its height stays the configuration's business)
                pos = tuple(rb.beacons.get(int(rb.beacon_id[i]), ()))
                where = pos if len(pos) == 3 else (math.nan,) * 3
                m = sensor_message(
                    MessageKind.RANGE,
                    int(rb.stamps_ns[i]),
                    [float(rb.range_m[i]), float(rb.beacon_id[i]), *where],
                    [[float(rb.variance_m2[i])]],
                    frame_id=rb.frame_id,
                    seq=i,
                )
                rows.append((logs[i], cid, encode(m), i, m.stamp_ns))
            report.topics[topic] = (MessageKind.RANGE.full_name, len(rb))
        rows.sort(key=lambda r: r[0])
        for log, cid, payload, seq, stamp in rows:
            w.write(cid, payload, seq=seq, receive_ns=log, stamp_ns=stamp)


def write_recording(
    rec: Recording,
    path: str | Path,
    fmt: RosFormat,
    *,
    estimates: Mapping[str, Sequence[EstimateData]] | None = None,
) -> ConvertReport:
    """Write ``rec`` (and a filter's ``estimates`` by topic, for ROS outputs) in ``fmt``.

    Raises:
        InteropError: the output exists, or cannot be written.
    """
    out = Path(path)
    refuse_existing(out)
    report = ConvertReport(str(out), fmt)
    try:
        if fmt == "vind":
            _write_vind(rec, out, report)
        elif fmt == "ros1":
            _write_ros1(rec, out, estimates, report)
        else:
            _write_ros2(rec, out, "mcap" if fmt == "ros2-mcap" else "sqlite3", estimates, report)
    except InteropError:
        raise
    except OSError as err:
        raise InteropError(f"{out}: cannot write: {err.strerror or err}") from err
    except Exception as err:  # rosbags' WriterError and serialiser errors
        raise InteropError(f"{out}: cannot write {FORMATS[fmt]}: {err}") from err
    if rec.ranges and fmt != "vind":
        for name, batch in rec.ranges.items():
            report.left_out[name] = f"{len(batch)} ranges: Range has no ROS message type"
    return report


def _read_estimates(path: Path) -> dict[str, list[EstimateData]]:
    """The estimates of a Vind recording, by topic (empty for other inputs)."""
    from vind.errors import MessageError
    from vind.interop.mcap_file import RecordingFile, is_vind_mcap
    from vind.msg import decode_estimate

    if not is_vind_mcap(path):
        return {}
    out: dict[str, list[EstimateData]] = defaultdict(list)
    for m in RecordingFile(path).messages():
        if m.type_name == "vind.v1.Estimate":
            try:
                out[m.topic].append(decode_estimate(m.payload))
            except MessageError as err:
                raise InteropError(f"{path}: topic {m.topic!r}: {err}") from err
    for ests in out.values():
        ests.sort(key=lambda e: e.stamp_ns)
    return dict(out)


def convert(source: str | Path, output: str | Path, *, to: str | None = None) -> ConvertReport:
    """``vind convert``: read any recording Vind reads, write it as ``to`` (or the format
    :func:`format_of` gives for the output's name); a Vind recording's estimates become
    Odometry and ``/tf`` in a ROS output.

    Raises:
        InteropError: unreadable input, an existing output, or an unknown format.
    """
    from vind.interop import open_recording  # the registry, through the package

    src, out = Path(source), Path(output)
    fmt = format_of(out, to)
    refuse_existing(out)
    rec = open_recording(src)
    estimates = _read_estimates(src) if fmt != "vind" else {}
    return write_recording(rec, out, fmt, estimates=estimates)
