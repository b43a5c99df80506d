"""What every simulated sensor shares: timing, delay, dropouts, mounting, and the protocol.

Conventions (docs/simulation.md, docs/conventions.md):

- **Stamps** are integer nanoseconds on the sensor's clock, on a regular grid
  ``phase_s + k / rate_hz`` (absolute, so that consecutive windows line up), clock base
  ``CLOCK_BASE_SIM``. A message stamped ``S`` holds the data valid at reference time
  ``t = S − delay_s`` (plus ``jitter_s`` Gaussian noise when set): a sensor with
  ``delay_s = d > 0`` stamps its data ``d`` late. The calibration result for such a sensor is
  ``time_offset_s = −d``, the value to add to its stamps to put them on the reference clock
  (``t_ref = t_sensor + time_offset_s``).
- **Mounting** (extrinsic) is ``T_body_sensor``: ``p_body = R p_sensor + t``; readings are in the
  sensor frame.
- **Dropouts**: no message is stamped inside any ``[start_s, end_s)`` interval of ``dropouts``
  (sensor clock); besides, each sample is lost with probability ``dropout_probability``. Noise
  and bias random walks are drawn on the full grid, so dropouts do not change the other
  samples.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import ConfigError
from vind.msg import ClockBase, MessageKind, SensorMessage
from vind.sim._rotation import matrix_from_quat, quat_from_euler_zyx
from vind.sim.trajectory import Trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "IDENTITY",
    "Mounting",
    "Samples",
    "SensorBase",
    "SensorTruth",
    "SimulatedSensor",
]

S = TypeVar("S")
A = TypeVar("A", bound=NDArray[Any])


def frozen(a: A) -> A:
    """Mark an array read-only (in place) and return it."""
    a.flags.writeable = False
    return a


def _vec(name: str, value: ArrayLike, n: int) -> tuple[float, ...]:
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape != (n,) or not np.isfinite(a).all():
        raise ConfigError(f"{name}: expected {n} finite numbers, got {value!r}")
    return tuple(float(x) for x in a)


@dataclass(frozen=True)
class Mounting:
    """A sensor's extrinsic ``T_body_sensor``: ``p_body = R p_sensor + t``.

    Also used for the reference frame of a pose sensor (``T_world_reference``).

    Attributes:
        translation_m: ``t``, the sensor origin in the body frame [m].
        rotation_wxyz: ``q_body_sensor`` (w, x, y, z); normalised on construction.
    """

    translation_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        t = _vec("Mounting.translation_m", self.translation_m, 3)
        q = np.asarray(_vec("Mounting.rotation_wxyz", self.rotation_wxyz, 4))
        norm = float(np.linalg.norm(q))
        if not abs(norm - 1.0) < 1e-3:
            raise ConfigError(
                f"Mounting.rotation_wxyz: expected a unit quaternion, got |q| = {norm:.6g}"
            )
        q = q / norm
        if q[0] < 0.0:
            q = -q
        object.__setattr__(self, "translation_m", t)
        object.__setattr__(self, "rotation_wxyz", tuple(float(x) for x in q))

    @classmethod
    def from_euler_zyx_deg(
        cls,
        translation_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
        yaw_deg: float = 0.0,
        pitch_deg: float = 0.0,
        roll_deg: float = 0.0,
    ) -> Mounting:
        """From a translation and ZYX Euler angles in degrees (``R = Rz Ry Rx``)."""
        q = quat_from_euler_zyx(np.radians(yaw_deg), np.radians(pitch_deg), np.radians(roll_deg))
        return cls(translation_m, tuple(float(x) for x in q.reshape(4)))  # type: ignore[arg-type]

    @property
    def t(self) -> FloatArray:
        """Translation (3,) [m]."""
        return np.array(self.translation_m)

    @property
    def R(self) -> FloatArray:
        """Rotation matrix ``R_body_sensor`` (3, 3)."""
        return matrix_from_quat(np.array(self.rotation_wxyz)).reshape(3, 3)

    @property
    def matrix(self) -> FloatArray:
        """Homogeneous ``T_body_sensor`` (4, 4)."""
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.t
        return T

    @property
    def is_identity(self) -> bool:
        return self.translation_m == (0.0, 0.0, 0.0) and self.rotation_wxyz == (1.0, 0.0, 0.0, 0.0)


#: The identity mounting (sensor frame = body frame).
IDENTITY = Mounting()


@dataclass(frozen=True, eq=False)
class SensorTruth:
    """The true parameters of a simulated sensor, for calibration tests.

    Attributes:
        name: sensor (and stream) name.
        kinds: message kinds it publishes.
        rate_hz: nominal rate.
        delay_s: its stamps are late by this much (see the module docstring).
        mounting: true ``T_body_sensor``.
        parameters: model-specific true values (biases, scale errors, noise figures), each an
            array; names carry the unit.
    """

    name: str
    kinds: tuple[MessageKind, ...]
    rate_hz: float
    delay_s: float
    mounting: Mounting
    parameters: Mapping[str, FloatArray] = field(default_factory=dict)

    @property
    def time_offset_s(self) -> float:
        """What a calibration should find: add to the stamps to get reference time (−delay)."""
        return -self.delay_s


@dataclass(frozen=True, eq=False)
class Samples:
    """Array form of a sensor's output: the published samples only (dropouts removed).

    Attributes:
        stamps_ns: message stamps on the sensor clock [ns], (N,), increasing.
        t_s: the true times of validity on the reference clock [s], (N,).
    """

    stamps_ns: IntArray
    t_s: FloatArray

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])


@runtime_checkable
class SimulatedSensor(Protocol[S]):
    """A pure sensor model: ground truth in, a time-ordered stream of messages out.

    ``generate(...) == messages(sample(...))``; ``sample`` gives the array form (type ``S``).
    Everything random comes from the ``rng`` argument.
    """

    @property
    def name(self) -> str: ...

    @property
    def rate_hz(self) -> float: ...

    @property
    def kinds(self) -> tuple[MessageKind, ...]: ...

    def sample(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> S: ...

    def messages(self, samples: S) -> list[SensorMessage]: ...

    def generate(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> list[SensorMessage]: ...

    def truth(self) -> SensorTruth: ...


@dataclass(frozen=True, kw_only=True)
class SensorBase:
    """Timing, delay, dropouts and mounting of a simulated sensor (see the module docstring).

    Attributes:
        name: sensor name; the ``source_id`` of its messages and its stream key.
        rate_hz: sample rate (> 0).
        delay_s: stamps are late by this much (``time_offset_s = −delay_s``); may be < 0.
        phase_s: the stamp grid is ``phase_s + k / rate_hz``.
        jitter_s: σ of Gaussian noise on the true time of validity of each sample [s].
        dropouts: ``(start_s, end_s)`` intervals of the sensor clock with no message.
        dropout_probability: each sample is lost independently with this probability.
        mounting: ``T_body_sensor``.
        clock: ``ClockBase`` of the stamps.
    """

    KINDS: ClassVar[tuple[MessageKind, ...]] = ()

    name: str
    rate_hz: float
    delay_s: float = 0.0
    phase_s: float = 0.0
    jitter_s: float = 0.0
    dropouts: tuple[tuple[float, float], ...] = ()
    dropout_probability: float = 0.0
    mounting: Mounting = IDENTITY
    clock: int = ClockBase.SIM

    def __post_init__(self) -> None:
        n = self.name or "sensor"
        if not self.name:
            raise ConfigError("sensor name: expected a non-empty string")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ConfigError(f"{n}.rate_hz: expected a positive number, got {self.rate_hz}")
        for key in ("delay_s", "phase_s"):
            if not np.isfinite(getattr(self, key)):
                raise ConfigError(f"{n}.{key}: expected a finite number, got {getattr(self, key)}")
        if not self.jitter_s >= 0.0:
            raise ConfigError(f"{n}.jitter_s: expected ≥ 0 s, got {self.jitter_s}")
        if not 0.0 <= self.dropout_probability < 1.0:
            raise ConfigError(
                f"{n}.dropout_probability: expected a number in [0, 1), got "
                f"{self.dropout_probability}"
            )
        intervals = tuple((float(a), float(b)) for a, b in self.dropouts)
        for i, (a, b) in enumerate(intervals):
            if not a < b:
                raise ConfigError(f"{n}.dropouts[{i}]: expected start_s < end_s, got ({a}, {b})")
        object.__setattr__(self, "dropouts", intervals)

    @property
    def kinds(self) -> tuple[MessageKind, ...]:
        return self.KINDS

    # --- timing -------------------------------------------------------------------------------

    def grid_ns(self, t0_s: float, t1_s: float) -> IntArray:
        """Every nominal stamp of the grid in ``[t0_s, t1_s)`` (before dropouts) [ns]."""
        k0 = int(np.ceil((t0_s - self.phase_s) * self.rate_hz - 1e-9))
        k1 = int(np.ceil((t1_s - self.phase_s) * self.rate_hz - 1e-9))
        k = np.arange(k0, max(k0, k1), dtype=np.float64)
        stamps = np.round((self.phase_s + k / self.rate_hz) * 1e9).astype(np.int64)
        t0_ns, t1_ns = round(t0_s * 1e9), round(t1_s * 1e9)
        return stamps[(stamps >= t0_ns) & (stamps < t1_ns)]

    def validity_times_s(self, stamps_ns: IntArray, rng: np.random.Generator) -> FloatArray:
        """True times of validity ``stamp − delay_s (+ jitter)`` on the reference clock [s]."""
        t = stamps_ns.astype(np.float64) * 1e-9 - self.delay_s
        if self.jitter_s > 0.0:
            t = t + rng.normal(0.0, self.jitter_s, size=t.shape)
        return t

    def kept(self, stamps_ns: IntArray, rng: np.random.Generator) -> NDArray[np.bool_]:
        """Which samples survive the dropout intervals and the random losses.

        Always draws one uniform per sample (so the generator advances the same way whatever
        the dropout settings)."""
        u = rng.random(stamps_ns.shape[0])
        keep: NDArray[np.bool_] = np.asarray(u >= self.dropout_probability)
        for a, b in self.dropouts:
            keep &= ~((stamps_ns >= round(a * 1e9)) & (stamps_ns < round(b * 1e9)))
        return keep

    def truth(self) -> SensorTruth:
        return SensorTruth(
            self.name, self.kinds, self.rate_hz, self.delay_s, self.mounting, self._parameters()
        )

    def _parameters(self) -> dict[str, FloatArray]:
        return {}
