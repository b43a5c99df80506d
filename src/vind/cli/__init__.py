"""The ``vind`` command: one entry point, subcommands as thin wrappers over library functions."""

from vind.cli.main import main

__all__ = ["main"]
