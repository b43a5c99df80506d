"""The integer codes the fusion kernels and the Python core share.

They are :class:`enum.IntEnum` classes so that one definition serves both sides: numba reads
their members as integer constants inside compiled code, and Python compares and prints them by
name.
"""

from __future__ import annotations

import enum

__all__ = ["MAX_PREDICT_STEPS", "MIN_VARIANCE", "FilterKind", "Outcome", "Pre", "Role"]

#: Variance put on a diagonal entry that a message reports as zero or negative when no noise is
#: configured for the sensor (a zero variance would make the update singular). As in
#: robot_localization, tiny but positive.
MIN_VARIANCE = 1e-9

#: Most steps one prediction takes. A gap longer than this many ``max_dt_s`` steps is crossed
#: in this many longer steps: one stamp far ahead (a sensor's broken clock, 2⁶³−1 ns) must not
#: keep a node's loop predicting for days. 10 000 steps of 0.1 s is 17 minutes, longer than any
#: gap a live filter bridges with its model alone.
MAX_PREDICT_STEPS = 10_000


class Outcome(enum.IntEnum):
    """What became of one message pushed into the core."""

    APPLIED = 0  # input stored / measurement fused
    GATED = 1  # measurement rejected by its Mahalanobis gate
    LATE = 2  # older than the lag window: dropped
    WAITING = 3  # before the first complete input of an input-driven model: dropped
    UNUSABLE = 4  # nothing usable (all masked / NaN) or the update was numerically impossible
    DUPLICATE = 5  # same stream, stamp and sequence number as one already held

    def __str__(self) -> str:
        return self.name.lower()


class Role(enum.IntEnum):
    """What a stream does to the belief."""

    ACCEL = 0  # input: specific force (Accel3D linear part), held between stamps
    GYRO = 1  # input: angular rate (Twist3D angular part), held between stamps
    MEASUREMENT = 2  # measurement update with the stream's measurement model
    RANGE = 3  # range update with the model of the reading's beacon


class FilterKind(enum.IntEnum):
    """Which filter of the bank the kernels run."""

    KF = 0
    EKF = 1
    UKF = 2


class Pre(enum.IntEnum):
    """What the Python side decided for a differential pose before the kernel sees it."""

    NONE = 0  # fuse the event's values
    HELD = 1  # a differential stream's first pose: applied, nothing fused
    UNUSABLE = 2  # a differential pose at its predecessor's stamp: no velocity
