"""Simulated sensors: pure models from a ground-truth trajectory to time-ordered messages.

Every sensor is a frozen dataclass with ``sample(trajectory, t0_s, t1_s, rng)`` (the array
form), ``messages(samples)`` and ``generate(...) == messages(sample(...))``, and ``truth()``
(its true extrinsic, delay and parameters). Stamp, delay, dropout and mounting conventions are
in :mod:`vind.sim.sensors.base` and docs/simulation.md.
"""

from vind.sim.sensors.base import Mounting, Samples, SensorBase, SensorTruth, SimulatedSensor
from vind.sim.sensors.beacons import (
    LAB_RECEIVERS_M,
    BeaconRanges,
    TrilaterationResult,
    UltrasoundBeacons,
    hexamite_hx19r,
    trilaterate_batch,
)
from vind.sim.sensors.imu import (
    ImuSamples,
    ImuSensor,
    PlanarImuSamples,
    arduimu_v3,
    xsens_mti30,
)
from vind.sim.sensors.pose import PoseSamples, PoseSensor, optitrack, optitrack_degraded
from vind.sim.sensors.twist import (
    OdometrySamples,
    TwistSamples,
    TwistSensor,
    WheelOdometry,
    pioneer_odometry,
)

__all__ = [
    "LAB_RECEIVERS_M",
    "BeaconRanges",
    "ImuSamples",
    "ImuSensor",
    "Mounting",
    "OdometrySamples",
    "PlanarImuSamples",
    "PoseSamples",
    "PoseSensor",
    "Samples",
    "SensorBase",
    "SensorTruth",
    "SimulatedSensor",
    "TrilaterationResult",
    "TwistSamples",
    "TwistSensor",
    "UltrasoundBeacons",
    "WheelOdometry",
    "arduimu_v3",
    "hexamite_hx19r",
    "optitrack",
    "optitrack_degraded",
    "pioneer_odometry",
    "trilaterate_batch",
    "xsens_mti30",
]
