"""``vind bridge json TOPIC... [--bind ENDPOINT]``: topics as single-frame JSON over ZeroMQ.

For MATLAB and GNU Octave (``pkg load zeromq``): see ``docs/interop-matlab.md`` and
``examples/matlab/``. The work is done by :func:`vind.node.json_bridge.run_json_bridge`.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from vind.cli.cmd_topic import add_common_options, open_session, positive

__all__ = ["add_json_kind"]

DEFAULT_BIND = "tcp://127.0.0.1:5560"


def add_json_kind(kinds: Any) -> None:
    """Add ``json`` to ``vind bridge``'s kinds (the parser lives in :mod:`vind.cli.cmd_bridge`)."""
    j = kinds.add_parser(
        "json",
        help="topics as single-frame JSON on a ZeroMQ PUB socket (MATLAB, Octave)",
        description="Subscribe to each TOPIC through the directory and republish every message "
        "as one frame of JSON on a PUB socket bound at --bind: "
        '{"topic":...,"type":...,"publisher":...,"seq":...,"stamp_s":...,"received_ns":...,'
        '"message":{...}}. Subscribe to one topic with the prefix {"topic":"NAME", '
        "(docs/interop-matlab.md).",
    )
    j.add_argument("topics", nargs="+", metavar="TOPIC", help="the topics to forward")
    j.add_argument(
        "--bind",
        default=DEFAULT_BIND,
        metavar="ENDPOINT",
        help=f"the PUB endpoint (default {DEFAULT_BIND}; port 0: any free port, printed)",
    )
    j.add_argument("--duration-s", type=float, help="stop after S seconds (default: Ctrl-C)")
    j.add_argument("-n", "--count", type=int, help="stop after N messages in all")
    j.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    add_common_options(j)
    j.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.errors import ConfigError
    from vind.node.json_bridge import run_json_bridge

    positive("--duration-s", args.duration_s)
    if args.count is not None and args.count < 1:
        raise ConfigError(f"-n: expected a number of messages ≥ 1, got {args.count}")

    def ready(endpoint: str) -> None:
        if not args.quiet:
            print(f"json bridge: {', '.join(args.topics)} -> {endpoint}", flush=True)

    with open_session(args) as session:
        try:
            stats = run_json_bridge(
                session,
                list(args.topics),
                args.bind,
                duration_s=args.duration_s,
                count=args.count,
                on_ready=ready,
            )
        except KeyboardInterrupt:
            return 0
    if not args.quiet:
        for t in args.topics:
            line = f"  {t}: {stats.forwarded.get(t, 0)} forwarded"
            if stats.rejected.get(t):
                line += f", {stats.rejected[t]} not decoded ({stats.last_error.get(t, '')})"
            print(line, file=sys.stdout)
    return 0
