"""The fusion core: asynchronous, late and out-of-order sensor data into one filter's belief.

Pure computation (no sockets, no clocks): the filter node feeds it live, ``vind replay`` feeds it
a recording, and both get the same numbers for the same messages, because the result depends
only on the *set* of messages received within the lag window, never on their arrival order.

The scheme (the design's, plus a bounded history):

* Inputs (IMU accelerometer and gyro streams of an IMU-driven motion model) are kept as they
  arrive; the motion model is driven with the latest input (zero-order hold) between stamps.
* A measurement is fused at its own stamp: the belief is predicted to it from the stored inputs,
  then updated.
* Every processed event leaves a checkpoint. An event older than the newest one processed
  rewinds to the last checkpoint before it and re-applies everything after it; an event older
  than the lag window is counted and dropped.
* Events are ordered by (stamp, stream, sequence number), so ties are broken the same way live
  and offline.
* A sensor's time offset shifts its stamps (``t_ref = t_sensor + time_offset``) before all this.

Ranges to beacons (a radio or UWB sensor) come as :class:`RangeReading` records on a
:class:`RangeStream`: one stream per sensor, whose readings name their beacon; the stream holds
a range model per beacon and picks it by the reading's beacon id. Ranges never travel as
:class:`~vind.msg.SensorMessage` (they come from recordings), so they have a record of their own.
"""

from __future__ import annotations

import bisect
import contextlib
import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from vind.errors import EstimationError
from vind.filters import BayesFilter, Belief
from vind.geometry import (
    matrix_from_quat,
    quat_from_matrix,
    rotvec_from_matrix,
    wrap_angle,
)
from vind.models import MeasurementModel, MotionModel
from vind.models._kernels import mv as _mv
from vind.msg import EstimateData, EstimateFlag, MessageBatch, MessageKind, SensorMessage
from vind.msg import sensor_message as _sensor_message

__all__ = [
    "FusionCore",
    "InputPart",
    "InputStream",
    "MeasurementStream",
    "Outcome",
    "RangeColumns",
    "RangeReading",
    "RangeStream",
    "SequenceOutput",
    "StreamStats",
    "pose_view",
]

FloatArray = NDArray[np.float64]

#: Variance put on a diagonal entry that a message reports as zero or negative when no noise is
#: configured for the sensor (a zero variance would make the update singular). As in
#: robot_localization, tiny but positive.
MIN_VARIANCE = 1e-9


class Outcome(enum.Enum):
    """What became of one message pushed into the core."""

    APPLIED = "applied"  # input stored / measurement fused
    GATED = "gated"  # measurement rejected by its Mahalanobis gate
    LATE = "late"  # older than the lag window: dropped
    WAITING = "waiting"  # before the first complete input of an input-driven model: dropped
    UNUSABLE = "unusable"  # nothing usable (all masked / NaN) or the update failed
    DUPLICATE = "duplicate"  # same stream, stamp and sequence number as one already held


class InputPart(enum.Enum):
    """Which half of an IMU an input stream carries."""

    ACCEL = "accel"  # Accel3D linear part: specific force [m/s²]
    GYRO = "gyro"  # Twist3D angular part: angular rate [rad/s]


@dataclass(frozen=True)
class InputStream:
    """An IMU stream that drives the time update.

    Attributes:
        name: stream name (unique in the core).
        sensor: the sensor it belongs to (for timeouts and status).
        part: accelerometer or gyro.
        R_body_sensor: (3, 3) rotation of the sensor frame in the body frame; readings are
            rotated into the body frame (the lever arm is not applied to inputs).
        time_offset_ns: added to the stamps.
        timeout_s: the sensor counts as missing after this long without data.
    """

    name: str
    sensor: str
    part: InputPart
    R_body_sensor: FloatArray = field(default_factory=lambda: np.eye(3))
    time_offset_ns: int = 0
    timeout_s: float = 1.0


@dataclass(frozen=True)
class MeasurementStream:
    """A sensor stream fused by measurement updates.

    Attributes:
        name: stream name (unique in the core).
        sensor: sensor name.
        model: the measurement model (its mask and extrinsic are the sensor's configuration).
            For a differential sensor this is the *twist* model fed with the velocities derived
            from consecutive poses.
        noise: (dim, dim) covariance in the message layout replacing the message's own, or None
            to use the message's (zero variances raised to :data:`MIN_VARIANCE`).
        nis_gate: Mahalanobis (NIS) threshold; None = no gating.
        time_offset_ns: added to the stamps.
        timeout_s: missing after this long without data.
        differential: pose messages are turned into the velocity between consecutive poses.
        relative: pose messages are taken relative to the sensor's first reading.
        observes: which of "position", "heading", "velocity" this sensor makes observable (for
            the status); derived from the model's mask when empty.
    """

    name: str
    sensor: str
    model: MeasurementModel
    noise: FloatArray | None = None
    nis_gate: float | None = None
    time_offset_ns: int = 0
    timeout_s: float = 1.0
    differential: bool = False
    relative: bool = False
    observes: frozenset[str] = frozenset()


@dataclass(frozen=True)
class RangeReading:
    """One range from the sensor to one beacon (the range counterpart of a SensorMessage).

    Attributes:
        stamp_ns: time of validity on the sensor's clock.
        range_m: the range as measured [m] (before the stream's scale and bias correction).
        variance_m2: its variance [m²]; NaN = not given.
        beacon_id: the beacon it is to.
        seq: sequence number (orders readings of one stream at one stamp).
    """

    stamp_ns: int
    range_m: float
    variance_m2: float
    beacon_id: int
    seq: int = 0


@dataclass(frozen=True)
class RangeStream:
    """A sensor's ranges to several beacons, fused one reading at a time.

    A reading r to beacon b is corrected to z = (r − bias_m) / scale with variance
    σ² / scale² (σ² the configured variance, or the reading's own), then fused with
    ``models[b]`` (h(x) = ‖p + R_wb t_bs − b‖). Readings of unknown beacons, or without a
    variance when none is configured, are unusable. When the range models hold the scale and
    bias themselves (estimated as states, see :class:`~vind.models.RangeMeasurement`), the
    stream's scale and bias are 1 and 0: the raw reading r with its variance σ² is fused.

    With ``huber``, a reading whose NIS exceeds the gate is down-weighted instead of dropped
    (Huber's weight on the Mahalanobis distance d = √NIS with threshold c = √gate): it is fused
    with R' = R + (d/c − 1) S, i.e. with its innovation covariance inflated to S' = (d/c) S.

    Attributes:
        name: stream name (unique in the core).
        sensor: sensor name.
        models: beacon id -> its range model (beacon position, the antenna's lever arm).
        variance_m2: variance of a reading [m²], or None to use each reading's own.
        scale, bias_m: the readings' model r = scale · d + bias_m.
        nis_gate: Mahalanobis (NIS) threshold; None = no gating.
        time_offset_ns: added to the stamps.
        timeout_s: missing after this long without data.
        huber: down-weight the readings beyond the gate instead of rejecting them (needs
            ``nis_gate``).
    """

    name: str
    sensor: str
    models: Mapping[int, MeasurementModel]
    variance_m2: float | None = None
    scale: float = 1.0
    bias_m: float = 0.0
    nis_gate: float | None = None
    time_offset_ns: int = 0
    timeout_s: float = 1.0
    huber: bool = False

    def __post_init__(self) -> None:
        if not self.models:
            raise EstimationError(f"fusion: range stream {self.name!r} has no beacons")
        raw = {bool(getattr(m, "models_scale_and_bias", False)) for m in self.models.values()}
        if len(raw) > 1:
            raise EstimationError(
                f"fusion: range stream {self.name!r}: either every beacon's range model holds "
                "the scale and bias or none does"
            )
        if raw == {True} and (self.scale != 1.0 or self.bias_m != 0.0):
            raise EstimationError(
                f"fusion: range stream {self.name!r}: its range models hold the scale and bias "
                f"(estimated or fixed), so the stream must not correct the readings too "
                f"(expected scale 1 and bias 0, got {self.scale} and {self.bias_m})"
            )
        if self.huber and self.nis_gate is None:
            raise EstimationError(
                f"fusion: range stream {self.name!r}: Huber down-weighting needs a NIS gate"
            )
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise EstimationError(
                f"fusion: range stream {self.name!r}: expected a scale > 0, got {self.scale}"
            )
        if self.variance_m2 is not None and not self.variance_m2 > 0:
            raise EstimationError(
                f"fusion: range stream {self.name!r}: expected a variance > 0 m², got "
                f"{self.variance_m2}"
            )


@dataclass
class StreamStats:
    """Per-stream counters, for diagnostics and the replay summary."""

    received: int = 0
    applied: int = 0
    gated: int = 0
    late: int = 0
    waiting: int = 0
    unusable: int = 0
    duplicate: int = 0
    #: applied updates down-weighted (Huber) because their NIS exceeded the gate
    downweighted: int = 0
    last_stamp_ns: int | None = None
    last_nis: float = math.nan
    nis_sum: float = 0.0
    nis_count: int = 0

    @property
    def mean_nis(self) -> float:
        return self.nis_sum / self.nis_count if self.nis_count else math.nan


@dataclass(frozen=True)
class _Event:
    key: tuple[int, int, int]  # (stamp_ns, stream index, seq)
    stream: int
    msg: SensorMessage | RangeReading  # stamps already shifted by the stream's offset


class RangeColumns(Protocol):
    """Ranges as columns (:class:`vind.interop.RangeBatch` is one): what
    :meth:`FusionCore.run_sequence` takes for a range stream."""

    @property
    def stamps_ns(self) -> NDArray[np.int64]: ...
    @property
    def range_m(self) -> FloatArray: ...
    @property
    def variance_m2(self) -> FloatArray: ...
    @property
    def beacon_id(self) -> NDArray[np.int64]: ...


class SequenceOutput(NamedTuple):
    """The belief on the output grid of :meth:`FusionCore.run_sequence`."""

    stamps_ns: NDArray[np.int64]
    states: FloatArray  # (K, dim_x)
    covariances: FloatArray  # (K, dim_dx, dim_dx)


class _State(NamedTuple):
    """Everything processing depends on, after one event (a tuple: made once per event)."""

    stamp_ns: int | None
    belief: Belief
    accel: FloatArray | None  # latest body-frame specific force
    gyro: FloatArray | None  # latest body-frame angular rate
    previous_pose: tuple[SensorMessage | None, ...]  # per stream: last pose (differential)
    first_pose: tuple[SensorMessage | None, ...]  # per stream: first pose (relative)


class FusionCore:
    """One filter's belief fed by any number of asynchronous streams.

    Args:
        filter: a filter of the bank (KF, EKF, UKF).
        motion_model: the motion model.
        x0, P0: initial belief (P0 may be its diagonal).
        inputs: IMU streams driving the time update (needed iff the model has inputs).
        measurements: measurement streams.
        ranges: range streams (ranges to beacons).
        lag_window_s: how far back a late message is still fused correctly.
        max_dt_s: longest single prediction step (longer gaps are split into equal steps).
    """

    def __init__(
        self,
        filter: BayesFilter,
        motion_model: MotionModel,
        x0: Sequence[float] | FloatArray,
        P0: Sequence[float] | FloatArray,
        inputs: Sequence[InputStream] = (),
        measurements: Sequence[MeasurementStream] = (),
        ranges: Sequence[RangeStream] = (),
        *,
        lag_window_s: float = 1.0,
        max_dt_s: float = 0.1,
    ) -> None:
        from vind.filters import belief_from

        self.filter = filter
        self.motion_model = motion_model
        self.inputs = tuple(inputs)
        self.measurements = tuple(measurements)
        self.ranges = tuple(ranges)
        names = [s.name for s in self.inputs] + [s.name for s in self.measurements]
        names += [s.name for s in self.ranges]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise EstimationError(f"fusion: stream names must be unique, repeated: {dupes}")
        self._index = {n: i for i, n in enumerate(names)}
        self._n_inputs = len(self.inputs)
        self._n_updates = self._n_inputs + len(self.measurements)  # index of the first range
        needs = set(motion_model.input_names)
        self._needs_accel = bool(needs & {"a_x", "a_y", "a_z"})
        self._needs_gyro = bool(needs & {"omega_x", "omega_y", "omega_z"})
        if needs and not self.inputs:
            raise EstimationError(
                f"fusion: motion model {motion_model.name!r} is driven by an IMU "
                f"(u = {', '.join(motion_model.input_names)}) but no input stream is configured"
            )
        if not needs and self.inputs:
            raise EstimationError(
                f"fusion: motion model {motion_model.name!r} takes no input; "
                f"stream(s) {', '.join(s.name for s in self.inputs)} cannot drive it"
            )
        parts = {s.part for s in self.inputs}
        if self._needs_accel and InputPart.ACCEL not in parts:
            raise EstimationError(f"fusion: {motion_model.name!r} needs an accelerometer input")
        if self._needs_gyro and InputPart.GYRO not in parts:
            raise EstimationError(f"fusion: {motion_model.name!r} needs a gyro input")
        for m in self.measurements:
            if m.model.motion_model is not motion_model:
                raise EstimationError(
                    f"fusion: measurement stream {m.name!r} is bound to another motion model"
                )
        for r in self.ranges:
            if any(model.motion_model is not motion_model for model in r.models.values()):
                raise EstimationError(
                    f"fusion: range stream {r.name!r} is bound to another motion model"
                )
        self.lag_window_ns = int(lag_window_s * 1e9)
        self.max_dt_s = float(max_dt_s)
        self._initial = _State(
            None,
            belief_from(motion_model, x0, P0),
            None,
            None,
            tuple(None for _ in names),
            tuple(None for _ in names),
        )
        self._events: list[_Event] = []
        self._keys: list[tuple[int, int, int]] = []
        self._states: list[_State] = []  # state after each event in _events
        self._floor: _State = self._initial  # state before the oldest event kept
        self._floor_key: tuple[int, int, int] | None = None
        self.stats: dict[str, StreamStats] = {n: StreamStats() for n in names}
        self._sensor_timeout: dict[str, float] = {}
        timeouts = [(s.sensor, s.timeout_s) for s in self.inputs]
        timeouts += [(m.sensor, m.timeout_s) for m in self.measurements]
        timeouts += [(r.sensor, r.timeout_s) for r in self.ranges]
        for sensor, timeout_s in timeouts:
            self._sensor_timeout[sensor] = max(self._sensor_timeout.get(sensor, 0.0), timeout_s)
        self._sensor_last: dict[str, int] = {}
        self._started_ns: int | None = None
        self.fused = 0
        self.rejected = 0

    # -- state -------------------------------------------------------------------------------

    @property
    def _current(self) -> _State:
        return self._states[-1] if self._states else self._floor

    @property
    def belief(self) -> Belief:
        """The belief after the newest event."""
        return self._current.belief

    @property
    def stamp_ns(self) -> int | None:
        """Stamp of the belief (None before the first event)."""
        return self._current.stamp_ns

    def reset(self, x0: Sequence[float] | FloatArray, P0: Sequence[float] | FloatArray) -> None:
        """Forget the history and restart from (x0, P0) at the next event."""
        from vind.filters import belief_from

        n = len(self._index)
        self._initial = _State(
            None,
            belief_from(self.motion_model, x0, P0),
            None,
            None,
            tuple(None for _ in range(n)),
            tuple(None for _ in range(n)),
        )
        self._events.clear()
        self._keys.clear()
        self._states.clear()
        self._floor = self._initial
        self._floor_key = None

    def set_state(self, x: Sequence[float] | FloatArray, P: Sequence[float] | FloatArray) -> None:
        """Replace the current belief (set-pose): history before now is dropped."""
        from vind.filters import belief_from

        cur = self._current
        self._floor = _State(
            cur.stamp_ns,
            belief_from(self.motion_model, x, P),
            cur.accel,
            cur.gyro,
            cur.previous_pose,
            cur.first_pose,
        )
        self._floor_key = self._keys[-1] if self._keys else self._floor_key
        self._events.clear()
        self._keys.clear()
        self._states.clear()

    # -- feeding ---------------------------------------------------------------------------

    def time_offset_ns(self, stream: str) -> int:
        """The time offset added to a stream's stamps [ns]."""
        offsets = {s.name: s.time_offset_ns for s in self.inputs}
        offsets |= {s.name: s.time_offset_ns for s in self.measurements}
        offsets |= {s.name: s.time_offset_ns for s in self.ranges}
        try:
            return offsets[stream]
        except KeyError:
            raise EstimationError(f"fusion: unknown stream {stream!r}") from None

    def stream_index(self, stream: str) -> int:
        """A stream's index: events of equal stamps are processed in this order."""
        try:
            return self._index[stream]
        except KeyError:
            raise EstimationError(
                f"fusion: unknown stream {stream!r}; expected one of {', '.join(self._index)}"
            ) from None

    def push(self, stream: str, msg: SensorMessage | RangeReading) -> Outcome:
        """Feed one message (a :class:`RangeReading` for a range stream) of a stream; returns
        what became of it."""
        try:
            idx = self._index[stream]
        except KeyError:
            raise EstimationError(
                f"fusion: unknown stream {stream!r}; expected one of {', '.join(self._index)}"
            ) from None
        if (idx >= self._n_updates) != isinstance(msg, RangeReading):
            wanted = "a RangeReading" if idx >= self._n_updates else "a SensorMessage"
            raise EstimationError(
                f"fusion: stream {stream!r} takes {wanted}, got a {type(msg).__name__}"
            )
        st = self.stats[stream]
        st.received += 1
        spec: InputStream | MeasurementStream | RangeStream
        if idx < self._n_inputs:
            spec = self.inputs[idx]
        elif idx < self._n_updates:
            spec = self.measurements[idx - self._n_inputs]
        else:
            spec = self.ranges[idx - self._n_updates]
        stamp = msg.stamp_ns + spec.time_offset_ns
        if spec.time_offset_ns and isinstance(msg, RangeReading):
            msg = dataclasses.replace(msg, stamp_ns=stamp)
        elif spec.time_offset_ns and isinstance(msg, SensorMessage):
            msg = _shifted(msg, spec.time_offset_ns)
        key = (stamp, idx, msg.seq)
        last = self._sensor_last.get(spec.sensor)
        if last is None or stamp > last:
            self._sensor_last[spec.sensor] = stamp
        if self._started_ns is None:
            self._started_ns = stamp
        newest = self._keys[-1] if self._keys else self._floor_key
        if newest is not None and stamp < newest[0] - self.lag_window_ns:
            st.late += 1
            return Outcome.LATE
        if self._floor_key is not None and key <= self._floor_key:
            st.late += 1
            return Outcome.LATE
        pos = bisect.bisect_left(self._keys, key)
        if pos < len(self._keys) and self._keys[pos] == key:
            st.duplicate += 1
            return Outcome.DUPLICATE
        event = _Event(key, idx, msg)
        if pos == len(self._keys):
            before = self._current
            state, outcome = self._apply(before, event)
            self._events.append(event)
            self._keys.append(key)
            self._states.append(state)
        else:  # out of order: rewind and re-apply everything after it
            before = self._states[pos - 1] if pos else self._floor
            self._events.insert(pos, event)
            self._keys.insert(pos, key)
            del self._states[pos:]
            state, outcome = self._apply(before, event)
            self._states.append(state)
            for later in self._events[pos + 1 :]:
                state, _ = self._apply(state, later, replay=True)
                self._states.append(state)
        self._count(st, outcome)
        self._trim()
        return outcome

    def run_sequence(
        self,
        streams: Sequence[tuple[str, MessageBatch | RangeColumns]],
        *,
        output_period_ns: int,
        predict_to_now: bool,
    ) -> SequenceOutput | None:
        """Fuse whole streams in one compiled pass; the replay's fast path.

        The events of every stream are put in the core's order, (stamp, stream, seq), and each
        is processed exactly as :meth:`push` would (same kernels, same arguments, bit-identical
        beliefs, outcomes and counters), with the belief sampled on the output grid as the
        replay samples it: at every multiple of ``output_period_ns`` after the first stamp,
        predicted to it (``predict_to_now``) or the newest belief at its own stamp.

        Afterwards the core holds the final belief with its history collapsed: a message older
        than the last one fused here is late.

        Differential and relative pose streams are turned into what is fused first, in Python,
        with the functions :meth:`push` uses (about 20 µs a pose); the rest is compiled.

        Returns None, leaving the core untouched, when the pass does not apply: a core that has
        already been fed, a linear KF, or a batch whose shape does not fit its stream; the
        caller then pushes message by message.
        """
        from vind.filters import ExtendedKalmanFilter, UnscentedKalmanFilter
        from vind.filters.base import check_status, gate_value
        from vind.node import _sequence as seq

        if self._events or self._floor is not self._initial or self._started_ns is not None:
            return None
        if isinstance(self.filter, ExtendedKalmanFilter):
            fkind, ukf = seq.FILTER_EKF, np.zeros(3)
        elif isinstance(self.filter, UnscentedKalmanFilter):
            fkind = seq.FILTER_UKF
            ukf = np.array([self.filter.alpha, self.filter.beta, self.filter.kappa])
        else:
            return None
        pose_streams = {
            self._n_inputs + j
            for j, m in enumerate(self.measurements)
            if m.differential or m.relative
        }
        mm = self.motion_model
        n_streams = len(self._index)
        role = np.full(n_streams, seq.ROLE_MEAS, dtype=np.int64)
        rot = np.tile(np.eye(3), (n_streams, 1, 1))
        size = np.zeros((n_streams, 2), dtype=np.int64)
        noise_on = np.zeros(n_streams, dtype=np.int64)
        noise = np.zeros((n_streams, 6, 6))
        gate = np.full(n_streams, math.inf)
        rng = np.zeros((n_streams, 5))
        rng[:, 0] = 1.0
        models: list[MeasurementModel] = []
        model_row = np.full(n_streams, -1, dtype=np.int64)
        beacon_rows: dict[int, dict[int, int]] = {}
        for i, s in enumerate(self.inputs):
            role[i] = seq.ROLE_ACCEL if s.part is InputPart.ACCEL else seq.ROLE_GYRO
            rot[i] = s.R_body_sensor
        for j, m in enumerate(self.measurements):
            i = self._n_inputs + j
            size[i] = (m.model.value_size, m.model.dim)
            if m.model.dim > 6 or m.model.value_size > 7:
                return None
            if m.noise is not None:
                if m.noise.shape != (m.model.dim, m.model.dim):
                    return None
                noise_on[i] = 1
                noise[i, : m.model.dim, : m.model.dim] = m.noise
            gate[i] = gate_value(m.nis_gate)
            model_row[i] = len(models)
            models.append(m.model)
        for j, r in enumerate(self.ranges):
            i = self._n_updates + j
            role[i] = seq.ROLE_RANGE
            size[i] = (1, 1)
            gate[i] = gate_value(r.nis_gate)
            has_var = r.variance_m2 is not None
            rng[i] = (
                r.scale,
                r.bias_m,
                1.0 if has_var else 0.0,
                r.variance_m2 or 0.0,
                1.0 if r.huber else 0.0,
            )
            beacon_rows[i] = {}
            for beacon, model in r.models.items():
                beacon_rows[i][beacon] = len(models)
                models.append(model)
        n_f = max([m.fparams.size for m in models] or [1])
        m_iprm = np.zeros((max(len(models), 1), models[0].iparams.size if models else 1), np.int64)
        m_fprm = np.zeros((max(len(models), 1), n_f))
        for k, model in enumerate(models):
            if model.iparams.size != m_iprm.shape[1]:
                return None
            m_iprm[k] = model.iparams
            m_fprm[k, : model.fparams.size] = model.fparams
        # the events, in the core's key order
        stamps: list[NDArray[np.int64]] = []
        stream_of: list[NDArray[np.int64]] = []
        seqs: list[NDArray[np.int64]] = []
        mrows: list[NDArray[np.int64]] = []
        total = sum(len(b.stamps_ns) for _, b in streams)
        vals = np.full((total, 7), np.nan)
        cov = np.zeros((total, 6, 6))
        masks = np.zeros(total, dtype=np.int64)
        pose_batches: dict[int, tuple[MessageBatch, int]] = {}  # differential/relative streams
        off = 0
        for name, b in streams:
            idx = self._index.get(name)
            if idx is None:
                raise EstimationError(
                    f"fusion: unknown stream {name!r}; expected one of {', '.join(self._index)}"
                )
            n = len(b.stamps_ns)
            if idx >= self._n_updates:
                if isinstance(b, MessageBatch):
                    raise EstimationError(
                        f"fusion: stream {name!r} takes ranges, got a {b.kind.value} batch"
                    )
                vals[off : off + n, 0] = b.range_m
                vals[off : off + n, 1] = b.variance_m2
                table = beacon_rows[idx]
                ids, inverse = np.unique(np.asarray(b.beacon_id, np.int64), return_inverse=True)
                rows = np.array([table.get(int(v), -1) for v in ids], dtype=np.int64)
                mrows.append(rows[inverse].reshape(n) if n else np.zeros(0, np.int64))
                seqs.append(np.arange(n, dtype=np.int64))
            else:
                if not isinstance(b, MessageBatch):
                    raise EstimationError(f"fusion: stream {name!r} takes messages, got ranges")
                vs = b.values.shape[1] if b.values.ndim == 2 else 0
                d = b.covariance.shape[1] if b.covariance.ndim == 3 else 0
                if idx < self._n_inputs:
                    if n and vs < 6:
                        return None
                elif idx in pose_streams:
                    if (
                        b.kind not in (MessageKind.POSE2D, MessageKind.POSE3D)
                        or idx in pose_batches
                    ):
                        return None
                    pose_batches[idx] = (b, off)  # turned into what is fused after sorting
                elif n and (vs, d) != tuple(size[idx]):
                    return None
                if n:
                    vals[off : off + n, : min(vs, 7)] = b.values[:, :7]
                    cov[off : off + n, : min(d, 6), : min(d, 6)] = b.covariance[:, :6, :6]
                    masks[off : off + n] = b.mask
                mrows.append(np.full(n, model_row[idx], dtype=np.int64))
                seqs.append(
                    np.arange(n, dtype=np.int64) if b.seq is None else b.seq.astype(np.int64)
                )
            stamps.append(np.asarray(b.stamps_ns, dtype=np.int64) + self.time_offset_ns(name))
            stream_of.append(np.full(n, idx, dtype=np.int64))
            off += n
        ev_stamp = np.concatenate(stamps) if stamps else np.zeros(0, np.int64)
        ev_stream = np.concatenate(stream_of) if stamps else np.zeros(0, np.int64)
        ev_seq = np.concatenate(seqs) if stamps else np.zeros(0, np.int64)
        ev_model = np.concatenate(mrows) if stamps else np.zeros(0, np.int64)
        order = np.lexsort((ev_seq, ev_stream, ev_stamp))
        ev_stamp, ev_stream, ev_seq = ev_stamp[order], ev_stream[order], ev_seq[order]
        ev_model = np.ascontiguousarray(ev_model[order])
        ev_row = order.astype(np.int64)
        ev_pre = np.zeros(total, dtype=np.int64)
        if pose_batches:
            vals, cov, masks = self._pose_events(
                pose_batches, ev_stamp, ev_stream, ev_seq, ev_row, ev_pre, vals, cov, masks
            )
        names = ("a_x", "a_y", "a_z", "omega_x", "omega_y", "omega_z")
        u_src = np.array([names.index(u) for u in mm.input_names], dtype=np.int64)
        needs = np.array([self._needs_accel, self._needs_gyro], dtype=np.int64)
        period = int(output_period_ns)
        if period <= 0:
            raise EstimationError(f"fusion: expected an output period > 0 ns, got {period}")
        cap = 3 + (int(ev_stamp[-1] - ev_stamp[0]) // period if total else 0)
        out_t = np.zeros(cap, dtype=np.int64)
        out_x = np.zeros((cap, mm.dim_x))
        out_P = np.zeros((cap, mm.dim_dx, mm.dim_dx))
        outcome = np.zeros(total, dtype=np.int64)
        s_nis = np.zeros((n_streams, 4))
        s_nis[:, 2] = math.nan
        fin_x = np.zeros(mm.dim_x)
        fin_P = np.zeros((mm.dim_dx, mm.dim_dx))
        fin_in = np.zeros((2, 3))
        fin_i = np.zeros(6, dtype=np.int64)
        x0, P0 = self._initial.belief
        iters = getattr(self.filter, "mean_iterations", 1) if mm.dim_x != mm.dim_dx else 1
        status, n_out, failed = seq.run_sequence(
            fkind, ukf, int(iters), mm.kernel_id, mm.dim_dx, mm.params, mm.Qc, u_src, needs,
            self.max_dt_s, np.array(x0), np.array(P0), ev_stamp, ev_stream, ev_seq, ev_row,
            ev_model, ev_pre, vals, cov, masks, role, rot, size, noise_on, noise, gate, rng, m_iprm,
            m_fprm, period, bool(predict_to_now), out_t, out_x, out_P, outcome, s_nis, fin_x,
            fin_P, fin_in, fin_i,
        )  # fmt: skip
        if status:
            where = f"{type(self.filter).__name__}.predict to {int(ev_stamp[failed])} ns"
            check_status(status, where)
        self._absorb_sequence(ev_stamp, ev_stream, ev_seq, outcome, s_nis, fin_x, fin_P, fin_in,
                              fin_i)  # fmt: skip
        return SequenceOutput(out_t[:n_out].copy(), out_x[:n_out].copy(), out_P[:n_out].copy())

    def _pose_events(
        self,
        pose_batches: Mapping[int, tuple[MessageBatch, int]],
        ev_stamp: NDArray[np.int64],
        ev_stream: NDArray[np.int64],
        ev_seq: NDArray[np.int64],
        ev_row: NDArray[np.int64],
        ev_pre: NDArray[np.int64],
        vals: FloatArray,
        cov: FloatArray,
        masks: NDArray[np.int64],
    ) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
        """Differential and relative poses for :meth:`run_sequence`: each stream's poses turned
        into what :meth:`_apply_measurement` fuses (the same functions on the same messages, in
        the same order), appended to the value tables; ``ev_row`` then points at them, and
        ``ev_pre`` marks a differential stream's first pose (1: applied, nothing fused) and a
        pose at its predecessor's stamp (2: unusable). A pose before the inputs are complete
        (waiting) or a duplicate is left to the pass, which counts it as :meth:`push` does."""
        from vind.node import _sequence as seq

        n = ev_stamp.size
        dup = np.zeros(n, dtype=bool)
        if n > 1:
            dup[1:] = (
                (ev_stamp[1:] == ev_stamp[:-1])
                & (ev_stream[1:] == ev_stream[:-1])
                & (ev_seq[1:] == ev_seq[:-1])
            )
        # the first event after which the inputs are complete (as the pass finds it)
        ready_from = 0
        if self._needs_accel or self._needs_gyro:
            first = {InputPart.ACCEL: -1, InputPart.GYRO: -1}
            for i in np.flatnonzero((ev_stream < self._n_inputs) & ~dup).tolist():
                spec = self.inputs[int(ev_stream[i])]
                if first[spec.part] >= 0:
                    continue
                r = int(ev_row[i])
                v = vals[r, :3] if spec.part is InputPart.ACCEL else vals[r, 3:6]
                rot = np.ascontiguousarray(spec.R_body_sensor, dtype=np.float64)
                if np.all(np.isfinite(_mv(rot, np.array(v, dtype=np.float64)))):
                    first[spec.part] = i
                if (first[InputPart.ACCEL] >= 0 or not self._needs_accel) and (
                    first[InputPart.GYRO] >= 0 or not self._needs_gyro
                ):
                    break
            needed = [first[InputPart.ACCEL]] if self._needs_accel else []
            needed += [first[InputPart.GYRO]] if self._needs_gyro else []
            ready_from = n if min(needed) < 0 else max(needed) + 1
        new_vals: list[FloatArray] = []
        new_cov: list[FloatArray] = []
        new_masks: list[int] = []
        base = vals.shape[0]
        for idx, (batch, off) in pose_batches.items():
            stream = self.measurements[idx - self._n_inputs]
            shift = stream.time_offset_ns
            first_pose: SensorMessage | None = None
            prev: SensorMessage | None = None
            for i in np.flatnonzero((ev_stream == idx) & ~dup).tolist():
                if i < ready_from:
                    continue  # waiting
                msg = batch.message(int(ev_row[i]) - off)
                if shift:
                    msg = _shifted(msg, shift)
                if stream.relative:
                    if first_pose is None:
                        first_pose = msg
                    msg = _relative_pose(first_pose, msg)
                if stream.differential:
                    a, prev = prev, msg
                    if a is None:
                        ev_pre[i] = seq.PRE_HELD
                        continue
                    twist = _velocity_between(a, msg)
                    if twist is None:
                        ev_pre[i] = seq.PRE_UNUSABLE
                        continue
                    msg = twist
                d = msg.covariance.shape[0]
                row = np.full(7, np.nan)
                row[: msg.values.size] = msg.values
                c = np.zeros((6, 6))
                c[:d, :d] = msg.covariance
                ev_row[i] = base + len(new_vals)
                new_vals.append(row)
                new_cov.append(c)
                new_masks.append(msg.mask)
        if not new_vals:
            return vals, cov, masks
        return (
            np.concatenate([vals, np.array(new_vals)]),
            np.concatenate([cov, np.array(new_cov)]),
            np.concatenate([masks, np.array(new_masks, dtype=np.int64)]),
        )

    def _absorb_sequence(
        self,
        ev_stamp: NDArray[np.int64],
        ev_stream: NDArray[np.int64],
        ev_seq: NDArray[np.int64],
        outcome: NDArray[np.int64],
        s_nis: FloatArray,
        fin_x: FloatArray,
        fin_P: FloatArray,
        fin_in: FloatArray,
        fin_i: NDArray[np.int64],
    ) -> None:
        """Counters and final state after :meth:`run_sequence`."""
        from vind.filters import Belief

        names = list(self._index)
        n_streams = len(names)
        counts = np.zeros((n_streams, 6), dtype=np.int64)
        np.add.at(counts, (ev_stream, outcome), 1)
        received = np.bincount(ev_stream, minlength=n_streams)
        for i, name in enumerate(names):
            st = self.stats[name]
            st.received += int(received[i])
            st.applied += int(counts[i, 0])
            st.gated += int(counts[i, 1])
            st.late += int(counts[i, 2])
            st.waiting += int(counts[i, 3])
            st.unusable += int(counts[i, 4])
            st.duplicate += int(counts[i, 5])
            st.downweighted += int(s_nis[i, 3])
            if s_nis[i, 1]:
                st.nis_sum += float(s_nis[i, 0])
                st.nis_count += int(s_nis[i, 1])
                st.last_nis = float(s_nis[i, 2])
        sensors = [s.sensor for s in self.inputs] + [m.sensor for m in self.measurements]
        sensors += [r.sensor for r in self.ranges]
        for i, sensor in enumerate(sensors):
            mine = ev_stamp[ev_stream == i]
            if mine.size:
                newest = int(mine.max())
                last = self._sensor_last.get(sensor)
                if last is None or newest > last:
                    self._sensor_last[sensor] = newest
        if ev_stamp.size:
            self._started_ns = int(ev_stamp[0])
            self._floor_key = (int(ev_stamp[-1]), int(ev_stream[-1]), int(ev_seq[-1]))
        self.fused += int(fin_i[4])
        self.rejected += int(fin_i[5])
        self._floor = _State(
            int(fin_i[1]) if fin_i[0] else None,
            Belief(fin_x, fin_P),
            fin_in[0].copy() if fin_i[2] else None,
            fin_in[1].copy() if fin_i[3] else None,
            self._initial.previous_pose,
            self._initial.first_pose,
        )

    @staticmethod
    def _count(st: StreamStats, outcome: Outcome) -> None:
        if outcome is Outcome.APPLIED:
            st.applied += 1
        elif outcome is Outcome.GATED:
            st.gated += 1
        elif outcome is Outcome.WAITING:
            st.waiting += 1
        elif outcome is Outcome.UNUSABLE:
            st.unusable += 1

    def _trim(self) -> None:
        """Drop events older than the lag window (keeping the state before the oldest kept)."""
        if not self._keys:
            return
        horizon = self._keys[-1][0] - self.lag_window_ns
        n = bisect.bisect_left(self._keys, (horizon, -1, -1))
        if n > 0:
            self._floor = self._states[n - 1]
            self._floor_key = self._keys[n - 1]
            del self._events[:n]
            del self._keys[:n]
            del self._states[:n]

    # -- processing ------------------------------------------------------------------------

    def _input_vector(self, accel: FloatArray | None, gyro: FloatArray | None) -> FloatArray:
        a = accel if accel is not None else np.zeros(3)
        w = gyro if gyro is not None else np.zeros(3)
        lookup = {
            "a_x": a[0],
            "a_y": a[1],
            "a_z": a[2],
            "omega_x": w[0],
            "omega_y": w[1],
            "omega_z": w[2],
        }
        return np.array([lookup[n] for n in self.motion_model.input_names], dtype=np.float64)

    def _ready(self, s: _State) -> bool:
        """Can the model be predicted from this state (inputs complete)?"""
        return (not self._needs_accel or s.accel is not None) and (
            not self._needs_gyro or s.gyro is not None
        )

    def _predict(self, s: _State, stamp_ns: int) -> Belief:
        """Belief of state s predicted to stamp_ns (stamp_ns ≥ s.stamp_ns)."""
        if s.stamp_ns is None or stamp_ns <= s.stamp_ns:
            return s.belief
        dt = (stamp_ns - s.stamp_ns) * 1e-9
        u = self._input_vector(s.accel, s.gyro) if self.motion_model.dim_u else None
        steps = max(1, math.ceil(dt / self.max_dt_s - 1e-9))
        b = s.belief
        for _ in range(steps):
            b = self.filter.predict(b, self.motion_model, u, dt / steps)
        return b

    def _apply(self, s: _State, e: _Event, replay: bool = False) -> tuple[_State, Outcome]:
        if e.stream < self._n_inputs:
            return self._apply_input(s, e)
        if e.stream < self._n_updates:
            return self._apply_measurement(s, e, replay)
        return self._apply_range(s, e, replay)

    def _apply_input(self, s: _State, e: _Event) -> tuple[_State, Outcome]:
        spec = self.inputs[e.stream]
        assert isinstance(e.msg, SensorMessage)
        v = e.msg.values
        # rotated with the kernel the compiled sequence pass uses too (numpy's ``@`` may take a
        # BLAS path with fused multiply-adds and round differently)
        rot = np.ascontiguousarray(spec.R_body_sensor, dtype=np.float64)
        if spec.part is InputPart.ACCEL:
            vec = _mv(rot, np.array(v[:3], dtype=np.float64))
        else:
            vec = _mv(rot, np.array(v[3:6], dtype=np.float64))
        if not np.all(np.isfinite(vec)):
            return s, Outcome.UNUSABLE
        ready = self._ready(s)
        belief = self._predict(s, e.key[0]) if ready else s.belief
        accel = vec if spec.part is InputPart.ACCEL else s.accel
        gyro = vec if spec.part is InputPart.GYRO else s.gyro
        stamp = e.key[0] if ready or self._ready_with(accel, gyro) else s.stamp_ns
        return _State(stamp, belief, accel, gyro, s.previous_pose, s.first_pose), Outcome.APPLIED

    def _ready_with(self, accel: FloatArray | None, gyro: FloatArray | None) -> bool:
        return (not self._needs_accel or accel is not None) and (
            not self._needs_gyro or gyro is not None
        )

    def _apply_measurement(self, s: _State, e: _Event, replay: bool) -> tuple[_State, Outcome]:
        k = e.stream
        spec = self.measurements[k - self._n_inputs]
        if not self._ready(s):
            return s, Outcome.WAITING
        msg: SensorMessage | None = e.msg if isinstance(e.msg, SensorMessage) else None
        assert msg is not None
        previous_pose, first_pose = s.previous_pose, s.first_pose
        if spec.relative:
            first = first_pose[k]
            if first is None:
                first = msg
                first_pose = (*first_pose[:k], msg, *first_pose[k + 1 :])
            msg = _relative_pose(first, msg)
        if spec.differential:
            prev = previous_pose[k]
            previous_pose = (*previous_pose[:k], msg, *previous_pose[k + 1 :])
            held = _State(s.stamp_ns, s.belief, s.accel, s.gyro, previous_pose, first_pose)
            if prev is None:  # the first pose only starts the differences
                return held, Outcome.APPLIED
            msg = _velocity_between(prev, msg)
            if msg is None:
                return held, Outcome.UNUSABLE
        prior = self._predict(s, e.key[0])
        stamp = e.key[0] if s.stamp_ns is None or e.key[0] > s.stamp_ns else s.stamp_ns
        unchanged = _State(stamp, prior, s.accel, s.gyro, previous_pose, first_pose)
        R = spec.noise if spec.noise is not None else _floored(msg.covariance, msg.mask)
        try:
            res = self.filter.update(
                prior, spec.model, msg.values, R, mask=msg.mask, nis_gate=spec.nis_gate
            )
        except EstimationError:
            return unchanged, Outcome.UNUSABLE
        if res.used.size == 0:
            return unchanged, Outcome.UNUSABLE
        st = self.stats[spec.name]
        if not replay:  # counters count first applications only, not re-applications
            st.last_nis = res.nis
            st.nis_sum += res.nis
            st.nis_count += 1
        if res.gated:
            if not replay:
                self.rejected += 1
            return unchanged, Outcome.GATED
        if not replay:
            self.fused += 1
        return _State(
            stamp, res.belief, s.accel, s.gyro, previous_pose, first_pose
        ), Outcome.APPLIED

    def _apply_range(self, s: _State, e: _Event, replay: bool) -> tuple[_State, Outcome]:
        spec = self.ranges[e.stream - self._n_updates]
        reading = e.msg
        assert isinstance(reading, RangeReading)
        if not self._ready(s):
            return s, Outcome.WAITING
        model = spec.models.get(reading.beacon_id)
        variance = spec.variance_m2 if spec.variance_m2 is not None else reading.variance_m2
        z = (reading.range_m - spec.bias_m) / spec.scale  # r = scale · d + bias
        if model is None or not (math.isfinite(z) and math.isfinite(variance)):
            return s, Outcome.UNUSABLE
        R = max(variance, MIN_VARIANCE) / (spec.scale * spec.scale)
        prior = self._predict(s, e.key[0])
        stamp = e.key[0] if s.stamp_ns is None or e.key[0] > s.stamp_ns else s.stamp_ns
        unchanged = _State(stamp, prior, s.accel, s.gyro, s.previous_pose, s.first_pose)
        try:
            res = self.filter.update(prior, model, [z], [[R]], nis_gate=spec.nis_gate)
        except EstimationError:
            return unchanged, Outcome.UNUSABLE
        if res.used.size == 0:
            return unchanged, Outcome.UNUSABLE
        st = self.stats[spec.name]
        if not replay:
            st.last_nis = res.nis
            st.nis_sum += res.nis
            st.nis_count += 1
        belief = res.belief
        if res.gated and spec.huber and spec.nis_gate is not None:
            # Huber: R' = R + (d/c − 1) S so that S' = (d/c) S, d = √NIS, c = √gate
            w = math.sqrt(res.nis / float(spec.nis_gate))
            R2 = R + (w - 1.0) * float(res.S[0, 0])
            try:
                res2 = self.filter.update(prior, model, [z], [[R2]])
            except EstimationError:
                return unchanged, Outcome.UNUSABLE
            if res2.used.size == 0:
                return unchanged, Outcome.UNUSABLE
            if not replay:
                st.downweighted += 1
            belief = res2.belief
        elif res.gated:
            if not replay:
                self.rejected += 1
            return unchanged, Outcome.GATED
        if not replay:
            self.fused += 1
        return _State(
            stamp, belief, s.accel, s.gyro, s.previous_pose, s.first_pose
        ), Outcome.APPLIED

    def warm_up(self) -> None:
        """Run one throwaway prediction and one update per measurement stream on a copy of the
        belief, with the array types live messages bring, so that the numba kernels compile
        (or load from their cache) now rather than inside the first callback of a live node."""
        b = self.belief
        u = np.zeros(self.motion_model.dim_u) if self.motion_model.dim_u else None
        self.filter.predict(b, self.motion_model, u, 0.01)
        for m in self.measurements:
            z = np.zeros(m.model.value_size)
            if m.model.value_size == 7:
                z[3] = 1.0  # identity quaternion
            R = np.eye(m.model.dim)
            for arr in (z, R):
                arr.flags.writeable = False  # as SensorMessage arrays are
            with contextlib.suppress(EstimationError):  # a degenerate dummy still compiled
                self.filter.update(b, m.model, z, R, mask=m.model.mask, nis_gate=m.nis_gate)
        for r in self.ranges:
            model = next(iter(r.models.values()))
            with contextlib.suppress(EstimationError):
                self.filter.update(b, model, [1.0], [[1.0]], nis_gate=r.nis_gate)

    # -- output ----------------------------------------------------------------------------

    def belief_at(self, stamp_ns: int) -> Belief:
        """The newest belief predicted to ``stamp_ns`` (not stored). Earlier stamps return the
        newest belief unchanged: the core never predicts backwards."""
        s = self._current
        if not self._ready(s):
            return s.belief
        return self._predict(s, stamp_ns)

    def missing_sensors(self, now_ns: int) -> list[str]:
        """Sensors whose newest data is older than their timeout at ``now_ns``."""
        out: list[str] = []
        for sensor, timeout in sorted(self._sensor_timeout.items()):
            last = self._sensor_last.get(sensor, self._started_ns)
            if last is None or now_ns - last > timeout * 1e9:
                out.append(sensor)
        return out

    def unobservable(self, missing: Sequence[str]) -> list[str]:
        """Quantities no live measurement sensor observes (position, heading, velocity)."""
        seen: set[str] = set()
        for m in self.measurements:
            if m.sensor in missing:
                continue
            seen |= m.observes or _observes(m.model, m.differential)
        if any(r.sensor not in missing for r in self.ranges):
            seen.add("position")
        needed = {"position", "heading"}
        return sorted(needed - seen)

    def estimate(self, stamp_ns: int | None = None, **meta: str) -> EstimateData:
        """The belief as an :class:`EstimateData` at ``stamp_ns`` (predicted) or its own stamp.

        ``meta`` may give frame_id, child_frame_id, filter (names for the message).
        """
        own = self.stamp_ns if self.stamp_ns is not None else 0
        when = own if stamp_ns is None else max(stamp_ns, own)
        b = self.belief_at(when) if when > own else self.belief
        mm = self.motion_model
        missing = self.missing_sensors(when)
        flags = EstimateFlag.NONE
        if self.fused:
            flags |= EstimateFlag.INITIALISED
        if when > own:
            flags |= EstimateFlag.PREDICTED
        if missing:
            flags |= EstimateFlag.SENSOR_MISSING
        if self.unobservable(missing):
            flags |= EstimateFlag.UNOBSERVABLE
        if not (np.all(np.isfinite(b.x)) and np.all(np.isfinite(b.P))):
            flags |= EstimateFlag.DIVERGED
        frame = meta.get("frame_id", "odom")
        child = meta.get("child_frame_id", "base_link")
        pose, twist = pose_view(mm, b, when, frame, child)
        return EstimateData.build(
            when,
            mm.state_names,
            b.x,
            mm.error_names,
            b.P,
            frame_id=frame,
            child_frame_id=child,
            filter=meta.get("filter", ""),
            motion_model=mm.name,
            pose=pose,
            twist=twist,
            status=flags,
            missing_sensors=tuple(missing),
            measurements_fused=self.fused,
            measurements_rejected=self.rejected,
        )


# --- helpers -------------------------------------------------------------------------------


def _shifted(msg: SensorMessage, offset_ns: int) -> SensorMessage:
    """``msg`` with its stamp shifted by a stream's time offset (the arrays shared)."""
    return SensorMessage(
        msg.kind,
        msg.stamp_ns + offset_ns,
        msg.values,
        msg.covariance,
        msg.mask,
        msg.frame_id,
        msg.source_id,
        msg.seq,
        msg.clock,
    )


def _floored(cov: FloatArray, mask: int) -> FloatArray:
    """``cov`` with the non-positive variances of the used components raised to
    :data:`MIN_VARIANCE` (their correlations dropped); ``cov`` itself when there are none."""
    bad = [i for i, v in enumerate(cov.diagonal().tolist()) if mask >> i & 1 and not v > 0.0]
    if not bad:
        return cov
    out = np.array(cov, dtype=np.float64)
    out[bad, :] = 0.0
    out[:, bad] = 0.0
    out[bad, bad] = MIN_VARIANCE
    return out


def _observes(model: MeasurementModel, differential: bool) -> frozenset[str]:
    names = {c for i, c in enumerate(model.components) if model.mask >> i & 1}
    out: set[str] = set()
    if differential:
        return frozenset({"velocity"} if names else set())
    if {"x", "y"} <= names or "range" in names:
        out.add("position")
    if "yaw" in names:
        out.add("heading")
    if names & {"vx", "vy", "vz", "yaw_rate"}:
        out.add("velocity")
    return frozenset(out)


def _yaw_of(m: SensorMessage) -> float:
    return float(m.values[2])


def _relative_pose(first: SensorMessage, msg: SensorMessage) -> SensorMessage:
    """``msg`` expressed relative to ``first``: T_first⁻¹ T_msg (2D or 3D)."""
    if msg.kind is MessageKind.POSE2D:
        c, s = math.cos(_yaw_of(first)), math.sin(_yaw_of(first))
        dx = msg.values[0] - first.values[0]
        dy = msg.values[1] - first.values[1]
        vals = [
            c * dx + s * dy,
            -s * dx + c * dy,
            float(wrap_angle(msg.values[2] - first.values[2])),
        ]
        Rz = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        cov = Rz @ msg.covariance @ Rz.T
    elif msg.kind is MessageKind.POSE3D:
        R0 = matrix_from_quat(first.values[3:])
        R1 = matrix_from_quat(msg.values[3:]) if np.all(np.isfinite(msg.values[3:])) else None
        p = R0.T @ (msg.values[:3] - first.values[:3])
        q = quat_from_matrix(R0.T @ R1) if R1 is not None else np.full(4, np.nan)
        vals = [*p.tolist(), *np.asarray(q).tolist()]
        B = np.zeros((6, 6))
        B[:3, :3] = R0.T
        B[3:, 3:] = np.eye(3)  # orientation error is in the sensor frame: unchanged
        cov = B @ msg.covariance @ B.T
    else:
        return msg
    return _sensor_message(
        msg.kind,
        msg.stamp_ns,
        vals,
        0.5 * (cov + cov.T),
        mask=msg.mask,
        frame_id=msg.frame_id,
        source_id=msg.source_id,
        seq=msg.seq,
    )


def _velocity_between(a: SensorMessage, b: SensorMessage) -> SensorMessage | None:
    """The sensor-frame twist that takes pose a to pose b (differential mode); covariance
    (C_a + C_b) / dt² mapped into the sensor frame. None if dt ≤ 0."""
    dt = (b.stamp_ns - a.stamp_ns) * 1e-9
    if dt <= 0:
        return None
    mask = a.mask & b.mask
    if b.kind is MessageKind.POSE2D:
        c, s = math.cos(_yaw_of(a)), math.sin(_yaw_of(a))
        dx, dy = b.values[0] - a.values[0], b.values[1] - a.values[1]
        vals = [
            (c * dx + s * dy) / dt,
            (-s * dx + c * dy) / dt,
            float(wrap_angle(b.values[2] - a.values[2])) / dt,
        ]
        Rz = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        cov = Rz @ (a.covariance + b.covariance) @ Rz.T / dt**2
        kind = MessageKind.TWIST2D
    else:
        Ra = matrix_from_quat(a.values[3:])
        Rb = matrix_from_quat(b.values[3:])
        v = Ra.T @ (b.values[:3] - a.values[:3]) / dt
        w = rotvec_from_matrix(Ra.T @ Rb) / dt
        vals = [*v.tolist(), *np.asarray(w).tolist()]
        B = np.zeros((6, 6))
        B[:3, :3] = Ra.T
        B[3:, 3:] = np.eye(3)
        cov = B @ (a.covariance + b.covariance) @ B.T / dt**2
        kind = MessageKind.TWIST3D
    return _sensor_message(
        kind,
        b.stamp_ns,
        vals,
        0.5 * (cov + cov.T),
        mask=mask,
        frame_id=b.frame_id,
        source_id=b.source_id,
        seq=b.seq,
    )


def pose_view(
    motion_model: MotionModel, belief: Belief, stamp_ns: int, frame_id: str, child_frame_id: str
) -> tuple[SensorMessage, SensorMessage]:
    """Pose3D (world) and Twist3D (body) views of a belief, with covariances propagated through
    the model's kinematics Jacobian; components the model does not hold are masked out."""
    # rows of J: position, orientation error, body velocity, body rate, body acceleration
    p, R, vb, wb, _ab, J = motion_model.body_kinematics(belief.x)
    kin = motion_model.kinematics
    Jp, Jth, Jv, Jw = J[0:3], J[3:6], J[6:9], J[9:12]
    Jpose = np.vstack([Jp, Jth])
    Jtw = np.vstack([Jv, Jw])
    cov_pose = Jpose @ belief.P @ Jpose.T
    cov_tw = Jtw @ belief.P @ Jtw.T
    pose_mask = (0b000111 if "position" in kin else 0) | (0b111000 if "orientation" in kin else 0)
    tw_mask = (0b000111 if "linear_velocity" in kin else 0) | (
        0b111000 if "angular_velocity" in kin else 0
    )
    q = np.asarray(quat_from_matrix(R))
    pose = _sensor_message(
        MessageKind.POSE3D,
        stamp_ns,
        [*p.tolist(), *q.tolist()],
        0.5 * (cov_pose + cov_pose.T),
        mask=pose_mask,
        frame_id=frame_id,
        source_id=child_frame_id,
    )
    twist = _sensor_message(
        MessageKind.TWIST3D,
        stamp_ns,
        [*vb.tolist(), *wb.tolist()],
        0.5 * (cov_tw + cov_tw.T),
        mask=tw_mask,
        frame_id=child_frame_id,
        source_id=child_frame_id,
    )
    return pose, twist
