"""A typed wrapper around ``numba.njit(cache=True)``.

numba ships no type information; decorating with it directly would make every kernel untyped
for mypy. ``jit`` keeps the Python signature of the function it compiles. Compilation happens
lazily at the first call (nothing is compiled at import), and the machine code is cached on disk
next to the module, so later processes load it instead of compiling again.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

__all__ = ["jit"]

F = TypeVar("F", bound=Callable[..., Any])


def jit(func: F) -> F:
    """Compiles ``func`` in nopython mode with an on-disk cache, keeping its type for mypy."""
    return cast(F, numba.njit(cache=True, fastmath=False, nogil=True)(func))
