"""``vind keys``: CURVE key pairs for secure mode.

* ``vind keys generate NAME [--dir keys]`` writes ``NAME.key`` (public) and
  ``NAME.key_secret`` (secret, mode 0600). ``NAME`` is the node name the key authenticates.
* ``vind keys list [--dir keys]`` shows every key in the folder.

Light at import: zmq is imported when a command runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``keys`` subcommand to ``vind``'s subparsers."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "keys",
        help="generate and list CURVE keys (secure mode)",
        description="Generate and list the CURVE key pairs of secure mode. A key's name is the "
        "node name it authenticates; every public key in the folder is a known identity.",
    )
    actions = parser.add_subparsers(dest="keys_action", metavar="ACTION")
    gen = actions.add_parser(
        "generate",
        help="write NAME.key and NAME.key_secret (0600)",
        description="Write a new key pair: NAME.key (public) and NAME.key_secret (mode 0600).",
    )
    gen.add_argument("name", metavar="NAME", help="node name the key authenticates")
    gen.add_argument("--dir", type=Path, default=Path("keys"), help="keys folder (default: keys)")
    gen.add_argument("--force", action="store_true", help="replace an existing key pair")
    gen.set_defaults(func=_generate)
    lst = actions.add_parser(
        "list", help="list the keys of a folder", description="List the keys of a folder."
    )
    lst.add_argument("--dir", type=Path, default=Path("keys"), help="keys folder (default: keys)")
    lst.set_defaults(func=_list)

    def _help(_: argparse.Namespace) -> int:
        parser.print_help()
        return 0

    parser.set_defaults(func=_help)


def _generate(args: argparse.Namespace) -> int:
    from vind.transport import generate_keys

    public, secret = generate_keys(args.dir, args.name, force=args.force)
    print(f"{public}")
    print(f"{secret} (secret, mode 0600)")
    return 0


def _list(args: argparse.Namespace) -> int:
    from vind.transport import list_keys

    keys = list_keys(args.dir)
    if not keys:
        print(f"no keys in {args.dir}")
        return 0
    width = max(len(k.name) for k in keys)
    for k in keys:
        if k.secret_path is None:
            kind = "public"
        elif k.secret_mode_ok:
            kind = "pair"
        else:
            kind = "pair, SECRET READABLE BY OTHERS (chmod 600)"
        print(f"{k.name:<{width}}  {k.public_key}  {kind}")
    return 0
