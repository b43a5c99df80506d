"""``vind record [TOPIC...|--all] -o FILE.mcap``: record a running system into a Vind MCAP file.

The recorder is a node registered at the directory (:mod:`vind.node.recorder`); it stops on
Ctrl-C, SIGTERM, ``--duration-s`` or ``--max-messages``, closes the file and prints what it
wrote, dropped and found lost per topic (``--quiet``: only the one ``wrote ...`` line; warnings
and errors go to stderr either way). An existing output is refused unless ``--force``. Light
at import.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vind.cli.cmd_topic import add_common_options, print_table

if TYPE_CHECKING:
    from vind.node import NodeOptions

__all__ = ["node_options", "register"]

_KEYS_ENV = "VIND_KEYS_DIR"


def node_options(args: argparse.Namespace) -> NodeOptions:
    """Node options from the common ``--directory``/``--keys-dir`` options (plain mode said on
    stderr); ``DirectoryError`` if the directory does not answer."""
    from vind.errors import ConfigError, DirectoryError
    from vind.node import NodeOptions
    from vind.transport import DirectoryClient, DirectoryOptions, SecurityOptions
    from vind.transport.inspection import default_directory

    if not args.timeout_s > 0:
        raise ConfigError(
            f"--timeout-s: expected a positive number of seconds, got {args.timeout_s}"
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
    options = NodeOptions(directory=directory, security=security, status_period_s=1.0)
    # a directory that does not answer is one line now, not a node waiting for ever
    probe = DirectoryOptions(
        endpoint=directory.endpoint, request_timeout_s=args.timeout_s / 2, retries=1
    )
    try:
        with DirectoryClient(
            probe, security=security if security.enabled else None, name=args.key_name
        ) as client:
            client.ping()
    except DirectoryError as err:
        if "no reply to" in str(err):
            raise DirectoryError(
                f"directory {directory.endpoint}: no answer within {args.timeout_s:g} s; "
                "is `vind directory` (or `vind run`) running there?"
            ) from err
        raise
    return options


def register(subparsers: Any) -> None:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "record",
        help="record topics of a running system into an MCAP file",
        description="Record topics of a running system (found through the directory) into a "
        "Vind MCAP file: protobuf messages with their schemas, each with its publisher, "
        "sequence number, send stamp and receive time. Foxglove and the mcap tools open it; "
        "vind play, info, replay and calibrate read it. Stops on Ctrl-C, SIGTERM, "
        "--duration-s or --max-messages.",
    )
    p.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record")
    p.add_argument(
        "--all", action="store_true", help="every topic the directory lists, now and later"
    )
    p.add_argument(
        "--include-status", action="store_true", help="with --all, record /vind/status too"
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        help="the .mcap file to write (new: an existing file is refused unless --force)",
    )
    p.add_argument("--force", action="store_true", help="overwrite the output if it exists already")
    p.add_argument("--duration-s", type=float, default=None, help="stop after this long [s]")
    p.add_argument(
        "-n", "--max-messages", type=int, default=None, help="stop after this many messages"
    )
    p.add_argument(
        "--queue-size",
        type=int,
        default=100_000,
        help="messages waiting for the writer at most; more are dropped and counted "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--flush-s",
        type=float,
        default=0.5,
        help="finish a chunk at least this often: what a killed recorder can lose "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--compression", choices=("zstd", "lz4", "none"), default="zstd", help="chunk compression"
    )
    p.add_argument("--name", default="vind-record", help="the recorder's node name")
    p.add_argument(
        "--quiet",
        "-q",
        action="store_true",
        help="print only the one summary line (warnings and errors still go to stderr)",
    )
    add_common_options(p)
    p.set_defaults(func=run)


def _n(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _no_publisher(topic: str) -> str:
    return f"vind: warning: {topic}: no publisher seen; nothing recorded from it"


def run(args: argparse.Namespace) -> int:
    from vind.errors import ConfigError
    from vind.interop.outputs import refuse_existing
    from vind.node.recorder import Recorder, RecordOptions, RecordSummary

    if args.output.suffix != ".mcap":
        raise ConfigError(f"-o/--output: expected a .mcap file, got {str(args.output)!r}")
    if args.output.is_dir():
        raise ConfigError(f"-o/--output: {args.output} is a folder, expected a .mcap file")
    if not args.force:
        # before the directory is asked or the recorder opens (and so truncates) the file
        refuse_existing(args.output, overwrite_option="--force")
    options = RecordOptions(
        topics=tuple(args.topics),
        all_topics=args.all,
        include_status=args.include_status,
        duration_s=args.duration_s,
        max_messages=args.max_messages,
        queue_size=args.queue_size,
        flush_s=args.flush_s,
        compression=args.compression,
        name=args.name,
    )
    recorder = Recorder(args.output, options, node_options(args))

    def stop(_signum: int, _frame: object) -> None:
        recorder.stop()

    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}

    # the progress line is rewritten in place (no newline): a warning printed meanwhile must
    # start a line of its own, and the next progress line starts after it
    progress_shown = False

    def progress(s: RecordSummary) -> None:
        nonlocal progress_shown
        progress_shown = True
        print(
            f"\rrecording {args.output}: {_n(s.messages, 'message')}, "
            f"{_n(len(s.written), 'topic')}, {s.total_dropped} dropped, {s.total_lost} lost, "
            f"{s.duration_s:.0f} s",
            end="",
            file=sys.stderr,
            flush=True,
        )

    warned: set[str] = set()

    def no_publisher(topic: str) -> None:
        nonlocal progress_shown
        if progress_shown:
            print(file=sys.stderr)
            progress_shown = False
        print(_no_publisher(topic), file=sys.stderr, flush=True)
        warned.add(topic)

    if not args.quiet:
        what = "every topic" if args.all else ", ".join(args.topics)
        print(f"recording {what} into {args.output} (Ctrl-C stops)", file=sys.stderr)
    try:
        summary = recorder.run(
            None if args.quiet or not sys.stderr.isatty() else progress, no_publisher
        )
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    if progress_shown:
        print(file=sys.stderr)
    # a named topic nobody published was said once during the recording if it lasted long
    # enough; a shorter one says it now, so the user hears it exactly once either way
    for t in summary.no_publisher:
        if t not in warned:
            print(_no_publisher(t), file=sys.stderr)
    topics = sorted(
        set(summary.written)
        | set(summary.dropped)
        | set(summary.lost)
        | set(summary.no_schema)
        | set(summary.no_publisher)
    )
    rows = [
        (
            t,
            str(summary.written.get(t, 0)),
            str(summary.dropped.get(t, 0)),
            str(summary.lost.get(t, 0)),
            ", ".join(summary.publishers.get(t, []))
            or ("none seen" if t in summary.no_publisher else "-"),
        )
        for t in topics
    ]
    if rows and not args.quiet:
        print_table(("topic", "written", "dropped", "lost", "publishers"), rows)
    line = (
        f"wrote {_n(summary.messages, 'message')} on {_n(len(summary.written), 'topic')} to "
        f"{args.output} in {summary.duration_s:.1f} s"
    )
    if summary.no_publisher:
        line += f"; no publisher seen on {', '.join(summary.no_publisher)}"
    print(line)
    if summary.total_dropped:
        print(
            f"vind: warning: the recorder fell behind and dropped {summary.total_dropped} "
            "messages (--queue-size, or a faster disk)",
            file=sys.stderr,
        )
    if summary.total_lost:
        print(
            f"vind: warning: {summary.total_lost} messages never arrived (sequence gaps)",
            file=sys.stderr,
        )
    for t, n in sorted(summary.no_schema.items()):
        print(
            f"vind: warning: {t}: {n} messages of a type without a schema, not recorded",
            file=sys.stderr,
        )
    if not summary.written and not args.quiet:
        print("vind: warning: nothing was recorded", file=sys.stderr)
    return 0
