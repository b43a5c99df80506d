"""Simulated recordings: a scenario (trajectory + sensors) run with one seed.

:func:`simulate` evaluates the scenario's trajectory and every sensor, each sensor drawing
from its own generator ``default_rng([seed, crc32(name)])`` (so adding a sensor leaves the
others' noise unchanged), and returns a :class:`SimRecording` with the messages per stream, their
array forms, the sampled ground truth and the sensors' true parameters.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from vind.errors import ConfigError
from vind.msg import SensorMessage
from vind.sim.sensors.base import Samples, SensorTruth, SimulatedSensor
from vind.sim.trajectory import Trajectory, TrajectoryState

__all__ = ["Scenario", "SimRecording", "TrajectoryFactory", "sensor_rng", "simulate"]

#: ``(duration_s, seed) -> Trajectory``, e.g. :func:`~vind.sim.trajectory.pioneer_lab_path`.
TrajectoryFactory = Callable[[float, int], Trajectory]

T = TypeVar("T", bound=Samples)


@dataclass(frozen=True, eq=False)
class Scenario:
    """What to simulate.

    Attributes:
        name: scenario name.
        duration_s: length [s]; the sensors cover ``[0, duration_s)`` on their own clocks.
        trajectory: builds the ground truth from ``(duration_s, seed)``.
        sensors: the sensors; names must be unique (they key the streams).
        truth_rate_hz: rate of the sampled ground truth in the recording.
        description: one line for humans.
    """

    name: str
    duration_s: float
    trajectory: TrajectoryFactory
    sensors: tuple[SimulatedSensor[Any], ...]
    truth_rate_hz: float = 100.0
    description: str = ""

    def __post_init__(self) -> None:
        names = [s.name for s in self.sensors]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"scenario {self.name!r}: duplicate sensor names {dup}")
        if not self.duration_s > 0.0:
            raise ConfigError(
                f"scenario {self.name!r}.duration_s: expected > 0 s, got {self.duration_s}"
            )
        if not self.truth_rate_hz > 0.0:
            raise ConfigError(
                f"scenario {self.name!r}.truth_rate_hz: expected > 0 Hz, got {self.truth_rate_hz}"
            )

    def sensor(self, name: str) -> SimulatedSensor[Any]:
        for s in self.sensors:
            if s.name == name:
                return s
        raise KeyError(f"scenario {self.name!r} has no sensor {name!r}")


@dataclass(frozen=True, eq=False)
class SimRecording:
    """A simulated run.

    Attributes:
        scenario: the scenario's name.
        seed: the seed it was run with.
        trajectory: the ground truth, evaluable at any time.
        truth: the ground truth sampled at the scenario's ``truth_rate_hz`` over the span.
        streams: per sensor name, its messages in time order (``source_id`` = the name).
        samples: per sensor name, the array form (an ``ImuSamples``, ``PoseSamples``, ...).
        sensors: per sensor name, its true extrinsic, delay and parameters.
    """

    scenario: str
    seed: int
    trajectory: Trajectory
    truth: TrajectoryState
    streams: dict[str, list[SensorMessage]]
    samples: dict[str, Samples]
    sensors: dict[str, SensorTruth]

    def merged(self) -> Iterator[SensorMessage]:
        """Every message of every stream ordered by stamp (ties: scenario order of the
        sensors, then stream order)."""
        lists = list(self.streams.values())
        if not lists:
            return iter(())
        stamps = np.concatenate(
            [np.fromiter((m.stamp_ns for m in ms), np.int64, len(ms)) for ms in lists]
        )
        flat = [m for ms in lists for m in ms]
        order = np.argsort(stamps, kind="stable")
        return (flat[i] for i in order.tolist())

    def samples_of(self, name: str, cls: type[T]) -> T:
        """The array form of sensor ``name``, checked to be a ``cls``."""
        s = self.samples[name]
        if not isinstance(s, cls):
            raise TypeError(f"{name}: samples are {type(s).__name__}, not {cls.__name__}")
        return s

    @property
    def message_count(self) -> int:
        return sum(len(ms) for ms in self.streams.values())


def sensor_rng(seed: int, name: str) -> np.random.Generator:
    """The generator of sensor ``name`` in a run with ``seed``."""
    return np.random.default_rng([int(seed), zlib.crc32(name.encode())])


def simulate(scenario: Scenario, seed: int = 0) -> SimRecording:
    """Run a scenario: the same (scenario, seed) always gives identical messages."""
    traj = scenario.trajectory(scenario.duration_s, seed)
    t0, t1 = 0.0, float(scenario.duration_s)
    streams: dict[str, list[SensorMessage]] = {}
    samples: dict[str, Samples] = {}
    truths: dict[str, SensorTruth] = {}
    for sensor in scenario.sensors:
        s = sensor.sample(traj, t0, t1, sensor_rng(seed, sensor.name))
        samples[sensor.name] = s
        streams[sensor.name] = sensor.messages(s)
        truths[sensor.name] = sensor.truth()
    return SimRecording(
        scenario.name,
        int(seed),
        traj,
        traj.sample(scenario.truth_rate_hz),
        streams,
        samples,
        truths,
    )
