"""Entry point of the ``vind`` command.

Each subcommand lives in its own module ``vind.cli.cmd_<name>`` exposing
``register(subparsers) -> None``; the module must stay light at import (heavy imports go inside
the function that runs the command) so that ``vind --help`` is instant. A subcommand's handler is
stored as ``func`` in the parsed namespace and returns an exit code.

A :class:`~vind.errors.VindError` becomes one line ``vind: error: ...`` on stderr and exit code
1 (a :class:`~vind.errors.ConfigError` prints one line per problem); any other exception is a bug
and shows its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Callable, Sequence

from vind import __version__
from vind.errors import ConfigError, VindError

__all__ = ["SUBCOMMAND_MODULES", "build_parser", "main"]

#: Subcommand modules, in the order ``vind --help`` lists them. A module listed here that does
#: not exist yet is skipped, so the command grows with the project.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "demo",
    "run",
    "replay",
    "record",
    "play",
    "info",
    "convert",
    "calibrate",
    "config",
    "directory",
    "topic",
    "node",
    "bridge",
    "graph",
    "top",
    "viz",
    "report",
    "doctor",
    "keys",
    "msg",
    "plot",
    "evaluate",
    "export",
)

Handler = Callable[[argparse.Namespace], int]


def build_parser() -> argparse.ArgumentParser:
    """Build the full argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="vind",
        description="Vind: robot self-localization by multi-sensor fusion.",
    )
    parser.add_argument("--version", action="version", version=f"vind {__version__}")
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-v info, -vv debug)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(f"vind.cli.cmd_{name}")
        except ModuleNotFoundError as err:
            if err.name == f"vind.cli.cmd_{name}":
                continue
            raise
        module.register(sub)
    return parser


def _print_error(err: VindError) -> None:
    if isinstance(err, ConfigError) and len(err.problems) > 1:
        for line in err.problems:
            print(f"vind: error: {line}", file=sys.stderr)
        print(f"vind: {len(err.problems)} problems found", file=sys.stderr)
    else:
        print(f"vind: error: {err}", file=sys.stderr)


def _deepest_parser(
    parser: argparse.ArgumentParser, args: argparse.Namespace
) -> argparse.ArgumentParser:
    """The (sub)parser of the command ``args`` parsed: ``vind config check`` -> check's."""
    while True:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        chosen = getattr(args, subs[0].dest, None) if subs else None
        if chosen is None or chosen not in subs[0].choices:
            return parser
        parser = subs[0].choices[chosen]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``vind`` command; returns the process exit code."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        # argparse names an unknown option with the top-level usage; the command's own usage
        # shows the options the user meant (exits 2)
        _deepest_parser(parser, args).error(f"unrecognized arguments: {' '.join(extra)}")
    level = logging.WARNING - 10 * min(int(args.verbose), 2)
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    func: Handler | None = getattr(args, "func", None)
    if func is None:
        # no command is a usage error (exit 2, as argparse gives for a missing argument), so a
        # script that lost its command fails; vind --help is the way to ask for the help
        parser.print_help(sys.stderr)
        return 2
    try:
        return func(args)
    except VindError as err:
        _print_error(err)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
