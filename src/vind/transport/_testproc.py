"""Small processes for the integration tests, and a harness that runs them.

    python -m vind.transport._testproc pub --name cam --topic pose --directory tcp://...
    python -m vind.transport._testproc sub --name ekf --topic pose --directory tcp://...

Each prints JSON lines on stdout (``{"event": "ready", ...}``, then ``{"event": "stats", ...}``
every ``--report-s``) and stops cleanly on SIGTERM/SIGINT. :class:`Proc` starts one, reads its
lines in a thread and always kills it on exit. Not part of the public API.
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

__all__ = ["Proc", "main", "start_directory"]

Line = dict[str, Any]


class Proc:
    """A child process speaking JSON lines; a context manager that always kills it."""

    def __init__(self, args: Sequence[str], *, module: str = "vind.transport._testproc") -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.args = [sys.executable, "-m", module, *args]
        self.popen = subprocess.Popen(
            self.args,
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
                    f"{self.args[3:5]}: no matching line within {timeout_s} s; last {self.last}; "
                    f"exit code {self.popen.poll()}; stderr: {' | '.join(self.stderr[-8:])}"
                )
            try:
                line = self.lines.get(timeout=min(left, 0.1))
            except queue.Empty:
                if self.popen.poll() is not None and self.lines.empty():
                    time.sleep(0.05)
                    if self.lines.empty():
                        raise AssertionError(
                            f"{self.args[3:5]} exited with {self.popen.returncode}: "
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

    sub = node.subscribe(ns.topic, on_message, NodeStatus if big else MessageKind.POSE2D)
    raw = node.subscribe(ns.topic, on_raw) if not slow else None

    def report() -> None:
        st = sub.stats
        _emit(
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


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m vind.transport._testproc")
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
    ns = parser.parse_args(argv)
    import logging

    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    return _run_pub(ns) if ns.role == "pub" else _run_sub(ns)


if __name__ == "__main__":
    sys.exit(main())
