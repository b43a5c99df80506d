"""``vind top``: a live view of a running system (nodes, topics, filters), attached through the
directory; ``q`` or Ctrl-C quits. The work is done by :mod:`vind.apps.top`."""

from __future__ import annotations

import argparse
from typing import Any

from vind.cli.cmd_topic import add_common_options, open_session, positive


def register(sub: Any) -> None:
    p = sub.add_parser(
        "top",
        help="live view of a running system: nodes, topics, filters (q quits)",
        description="Attach to a running system through its directory and show, updated live: "
        "every node with its health and last error; every topic with rate, jitter (std and "
        "largest arrival interval), delay (arrival minus stamp, for wall-clock stamps) and "
        "messages lost; every filter with its status by name, latest estimate ± 1σ and the NIS "
        "of its measurements. q or Ctrl-C quits. It only looks up: it does not register.",
    )
    p.add_argument(
        "--interval-s",
        type=float,
        default=1.0,
        help="redraw period [s]; with --once, how long to listen (default: %(default)s)",
    )
    p.add_argument("--once", action="store_true", help="listen, print one snapshot and exit")
    p.add_argument("--duration-s", type=float, help="quit after this long")
    add_common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vind.apps.top import run_top

    positive("--interval-s", args.interval_s)
    positive("--duration-s", args.duration_s)
    session = open_session(args)
    try:
        return run_top(
            session, once=args.once, interval_s=args.interval_s, duration_s=args.duration_s
        )
    finally:
        session.close()
