"""The device drivers against the bare libraries a user would otherwise call, in the same run.

A board or receiver writes into a pseudo-terminal from a thread; on the other side either the
bare library reads it (``os.read`` + ``pymavlink``'s ``parse_buffer``; ``os.read`` + line split +
``pynmea2.parse``), or Vind's driver does (pyserial, parsing, conversion to Vind messages,
validation, publishing on a node with no subscriber). The figures are seconds per message for
each and Vind's time as a multiple of the bare library's; the driver's cost per message bounds
the rate one node process can take from a device.

Run: ``.venv/bin/python benchmarks/bench_devices.py`` (or ``python -m benchmarks devices``).
"""

from __future__ import annotations

import os
import sys
import tempfile
import termios
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pynmea2
from pymavlink.dialects.v20 import common as mavlink

from vind.config import load_config_text
from vind.node.drivers import make_driver
from vind.node.inproc import InprocSystem

CONFIG = """\
version: 1
topology:
  sensors:
    imu: {message: imu}
    gps: {message: Pose2D, producer: gnss}
parameters:
  sensors:
    imu:
      rate_hz: 1000
      driver: {kind: mavlink, options: {device: "%(dev)s"}}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
    gps:
      rate_hz: 10
      driver: {kind: nmea, options: {device: "%(dev)s"}}
      noise: {std: [2.0, 2.0]}
      producer_options: {datum: [47.3977, 8.5456, 488.0]}
"""


def _mavlink_stream(n: int) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [
        mav.highres_imu_encode(i, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, *([0.0] * 7), 0).pack(mav)
        for i in range(n)
    ]
    return b"".join(bytes(f) for f in frames)


def _nmea_stream(n: int) -> bytes:
    lines = []
    for i in range(n):
        t = f"{(i // 36000) % 24:02d}{(i // 600) % 60:02d}{(i // 10) % 60:02d}.{i % 10}0"
        fields = (t, "4723.86452", "N", "00832.73564", "E", "1", "09", "0.9", "440.0", "M",
                  "48.0", "M", "", "")  # fmt: skip
        lines.append(str(pynmea2.GGA("GN", "GGA", fields)) + "\r\n")
    return "".join(lines).encode()


class _Device:
    """A pty whose master a thread fills with ``data``."""

    def __init__(self, path: Path) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave, termios.TCSANOW)
        path.unlink(missing_ok=True)
        path.symlink_to(os.ttyname(self.slave))
        self.path = path

    def feed(self, data: bytes) -> threading.Thread:
        def write() -> None:
            view = memoryview(data)
            while view:
                view = view[os.write(self.master, view[:4096]) :]

        t = threading.Thread(target=write, daemon=True)
        t.start()
        return t

    def close(self) -> None:
        os.close(self.master)
        os.close(self.slave)
        self.path.unlink(missing_ok=True)


def _bare(dev: _Device, data: bytes, count: Callable[[bytes], int], n: int) -> float:
    fd = os.open(dev.path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    try:
        t0 = time.perf_counter()
        writer = dev.feed(data)
        got = 0
        while got < n:
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                time.sleep(0.0005)
                continue
            got += count(chunk)
        writer.join()
        return time.perf_counter() - t0
    finally:
        os.close(fd)


def _vind(dev: _Device, data: bytes, sensor: str, n: int) -> float:
    cfg = load_config_text(CONFIG % {"dev": dev.path}, "bench.yaml")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("board")
        driver: Any = make_driver(node, cfg, cfg.sensor(sensor), 0)
        link = driver.conn.link if sensor == "imu" else driver.link
        while not link.connected:
            driver.poll(node.clock.now_ns())
        t0 = time.perf_counter()
        writer = dev.feed(data)
        published = 0
        while published < n:
            k = driver.poll(node.clock.now_ns())
            if k == 0:
                time.sleep(0.0005)
            published += k
        writer.join()
        elapsed = time.perf_counter() - t0
        driver.close()
    return elapsed


def run(n_frames: int = 20_000, n_sentences: int = 5_000) -> dict[str, float]:
    """Seconds per message, bare library and driver, MAVLink IMU frames and NMEA GGA sentences.

    Args:
        n_frames: HIGHRES_IMU frames (each gives two Vind messages: Accel3D and Twist3D).
        n_sentences: GGA sentences (each one GNSS position).
    """
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tty"
        mav = _mavlink_stream(n_frames)
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True

        def count_frames(chunk: bytes) -> int:
            return len(parser.parse_buffer(chunk) or [])

        dev = _Device(path)
        bare = _bare(dev, mav, count_frames, n_frames)
        dev.close()
        dev = _Device(path)
        vind = _vind(dev, mav, "imu", 2 * n_frames)
        dev.close()
        out["mavlink_bare_s_per_frame"] = bare / n_frames
        out["mavlink_driver_s_per_frame"] = vind / n_frames
        out["mavlink_driver_over_bare"] = vind / bare

        nmea = _nmea_stream(n_sentences)
        rest = [b""]

        def count_sentences(chunk: bytes) -> int:
            *lines, rest[0] = (rest[0] + chunk).split(b"\n")
            for line in lines:
                pynmea2.parse(line.strip().decode("ascii"), check=True)
            return len(lines)

        dev = _Device(path)
        bare = _bare(dev, nmea, count_sentences, n_sentences)
        dev.close()
        dev = _Device(path)
        vind = _vind(dev, nmea, "gps", n_sentences)
        dev.close()
        out["nmea_bare_s_per_sentence"] = bare / n_sentences
        out["nmea_driver_s_per_sentence"] = vind / n_sentences
        out["nmea_driver_over_bare"] = vind / bare
    return out


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key:40s} {value:12.4g}")
    sys.exit(0)
