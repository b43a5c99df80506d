"""The JSON bridge: chosen topics of a running system republished as single-frame JSON over ZeroMQ.

For clients that have a ZeroMQ binding and a JSON parser but no protobuf: MATLAB (``jsondecode``
with a ZeroMQ package) and GNU Octave's ``zeromq`` package, whose receive is one frame at a time.
The bridge subscribes to each topic through the directory, as the ``vind topic`` tools do (any
message type, decoded with the schema the directory serves), and publishes each message on a
PUB socket it binds, as one frame of UTF-8 JSON:

    {"topic":"ekf","type":"vind.v1.Estimate","publisher":"ekf","seq":41,"stamp_s":12.34,
     "received_ns":...,"message":{...every field of the message...}}

``topic`` comes first and the separators are compact, so a client subscribes to one topic with
the byte prefix ``{"topic":"ekf",`` (the closing quote and comma keep ``ekf`` from matching
``ekf2``). ``stamp_s`` is the header's stamp in seconds, since a MATLAB double cannot hold epoch
nanoseconds exactly (``message.header.stamp_ns`` keeps them for clients that can). The message
is :func:`vind.transport.inspection.message_to_dict`'s: non-finite floats are the strings
``NaN``, ``Infinity``, ``-Infinity`` (JSON has no such numbers).

A message that does not decode is not forwarded: it is counted and logged with the reason, and
the bridge keeps running.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import zmq

from vind.errors import ConfigError, MessageError, TransportError
from vind.transport.inspection import ToolSession, TopicTap, message_to_dict, poll_taps

__all__ = ["JsonBridgeStats", "json_frame", "run_json_bridge"]

log = logging.getLogger(__name__)


@dataclass
class JsonBridgeStats:
    """What the bridge did.

    Attributes:
        endpoint: the PUB endpoint it bound (the port resolved if ``:0`` / ``*`` was asked).
        forwarded: messages published, per topic.
        rejected: messages that did not decode, per topic.
        last_error: the last decoding error, per topic.
    """

    endpoint: str = ""
    forwarded: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)
    last_error: dict[str, str] = field(default_factory=dict)

    @property
    def total(self) -> int:
        """Messages published in all."""
        return sum(self.forwarded.values())


def json_frame(
    topic: str,
    type_name: str,
    publisher: str,
    seq: int,
    received_ns: int,
    message: dict[str, object],
) -> bytes:
    """The bridge's frame for one decoded message (see the module docs)."""
    header = message.get("header")
    stamp_s = None
    if isinstance(header, dict) and isinstance(header.get("stamp_ns"), int):
        stamp_s = header["stamp_ns"] / 1e9
    doc = {
        "topic": topic,
        "type": type_name,
        "publisher": publisher,
        "seq": seq,
        "stamp_s": stamp_s,
        "received_ns": received_ns,
        "message": message,
    }
    return json.dumps(doc, separators=(",", ":"), allow_nan=False).encode()


def run_json_bridge(
    session: ToolSession,
    topics: Sequence[str],
    bind: str,
    *,
    duration_s: float | None = None,
    count: int | None = None,
    on_ready: Callable[[str], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> JsonBridgeStats:
    """Forward ``topics`` as JSON frames on a PUB socket bound at ``bind`` until stopped.

    Args:
        session: the directory session the topics are looked up through.
        topics: the topics to forward.
        bind: the PUB endpoint, e.g. ``tcp://127.0.0.1:5560`` (port 0 or ``*``: any free port).
        duration_s: stop after this long (``None``: until ``should_stop`` or an interrupt).
        count: stop after this many messages in all.
        on_ready: called with the bound endpoint once the socket is bound.
        should_stop: polled between receives.

    Returns:
        The counts (the endpoint, forwarded and rejected per topic).

    Raises:
        ConfigError: no topic, a repeated topic, or an endpoint that cannot be bound.
    """
    if not topics:
        raise ConfigError("json bridge: expected at least one topic to forward")
    if len(set(topics)) != len(topics):
        raise ConfigError(f"json bridge: a topic is named twice: {', '.join(topics)}")
    stats = JsonBridgeStats()
    pub = session.context.socket(zmq.PUB)
    pub.setsockopt(zmq.LINGER, 0)
    try:
        try:
            if bind.endswith(":0"):
                bind = bind[:-2] + ":*"
            pub.bind(bind)
        except zmq.ZMQError as err:
            raise ConfigError(f"json bridge: cannot bind {bind}: {err}") from err
        stats.endpoint = pub.getsockopt_string(zmq.LAST_ENDPOINT)
        taps: list[TopicTap] = []
        try:
            for t in topics:
                taps.append(session.tap(t))
                stats.forwarded[t] = 0
                stats.rejected[t] = 0
        except TransportError as err:
            raise ConfigError(f"json bridge: {err}") from err
        for tap in taps:
            tap.refresh()
        if on_ready is not None:
            on_ready(stats.endpoint)
        deadline = None if duration_s is None else time.monotonic() + duration_s
        while True:
            if should_stop is not None and should_stop():
                break
            if deadline is not None and time.monotonic() >= deadline:
                break
            if count is not None and stats.total >= count:
                break
            # one poll over every tap's sockets: arrivals are stamped when they arrive
            for tap, r in poll_taps(taps, 0.05):
                raw = r.message
                try:
                    d = message_to_dict(session.decode(raw))
                except MessageError as err:
                    stats.rejected[tap.topic] += 1
                    stats.last_error[tap.topic] = str(err)
                    log.warning("json bridge: %s: not forwarded: %s", tap.topic, err)
                    continue
                frame = json_frame(
                    raw.topic, raw.type_name, raw.publisher, raw.seq, r.received_ns, d
                )
                pub.send(frame, copy=False)
                stats.forwarded[tap.topic] += 1
                if count is not None and stats.total >= count:
                    break
        for tap in taps:
            tap.close()
    finally:
        pub.close(linger=0)
    return stats
