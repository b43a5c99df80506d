"""The fusion core: asynchronous, late and out-of-order sensor data into one filter's belief.

Pure computation (no sockets, no clocks): the filter node feeds it live, ``vind replay`` feeds it
a recording, and both get the same numbers for the same messages, because the result depends
only on the *set* of messages received within the lag window, never on their arrival order.

The scheme (the design's, plus a bounded history):

* Inputs (IMU accelerometer and gyro streams of an IMU-driven motion model) are kept as they
  arrive; the motion model is driven with the latest input (zero-order hold) between stamps.
* A measurement is fused at its own stamp: the belief is predicted to it from the stored inputs,
  then updated.
* Every processed event leaves a checkpoint (*save*). An event older than the newest one
  processed rewinds to the last checkpoint before it and re-applies everything after it
  (*revert*); an event older than the lag window is counted and dropped, and checkpoints older
  than the window are let go (*expire*).
* Events are ordered by (stamp, stream, sequence number), so ties are broken the same way live
  and offline.
* A sensor's time offset shifts its stamps (``t_ref = t_sensor + time_offset``) before all this.

What an event does to the belief is decided by one compiled function,
:func:`vind.fusion.step.fuse_event`; this module keeps the history around it, and
:mod:`vind.fusion.batch` calls the same function in a loop over a whole recording.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vind.filters import BayesFilter, Belief, belief_from
from vind.filters.base import check_status
from vind.fusion import poses, step
from vind.fusion.codes import Outcome, Pre
from vind.fusion.state import KernelState, fresh_state
from vind.fusion.streams import (
    InputPart,
    InputStream,
    MeasurementStream,
    RangeStream,
    SequenceOutput,
    StreamStats,
)
from vind.fusion.table import StreamTable, build_table
from vind.layouts import MESSAGE_LAYOUTS
from vind.models import MotionModel
from vind.msg import EstimateData, EstimateFlag, MessageBatch, MessageKind, SensorMessage

__all__ = ["FusionCore"]

FloatArray = NDArray[np.float64]

_POSE_KINDS = (MessageKind.POSE2D, MessageKind.POSE3D)


@dataclass(frozen=True)
class _Event:
    key: tuple[int, int, int]  # (stamp_ns, stream index, seq)
    stream: int
    msg: SensorMessage  # stamp already shifted by the stream's offset


class _Result(NamedTuple):
    """What one event did, as the counters count it."""

    outcome: Outcome
    nis_counted: bool
    nis: float
    downweighted: int
    fused: int
    rejected: int
    dof: int  # components the update used (the NIS's degrees of freedom), 0 without a NIS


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

    Raises:
        ValueError: streams that do not fit the model (repeated names, inputs missing or
            not taken, a stream bound to another model instance).
        TypeError: a filter the kernels do not run, or a KF with nonlinear models.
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
        self.filter = filter
        self.motion_model = motion_model
        self.inputs = tuple(inputs)
        self.measurements = tuple(measurements)
        self.ranges = tuple(ranges)
        names = [s.name for s in self.inputs] + [s.name for s in self.measurements]
        names += [s.name for s in self.ranges]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"fusion: stream names must be unique, repeated: {dupes}")
        self._index = {n: i for i, n in enumerate(names)}
        self._name_list = names
        self._n_inputs = len(self.inputs)
        self._n_updates = self._n_inputs + len(self.measurements)  # index of the first range
        self._check_streams()
        if not (math.isfinite(max_dt_s) and max_dt_s > 0):
            raise ValueError(f"fusion: expected max_dt_s > 0, got {max_dt_s}")
        self.lag_window_ns = int(lag_window_s * 1e9)
        self.max_dt_s = float(max_dt_s)
        self.table: StreamTable = build_table(
            filter, motion_model, self.inputs, self.measurements, self.ranges, self.max_dt_s
        )
        self._tab = self.table.kernel_table()
        self._z = np.full(self.table.n_values, math.nan)
        self._c = np.zeros((self.table.n_dim, self.table.n_dim))
        self._info = np.zeros(step.INFO_SIZE)
        self._initial = fresh_state(belief_from(motion_model, x0, P0), len(names))
        self._events: list[_Event] = []
        self._keys: list[tuple[int, int, int]] = []
        self._states: list[KernelState] = []  # state after each event in _events
        self._results: list[_Result] = []  # what each event in _events did, as counted
        self._floor: KernelState = self._initial  # state before the oldest event kept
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

    def _check_streams(self) -> None:
        mm = self.motion_model
        needs = set(mm.input_names)
        needs_accel = bool(needs & {"a_x", "a_y", "a_z"})
        needs_gyro = bool(needs & {"omega_x", "omega_y", "omega_z"})
        if needs and not self.inputs:
            raise ValueError(
                f"fusion: motion model {mm.name!r} is driven by an IMU "
                f"(u = {', '.join(mm.input_names)}) but no input stream is configured"
            )
        if not needs and self.inputs:
            raise ValueError(
                f"fusion: motion model {mm.name!r} takes no input; "
                f"stream(s) {', '.join(s.name for s in self.inputs)} cannot drive it"
            )
        parts = {s.part for s in self.inputs}
        if needs_accel and InputPart.ACCEL not in parts:
            raise ValueError(f"fusion: {mm.name!r} needs an accelerometer input")
        if needs_gyro and InputPart.GYRO not in parts:
            raise ValueError(f"fusion: {mm.name!r} needs a gyro input")
        for m in self.measurements:
            if m.model.motion_model is not mm:
                raise ValueError(
                    f"fusion: measurement stream {m.name!r} is bound to another motion model"
                )
        for r in self.ranges:
            if any(model.motion_model is not mm for model in r.models.values()):
                raise ValueError(
                    f"fusion: range stream {r.name!r} is bound to another motion model"
                )

    # -- state -------------------------------------------------------------------------------

    @property
    def _current(self) -> KernelState:
        return self._states[-1] if self._states else self._floor

    @property
    def belief(self) -> Belief:
        """The belief after the newest event."""
        return self._current.belief

    @property
    def stamp_ns(self) -> int | None:
        """Stamp of the belief (None before the first event)."""
        return self._current.stamp_ns

    @property
    def fed(self) -> bool:
        """Has the core been given any event since it was made?"""
        return self._started_ns is not None or self._floor is not self._initial

    def reset(self, x0: Sequence[float] | FloatArray, P0: Sequence[float] | FloatArray) -> None:
        """Forget the history and restart from (x0, P0) at the next event."""
        self._initial = fresh_state(belief_from(self.motion_model, x0, P0), len(self._index))
        self._events.clear()
        self._keys.clear()
        self._states.clear()
        self._results.clear()
        self._floor = self._initial
        self._floor_key = None

    def set_state(self, x: Sequence[float] | FloatArray, P: Sequence[float] | FloatArray) -> None:
        """Replace the current belief (set-pose): history before now is dropped."""
        cur = self._current
        b = belief_from(self.motion_model, x, P)
        self._floor = KernelState(
            np.array(b.x, dtype=np.float64),
            np.array(b.P, dtype=np.float64),
            cur.si.copy(),
            cur.sin.copy(),
            cur.previous_pose,
            cur.first_pose,
        )
        self._floor_key = self._keys[-1] if self._keys else self._floor_key
        self._events.clear()
        self._keys.clear()
        self._states.clear()
        self._results.clear()

    # -- feeding ---------------------------------------------------------------------------

    def time_offset_ns(self, stream: str) -> int:
        """The time offset added to a stream's stamps [ns]."""
        return self._spec(self.stream_index(stream)).time_offset_ns

    def stream_index(self, stream: str) -> int:
        """A stream's index: events of equal stamps are processed in this order."""
        try:
            return self._index[stream]
        except KeyError:
            raise KeyError(
                f"fusion: unknown stream {stream!r}; expected one of {', '.join(self._index)}"
            ) from None

    def _spec(self, idx: int) -> InputStream | MeasurementStream | RangeStream:
        if idx < self._n_inputs:
            return self.inputs[idx]
        if idx < self._n_updates:
            return self.measurements[idx - self._n_inputs]
        return self.ranges[idx - self._n_updates]

    def check_kind(self, idx: int, stream: str, kind: MessageKind) -> None:
        """TypeError unless stream ``idx`` takes messages of ``kind`` (a programming error, not
        data): ranges for a range stream, Accel3D or Twist3D for an input, poses for a
        relative or differential stream, else the kind its measurement model has the sizes
        of. Both drivers check a message (or a batch) with this before anything is counted."""
        if (idx >= self._n_updates) != (kind is MessageKind.RANGE):
            wanted = "Range messages" if idx >= self._n_updates else "no Range messages"
            raise TypeError(f"fusion: stream {stream!r} takes {wanted}, got a {kind.value}")
        if idx >= self._n_updates:
            return
        layout = MESSAGE_LAYOUTS[kind]
        if idx < self._n_inputs:
            if layout.value_size < 6:
                raise TypeError(
                    f"fusion: input stream {stream!r} takes Accel3D or Twist3D messages, "
                    f"got a {kind.value}"
                )
            return
        spec = self.measurements[idx - self._n_inputs]
        if (spec.differential or spec.relative) and kind not in _POSE_KINDS:
            raise TypeError(
                f"fusion: stream {stream!r} (relative/differential) takes poses, got a {kind.value}"
            )
        model = spec.model
        if not spec.differential and (layout.value_size, layout.dim) != (
            model.value_size,
            model.dim,
        ):
            raise TypeError(
                f"fusion: stream {stream!r} ({type(model).__name__}) takes {model.value_size} "
                f"values and a {model.dim}×{model.dim} covariance, got a {kind.value}"
            )

    def push(self, stream: str, msg: SensorMessage) -> Outcome:
        """Feed one message of a stream (``Range`` messages for a range stream); returns what
        became of it.

        Raises:
            KeyError: an unknown stream.
            TypeError: a message the stream cannot take.
            EstimationError: a prediction that failed numerically.
        """
        idx = self.stream_index(stream)
        if not isinstance(msg, SensorMessage):
            raise TypeError(
                f"fusion: stream {stream!r} takes a SensorMessage, got {type(msg).__name__}"
            )
        self.check_kind(idx, stream, msg.kind)
        st = self.stats[stream]
        st.received += 1
        spec = self._spec(idx)
        stamp = msg.stamp_ns + spec.time_offset_ns
        if spec.time_offset_ns:
            msg = msg.shifted(spec.time_offset_ns)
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
        if pos == len(self._keys):  # save
            state, result = self._apply(self._current, event)
            self._events.append(event)
            self._keys.append(key)
            self._states.append(state)
            self._results.append(result)
        else:  # revert to the checkpoint before it, re-apply everything after it
            before = self._states[pos - 1] if pos else self._floor
            self._events.insert(pos, event)
            self._keys.insert(pos, key)
            del self._states[pos:]
            state, result = self._apply(before, event)
            self._states.append(state)
            self._results.insert(pos, result)
            for j in range(pos + 1, len(self._events)):
                later = self._events[j]
                state, again = self._apply(state, later)
                self._states.append(state)
                if again != self._results[j]:  # the late event changed what this one did
                    self._tally(later.stream, self._results[j], -1)
                    self._tally(later.stream, again, +1)
                    self._results[j] = again
        self._tally(idx, result, +1)
        if result.nis_counted:
            st.last_nis = result.nis
            st.last_nis_dof = result.dof
        self._expire()
        return result.outcome

    def run_sequence(
        self,
        streams: Sequence[tuple[str, MessageBatch]],
        *,
        output_period_ns: int,
        predict_to_now: bool,
    ) -> SequenceOutput:
        """Fuse whole streams in one compiled pass (the replay's path); see
        :func:`vind.fusion.batch.run_sequence`."""
        from vind.fusion.batch import run_sequence

        return run_sequence(
            self, streams, output_period_ns=output_period_ns, predict_to_now=predict_to_now
        )

    def _tally(self, stream: int, r: _Result, sign: int) -> None:
        """Add (sign +1) or take back (−1) what one event did to the counters: the counters
        always describe the events as last applied, so a late message that changes what a
        later one did (a gate decision, a wait for the inputs) leaves them as a replay of the
        same messages would."""
        st = self.stats[self._name_list[stream]]
        if r.outcome is Outcome.APPLIED:
            st.applied += sign
        elif r.outcome is Outcome.GATED:
            st.gated += sign
        elif r.outcome is Outcome.WAITING:
            st.waiting += sign
        elif r.outcome is Outcome.UNUSABLE:
            st.unusable += sign
        if r.nis_counted:
            st.nis_sum += sign * r.nis
            st.nis_count += sign
        st.downweighted += sign * r.downweighted
        self.fused += sign * r.fused
        self.rejected += sign * r.rejected

    def _expire(self) -> None:
        """Let go of events older than the lag window (keeping the state before the oldest
        kept)."""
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
            del self._results[:n]

    # -- processing ------------------------------------------------------------------------

    def _ready(self, s: KernelState) -> bool:
        return bool(step.inputs_ready(self.table.needs, s.si))

    def _apply(self, s: KernelState, e: _Event) -> tuple[KernelState, _Result]:
        k = e.stream
        msg = e.msg
        pre = Pre.NONE
        previous_pose, first_pose = s.previous_pose, s.first_pose
        z, c = self._z, self._c
        z.fill(math.nan)
        c.fill(0.0)
        mrow = int(self.table.model_row[k])
        bits = -1
        if k >= self._n_updates:  # a Range: values range, beacon id, ...; cov its variance
            z[:5] = msg.values
            c[0, 0] = msg.covariance[0, 0]
            mrow = self.table.beacon_rows[k].get(int(msg.values[1]), -1)
        else:
            if self._n_inputs <= k < self._n_updates and self._ready(s):
                spec = self.measurements[k - self._n_inputs]
                if spec.relative:
                    first = first_pose[k]
                    if first is None:
                        first = msg
                        first_pose = (*first_pose[:k], msg, *first_pose[k + 1 :])
                    msg = poses.relative_pose(first, msg)
                if spec.differential:
                    prev = previous_pose[k]
                    previous_pose = (*previous_pose[:k], msg, *previous_pose[k + 1 :])
                    if prev is None:  # the first pose only starts the differences
                        pre = Pre.HELD
                    else:
                        twist = poses.velocity_between(prev, msg)
                        if twist is None:
                            pre = Pre.UNUSABLE
                        else:
                            msg = twist
            vs = msg.values.size
            d = msg.covariance.shape[0]
            z[:vs] = msg.values
            c[:d, :d] = msg.covariance
            bits = int(msg.mask)
        ox = np.empty_like(s.x)
        oP = np.empty_like(s.P)
        osi = np.empty_like(s.si)
        osin = np.empty_like(s.sin)
        info = self._info
        status, oc = step.fuse_event(
            self._tab, s.x, s.P, s.si, s.sin, e.key[0], k, z, c, bits, mrow, int(pre), ox, oP,
            osi, osin, info,
        )  # fmt: skip
        if status:
            check_status(status, f"{type(self.filter).__name__}.predict to {e.key[0]} ns")
        result = _Result(
            Outcome(oc),
            bool(info[0]),
            float(info[1]),
            int(info[2]),
            int(info[3]),
            int(info[4]),
            int(info[5]),
        )
        return KernelState(ox, oP, osi, osin, previous_pose, first_pose), result

    def warm_up(self) -> None:
        """Run the compiled step, the prediction and the estimate's pose view once on a copy of
        the belief, so that they compile (or load from their cache) now rather than inside the
        first callback of a live node, where the delay would make the messages queued behind
        it late."""
        s = self._current
        scratch = KernelState(s.x.copy(), s.P.copy(), s.si.copy(), s.sin.copy(), (), ())
        if self._name_list:  # one call compiles the whole step, whatever the stream
            step.fuse_event(
                self._tab, scratch.x, scratch.P, scratch.si, scratch.sin, 0, 0,
                np.zeros(self.table.n_values), np.eye(self.table.n_dim), -1,
                int(self.table.model_row[0]), int(Pre.NONE), np.empty_like(s.x),
                np.empty_like(s.P), np.empty_like(s.si), np.empty_like(s.sin),
                np.zeros(step.INFO_SIZE),
            )  # fmt: skip
        step.predict_to(self._tab, scratch.x, scratch.P, scratch.si, scratch.sin, 0)
        poses.pose_view(self.motion_model, scratch.belief, 0, "", "")  # the estimate's kernels

    # -- output ----------------------------------------------------------------------------

    def belief_at(self, stamp_ns: int) -> Belief:
        """The newest belief predicted to ``stamp_ns`` (not stored). Earlier stamps return the
        newest belief unchanged: the core never predicts backwards."""
        s = self._current
        if not self._ready(s):
            return Belief(s.x, s.P)
        status, x, P = step.predict_to(self._tab, s.x, s.P, s.si, s.sin, int(stamp_ns))
        if status:
            check_status(status, f"{type(self.filter).__name__}.predict to {stamp_ns} ns")
        return Belief(x, P)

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
            seen |= m.observes or poses.observes(m.model, m.differential)
        if any(r.sensor not in missing for r in self.ranges):
            seen.add("position")
        needed = {"position", "heading"}
        return sorted(needed - seen)

    def estimate(
        self, stamp_ns: int | None = None, *, now_ns: int | None = None, **meta: str
    ) -> EstimateData:
        """The belief as an :class:`EstimateData` at ``stamp_ns`` (predicted) or its own stamp.

        ``now_ns``: the time at which sensors are judged missing (default: the estimate's
        stamp). Live, it is the clock's: when every sensor falls silent the belief's stamp
        stops with them, and judged there none would ever be missing.
        ``meta`` may give frame_id, child_frame_id, filter (names for the message).
        """
        own = self.stamp_ns if self.stamp_ns is not None else 0
        when = own if stamp_ns is None else max(stamp_ns, own)
        b = self.belief_at(when) if when > own else self.belief
        mm = self.motion_model
        missing = self.missing_sensors(when if now_ns is None else max(now_ns, when))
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
        pose, twist = poses.pose_view(mm, b, when, frame, child)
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
