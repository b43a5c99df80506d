"""The mavlink driver: frames made by pymavlink's own encoder, carried by a pseudo-terminal and
by UDP on loopback, published as Vind messages; garbage is counted, never a crash."""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.support.devices import Pty
from vind.config import VindConfig, load_config_text
from vind.errors import ConfigError
from vind.geometry import euler_zyx_from_quat
from vind.msg import MessageKind
from vind.node import mavlink as mavlink_module
from vind.node.drivers import make_driver
from vind.node.inproc import InprocSystem
from vind.node.mavlink import MavlinkDriver
from vind.node.status import HEALTH_DEGRADED
from vind.observers import EnuDatum, enu_from_geodetic

mavlink = pytest.importorskip("pymavlink.dialects.v20.common", reason="pymavlink (vind[devices])")

CONFIG = """\
version: 1
topology:
  sensors:
    imu: {message: imu, node: board}
    att: {message: Pose3D, node: board}
    gps: {message: Pose3D, producer: gnss, node: board}
parameters:
  sensors:
    imu:
      rate_hz: 50
      driver: {kind: mavlink, options: {device: "%(device)s"%(extra)s}}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
    att:
      rate_hz: 10
      driver: {kind: mavlink, options: {device: "%(device)s"%(extra)s}}
      mask: [roll, pitch, yaw]
      noise: {std: [0.02, 0.02, 0.05]}
    gps:
      rate_hz: 5
      driver: {kind: mavlink, options: {device: "%(device)s"%(extra)s}}
      noise: {std: [2.0, 2.0, 4.0]}
      producer_options: {datum: [47.3977, 8.5456, 488.0]}
"""

TOPICS = {
    "imu/gyro": MessageKind.TWIST3D,
    "imu/accel": MessageKind.ACCEL3D,
    "att": MessageKind.POSE3D,
    "gps": MessageKind.POSE3D,
}


def _cfg(device: str, extra: str = "") -> VindConfig:
    return load_config_text(CONFIG % {"device": device, "extra": extra}, "m.yaml")


@pytest.fixture(autouse=True)
def _no_shared_connections() -> Iterator[None]:
    yield
    for conn in list(mavlink_module._CONNECTIONS.values()):
        conn.close()
    mavlink_module._CONNECTIONS.clear()


class Board:
    """A MAVLink board: frames from pymavlink's encoder."""

    def __init__(self, system: int = 1) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=1)

    def highres(self, acc: tuple[float, ...], gyro: tuple[float, ...]) -> bytes:
        return bytes(self.mav.highres_imu_encode(1, *acc, *gyro, *([0.0] * 7), 0).pack(self.mav))

    def scaled(self, acc_mg: tuple[int, ...], gyro_mrad: tuple[int, ...]) -> bytes:
        return bytes(self.mav.scaled_imu_encode(1, *acc_mg, *gyro_mrad, 0, 0, 0).pack(self.mav))

    def raw(self, acc: tuple[int, ...], gyro: tuple[int, ...]) -> bytes:
        return bytes(self.mav.raw_imu_encode(1, *acc, *gyro, 0, 0, 0).pack(self.mav))

    def attitude(self, roll: float, pitch: float, yaw: float) -> bytes:
        return bytes(self.mav.attitude_encode(1, roll, pitch, yaw, 0, 0, 0).pack(self.mav))

    def gps(self, lat: float, lon: float, alt_m: float, fix: int = 3, h_acc_mm: int = 0) -> bytes:
        m = self.mav.gps_raw_int_encode(
            1, fix, round(lat * 1e7), round(lon * 1e7), round(alt_m * 1e3), 120, 200, 0, 0, 9,
            alt_ellipsoid=round(alt_m * 1e3), h_acc=h_acc_mm, v_acc=2 * h_acc_mm,
        )  # fmt: skip
        return bytes(m.pack(self.mav))


class Rig:
    """The three sensors' drivers on one node, a listener on another, spun by hand."""

    def __init__(self, system: InprocSystem, cfg: VindConfig) -> None:
        self.system = system
        node = system.node("board")
        self.drivers = [
            make_driver(node, cfg, cfg.sensor(n), node.clock.now_ns())
            for n in ("imu", "att", "gps")
        ]
        self.node = node
        self.got: dict[str, list[Any]] = {t: [] for t in TOPICS}
        listener = system.node("listener")
        subs = [listener.subscribe(t, self.got[t].append, k) for t, k in TOPICS.items()]
        system.spin_until(lambda: all(s.publishers for s in subs), timeout_s=10)
        # pyserial drops what the port buffered before it opened it, as with a real device
        self.pump_until(lambda: all(d.conn.link.connected for d in self.drivers))  # type: ignore[attr-defined]

    def pump_until(self, predicate: Any, timeout_s: float = 5.0) -> None:
        def step() -> bool:
            now = self.node.clock.now_ns()
            for d in self.drivers:
                d.poll(now)
            return bool(predicate())

        self.system.spin_until(step, timeout_s=timeout_s)


def test_pty_frames_become_imu_attitude_and_gnss_messages(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    dev = Pty(tmp_path / "ttyACM0")
    board = Board()
    with InprocSystem(status_period_s=0) as system:
        rig = Rig(system, _cfg(str(dev.path)))
        # frames cut anywhere by the serial line, with noise and a corrupted frame in between
        good = board.highres((0.1, 0.2, -9.8), (0.01, 0.02, 0.03))
        bad = bytearray(board.attitude(0.3, 0.0, 0.0))
        bad[-3] ^= 0xFF  # checksum no longer matches
        stream = (
            b"\x00\x11noise"
            + good[:7]
            + good[7:]
            + bytes(bad)
            + board.attitude(0.0, 0.0, 0.0)
            + board.gps(47.3977, 8.5456, 488.0, h_acc_mm=1500)
        )
        with caplog.at_level(logging.WARNING, logger="vind.node.devices"):
            for i in range(0, len(stream), 5):
                dev.write(stream[i : i + 5])
                rig.pump_until(lambda: True, 1.0)
            rig.pump_until(lambda: all(rig.got[t] for t in TOPICS))
    dev.close()
    gyro, accel = rig.got["imu/gyro"][0], rig.got["imu/accel"][0]
    # forward-right-down → forward-left-up: y and z change sign
    np.testing.assert_allclose(accel.values[:3], [0.1, -0.2, 9.8], atol=1e-6)
    np.testing.assert_allclose(gyro.values[3:], [0.01, -0.02, -0.03], atol=1e-6)
    assert accel.mask == 0b000111 and gyro.mask == 0b111000
    att = rig.got["att"]
    assert len(att) == 1  # the corrupted ATTITUDE was dropped
    yaw, pitch, roll = euler_zyx_from_quat(att[0].values[3:])
    # level and heading north (NED yaw 0) is ENU yaw +90°
    np.testing.assert_allclose([yaw, pitch, roll], [np.pi / 2, 0.0, 0.0], atol=1e-9)
    assert att[0].mask == 0b111000
    gps = rig.got["gps"][0]
    np.testing.assert_allclose(gps.values[:3], [0.0, 0.0, 0.0], atol=0.01)  # at the datum
    np.testing.assert_allclose(np.diag(gps.covariance)[:3], [2.25, 2.25, 9.0])  # h_acc, v_acc
    faults = rig.drivers[0].faults.counts  # type: ignore[attr-defined]
    assert faults.get("bad data", 0) >= 2  # the noise and the bad checksum
    warnings = [r.message for r in caplog.records if "malformed data (bad data)" in r.message]
    assert len(warnings) == 1  # logged once, then counted


def test_attitude_roll_pitch_yaw_in_enu(tmp_path: Path) -> None:
    dev = Pty(tmp_path / "tty")
    board = Board()
    with InprocSystem(status_period_s=0) as system:
        rig = Rig(system, _cfg(str(dev.path)))
        dev.write(board.attitude(0.1, -0.2, 0.5))
        rig.pump_until(lambda: rig.got["att"])
    dev.close()
    yaw, pitch, roll = euler_zyx_from_quat(rig.got["att"][0].values[3:])
    # R_enu_flu = R_enu_ned R_ned_frd R_frd_flu: yaw' = π/2 - yaw, pitch' = -pitch, roll' = roll
    np.testing.assert_allclose([yaw, pitch, roll], [np.pi / 2 - 0.5, 0.2, 0.1], atol=1e-9)


def test_imu_units_and_the_best_imu_message_only(tmp_path: Path) -> None:
    dev = Pty(tmp_path / "tty")
    board = Board()
    with InprocSystem(status_period_s=0) as system:
        rig = Rig(system, _cfg(str(dev.path), ", board_frame: flu"))
        dev.write(board.raw((1000, 0, 0), (500, 0, 0)))  # ArduPilot: mG, mrad/s
        rig.pump_until(lambda: len(rig.got["imu/accel"]) == 1)
        dev.write(board.scaled((0, 1000, 0), (0, 250, 0)))
        rig.pump_until(lambda: len(rig.got["imu/accel"]) == 2)
        # once SCALED_IMU is seen, RAW_IMU (the same motion again) is ignored
        dev.write(board.raw((1, 1, 1), (1, 1, 1)) + board.scaled((0, 0, -1000), (0, 0, 0)))
        rig.pump_until(lambda: len(rig.got["imu/accel"]) == 3)
    dev.close()
    acc = [m.values[:3] for m in rig.got["imu/accel"]]
    np.testing.assert_allclose(acc[0], [9.80665, 0, 0], atol=1e-9)
    np.testing.assert_allclose(acc[1], [0, 9.80665, 0], atol=1e-9)
    np.testing.assert_allclose(acc[2], [0, 0, -9.80665], atol=1e-9)
    gyro = [m.values[3:] for m in rig.got["imu/gyro"]]
    np.testing.assert_allclose(gyro[0], [0.5, 0, 0])
    np.testing.assert_allclose(gyro[1], [0, 0.25, 0])


def test_gnss_without_fix_is_dropped_and_positions_are_local(tmp_path: Path) -> None:
    dev = Pty(tmp_path / "tty")
    board = Board()
    with InprocSystem(status_period_s=0) as system:
        rig = Rig(system, _cfg(str(dev.path)))
        dev.write(board.gps(0.0, 0.0, 0.0, fix=1) + board.gps(47.3987, 8.5466, 490.0))
        rig.pump_until(lambda: rig.got["gps"])
    dev.close()
    (gps,) = rig.got["gps"]
    expected = enu_from_geodetic(47.3987, 8.5466, 490.0, EnuDatum(47.3977, 8.5456, 488.0))
    np.testing.assert_allclose(gps.values[:3], expected, atol=1e-3)
    # no h_acc: σ = HDOP (1.20) × uere_m (4 m)
    np.testing.assert_allclose(np.sqrt(gps.covariance[0, 0]), 1.2 * 4.0, rtol=1e-9)
    assert rig.drivers[2].faults.counts["no fix"] == 1  # type: ignore[attr-defined]


def test_udp_stream_on_loopback() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    board = Board()
    with InprocSystem(status_period_s=0) as system:
        rig = Rig(system, _cfg(f"udp://127.0.0.1:{port}"))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for i in range(20):
                tx.sendto(
                    board.highres((0.0, 0.0, -9.8), (0.0, 0.0, 0.01 * i)), ("127.0.0.1", port)
                )
                # the start of a MAVLink 1 frame that never ends: a stream parser would take
                # the next datagram's bytes for its rest and lose that frame
                tx.sendto(b"\xfe\x09\x00\x01", ("127.0.0.1", port))
                tx.sendto(board.attitude(0.0, 0.0, 0.01 * i), ("127.0.0.1", port))
            rig.pump_until(lambda: len(rig.got["imu/gyro"]) == 20 and len(rig.got["att"]) == 20)
    yaw_rates = [m.values[5] for m in rig.got["imu/gyro"]]
    np.testing.assert_allclose(yaw_rates, [-0.01 * i for i in range(20)], atol=1e-7)
    assert rig.drivers[0].faults.counts["truncated datagram"] == 20  # type: ignore[attr-defined]


def test_frames_from_another_system_id_are_ignored(tmp_path: Path) -> None:
    dev = Pty(tmp_path / "tty")
    with InprocSystem(status_period_s=0) as system:
        rig = Rig(system, _cfg(str(dev.path), ", system_id: 7"))
        dev.write(Board(3).attitude(0.0, 0.0, 1.0) + Board(7).attitude(0.0, 0.0, 2.0))
        rig.pump_until(lambda: rig.got["att"])
    dev.close()
    assert len(rig.got["att"]) == 1
    yaw = euler_zyx_from_quat(rig.got["att"][0].values[3:])[0]
    assert yaw == pytest.approx(np.pi / 2 - 2.0)


def test_a_sensor_the_driver_cannot_publish_is_a_config_error() -> None:
    text = CONFIG.replace("att: {message: Pose3D, node: board}", "att: {message: Twist2D}")
    text = text.replace(
        "mask: [roll, pitch, yaw]\n      noise: {std: [0.02, 0.02, 0.05]}",
        "noise: {std: [0.1, 0.1, 0.1]}",
    )
    cfg = load_config_text(text % {"device": "/dev/null", "extra": ""}, "m.yaml")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("board")
        with pytest.raises(ConfigError, match="mavlink driver publishes imu"):
            MavlinkDriver(node, cfg.sensor("att"), cfg.sensor("att").params.driver.options)


def test_global_position_int_with_the_configured_noise(tmp_path: Path) -> None:
    dev = Pty(tmp_path / "tty")
    board = Board()
    with InprocSystem(status_period_s=0) as system:
        rig = Rig(system, _cfg(str(dev.path), ", gnss_message: GLOBAL_POSITION_INT"))
        m = board.mav.global_position_int_encode(1, 473987000, 85466000, 490000, 2000, 0, 0, 0, 0)
        dev.write(bytes(m.pack(board.mav)) + board.gps(47.0, 8.0, 0.0))  # GPS_RAW_INT: unused
        rig.pump_until(lambda: rig.got["gps"])
        settle = time.monotonic() + 0.3  # the GPS_RAW_INT would have come by now
        rig.pump_until(lambda: time.monotonic() > settle)
    dev.close()
    (gps,) = rig.got["gps"]
    expected = enu_from_geodetic(47.3987, 8.5466, 490.0, EnuDatum(47.3977, 8.5456, 488.0))
    np.testing.assert_allclose(gps.values[:3], expected, atol=1e-3)
    # no accuracy in GLOBAL_POSITION_INT: the sensor's configured σ (2, 2, 4 m)
    np.testing.assert_allclose(np.diag(gps.covariance)[:3], [4.0, 4.0, 16.0], atol=1e-6)


def test_an_unplugged_board_is_reopened_and_the_node_degraded(tmp_path: Path) -> None:
    dev = Pty(tmp_path / "ttyACM0")
    board = Board()
    with InprocSystem(status_period_s=0) as system:
        rig = Rig(system, _cfg(str(dev.path), ", reconnect_s: 0.05"))
        conn = rig.drivers[0].conn  # type: ignore[attr-defined]
        dev.write(board.attitude(0.0, 0.0, 0.0))
        rig.pump_until(lambda: len(rig.got["att"]) == 1)
        dev.unplug()
        rig.pump_until(lambda: not conn.link.connected)
        assert "device lost" in rig.node.last_error
        assert rig.node.health() == HEALTH_DEGRADED
        dev.plug()
        rig.pump_until(lambda: conn.link.connected)
        dev.write(board.attitude(0.0, 0.0, 1.0))
        rig.pump_until(lambda: len(rig.got["att"]) == 2)
    dev.close()
    assert conn.link.outages == 1


def test_frames_through_a_socat_null_modem(tmp_path: Path) -> None:
    """socat's two linked ptys are a virtual null-modem cable: one end is the board's, the
    driver reads the other, with termios settings socat (not the test) made."""
    import shutil
    import subprocess

    socat = shutil.which("socat")
    if socat is None:
        pytest.skip("socat is not installed (make deps-system installs it)")
    board_end, vind_end = tmp_path / "board", tmp_path / "ttyS9"
    proc = subprocess.Popen(
        [socat, f"pty,raw,echo=0,link={board_end}", f"pty,raw,echo=0,link={vind_end}"]
    )
    fd = -1
    try:
        deadline = time.monotonic() + 10
        while not (board_end.exists() and vind_end.exists()):
            assert time.monotonic() < deadline, "socat made no ptys"
            time.sleep(0.02)
        fd = os.open(board_end, os.O_RDWR | os.O_NOCTTY)
        board = Board()
        with InprocSystem(status_period_s=0) as system:
            rig = Rig(system, _cfg(str(vind_end), ", baud: 921600"))
            for i in range(50):
                os.write(fd, board.highres((0.0, 0.0, -9.8), (0.0, 0.0, 0.001 * i)))
            rig.pump_until(lambda: len(rig.got["imu/gyro"]) == 50)
    finally:
        if fd >= 0:
            os.close(fd)
        proc.terminate()
        proc.wait(5)
    np.testing.assert_allclose(
        [m.values[5] for m in rig.got["imu/gyro"]], [-0.001 * i for i in range(50)], atol=1e-7
    )


def test_a_file_of_frames_is_not_a_device(tmp_path: Path) -> None:
    log = tmp_path / "flight.tlog"
    log.write_bytes(Board().attitude(0.0, 0.0, 0.0))
    cfg = _cfg(str(log))
    with InprocSystem(status_period_s=0) as system, pytest.raises(ConfigError, match="is a file"):
        make_driver(system.node("board"), cfg, cfg.sensor("att"), 0)
