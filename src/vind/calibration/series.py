"""Per-sensor input of the calibration: stamps, values, covariances and masks as arrays.

A :class:`SensorSeries` holds one sensor's samples in the layout of its :class:`Modality`:

============  ==============================================  ==========
modality      values (N, m)                                   covariance
============  ==============================================  ==========
``pose3d``    position (x, y, z) m, then q_wxyz (w, x, y, z)   6×6 (x, y, z, rot x, y, z)
``position``  position (x, y, z) m                            3×3
``twist``     linear (vx, vy, vz) m/s, angular (wx, wy, wz)   6×6
``gyro``      angular rate (wx, wy, wz) rad/s                 3×3
``accel``     specific force (ax, ay, az) m/s² (gravity in)   3×3
============  ==============================================  ==========

Poses are the sensor frame's pose in the world frame; twists, rates and specific forces are in
the sensor frame. :mod:`vind.calibration.io.messages` builds series from messages; this module
knows arrays only.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import CalibrationError

__all__ = ["Modality", "SensorSeries"]

FloatArray = NDArray[np.float64]


class Modality(enum.Enum):
    """What a sensor series measures (and so its value layout and residual)."""

    POSE3D = "pose3d"
    POSITION = "position"
    TWIST = "twist"
    GYRO = "gyro"
    ACCEL = "accel"

    @property
    def value_size(self) -> int:
        return {"pose3d": 7, "position": 3, "twist": 6, "gyro": 3, "accel": 3}[self.value]

    @property
    def dim(self) -> int:
        """Residual (covariance) dimension."""
        return {"pose3d": 6, "position": 3, "twist": 6, "gyro": 3, "accel": 3}[self.value]

    @property
    def senses_rotation_rate(self) -> bool:
        """Does the sensor see the body's angular velocity (directly or by differentiation)?"""
        return self in (Modality.POSE3D, Modality.TWIST, Modality.GYRO)


@dataclass(frozen=True, eq=False)
class SensorSeries:
    """One sensor's samples.

    Attributes:
        stamps_ns: (N,) int64 stamps on the sensor's clock, strictly increasing.
        values: (N, m) float64 in the layout of the modality (see the module docstring).
        covariance: (N, d, d) or (d, d) measurement covariance in residual order.
        mask: (N, d) bool, True = component used; None = all used.
    """

    stamps_ns: NDArray[np.int64]
    values: FloatArray
    covariance: FloatArray
    mask: NDArray[np.bool_] | None = None

    @staticmethod
    def build(
        stamps_ns: ArrayLike,
        values: ArrayLike,
        covariance: ArrayLike,
        mask: ArrayLike | None = None,
    ) -> SensorSeries:
        """Validated series (sorted by stamp, duplicates removed, shapes checked).

        Raises:
            CalibrationError: naming the array and what was wrong.
        """
        t = np.asarray(stamps_ns)
        if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
            raise CalibrationError(
                f"stamps_ns: expected a 1-D array of integer nanoseconds, got shape {t.shape} "
                f"of {t.dtype}"
            )
        n = t.shape[0]
        v = np.asarray(values, dtype=np.float64)
        if v.ndim != 2 or v.shape[0] != n:
            raise CalibrationError(f"values: expected shape ({n}, m), got {v.shape}")
        c = np.asarray(covariance, dtype=np.float64)
        if c.ndim == 2:
            c = np.broadcast_to(c, (n, *c.shape))
        if c.ndim != 3 or c.shape[0] != n or c.shape[1] != c.shape[2]:
            raise CalibrationError(
                f"covariance: expected shape (d, d) or ({n}, d, d), got {np.shape(covariance)}"
            )
        d = c.shape[1]
        if mask is None:
            m = np.ones((n, d), dtype=bool)
        else:
            m = np.asarray(mask, dtype=bool)
            if m.shape != (n, d):
                raise CalibrationError(f"mask: expected shape ({n}, {d}), got {m.shape}")
        order = np.argsort(t, kind="stable")
        t = t[order].astype(np.int64)
        keep = np.ones(n, dtype=bool)
        keep[1:] = np.diff(t) > 0
        sel = order[keep]
        return SensorSeries(t[keep], v[sel].copy(), np.array(c[sel]), m[sel].copy())

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    def check(self, modality: Modality, name: str) -> None:
        """Check the shapes against a modality.

        Raises:
            CalibrationError: naming the sensor.
        """
        n = len(self)
        if self.values.shape != (n, modality.value_size):
            raise CalibrationError(
                f"sensor {name!r} ({modality.value}): expected values of shape "
                f"({n}, {modality.value_size}), got {self.values.shape}"
            )
        d = modality.dim
        if self.covariance.shape not in ((n, d, d), (d, d)):
            raise CalibrationError(
                f"sensor {name!r} ({modality.value}): expected covariance of shape ({d}, {d}) or "
                f"({n}, {d}, {d}), got {self.covariance.shape}"
            )
        if self.mask is not None and self.mask.shape != (n, d):
            raise CalibrationError(
                f"sensor {name!r} ({modality.value}): expected mask of shape ({n}, {d}), "
                f"got {self.mask.shape}"
            )
        if n < 2 or np.any(np.diff(self.stamps_ns) <= 0):
            raise CalibrationError(
                f"sensor {name!r}: expected at least 2 samples with strictly increasing stamps, "
                f"got {n} samples"
            )
