"""vind doctor: each check sees the mistake planted in a recording written by vind record's
writer (stamps, clocks, covariances, losses, gyro bias, an accelerometer without gravity), and
a clean recording gives no finding."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.apps.doctor import check_recording, format_findings
from vind.config import load_config
from vind.interop import open_recording
from vind.msg import MessageKind, encode, message_class, schema_of, sensor_message

pytest.importorskip("mcap", reason="needs mcap (the record extra)")

from vind.interop.mcap_file import RecordingWriter

T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def _write(path: Path, plant: set[str]) -> None:
    """imu/gyro + imu/accel at 100 Hz and a Pose2D 'gps' at 10 Hz, 4 s, robot at rest; the
    mistakes named in ``plant`` put in."""
    rng = np.random.default_rng(1)
    with RecordingWriter(path) as w:
        g = w.channel(
            "imu/gyro", "vind.v1.Twist3D", schema_of(message_class("vind.v1.Twist3D")), "imu", 1
        )
        a = w.channel(
            "imu/accel", "vind.v1.Accel3D", schema_of(message_class("vind.v1.Accel3D")), "imu", 1
        )
        p = w.channel("gps", "vind.v1.Pose2D", schema_of(message_class("vind.v1.Pose2D")), "gps", 2)
        bias = 0.2 if "gyro-bias" in plant else 0.001
        g_z = 0.05 if "gravity" in plant else 9.81
        for i in range(400):
            t = T0 + i * 10 * MS
            w_ = [0.0, 0.0, 0.0, *(rng.normal(0, 1e-3, 3) + np.array([0.0, 0.0, bias]))]
            gyro = sensor_message(MessageKind.TWIST3D, t, w_, np.eye(6) * 1e-6, source_id="imu")
            w.write(g, encode(gyro, i), seq=i, receive_ns=t + 2 * MS)
            f = [*(rng.normal(0, 0.01, 3) + np.array([0.0, 0.0, g_z])), 0.0, 0.0, 0.0]
            acc = sensor_message(MessageKind.ACCEL3D, t, f, np.eye(6) * 1e-4, source_id="imu")
            w.write(a, encode(acc, i), seq=i, receive_ns=t + 2 * MS)
        seq = 0
        for k in range(40):
            t = T0 + k * 100 * MS
            if "stamps" in plant and k in (10, 11):
                t = T0 + 9 * 100 * MS  # repeated
            if "stamps" in plant and k == 20:
                t = T0 + 5 * 100 * MS  # backwards
            var = 0.25
            if "covariance" in plant and k % 10 == 0:
                var = 0.0 if k < 20 else 1e6
            if "lost" in plant and k in (30, 31, 32):
                seq += 1
                continue
            recv = T0 + k * 100 * MS + 5 * MS  # arrivals keep their order
            if "clock" in plant:
                recv -= 305 * MS  # stamped 300 ms after it was received
            fix = sensor_message(
                MessageKind.POSE2D, t, [1.0, 2.0, 0.0], np.diag([var, 0.25, 1.0]), mask=0b011
            )
            w.write(p, encode(fix, seq), seq=seq, receive_ns=recv)
            seq += 1


CONFIG = """\
version: 1
system: {name: doctor-test}
topology:
  sensors:
    imu: {message: imu, consumers: {ekf: input}}
    gps: {message: Pose2D, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    imu:
      rate_hz: %(imu_rate)s
      driver: {kind: replay, options: {topic: imu}}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
      remove_gravity: true
      extrinsic: {rotation_euler_zyx_deg: %(rotation)s}
    gps:
      rate_hz: 10
      driver: {kind: replay, options: {topic: gps}}
      mask: [x, y]
      noise: {diagonal: [0.25, 0.25]}
  filters:
    ekf:
      motion_model: planar_imu
      process_noise: {diagonal: [1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]}
      initial_covariance: {diagonal: [0.25, 0.25, 0.01, 0.01, 0.1, 0.01, 0.01, 1.0e-4]}
"""


def _config(tmp_path: Path, imu_rate: float = 100, rotation: str = "[0, 0, 0]") -> object:
    cfg = tmp_path / "doctor.yaml"
    cfg.write_text(CONFIG % {"imu_rate": imu_rate, "rotation": rotation}, encoding="utf-8")
    return load_config(cfg)


def _findings(tmp_path: Path, plant: set[str], config: object = None) -> list[tuple[str, str]]:
    path = tmp_path / f"{'-'.join(sorted(plant)) or 'clean'}.mcap"
    _write(path, plant)
    found = check_recording(open_recording(path), config)
    text = format_findings(found)
    assert all(f"[{f.check}] {f.stream}: " in text and f.fix in text for f in found)
    return [(f.check, f.stream) for f in found]


def test_a_clean_recording_has_no_finding(tmp_path: Path) -> None:
    assert _findings(tmp_path, set(), _config(tmp_path)) == []


@pytest.mark.parametrize(
    ("plant", "stream"),
    [
        ("stamps", "gps#pose"),
        ("clock", "gps#pose"),
        ("covariance", "gps#pose"),
        ("lost", "gps#pose"),
        ("gyro-bias", "imu#gyro"),
    ],
)
def test_a_planted_mistake_is_named(tmp_path: Path, plant: str, stream: str) -> None:
    assert _findings(tmp_path, {plant}) == [(plant, stream)]


def test_an_accelerometer_without_gravity_while_the_config_removes_it(tmp_path: Path) -> None:
    assert _findings(tmp_path, {"gravity"}, _config(tmp_path)) == [("gravity", "imu#accel")]


def test_gravity_on_the_wrong_axis_and_a_wrong_rate_from_the_config(tmp_path: Path) -> None:
    # mounted as configured, the accelerometer's +z (gravity at rest) would be the body's +x
    cfg = _config(tmp_path, imu_rate=50, rotation="[0, 90, 0]")
    found = _findings(tmp_path, set(), cfg)
    assert ("gravity", "imu#accel") in found
    assert ("rate", "imu#gyro") in found and ("rate", "imu#accel") in found
    assert len(found) == 3
