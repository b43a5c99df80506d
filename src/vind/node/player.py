"""The player behind ``vind play``: republishes a Vind recording through the transport.

A node (registered at the directory like any other) publishes every recorded topic with its
recorded type, and sends each message when the wall clock reaches its recorded receive time
(scaled by ``rate``), so subscribers see the original timing. Payloads go out as recorded except
``header.seq``, which becomes the player's own sequence number on that topic: receivers check
that it equals the frame's and count gaps in it, and one player topic may merge several
recorded publishers. Stamps are left as recorded (the data's time of validity, not the time of
playing).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from vind.errors import ConfigError, InteropError, MessageError, ReceiveTimeout
from vind.interop.mcap_file import RecordedMessage, RecordingFile
from vind.msg import message_class
from vind.node.node import Node, NodeOptions
from vind.transport import Publisher

__all__ = ["PlayOptions", "PlaySummary", "Player"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class PlayOptions:
    """What ``vind play`` is told.

    Attributes:
        rate: speed factor (2: twice as fast).
        loop: start again at the end, until stopped.
        topics: only these topics (None: every topic of the file).
        start_s: skip the first seconds of the recording (by receive time).
        wait_s: wait up to this long for a subscriber of each topic before playing.
        name: the player's node name.
    """

    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] | None = None
    start_s: float = 0.0
    wait_s: float = 1.0
    name: str = "vind-play"

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise ConfigError(f"--rate: expected a positive factor, got {self.rate}")
        if not self.start_s >= 0:
            raise ConfigError(f"--start-s: expected ≥ 0 s, got {self.start_s}")
        if not self.wait_s >= 0:
            raise ConfigError(f"--wait-s: expected ≥ 0 s, got {self.wait_s}")


@dataclass(slots=True)
class PlaySummary:
    """What a player did: messages sent per topic, passes over the file, the largest lateness
    of a send against its due time [s]."""

    sent: dict[str, int] = field(default_factory=dict)
    passes: int = 0
    max_late_s: float = 0.0
    skipped: dict[str, int] = field(default_factory=dict)

    @property
    def messages(self) -> int:
        return sum(self.sent.values())


def _topics_of(path: Path) -> str:
    """The topics a recording holds that a player can send (protobuf ones), for a message."""
    topics = sorted({m.topic for m in RecordingFile(path).messages()})
    return ", ".join(topics) if topics else "no topic it can play"


class Player:
    """Republishes a recording (see the module). Use :meth:`run`.

    The constructor reads and checks the file; :meth:`run` starts the node.

    Raises:
        InteropError: the file is not a readable recording, or has none of ``topics``.
    """

    def __init__(
        self, path: str | Path, options: PlayOptions, node_options: NodeOptions | None = None
    ) -> None:
        self.path = Path(path)
        self.options = options
        file = RecordingFile(self.path)
        messages = list(file.messages(options.topics))
        if file.truncated:
            log.warning("%s: read up to where it ends early (%s)", self.path, file.truncated)
        if options.topics is not None:
            missing = sorted(set(options.topics) - {m.topic for m in messages})
            if missing:
                # a mistyped topic: name what the recording has to choose from
                raise InteropError(
                    f"{self.path}: no messages of {', '.join(missing)} to play; the recording "
                    f"has {_topics_of(self.path)}"
                )
        if not messages:
            raise InteropError(f"{self.path}: no messages to play")
        messages.sort(key=lambda m: m.receive_ns)
        first = messages[0].receive_ns
        start_ns = first + round(options.start_s * 1e9)
        self.messages: list[RecordedMessage] = [m for m in messages if m.receive_ns >= start_ns]
        if not self.messages:
            span = (messages[-1].receive_ns - first) * 1e-9
            raise InteropError(
                f"{self.path}: --start-s {options.start_s:g} is past the end ({span:.3f} s)"
            )
        types: dict[str, str] = {}
        for m in self.messages:
            if types.setdefault(m.topic, m.type_name) != m.type_name:
                raise InteropError(
                    f"{self.path}: topic {m.topic!r} carries {types[m.topic]} and {m.type_name}"
                )
        for t in types.values():
            try:
                message_class(t)
            except MessageError as err:
                raise InteropError(f"{self.path}: cannot play {t}: {err}") from err
        self.types = types
        self.node_options = node_options or NodeOptions()
        self._stop = threading.Event()
        self.summary = PlaySummary()

    def stop(self) -> None:
        self._stop.set()

    def run(
        self,
        on_progress: Callable[[PlaySummary], None] | None = None,
        *,
        node_options: NodeOptions | None = None,
    ) -> PlaySummary:
        """Play until the end (every pass with ``loop``) or :meth:`stop`; close the node.

        The node (``node_options``, default: those given to the constructor) starts here:
        the file's problems are found before any connection is made.
        """
        opts = self.options
        self.node = Node(opts.name, node_options or self.node_options)
        try:
            pubs: dict[str, Publisher] = {
                t: self.node.publisher(t, type_name) for t, type_name in sorted(self.types.items())
            }
            classes = {t: message_class(type_name) for t, type_name in self.types.items()}
            self._wait_for_subscribers(list(pubs.values()))
            self.node.start()
            t0_rec = self.messages[0].receive_ns
            rate = opts.rate
            sent = self.summary.sent
            next_progress = time.monotonic() + 1.0
            while not self._stop.is_set():
                start = time.monotonic()
                for m in self.messages:
                    due = start + (m.receive_ns - t0_rec) * 1e-9 / rate
                    left = due - time.monotonic()
                    if left > 0 and self._stop.wait(left):
                        break
                    msg = classes[m.topic]()
                    try:
                        msg.ParseFromString(m.payload)
                    except Exception:  # DecodeError of whichever protobuf backend
                        self.summary.skipped[m.topic] = self.summary.skipped.get(m.topic, 0) + 1
                        continue
                    pubs[m.topic].publish_raw(msg)
                    late = time.monotonic() - due
                    self.summary.max_late_s = max(self.summary.max_late_s, late)
                    sent[m.topic] = sent.get(m.topic, 0) + 1
                    if on_progress is not None and time.monotonic() >= next_progress:
                        on_progress(self.summary)
                        next_progress = time.monotonic() + 1.0
                else:
                    self.summary.passes += 1
                    if opts.loop:
                        continue
                break
            # let the last messages leave before the sockets close
            time.sleep(0.05)
        finally:
            self.node.close()
        return self.summary

    def _wait_for_subscribers(self, pubs: Sequence[Publisher]) -> None:
        # on this thread, before the node's loop starts: the loop runs registration and
        # look-ups, and a publisher's socket is read by one thread only
        if self.options.wait_s <= 0:
            return
        try:
            self.node.spin_until(
                lambda: all(p.subscriber_count() > 0 for p in pubs), timeout_s=self.options.wait_s
            )
        except ReceiveTimeout:
            idle = [p.topic for p in pubs if p.subscriber_count() == 0]
            log.warning(
                "no subscriber of %s after %g s; playing", ", ".join(idle), self.options.wait_s
            )
