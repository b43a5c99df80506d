"""``vind info FILE``: what a Vind MCAP recording holds: topics, types, counts, rates,
duration, and per publisher the sequence gaps and lost messages. A file without its summary
(a killed recorder's) is read as far as it goes. Light at import."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from vind.cli.cmd_topic import print_table

__all__ = ["register"]


def register(subparsers: Any) -> None:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "info",
        help="topics, types, counts, rates, gaps and losses of a recording (.mcap)",
        description="Summarise a Vind MCAP recording: per topic its type, message count and "
        "rate; per publisher the sequence gaps, lost messages and longest silence; the "
        "duration; whether the file was closed properly (a killed recorder's file is read up "
        "to its last complete chunk); what the recorder dropped.",
    )
    p.add_argument("file", type=Path, metavar="FILE", help="a Vind .mcap recording")
    p.add_argument("--json", action="store_true", help="one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import datetime

    from vind.interop.mcap_file import recording_info

    info = recording_info(args.file)
    if args.json:
        print(json.dumps(info.as_dict(), indent=2))
        return 0
    start = datetime.datetime.fromtimestamp(info.start_ns * 1e-9, tz=datetime.UTC)
    print(f"file:      {info.path}")
    print(f"written:   {info.library or '?'}")
    print(f"messages:  {info.messages}")
    print(f"duration:  {info.duration_s:.3f} s from {start.isoformat(timespec='milliseconds')}")
    if info.complete:
        print("state:     complete (summary and footer present)")
    else:
        why = info.truncated or "no footer"
        print(f"state:     INCOMPLETE, read up to the last complete record ({why})")
    print()
    print_table(
        ("topic", "type", "messages", "rate_hz", "lost"),
        [(t, ty, str(n), f"{r:.2f}", str(lost)) for t, ty, n, r, lost in info.topics()],
    )
    print()
    print_table(
        ("topic", "publisher", "instance", "messages", "rate_hz", "seq_gaps", "lost", "max_gap_s"),
        [
            (
                c.topic,
                c.publisher or "?",
                f"{c.instance:016x}",
                str(c.messages),
                f"{c.rate_hz:.2f}",
                str(c.seq_gaps),
                str(c.lost),
                f"{c.max_interval_s:.3f}",
            )
            for c in info.channels
        ],
    )
    rec = info.recorder
    if rec:
        dropped = rec.get("dropped") or {}
        lost = rec.get("lost") or {}
        print()
        print(
            f"recorder: {sum(dropped.values())} dropped (fell behind), "
            f"{sum(lost.values())} lost on the way (sequence gaps it saw)"
        )
        for t, n in sorted(dropped.items()):
            print(f"  dropped {n} on {t}")
        unserved = rec.get("no_publisher") or []
        if unserved:
            # topics named to vind record that nothing published: absent above, not empty
            print(f"  no publisher seen on {', '.join(unserved)}: nothing recorded from it")
    return 0
