"""Device links and what the device drivers share: addresses, missing devices, FIFOs, the
optional dependencies' error, malformed-data counting, the GNSS producer's datum."""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path

import numpy as np
import pytest

from tests.support.devices import Pty
from vind.errors import ConfigError, DeviceError, MessageError
from vind.msg import MessageKind
from vind.node.devices import (
    Faults,
    FileLink,
    GnssFixes,
    Reconnecting,
    SerialLink,
    TcpLink,
    UdpLink,
    device_problem,
    open_link,
    require,
)


def test_a_missing_optional_dependency_names_the_extra() -> None:
    with pytest.raises(ConfigError, match=r"pip install 'vind\[devices\]'") as err:
        require("no_such_package_q.sub", "mavlink")
    assert "driver 'mavlink' needs the Python package 'no_such_package_q'" in str(err.value)


def test_addresses_pick_their_link(tmp_path: Path) -> None:
    log = tmp_path / "fixes.nmea"
    log.write_text("")
    assert isinstance(open_link("udp://0.0.0.0:14550", baud=0, driver="d"), UdpLink)
    assert isinstance(open_link("tcp://127.0.0.1:2947", baud=0, driver="d"), TcpLink)
    assert isinstance(open_link(f"file://{log}", baud=0, driver="d"), FileLink)
    assert isinstance(open_link(str(log), baud=0, driver="d"), FileLink)  # a regular file
    assert isinstance(open_link("/dev/ttyUSB7", baud=9600, driver="d"), SerialLink)
    with pytest.raises(ConfigError, match="expected a serial device path, udp://"):
        open_link("bluetooth://aa:bb", baud=0, driver="d")
    with pytest.raises(ConfigError, match="expected udp://HOST:PORT"):
        open_link("udp://somewhere", baud=0, driver="d")


def test_device_problems_without_opening(tmp_path: Path) -> None:
    dev = Pty(tmp_path / "ttyACM0")
    try:
        assert device_problem(str(dev.path)) is None
        assert device_problem("udp://0.0.0.0:14550") is None  # networks are not probed
        assert "expected udp://HOST:PORT" in str(device_problem("udp://x"))
        dev.unplug()
        assert device_problem(str(dev.path)) == (
            f"no device {dev.path} on this machine (unplugged? --offline skips this check)"
        )
        assert "no file" in str(device_problem(f"file://{tmp_path / 'gone.nmea'}"))
        assert "expected a device address" in str(device_problem(None))
    finally:
        dev.close()


def test_reconnecting_reports_a_missing_device_once(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    pytest.importorskip("serial", reason="pyserial (vind[devices])")
    path = tmp_path / "ttyUSB0"
    link = Reconnecting(SerialLink(str(path), 115200, "t"), "imu", reconnect_s=0.0)
    with caplog.at_level(logging.WARNING, logger="vind.node.devices"):
        for _ in range(5):
            assert link.read() == b""
        assert not link.connected and link.outages == 1
        dev = Pty(path)
        try:
            assert link.read() == b"" and link.connected  # opened; nothing sent yet
            dev.write(b"$GPGGA\r\n")
            # a serial line delivers bytes as they come: the sentence may take several reads
            data = b""
            deadline = time.monotonic() + 5.0
            while not data.endswith(b"\r\n") and time.monotonic() < deadline:
                data += link.read()
                time.sleep(0.001)
            assert data == b"$GPGGA\r\n"
        finally:
            link.close()
            dev.close()
    messages = [r.message for r in caplog.records]
    assert sum("device missing" in m for m in messages) == 1
    assert sum("is back" in m for m in messages) == 1


def test_a_fifo_is_read_as_it_is_written(tmp_path: Path) -> None:
    fifo = tmp_path / "gnss.fifo"
    os.mkfifo(fifo)
    link = open_link(str(fifo), baud=0, driver="nmea")
    assert isinstance(link, FileLink)
    link.open()  # non-blocking: no writer needed yet
    writer = os.open(fifo, os.O_WRONLY)
    try:
        os.write(writer, b"$GPRMC,1\r\n")
        assert link.read() == b"$GPRMC,1\r\n"
        assert link.read() == b""
    finally:
        os.close(writer)
        link.close()
    with pytest.raises(DeviceError, match="not open"):
        link.read()


def test_faults_are_counted_per_kind_and_logged_once(caplog: pytest.LogCaptureFixture) -> None:
    faults = Faults("nmea /dev/ttyUSB0")
    with caplog.at_level(logging.WARNING, logger="vind.node.devices"):
        for i in range(3):
            faults("bad checksum", f"line {i}")
        faults("not NMEA", "binary")
    assert faults.counts == {"bad checksum": 3, "not NMEA": 1} and faults.total == 4
    assert [r.message for r in caplog.records] == [
        "nmea /dev/ttyUSB0: malformed data (bad checksum): line 0; dropped (further ones are "
        "counted, not logged)",
        "nmea /dev/ttyUSB0: malformed data (not NMEA): binary; dropped (further ones are "
        "counted, not logged)",
    ]


def test_gnss_datum_from_the_first_fix_when_none_is_configured() -> None:
    first = GnssFixes(MessageKind.POSE3D, "gps", None)
    values, cov, mask = first.position(47.5, 8.5, 410.0, np.diag([1.0, 4.0, 9.0]))
    np.testing.assert_allclose(values[:3], 0.0, atol=1e-9)  # the first fix is the origin
    assert first.datum is not None and (first.datum.lat_deg, first.datum.alt_m) == (47.5, 410.0)
    np.testing.assert_allclose(np.diag(cov)[:3], [1.0, 4.0, 9.0], atol=1e-9)
    assert mask == 0b000111
    values, _, _ = first.position(47.5, 8.5 + 1e-3, 410.0, np.eye(3))
    assert values[0] == pytest.approx(75.4, abs=0.1)  # 0.001° of longitude at 47.5° N
    with pytest.raises(MessageError, match="lat_deg: expected a latitude"):
        first.position(95.0, 0.0, 0.0, np.eye(3))
    planar = GnssFixes(MessageKind.POSE2D, "gps", (47.5, 8.5, 410.0))
    values, cov, mask = planar.position(47.5, 8.5, 420.0, np.diag([1.0, 4.0, 9.0]))
    assert mask == 0b011 and np.isnan(values[2])  # no heading from a fix
    np.testing.assert_allclose(np.diag(cov)[:2], [1.0, 4.0], atol=1e-9)
    with pytest.raises(ConfigError, match="publishes Pose2D or Pose3D"):
        GnssFixes(MessageKind.TWIST2D, "gps", None)
