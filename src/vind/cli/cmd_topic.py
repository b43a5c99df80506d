"""``vind topic``: look at the topics of a running system through the directory.

* ``vind topic list`` — every topic: type, publishers, subscribers.
* ``vind topic info TOPIC`` — type, publishers (host, pid, endpoint), subscribers, the fields of
  the type (from the schema the directory keeps).
* ``vind topic echo TOPIC [-n N] [--json]`` — decoded messages as text or JSON lines.
* ``vind topic hz TOPIC [--window N] [--duration-s S]`` — rate, interval min/max/std (jitter)
  and messages lost (sequence gaps), once per second.
* ``vind topic bw TOPIC`` — bytes/s and message sizes, once per second.
* ``vind topic pub TOPIC TYPE VALUE... [--variance V] [-n N] [--rate-hz R]`` — publish sensor
  messages from the command line, as a node registered at the directory.

Common options (also used by ``vind node`` and ``vind graph``): ``--directory`` (default
``$VIND_DIRECTORY``, else the default endpoint of ``DirectoryOptions``), ``--timeout-s``,
``--keys-dir`` / ``--key-name`` (secure mode; default ``$VIND_KEYS_DIR``). Without keys the tools
run in plain mode and say so on stderr. The work is done by :mod:`vind.transport.inspection`; this
module only parses and prints, and stays light at import.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vind.transport.inspection import BandwidthReport, RateReport, ToolSession

__all__ = [
    "add_common_options",
    "endpoint",
    "finite",
    "finite_between",
    "finite_positive",
    "open_session",
    "print_table",
    "register",
]

_KEYS_ENV = "VIND_KEYS_DIR"


def add_common_options(parser: argparse.ArgumentParser) -> None:
    """``--directory``, ``--timeout-s``, ``--keys-dir``, ``--key-name`` of every tool."""
    g = parser.add_argument_group("directory and security")
    g.add_argument(
        "--directory",
        metavar="ENDPOINT",
        type=endpoint,
        default=None,
        help="the directory, tcp://host:port (default: $VIND_DIRECTORY, else the "
        "DirectoryOptions default, tcp://127.0.0.1:5550)",
    )
    g.add_argument(
        "--timeout-s",
        type=float,
        default=2.0,
        help="how long to wait for the directory's answer [s] (default: %(default)s)",
    )
    g.add_argument(
        "--keys-dir",
        type=Path,
        default=None,
        help="CURVE keys folder: secure mode (default: $VIND_KEYS_DIR; none: plain mode)",
    )
    g.add_argument(
        "--key-name",
        default="vind-tool",
        help="the tool's key pair in the keys folder (default: %(default)s)",
    )


def open_session(args: argparse.Namespace) -> ToolSession:
    """A :class:`~vind.transport.inspection.ToolSession` from the common options; says when it runs
    in plain mode (one line on stderr) and checks that the directory answers."""
    from vind.errors import ConfigError
    from vind.transport import SecurityOptions
    from vind.transport.inspection import ToolSession

    if not args.timeout_s > 0:
        raise ConfigError(
            f"--timeout-s: expected a positive number of seconds, got {args.timeout_s}"
        )
    keys_dir = args.keys_dir or (Path(os.environ[_KEYS_ENV]) if os.environ.get(_KEYS_ENV) else None)
    security = None
    if keys_dir is not None:
        security = SecurityOptions(enabled=True, keys_dir=keys_dir, key_name=args.key_name)
    else:
        print(
            "vind: plain mode (no CURVE keys: --keys-dir or $VIND_KEYS_DIR): traffic is "
            "neither encrypted nor authenticated",
            file=sys.stderr,
        )
    session = ToolSession(
        args.directory, timeout_s=args.timeout_s, security=security, name=args.key_name
    )
    try:
        session.ping()
    except BaseException:
        session.close()
        raise
    return session


def print_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    """Columns aligned on the widest cell; the last column is not padded."""
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        cells = [str(c).ljust(w) for c, w in zip(r, widths, strict=True)]
        print("  ".join(cells).rstrip())


def positive(name: str, value: float | None, *, integer: bool = False) -> None:
    """A command-line number that must be finite and > 0 (None: not given): else a
    ``ConfigError`` naming the option."""
    from vind.errors import ConfigError

    if value is None:
        return
    if not value > 0 or not math.isfinite(value):
        what = "a positive integer" if integer else "a positive number"
        raise ConfigError(f"{name}: expected {what}, got {value}")


def finite(text: str) -> float:
    """An argparse ``type``: a finite number. ``float`` takes ``nan`` and ``inf``, which no
    option of Vind means (an offset, a rate, a size) and which fail later as a traceback; this
    makes them a usage error at parse time (exit 2)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def finite_positive(text: str) -> float:
    """An argparse ``type``: a finite number > 0 (a factor, a size)."""
    value = finite(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def finite_between(low: float, high: float) -> Callable[[str], float]:
    """An argparse ``type``: a finite number in [low, high] (a resolution: beyond a sane range
    the figure does not fit in memory)."""

    def parse(text: str) -> float:
        value = finite(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"expected a number from {low:g} to {high:g}, got {text!r}"
            )
        return value

    parse.__name__ = "number"  # argparse names the type in "invalid number value"
    return parse


def endpoint(text: str) -> str:
    """An argparse ``type``: a directory endpoint, checked as ``DirectoryOptions`` checks it,
    so a malformed ``--directory`` is a usage error of every tool rather than a traceback from
    wherever the options are built."""
    from vind.transport.options import check_endpoint

    try:
        return check_endpoint(text, "")
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def register(subparsers: Any) -> None:
    """Add the ``topic`` subcommand to ``vind``'s subparsers."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "topic",
        help="list, inspect, echo and measure topics",
        description="Look at the topics of a running system: who publishes and subscribes "
        "what, the messages (decoded with the directory's schemas), their rate, jitter, loss "
        "and bandwidth.",
    )
    actions = parser.add_subparsers(dest="topic_action", metavar="ACTION")

    p = actions.add_parser("list", help="every topic: type, publishers, subscribers")
    p.add_argument("--json", action="store_true", help="one JSON document")
    add_common_options(p)
    p.set_defaults(func=_list)

    p = actions.add_parser(
        "info", help="type, publishers with endpoints, subscribers, fields of a topic"
    )
    p.add_argument("topic", metavar="TOPIC")
    p.add_argument("--json", action="store_true", help="one JSON document")
    add_common_options(p)
    p.set_defaults(func=_info)

    p = actions.add_parser(
        "echo",
        help="print the messages of a topic",
        description="Print the messages of a topic, decoded with the schema the directory "
        "keeps, until -n messages, --duration-s or Ctrl-C.",
    )
    p.add_argument("topic", metavar="TOPIC")
    p.add_argument("-n", "--count", type=int, default=0, help="stop after N messages")
    p.add_argument("--json", action="store_true", help="one JSON object per message and line")
    p.add_argument("--duration-s", type=float, default=None, help="stop after S seconds")
    add_common_options(p)
    p.set_defaults(func=_echo)

    p = actions.add_parser(
        "hz",
        help="rate, jitter and loss of a topic",
        description="Measure a topic's rate, the min/max/std of its arrival intervals "
        "(jitter) over the last --window intervals, and the messages lost (gaps in the "
        "publishers' sequence numbers); prints once per second until --duration-s or Ctrl-C.",
    )
    p.add_argument("topic", metavar="TOPIC")
    p.add_argument("--window", type=int, default=1000, help="intervals (default: %(default)s)")
    p.add_argument("--duration-s", type=float, default=None, help="stop after S seconds")
    p.add_argument("--json", action="store_true", help="one JSON object per report")
    add_common_options(p)
    p.set_defaults(func=_hz)

    p = actions.add_parser(
        "bw",
        help="bandwidth of a topic",
        description="Measure a topic's bytes/s and message sizes (all four frames) over the "
        "last --window messages; prints once per second until --duration-s or Ctrl-C.",
    )
    p.add_argument("topic", metavar="TOPIC")
    p.add_argument("--window", type=int, default=1000, help="messages (default: %(default)s)")
    p.add_argument("--duration-s", type=float, default=None, help="stop after S seconds")
    p.add_argument("--json", action="store_true", help="one JSON object per report")
    add_common_options(p)
    p.set_defaults(func=_bw)

    p = actions.add_parser(
        "pub",
        help="publish sensor messages on a topic from the command line",
        description="Publish a sensor message (Pose2D, Pose3D, Twist2D, Twist3D, Accel2D, "
        "Accel3D) on a topic, registered at the directory like any node: once (default), "
        "--count times or until Ctrl-C (--count 0) at --rate-hz, stamped with the wall clock. "
        "Values in the message's order (Pose3D: x y z qw qx qy qz).",
    )
    p.add_argument("topic", metavar="TOPIC")
    p.add_argument("type", metavar="TYPE", help="message type, e.g. Pose2D")
    p.add_argument("values", metavar="VALUE", type=float, nargs="+", help="the values")
    noise = p.add_mutually_exclusive_group()
    noise.add_argument("--variance", type=float, default=None, help="one variance for all")
    noise.add_argument(
        "--covariance-diagonal", type=float, nargs="+", default=None, metavar="V",
        help="the covariance's diagonal (default: --variance 0.01)",
    )  # fmt: skip
    p.add_argument("--frame-id", default="", help="header frame id")
    p.add_argument("--source-id", default="", help="header source id")
    p.add_argument("--rate-hz", type=float, default=1.0, help="rate (default: %(default)s)")
    p.add_argument(
        "-n", "--count", type=int, default=1,
        help="messages to publish, 0 = until Ctrl-C (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--wait-s", type=float, default=2.0,
        help="wait this long for a first subscriber before publishing (default: %(default)s)",
    )  # fmt: skip
    p.add_argument("--name", default="vind-topic-pub", help="node name (default: %(default)s)")
    add_common_options(p)
    p.set_defaults(func=_pub)

    def _help(_: argparse.Namespace) -> int:
        parser.print_help()
        return 0

    parser.set_defaults(func=_help)


# --- list and info ----------------------------------------------------------------------------


def _list(args: argparse.Namespace) -> int:
    with open_session(args) as session:
        topics = session.topics()
    if args.json:
        doc = [
            {
                "topic": t.topic,
                "type": t.message_type,
                "publishers": [p.node for p in t.publishers],
                "subscribers": list(t.subscribers),
            }
            for t in topics
        ]
        print(json.dumps(doc, indent=2))
        return 0
    if not topics:
        print("no topics")
        return 0
    rows = [
        (
            t.topic,
            t.message_type or "?",
            ", ".join(sorted({p.node for p in t.publishers})) or "-",
            ", ".join(t.subscribers) or "-",
        )
        for t in topics
    ]
    print_table(("TOPIC", "TYPE", "PUBLISHERS", "SUBSCRIBERS"), rows)
    return 0


def _info(args: argparse.Namespace) -> int:
    with open_session(args) as session:
        info = session.topic_info(args.topic)
    if args.json:
        print(json.dumps(info.as_dict(), indent=2))
        return 0
    print(f"topic: {info.topic}")
    print(f"type: {info.message_type or '? (no publisher)'}")
    print(f"publishers: {len(info.publishers)}")
    for p in info.publishers:
        mode = "CURVE" if p.secure else "plain"
        print(f"  {p.node}  host {p.host}  pid {p.pid}  {p.endpoint}  {mode}")
    print(f"subscribers: {len(info.subscribers)}")
    for s in info.subscribers:
        print(f"  {s}")
    if info.fields:
        print(f"fields of {info.message_type}:")
        for f in info.fields:
            print(f"  {f}")
    elif info.message_type:
        print("fields: ? (the directory holds no schema of this type)")
    return 0


# --- streaming tools --------------------------------------------------------------------------


class _Deadline:
    def __init__(self, duration_s: float | None) -> None:
        self.end = math.inf if duration_s is None else time.monotonic() + duration_s

    def left(self) -> float:
        return self.end - time.monotonic()


def _warn_waiting(topic: str, n: int) -> None:
    if n == 0:
        print(f"vind: waiting for publishers of {topic!r}", file=sys.stderr)


def _echo(args: argparse.Namespace) -> int:
    from vind.errors import MessageError, ReceiveTimeout
    from vind.transport.inspection import format_message, message_to_dict

    positive("--duration-s", args.duration_s)
    if args.count < 0:
        from vind.errors import ConfigError

        raise ConfigError(f"-n: expected a number of messages ≥ 0, got {args.count}")
    shown = 0
    last_warning = -math.inf
    with open_session(args) as session, session.tap(args.topic) as tap:
        _warn_waiting(args.topic, tap.refresh())
        deadline = _Deadline(args.duration_s)
        try:
            while not (args.count and shown >= args.count):
                left = deadline.left()
                if left <= 0:
                    break
                for r in tap.poll(min(left, 0.2)):
                    raw = r.message
                    try:
                        msg = session.decode(raw)
                    except MessageError as err:
                        now = time.monotonic()
                        if now - last_warning > 5.0:
                            last_warning = now
                            print(f"vind: warning: {args.topic}: {err}", file=sys.stderr)
                        continue
                    if args.json:
                        line = {
                            "topic": raw.topic,
                            "type": raw.type_name,
                            "publisher": raw.publisher,
                            "seq": raw.seq,
                            "received_ns": r.received_ns,
                            "message": message_to_dict(msg),
                        }
                        print(json.dumps(line), flush=True)
                    else:
                        print(format_message(msg))
                        print("---", flush=True)
                    shown += 1
                    if args.count and shown >= args.count:
                        break
        except KeyboardInterrupt:
            return 0
    if args.count and shown < args.count:
        raise ReceiveTimeout(
            f"topic {args.topic!r}: {shown} of {args.count} messages within {args.duration_s:g} s"
        )
    return 0


def _format_rate(topic: str, r: RateReport) -> str:
    ms = 1e3
    pct = 100.0 * r.loss_ratio
    return (
        f"{topic}: rate {r.rate_hz:.2f} Hz  interval min {r.min_s * ms:.2f} ms  "
        f"max {r.max_s * ms:.2f} ms  std {r.std_s * ms:.2f} ms  (window {r.intervals})  "
        f"lost {r.lost} of {r.received + r.lost} ({pct:.1f}%)"
    )


def _human_bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if abs(n) < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.2f} {unit}"
        n /= 1000.0
    return f"{n:.2f} GB"  # pragma: no cover


def _format_bw(topic: str, b: BandwidthReport) -> str:
    return (
        f"{topic}: {_human_bytes(b.bytes_per_s)}/s  mean {_human_bytes(b.mean_bytes)}  "
        f"min {_human_bytes(b.min_bytes)}  max {_human_bytes(b.max_bytes)}  "
        f"(window {b.messages} messages)"
    )


def _measure(args: argparse.Namespace, *, bandwidth: bool) -> int:
    from vind.transport.inspection import BandwidthMonitor, RateMonitor

    positive("--duration-s", args.duration_s)
    positive("--window", args.window, integer=True)
    rate = RateMonitor(args.window)
    bw = BandwidthMonitor(args.window)
    with open_session(args) as session, session.tap(args.topic) as tap:
        _warn_waiting(args.topic, tap.refresh())
        deadline = _Deadline(args.duration_s)
        next_report = time.monotonic() + 1.0

        def report(final: bool = False) -> None:
            rep: Any = bw.report() if bandwidth else rate.report()
            if final:  # the last partial second, if anything arrived in it
                if rep is not None and rep.new > 0:
                    report_line(rep)
                return
            if rep is None:
                print(f"{args.topic}: no messages yet", flush=True)
            elif rep.new == 0:
                print(f"{args.topic}: no new messages", flush=True)
            else:
                report_line(rep)

        def report_line(rep: Any) -> None:
            if args.json:
                doc = {"topic": args.topic, **rep.as_dict()}
                print(json.dumps(doc), flush=True)
            elif bandwidth:
                print(_format_bw(args.topic, rep), flush=True)
            else:
                print(_format_rate(args.topic, rep), flush=True)

        try:
            while True:
                now = time.monotonic()
                if deadline.left() <= 0:
                    break
                if now >= next_report:
                    report()
                    next_report = max(next_report + 1.0, now + 0.5)
                wait = min(next_report - now, deadline.left())
                for r in tap.poll(max(0.0, wait)):
                    rate.add_raw(r.received_ns, r.message)
                    bw.add(r.received_ns, r.size_bytes)
        except KeyboardInterrupt:
            pass
        report(final=True)
    return 0


def _hz(args: argparse.Namespace) -> int:
    return _measure(args, bandwidth=False)


def _bw(args: argparse.Namespace) -> int:
    return _measure(args, bandwidth=True)


# --- pub --------------------------------------------------------------------------------------


def _pub(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from vind.errors import ConfigError, DirectoryError, ReceiveTimeout
    from vind.msg import KIND_SPECS, MessageKind, sensor_message
    from vind.node import Node, NodeOptions
    from vind.transport import DirectoryOptions, SecurityOptions
    from vind.transport.inspection import default_directory

    kinds = {k.value.lower(): k for k in MessageKind}
    kind = kinds.get(str(args.type).lower())
    if kind is None:
        raise ConfigError(
            f"TYPE: expected one of {', '.join(k.value for k in MessageKind)}, got {args.type!r}"
        )
    positive("--rate-hz", args.rate_hz)
    positive("--timeout-s", args.timeout_s)
    if args.count < 0:
        raise ConfigError(f"--count: expected ≥ 0 (0: until Ctrl-C), got {args.count}")
    if args.wait_s < 0:
        raise ConfigError(f"--wait-s: expected ≥ 0 s, got {args.wait_s}")
    spec = KIND_SPECS[kind]
    if args.covariance_diagonal is not None:
        diagonal = list(args.covariance_diagonal)
        if len(diagonal) != spec.dim:
            raise ConfigError(
                f"--covariance-diagonal: {kind.value} has {spec.dim} components "
                f"({', '.join(spec.components)}), got {len(diagonal)} values"
            )
    else:
        diagonal = [0.01 if args.variance is None else args.variance] * spec.dim
    # validated now (MessageError names the field), stamped again at each publish
    template = sensor_message(
        kind, 0, args.values, np.diag(diagonal), frame_id=args.frame_id, source_id=args.source_id
    )
    keys_dir = args.keys_dir or (Path(os.environ[_KEYS_ENV]) if os.environ.get(_KEYS_ENV) else None)
    security = SecurityOptions()
    if keys_dir is not None:
        security = SecurityOptions(enabled=True, keys_dir=keys_dir, key_name=args.key_name)
    else:
        print(
            "vind: plain mode (no CURVE keys: --keys-dir or $VIND_KEYS_DIR): traffic is "
            "neither encrypted nor authenticated",
            file=sys.stderr,
        )
    directory = DirectoryOptions(
        endpoint=args.directory or default_directory(), request_timeout_s=args.timeout_s
    )
    node = Node(args.name, NodeOptions(directory=directory, security=security, status_period_s=0))
    try:
        pub = node.publisher(args.topic, kind)
        # a publisher nobody can find sends into the void: without the directory's answer
        # there is no subscriber to reach, so say so instead of counting messages sent
        try:
            node.spin_until(lambda: node.registered, timeout_s=args.timeout_s)
        except ReceiveTimeout:
            raise DirectoryError(
                f"directory {directory.endpoint}: no answer within {args.timeout_s:g} s; "
                "nothing published (start one with `vind directory` or `vind run`, or give "
                "--directory)"
            ) from None
        if args.wait_s > 0:
            try:
                node.spin_until(lambda: pub.subscriber_count() > 0, timeout_s=args.wait_s)
            except ReceiveTimeout:
                print(
                    f"vind: no subscriber of {args.topic!r} after {args.wait_s:g} s; publishing",
                    file=sys.stderr,
                )
        period_s = 1.0 / args.rate_hz
        sent = 0
        next_s = time.monotonic()
        try:
            while args.count == 0 or sent < args.count:
                pub.publish(dataclasses.replace(template, stamp_ns=node.clock.now_ns()))
                sent += 1
                next_s += period_s
                while (left := next_s - time.monotonic()) > 0:
                    node.spin_once(min(left, 0.1))
            node.spin_once(0.05)  # let the last message leave before the sockets close
        except KeyboardInterrupt:
            pass
        print(f"published {sent} {kind.value} message{'s' * (sent != 1)} on {args.topic!r}")
    finally:
        node.close()
    return 0
