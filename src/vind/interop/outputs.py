"""The rule of every command that writes a new file or folder: an existing one is refused.

A recording or a converted bag is the result of minutes of work; writing over it because the
same name was typed twice loses it without a word. So ``vind convert``, ``vind record``,
``vind export`` and ``vind calibrate`` refuse an existing output with one line naming it,
before they start (:func:`refuse_existing`; :func:`check_output_file` also refuses a folder,
an input of the command and a file inside a folder it reads); ``--force`` is the explicit way
to overwrite, where a command has it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from vind.errors import InteropError

__all__ = ["check_output_file", "refuse_existing"]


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


def check_output_file(
    path: str | Path,
    *,
    inputs: Sequence[str | Path] = (),
    overwrite_option: str | None = None,
    force: bool = False,
) -> None:
    """Check, before any work, that a file can be written at ``path``.

    A command that fails on its output only after minutes of computation loses the result, and
    one that writes over its own input loses the input; both are refused here, each with one
    line. An input is refused even with ``force``: overwriting what is being read is never the
    intent.

    Args:
        path: the file about to be written.
        inputs: the files and folders the command reads; ``path`` may be none of them, nor an
            existing file inside one of the folders.
        overwrite_option: as in :func:`refuse_existing`.
        force: an existing file (not an input) is overwritten instead of refused.

    Raises:
        InteropError: ``path`` is a folder, an input or inside a folder read, sits below a file,
            or exists and ``force`` is not given.
    """
    out = Path(path)
    if out.is_dir():
        raise InteropError(f"{out}: is a folder; name the file to write")
    for item in inputs:
        src = Path(item)
        if _same(out, src):
            raise InteropError(f"{out}: is an input of this command; name another output")
        if out.exists() and src.is_dir() and _inside(out, src):
            raise InteropError(
                f"{out}: is inside the input folder {src}; name an output outside it"
            )
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InteropError(f"{out}: cannot write below {parent}, which is a file")
            break
    if not force:
        refuse_existing(out, overwrite_option=overwrite_option)


def _same(a: Path, b: Path) -> bool:
    # resolve() follows symlinks and "..", so that lab/../lab/ekf.tum is lab/ekf.tum; samefile
    # also catches hard links
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and a.samefile(b)
    except OSError:
        return False


def _inside(a: Path, folder: Path) -> bool:
    return folder.resolve() in a.resolve().parents
