"""``vind bridge ros1 CONFIG`` / ``vind bridge ros2 CONFIG``: ROS topics in, Vind estimates out.

ROS 2 (:class:`Ros2Bridge`) runs in this process over DDS (Eclipse Cyclone DDS, ROS 2's wire
conventions: :mod:`vind.interop.ros2_dds`); its configuration has ``ros2: {domain_id: 0}``
instead of ``ros1``, and each entry may name ROS 2's QoS profile (``qos: sensor_data`` or
``default``). The rest of this text is about ROS 1.

The bridge is a Vind node (registered at the directory) plus a ROS 1 process
(:mod:`vind.node.ros1_process`, run by Debian's Python, where rospy lives), joined by two
ZeroMQ sockets on loopback carrying JSON. Messages from ROS are converted exactly as the bag
reader converts them (:func:`vind.interop.rosbag.recording_from_rows`: ROS's −1 "not given"
and all-zero "unknown covariance" conventions, quaternion order, frames) and published on the
Vind topics the configuration names; a filter's estimates are published back to ROS as
``nav_msgs/Odometry`` and, if asked, as a transform on ``/tf``.

The configuration (YAML; errors name file:line:col, the key and what was expected)::

    version: 1
    ros1:
      master_uri: http://localhost:11311   # default: $ROS_MASTER_URI, else this
      python: /usr/bin/python3             # the Python that has rospy
      node_name: vind_bridge
    to_vind:
      - ros_topic: /imu/data
        type: sensor_msgs/Imu
        streams: {gyro: imu/gyro, accel: imu/accel}
      - ros_topic: /odom
        type: nav_msgs/Odometry
        streams: {twist: wheel}
    to_ros:
      - estimate: ekf                       # the filter's Vind topic
        ros_topic: /vind/odometry
        tf: true
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zmq

from vind.config.source import Document, config_error, parse_text
from vind.config.text import KeyPath, show
from vind.errors import ConfigError, InteropError, MessageError, VindError
from vind.interop.ros_export import OdometryFields, odometry_from_estimate
from vind.interop.rosbag import ROS_CONVERSIONS, recording_from_rows, ros_type_name
from vind.msg import Estimate, EstimateData, MessageKind
from vind.node.handles import NodeOptions
from vind.node.node import Node
from vind.transport import Publisher, check_topic

__all__ = [
    "PART_KINDS",
    "BridgeConfig",
    "BridgeStats",
    "DelayStats",
    "Ros1Bridge",
    "Ros1Options",
    "Ros2Bridge",
    "Ros2Options",
    "ToRos",
    "ToVind",
    "load_bridge_config",
]

log = logging.getLogger(__name__)

#: The Vind message kind of each stream a ROS message gives (the bag reader's suffixes).
PART_KINDS: dict[str, MessageKind] = {
    "gyro": MessageKind.TWIST3D,
    "accel": MessageKind.ACCEL3D,
    "orientation": MessageKind.POSE3D,
    "pose": MessageKind.POSE3D,
    "twist": MessageKind.TWIST3D,
}
_PROCESS = Path(__file__).with_name("ros1_process.py")


@dataclass(frozen=True, slots=True)
class ToVind:
    """One ROS topic whose messages are published as Vind messages.

    Attributes:
        ros_topic: the ROS topic; ros_type: its type (``pkg/msg/Type``).
        streams: part of the message (``gyro``, ``twist``, …) -> Vind topic.
    """

    ros_topic: str
    ros_type: str
    streams: Mapping[str, str]
    queue_size: int = 100
    qos: str = "sensor_data"


@dataclass(frozen=True, slots=True)
class ToRos:
    """A filter's estimates (Vind topic ``estimate``) published as nav_msgs/Odometry."""

    estimate: str
    ros_topic: str
    tf: bool = False
    qos: str = "default"


@dataclass(frozen=True, slots=True)
class Ros1Options:
    master_uri: str | None = None
    python: str = "/usr/bin/python3"
    node_name: str = "vind_bridge"
    ready_timeout_s: float = 15.0


@dataclass(frozen=True, slots=True)
class Ros2Options:
    """ROS 2 over DDS: the domain (ROS 2's ``ROS_DOMAIN_ID``)."""

    domain_id: int = 0


@dataclass(frozen=True, slots=True)
class BridgeConfig:
    source: str
    ros1: Ros1Options
    to_vind: tuple[ToVind, ...]
    to_ros: tuple[ToRos, ...]
    ros2: Ros2Options = Ros2Options()


def _str(doc: Document, path: KeyPath, problems: list[str], default: str | None = None) -> str:
    value = doc.get(path, default)
    if not isinstance(value, str) or not value:
        problems.append(str(doc.problem(path, f"expected a non-empty string, got {show(value)}")))
        return ""
    return value


def _topic(doc: Document, path: KeyPath, problems: list[str]) -> str:
    value = _str(doc, path, problems)
    if value:
        try:
            check_topic(value)
        except VindError as err:
            problems.append(str(doc.problem(path, f"expected a Vind topic name: {err}")))
    return value


def _keys(doc: Document, path: KeyPath, allowed: tuple[str, ...], problems: list[str]) -> bool:
    value = doc.get(path)
    if not isinstance(value, dict):
        problems.append(str(doc.problem(path, f"expected a mapping, got {show(value)}")))
        return False
    for key in value:
        if key not in allowed:
            problems.append(
                str(
                    doc.problem(
                        (*path, key),
                        f"unknown key {key!r}; expected one of {', '.join(allowed)}",
                        at_key=True,
                    )
                )
            )
    return True


def _qos(doc: Document, path: KeyPath, default: str, problems: list[str]) -> str:
    """ROS 2's QoS profile of an entry (ROS 1 has none: ignored there)."""
    value = doc.get(path, default)
    if value not in ("sensor_data", "default"):
        problems.append(
            str(doc.problem(path, f"expected sensor_data or default, got {show(value)}"))
        )
        return default
    return str(value)


def load_bridge_config(path: str | Path) -> BridgeConfig:
    """Read and check a bridge configuration (see the module's docstring).

    Raises:
        ConfigError: every problem, each with file:line:col, the key and what was expected.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{p}: cannot read: {err.strerror or err}") from err
    doc, parsed = parse_text(text, str(p))
    problems = [str(x) for x in parsed]
    if problems:
        raise config_error(problems, "bridge configuration")
    if not _keys(doc, (), ("version", "ros1", "ros2", "to_vind", "to_ros"), problems):
        raise config_error(problems, "bridge configuration")
    if doc.get(("version",)) != 1:
        problems.append(
            str(doc.problem(("version",), f"expected 1, got {show(doc.get(('version',)))}"))
        )
    ros1 = Ros1Options()
    if doc.get(("ros1",)) is not None and _keys(
        doc, ("ros1",), ("master_uri", "python", "node_name", "ready_timeout_s"), problems
    ):
        r = doc.get(("ros1",))
        timeout = r.get("ready_timeout_s", 15.0)
        if isinstance(timeout, bool) or not isinstance(timeout, int | float) or timeout <= 0:
            problems.append(
                str(
                    doc.problem(
                        ("ros1", "ready_timeout_s"),
                        f"expected a positive number of seconds, got {show(timeout)}",
                    )
                )
            )
            timeout = 15.0
        ros1 = Ros1Options(
            _str(doc, ("ros1", "master_uri"), problems) if "master_uri" in r else None,
            _str(doc, ("ros1", "python"), problems, "/usr/bin/python3"),
            _str(doc, ("ros1", "node_name"), problems, "vind_bridge"),
            float(timeout),
        )
    ros2 = Ros2Options()
    if doc.get(("ros2",)) is not None and _keys(doc, ("ros2",), ("domain_id",), problems):
        domain = doc.get(("ros2", "domain_id"), 0)
        if isinstance(domain, bool) or not isinstance(domain, int) or not 0 <= domain <= 232:
            problems.append(
                str(
                    doc.problem(
                        ("ros2", "domain_id"), f"expected an integer 0-232, got {show(domain)}"
                    )
                )
            )
        else:
            ros2 = Ros2Options(domain)
    to_vind: list[ToVind] = []
    items = doc.get(("to_vind",), [])
    if not isinstance(items, list):
        problems.append(str(doc.problem(("to_vind",), f"expected a list, got {show(items)}")))
        items = []
    published: set[str] = set()
    for i, item in enumerate(items):
        at: KeyPath = ("to_vind", i)
        if not _keys(doc, at, ("ros_topic", "type", "streams", "queue_size", "qos"), problems):
            continue
        ros_topic = _str(doc, (*at, "ros_topic"), problems)
        type_name = _str(doc, (*at, "type"), problems)
        conv = ROS_CONVERSIONS.get(ros_type_name(type_name)) if type_name else None
        parts = tuple(s for s, _ in conv.streams) if conv is not None else ()
        if conv is None or parts == ("",):
            live = sorted(t for t, c in ROS_CONVERSIONS.items() if c.streams[0][0])
            if type_name:
                problems.append(
                    str(
                        doc.problem(
                            (*at, "type"),
                            f"expected a type the bridge converts ({', '.join(live)}), got "
                            f"{type_name!r}",
                        )
                    )
                )
            continue
        streams: dict[str, str] = {}
        if _keys(doc, (*at, "streams"), parts, problems):
            for part in item["streams"]:
                if part in parts:
                    topic = _topic(doc, (*at, "streams", part), problems)
                    if topic in published:
                        problems.append(
                            str(
                                doc.problem(
                                    (*at, "streams", part),
                                    f"expected each Vind topic once, got {topic!r} again",
                                )
                            )
                        )
                    published.add(topic)
                    streams[part] = topic
            if not item["streams"]:
                problems.append(
                    str(
                        doc.problem(
                            (*at, "streams"), f"expected at least one of {', '.join(parts)}"
                        )
                    )
                )
        queue_size = item.get("queue_size", 100)
        if isinstance(queue_size, bool) or not isinstance(queue_size, int) or queue_size < 1:
            problems.append(
                str(
                    doc.problem(
                        (*at, "queue_size"), f"expected an integer ≥ 1, got {show(queue_size)}"
                    )
                )
            )
            queue_size = 100
        qos = _qos(doc, (*at, "qos"), "sensor_data", problems)
        if ros_topic and conv is not None:
            to_vind.append(ToVind(ros_topic, conv.ros_type, streams, queue_size, qos))
    to_ros: list[ToRos] = []
    outs = doc.get(("to_ros",), [])
    if not isinstance(outs, list):
        problems.append(str(doc.problem(("to_ros",), f"expected a list, got {show(outs)}")))
        outs = []
    for i, item in enumerate(outs):
        at = ("to_ros", i)
        if not _keys(doc, at, ("estimate", "ros_topic", "tf", "qos"), problems):
            continue
        tf = item.get("tf", False)
        if not isinstance(tf, bool):
            problems.append(
                str(doc.problem((*at, "tf"), f"expected true or false, got {show(tf)}"))
            )
            tf = False
        to_ros.append(
            ToRos(
                _topic(doc, (*at, "estimate"), problems),
                _str(doc, (*at, "ros_topic"), problems),
                tf,
                _qos(doc, (*at, "qos"), "default", problems),
            )
        )
    if not to_vind and not to_ros and not problems:
        problems.append(str(doc.problem((), "expected at least one entry in to_vind or to_ros")))
    if problems:
        raise config_error(problems, "bridge configuration")
    return BridgeConfig(str(p), ros1, tuple(to_vind), tuple(to_ros), ros2)


@dataclass
class DelayStats:
    """Count, mean and largest of a delay [s], kept as sums (no history)."""

    count: int = 0
    total_s: float = 0.0
    max_s: float = 0.0

    def add(self, delay_s: float) -> None:
        self.count += 1
        self.total_s += delay_s
        self.max_s = max(self.max_s, delay_s)

    @property
    def mean_s(self) -> float:
        return self.total_s / self.count if self.count else float("nan")


@dataclass
class BridgeStats:
    """What a bridge did.

    Attributes:
        received: ROS topic -> messages received from ROS.
        published: Vind topic -> messages published.
        not_given: Vind topic -> messages whose part was not given (ROS's −1), not published.
        rejected: reason -> messages that could not be converted (logged with the reason).
        estimates: ROS topic -> estimates published to ROS.
        ros_delay: from a message's header stamp to its arrival at the ROS 1 side [s].
        bridge_delay: from there to its publication on the Vind side [s].
    """

    received: Counter[str] = field(default_factory=Counter)
    published: Counter[str] = field(default_factory=Counter)
    not_given: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)
    estimates: Counter[str] = field(default_factory=Counter)
    ros_delay: DelayStats = field(default_factory=DelayStats)
    bridge_delay: DelayStats = field(default_factory=DelayStats)


class _Bridge:
    """What both bridges share: the Vind node, the conversion of what comes from ROS, the
    estimates handed to the ROS side (:meth:`_send`), the statistics."""

    def __init__(self, config: BridgeConfig) -> None:
        self.config = config
        self.stats = BridgeStats()
        self._node: Node | None = None
        self._stop = threading.Event()
        self._pubs: dict[str, Publisher] = {}

    def _start_node(self, name: str, options: NodeOptions) -> None:
        node = self._node = Node(name, options)
        for t in self.config.to_vind:
            for part, topic in t.streams.items():
                self._pubs[topic] = node.publisher(topic, PART_KINDS[part])
        for i, out in enumerate(self.config.to_ros):
            node.subscribe(out.estimate, self._on_estimate(i, out), Estimate)
        node.start()

    def _send(self, i: int, out: ToRos, o: OdometryFields) -> bool:
        """Hand one estimate's odometry to the ROS side; False if it could not take it."""
        raise NotImplementedError

    def _on_estimate(self, i: int, out: ToRos) -> Callable[[EstimateData], None]:
        def send(est: EstimateData) -> None:
            o = odometry_from_estimate(est)
            if o is None:
                self.stats.rejected["estimate without a pose view"] += 1
                return
            if not self._send(i, out, o):
                self.stats.rejected["the ROS side is not keeping up (estimate dropped)"] += 1
                return
            self.stats.estimates[out.ros_topic] += 1

        return send

    def _on_ros(self, i: int, msgs: list[Mapping[str, Any]]) -> None:
        """Convert and publish what arrived from one ROS subscription.

        The messages waiting are converted as one batch (the conversion's cost is mostly per
        call, so a bridge that falls behind catches up instead of falling further behind); a
        batch that fails is converted message by message, so that only the bad ones are
        rejected.
        """
        t = self.config.to_vind[i]
        self.stats.received[t.ros_topic] += len(msgs)
        groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
        for m in msgs:  # a batch shares its frames
            groups.setdefault((str(m.get("frame", "")), str(m.get("child", ""))), []).append(m)
        for (frame, child), group in groups.items():
            try:
                self._publish_batch(t, group, frame, child)
            except (InteropError, MessageError, ValueError, KeyError, TypeError) as err:
                if len(group) == 1:
                    reason = f"{t.ros_topic}: {err}"
                    if self.stats.rejected[reason] == 0:
                        log.warning("rejected a message: %s", reason)
                    self.stats.rejected[reason] += 1
                    continue
                for m in group:
                    self._on_ros(i, [m])
                self.stats.received[t.ros_topic] -= len(group)  # counted again one by one

    def _publish_batch(
        self, t: ToVind, msgs: list[Mapping[str, Any]], frame: str, child: str
    ) -> None:
        stamps = [int(m["stamp_ns"]) for m in msgs]
        rec = recording_from_rows(
            t.ros_topic,
            t.ros_type,
            stamps,
            [m["body"] for m in msgs],
            frame,
            child,
            [int(m.get("status", 0)) for m in msgs],
        )
        for part, topic in t.streams.items():
            batch = rec.streams.get(f"{t.ros_topic}#{part}")
            if batch is None:
                self.stats.not_given[topic] += len(msgs)
                continue
            for k in range(len(batch)):
                if int(batch.mask[k]) == 0:
                    self.stats.not_given[topic] += 1
                    continue
                self._pubs[topic].publish(batch.message(k))
                self.stats.published[topic] += 1
        now_ns = time.time_ns()
        for m, stamp in zip(msgs, stamps, strict=True):
            recv_ns = int(m.get("recv_ns", now_ns))
            self.stats.ros_delay.add((recv_ns - stamp) * 1e-9)
            self.stats.bridge_delay.add((now_ns - recv_ns) * 1e-9)

    def stop(self) -> None:
        """Ask :meth:`run` to return (thread-safe and signal-safe)."""
        self._stop.set()

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._node is not None:
            self._node.close()
            self._node = None


class Ros1Bridge(_Bridge):
    """A running ROS 1 bridge: the Vind node and the ROS 1 process.

    Args:
        config: the bridge configuration.
        options: the Vind node's options (directory, security).
        name: the Vind node's name.

    Raises:
        InteropError: the ROS 1 side did not start (its own message, or no answer in time).
    """

    def __init__(
        self, config: BridgeConfig, options: NodeOptions, *, name: str = "vind-bridge-ros1"
    ) -> None:
        super().__init__(config)
        self._ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
        self._from_ros = self._ctx.socket(zmq.PULL)
        self._to_ros = self._ctx.socket(zmq.PUSH)
        for s in (self._from_ros, self._to_ros):
            s.setsockopt(zmq.LINGER, 0)
        # the PUSH socket is used by the node's thread only (estimate callbacks)
        self._to_ros.setsockopt(zmq.SNDHWM, 1000)
        from_port = self._from_ros.bind_to_random_port("tcp://127.0.0.1")
        to_port = self._to_ros.bind_to_random_port("tcp://127.0.0.1")
        self._proc: subprocess.Popen[str] | None = None
        try:
            self._start_ros(f"tcp://127.0.0.1:{from_port}", f"tcp://127.0.0.1:{to_port}")
            self._start_node(name, options)
        except BaseException:
            self.close()
            raise

    def _spec(self, to_vind: str, from_vind: str) -> dict[str, Any]:
        subscribe = []
        for t in self.config.to_vind:
            conv = ROS_CONVERSIONS[t.ros_type]
            subscribe.append(
                {
                    "topic": t.ros_topic,
                    "type": t.ros_type,
                    "body": list(conv.body),
                    "prefix": conv.ros1_prefix,
                    "queue_size": t.queue_size,
                }
            )
        publish = [{"topic": t.ros_topic, "tf": t.tf} for t in self.config.to_ros]
        return {
            "node_name": self.config.ros1.node_name,
            "to_vind": to_vind,
            "from_vind": from_vind,
            "subscribe": subscribe,
            "publish": publish,
        }

    def _start_ros(self, to_vind: str, from_vind: str) -> None:
        r = self.config.ros1
        env = dict(os.environ)
        if r.master_uri:
            env["ROS_MASTER_URI"] = r.master_uri
        env.setdefault("ROS_MASTER_URI", "http://localhost:11311")
        if "ROS_IP" not in env:
            # without it rospy advertises the machine's external name, which other nodes on
            # this machine may not resolve
            env.setdefault("ROS_HOSTNAME", "localhost")
        env.pop("PYTHONPATH", None)  # Debian's Python must not see the venv's packages
        spec = json.dumps(self._spec(to_vind, from_vind))
        try:
            self._proc = subprocess.Popen(
                [r.python, str(_PROCESS), spec],
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
        except OSError as err:
            raise InteropError(
                f"ros1.python: cannot start {r.python}: {err.strerror or err} (Debian's "
                "Python with rospy: apt-get install ros-core python3-rospy, or make deps-system)"
            ) from err
        deadline = time.monotonic() + r.ready_timeout_s
        while time.monotonic() < deadline:
            if self._from_ros.poll(100):
                m = json.loads(self._from_ros.recv())
                if m.get("op") == "ready":
                    return
                if m.get("op") == "error":
                    raise InteropError(f"ROS 1 side: {m.get('message')}")
            if self._proc.poll() is not None:
                raise InteropError(
                    f"ROS 1 side exited with code {self._proc.returncode}: {self._stderr_tail()}"
                )
        raise InteropError(
            f"ROS 1 side: not ready within {r.ready_timeout_s:g} s; is a ROS master running at "
            f"{env['ROS_MASTER_URI']}? ({self._stderr_tail() or 'no output'})"
        )

    def _stderr_tail(self) -> str:
        proc = self._proc
        if proc is None or proc.stderr is None:
            return ""
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        lines = proc.stderr.read().strip().splitlines()
        return " | ".join(lines[-3:])

    def _send(self, i: int, out: ToRos, o: OdometryFields) -> bool:
        # the PUSH socket is used by the node's thread only (estimate callbacks)
        try:
            self._to_ros.send_string(json.dumps({"op": "odom", "i": i, **o.as_dict()}), zmq.NOBLOCK)
        except zmq.Again:
            return False
        return True

    def run(self, duration_s: float | None = None) -> BridgeStats:
        """Bridge until :meth:`stop`, ``duration_s`` or the ROS 1 side's exit.

        Raises:
            InteropError: the ROS 1 side exited on its own.
        """
        end = None if duration_s is None else time.monotonic() + duration_s
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            if self._from_ros.poll(50):
                pending: dict[int, list[Mapping[str, Any]]] = {}
                for _ in range(2000):
                    try:
                        raw = self._from_ros.recv(zmq.NOBLOCK)
                    except zmq.Again:
                        break
                    try:
                        m = json.loads(raw)
                        if m.get("op") == "msg":
                            pending.setdefault(int(m["i"]), []).append(m)
                    except (ValueError, KeyError, TypeError, AttributeError) as err:
                        self.stats.rejected[f"malformed message from the ROS 1 side: {err}"] += 1
                for i, msgs in pending.items():
                    if 0 <= i < len(self.config.to_vind):
                        self._on_ros(i, msgs)
            elif self._proc is not None and self._proc.poll() is not None:
                raise InteropError(
                    f"ROS 1 side exited with code {self._proc.returncode}: {self._stderr_tail()}"
                )
        return self.stats

    def close(self) -> None:
        """Stop the ROS 1 process and the node; close the sockets."""
        super().close()
        if self._proc is not None and self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(5)
        if self._proc is not None and self._proc.stderr is not None:
            self._proc.stderr.close()
        self._from_ros.close(0)
        self._to_ros.close(0)
        self._ctx.term()


class Ros2Bridge(_Bridge):
    """A running ROS 2 bridge: the Vind node and a DDS participant speaking ROS 2's
    conventions (:mod:`vind.interop.ros2_dds`) on the configured domain, in this process.

    Topics from ROS are read with the entry's QoS profile (default: sensor data, best effort,
    which also matches reliable writers); odometry and ``/tf`` are written with ROS 2's default
    profile (reliable, keep last 10).

    Raises:
        InteropError: Cyclone DDS is missing (``pip install 'vind[ros2]'``) or the
            participant cannot be made.
    """

    def __init__(
        self, config: BridgeConfig, options: NodeOptions, *, name: str = "vind-bridge-ros2"
    ) -> None:
        super().__init__(config)
        try:
            from vind.interop.ros2_dds import Ros2Participant
        except ModuleNotFoundError as err:
            raise InteropError(
                f"vind bridge ros2 needs Eclipse Cyclone DDS ({err.name} is missing): "
                "pip install 'vind[ros2]'"
            ) from err
        self._dds = Ros2Participant(config.ros2.domain_id)
        self._readers = [
            self._dds.reader(t.ros_topic, t.ros_type, t.qos, t.queue_size)  # type: ignore[arg-type]
            for t in config.to_vind
        ]
        self._writers = [
            self._dds.writer(t.ros_topic, "nav_msgs/msg/Odometry", t.qos)  # type: ignore[arg-type]
            for t in config.to_ros
        ]
        self._tf = (
            self._dds.writer("/tf", "tf2_msgs/msg/TFMessage", "default", 100)
            if any(t.tf for t in config.to_ros)
            else None
        )
        try:
            self._start_node(name, options)
        except BaseException:
            self.close()
            raise

    def _send(self, i: int, out: ToRos, o: OdometryFields) -> bool:
        from vind.interop.ros2_dds import odometry_sample, tf_sample

        self._writers[i].write(odometry_sample(o))
        if out.tf and self._tf is not None:
            self._tf.write(tf_sample(o))
        return True

    def run(self, duration_s: float | None = None) -> BridgeStats:
        """Bridge until :meth:`stop` or ``duration_s``."""
        from vind.interop.ros2_dds import rows_from_samples

        wait = self._dds.waiter(self._readers) if self._readers else time.sleep
        end = None if duration_s is None else time.monotonic() + duration_s
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            wait(0.05)
            for i, (t, reader) in enumerate(zip(self.config.to_vind, self._readers, strict=True)):
                samples = reader.take(N=1000)
                if not samples:
                    continue
                recv_ns = time.time_ns()
                msgs: list[Mapping[str, Any]] = [
                    {
                        "stamp_ns": stamp,
                        "frame": frame,
                        "child": child,
                        "status": status,
                        "body": body,
                        "recv_ns": recv_ns,
                    }
                    for stamp, frame, child, status, body in rows_from_samples(t.ros_type, samples)
                ]
                self._on_ros(i, msgs)
        return self.stats

    def close(self) -> None:
        """Close the node and the participant."""
        super().close()
        dds = getattr(self, "_dds", None)
        if dds is not None:
            dds.participant = None  # Cyclone DDS deletes its entities with the participant
            self._dds = None  # type: ignore[assignment]
