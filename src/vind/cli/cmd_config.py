"""``vind config``: check configuration files and show the options or a resolved file.

* ``vind config check FILE...`` prints ``FILE: ok (N sensors, M filters)`` per valid file, and
  every problem of every file (``vind: error: file:line:col: key.path: ...``, exit code 1):
  the schema's and cross-checks' problems, then whether it can run here (driver kinds, their
  options, and, without ``--offline``, their devices, files and programs).
* ``vind config show`` lists every option with type, default and doc (``--format yaml``: a
  commented full example; ``--format markdown``: a table).
* ``vind config show FILE`` prints the resolved configuration (bases merged, defaults filled).

Light at import: :mod:`vind.config` is imported when a command runs.
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``config`` subcommand to ``vind``'s subparsers."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "config",
        help="check configuration files, list the options",
        description="Check Vind configuration files and show the options or a resolved file.",
    )
    actions = parser.add_subparsers(dest="config_action", metavar="ACTION")
    check = actions.add_parser(
        "check",
        help="validate files; print every problem with file:line:col",
        description="Validate configuration files (with their bases) and whether they can run "
        "on this machine: driver kinds and options, and (without --offline) their devices and "
        "programs; print every problem.",
    )
    check.add_argument("files", nargs="+", metavar="FILE", help="configuration file(s)")
    check.add_argument(
        "--offline",
        action="store_true",
        help="skip the checks of this machine's devices, files and programs (check a robot's "
        "configuration on another computer); driver kinds and options are still checked",
    )
    check.set_defaults(func=_check)
    show = actions.add_parser(
        "show",
        help="list every option, or print a resolved file",
        description="Without FILE: every option with type, default and doc. With FILE: the "
        "configuration resolved (bases merged, defaults filled in).",
    )
    show.add_argument("file", nargs="?", metavar="FILE", help="configuration file to resolve")
    show.add_argument(
        "--format",
        choices=("text", "yaml", "markdown"),
        default=None,
        help="text (option list; default without FILE), yaml (commented example, or the "
        "resolved FILE; default with FILE), markdown (option table)",
    )
    show.set_defaults(func=_show)

    def _help(_: argparse.Namespace) -> int:
        parser.print_help()
        return 0

    parser.set_defaults(func=_help)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _check(args: argparse.Namespace) -> int:
    from vind.config.loader import config_document, try_load_config
    from vind.config.source import config_error, sort_problems
    from vind.node.drivers import check_drivers

    problems: list[str] = []
    for file in args.files:
        config, lines = try_load_config(file)
        if config is not None:
            # can it run here: drivers that exist, their options, their devices
            found = check_drivers(config, offline=args.offline)
            if found:
                doc = config_document(file)
                at = [doc.problem(path, message) for path, message in found]
                problems.extend(str(p) for p in sort_problems(doc, at))
                continue
            sensors = _plural(len(config.sensor_names), "sensor")
            filters = _plural(len(config.filter_names), "filter")
            print(f"{file}: ok ({sensors}, {filters})", flush=True)
        problems.extend(lines)
    if problems:
        raise config_error(problems)
    return 0


def _show(args: argparse.Namespace) -> int:
    from vind.config.loader import resolve_config
    from vind.config.options import dump_yaml, example_yaml, flat_lines, format_options
    from vind.config.source import config_error

    fmt = args.format
    if args.file is None:
        if fmt == "yaml":
            print(example_yaml(), end="")
        else:
            print(format_options(markdown=fmt == "markdown"), end="")
        return 0
    if fmt == "markdown":
        raise config_error(["--format markdown applies to the option list (without FILE)"])
    config, files = resolve_config(args.file)
    data = config.model_dump(mode="json", exclude={"extends"})
    if fmt == "text":
        print("\n".join(flat_lines(data)))
        return 0
    merged = f", merged over {', '.join(files[1:])}" if len(files) > 1 else ""
    print(f"# {args.file} resolved: defaults filled in{merged}")
    print(dump_yaml(data), end="")
    return 0
