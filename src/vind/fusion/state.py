"""The state the fusion core keeps per event: the compiled step's kernel state plus the poses a
relative or differential stream needs."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vind.filters import Belief
from vind.msg import SensorMessage

__all__ = ["KernelState", "fresh_state"]

FloatArray = NDArray[np.float64]


class KernelState(NamedTuple):
    """Everything processing depends on, after one event: the compiled step's kernel state
    (belief, stamp and held inputs) and, per stream, the poses a relative or differential
    stream needs."""

    x: FloatArray
    P: FloatArray
    si: NDArray[np.int64]  # stamp set, stamp [ns], accel held, gyro held
    sin: FloatArray  # (2, 3) held accel, gyro (body frame)
    previous_pose: tuple[SensorMessage | None, ...]  # per stream: last pose (differential)
    first_pose: tuple[SensorMessage | None, ...]  # per stream: first pose (relative)

    @property
    def stamp_ns(self) -> int | None:
        return int(self.si[1]) if self.si[0] else None

    @property
    def belief(self) -> Belief:
        return Belief(self.x, self.P)


def fresh_state(belief: Belief, n_streams: int) -> KernelState:
    none: tuple[SensorMessage | None, ...] = tuple(None for _ in range(n_streams))
    return KernelState(
        np.array(belief.x, dtype=np.float64),
        np.array(belief.P, dtype=np.float64),
        np.zeros(4, dtype=np.int64),
        np.zeros((2, 3)),
        none,
        none,
    )
