"""``vind doctor``: the usual mistakes in a recording, each named with its fix.

:func:`check_recording` looks at every stream of a :class:`~vind.interop.Recording` (and, with
the configuration, at what the configuration says about the sensor bound to it) and returns
:class:`Finding` s:

============  ===================================================================================
``clock``     the sender's clock runs ahead of the recorder's (stamps after their receive time)
              or far behind it: clocks out of sync between hosts
``stamps``    stamps repeated or going backwards
``covariance``  variances of exactly zero or of 1e6 and more (the "unknown" placeholder of some
              drivers) on components the message says are in use
``lost``      gaps in the publishers' sequence numbers
``gravity``   an accelerometer whose readings hold no gravity while the configuration removes
              it (``remove_gravity: true``), or gravity on another axis than the configured
              mounting (``extrinsic``) puts it
``gyro-bias`` a gyro whose mean rate over its stillest second is larger than a gyro bias should be
``rate``      a sensor whose rate differs from its configured ``rate_hz`` by more than 20 %
============  ===================================================================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vind.msg import MessageKind

__all__ = ["Finding", "check_recording", "check_stream", "format_findings"]

#: Stamps more than this after their receive time mean the sender's clock is ahead [s].
FUTURE_TOLERANCE_S = 0.05
#: A mean receive delay longer than this means the sender's clock is behind (or a backlog) [s].
LAG_TOLERANCE_S = 1.0
#: Variances at or above this are placeholders, not measurements.
HUGE_VARIANCE = 1e6
#: A gyro bias above this [rad/s] (about 3 °/s) is a mistake or a sensor at fault.
GYRO_BIAS_LIMIT = 0.05
GRAVITY = 9.80665


@dataclass(frozen=True, slots=True)
class Finding:
    """One mistake: which check, in which stream, what was seen, how to fix it."""

    check: str
    stream: str
    problem: str
    fix: str


def _receive(rec: Any, stream: str) -> Any:
    got = rec.receive_stamps_ns.get(stream)
    return got if got is not None else rec.receive_stamps_ns.get(stream.partition("#")[0])


def _timing(
    name: str, t: np.ndarray, recv: Any, seq: Any, *, compare_clocks: bool = True
) -> list[Finding]:
    out: list[Finding] = []
    dt = np.diff(t)
    back = int(np.sum(dt < 0))
    same = int(np.sum(dt == 0))
    has_recv = recv is not None and len(recv) == len(t)
    if has_recv:
        # readers hand the messages sorted by stamp: a stamp that went backwards in arrival
        # order shows as a receive time going backwards here
        back += int(np.sum(np.diff(np.asarray(recv, dtype=np.int64)) < 0))
    if back or same:
        out.append(
            Finding(
                "stamps",
                name,
                f"{same} stamps repeated and {back} going backwards out of {len(t)}",
                "stamp each message once, at its time of validity, from one monotonic clock; "
                "a driver that buffers or re-sends readings must not reorder or re-stamp them",
            )
        )
    if has_recv and compare_clocks:
        d_s = (np.asarray(recv, dtype=np.int64) - t) * 1e-9
        ahead = float(-np.min(d_s))
        if ahead > FUTURE_TOLERANCE_S:
            n = int(np.sum(d_s < -FUTURE_TOLERANCE_S))
            out.append(
                Finding(
                    "clock",
                    name,
                    f"{n} stamps in the future: up to {ahead * 1e3:.0f} ms after the time they "
                    "were received (the sender's clock runs ahead of the receiver's)",
                    "synchronise the hosts' clocks (chrony/PTP), or stamp with the receiving "
                    "host's clock (clock: boot) and set the sensor's time_offset_s",
                )
            )
        lag = float(np.median(d_s))
        if lag > LAG_TOLERANCE_S:
            out.append(
                Finding(
                    "clock",
                    name,
                    f"received {lag:.2f} s after their stamps (median): the sender's clock is "
                    "behind the receiver's, or messages queue up",
                    "synchronise the hosts' clocks; if the delay is real, set the sensor's "
                    "time_offset_s and the filter's lag window above it",
                )
            )
    if seq is not None and len(seq) > 1:
        s = np.asarray(seq, dtype=np.int64)
        if recv is not None and len(recv) == len(s):
            s = s[np.argsort(np.asarray(recv), kind="stable")]  # in arrival order
        ds = np.diff(s)
        lost = int(np.sum(ds[ds > 1] - 1))
        if lost:
            out.append(
                Finding(
                    "lost",
                    name,
                    f"{lost} messages lost ({100 * lost / (lost + len(seq)):.1f} %: gaps in the "
                    "sequence numbers)",
                    "raise the subscriber's high-water mark, lower the rate, or look for a slow "
                    "consumer or a lossy link (vind top shows losses live)",
                )
            )
    return out


def _covariance(name: str, b: Any) -> list[Finding]:
    var = np.diagonal(b.covariance, axis1=1, axis2=2)
    bits = np.arange(var.shape[1])
    used = ((b.mask[:, None] >> bits[None, :]) & 1).astype(bool)
    zero = int(np.sum((var == 0) & used))
    huge = int(np.sum((var >= HUGE_VARIANCE) & used))
    out = []
    if zero or huge:
        out.append(
            Finding(
                "covariance",
                name,
                f"{zero} variances of exactly 0 and {huge} of 1e6 or more on components in use",
                "give the sensor a noise in the configuration (noise: {diagonal: [...]}) instead "
                "of use_message_covariance, or mask the components the driver marks unknown",
            )
        )
    return out


def _stillest(values: np.ndarray, t: np.ndarray, window_s: float = 1.0) -> np.ndarray | None:
    """The mean of the stillest ``window_s`` of a signal (lowest spread), None if too short."""
    if len(t) < 4 or (t[-1] - t[0]) * 1e-9 < window_s:
        return None
    rate = (len(t) - 1) / ((t[-1] - t[0]) * 1e-9)
    n = max(4, int(rate * window_s))
    best: tuple[float, np.ndarray] | None = None
    for i in range(0, len(t) - n + 1, max(1, n // 2)):
        w = values[i : i + n]
        spread = float(np.max(np.std(w, axis=0)))
        if best is None or spread < best[0]:
            best = (spread, w.mean(axis=0))
    return None if best is None else best[1]


def _inertial(
    name: str, b: Any, sensor: Any, *, gyro_bias: bool = True, body_up: Any = None
) -> list[Finding]:
    out: list[Finding] = []
    t = b.stamps_ns
    if b.kind is MessageKind.ACCEL3D:
        mean = _stillest(b.values[:, :3], t)
        if mean is None:
            return out
        g = float(np.linalg.norm(mean))
        if sensor is not None and sensor.params.remove_gravity and g < 0.3 * GRAVITY:
            out.append(
                Finding(
                    "gravity",
                    name,
                    f"an accelerometer without gravity: |mean| {g:.2f} m/s² at rest, but "
                    f"sensors.{sensor.name}.remove_gravity is true",
                    f"set sensors.{sensor.name}.remove_gravity: false (the driver already "
                    "removed gravity), or feed the raw specific force",
                )
            )
        elif sensor is not None and g > 0.5 * GRAVITY:
            up = sensor.rotation_matrix() @ mean / g
            want = np.array([0.0, 0.0, 1.0]) if body_up is None else np.asarray(body_up)
            angle = math.degrees(math.acos(max(-1.0, min(1.0, float(up @ want)))))
            if angle > 30:
                axis = "xyz"[int(np.argmax(np.abs(mean)))]
                sign = "+" if mean[int(np.argmax(np.abs(mean)))] > 0 else "-"
                out.append(
                    Finding(
                        "gravity",
                        name,
                        f"gravity on the wrong axis for the configured mounting: at rest it "
                        f"reads along {sign}{axis} of the sensor, which the configured "
                        f"extrinsic turns {angle:.0f}° away from the body's up (+z, or as the "
                        "filter's initial_state tilts the body)",
                        f"fix sensors.{sensor.name}.extrinsic's rotation (p_body = R p_sensor): "
                        "the specific force at rest must map to +z of the body",
                    )
                )
    elif gyro_bias and b.kind is MessageKind.TWIST3D and name.endswith("gyro"):
        mean = _stillest(b.values[:, 3:6], t)
        if mean is not None and float(np.max(np.abs(mean))) > GYRO_BIAS_LIMIT:
            out.append(
                Finding(
                    "gyro-bias",
                    name,
                    f"a gyro bias too large: {np.round(mean, 3).tolist()} rad/s over the "
                    "stillest second",
                    "calibrate the gyro at rest (vind calibrate), estimate its bias in the "
                    "filter (an IMU model with bias states), or check the units (deg/s?)",
                )
            )
    return out


def check_stream(
    name: str,
    batch: Any,
    receive_ns: Any,
    sensor: Any = None,
    *,
    compare_clocks: bool = True,
    gyro_bias: bool = True,
    body_up: Any = None,
) -> list[Finding]:
    """The checks of one message stream: stamps, clocks, losses, covariances, the inertial
    checks and, with the configured ``sensor`` bound to it, its rate.

    Args:
        name: the stream's name in the findings.
        batch: its messages (a :class:`vind.msg.MessageBatch`, sorted by stamp).
        receive_ns: when each was received, wall clock [ns], in the batch's order (None: not
            known).
        sensor: the configured sensor bound to the stream (None: none).
        compare_clocks: whether the stamps are on the receiver's clock, so that receive times
            minus stamps are delays; False uses the receive times only for the arrival order.
        gyro_bias: whether to judge a gyro's bias from its stillest second, which needs a
            stretch at rest (a robot turning at a constant rate reads like a bias).
        body_up: the world's up in the body frame at rest (None: the body's +z), from
            :func:`vind.fusion.plan.body_up_at_start`.
    """
    out = _timing(name, batch.stamps_ns, receive_ns, batch.seq, compare_clocks=compare_clocks)
    # a sensor fused with its configured noise never uses the messages' covariances
    if sensor is None or sensor.params.use_message_covariance:
        out += _covariance(name, batch)
    out += _inertial(name, batch, sensor, gyro_bias=gyro_bias, body_up=body_up)
    if sensor is not None:
        out += _rate(name, batch.stamps_ns, sensor)
    return out


def check_recording(recording: Any, config: Any = None) -> list[Finding]:
    """Every finding in a recording; with a configuration also the configured sensors' checks.

    Args:
        recording: a :class:`vind.interop.Recording`.
        config: the configuration (a loaded ``VindConfig``) whose sensors replay the recording.
    """
    bound: dict[str, Any] = {}
    ups: dict[str, Any] = {}
    if config is not None:
        from vind.fusion.plan import body_up_at_start, stream_sources

        ups = body_up_at_start(config)
        for sensor, _live, rec_topic, part in stream_sources(config):
            if rec_topic is None:
                continue
            bound[f"{rec_topic}#{part}"] = sensor
            bound.setdefault(rec_topic, sensor)
    out: list[Finding] = []
    for name in sorted(recording.streams):
        b = recording.streams[name]
        if len(b) < 2 or name.endswith("#truth"):
            continue
        bound_sensor = bound.get(name)
        up = ups.get(bound_sensor.name) if bound_sensor is not None else None
        out += check_stream(name, b, _receive(recording, name), bound_sensor, body_up=up)
    for name in sorted(recording.gnss):
        t = recording.gnss[name].stamps_ns
        if len(t) > 1:
            out += _timing(name, t, _receive(recording, name), None)
            if name in bound:
                out += _rate(name, t, bound[name])
    return out


def _rate(name: str, t: np.ndarray, sensor: Any) -> list[Finding]:
    want = float(sensor.params.rate_hz)
    span = (t[-1] - t[0]) * 1e-9
    if span <= 0 or not want > 0:
        return []
    got = (len(t) - 1) / span
    if abs(got - want) <= 0.2 * want:
        return []
    return [
        Finding(
            "rate",
            name,
            f"{got:.1f} Hz, but sensors.{sensor.name}.rate_hz is {want:g}",
            f"set sensors.{sensor.name}.rate_hz: {got:.3g} (its process noise and timeouts "
            "depend on it), or fix the driver's rate",
        )
    ]


def format_findings(findings: Sequence[Finding]) -> str:
    """The findings as text, one block per finding."""
    if not findings:
        return "vind doctor: no problems found"
    lines = [f"vind doctor: {len(findings)} problem{'s' if len(findings) != 1 else ''}"]
    for f in findings:
        lines.append(f"[{f.check}] {f.stream}: {f.problem}")
        lines.append(f"    fix: {f.fix}")
    return "\n".join(lines)
