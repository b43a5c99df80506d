"""Offline replay: a configuration's filters over a recording, as fast as the CPU allows.

The same :class:`~vind.fusion.FusionCore` as the live filter node, fed with the recording's
messages in stamp order; estimates are sampled on the filter's output grid
(``output_rate_hz``). Each sensor stream of a filter is bound to a recording stream by the
sensor's ``driver.options``: ``topic`` (the recorded topic or ASL sensor folder; default the
sensor's own topic) and ``part`` (``pose``, ``twist``, ``accel``, ``orientation``; ``gyro`` and
``accel`` for imu sensors). 2D sensors bound to 3D recorded streams take their planar part;
GNSS sensors (producer ``gnss``) turn the recorded fixes into local ENU positions about
``producer_options.datum`` (default: the first fix). ``Range`` sensors read the recording's
ranges named by ``driver.options.topic`` (default the sensor's topic), with the recording's
beacon positions unless the sensor's ``producer_options.beacons`` gives them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vind.config import VindConfig
from vind.config.layouts import RANGE_MESSAGE
from vind.errors import ConfigError, InteropError
from vind.fusion import FusionCore
from vind.fusion.plan import (
    FusionPlan,
    StreamBinding,
    build_fusion,
    range_recording_topic,
)
from vind.fusion.step import track_poses
from vind.geometry import euler_zyx_from_quat, quat_from_matrix
from vind.interop import GnssBatch, RangeBatch, Recording, json_text, write_tum
from vind.msg import MessageBatch, MessageKind
from vind.observers import EnuDatum, covariance_enu_from_local_enu, enu_from_geodetic
from vind.observers.attitude_producer import ATTITUDE_PRODUCERS, attitude_messages

__all__ = [
    "FilterTrack",
    "ReplayResult",
    "bind_streams",
    "remove_stale_outputs",
    "replay",
    "write_outputs",
]

FloatArray = NDArray[np.float64]


@dataclass
class FilterTrack:
    """A filter's estimates on its output grid.

    Attributes:
        name: filter name.
        motion_model: model name.
        stamps_ns: (N,) output stamps.
        states: (N, n) state vectors (layout ``state_names``).
        covariances: (N, m, m) covariances (layout ``covariance_names``).
        position_m: (N, 3) body position in the world frame.
        q_wxyz: (N, 4) body orientation.
        stats: per core stream: received, applied, gated, late, waiting, unusable, mean NIS.
    """

    name: str
    motion_model: str
    state_names: tuple[str, ...]
    covariance_names: tuple[str, ...]
    stamps_ns: NDArray[np.int64]
    states: FloatArray
    covariances: FloatArray
    position_m: FloatArray
    q_wxyz: FloatArray
    stats: dict[str, dict[str, float]] = field(default_factory=dict)
    wall_time_s: float = 0.0


@dataclass
class ReplayResult:
    """Every replayed filter's track."""

    source: str
    duration_s: float
    tracks: dict[str, FilterTrack]


# --- binding streams ------------------------------------------------------------------------------


def _planar(batch: MessageBatch, kind: MessageKind) -> MessageBatch:
    """The planar part (x, y, yaw / vx, vy, yaw_rate / ax, ay, yaw_accel) of a 3D batch."""
    n = len(batch)
    if batch.kind is MessageKind.POSE3D:
        q = batch.values[:, 3:]
        yaw = np.full(n, np.nan)
        ok = np.all(np.isfinite(q), axis=1)
        if ok.any():
            yaw[ok] = euler_zyx_from_quat(q[ok])[0]
        values = np.column_stack([batch.values[:, 0], batch.values[:, 1], yaw])
    else:
        values = batch.values[:, [0, 1, 5]]
    idx = [0, 1, 5]
    cov = batch.covariance[:, idx][:, :, idx]
    bits = batch.mask
    mask = (bits & 1) | ((bits >> 1) & 1) << 1 | ((bits >> 5) & 1) << 2
    return MessageBatch.build(
        kind, batch.stamps_ns, values, cov, mask, frame_id=batch.frame_id,
        source_id=batch.source_id, sort=False,
    )  # fmt: skip


def _gnss_positions(
    fixes: GnssBatch, kind: MessageKind, datum: Sequence[float] | None
) -> MessageBatch:
    good = fixes.status >= 0
    if not good.any():
        raise InteropError("GNSS stream has no valid fix (status < 0 throughout)")
    lla = fixes.lat_lon_alt
    first = lla[np.flatnonzero(good)[0]]
    d = EnuDatum(*(float(v) for v in (datum if datum is not None else first)))
    enu = enu_from_geodetic(lla[:, 0], lla[:, 1], lla[:, 2], d)
    cov = covariance_enu_from_local_enu(fixes.covariance_enu, lla[:, 0], lla[:, 1], d)
    n = len(fixes)
    enu = np.where(good[:, None], enu, np.nan)
    if kind is MessageKind.POSE2D:
        values = np.column_stack([enu[:, 0], enu[:, 1], np.full(n, np.nan)])
        c = np.zeros((n, 3, 3))
        c[:, :2, :2] = cov[:, :2, :2]
        mask = 0b011
    else:
        values = np.column_stack([enu, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))])
        c = np.zeros((n, 6, 6))
        c[:, :3, :3] = cov
        mask = 0b000111
    return MessageBatch.build(kind, fixes.stamps_ns, values, c, mask, frame_id=fixes.frame_id)


def bind_streams(
    plan: FusionPlan, config: VindConfig, recording: Recording
) -> list[tuple[str, MessageBatch]]:
    """(core stream, batch) for every stream of a filter, read from the recording."""
    out: list[tuple[str, MessageBatch]] = []
    for b in plan.bindings:
        out.append((b.stream, _batch_for(b, config, recording)))
    return out


def _range_messages(ranges: RangeBatch) -> MessageBatch:
    """A recording's ranges as ``Range`` messages (the beacon positions stay with the
    recording: the range models take them from the configuration or from
    :func:`_recorded_beacons`)."""
    n = len(ranges)
    values = np.full((n, 5), np.nan)
    values[:, 0] = ranges.range_m
    values[:, 1] = ranges.beacon_id
    cov = ranges.variance_m2.reshape(n, 1, 1).astype(np.float64)
    return MessageBatch.build(
        MessageKind.RANGE, ranges.stamps_ns, values, cov, 1, frame_id=ranges.frame_id, sort=False
    )


def _range_batch(sensor_name: str, topic: str, recording: Recording) -> RangeBatch:
    if topic not in recording.ranges:
        raise InteropError(
            f"{recording.source}: sensor {sensor_name} is bound to ranges {topic!r} "
            f"(driver.options.topic), which the recording does not have (ranges: "
            f"{', '.join(sorted(recording.ranges)) or 'none'})"
        )
    return recording.ranges[topic]


def _recorded_beacons(
    config: VindConfig, filter_name: str, recording: Recording
) -> dict[str, Mapping[int, tuple[float, ...]]]:
    """The recording's beacon positions for each Range sensor of a filter."""
    out: dict[str, Mapping[int, tuple[float, ...]]] = {}
    for name in config.filter(filter_name).measurements:
        sensor = config.sensor(name)
        if sensor.message == RANGE_MESSAGE:
            out[name] = _range_batch(name, range_recording_topic(sensor), recording).beacons
    return out


def _batch_for(b: StreamBinding, config: VindConfig, recording: Recording) -> MessageBatch:
    sensor = config.sensor(b.sensor)
    topic = b.recording_topic
    if topic is None:
        raise ConfigError(
            f"sensors.{b.sensor}.driver.options.topic: expected the recorded topic to replay"
        )
    if sensor.producer in ATTITUDE_PRODUCERS:
        # the producer's settings are read from the sensor by the drivers' module, which the
        # live sensor nodes use too (imported here only when a sensor has such a producer)
        from vind.node.drivers import attitude_imu_topic, attitude_producer

        topic = attitude_imu_topic(sensor)
        parts = []
        for part in ("gyro", "accel"):
            name = f"{topic}#{part}"
            if name not in recording.streams:
                raise InteropError(
                    f"{recording.source}: sensor {b.sensor} (producer {sensor.producer}) reads "
                    f"the IMU {topic!r} (driver.options.topic), but the recording has no "
                    f"{name!r}; it has {', '.join(sorted(recording.streams))}"
                )
            parts.append(recording.streams[name])
        return attitude_messages(
            attitude_producer(sensor),
            parts[0],
            parts[1],
            b.kind,
            frame_id=topic,
            source_id=b.sensor,
        )
    if sensor.producer == "gnss":
        if topic not in recording.gnss:
            raise InteropError(
                f"{recording.source}: sensor {b.sensor} is bound to GNSS topic {topic!r}, "
                f"which the recording does not have (GNSS topics: "
                f"{', '.join(sorted(recording.gnss)) or 'none'})"
            )
        datum = sensor.params.producer_options.datum if sensor.params.producer_options else None
        return _gnss_positions(recording.gnss[topic], b.kind, datum)
    if b.kind is MessageKind.RANGE:
        return _range_messages(_range_batch(b.sensor, topic, recording))
    name = f"{topic}#{b.recording_part}"
    if name not in recording.streams:
        raise InteropError(
            f"{recording.source}: sensor {b.sensor} is bound to {name!r} "
            f"(driver.options topic={topic!r}, part={b.recording_part!r}); the recording has "
            + ", ".join(sorted(recording.streams))
        )
    batch = recording.streams[name]
    if batch.kind is b.kind:
        return batch
    spec_in, spec_out = batch.kind.spec, b.kind.spec
    if spec_in.is_3d and not spec_out.is_3d and spec_in.quantity is spec_out.quantity:
        return _planar(batch, b.kind)
    raise InteropError(
        f"sensor {b.sensor} publishes {b.kind.value} but {name!r} holds {batch.kind.value}"
    )


# --- running --------------------------------------------------------------------------------------


def stats_table(core: FusionCore) -> dict[str, dict[str, float]]:
    """The core's per-stream counters as a plain table (for the summary files)."""
    return {
        name: {
            "received": s.received,
            "applied": s.applied,
            "gated": s.gated,
            "late": s.late,
            "waiting": s.waiting,
            "unusable": s.unusable,
            "duplicate": s.duplicate,
            "downweighted": s.downweighted,
            "mean_nis": s.mean_nis,
        }
        for name, s in core.stats.items()
    }


def _run_plan(plan: FusionPlan, streams: list[tuple[str, MessageBatch]]) -> FilterTrack:
    import time

    t0 = time.perf_counter()
    core = plan.core
    mm = core.motion_model
    period_ns = round(1e9 / plan.output_rate_hz)
    out = core.run_sequence(streams, output_period_ns=period_ns, predict_to_now=plan.predict_to_now)
    out_t, states, covs = out.stamps_ns, out.states, out.covariances
    pos, rot = track_poses(mm.kernel_id, mm.dim_dx, np.ascontiguousarray(states, np.float64))
    quat = np.asarray(quat_from_matrix(rot)).reshape(-1, 4)
    stats = stats_table(core)
    return FilterTrack(
        plan.name,
        mm.name,
        mm.state_names,
        mm.error_names,
        out_t,
        states,
        covs,
        pos,
        quat,
        stats,
        time.perf_counter() - t0,
    )


def replay(
    config: VindConfig,
    recording: Recording,
    filters: Sequence[str] | None = None,
    initial_state: Mapping[str, float] | None = None,
) -> ReplayResult:
    """Run the configuration's filters (all, or ``filters``) over a recording.

    ``initial_state`` overrides initial state entries by name for every filter run.
    """
    names = [f.name for f in config.filters()] if filters is None else list(filters)
    known = {f.name for f in config.filters()}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ConfigError(
            f"no filter {', '.join(unknown)} in the configuration; "
            f"it has {', '.join(sorted(known))}"
        )
    tracks: dict[str, FilterTrack] = {}
    for name in names:
        beacons = _recorded_beacons(config, name, recording)
        plan = build_fusion(config, name, initial_state, beacons)
        streams = bind_streams(plan, config, recording)
        tracks[name] = _run_plan(plan, streams)
    return ReplayResult(recording.source, recording.duration_s, tracks)


def write_outputs(result: ReplayResult, out_dir: str | Path) -> list[Path]:
    """Write each track as TUM (``<filter>.tum``), full state CSV (``<filter>_state.csv``:
    t_s, the state, then the standard deviation of every covariance component), and the
    per-sensor summary (``summary.json`` and ``summary.txt``). Returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    summary: dict[str, object] = {"source": result.source, "duration_s": result.duration_s}
    lines = [f"recording: {result.source} ({result.duration_s:.1f} s)"]
    for name, tr in result.tracks.items():
        tum = out / f"{name}.tum"
        write_tum(tum, tr.stamps_ns, tr.position_m, tr.q_wxyz)
        csv = out / f"{name}_state.csv"
        sig = np.sqrt(np.maximum(np.diagonal(tr.covariances, axis1=1, axis2=2), 0.0))
        header = ["t_s", *tr.state_names, *(f"sigma_{c}" for c in tr.covariance_names)]
        t_s = tr.stamps_ns.astype(np.float64) * 1e-9
        np.savetxt(
            csv,
            np.column_stack([t_s, tr.states, sig]),
            delimiter=",",
            header=",".join(header),
            comments="",
            fmt=["%.9f"] + ["%.9g"] * (len(header) - 1),  # t_s: ns resolution on epoch stamps
        )
        written += [tum, csv]
        summary[name] = {
            "motion_model": tr.motion_model,
            "estimates": len(tr.stamps_ns),
            "wall_time_s": tr.wall_time_s,
            "streams": tr.stats,
        }
        lines.append(f"filter {name} ({tr.motion_model}): {len(tr.stamps_ns)} estimates")
        robust = any(s.get("downweighted", 0) for s in tr.stats.values())
        lines.append(
            f"  {'stream':32s} {'received':>9s} {'used':>9s} {'rejected':>9s} "
            f"{'late':>6s} {'dropped':>8s} {'mean NIS':>9s}"
            + (f" {'down-weighted':>13s}" if robust else "")
        )
        for stream, s in tr.stats.items():
            dropped = s["waiting"] + s["unusable"] + s["duplicate"]
            nis = s["mean_nis"]
            lines.append(
                f"  {stream:32s} {s['received']:9.0f} {s['applied']:9.0f} {s['gated']:9.0f} "
                f"{s['late']:6.0f} {dropped:8.0f} {'' if math.isnan(nis) else f'{nis:9.3f}'}"
                + (f" {s.get('downweighted', 0):13.0f}" if robust else "")
            )
    js = out / "summary.json"
    js.write_text(json_text.dumps(summary) + "\n", encoding="utf-8")
    txt = out / "summary.txt"
    txt.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [*written, js, txt]


#: The keys of ``summary.json`` that are not filter names.
_SUMMARY_KEYS = frozenset({"source", "duration_s"})


def remove_stale_outputs(out_dir: str | Path, filters: Iterable[str]) -> list[Path]:
    """Remove the files an earlier replay wrote into ``out_dir`` for filters not in ``filters``.

    Replaying into the same folder again is how a configuration is iterated on; a filter of the
    earlier run that this one does not have would leave its ``<filter>.tum`` and
    ``<filter>_state.csv`` behind, looking current to ``vind evaluate`` and ``vind plot``. Only
    the files the earlier ``summary.json`` names as its filters' are removed, never anything else
    in the folder (it may hold the user's own files). A folder without a readable
    ``summary.json`` is not a replay's and is left alone.

    Returns:
        The files removed.
    """
    out = Path(out_dir)
    try:
        previous = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return []
    if not isinstance(previous, dict):
        return []
    keep = set(filters)
    removed: list[Path] = []
    for name in previous:
        if name in _SUMMARY_KEYS or name in keep or not isinstance(previous[name], dict):
            continue
        for path in (out / f"{name}.tum", out / f"{name}_state.csv"):
            # a name with a separator ("../x") would reach outside the folder: not ours
            if path.parent != out or not path.is_file() or path.is_symlink():
                continue
            path.unlink()
            removed.append(path)
    return removed
