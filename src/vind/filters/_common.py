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
    """``a`` itself if it is a writeable C-contiguous float64 array, else a float64 copy.

    The kernel is compiled for exactly that array type; anything else (a read-only message
    view, a list, float32) is copied so that no second specialisation gets compiled.
    """
    if type(a) is np.ndarray and a.dtype == _F64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")
