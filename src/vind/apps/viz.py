"""``vind viz``: a running system (or a recording) in Foxglove.

:class:`FoxgloveBridge` turns Vind messages into what Foxglove shows, on one
``foxglove.Context`` whose sinks are a WebSocket server (:func:`serve`, live) or an MCAP file
(:func:`export_recording`, a recording of ``vind record``), so a live view and a recording open
with the same layout (``docs/foxglove-layout.json``):

=========================  ========================================================================
``<vind topic>``           every forwarded Vind topic as it is on the wire: protobuf payload, the
                           schema (a ``FileDescriptorSet``) the directory or the recording keeps
``/tf``                    ``foxglove.FrameTransforms``: each filter's world → body transform
``/viz/<filter>/pose``     ``foxglove.PoseInFrame``: the estimate's pose
``/viz/<filter>/path``     ``foxglove.PosesInFrame``: the last poses of the estimate (2 Hz)
``/viz/estimates``         ``foxglove.SceneUpdate``: per filter, its 1σ position ellipsoid (from
                           the pose covariance's eigenvectors) and a label
``/viz/sensors``           ``foxglove.SceneUpdate``: the raw positions of every position sensor
                           (Pose2D / Pose3D topics), the last ones of each as spheres
``/viz/<filter>/nis``      JSON ``{stream: NIS, ...}`` of the filter's diagnostics (last NIS per
                           measurement stream), with ``chi2_95`` per stream: the 95 % bound of
                           χ² with the stream's degrees of freedom
=========================  ========================================================================
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import (
    FrameTransformsChannel,
    PoseInFrameChannel,
    PosesInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    Color,
    FrameTransform,
    FrameTransforms,
    Pose,
    PoseInFrame,
    PosesInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from vind.errors import ConfigError, MessageError
from vind.geometry.quaternions import quat_from_matrix
from vind.msg import (
    EstimateData,
    MessageKind,
    SensorMessage,
    decode,
    decode_estimate,
    kind_from_name,
)

__all__ = [
    "PATH_LENGTH",
    "FoxgloveBridge",
    "export_recording",
    "layout",
    "serve",
    "write_layout",
]

#: Poses kept per path (estimates) and positions per sensor.
PATH_LENGTH = 2000
#: The whole path goes out at most this often: at an estimate's rate a 2000-pose path is
#: megabytes per second, which a client on a slow link or a loaded machine cannot take
PATH_PERIOD_NS = 500_000_000
_SENSOR_POINTS = 200
_ESTIMATE = "vind.v1.Estimate"
_DIAGNOSTICS = "vind.v1.FilterDiagnostics"
_POSITION_KINDS = (MessageKind.POSE2D, MessageKind.POSE3D)
# 95 % quantiles of χ² with k degrees of freedom, k = 1..6 (a measurement has at most 6)
_CHI2_95 = (3.841, 5.991, 7.815, 9.488, 11.070, 12.592)
_PALETTE = (
    (0.12, 0.47, 0.71),
    (1.0, 0.5, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
)


def _stamp(ns: int) -> Timestamp:
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _pose(values: Sequence[float] | np.ndarray) -> Pose:
    x, y, z, qw, qx, qy, qz = (float(v) for v in values[:7])
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def ellipsoid(cov_xyz: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    """Diameters of the 1σ ellipsoid of a 3×3 position covariance [m] and its orientation
    (w, x, y, z). Components with no (or no finite) variance get 5 mm, so a planar estimate
    shows as a flat disc rather than nothing."""
    c = np.array(cov_xyz, dtype=np.float64)
    bad = ~np.isfinite(np.diag(c)) | (np.diag(c) <= 0)
    c[bad, :] = 0.0
    c[:, bad] = 0.0
    c[bad, bad] = 0.005**2 / 4
    c = 0.5 * (c + c.T)
    w, v = np.linalg.eigh(c)
    if np.linalg.det(v) < 0:  # a rotation, not a reflection
        v[:, 0] = -v[:, 0]
    d = 2.0 * np.sqrt(np.maximum(w, 0.005**2 / 4))
    q = quat_from_matrix(v, atol=1e-6)
    return (float(d[0]), float(d[1]), float(d[2])), tuple(float(x) for x in q)


@dataclass
class _FilterView:
    color: tuple[float, float, float]
    path: deque[Pose] = field(default_factory=lambda: deque(maxlen=PATH_LENGTH))
    pose: PoseInFrameChannel | None = None
    poses: PosesInFrameChannel | None = None
    nis: foxglove.Channel | None = None
    path_logged_ns: int | None = None
    #: (stamp, frame, log time) of the newest estimate whose path has not gone out yet
    path_pending: tuple[Any, str, int] | None = None


class FoxgloveBridge:
    """Forwards Vind messages to the sinks of a Foxglove context, with the standard views.

    Args:
        context: the ``foxglove.Context`` its channels log to (a server's, an MCAP writer's).
        forward: Vind topics forwarded as they are (None: every topic offered).
    """

    def __init__(self, context: foxglove.Context, *, forward: Iterable[str] | None = None) -> None:
        self.context = context
        self.forward = None if forward is None else frozenset(forward)
        self._raw: dict[tuple[str, str], foxglove.Channel] = {}
        self._filters: dict[str, _FilterView] = {}
        self._sensors: dict[str, deque[tuple[float, float, float]]] = {}
        self._sensor_frames: dict[str, str] = {}
        self._stream_dof: dict[str, int] = {}
        self.rejected = 0
        self.last_error = ""
        self.tf = FrameTransformsChannel("/tf", context=context)
        self.estimates = SceneUpdateChannel("/viz/estimates", context=context)
        self.sensors = SceneUpdateChannel("/viz/sensors", context=context)

    def close(self) -> None:
        for ch in self._raw.values():
            ch.close()
        for v in self._filters.values():
            for view in (v.pose, v.poses, v.nis):
                if view is not None:
                    view.close()
        for c in (self.tf, self.estimates, self.sensors):
            c.close()

    def handle(
        self, topic: str, type_name: str, schema: bytes | None, payload: bytes, log_ns: int
    ) -> None:
        """One message: forwarded (if its topic is) and turned into views.

        A payload that does not decode is counted in :attr:`rejected`, and its reason kept in
        :attr:`last_error`; the bridge goes on.
        """
        if self.forward is None or topic in self.forward:
            ch = self._raw.get((topic, type_name))
            if ch is None and schema:
                ch = foxglove.Channel(
                    topic,
                    message_encoding="protobuf",
                    schema=foxglove.Schema(name=type_name, encoding="protobuf", data=schema),
                    context=self.context,
                )
                self._raw[(topic, type_name)] = ch
            if ch is not None:
                ch.log(payload, log_time=log_ns)
        try:
            if type_name == _ESTIMATE:
                self.on_estimate(decode_estimate(payload), log_ns)
            elif type_name.startswith("vind.v1."):
                try:
                    kind = kind_from_name(type_name)
                except ValueError:
                    return
                m = decode(kind, payload)
                # the NIS of a stream follows χ² with as many degrees of freedom as the
                # message has components in use
                self._stream_dof[topic] = int(np.count_nonzero(m.used))
                if kind in _POSITION_KINDS:
                    self.on_position(topic, m, log_ns)
        except MessageError as err:
            self.rejected += 1
            self.last_error = f"{topic}: {err}"

    def _log_path(self, v: _FilterView, ts: Any, world: str, log_ns: int) -> None:
        assert v.poses is not None
        v.path_logged_ns = log_ns
        v.path_pending = None
        v.poses.log(PosesInFrame(timestamp=ts, frame_id=world, poses=list(v.path)), log_time=log_ns)

    def flush_paths(self) -> None:
        """Send every path whose newest poses are still held back by :data:`PATH_PERIOD_NS`
        (the end of an exported recording)."""
        for v in self._filters.values():
            if v.path_pending is not None:
                self._log_path(v, *v.path_pending)

    def _view(self, name: str) -> _FilterView:
        v = self._filters.get(name)
        if v is None:
            v = _FilterView(_PALETTE[len(self._filters) % len(_PALETTE)])
            v.pose = PoseInFrameChannel(f"/viz/{name}/pose", context=self.context)
            v.poses = PosesInFrameChannel(f"/viz/{name}/path", context=self.context)
            v.nis = foxglove.Channel(f"/viz/{name}/nis", context=self.context)
            self._filters[name] = v
        return v

    def on_estimate(self, est: EstimateData, log_ns: int) -> None:
        """The pose, path, frame transform and covariance ellipsoid of an estimate."""
        if est.pose is None:
            return
        name = est.filter or "filter"
        v = self._view(name)
        world = est.frame_id or "world"
        body = est.child_frame_id or f"{name}_base"
        pose = _pose(est.pose.values)
        ts = _stamp(est.stamp_ns)
        v.path.append(pose)
        assert v.pose is not None and v.poses is not None
        v.pose.log(PoseInFrame(timestamp=ts, frame_id=world, pose=pose), log_time=log_ns)
        if v.path_logged_ns is None or abs(log_ns - v.path_logged_ns) >= PATH_PERIOD_NS:
            self._log_path(v, ts, world, log_ns)
        else:
            v.path_pending = (ts, world, log_ns)
        px, py, pz, qw, qx, qy, qz = (float(x) for x in est.pose.values[:7])
        p = Vector3(x=px, y=py, z=pz)
        self.tf.log(
            FrameTransforms(
                transforms=[
                    FrameTransform(
                        timestamp=ts,
                        parent_frame_id=world,
                        child_frame_id=body,
                        translation=p,
                        rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
                    )
                ]
            ),
            log_time=log_ns,
        )
        size, q = ellipsoid(est.pose.covariance[:3, :3])
        r, g, b = v.color
        self.estimates.log(
            SceneUpdate(
                entities=[
                    SceneEntity(
                        timestamp=ts,
                        frame_id=world,
                        id=name,
                        spheres=[
                            SpherePrimitive(
                                pose=Pose(
                                    position=p,
                                    orientation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]),
                                ),
                                size=Vector3(x=size[0], y=size[1], z=size[2]),
                                color=Color(r=r, g=g, b=b, a=0.35),
                            )
                        ],
                        texts=[
                            TextPrimitive(
                                pose=Pose(position=Vector3(x=px, y=py, z=pz + 0.3)),
                                billboard=True,
                                font_size=14,
                                scale_invariant=True,
                                color=Color(r=r, g=g, b=b, a=1.0),
                                text=name,
                            )
                        ],
                    )
                ]
            ),
            log_time=log_ns,
        )

    def on_position(self, topic: str, m: SensorMessage, log_ns: int) -> None:
        """A position sensor's raw reading, added to its trail of spheres."""
        pts = self._sensors.setdefault(topic, deque(maxlen=_SENSOR_POINTS))
        x, y = float(m.values[0]), float(m.values[1])
        z = float(m.values[2]) if m.kind is MessageKind.POSE3D else 0.0
        pts.append((x, y, z))
        frame = self._sensor_frames.setdefault(topic, m.frame_id or "world")
        i = sorted(self._sensors).index(topic)
        r, g, b = _PALETTE[(i + 3) % len(_PALETTE)]
        self.sensors.log(
            SceneUpdate(
                entities=[
                    SceneEntity(
                        timestamp=_stamp(m.stamp_ns),
                        frame_id=frame,
                        id=topic,
                        spheres=[
                            SpherePrimitive(
                                pose=Pose(position=Vector3(x=px, y=py, z=pz)),
                                size=Vector3(x=0.05, y=0.05, z=0.05),
                                color=Color(r=r, g=g, b=b, a=0.8),
                            )
                            for px, py, pz in pts
                        ],
                    )
                ]
            ),
            log_time=log_ns,
        )

    def on_diagnostics(self, diag: dict[str, Any], log_ns: int) -> None:
        """The last NIS of each measurement stream of a filter's diagnostics (a decoded
        ``FilterDiagnostics`` as a dict), with its 95 % χ² bound."""
        name = str(diag.get("filter", "")) or "filter"
        v = self._view(name)
        out: dict[str, float | None] = {}
        for s in diag.get("sensors", []):
            if s.get("role") != "measurement":
                continue
            stream = str(s.get("stream", ""))
            nis = _finite(s.get("last_nis"))
            out[stream] = nis
            dof = self._stream_dof.get(stream, 0)
            if 1 <= dof <= len(_CHI2_95):
                out[f"{stream}_chi2_95"] = _CHI2_95[dof - 1]
        assert v.nis is not None
        v.nis.log(out, log_time=log_ns)


def _finite(value: object) -> float | None:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def serve(
    session: Any,
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    topics: Sequence[str] | None = None,
    duration_s: float | None = None,
    on_ready: Any = None,
) -> int:
    """Serve the system behind ``session`` (a :class:`~vind.transport.inspection.ToolSession`)
    to Foxglove until Ctrl-C or ``duration_s``; exit code 0.

    ``on_ready(url)`` is called once the server listens (``port`` 0 picks a free port).
    """
    from vind.transport.inspection import message_to_dict, poll_taps
    from vind.transport.options import STATUS_TOPIC

    context = foxglove.Context()
    try:
        server = foxglove.start_server(name="vind", host=host, port=port, context=context)
    except Exception as err:  # the SDK raises its own RuntimeError for a held port
        raise ConfigError(f"--port {port}: cannot serve on {host}:{port}: {err}") from err
    bridge = FoxgloveBridge(context, forward=topics)
    taps: dict[str, Any] = {}
    end = time.monotonic() + duration_s if duration_s is not None else math.inf
    next_lookup = 0.0
    try:
        if on_ready is not None:
            on_ready(f"ws://{host}:{server.port}")
        while time.monotonic() < end:
            if time.monotonic() >= next_lookup:
                next_lookup = time.monotonic() + 1.0
                try:
                    entries = session.topics()
                except Exception as err:  # a DirectoryError: keep the taps made
                    bridge.last_error = str(err)
                    entries = []
                for e in entries:
                    if e.publishers and e.topic not in taps and e.topic != STATUS_TOPIC:
                        tap = session.tap(e.topic)
                        tap.refresh()
                        taps[e.topic] = tap
            got = poll_taps(list(taps.values()), 0.2)
            offset_ns = time.time_ns() - time.monotonic_ns()
            for _tap, r in got:
                m = r.message
                log_ns = r.received_ns + offset_ns
                schema = session.decoder.schema(m.type_name)
                bridge.handle(m.topic, m.type_name, schema, m.payload, log_ns)
                if m.type_name == _DIAGNOSTICS:
                    try:
                        bridge.on_diagnostics(message_to_dict(session.decode(m)), log_ns)
                    except MessageError as err:
                        bridge.rejected += 1
                        bridge.last_error = f"{m.topic}: {err}"
    except KeyboardInterrupt:
        pass
    finally:
        for tap in taps.values():
            tap.close()
        bridge.close()
        server.stop()
    return 0


def export_recording(
    recording: Path, output: Path, *, topics: Sequence[str] | None = None
) -> dict[str, int]:
    """A ``vind record`` recording as an MCAP file with the views of :func:`serve` beside the
    recorded topics, so that it opens in Foxglove with ``docs/foxglove-layout.json``.

    Returns how many messages were read and how many did not decode (``rejected``).
    """
    from vind.interop.mcap_file import RecordingFile
    from vind.msg import parse_with_schema
    from vind.transport.inspection import message_to_dict

    if output.exists():
        raise ConfigError(f"{output}: exists; choose another output file")
    rec = RecordingFile(recording)
    context = foxglove.Context()
    writer = foxglove.open_mcap(output, context=context)
    bridge = FoxgloveBridge(context, forward=topics)
    n = 0
    try:
        for m in rec.messages():
            n += 1
            schema = rec.schemas.get(m.type_name)
            bridge.handle(m.topic, m.type_name, schema, m.payload, m.receive_ns)
            if m.type_name == _DIAGNOSTICS and schema:
                try:
                    d = message_to_dict(parse_with_schema(schema, m.type_name, m.payload))
                except MessageError as err:
                    bridge.rejected += 1
                    bridge.last_error = f"{m.topic}: {err}"
                    continue
                bridge.on_diagnostics(d, m.receive_ns)
        bridge.flush_paths()
    finally:
        bridge.close()
        writer.close()
    return {"messages": n, "rejected": bridge.rejected}


def layout(filters: Sequence[str], sensors: Sequence[str] = ()) -> dict[str, Any]:
    """A Foxglove layout: a 3D panel (the estimates' ellipsoids, paths, frames and the sensors'
    positions), a plot of each filter's NIS per measurement stream and a raw message view.

    Args:
        filters: filter names (their ``/viz/<filter>/…`` topics).
        sensors: measurement streams whose NIS is plotted, as ``(filter, stream)`` pairs joined
            by ``/`` (``"ekf/gps"``).
    """
    topics: dict[str, Any] = {
        "/viz/estimates": {"visible": True},
        "/viz/sensors": {"visible": True},
    }
    for f in filters:
        topics[f"/viz/{f}/path"] = {"visible": True, "type": "line", "lineWidth": 0.03}
        topics[f"/viz/{f}/pose"] = {"visible": True, "type": "arrow"}
    series = []
    for s in sensors:
        f, _, stream = s.partition("/")
        series.append({"value": f"/viz/{f}/nis.{stream}", "enabled": True, "label": s})
        series.append(
            {"value": f"/viz/{f}/nis.{stream}_chi2_95", "enabled": True, "label": f"{s} χ² 95 %"}
        )
    return {
        "configById": {
            "3D!vind": {
                "followTf": filters[0] + "_base" if filters else "",
                "scene": {},
                "transforms": {},
                "topics": topics,
                "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid", "size": 20}},
                "cameraState": {"distance": 25, "perspective": True, "phi": 45, "thetaOffset": 45},
            },
            "Plot!vind": {"paths": series, "showLegend": True, "title": "NIS per stream"},
            "RawMessages!vind": {
                "topicPath": f"/viz/{filters[0]}/nis" if filters else "",
                "diffEnabled": False,
            },
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {
            "direction": "row",
            "first": "3D!vind",
            "second": {"direction": "column", "first": "Plot!vind", "second": "RawMessages!vind"},
            "splitPercentage": 65,
        },
    }


def write_layout(path: Path, filters: Sequence[str], sensors: Sequence[str]) -> None:
    """:func:`layout` as a JSON file."""
    path.write_text(json.dumps(layout(filters, sensors), indent=2) + "\n", encoding="utf-8")
