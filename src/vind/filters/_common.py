"""Argument coercion and the call into the single kernel entry (kept cheap: hot path)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.models import _kernels as _mk

FloatArray = NDArray[np.float64]
_F64 = np.dtype(np.float64)

#: placeholders for the kernel arguments an op does not read (typed as the kernel expects)
E1: FloatArray = np.zeros(0)
E2: FloatArray = np.zeros((0, 0))
EI: NDArray[np.int64] = np.zeros(_mk.IP_SIZE, dtype=np.int64)
EF: FloatArray = np.zeros(_mk.FP_SIZE)


def state_array(a: ArrayLike) -> FloatArray:
    """``a`` itself if it is a float64 ndarray (as every belief a filter returns), else a copy.

    Deliberately cheap (this runs on every step): a read-only or strided float64 array is
    passed through and works, at the price of one more kernel specialisation compiled once.
    """
    if type(a) is np.ndarray and a.dtype is _F64:
        return a
    return np.array(a, dtype=np.float64, order="C")
