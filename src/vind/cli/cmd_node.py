"""``vind node list``: the registered nodes, with the health their ``NodeStatus`` reports.

Columns: name, host, pid, health (from the node's last status on ``/vind/status``; ``?`` when
none arrived within ``--status-wait-s``), the topics it publishes and subscribes to
(``/vind/status`` left out unless ``--all``). The work is done by :mod:`vind.transport.tools`;
light at import.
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
