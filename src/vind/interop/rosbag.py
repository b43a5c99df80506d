"""ROS 1 and ROS 2 bags, read with the ``rosbags`` library (no ROS install needed).

Supported message types: those of :data:`ROS_CONVERSIONS`, one table giving, per ROS type, the
streams that come out, the fields read and the covariance handling (``sensor_msgs/Imu``,
``nav_msgs/Odometry``, ``geometry_msgs/{Pose,Twist,Accel}WithCovarianceStamped``,
``geometry_msgs/PoseStamped``, ``sensor_msgs/NavSatFix``). ROS 1 messages of these types are
decoded in bulk with numpy (their serialisation is a fixed layout once the frame ids are known);
ROS 2 messages go through rosbags' deserialiser and are flattened into the same layout.

Conversions (ROS order and conventions are kept: covariance order, frames, stamps from the
header): quaternions become (w, x, y, z); a covariance whose first element is −1 ("not
provided" in ROS) masks out its part; other covariances are copied as they are (zeros
included: the sensor's configured noise then applies).
"""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from vind.errors import InteropError
from vind.interop.mcap_header import mcap_profile
from vind.interop.reader_spec import ReaderSpec
from vind.interop.recording import GnssBatch, Recording
from vind.msg import MessageBatch, MessageKind

__all__ = [
    "READERS",
    "ROS_CONVERSIONS",
    "SUPPORTED_TYPES",
    "RosConversion",
    "accepts",
    "convert_ros2_payloads",
    "read_bag",
    "recording_from_rows",
    "ros_type_name",
]

_ANGULAR = 0b111000
_LINEAR = 0b000111


def accepts(path: Path) -> bool:
    """A ROS 1 ``.bag`` file or a ROS 2 bag folder."""
    return _is_ros1_bag(path) or _is_ros2_bag(path)


def _is_ros1_bag(path: Path) -> bool:
    if not path.is_file():
        return False
    with path.open("rb") as f:
        return f.read(13) == b"#ROSBAG V2.0\n"


def _is_ros2_bag(path: Path) -> bool:
    return (path.is_dir() and (path / "metadata.yaml").exists()) or _is_ros2_mcap(path)


def _is_ros2_mcap(path: Path) -> bool:
    """A bare ROS 2 ``.mcap`` file (no bag folder): its Header record's profile is ``ros2``."""
    return mcap_profile(path) == b"ros2"


# --- column extraction from flat float64 bodies -------------------------------------------------


def _block6(block: NDArray[np.float64], where: str) -> NDArray[np.float64]:
    """(N, 6, 6) covariance with a (N, 3, 3) block on the linear or the angular diagonal."""
    out = np.zeros((block.shape[0], 6, 6))
    if where == "lin":
        out[:, :3, :3] = block
    else:
        out[:, 3:, 3:] = block
    return out


def _given(cov_first: NDArray[np.float64]) -> NDArray[np.bool_]:
    """ROS: covariance[0] == −1 means the quantity is not provided."""
    return np.asarray(cov_first != -1.0)


def _sym(c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Symmetrise recorded covariances (some drivers write them asymmetric by rounding)."""
    return np.asarray(0.5 * (c + c.transpose(0, 2, 1)))


def _imu_streams(
    topic: str, t: NDArray[np.int64], body: NDArray[np.float64], frame: str
) -> dict[str, MessageBatch]:
    # body: q(x y z w) 4, ocov 9, gyro 3, gcov 9, acc 3, acov 9  = 37 float64
    q_xyzw, ocov = body[:, 0:4], body[:, 4:13].reshape(-1, 3, 3)
    gyro, gcov = body[:, 13:16], body[:, 16:25].reshape(-1, 3, 3)
    acc, acov = body[:, 25:28], body[:, 28:37].reshape(-1, 3, 3)
    n = t.shape[0]
    zeros3 = np.zeros((n, 3))
    out: dict[str, MessageBatch] = {}
    g_ok = _given(gcov[:, 0, 0])
    if g_ok.any():
        cov = _block6(_sym(np.where(g_ok[:, None, None], gcov, 0.0)), "ang")
        out[f"{topic}#gyro"] = MessageBatch.build(
            MessageKind.TWIST3D,
            t,
            np.hstack([zeros3, gyro]),
            cov,
            np.where(g_ok, _ANGULAR, 0),
            frame_id=frame,
            source_id=topic,
        )
    a_ok = _given(acov[:, 0, 0])
    if a_ok.any():
        cov = _block6(_sym(np.where(a_ok[:, None, None], acov, 0.0)), "lin")
        out[f"{topic}#accel"] = MessageBatch.build(
            MessageKind.ACCEL3D,
            t,
            np.hstack([acc, zeros3]),
            cov,
            np.where(a_ok, _LINEAR, 0),
            frame_id=frame,
            source_id=topic,
        )
    norm = np.linalg.norm(q_xyzw, axis=1)
    o_ok = _given(ocov[:, 0, 0]) & (np.abs(norm - 1.0) < 1e-3)
    if o_ok.any():
        q_wxyz = np.where(o_ok[:, None], q_xyzw[:, [3, 0, 1, 2]], np.nan)
        cov = _block6(_sym(np.where(o_ok[:, None, None], ocov, 0.0)), "ang")
        out[f"{topic}#orientation"] = MessageBatch.build(
            MessageKind.POSE3D,
            t,
            np.hstack([np.full((n, 3), np.nan), q_wxyz]),
            cov,
            np.where(o_ok, _ANGULAR, 0),
            frame_id=frame,
            source_id=topic,
        )
    return out


def _pose_batch(
    t: NDArray[np.int64],
    pose: NDArray[np.float64],
    cov: NDArray[np.float64] | None,
    frame: str,
    src: str,
) -> MessageBatch:
    """Pose3D batch from (N, 7) position + quaternion (x, y, z, w); an orientation that is not a
    unit quaternion (drivers that only give position write zeros) is masked out."""
    q_wxyz = pose[:, [6, 3, 4, 5]]
    n = t.shape[0]
    c = np.zeros((n, 6, 6)) if cov is None else _sym(cov.reshape(-1, 6, 6))
    ok = np.ones(n, dtype=bool) if cov is None else _given(c[:, 0, 0])
    c = np.where(ok[:, None, None], c, 0.0)
    q_ok = np.abs(np.linalg.norm(q_wxyz, axis=1) - 1.0) < 1e-3
    q_wxyz = np.where(q_ok[:, None], q_wxyz, np.nan)
    mask = np.where(ok, np.where(q_ok, 0b111111, 0b000111), 0)
    return MessageBatch.build(
        MessageKind.POSE3D,
        t,
        np.hstack([pose[:, 0:3], q_wxyz]),
        c,
        mask,
        frame_id=frame,
        source_id=src,
    )


def _vec6_batch(
    kind: MessageKind,
    t: NDArray[np.int64],
    v: NDArray[np.float64],
    cov: NDArray[np.float64],
    frame: str,
    src: str,
) -> MessageBatch:
    c = _sym(cov.reshape(-1, 6, 6))
    ok = _given(c[:, 0, 0])
    c = np.where(ok[:, None, None], c, 0.0)
    return MessageBatch.build(
        kind, t, v, c, np.where(ok, 0b111111, 0), frame_id=frame, source_id=src
    )


def _gnss(
    t: NDArray[np.int64], status: NDArray[np.int64], body: NDArray[np.float64], frame: str
) -> GnssBatch:
    # body: lat lon alt (3), cov 9 (ENU, row-major)
    return GnssBatch(
        t.astype(np.int64),
        body[:, 0:3].copy(),
        _sym(body[:, 3:12].reshape(-1, 3, 3)),
        status.astype(np.int64),
        frame,
    )


# --- the conversion table -------------------------------------------------------------------------


class _Columns(NamedTuple):
    """One topic's messages, decoded into columns (by the ROS 1 bulk decoder or the generic
    path): stamps from the headers, the float64 bodies in the layout of the type's
    :attr:`RosConversion.body`, the first message's frame ids, the NavSatFix status."""

    topic: str
    t: NDArray[np.int64]
    body: NDArray[np.float64]
    frame: str
    child: str
    status: NDArray[np.int64]


def _from_imu(c: _Columns, rec: Recording) -> None:
    rec.streams.update(_imu_streams(c.topic, c.t, c.body, c.frame))


def _from_odometry(c: _Columns, rec: Recording) -> None:
    rec.streams[f"{c.topic}#pose"] = _pose_batch(
        c.t, c.body[:, 0:7], c.body[:, 7:43], c.frame, c.topic
    )
    rec.streams[f"{c.topic}#twist"] = _vec6_batch(
        MessageKind.TWIST3D, c.t, c.body[:, 43:49], c.body[:, 49:85], c.child or c.frame, c.topic
    )


def _from_pose_with_covariance(c: _Columns, rec: Recording) -> None:
    rec.streams[f"{c.topic}#pose"] = _pose_batch(
        c.t, c.body[:, 0:7], c.body[:, 7:43], c.frame, c.topic
    )


def _from_pose(c: _Columns, rec: Recording) -> None:
    rec.streams[f"{c.topic}#pose"] = _pose_batch(c.t, c.body[:, 0:7], None, c.frame, c.topic)


def _from_twist_with_covariance(c: _Columns, rec: Recording) -> None:
    rec.streams[f"{c.topic}#twist"] = _vec6_batch(
        MessageKind.TWIST3D, c.t, c.body[:, 0:6], c.body[:, 6:42], c.frame, c.topic
    )


def _from_accel_with_covariance(c: _Columns, rec: Recording) -> None:
    rec.streams[f"{c.topic}#accel"] = _vec6_batch(
        MessageKind.ACCEL3D, c.t, c.body[:, 0:6], c.body[:, 6:42], c.frame, c.topic
    )


def _from_navsatfix(c: _Columns, rec: Recording) -> None:
    rec.gnss[c.topic] = _gnss(c.t, c.status, c.body, c.frame)


@dataclass(frozen=True)
class RosConversion:
    """How one ROS message type becomes streams of a :class:`Recording`.

    Attributes:
        ros_type: the type in rosbags' normalised form (``pkg/msg/Type``).
        streams: (stream suffix, what it is) of what comes out: the stream of topic ``/t`` with
            suffix ``pose`` is ``/t#pose``; ``""`` is a GNSS batch named after the topic.
        covariance: how the ROS covariances become Vind's.
        body: the message's fields after the header, flattened in this order into one float64
            row (``a.b.xyz``: the x, y, z of a vector; ``a.b``: a number or an array). In ROS 1
            this is the message's serialisation after the header (and ``ros1_prefix``), which
            the bulk decoder reads as it is.
        body_size: the row's length (float64 values).
        convert: builds the streams from the decoded columns.
        ros1_prefix: what the serialisation holds between the header and the body:
            ``child_frame_id`` (a string, Odometry), ``navsat_status`` (int8 status, uint16
            service; NavSatFix, whose trailing covariance type is not read) or nothing.
    """

    ros_type: str
    streams: tuple[tuple[str, str], ...]
    covariance: str
    body: tuple[str, ...]
    body_size: int
    convert: Callable[[_Columns, Recording], None]
    ros1_prefix: Literal["", "child_frame_id", "navsat_status"] = ""


_MASKED = "a covariance whose first element is -1 masks its part out; others are kept (symmetrised)"

#: ROS message type -> its conversion. Adding a type is one entry here and its converter.
ROS_CONVERSIONS: dict[str, RosConversion] = {
    c.ros_type: c
    for c in (
        RosConversion(
            "sensor_msgs/msg/Imu",
            (
                ("gyro", "Twist3D, angular part"),
                ("accel", "Accel3D, linear part (specific force)"),
                ("orientation", "Pose3D, orientation part, when it is a unit quaternion"),
            ),
            _MASKED + "; each part's 3x3 block goes on its diagonal block of the 6x6",
            (
                "orientation.xyzw",
                "orientation_covariance",
                "angular_velocity.xyz",
                "angular_velocity_covariance",
                "linear_acceleration.xyz",
                "linear_acceleration_covariance",
            ),
            37,
            _from_imu,
        ),
        RosConversion(
            "nav_msgs/msg/Odometry",
            (("pose", "Pose3D"), ("twist", "Twist3D in the child frame")),
            _MASKED,
            (
                "pose.pose.position.xyz",
                "pose.pose.orientation.xyzw",
                "pose.covariance",
                "twist.twist.linear.xyz",
                "twist.twist.angular.xyz",
                "twist.covariance",
            ),
            7 + 36 + 6 + 36,
            _from_odometry,
            "child_frame_id",
        ),
        RosConversion(
            "geometry_msgs/msg/PoseWithCovarianceStamped",
            (("pose", "Pose3D"),),
            _MASKED,
            ("pose.pose.position.xyz", "pose.pose.orientation.xyzw", "pose.covariance"),
            7 + 36,
            _from_pose_with_covariance,
        ),
        RosConversion(
            "geometry_msgs/msg/TwistWithCovarianceStamped",
            (("twist", "Twist3D"),),
            _MASKED,
            ("twist.twist.linear.xyz", "twist.twist.angular.xyz", "twist.covariance"),
            6 + 36,
            _from_twist_with_covariance,
        ),
        RosConversion(
            "geometry_msgs/msg/AccelWithCovarianceStamped",
            (("accel", "Accel3D"),),
            _MASKED,
            ("accel.accel.linear.xyz", "accel.accel.angular.xyz", "accel.covariance"),
            6 + 36,
            _from_accel_with_covariance,
        ),
        RosConversion(
            "geometry_msgs/msg/PoseStamped",
            (("pose", "Pose3D"),),
            "none given: zero (the sensor's configured noise applies)",
            ("pose.position.xyz", "pose.orientation.xyzw"),
            7,
            _from_pose,
        ),
        RosConversion(
            "sensor_msgs/msg/NavSatFix",
            (("", "GNSS fixes (latitude, longitude, altitude) for a producer"),),
            "the 3x3 position covariance (east, north, up) as given, symmetrised",
            ("latitude", "longitude", "altitude", "position_covariance"),
            12,
            _from_navsatfix,
            "navsat_status",
        ),
    )
}

#: The ROS message types the reader converts.
SUPPORTED_TYPES = tuple(ROS_CONVERSIONS)


# --- ROS 1 bulk decoding -------------------------------------------------------------------------

_U32 = struct.Struct("<I")
_HEADER = struct.Struct("<III")  # seq, sec, nsec


def _ros1_header(raw: bytes) -> tuple[int, str, int]:
    """(stamp_ns, frame_id, offset after the header) of a ROS 1 message with a Header first."""
    _, sec, nsec = _HEADER.unpack_from(raw, 0)
    (flen,) = _U32.unpack_from(raw, 12)
    frame = raw[16 : 16 + flen].decode("utf-8", "replace")
    return sec * 1_000_000_000 + nsec, frame, 16 + flen


def _skip_string(raw: bytes, off: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(raw, off)
    return raw[off + 4 : off + 4 + n].decode("utf-8", "replace"), off + 4 + n


def _ros1_bulk(
    topic: str, msgtype: str, raws: list[bytes], recv: list[int], rec: Recording
) -> None:
    """Decode one topic's ROS 1 messages in bulk into streams of ``rec``."""
    conv = ROS_CONVERSIONS[msgtype]
    n = len(raws)
    stamps = np.empty(n, dtype=np.int64)
    bodies: list[bytes] = []
    frame = ""
    child = ""
    status = np.zeros(n, dtype=np.int64)
    size = conv.body_size * 8
    for i, raw in enumerate(raws):
        stamps[i], frame, off = _ros1_header(raw)
        if conv.ros1_prefix == "child_frame_id":
            child, off = _skip_string(raw, off)
        elif conv.ros1_prefix == "navsat_status":
            status[i] = struct.unpack_from("<b", raw, off)[0]
            off += 3  # int8 status, uint16 service
            bodies.append(raw[off : off + size])  # the trailing covariance type is not read
            continue
        bodies.append(raw[off:])
    sizes = {len(b) for b in bodies}
    if sizes != {size}:
        raise InteropError(
            f"{rec.source}: topic {topic} ({msgtype}): expected message bodies of {size} "
            f"bytes after the header, got sizes {sorted(sizes)}"
        )
    body = np.frombuffer(b"".join(bodies), dtype="<f8").reshape(n, -1)
    conv.convert(_Columns(topic, stamps, body, frame, child, status), rec)
    rec.receive_stamps_ns[topic] = np.asarray(recv, dtype=np.int64)


# --- generic path (ROS 2, or anything rosbags can deserialise) -----------------------------------


def _field(obj: Any, path: str) -> Any:
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def _values(m: Any, path: str) -> list[float]:
    """The float64 values of one body field of a deserialised message: ``a.b.xyz`` (or
    ``.xyzw``) reads the named components of a vector or quaternion, ``a.b`` a number or an
    array."""
    head, _, last = path.rpartition(".")
    if last in ("xyz", "xyzw"):
        obj = _field(m, head)
        return [float(getattr(obj, c)) for c in last]
    value = _field(m, path)
    if isinstance(value, int | float):
        return [float(value)]
    return [float(v) for v in value]


def _flatten(conv: RosConversion, m: Any) -> tuple[int, str, str, int, list[float]]:
    """(stamp_ns, frame, child frame, status, body) of a deserialised message, in the layout of
    the ROS 1 bulk decoder (``conv.body``)."""
    h = m.header
    stamp = int(h.stamp.sec) * 1_000_000_000 + int(h.stamp.nanosec)
    body: list[float] = []
    for path in conv.body:
        body += _values(m, path)
    child = str(m.child_frame_id) if conv.ros1_prefix == "child_frame_id" else ""
    status = int(m.status.status) if conv.ros1_prefix == "navsat_status" else 0
    return stamp, str(h.frame_id), child, status, body


def _select(path: Path, available: list[tuple[str, str]], topics: list[str] | None) -> set[str]:
    """The topics to read: the supported ones of ``available`` ((topic, type) pairs), or
    ``topics`` (all of which must exist)."""
    wanted = {t for t, msgtype in available if msgtype in SUPPORTED_TYPES}
    if topics is not None:
        known = {t for t, _ in available}
        missing = [t for t in topics if t not in known]
        if missing:
            raise InteropError(
                f"{path}: no topic {', '.join(missing)}; it has {', '.join(sorted(known))}"
            )
        wanted &= set(topics)
    return wanted


def _ros2_messages(
    path: Path, topics: list[str] | None
) -> tuple[dict[str, str], dict[str, list[Any]], dict[str, list[int]]]:
    """(type, deserialised messages, receive stamps) per topic of a ROS 2 bag."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    types: dict[str, str] = {}
    objs: dict[str, list[Any]] = defaultdict(list)
    recv: dict[str, list[int]] = defaultdict(list)
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as err:  # rosbags raises its own hierarchy; translate at the boundary
        raise InteropError(f"{path}: cannot open bag: {err}") from err
    try:
        wanted = _select(path, [(c.topic, c.msgtype) for c in reader.connections], topics)
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, t_ns, raw in reader.messages(connections=conns):
            types[conn.topic] = conn.msgtype
            recv[conn.topic].append(t_ns)
            objs[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    except InteropError:
        raise
    except Exception as err:
        raise InteropError(f"{path}: cannot read bag: {err}") from err
    finally:
        reader.close()
    return types, objs, recv


def _ros1_messages(
    path: Path, topics: list[str] | None
) -> tuple[dict[str, str], dict[str, list[bytes]], dict[str, list[int]]]:
    """(type, raw messages, receive stamps) per topic of a ROS 1 bag, each topic in time order.

    The bag (format 2.0) is read directly: the bag header points at the index (connection and
    chunk-info records at the end of the file); the chunks are decompressed on two threads (bz2
    and lz4 release the GIL) while the main thread walks the message records of the chunks
    already done, so decompression, the costly part, overlaps the record walk. Equal to
    rosbags' message generator message for message (tests/unit/interop/test_rosbag.py); the
    read time is in benchmarks/README.md (bench_replay).
    """
    from concurrent.futures import ThreadPoolExecutor

    try:
        data = path.read_bytes()
    except OSError as err:
        raise InteropError(f"{path}: cannot open bag: {err}") from err
    try:
        connections, chunk_pos = _ros1_index(data)
    except (InteropError, struct.error, KeyError, ValueError) as err:
        raise InteropError(f"{path}: cannot open bag: {err}") from err
    wanted = _select(path, list(connections.values()), topics)
    ids = {cid: topic for cid, (topic, _) in connections.items() if topic in wanted}
    per: dict[str, tuple[list[bytes], list[int]]] = {}
    try:
        chunks = [_ros1_chunk(data, pos) for pos in chunk_pos]
        with ThreadPoolExecutor(max_workers=2) as pool:
            for blob in pool.map(_ros1_decompress, chunks):
                _ros1_records(blob, ids, per, path)
    except InteropError as err:
        raise InteropError(f"{path}: {err}") from err
    except Exception as err:  # struct.error, KeyError, and the decompressors' own errors
        raise InteropError(f"{path}: cannot read bag: {err}") from err
    types: dict[str, str] = {}
    raws: dict[str, list[bytes]] = {}
    recv: dict[str, list[int]] = {}
    for topic, (msgs, stamps) in per.items():
        order = np.argsort(np.asarray(stamps, dtype=np.int64), kind="stable").tolist()
        raws[topic] = [msgs[i] for i in order]
        recv[topic] = [stamps[i] for i in order]
        types[topic] = next(t for tp, t in connections.values() if tp == topic)
    return types, raws, recv


def _ros_type(name: str) -> str:
    """A ROS 1 type name in rosbags' normalised form: ``pkg/Type`` -> ``pkg/msg/Type``."""
    pkg, _, typ = name.rpartition("/")
    return name if "/msg/" in name or not pkg else f"{pkg}/msg/{typ}"


def _ros1_index(data: bytes) -> tuple[dict[int, tuple[str, str]], list[int]]:
    """Connections (id -> (topic, type)) and chunk positions of a ROS 1 bag, from its index."""
    magic = b"#ROSBAG V2.0\n"
    if not data.startswith(magic):
        raise InteropError("not a ROS 1 bag (format 2.0)")
    pos = len(magic)
    (hlen,) = struct.unpack_from("<I", data, pos)
    head = _ros1_fields(data, pos + 4, pos + 4 + hlen)
    if head.get(b"op") != b"\x03":
        raise InteropError("no bag header record")
    (index_pos,) = struct.unpack_from("<Q", head[b"index_pos"], 0)
    if index_pos == 0:
        raise InteropError("the bag has no index (unindexed: run `rosbag reindex`)")
    if index_pos >= len(data):
        raise InteropError(
            f"truncated: the index is at byte {index_pos}, the file has {len(data)} bytes"
        )
    connections: dict[int, tuple[str, str]] = {}
    chunk_pos: list[int] = []
    pos = index_pos
    while pos < len(data):
        (hlen,) = struct.unpack_from("<I", data, pos)
        fields = _ros1_fields(data, pos + 4, pos + 4 + hlen)
        (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
        start = pos + 8 + hlen
        op = fields.get(b"op")
        if op == b"\x07":  # connection: the type is in the data part (a connection header)
            (cid,) = struct.unpack_from("<I", fields[b"conn"], 0)
            conn = _ros1_fields(data, start, start + dlen)
            connections[cid] = (fields[b"topic"].decode(), _ros_type(conn[b"type"].decode()))
        elif op == b"\x06":  # chunk info
            chunk_pos.append(struct.unpack_from("<Q", fields[b"chunk_pos"], 0)[0])
        pos = start + dlen
    (n_conns,) = struct.unpack_from("<I", head[b"conn_count"], 0)
    (n_chunks,) = struct.unpack_from("<I", head[b"chunk_count"], 0)
    if (len(connections), len(chunk_pos)) != (n_conns, n_chunks):
        raise InteropError(
            f"corrupt index: the header announces {n_conns} connections and {n_chunks} chunks, "
            f"the index has {len(connections)} and {len(chunk_pos)}"
        )
    return connections, sorted(chunk_pos)


def _ros1_fields(buf: bytes, start: int, end: int) -> dict[bytes, bytes]:
    """The name=value fields of a ROS 1 record header buf[start:end]."""
    fields: dict[bytes, bytes] = {}
    p = start
    while p < end:
        (n,) = struct.unpack_from("<I", buf, p)
        p += 4
        field = buf[p : p + n]
        eq = field.find(b"=")
        if eq < 0 or p + n > end:
            raise InteropError(f"malformed record header field at byte {p}")
        fields[field[:eq]] = field[eq + 1 :]
        p += n
    return fields


def _ros1_chunk(data: bytes, pos: int) -> tuple[str, bytes]:
    """(compression, compressed payload) of the chunk record at ``pos``."""
    (hlen,) = struct.unpack_from("<I", data, pos)
    fields = _ros1_fields(data, pos + 4, pos + 4 + hlen)
    if fields.get(b"op") != b"\x05":
        raise InteropError(f"expected a chunk record at byte {pos}")
    (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
    start = pos + 8 + hlen
    return fields.get(b"compression", b"none").decode(), data[start : start + dlen]


def _ros1_decompress(chunk: tuple[str, bytes]) -> bytes:
    kind, payload = chunk
    if kind == "bz2":
        import bz2

        return bz2.decompress(payload)
    if kind == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        out: bytes = lz4.frame.decompress(payload)
        return out
    if kind == "none":
        return payload
    raise InteropError(f"unsupported chunk compression {kind!r}")


def _ros1_records(
    blob: bytes,
    ids: dict[int, str],
    per: dict[str, tuple[list[bytes], list[int]]],
    path: Path,
) -> None:
    """Append the message records of one decompressed chunk to ``per`` (topic -> raws, stamps)."""
    pos = 0
    n = len(blob)
    unpack = struct.unpack_from
    op_first = _MESSAGE_OP_FIRST.unpack_from
    time_first = _MESSAGE_TIME_FIRST.unpack_from
    while pos < n:
        (hlen,) = unpack("<I", blob, pos)
        hend = pos + 4 + hlen
        (dlen,) = unpack("<I", blob, hend)
        start = hend + 4
        if start + dlen > n:
            raise InteropError(f"truncated record in a chunk at byte {pos}")
        # the two layouts rosbag writers use (C++: op, conn, time; Python: time, conn, op)
        ok = False
        if hlen == _MESSAGE_OP_FIRST.size:
            f = time_first(blob, pos + 4)
            if f[1] == b"time=" and f[5] == b"conn=" and f[8] == b"op=\x02" and f[0] == 13:
                ok, sec, nsec, cid = True, f[2], f[3], f[6]
            else:
                f = op_first(blob, pos + 4)
                if f[1] == b"op=\x02" and f[3] == b"conn=" and f[6] == b"time=" and f[5] == 13:
                    ok, cid, sec, nsec = True, f[4], f[7], f[8]
        if not ok:
            fields = _ros1_fields(blob, pos + 4, hend)
            if fields.get(b"op") != b"\x02":
                pos = start + dlen
                continue
            (cid,) = unpack("<I", fields[b"conn"], 0)
            sec, nsec = unpack("<II", fields[b"time"], 0)
        topic = ids.get(cid)
        if topic is not None:
            entry = per.setdefault(topic, ([], []))
            entry[0].append(blob[start : start + dlen])
            entry[1].append(sec * 1_000_000_000 + nsec)
        pos = start + dlen


# a message record's header fields, each after its u32 length: op=0x02 (4 bytes), conn=<u32>
# (9), time=<u32 sec><u32 nsec> (13), in either order
_MESSAGE_OP_FIRST = struct.Struct("<I4sI5sII5sII")
_MESSAGE_TIME_FIRST = struct.Struct("<I5sIII5sII4s")


def read_bag(path: Path, topics: list[str] | None = None) -> Recording:
    """Read the supported topics of a ROS 1 or ROS 2 bag into a :class:`Recording`.

    Args:
        path: a ROS 1 ``.bag`` file or a ROS 2 bag folder.
        topics: only these topics (default: every topic of a supported type).

    Raises:
        InteropError: unreadable bag, unknown topic, or a malformed message.
    """
    rec = Recording(str(path))
    is_ros1 = _is_ros1_bag(path)
    raws: dict[str, list[bytes]] = {}
    recv: dict[str, list[int]] = defaultdict(list)
    types: dict[str, str] = {}
    objs: dict[str, list[Any]] = defaultdict(list)
    if is_ros1:
        types, raws, recv = _ros1_messages(path, topics)
    else:
        types, objs, recv = _ros2_messages(path, topics)
    for topic, msgtype in sorted(types.items()):
        if is_ros1:
            try:
                _ros1_bulk(topic, msgtype, raws[topic], recv[topic], rec)
            except struct.error as err:
                raise InteropError(f"{path}: topic {topic}: malformed message: {err}") from err
            continue
        _convert_objects(topic, msgtype, objs[topic], recv[topic], rec)
    return rec


def _convert_objects(
    topic: str, msgtype: str, objs: list[Any], recv: list[int], rec: Recording
) -> None:
    """Streams of ``rec`` from one topic's deserialised messages (the generic path)."""
    conv = ROS_CONVERSIONS[msgtype]
    rows = [_flatten(conv, m) for m in objs]
    t = np.array([r[0] for r in rows], dtype=np.int64)
    body = np.array([r[4] for r in rows], dtype=np.float64)
    status = np.array([r[3] for r in rows], dtype=np.int64)
    conv.convert(_Columns(topic, t, body, rows[0][1], rows[0][2], status), rec)
    rec.receive_stamps_ns[topic] = np.asarray(recv, dtype=np.int64)


def ros_type_name(name: str) -> str:
    """A ROS type name in rosbags' normalised form: ``sensor_msgs/Imu`` -> ``sensor_msgs/msg/Imu``
    (ROS 2's form is kept as it is)."""
    return _ros_type(name)


def recording_from_rows(
    topic: str,
    msgtype: str,
    stamps_ns: list[int],
    bodies: list[list[float]],
    frame: str,
    child: str = "",
    status: list[int] | None = None,
) -> Recording:
    """The streams one topic's messages make, from their header stamps and bodies flattened in
    the layout of :attr:`RosConversion.body` (as a live bridge sends them): the same
    conversions, conventions included, as a bag's.

    Raises:
        InteropError: an unsupported type, or bodies of the wrong size.
    """
    conv = ROS_CONVERSIONS.get(_ros_type(msgtype))
    if conv is None:
        raise InteropError(
            f"topic {topic}: type {msgtype} is not converted; expected one of "
            + ", ".join(SUPPORTED_TYPES)
        )
    body = np.array(bodies, dtype=np.float64).reshape(len(bodies), -1)
    if body.shape[1] != conv.body_size:
        raise InteropError(
            f"topic {topic} ({msgtype}): expected bodies of {conv.body_size} values, got "
            f"{body.shape[1]}"
        )
    rec = Recording(topic)
    st = np.asarray(status if status is not None else [0] * len(bodies), dtype=np.int64)
    conv.convert(
        _Columns(topic, np.asarray(stamps_ns, dtype=np.int64), body, frame, child, st), rec
    )
    return rec


def convert_ros2_payloads(
    source: str, topic: str, msgtype: str, raws: list[bytes], recv: list[int], rec: Recording
) -> None:
    """Streams of ``rec`` from one topic's ROS 2 CDR payloads of a supported type (as a Vind
    recording holds the types Vind has no message kind for); other types are left out.

    Raises:
        InteropError: a payload that does not deserialise, naming ``source`` and the topic.
    """
    if msgtype not in ROS_CONVERSIONS or not raws:
        return
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    try:
        objs = [store.deserialize_cdr(raw, msgtype) for raw in raws]
    except Exception as err:  # rosbags' own errors, struct errors: translate at the boundary
        raise InteropError(f"{source}: topic {topic} ({msgtype}): malformed CDR: {err}") from err
    _convert_objects(topic, msgtype, objs, recv, rec)


#: The readers of this module, for the registry (:mod:`vind.interop.readers`).
READERS = (
    ReaderSpec("rosbag1", "a ROS 1 .bag file, format 2.0", _is_ros1_bag, read_bag),
    ReaderSpec(
        "rosbag2",
        "a ROS 2 bag folder with metadata.yaml, or a bare ROS 2 .mcap file",
        _is_ros2_bag,
        read_bag,
    ),
)
