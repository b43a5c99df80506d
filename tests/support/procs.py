"""Small processes for the integration tests, and a harness that runs them.

    python tests/support/procs.py pub --name cam --topic pose --directory tcp://...
    python tests/support/procs.py sub --name ekf --topic pose --directory tcp://...

Each prints JSON lines on stdout (``{"event": "ready", ...}``, then ``{"event": "stats", ...}``
every ``--report-s``) and stops cleanly on SIGTERM/SIGINT. :class:`Proc` starts one, reads its
lines in a thread and always kills it on exit. A test harness, not part of the library: the
children run this file by its path, so they need nothing but ``vind`` on their path.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["LiveSystem", "Proc", "main", "start_directory"]

Line = dict[str, Any]


class Proc:
    """A child process speaking JSON lines; a context manager that always kills it."""

    def __init__(
        self,
        args: Sequence[str],
        *,
        module: str | None = None,
        prefix: Sequence[str] = (),
    ) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        # ``module`` None runs this file (the pub/sub processes below), else ``python -m module``
        launch = [str(Path(__file__).resolve())] if module is None else ["-m", module]
        self.args = [sys.executable, *launch, *args]
        #: the sub-command and its first option, to name the process in assertion messages
        self.label = list(args[:2])
        #: what runs: ``prefix`` (e.g. ``ip netns exec NS``, which execs, so the pid stays the
        #: Python process) then ``args``.
        self.command = [*prefix, *self.args]
        self.popen = subprocess.Popen(
            self.command,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        self.lines: queue.Queue[Line] = queue.Queue()
        self.last: Line = {}
        self.stderr: list[str] = []
        self._threads = [
            threading.Thread(target=self._read_out, daemon=True),
            threading.Thread(target=self._read_err, daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _read_out(self) -> None:
        assert self.popen.stdout is not None
        for text in self.popen.stdout:
            raw = text.strip()
            if not raw:
                continue
            try:
                line = json.loads(raw)
            except json.JSONDecodeError:
                line = {"event": "text", "text": raw}
            self.lines.put(line)

    def _read_err(self) -> None:
        assert self.popen.stderr is not None
        for raw in self.popen.stderr:
            self.stderr.append(raw.rstrip())

    @property
    def pid(self) -> int:
        return self.popen.pid

    def wait_for(self, predicate: Callable[[Line], bool], timeout_s: float = 10.0) -> Line:
        """The first line (from now on) for which ``predicate`` holds."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(
                    f"{self.label}: no matching line within {timeout_s} s; last {self.last}; "
                    f"exit code {self.popen.poll()}; stderr: {' | '.join(self.stderr[-8:])}"
                )
            try:
                line = self.lines.get(timeout=min(left, 0.1))
            except queue.Empty:
                if self.popen.poll() is not None and self.lines.empty():
                    time.sleep(0.05)
                    if self.lines.empty():
                        raise AssertionError(
                            f"{self.label} exited with {self.popen.returncode}: "
                            f"{' | '.join(self.stderr[-8:])}"
                        ) from None
                continue
            if line.get("event") == "stats":
                self.last = line
            if predicate(line):
                return line

    def fresh_stats(self, timeout_s: float = 10.0) -> Line:
        """A stats line printed after this call (older queued lines are skipped)."""
        while True:
            try:
                line = self.lines.get_nowait()
            except queue.Empty:
                break
            if line.get("event") == "stats":
                self.last = line
        return self.stats_where(lambda _ln: True, timeout_s)

    def stats_where(self, predicate: Callable[[Line], bool], timeout_s: float = 10.0) -> Line:
        return self.wait_for(lambda ln: ln.get("event") == "stats" and predicate(ln), timeout_s)

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(sig)

    def stop(self, timeout_s: float = 5.0) -> int:
        """SIGTERM, then SIGKILL after ``timeout_s``; returns the exit code."""
        self.kill(signal.SIGTERM)
        try:
            return self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.kill(signal.SIGKILL)
            return self.popen.wait(5.0)

    def close(self) -> None:
        if self.popen.poll() is None:
            self.popen.kill()
        self.popen.wait(5.0)
        for t in self._threads:
            t.join(2.0)

    def __enter__(self) -> Proc:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def start_directory(
    endpoint: str = "tcp://127.0.0.1:*", ttl_s: float = 1.5, extra: Sequence[str] = ()
) -> tuple[Proc, str]:
    """``vind directory`` in a child process; returns it and the endpoint it listens on."""
    proc = Proc(["directory", "--endpoint", endpoint, "--ttl-s", str(ttl_s), *extra], module="vind")
    try:
        line = proc.wait_for(lambda ln: ln.get("text", "").startswith("vind directory:"), 10)
    except BaseException:
        proc.close()
        raise
    return proc, str(line["text"].split()[2])


class LiveSystem:
    """A small running system inside this process, for the tools' tests.

    A directory and two nodes over tcp loopback (random ports), each node's loop in its own
    thread: ``cam`` publishes ``pose`` (Pose2D, stamped with the wall clock) at ``rate_hz`` from
    a thread of its own, and, with ``gap_every``, ``gappy`` (Pose2D) whose sequence skips one
    number after every ``gap_every`` messages (one message "lost" each time); ``ekf`` subscribes
    to ``pose`` and ``imu0`` (which nobody publishes). Every node publishes its status every
    ``status_period_s``. Returns once the directory lists them; :meth:`close` stops it all.
    """

    def __init__(
        self, rate_hz: float = 200.0, *, gap_every: int = 0, status_period_s: float = 0.2
    ) -> None:
        import numpy as np

        from vind.msg import MessageKind, encode, sensor_message
        from vind.node import InprocSystem
        from vind.transport import DirectoryClient, TransportOptions

        transport = TransportOptions(
            reconnect_ivl_s=0.05,
            reconnect_ivl_max_s=0.2,
            heartbeat_ivl_s=0.2,
            heartbeat_timeout_s=0.6,
            heartbeat_ttl_s=0.6,
        )
        self.system = InprocSystem(
            kind="tcp",
            ttl_s=1.5,
            refresh_s=0.2,
            status_period_s=status_period_s,
            transport=transport,
        )
        self.rate_hz = rate_hz
        self.sent = 0
        self.gaps = 0
        self._stop = threading.Event()
        try:
            cam, ekf = self.system.node("cam"), self.system.node("ekf")
            self.pose = cam.publisher("pose", MessageKind.POSE2D)
            self.gappy = cam.publisher("gappy", MessageKind.POSE2D) if gap_every else None
            self.ekf_pose = ekf.subscribe("pose", lambda _m: None, MessageKind.POSE2D)
            ekf.subscribe("imu0", lambda _m: None, MessageKind.ACCEL3D)
            self.system.start()
            self.endpoint = self.system.directory.endpoint
            cov = np.eye(3) * 0.01

            def publish() -> None:
                seq = 0
                period = 1.0 / rate_hz
                next_t = time.monotonic()
                while not self._stop.is_set():
                    m = sensor_message(
                        MessageKind.POSE2D,
                        time.time_ns(),
                        [1.0, 2.0, 0.5],
                        cov,
                        frame_id="odom",
                        source_id="cam",
                    )
                    self.pose.publish(m)
                    if self.gappy is not None:
                        self.gappy.publish_payload(encode(m.with_seq(seq)), seq)
                        seq += 1
                        if self.sent % gap_every == gap_every - 1:
                            seq += 1
                            self.gaps += 1
                    self.sent += 1
                    next_t += period
                    self._stop.wait(max(0.0, next_t - time.monotonic()))

            self._thread = threading.Thread(target=publish, name="live-publisher", daemon=True)
            self._thread.start()
            with DirectoryClient(self.endpoint) as client:
                deadline = time.monotonic() + 10.0
                while True:
                    nodes = {n.name: n for n in client.list_nodes()}
                    if {"cam", "ekf"} <= nodes.keys() and nodes["ekf"].subscriptions:
                        break
                    if time.monotonic() > deadline:
                        raise AssertionError(f"live system not registered: {sorted(nodes)}")
                    time.sleep(0.02)
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        self._stop.set()
        thread = getattr(self, "_thread", None)
        if thread is not None:
            thread.join(5.0)
        self.system.close()

    def __enter__(self) -> LiveSystem:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- the processes ----------------------------------------------------------------------------


def _emit(**fields: Any) -> None:
    print(json.dumps(fields), flush=True)


def _rss_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0  # pragma: no cover


def _options(ns: argparse.Namespace) -> Any:
    from vind.node import NodeOptions
    from vind.transport import DirectoryOptions, SecurityOptions, TransportOptions

    transport = TransportOptions(
        hwm=ns.hwm,
        bind_host=ns.bind_host,
        reconnect_ivl_s=0.05,
        reconnect_ivl_max_s=0.2,
        heartbeat_ivl_s=0.2,
        heartbeat_timeout_s=0.6,
        heartbeat_ttl_s=0.6,
    )
    directory = DirectoryOptions(
        endpoint=ns.directory or None,
        ttl_s=ns.ttl_s,
        refresh_s=ns.refresh_s,
        request_timeout_s=min(0.25, ns.refresh_s / 2),
        retries=1,
    )
    security = SecurityOptions(
        enabled=ns.keys_dir is not None,
        keys_dir=Path(ns.keys_dir or "keys"),
        topic_publishers={k: tuple(v) for k, v in json.loads(ns.publishers).items()},
        subscribers=tuple(ns.allow_subscribers) if ns.allow_subscribers else None,
    )
    return NodeOptions(
        transport=transport,
        directory=directory,
        security=security,
        status_period_s=ns.status_period_s,
    )


def _run_pub(ns: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from vind.msg import MessageKind, NodeStatus, sensor_message
    from vind.node import Node

    node = Node(ns.name, _options(ns))
    big = ns.payload_bytes > 0
    pub = node.publisher(ns.topic, NodeStatus if big else MessageKind.POSE2D)
    blob = "x" * ns.payload_bytes
    msg = sensor_message(MessageKind.POSE2D, 1, [1.0, 2.0, 0.1], np.eye(3) * 0.01)
    period = 1.0 / ns.rate if ns.rate > 0 else 0.0
    sent = 0

    def send_some() -> None:
        nonlocal sent
        burst = 1 if period else 200
        for _ in range(burst):
            if ns.count and sent >= ns.count:
                return
            if big:
                pub.publish_raw(NodeStatus(node=ns.name, last_error=blob))
            elif ns.stamp_now:  # CLOCK_MONOTONIC is one clock for the whole machine
                pub.publish(dataclasses.replace(msg, stamp_ns=time.monotonic_ns(), clock=1))
            else:
                pub.publish(msg)
            sent += 1

    def report() -> None:
        _emit(
            event="stats",
            sent=sent,
            rss_kb=_rss_kb(),
            registered=node.registered,
            subscribers=pub.subscriber_count(),
        )

    node.timer(period or 0.001, send_some)
    node.timer(ns.report_s, report)
    _emit(event="ready", endpoint=pub.endpoint, instance=node.instance, pid=os.getpid())
    sig = node.run_until_signal()
    _emit(event="stopped", signal=sig, sent=sent)
    return 0


def _run_sub(ns: argparse.Namespace) -> int:
    from vind.msg import MessageKind, NodeStatus
    from vind.node import Node

    node = Node(ns.name, _options(ns))
    instances: list[int] = []
    publishers: set[str] = set()
    slow = ns.slow_ms / 1000.0
    big = ns.payload_bytes > 0

    def on_message(m: Any) -> None:
        if slow:
            time.sleep(slow)

    def on_raw(raw: Any) -> None:
        publishers.add(raw.publisher)
        if raw.instance not in instances:
            instances.append(raw.instance)

    track = _Tracker() if ns.track else None
    sink = track.on_message if track is not None else on_message
    sub = node.subscribe(ns.topic, sink, NodeStatus if big else MessageKind.POSE2D)
    raw = node.subscribe(ns.topic, on_raw) if not slow else None
    if track is not None:
        node.timer(0.01, lambda: track.watch(sub.subscriber.sockets))

    def report() -> None:
        st = sub.stats
        _emit(
            **(track.report() if track is not None else {}),
            event="stats",
            received=st.messages,
            lost=st.lost,
            rejected_malformed=st.rejected_malformed,
            rejected_unauthorised=st.rejected_unauthorised,
            last_error=st.last_error,
            rss_kb=_rss_kb(),
            registered=node.registered,
            connected=sub.publishers,
            instances=instances,
            publishers=sorted(publishers),
            raw_received=raw.stats.messages if raw else 0,
            epoch=node.directory.epoch if node.directory else 0,
        )

    node.timer(ns.report_s, report)
    _emit(event="ready", pid=os.getpid(), instance=node.instance)
    sig = node.run_until_signal()
    _emit(event="stopped", signal=sig)
    return 0


class _Tracker:
    """``sub --track``: arrival gaps, latency of messages stamped by ``pub --stamp-now``, and
    the connection events of the subscriber's sockets (ZeroMQ socket monitors)."""

    GAP_S = 0.5  # an arrival gap longer than this is an outage
    STALE_S = 0.5  # a message older than this on arrival is stale

    def __init__(self) -> None:
        self.last_ns = 0
        self.last_seq = -1
        self.max_gap_s = 0.0
        self.gaps: list[dict[str, Any]] = []
        self.stale = 0
        self.latency_max_ms = 0.0  # since the previous report
        self.events: list[list[Any]] = []
        self._monitors: dict[Any, Any] = {}

    def on_message(self, m: Any) -> None:
        now = time.monotonic_ns()
        latency_s = (now - m.stamp_ns) / 1e9
        self.latency_max_ms = max(self.latency_max_ms, latency_s * 1e3)
        if latency_s > self.STALE_S:
            self.stale += 1
        if self.last_ns:
            gap_s = (now - self.last_ns) / 1e9
            self.max_gap_s = max(self.max_gap_s, gap_s)
            if gap_s > self.GAP_S:
                self.gaps.append(
                    {
                        "start_ns": self.last_ns,
                        "end_ns": now,
                        "seq_before": self.last_seq,
                        "seq_after": m.seq,
                        "first_latency_ms": latency_s * 1e3,
                        "after_max_latency_ms": latency_s * 1e3,
                        "after_count": 1,
                    }
                )
                del self.gaps[:-10]
        if self.gaps and now - self.gaps[-1]["end_ns"] < 1_000_000_000:
            g = self.gaps[-1]
            if now != g["end_ns"]:
                g["after_count"] += 1
                g["after_max_latency_ms"] = max(g["after_max_latency_ms"], latency_s * 1e3)
        self.last_ns = now
        self.last_seq = m.seq

    def watch(self, sockets: Sequence[Any]) -> None:
        import zmq
        from zmq.utils.monitor import recv_monitor_message

        for sock in sockets:
            if sock not in self._monitors:
                self._monitors[sock] = sock.get_monitor_socket(
                    zmq.EVENT_CONNECTED | zmq.EVENT_DISCONNECTED
                )
        for sock, mon in list(self._monitors.items()):
            while True:
                try:
                    ev = recv_monitor_message(mon, zmq.NOBLOCK)
                except zmq.Again:
                    break
                except zmq.ZMQError:
                    mon.close(0)
                    del self._monitors[sock]
                    break
                what = {zmq.EVENT_CONNECTED: "connected", zmq.EVENT_DISCONNECTED: "disconnected"}
                name = what.get(ev["event"])
                if name is not None:
                    self.events.append([time.monotonic_ns(), name])
                    del self.events[:-20]

    def report(self) -> dict[str, Any]:
        out = {
            "now_ns": time.monotonic_ns(),
            "last_arrival_ns": self.last_ns,
            "max_gap_s": self.max_gap_s,
            "gaps": self.gaps,
            "stale": self.stale,
            "latency_max_ms": self.latency_max_ms,
            "conn_events": self.events,
        }
        self.latency_max_ms = 0.0
        return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python tests/support/procs.py")
    parser.add_argument("role", choices=("pub", "sub"))
    parser.add_argument("--name", required=True)
    parser.add_argument("--topic", default="pose")
    parser.add_argument("--directory", default="")
    parser.add_argument("--ttl-s", type=float, default=1.5)
    parser.add_argument("--refresh-s", type=float, default=0.5)
    parser.add_argument("--rate", type=float, default=200.0, help="messages/s (0: flood)")
    parser.add_argument("--count", type=int, default=0)
    parser.add_argument("--payload-bytes", type=int, default=0, help=">0: NodeStatus this big")
    parser.add_argument("--hwm", type=int, default=1000)
    parser.add_argument("--slow-ms", type=float, default=0.0)
    parser.add_argument("--report-s", type=float, default=0.1)
    parser.add_argument("--status-period-s", type=float, default=0.5)
    parser.add_argument("--keys-dir", default=None)
    parser.add_argument("--publishers", default="{}", help="JSON: topic -> allowed node names")
    parser.add_argument("--allow-subscribers", nargs="*", default=None)
    parser.add_argument("--bind-host", default="127.0.0.1", help="publishers bind here")
    parser.add_argument(
        "--stamp-now", action="store_true", help="pub: stamp each message time.monotonic_ns()"
    )
    parser.add_argument(
        "--track", action="store_true", help="sub: arrival gaps, latency, connection events"
    )
    ns = parser.parse_args(argv)
    import logging

    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    return _run_pub(ns) if ns.role == "pub" else _run_sub(ns)


if __name__ == "__main__":
    sys.exit(main())
