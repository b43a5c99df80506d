"""The ``vind`` command: one entry point (``vind.cli.main.main``), subcommands as thin
wrappers over library functions (``vind.cli.cmd_<name>``)."""

__all__: list[str] = []
