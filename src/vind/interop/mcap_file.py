"""Vind recordings as MCAP files: writing, reading (also of a file cut short), summaries.

The file is standard MCAP with protobuf message encoding, so Foxglove, the ``mcap`` tools and
``mcap-protobuf-support`` open it as it is:

================  ==============================================================================
schema            one per message type: name = full protobuf name (``vind.v1.Twist3D``),
                  encoding ``protobuf``, data = the serialized ``FileDescriptorSet`` the
                  directory keeps for the type
channel           one per topic *and publisher instance*: topic = the Vind topic, message
                  encoding ``protobuf``, metadata ``publisher`` (node name) and ``instance``
                  (the node's random instance number, decimal), so every message keeps who sent it
message           data = the payload exactly as received; ``log_time`` = the recorder's receive
                  time (ns since the Unix epoch); ``publish_time`` = the send stamp, the
                  payload's ``header.stamp_ns`` (its clock base is in the header); ``sequence``
                  = the publisher's sequence number modulo 2³² (MCAP's field has 32 bits; the
                  full 64-bit number is the payload's ``header.seq``)
metadata          ``vind.recorder`` at the end: what the recorder received, dropped and found
                  lost, per topic (absent from a file whose recorder was killed)
================  ==============================================================================

Messages are written in chunks, and the writer finishes a chunk when asked
(:meth:`RecordingWriter.flush`): a file whose writer was killed keeps every chunk written
before, and :class:`RecordingFile` reads it front to back without the summary section, stopping
at the first incomplete record.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections import defaultdict
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from vind import __version__
from vind.errors import InteropError, MessageError
from vind.interop.mcap_header import MCAP_MAGIC, mcap_profile
from vind.interop.reader_spec import ReaderSpec
from vind.interop.recording import RangeBatch, Recording
from vind.msg import Header as _Header
from vind.msg import MessageBatch, MessageKind, decode_rows, kind_from_name

log = logging.getLogger(__name__)

__all__ = [
    "MCAP_MAGIC",
    "READERS",
    "RECORDER_METADATA",
    "ChannelInfo",
    "RecordedMessage",
    "RecordingFile",
    "RecordingInfo",
    "RecordingWriter",
    "batch_of_payloads",
    "header_fields",
    "is_vind_mcap",
    "read_mcap",
    "recording_info",
    "stream_name",
]

#: Name of the metadata record the recorder writes when it closes the file.
RECORDER_METADATA = "vind.recorder"
_SEQ_MOD = 1 << 32
_LIBRARY = f"vind {__version__}"
#: the stream part of each kind (imu topics ``X/gyro`` and ``X/accel`` give ``X#gyro``,
#: ``X#accel``), as :func:`vind.apps.demo.to_recording` and the replay driver name them
_PART = {"Pose": "pose", "Twist": "twist", "Accel": "accel", "Range": "range"}


def _require_mcap() -> None:
    """A clear error instead of a traceback when the optional ``mcap`` package is missing."""
    try:
        import mcap  # noqa: F401
    except ModuleNotFoundError as err:
        raise InteropError(
            "Vind recordings (.mcap) need the mcap package: pip install 'vind[record]'"
        ) from err


# --- the payload's header, without its class --------------------------------------------------


def _varint(data: bytes, at: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        if at >= len(data) or shift > 63:
            raise ValueError("truncated varint")
        b = data[at]
        at += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, at
        shift += 7


def header_fields(payload: bytes) -> tuple[int, int] | None:
    """``(header.stamp_ns, header.seq)`` of a Vind payload, None if it has no header.

    Every ``vind.v1`` message with a header has it as field 1, and ``Header`` has ``stamp_ns``
    as field 1 and ``seq`` as field 4; reading those two varints costs far less than parsing the
    message with its class, and works for types this build does not know.
    """
    if len(payload) > 2 and payload[0] == 0x0A and payload[1] < 0x80:
        # the common case, as every Vind encoder writes it: the header first, shorter than
        # 128 bytes; the generated Header parses it in C
        try:
            header = _Header.FromString(payload[2 : 2 + payload[1]])
        except Exception:  # DecodeError of whichever protobuf backend: try the long way
            pass
        else:
            return int(header.stamp_ns), int(header.seq)
    try:
        at = 0
        while at < len(payload):
            tag, at = _varint(payload, at)
            wire = tag & 7
            if tag >> 3 == 1 and wire == 2:
                size, at = _varint(payload, at)
                head, stamp, seq = payload[at : at + size], 0, 0
                pos = 0
                while pos < len(head):
                    t, pos = _varint(head, pos)
                    w = t & 7
                    if w == 0:
                        v, pos = _varint(head, pos)
                        if t >> 3 == 1:
                            stamp = v - (1 << 64) if v >= 1 << 63 else v
                        elif t >> 3 == 4:
                            seq = v
                    elif w == 2:
                        n, pos = _varint(head, pos)
                        pos += n
                    elif w == 1:
                        pos += 8
                    elif w == 5:
                        pos += 4
                    else:
                        return None
                return stamp, seq
            if wire == 0:
                _, at = _varint(payload, at)
            elif wire == 2:
                n, at = _varint(payload, at)
                at += n
            elif wire == 1:
                at += 8
            elif wire == 5:
                at += 4
            else:
                return None
    except ValueError:
        return None
    return None


# --- writing ------------------------------------------------------------------------------------


class RecordingWriter:
    """Writes a Vind recording (see the module's table).

    Args:
        path: the ``.mcap`` file (overwritten).
        chunk_size: bytes of messages per chunk before it is finished on its own.
        compression: ``zstd`` (default), ``lz4`` or ``none``.

    Not thread-safe: write from one thread.
    """

    def __init__(
        self, path: str | Path, *, chunk_size: int = 1 << 20, compression: str = "zstd"
    ) -> None:
        _require_mcap()
        from mcap.exceptions import McapError
        from mcap.writer import CompressionType, Writer

        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
        kinds["none"] = CompressionType.NONE
        if compression not in kinds:
            raise InteropError(
                f"compression: expected one of {', '.join(kinds)}, got {compression!r}"
            )
        self.path = Path(path)
        try:
            self._file: BinaryIO = self.path.open("wb")
        except OSError as err:
            raise InteropError(f"{self.path}: cannot write: {err.strerror or err}") from err
        try:
            self._writer = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
        except McapError as err:  # the compression's package is missing
            self._file.close()
            raise InteropError(f"{self.path}: compression {compression}: {err}") from err
        self._writer.start(profile="", library=_LIBRARY)
        self._file.flush()  # the magic and header on disk now: a reader sees a recording
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str, int], int] = {}
        self.messages = 0
        self.bytes = 0
        self._closed = False

    def channel(
        self,
        topic: str,
        type_name: str,
        schema: bytes,
        publisher: str,
        instance: int,
        stream: str = "",
        beacons: Mapping[int, Sequence[float]] | None = None,
    ) -> int:
        """The channel id of one publisher instance's topic (registered on first use);
        ``stream`` (metadata ``stream``) names the :class:`Recording` stream the topic's
        messages are read into, when :func:`stream_name` would not give it back (a converted
        ROS bag's ``/odom#pose``); ``beacons`` (metadata ``beacons``, JSON) the surveyed beacon
        positions of a Range topic, 2D ones included, which a Range message cannot carry."""
        key = (topic, publisher, instance)
        cid = self._channels.get(key)
        if cid is None:
            sid = self._schemas.get(type_name)
            if sid is None:
                if not schema:
                    raise InteropError(f"topic {topic!r}: no schema of {type_name!r} to record")
                sid = self._writer.register_schema(type_name, "protobuf", schema)
                self._schemas[type_name] = sid
            cid = self._writer.register_channel(
                topic,
                "protobuf",
                sid,
                {"publisher": publisher, "instance": str(instance), "type": type_name}
                | ({"stream": stream} if stream else {})
                | (
                    {"beacons": json.dumps({str(k): list(v) for k, v in beacons.items()})}
                    if beacons
                    else {}
                ),
            )
            self._channels[key] = cid
        return cid

    def foreign_channel(
        self,
        topic: str,
        type_name: str,
        schema_encoding: str,
        schema: bytes,
        message_encoding: str,
        metadata: Mapping[str, str],
    ) -> int:
        """The channel id of a topic whose messages are not Vind's protobuf (e.g. a ROS
        ``sensor_msgs/msg/NavSatFix`` in CDR, which Vind has no message kind for), registered
        once; Foxglove and the ``mcap`` tools read it by its schema."""
        key = (topic, f"{message_encoding}:{type_name}", 0)
        cid = self._channels.get(key)
        if cid is None:
            sid = self._writer.register_schema(type_name, schema_encoding, schema)
            cid = self._writer.register_channel(topic, message_encoding, sid, dict(metadata))
            self._channels[key] = cid
        return cid

    def write(
        self,
        channel: int,
        payload: bytes,
        *,
        seq: int,
        receive_ns: int,
        stamp_ns: int | None = None,
    ) -> None:
        """One message on a channel of :meth:`channel`; ``stamp_ns`` None → the payload's
        header stamp (else the receive time)."""
        if stamp_ns is None:
            head = header_fields(payload)
            stamp_ns = head[0] if head is not None and head[0] >= 0 else receive_ns
        self._writer.add_message(
            channel,
            log_time=receive_ns,
            data=payload,
            publish_time=max(0, stamp_ns),
            sequence=seq % _SEQ_MOD,
        )
        self.messages += 1
        self.bytes += len(payload)

    def flush(self) -> None:
        """Finish the chunk in progress and push it to the file: what was written survives
        the writer's death from here on."""
        if not self._closed:
            self._writer.flush()  # type: ignore[no-untyped-call]

    def close(self, metadata: Mapping[str, Any] | None = None) -> None:
        """Write ``metadata`` (JSON values) as :data:`RECORDER_METADATA`, the summary, close."""
        if self._closed:
            return
        self._closed = True
        try:
            if metadata is not None:
                self._writer.add_metadata(
                    RECORDER_METADATA, {k: json.dumps(v) for k, v in metadata.items()}
                )
            self._writer.finish()  # type: ignore[no-untyped-call]
        finally:
            self._file.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- reading ------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """One message of a recording.

    Attributes:
        topic, type_name: the topic and the payload's full protobuf type name.
        publisher, instance: the publishing node and its instance.
        seq: the publisher's sequence number (the payload header's, 64 bits, when it has one).
        stamp_ns: the send stamp (the payload's ``header.stamp_ns``).
        receive_ns: when the recorder received it (ns since the Unix epoch).
        payload: the serialized message as it was received.
    """

    topic: str
    type_name: str
    publisher: str
    instance: int
    seq: int
    stamp_ns: int
    receive_ns: int
    payload: bytes
    encoding: str = "protobuf"


class RecordingFile:
    """Reads a Vind MCAP recording front to back, with or without its summary section.

    :meth:`messages` yields the messages in file order (the receive order); after it is
    exhausted, :attr:`truncated` says why the file ended early ("" if it ended properly),
    :attr:`complete` whether it had its footer, :attr:`metadata` the recorder's metadata and
    :attr:`schemas` the schemas by type name.

    Raises:
        InteropError: not an MCAP file, or an unreadable one.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        convert = f"; `vind convert {self.path} run.mcap` makes one of it"
        if self.path.is_dir():
            if (self.path / "metadata.yaml").is_file():
                raise InteropError(
                    f"{self.path}: a ROS 2 bag folder, not a Vind recording{convert}"
                )
            raise InteropError(f"{self.path}: is a directory; expected a Vind .mcap recording")
        if not self.path.is_file():
            raise InteropError(f"{self.path}: no such file")
        if mcap_profile(self.path) in (b"ros1", b"ros2"):
            # it would read as a recording without a topic Vind can use, which misleads
            raise InteropError(f"{self.path}: a ROS bag (.mcap), not a Vind recording{convert}")
        with self.path.open("rb") as f:
            magic = f.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            raise InteropError(f"{self.path}: not an MCAP file (no MCAP magic)")
        self.truncated = ""
        self.complete = False
        self.profile = ""
        self.library = ""
        self.metadata: dict[str, Any] = {}
        self.schemas: dict[str, bytes] = {}
        self.skipped: dict[str, int] = defaultdict(int)
        #: topic -> the stream its channel's metadata names (see RecordingWriter.channel)
        self.streams: dict[str, str] = {}
        #: per Range topic, the beacon positions its channel's metadata gives
        self.beacons: dict[str, dict[int, tuple[float, ...]]] = {}

    def messages(
        self, topics: Sequence[str] | None = None, *, foreign: bool = False
    ) -> Iterator[RecordedMessage]:
        """Every message (of ``topics`` only, if given) in file order; with ``foreign``, also
        those of channels that are not protobuf (``encoding`` says which, ``type_name`` is
        their schema's name)."""
        _require_mcap()
        from mcap.exceptions import McapError
        from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
        from mcap.stream_reader import StreamReader

        wanted = None if topics is None else set(topics)
        schemas: dict[int, Schema] = {}
        channels: dict[int, tuple[str, str, str, int, bool, str]] = {}
        with self.path.open("rb") as f:
            reader = StreamReader(f, skip_magic=False)
            try:
                for record in reader.records:
                    if isinstance(record, Message):
                        ch = channels.get(record.channel_id)
                        if ch is None:
                            self.skipped["message of an unknown channel"] += 1
                            continue
                        topic, type_name, publisher, instance, ok, encoding = ch
                        if not (ok or foreign) or (wanted is not None and topic not in wanted):
                            continue
                        data = bytes(record.data)
                        head = header_fields(data) if ok else None
                        seq = record.sequence
                        if head is not None and head[1] % _SEQ_MOD == seq:
                            seq = head[1]
                        yield RecordedMessage(
                            topic,
                            type_name,
                            publisher,
                            instance,
                            seq,
                            record.publish_time,
                            record.log_time,
                            data,
                            encoding,
                        )
                    elif isinstance(record, Channel):
                        schema = schemas.get(record.schema_id)
                        ok = (
                            schema is not None
                            and schema.encoding == "protobuf"
                            and record.message_encoding == "protobuf"
                        )
                        if not ok and not foreign:
                            self.skipped[f"channel {record.topic} (not protobuf)"] += 1
                        if record.metadata.get("stream"):
                            self.streams[record.topic] = record.metadata["stream"]
                        if record.metadata.get("beacons"):
                            self.beacons[record.topic] = _beacons_metadata(
                                record.metadata["beacons"], f"{self.path}: {record.topic}"
                            )
                        try:
                            instance = int(record.metadata.get("instance", "0"))
                        except ValueError:
                            instance = 0
                        channels[record.id] = (
                            record.topic,
                            schema.name if schema is not None else "",
                            record.metadata.get("publisher", ""),
                            instance,
                            ok,
                            record.message_encoding,
                        )
                    elif isinstance(record, Schema):
                        schemas[record.id] = record
                        if record.encoding == "protobuf":
                            self.schemas[record.name] = bytes(record.data)
                    elif isinstance(record, Header):
                        self.profile, self.library = record.profile, record.library
                    elif isinstance(record, Metadata) and record.name == RECORDER_METADATA:
                        for k, v in record.metadata.items():
                            try:
                                self.metadata[k] = json.loads(v)
                            except ValueError:
                                self.metadata[k] = v
                    elif isinstance(record, Footer):
                        self.complete = True
            except McapError as err:
                # the writer died mid-record: everything before it was read
                self.truncated = f"{type(err).__name__}: {err}" if str(err) else "end of file"
            except (ValueError, OSError, IndexError) as err:  # a damaged chunk or record
                self.truncated = f"damaged record: {err}"
            except Exception as err:  # zstandard's ZstdError (a chunk cut short) and the like
                self.truncated = f"damaged record: {type(err).__name__}: {err}"


def is_vind_mcap(path: Path) -> bool:
    """An MCAP file that is not a ROS bag (profile ``ros1`` / ``ros2``): a Vind recording."""
    profile = mcap_profile(path)
    return profile is not None and profile not in (b"ros1", b"ros2")


# --- summaries ----------------------------------------------------------------------------------


@dataclass(slots=True)
class ChannelInfo:
    """One publisher instance's messages on a topic.

    Attributes:
        topic, type_name, publisher, instance: the channel.
        messages: how many the file holds.
        first_ns, last_ns: first and last receive times.
        seq_gaps: how many times the sequence number jumped (messages missing in between).
        lost: how many messages those jumps skipped (lost before or by the recorder).
        out_of_order: messages whose sequence number did not increase.
        max_interval_s: the longest time between two consecutive messages received.
        bytes: payload bytes.
    """

    topic: str
    type_name: str
    publisher: str
    instance: int
    messages: int = 0
    first_ns: int = 0
    last_ns: int = 0
    seq_gaps: int = 0
    lost: int = 0
    out_of_order: int = 0
    max_interval_s: float = 0.0
    bytes: int = 0
    _last_seq: int = field(default=-1, repr=False)

    @property
    def duration_s(self) -> float:
        return (self.last_ns - self.first_ns) * 1e-9

    @property
    def rate_hz(self) -> float:
        d = self.duration_s
        return (self.messages - 1) / d if self.messages > 1 and d > 0 else 0.0

    def add(self, m: RecordedMessage) -> None:
        if self.messages == 0:
            self.first_ns = m.receive_ns
        else:
            self.max_interval_s = max(self.max_interval_s, (m.receive_ns - self.last_ns) * 1e-9)
        self.last_ns = max(self.last_ns, m.receive_ns)
        if self._last_seq >= 0:
            if m.seq > self._last_seq + 1:
                self.seq_gaps += 1
                self.lost += m.seq - self._last_seq - 1
            elif m.seq <= self._last_seq:
                self.out_of_order += 1
        self._last_seq = max(self._last_seq, m.seq)
        self.messages += 1
        self.bytes += len(m.payload)

    def as_dict(self) -> dict[str, Any]:
        return {
            "topic": self.topic,
            "type": self.type_name,
            "publisher": self.publisher,
            "instance": self.instance,
            "messages": self.messages,
            "rate_hz": self.rate_hz,
            "duration_s": self.duration_s,
            "seq_gaps": self.seq_gaps,
            "lost": self.lost,
            "out_of_order": self.out_of_order,
            "max_interval_s": self.max_interval_s,
            "bytes": self.bytes,
        }


@dataclass(frozen=True, slots=True)
class RecordingInfo:
    """What ``vind info`` prints about a recording.

    Attributes:
        path: the file.
        channels: per topic and publisher instance, sorted by topic.
        start_ns, end_ns: first and last receive time.
        complete: the file has its summary and footer (its recorder closed it).
        truncated: why reading stopped early ("" if it did not): a killed recorder's file.
        recorder: the recorder's own account (:data:`RECORDER_METADATA`), if it closed the file.
        library: who wrote the file.
    """

    path: str
    channels: tuple[ChannelInfo, ...]
    start_ns: int
    end_ns: int
    complete: bool
    truncated: str
    recorder: Mapping[str, Any]
    library: str

    @property
    def messages(self) -> int:
        return sum(c.messages for c in self.channels)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9 if self.channels else 0.0

    def topics(self) -> list[tuple[str, str, int, float, int]]:
        """(topic, type, messages, rate [Hz], lost) per topic, all publishers together."""
        by: dict[str, list[ChannelInfo]] = defaultdict(list)
        for c in self.channels:
            by[c.topic].append(c)
        rows = []
        for topic, cs in sorted(by.items()):
            n = sum(c.messages for c in cs)
            first, last = min(c.first_ns for c in cs), max(c.last_ns for c in cs)
            rate = (n - 1) / ((last - first) * 1e-9) if n > 1 and last > first else 0.0
            types = "/".join(sorted({c.type_name for c in cs}))
            rows.append((topic, types, n, rate, sum(c.lost for c in cs)))
        return rows

    def as_dict(self) -> dict[str, Any]:
        return {
            "path": self.path,
            "messages": self.messages,
            "duration_s": self.duration_s,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "complete": self.complete,
            "truncated": self.truncated,
            "library": self.library,
            "recorder": dict(self.recorder),
            "channels": [c.as_dict() for c in self.channels],
        }


def recording_info(path: str | Path) -> RecordingInfo:
    """Topics, types, counts, rates, duration, gaps and losses per publisher of a recording;
    a file without its summary (a killed recorder's) is read as far as it goes."""
    f = RecordingFile(path)
    channels: dict[tuple[str, str, int], ChannelInfo] = {}
    start, end = math.inf, -math.inf
    for m in f.messages(foreign=True):  # ROS channels too (a converted bag's NavSatFix)
        key = (m.topic, m.publisher, m.instance)
        c = channels.get(key)
        if c is None:
            c = channels[key] = ChannelInfo(m.topic, m.type_name, m.publisher, m.instance)
        c.add(m)
        start = min(start, m.receive_ns)
        end = max(end, m.receive_ns)
    ordered = tuple(sorted(channels.values(), key=lambda c: (c.topic, c.publisher, c.first_ns)))
    return RecordingInfo(
        str(f.path),
        ordered,
        int(start) if ordered else 0,
        int(end) if ordered else 0,
        f.complete,
        f.truncated,
        f.metadata,
        f.library,
    )


# --- the recording reader -------------------------------------------------------------------


def stream_name(topic: str, kind: MessageKind) -> str:
    """The :class:`Recording` stream of a topic's messages: ``<source>#<part>``.

    An IMU's topics ``X/gyro`` (Twist3D) and ``X/accel`` (Accel3D) give ``X#gyro`` and
    ``X#accel``; any other topic ``T`` gives ``T#pose``, ``T#twist``, ``T#accel`` or
    ``T#range`` after its kind, as the replay driver and ``vind calibrate`` name them.
    """
    if kind is MessageKind.TWIST3D and topic.endswith("/gyro"):
        return f"{topic.removesuffix('/gyro')}#gyro"
    if kind is MessageKind.ACCEL3D and topic.endswith("/accel"):
        return f"{topic.removesuffix('/accel')}#accel"
    return f"{topic}#{_PART[kind.value[:-2] if kind.value[-2:] in ('2D', '3D') else kind.value]}"


def batch_of_payloads(
    kind: MessageKind, payloads: Sequence[bytes], receive_ns: Sequence[int]
) -> tuple[MessageBatch, NDArray[np.int64]]:
    """The messages of one topic as a batch sorted by stamp, and their receive times in the
    batch's order (what :func:`read_mcap` does per topic; ``vind doctor`` does it on messages
    tapped live).

    Raises:
        MessageError: a message that fails validation; its text starts with ", message I: "
            (or ": " for the batch), to follow the topic's name.
    """
    rows = decode_rows(kind, payloads)
    for i, error in enumerate(rows.errors):
        if error is not None:
            raise MessageError(f", message {i}: {error}")
    stamps = np.array(rows.stamps_ns, dtype=np.int64)
    order = np.argsort(stamps, kind="stable")
    recv = np.asarray(receive_ns, dtype=np.int64)[order]
    try:
        batch = MessageBatch(
            kind,
            stamps[order],
            np.ascontiguousarray(rows.values[order]),
            np.ascontiguousarray(rows.covariance[order]),
            np.array(rows.masks, dtype=np.int64)[order],
            rows.frame_ids[0],
            rows.source_ids[0],
            np.array(rows.seqs, dtype=np.uint64)[order],
            rows.clocks[0],
        )
    except MessageError as err:
        raise MessageError(f": {err}") from err
    return batch, recv


def read_mcap(path: Path, topics: list[str] | None = None) -> Recording:
    """The sensor streams of a Vind recording as a :class:`Recording` (see :func:`stream_name`).

    Messages of every publisher of a topic are merged in stamp order; estimates, status and
    other non-sensor types are left out (``vind info`` lists them). A file cut short (a killed
    recorder) is read up to the last complete chunk.

    Raises:
        InteropError: not a readable recording, an unknown topic, or a message that fails
            validation (naming the topic, the message and the reason).
    """
    f = RecordingFile(path)
    payloads: dict[str, list[bytes]] = defaultdict(list)
    received: dict[str, list[int]] = defaultdict(list)
    kinds: dict[str, MessageKind] = {}
    seen: set[str] = set()
    ros: dict[str, tuple[str, list[bytes], list[int]]] = {}
    for m in f.messages(topics, foreign=True):
        seen.add(m.topic)
        if m.encoding != "protobuf":
            # ROS messages of a type Vind has no kind for (NavSatFix), as `vind convert`
            # writes them; anything else foreign is not a sensor stream
            if m.encoding == "cdr":
                ros.setdefault(m.topic, (m.type_name, [], []))
                ros[m.topic][1].append(m.payload)
                ros[m.topic][2].append(m.receive_ns)
            continue
        try:
            kind = kind_from_name(m.type_name)
        except ValueError:
            continue  # estimates, status: not sensor streams
        if kinds.setdefault(m.topic, kind) is not kind:
            raise InteropError(
                f"{path}: topic {m.topic!r} carries both {kinds[m.topic].value} and {kind.value}"
            )
        payloads[m.topic].append(m.payload)
        received[m.topic].append(m.receive_ns)
    if topics is not None:
        missing = sorted(set(topics) - seen)
        if missing:
            raise InteropError(f"{path}: no messages on topic(s) {', '.join(missing)}")
    rec = Recording(str(path))
    for topic, kind in sorted(kinds.items()):
        try:
            batch, recv = batch_of_payloads(kind, payloads[topic], received[topic])
        except MessageError as err:
            raise InteropError(f"{path}: topic {topic!r}{err}") from err
        name = f.streams.get(topic) or stream_name(topic, kind)
        rec.streams[name] = batch
        rec.receive_stamps_ns[name] = recv
        if kind is MessageKind.RANGE:
            # and as the recording's ranges, which a Range sensor's replay binds by topic
            rec.ranges[topic] = _range_batch(
                batch, f.beacons.get(topic, {}), f"{path}: topic {topic!r}"
            )
    if ros:
        from vind.interop.rosbag import convert_ros2_payloads

        for topic, (type_name, raws, recvs) in sorted(ros.items()):
            convert_ros2_payloads(str(path), topic, type_name, raws, recvs, rec)
    if not rec.streams and not rec.gnss:
        what = f" ({f.truncated})" if f.truncated else ""
        raise InteropError(f"{path}: no Vind sensor messages in this MCAP file{what}")
    if not f.complete:
        # every command that reads it goes on with what there is (a killed recorder's file is
        # worth its complete chunks), but none may pass the part for the whole
        rec = dataclasses.replace(rec, incomplete=f.truncated or "no footer")
        spans = [b.stamps_ns[[0, -1]] for b in rec.streams.values() if len(b)]
        upto = (
            f", {(max(s[1] for s in spans) - min(s[0] for s in spans)) * 1e-9:.1f} s of data"
            if spans
            else ""
        )
        log.warning(
            "%s: incomplete recording (%s): read up to its last complete chunk%s",
            path,
            rec.incomplete,
            upto,
        )
    return rec


def _beacons_metadata(text: str, source: str) -> dict[int, tuple[float, ...]]:
    try:
        raw = json.loads(text)
        return {int(k): tuple(float(c) for c in v) for k, v in raw.items()}
    except (ValueError, TypeError, AttributeError) as err:
        raise InteropError(
            f"{source}: beacons metadata: expected {{id: [x, y(, z)]}}: {err}"
        ) from err


def _range_batch(
    batch: MessageBatch, surveyed: Mapping[int, tuple[float, ...]], source: str
) -> RangeBatch:
    """``Range`` messages as a :class:`RangeBatch`: the beacon positions the channel's
    metadata gives (2D ones included), else those the messages carry (the last one given)."""
    v = batch.values
    beacons: dict[int, tuple[float, ...]] = {}
    for row in v[np.all(np.isfinite(v[:, 2:5]), axis=1)]:
        beacons[int(row[1])] = (float(row[2]), float(row[3]), float(row[4]))
    beacons.update(surveyed)
    return RangeBatch.build(
        batch.stamps_ns,
        v[:, 0],
        batch.covariance[:, 0, 0],
        v[:, 1].astype(np.int64),  # Range's beacon id is an integer the message holds as a double
        beacons,
        frame_id=batch.frame_id,
        source=source,
    )


#: The readers of this module, for the registry (:mod:`vind.interop.readers`).
READERS = (
    ReaderSpec(
        "vind-mcap",
        "a Vind recording (.mcap, protobuf; vind record)",
        is_vind_mcap,
        read_mcap,
    ),
)
