"""The nmea driver: sentences made by pynmea2, carried by a pseudo-terminal, TCP on loopback
and a file; fixes become local positions with the receiver's covariance; bad lines are counted.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.support.devices import Pty
from vind.config import VindConfig, load_config_text
from vind.errors import ConfigError
from vind.msg import MessageKind
from vind.node.devices import Faults
from vind.node.drivers import make_driver
from vind.node.inproc import InprocSystem
from vind.node.nmea import NmeaDriver, NmeaParser
from vind.observers import EnuDatum, enu_from_geodetic

pynmea2 = pytest.importorskip("pynmea2", reason="pynmea2 (vind[devices])")

DATUM = (47.3977, 8.5456, 488.0)

CONFIG = """\
version: 1
topology:
  sensors:
    gps: {message: %(message)s, producer: gnss}
parameters:
  sensors:
    gps:
      rate_hz: 5
      driver: {kind: nmea, options: {device: "%(device)s"%(extra)s}}
      noise: {std: %(std)s}
      producer_options: {datum: [47.3977, 8.5456, 488.0]}
"""


def _cfg(device: str, extra: str = "", message: str = "Pose2D") -> VindConfig:
    std = "[3.0, 3.0]" if message == "Pose2D" else "[3.0, 3.0, 6.0]"
    return load_config_text(
        CONFIG % {"device": device, "extra": extra, "message": message, "std": std}, "n.yaml"
    )


def _dm(deg: float, lat: bool) -> tuple[str, str]:
    """Degrees as NMEA's ddmm.mmmmm and hemisphere."""
    a = abs(deg)
    d = int(a)
    width = 2 if lat else 3
    text = f"{d:0{width}d}{(a - d) * 60.0:08.5f}"
    return text, ("N" if deg >= 0 else "S") if lat else ("E" if deg >= 0 else "W")


def gga(t: str, lat: float, lon: float, msl_m: float, sep_m: float, quality: int = 1,
        hdop: float = 1.5) -> bytes:  # fmt: skip
    la, ns = _dm(lat, True)
    lo, ew = _dm(lon, False)
    fields = (t, la, ns, lo, ew, str(quality), "09", f"{hdop:.1f}", f"{msl_m:.2f}", "M",
              f"{sep_m:.2f}", "M", "", "")  # fmt: skip
    return (str(pynmea2.GGA("GN", "GGA", fields)) + "\r\n").encode()


def gst(t: str, s_lat: float, s_lon: float, s_alt: float) -> bytes:
    fields = (t, "1.0", "0.5", "0.4", "30.0", f"{s_lat}", f"{s_lon}", f"{s_alt}")
    return (str(pynmea2.GST("GN", "GST", fields)) + "\r\n").encode()


def rmc(t: str, lat: float, lon: float, status: str = "A") -> bytes:
    la, ns = _dm(lat, True)
    lo, ew = _dm(lon, False)
    fields = (t, status, la, ns, lo, ew, "0.0", "0.0", "231226", "", "")
    return (str(pynmea2.RMC("GP", "RMC", fields)) + "\r\n").encode()


def _local(lat: float, lon: float, h: float) -> Any:
    return enu_from_geodetic(lat, lon, h, EnuDatum(*DATUM))


# --- the parser ---------------------------------------------------------------------------------


def test_gga_waits_for_the_gst_of_its_epoch() -> None:
    p = NmeaParser(Faults("t"))
    # a receiver that sends GST: the first GGA is published with HDOP (GST not seen yet) ...
    fixes = p.feed(gga("120000.00", 47.3987, 8.5466, 440.0, 48.0), 1)
    assert len(fixes) == 1 and fixes[0].cov_enu_m2 is not None
    np.testing.assert_allclose(np.diag(fixes[0].cov_enu_m2), [36.0, 36.0, 144.0])  # 1.5 × 4 m
    assert fixes[0].alt_m == pytest.approx(488.0)  # MSL + geoid separation
    assert p.feed(gst("120000.00", 0.03, 0.02, 0.05), 2) == []  # no GGA waiting
    # ... then each GGA waits for its GST: covariance diag(σ_lon², σ_lat², σ_alt²) in E, N, U
    assert p.feed(gga("120001.00", 47.3987, 8.5466, 440.0, 48.0), 3) == []
    (fix,) = p.feed(gst("120001.00", 0.03, 0.02, 0.05), 4)
    assert fix.stamp_ns == 3  # stamped when its GGA came
    assert fix.cov_enu_m2 is not None
    np.testing.assert_allclose(np.diag(fix.cov_enu_m2), [0.02**2, 0.03**2, 0.05**2])
    # a GST that does not come: the GGA goes out with HDOP when the wait is over
    assert p.feed(gga("120002.00", 47.3987, 8.5466, 440.0, 48.0), 10) == []
    assert p.flush(10 + 10**8) == []
    (late,) = p.flush(10 + 6 * 10**8)
    assert late.cov_enu_m2 is not None
    np.testing.assert_allclose(np.diag(late.cov_enu_m2), [36.0, 36.0, 144.0])


def test_malformed_lines_are_counted_and_logged_once(caplog: pytest.LogCaptureFixture) -> None:
    p = NmeaParser(Faults("gps"))
    good = gga("120000.00", 47.3987, 8.5466, 440.0, 48.0)
    assert not good.endswith(b"*00\r\n")
    bad_sum = good[:-4] + b"00\r\n"
    data = (
        b"\xff\xfe binary\r\n"
        + b"hello\r\n"
        + bad_sum
        + bad_sum
        + b"$GPGGA,120000.00,4723.9,N*7F\r\n"  # wrong checksum again
        + b"$GPGGA,120000.00,4723.9,N\r\n"  # no checksum at all
        + gga("120001.00", 0.0, 0.0, 0.0, 0.0, quality=0)
        + good
    )
    with caplog.at_level(logging.WARNING, logger="vind.node.devices"):
        fixes = p.feed(data[:17], 0) + p.feed(data[17:], 0)
    assert len(fixes) == 1
    assert p.faults.counts == {"not NMEA": 2, "bad checksum": 4}
    assert p.no_fix == 1
    logged = [r.message for r in caplog.records]
    assert len(logged) == 2 and all("malformed data" in m for m in logged)


def test_rmc_only_receivers_and_void_fixes() -> None:
    p = NmeaParser(Faults("t"))
    assert p.feed(rmc("120000.00", 47.0, 8.0, status="V"), 0) == []
    (fix,) = p.feed(rmc("120001.00", 47.3987, 8.5466), 0)
    assert fix.cov_enu_m2 is None and np.isnan(fix.alt_m)
    assert fix.lat_deg == pytest.approx(47.3987)
    # once GGA is seen, RMC (the same position, no height) is not used
    assert len(p.feed(gga("120002.00", 47.3987, 8.5466, 440.0, 48.0), 0)) == 1
    assert p.feed(rmc("120002.00", 47.3987, 8.5466), 0) == []


# --- the driver on real byte streams -----------------------------------------------------------


def _spin(
    system: InprocSystem, driver: Any, node: Any, predicate: Any, timeout_s: float = 5
) -> None:
    def step() -> bool:
        driver.poll(node.clock.now_ns())
        return bool(predicate())

    system.spin_until(step, timeout_s=timeout_s)


def _rig(system: InprocSystem, cfg: VindConfig, kind: MessageKind) -> tuple[Any, Any, list[Any]]:
    node = system.node("gps")
    driver = make_driver(node, cfg, cfg.sensor("gps"), node.clock.now_ns())
    got: list[Any] = []
    sub = system.node("listener").subscribe("gps", got.append, kind)
    system.spin_until(lambda: bool(sub.publishers), timeout_s=10)
    return node, driver, got


def test_pty_receiver_publishes_local_positions(tmp_path: Path) -> None:
    dev = Pty(tmp_path / "ttyUSB0")
    with InprocSystem(status_period_s=0) as system:
        node, driver, got = _rig(system, _cfg(str(dev.path)), MessageKind.POSE2D)
        _spin(system, driver, node, lambda: driver.link.connected)
        for i in range(5):
            t = f"1200{i:02d}.00"
            lat = 47.3977 + 1e-5 * i
            dev.write(gga(t, lat, 8.5456, 440.0, 48.0, hdop=0.8) + b"garbage\r\n")
            _spin(system, driver, node, lambda i=i: len(got) == i + 1)
    dev.close()
    for i, m in enumerate(got):
        e, n, _ = _local(47.3977 + 1e-5 * i, 8.5456, 488.0)
        np.testing.assert_allclose(m.values[:2], [e, n], atol=1e-3)
        assert m.mask == 0b011
        np.testing.assert_allclose(np.diag(m.covariance)[:2], [(0.8 * 4) ** 2] * 2, rtol=1e-6)
    assert driver.faults.counts == {"not NMEA": 5}


def test_unplugged_receiver_is_reopened(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    dev = Pty(tmp_path / "ttyUSB0")
    with InprocSystem(status_period_s=0) as system:
        cfg = _cfg(str(dev.path), ", reconnect_s: 0.05")
        node, driver, got = _rig(system, cfg, MessageKind.POSE2D)
        _spin(system, driver, node, lambda: driver.link.connected)
        dev.write(gga("120000.00", 47.3987, 8.5466, 440.0, 48.0))
        _spin(system, driver, node, lambda: len(got) == 1)
        with caplog.at_level(logging.WARNING, logger="vind.node.devices"):
            dev.unplug()
            _spin(system, driver, node, lambda: not driver.link.connected)
            time.sleep(0.2)  # retries find no device
            _spin(system, driver, node, lambda: True)
            dev.plug()
            _spin(system, driver, node, lambda: driver.link.connected)
        dev.write(gga("120005.00", 47.3988, 8.5466, 440.0, 48.0))
        _spin(system, driver, node, lambda: len(got) == 2)
    dev.close()
    messages = [r.message for r in caplog.records]
    assert any("device lost" in m for m in messages)
    assert any("is back" in m for m in messages)
    assert driver.link.outages == 1


def test_tcp_stream_and_3d_positions() -> None:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    conns: list[socket.socket] = []
    accepted = threading.Thread(target=lambda: conns.append(server.accept()[0]), daemon=True)
    accepted.start()
    cfg = _cfg(f"tcp://127.0.0.1:{port}", message="Pose3D")
    try:
        with InprocSystem(status_period_s=0) as system:
            node, driver, got = _rig(system, cfg, MessageKind.POSE3D)
            _spin(system, driver, node, lambda: driver.link.connected)
            accepted.join(5)
            conns[0].sendall(gst("120000.00", 0.03, 0.02, 0.05))  # GST first, then its GGA
            conns[0].sendall(gga("120000.00", 47.3987, 8.5466, 442.0, 48.0))
            _spin(system, driver, node, lambda: len(got) == 1)
    finally:
        for c in conns:
            c.close()
        server.close()
    (m,) = got
    np.testing.assert_allclose(m.values[:3], _local(47.3987, 8.5466, 490.0), atol=1e-3)
    assert m.mask == 0b000111
    np.testing.assert_allclose(np.diag(m.covariance)[:3], [0.02**2, 0.03**2, 0.05**2], rtol=1e-6)


def test_a_file_is_replayed_at_the_pace_of_its_sentences(tmp_path: Path) -> None:
    log = tmp_path / "drive.nmea"
    log.write_bytes(
        b"".join(
            gga(
                f"2359{58 + i // 5:02d}.{(i % 5) * 20:02d}", 47.3977 + 1e-5 * i, 8.5456, 440.0, 48.0
            )
            for i in range(10)
        )
        + b"not a sentence\r\n"
    )
    cfg = _cfg(str(log), ", rate: 2.0")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("gps")
        start = node.clock.now_ns() + 10**9
        driver = make_driver(node, cfg, cfg.sensor("gps"), start)
        assert isinstance(driver, NmeaDriver)
        assert driver._replay is not None
        stamps = [f.stamp_ns - start for f in driver._replay]
        assert driver.poll(start - 1) == 0
        assert driver.poll(start + 10**9) == 10 and driver.done
    # 0.2 s apart in the file (across midnight), 0.1 s apart at rate 2
    np.testing.assert_allclose(np.diff(stamps), 10**8, atol=2)
    assert driver.faults.counts == {"not NMEA": 1}


def test_an_nmea_sensor_needs_the_gnss_producer(tmp_path: Path) -> None:
    text = CONFIG.replace(", producer: gnss", "").replace(
        "      producer_options: {datum: [47.3977, 8.5456, 488.0]}\n", ""
    )
    cfg = load_config_text(
        text % {"device": "/dev/null", "extra": "", "message": "Pose2D", "std": "[1, 1, 1]"},
        "n.yaml",
    )
    with (
        InprocSystem(status_period_s=0) as system,
        pytest.raises(ConfigError, match="expected producer: gnss"),
    ):
        make_driver(system.node("gps"), cfg, cfg.sensor("gps"), 0)
