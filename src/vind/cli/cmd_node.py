"""``vind node list`` and ``vind node info``: the registered nodes and what they report.

``list`` columns: name, host, pid, health (from the node's last status on ``/vind/status``; ``?``
when none arrived within ``--status-wait-s``), the topics it publishes and subscribes to
(``/vind/status`` left out unless ``--all``). ``info NAME``: one node in full — where it runs,
its registration (age, expiry, CURVE identity), each publication with its type and endpoint,
its subscriptions, and from its last status: health, uptime, last error and the counters of
every stream (messages, lost, rejected, rate). The work is done by
:mod:`vind.transport.inspection`; light at import.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from vind.cli.cmd_topic import add_common_options, open_session, print_table

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``node`` subcommand to ``vind``'s subparsers."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "node",
        help="list the nodes of a running system",
        description="List the nodes registered at the directory, with their health.",
    )
    actions = parser.add_subparsers(dest="node_action", metavar="ACTION")
    p = actions.add_parser(
        "list",
        help="name, host, pid, health and topics of every node",
        description="List every registered node: name, host, pid, health (from its NodeStatus "
        "on /vind/status), the topics it publishes and subscribes to.",
    )
    p.add_argument(
        "--status-wait-s",
        type=float,
        default=1.5,
        help="how long to listen for the nodes' status [s] (default: %(default)s)",
    )
    p.add_argument("--all", action="store_true", help="include the /vind/status topic")
    p.add_argument("--json", action="store_true", help="one JSON document")
    add_common_options(p)
    p.set_defaults(func=_list)

    p = actions.add_parser(
        "info",
        help="one node in full: registration, publications, subscriptions, stream counters",
        description="Show one registered node: host, pid, instance, its registration at the "
        "directory, what it publishes (type, endpoint) and subscribes to, and from its last "
        "NodeStatus its health, uptime, last error and per-stream counters.",
    )
    p.add_argument("name", metavar="NAME")
    p.add_argument(
        "--status-wait-s",
        type=float,
        default=1.5,
        help="how long to listen for the node's status [s] (default: %(default)s)",
    )
    p.add_argument("--json", action="store_true", help="one JSON document")
    add_common_options(p)
    p.set_defaults(func=_info)

    def _help(_: argparse.Namespace) -> int:
        parser.print_help()
        return 0

    parser.set_defaults(func=_help)


def _list(args: argparse.Namespace) -> int:
    if not args.status_wait_s >= 0:
        from vind.errors import ConfigError

        raise ConfigError(f"--status-wait-s: expected ≥ 0 s, got {args.status_wait_s}")
    with open_session(args) as session:
        nodes = session.nodes(status_wait_s=args.status_wait_s, include_status_topic=args.all)
    if args.json:
        print(json.dumps([n.as_dict() for n in nodes], indent=2))
        return 0
    if not nodes:
        print("no nodes")
        return 0
    header = ["NAME", "HOST", "PID", "HEALTH", "PUBLISHES", "SUBSCRIBES"]
    rows = [
        [
            n.name,
            n.host,
            str(n.pid),
            n.health,
            ", ".join(n.publishes) or "-",
            ", ".join(n.subscribes) or "-",
        ]
        for n in nodes
    ]
    if any(n.last_error for n in nodes):
        header.append("LAST ERROR")
        for row, n in zip(rows, nodes, strict=True):
            row.append(n.last_error[:80] or "-")
    print_table(header, rows)
    return 0


def _info(args: argparse.Namespace) -> int:
    import math

    from vind.errors import ConfigError

    if not args.status_wait_s >= 0:
        raise ConfigError(f"--status-wait-s: expected ≥ 0 s, got {args.status_wait_s}")
    with open_session(args) as session:
        entries = {e.name: e for e in session.node_entries()}
        entry = entries.get(args.name)
        if entry is None:
            known = ", ".join(sorted(entries)) or "none"
            raise ConfigError(f"no node {args.name!r} is registered; the nodes are: {known}")
        summary = next(
            n
            for n in session.nodes(status_wait_s=args.status_wait_s, include_status_topic=True)
            if n.name == args.name
        )
    if args.json:
        doc = summary.as_dict()
        doc["publications"] = [
            {"topic": p.topic, "type": p.message_type, "endpoint": p.endpoint}
            for p in entry.publications
        ]
        doc["registration"] = {
            "age_s": entry.age_s,
            "expires_in_s": entry.expires_in_s,
            "authenticated_as": entry.authenticated_as,
            "public_key": entry.public_key,
        }
        print(json.dumps(doc, indent=2))
        return 0
    uptime = "-" if math.isnan(summary.uptime_s) else f"{summary.uptime_s:.1f} s"
    print(f"node:        {entry.name}")
    print(f"host, pid:   {entry.host}, {entry.pid} (instance {entry.instance:016x})")
    print(f"security:    {'CURVE' if entry.secure else 'plain'}", end="")
    print(f" as {entry.authenticated_as}" if entry.authenticated_as else "")
    print(f"registered:  {entry.age_s:.1f} s ago, expires in {entry.expires_in_s:.1f} s")
    print(f"health:      {summary.health}" + ("" if summary.health != "?" else " (no status)"))
    print(f"uptime:      {uptime}")
    print(f"last error:  {summary.last_error or '-'}")
    refused = ", ".join(f"{reason} {n}" for reason, n in summary.rejected_by_reason)
    print(f"rejected:    {refused or '-'}")
    print("publishes:")
    if entry.publications:
        print_table(
            ["  TOPIC", "TYPE", "ENDPOINT"],
            [[f"  {p.topic}", p.message_type, p.endpoint] for p in entry.publications],
        )
    else:
        print("  -")
    print("subscribes:")
    print("".join(f"  {t}\n" for t in entry.subscriptions) or "  -\n", end="")
    if summary.streams:
        print("streams (from its last status):")
        print_table(
            ["  TOPIC", "DIR", "MESSAGES", "LOST", "REJECTED", "RATE_HZ"],
            [
                [f"  {t}", d, str(m), str(lost), str(rej), f"{rate:.1f}"]
                for t, d, m, lost, rej, rate in summary.streams
            ],
        )
    return 0
