"""Errors of the evaluation and plotting tools.

Both derive from :class:`~vind.errors.VindError` (the CLI prints them as one line
``vind: error: ...``) and from the builtin they resemble. Files that cannot be read raise
:class:`~vind.errors.InteropError`.
"""

from __future__ import annotations

from vind.errors import VindError

__all__ = ["EvaluationError", "PlotUnavailable", "check_choice"]


class EvaluationError(VindError, ValueError):
    """Trajectories that cannot be evaluated: bad shapes, no overlap in time, too few samples."""


class PlotUnavailable(VindError, ImportError):
    """matplotlib is not installed; ``pip install 'vind[plot]'`` brings it."""


def check_choice(value: str, choices: tuple[str, ...], what: str) -> None:
    """Raise :class:`EvaluationError` unless ``value`` is one of ``choices`` (``what`` names it)."""
    if value not in choices:
        raise EvaluationError(f"{what}: expected one of {', '.join(choices)}, got {value!r}")
