"""The rule of every command that writes a new file or folder: an existing one is refused.

A recording or a converted bag is the result of minutes of work; writing over it because the
same name was typed twice loses it without a word. So ``vind convert`` and ``vind record``
refuse an existing output with one line naming it, before they start; ``vind record --force``
is the explicit way to overwrite.
"""

from __future__ import annotations

from pathlib import Path

from vind.errors import InteropError

__all__ = ["refuse_existing"]


def refuse_existing(path: str | Path, *, overwrite_option: str | None = None) -> None:
    """Raise if ``path`` exists (a file or a folder).

    Args:
        path: the output about to be written.
        overwrite_option: the caller's option that overwrites instead (``--force``), named in
            the message so that the user sees the way out; None if there is none.

    Raises:
        InteropError: ``path`` exists.
    """
    out = Path(path)
    if not out.exists():
        return
    if overwrite_option is None:
        raise InteropError(f"{out}: exists; remove it or name another output")
    raise InteropError(
        f"{out}: exists; remove it, name another output or give {overwrite_option} to overwrite it"
    )
