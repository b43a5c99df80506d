"""vind viz's bridge without a network: the 1σ ellipsoid of a covariance, and a recording
written by vind record's writer exported to MCAP with the views of the live server, read
back with the mcap library and decoded with the schemas written in the file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vind.errors import ConfigError
from vind.geometry.quaternions import matrix_from_quat
from vind.msg import (
    EstimateData,
    FilterDiagnostics,
    MessageKind,
    encode,
    encode_estimate,
    message_class,
    schema_of,
    sensor_message,
)

pytest.importorskip("foxglove", reason="needs foxglove-sdk (the viz extra)")
pytest.importorskip("mcap", reason="needs mcap (the record extra)")

from vind.apps.viz import ellipsoid, export_recording, layout
from vind.interop.mcap_file import RecordingWriter

T0 = 1_700_000_000_000_000_000


def test_the_ellipsoid_follows_the_covariance() -> None:
    a = math.radians(30)
    R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    cov = R @ np.diag([4.0, 1.0, 0.25]) @ R.T
    size, q = ellipsoid(cov)
    assert sorted(size) == pytest.approx([1.0, 2.0, 4.0])  # diameters of the 1σ ellipsoid
    axes = matrix_from_quat(np.array(q))
    longest = axes[:, int(np.argmax(size))]
    assert abs(longest @ R[:, 0]) == pytest.approx(1.0)  # along the largest variance
    flat, _ = ellipsoid(np.diag([1.0, 1.0, math.nan]))  # a planar estimate: a disc
    assert sorted(flat) == pytest.approx([0.005, 2.0, 2.0])


def _estimate(i: int) -> EstimateData:
    yaw = 0.01 * i
    pose = sensor_message(
        MessageKind.POSE3D,
        T0 + i * 50_000_000,
        [0.1 * i, 2.0, 0.0, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
        np.diag([0.04, 0.01, 1e-6, 1e-6, 1e-6, 0.001]),
        frame_id="map",
    )
    return EstimateData(
        stamp_ns=T0 + i * 50_000_000,
        frame_id="map",
        child_frame_id="base_link",
        filter="ekf",
        motion_model="cv2d",
        state_names=("x", "y", "yaw"),
        state=np.array([0.1 * i, 2.0, yaw]),
        covariance_names=("x", "y", "yaw"),
        covariance=np.diag([0.04, 0.01, 0.001]),
        pose=pose,
        seq=i,
    )


def _record(path: Path) -> None:
    with RecordingWriter(path) as w:
        ce = w.channel(
            "ekf", "vind.v1.Estimate", schema_of(message_class("vind.v1.Estimate")), "ekf", 1
        )
        cg = w.channel(
            "gps", "vind.v1.Pose2D", schema_of(message_class("vind.v1.Pose2D")), "gps", 2
        )
        cd = w.channel(
            "ekf/diagnostics",
            "vind.v1.FilterDiagnostics",
            schema_of(FilterDiagnostics),
            "ekf",
            1,
        )
        for i in range(40):
            w.write(ce, encode_estimate(_estimate(i)), seq=i, receive_ns=T0 + i * 50_000_000 + 7)
            if i % 4 == 0:
                gps = sensor_message(
                    MessageKind.POSE2D,
                    T0 + i * 50_000_000,
                    [0.1 * i + 0.05, 1.9, 0.0],
                    np.diag([0.25, 0.25, 1.0]),
                    mask=0b011,
                    frame_id="map",
                    source_id="gps",
                )
                w.write(cg, encode(gps, i // 4), seq=i // 4, receive_ns=T0 + i * 50_000_000 + 9)
            if i % 20 == 19:
                d = FilterDiagnostics(filter="ekf")
                d.header.stamp_ns = T0 + i * 50_000_000
                s = d.sensors.add(sensor="gps", stream="gps", role="measurement")
                s.last_nis, s.mean_nis = 1.5, 2.1
                w.write(cd, d.SerializeToString(), seq=i // 20, receive_ns=T0 + i * 50_000_000)
        w.write(cg, b"\xff\xff\x00garbage", seq=99, receive_ns=T0 + 2_000_000_000)


def test_a_recording_exports_with_the_live_views(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    rec = tmp_path / "run.mcap"
    _record(rec)
    out = tmp_path / "views.mcap"
    counts = export_recording(rec, out)
    assert counts == {"messages": 40 + 10 + 2 + 1, "rejected": 1}  # the garbage is counted
    seen: dict[str, list[object]] = {}
    encodings: dict[str, str] = {}
    with out.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message in reader.iter_messages():
            encodings[channel.topic] = schema.name if schema else ""
            if channel.topic == "gps":  # forwarded as recorded, the garbage too
                seen.setdefault(channel.topic, []).append(message.data)
            elif channel.message_encoding == "json":
                seen.setdefault(channel.topic, []).append(json.loads(message.data))
            else:
                # decoded with the schema stored in the file, as Foxglove does
                dec = DecoderFactory().decoder_for(channel.message_encoding, schema)
                assert dec is not None
                seen.setdefault(channel.topic, []).append(dec(message.data))
    # the recorded topics as they were, the views beside them, the layout's topics all there
    assert encodings["ekf"] == "vind.v1.Estimate" and encodings["gps"] == "vind.v1.Pose2D"
    assert encodings["/viz/ekf/pose"] == "foxglove.PoseInFrame"
    assert encodings["/viz/estimates"] == "foxglove.SceneUpdate"
    lay = layout(["ekf"], ["ekf/gps"])
    wanted = set(lay["configById"]["3D!vind"]["topics"]) | {"/tf", "/viz/ekf/nis"}
    assert wanted <= set(seen), wanted - set(seen)
    assert len(seen["ekf"]) == 40 and len(seen["gps"]) == 11  # the garbage too, as recorded
    last_pose = seen["/viz/ekf/pose"][-1]
    assert last_pose.pose.position.x == pytest.approx(3.9)  # type: ignore[attr-defined]
    assert last_pose.frame_id == "map"  # type: ignore[attr-defined]
    # the whole path at most every 0.5 s (40 estimates over 2 s), the newest at the end
    assert len(seen["/viz/ekf/path"]) == 5
    assert len(seen["/viz/ekf/path"][-1].poses) == 40  # type: ignore[attr-defined]
    tf = seen["/tf"][-1].transforms[0]  # type: ignore[attr-defined]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "base_link")
    sphere = seen["/viz/estimates"][-1].entities[0].spheres[0]  # type: ignore[attr-defined]
    assert sorted([sphere.size.x, sphere.size.y, sphere.size.z]) == pytest.approx([0.005, 0.2, 0.4])
    assert len(seen["/viz/sensors"][-1].entities[0].spheres) == 10  # type: ignore[attr-defined]
    # NIS of the gps (2 components in use) with the 95 % bound of χ²(2)
    assert seen["/viz/ekf/nis"][-1] == {"gps": 1.5, "gps_chi2_95": 5.991}


def test_an_existing_output_is_not_overwritten(tmp_path: Path) -> None:
    rec = tmp_path / "run.mcap"
    _record(rec)
    out = tmp_path / "views.mcap"
    out.write_bytes(b"keep")
    with pytest.raises(ConfigError, match="views.mcap: exists"):
        export_recording(rec, out)
    assert out.read_bytes() == b"keep"
