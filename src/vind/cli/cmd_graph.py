"""``vind graph [--dot FILE]``: the nodes and topics of a running system.

Text: one line per topic, ``publishers -> topic [type] -> subscribers``, then the nodes without
topics. ``--dot FILE`` also writes Graphviz DOT (``-``: to stdout, instead of the text); render
it with ``dot -Tsvg FILE``. ``/vind/status`` (published by every node) is left out unless
``--all``. Light at import.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from vind.cli.cmd_topic import add_common_options, open_session

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``graph`` subcommand to ``vind``'s subparsers."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "graph",
        help="nodes and topics as text or Graphviz DOT",
        description="Show who publishes and subscribes what: as text, and as Graphviz DOT "
        "with --dot FILE.",
    )
    parser.add_argument(
        "--dot", metavar="FILE", default=None, help="write Graphviz DOT to FILE ('-': stdout)"
    )
    parser.add_argument("--all", action="store_true", help="include the /vind/status topic")
    add_common_options(parser)
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from vind.errors import VindError
    from vind.transport.inspection import graph_dot, graph_text

    with open_session(args) as session:
        graph = session.graph(include_status=args.all)
    if args.dot == "-":
        print(graph_dot(graph), end="")
        return 0
    print(graph_text(graph) or "no nodes")
    if args.dot is not None:
        path = Path(args.dot)
        try:
            path.write_text(graph_dot(graph))
        except OSError as err:
            raise VindError(f"--dot {path}: cannot write: {err.strerror or err}") from err
    return 0
