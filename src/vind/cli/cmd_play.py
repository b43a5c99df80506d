"""``vind play FILE [--rate X] [--loop] [--topics ...] [--start-s S]``: republish a Vind
recording through the transport with its original timing (:mod:`vind.node.player`). Light at
import."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

from vind.cli.cmd_record import node_options
from vind.cli.cmd_topic import add_common_options, finite, print_table

__all__ = ["register"]


def register(subparsers: Any) -> None:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "play",
        help="republish a recording (.mcap) through the transport, with its timing",
        description="Republish a Vind MCAP recording through the transport as a node "
        "registered at the directory: every recorded topic with its type, each message at its "
        "recorded receive time (scaled by --rate). Stamps stay as recorded; header.seq "
        "becomes the player's own sequence.",
    )
    p.add_argument("file", type=Path, metavar="FILE", help="a Vind .mcap recording")
    # finite here (inf would be accepted as a factor); > 0 is PlayOptions' own check
    p.add_argument("--rate", type=finite, default=1.0, help="speed factor (default: 1)")
    p.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    p.add_argument("--start-s", type=finite, default=0.0, help="skip the recording's first seconds")
    p.add_argument(
        "--wait-s",
        type=finite,
        default=1.0,
        help="wait up to this long for a subscriber of each topic (default: %(default)s)",
    )
    p.add_argument("--name", default="vind-play", help="the player's node name")
    p.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    add_common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.node.player import Player, PlayOptions

    options = PlayOptions(
        rate=args.rate,
        loop=args.loop,
        topics=tuple(args.topics) if args.topics else None,
        start_s=args.start_s,
        wait_s=args.wait_s,
        name=args.name,
    )
    player = Player(args.file, options)  # the file's problems first, then the directory's
    node = node_options(args)

    def stop(_signum: int, _frame: object) -> None:
        player.stop()

    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        summary = player.run(node_options=node)
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    if not args.quiet:
        print_table(("topic", "sent"), [(t, str(n)) for t, n in sorted(summary.sent.items())])
        print(
            f"played {summary.messages} messages from {args.file} at {args.rate:g}x "
            f"({summary.passes} pass{'es' * (summary.passes != 1)}, "
            f"latest send {summary.max_late_s * 1e3:.1f} ms after its time)"
        )
    for t, n in sorted(summary.skipped.items()):
        print(f"vind: warning: {t}: {n} unparseable messages skipped", file=sys.stderr)
    return 0
