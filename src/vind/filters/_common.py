"""Argument coercion shared by the filters (kept cheap: it runs on every step)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
_F64 = np.dtype(np.float64)


def state_array(a: ArrayLike) -> FloatArray:
    """``a`` itself if it is a float64 ndarray (as every belief a filter returns), else a copy.

    Deliberately cheap (this runs on every step): a read-only or strided float64 array is
    passed through and works, at the price of one more kernel specialisation compiled once.
    """
    if type(a) is np.ndarray and a.dtype is _F64:
        return a
    return np.array(a, dtype=np.float64, order="C")


ND = np.ndarray
F64 = _F64
