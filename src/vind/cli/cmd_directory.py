"""``vind directory``: run the directory service standalone until SIGINT/SIGTERM.

Light at import: the transport is imported when the command runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``directory`` subcommand to ``vind``'s subparsers."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "directory",
        help="run the directory service (who publishes what, where)",
        description="Run the Vind directory service until SIGINT or SIGTERM. Nodes register "
        "with a time-to-live and refresh it; restarting the directory loses nothing.",
    )
    parser.add_argument(
        "--endpoint",
        default="tcp://127.0.0.1:5550",
        help="ROUTER endpoint to bind (default: %(default)s, this host only; in plain mode "
        "any process that reaches it may register, unregister and look up nodes: bind "
        "another address only on a trusted network, or use --secure)",
    )
    parser.add_argument(
        "--events-endpoint",
        default=None,
        help="PUB endpoint of the change events (default: same host, a random port)",
    )
    parser.add_argument(
        "--ttl-s",
        type=float,
        default=3.0,
        help="time-to-live of a registration [s] (default: %(default)s)",
    )
    parser.add_argument(
        "--secure",
        action="store_true",
        help="CURVE: only known keys may talk to the directory",
    )
    parser.add_argument(
        "--keys-dir", type=Path, default=Path("keys"), help="keys folder (default: keys)"
    )
    parser.add_argument(
        "--key-name",
        default="directory",
        help="name of the directory's key pair (default: %(default)s)",
    )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="with --secure: enforce this configuration's publishing rights (security.allow, "
        "and security.control for the filters' set_pose and reset topics)",
    )
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import signal
    import sys
    import threading

    from vind.transport import DirectoryServer, SecurityOptions

    if not args.ttl_s > 0:
        from vind.errors import ConfigError

        raise ConfigError(f"--ttl-s: expected a positive number of seconds, got {args.ttl_s}")
    policy: dict[str, tuple[str, ...]] = {}
    open_unlisted = True
    if args.config is not None:
        from vind.config import load_config
        from vind.node.policy import publish_policy

        config = load_config(args.config)
        policy = publish_policy(config)
        open_unlisted = config.security.allow_unlisted
    security = (
        SecurityOptions(
            enabled=True,
            keys_dir=args.keys_dir,
            key_name=args.key_name,
            directory_key_name=args.key_name,
            topic_publishers=policy,
            open_unlisted=open_unlisted,
        )
        if args.secure
        else None
    )
    server = DirectoryServer(
        args.endpoint,
        ttl_s=args.ttl_s,
        events_endpoint=args.events_endpoint,
        security=security,
    )
    stop = threading.Event()
    got: list[int] = []

    def handler(signum: int, _frame: object) -> None:
        got.append(signum)
        stop.set()

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.start()
        mode = "CURVE" if server.secure else "plain (no CURVE)"
        print(
            f"vind directory: {server.endpoint} events {server.events_endpoint} "
            f"ttl {server.ttl_s:g} s epoch {server.epoch:016x} {mode}",
            flush=True,
        )
        if not server.secure:
            # once, at start: what plain mode means (README, "Security")
            where = "this host" if "127.0.0.1" in server.endpoint else "its network"
            print(
                f"vind directory: warning: plain mode: any process on {where} may register, "
                "replace or unregister nodes; use --secure (CURVE) unless every process that "
                "can reach it is trusted",
                file=sys.stderr,
                flush=True,
            )
        while not stop.wait(0.5):
            pass
    finally:
        server.stop()
        for s, h in previous.items():
            signal.signal(s, h)
    if got:
        print(f"vind directory: stopped ({signal.Signals(got[0]).name})", file=sys.stderr)
    return 0
