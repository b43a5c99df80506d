"""Device drivers under the real runtime: ``vind run``'s launcher starts the driver and filter
nodes as processes; bytes come from a pseudo-terminal (NMEA sentences from pynmea2), UDP on
loopback (MAVLink frames from pymavlink's encoder), a sensor program (the process driver) and a
Node API program (the external kind). The receiver is unplugged mid-run and plugged back: the
filter reports it missing, then fuses it again."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support.devices import Pty
from vind.msg import Estimate, FilterDiagnostics, NodeStatus
from vind.node.launcher import Launcher, child_environment
from vind.node.node import Node, NodeOptions
from vind.node.status import HEALTH_DEGRADED
from vind.observers import EnuDatum, enu_from_geodetic
from vind.transport.options import DirectoryOptions

pynmea2 = pytest.importorskip("pynmea2", reason="pynmea2 (vind[devices])")
mavlink = pytest.importorskip("pymavlink.dialects.v20.common", reason="pymavlink (vind[devices])")

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "drivers"

GNSS = """\
version: 1
system: {name: gnss-run}
directory: {endpoint: "tcp://127.0.0.1:%(port)d", ttl_s: 2.0, refresh_s: 0.5}
topology:
  sensors:
    gps: {message: Pose2D, producer: gnss, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    gps:
      rate_hz: 5
      driver: {kind: %(kind)s, options: {device: "%(device)s", reconnect_s: 0.2}}
      noise: {std: [2.0, 2.0]}
      timeout_s: 1.0
      producer_options: {datum: [47.3977, 8.5456, 488.0]}
  filters:
    ekf:
      type: ekf
      motion_model: cv2d
      process_noise: {scalar_identity: 0.05}
      output_rate_hz: 10
"""


def _free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class System:
    """A launcher and a monitor node collecting the filter's estimates."""

    def __init__(self, config: Path, log_dir: Path) -> None:
        self.launcher = Launcher(config, log_dir=log_dir)
        self.estimates: list[Any] = []
        self.diagnostics: list[Any] = []
        self.statuses: list[Any] = []
        self.monitor: Node | None = None

    def start(self) -> None:
        self.launcher.start(start_delay_s=0.5)
        self.monitor = Node(
            "monitor",
            NodeOptions(
                directory=DirectoryOptions(endpoint=self.launcher.directory_endpoint),
                status_period_s=0,
            ),
        )
        self.monitor.subscribe("ekf", self.estimates.append, Estimate)
        self.monitor.subscribe("ekf/diagnostics", self.diagnostics.append, FilterDiagnostics)
        self.monitor.subscribe("/vind/status", self.statuses.append, NodeStatus)
        self.monitor.start()

    def wait(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            self.launcher.poll()
            if time.monotonic() > deadline:
                logs = {
                    p.name: p.read_text()[-2000:]
                    for p in (self.launcher.log_dir or Path()).glob("*.log")
                }
                raise AssertionError(
                    f"{what} not seen within {timeout_s} s; events: {self.launcher.events}; "
                    f"logs: {logs}"
                )
            time.sleep(0.1)

    def fused(self) -> int:
        """Measurements fused so far (the filter's per-sensor diagnostics, every second)."""
        if not self.diagnostics:
            return 0
        return sum(int(d.fused) for d in self.diagnostics[-1].sensors)

    def missing(self) -> tuple[str, ...]:
        """Sensors the filter reports missing now (its diagnostics are judged at the wall
        clock's time, so a sensor that stops is missing even when nothing else moves the
        filter's time; see the report of issue 12 on the estimate's own flag)."""
        if not self.diagnostics:
            return ("no diagnostics yet",)
        return tuple(d.sensor for d in self.diagnostics[-1].sensors if d.missing)

    def stop(self) -> None:
        if self.monitor is not None:
            self.monitor.close()
        self.launcher.stop()


@pytest.fixture
def run(tmp_path: Path) -> Iterator[Callable[[str], System]]:
    systems: list[System] = []

    def start(text: str) -> System:
        cfg = tmp_path / f"run{len(systems)}.yaml"
        cfg.write_text(text)
        s = System(cfg, tmp_path / "logs")
        systems.append(s)
        s.start()
        return s

    yield start
    for s in systems:
        s.stop()
    for s in systems:
        assert all(
            p.proc is not None and p.proc.poll() is not None for p in s.launcher.processes.values()
        )


def _gga(i: int, lat: float) -> bytes:
    t = time.gmtime()
    stamp = f"{t.tm_hour:02d}{t.tm_min:02d}{t.tm_sec:02d}.{(i % 5) * 20:02d}"
    minutes = (lat - 47.0) * 60.0
    fields = (stamp, f"47{minutes:08.5f}", "N", "00832.73600", "E", "1", "09", "0.9",
              "440.00", "M", "48.00", "M", "", "")  # fmt: skip
    return (str(pynmea2.GGA("GN", "GGA", fields)) + "\r\n").encode()


class Receiver:
    """A GNSS receiver at 5 Hz on a pseudo-terminal, on its own thread."""

    def __init__(self, dev: Pty) -> None:
        self.dev = dev
        self.plugged = threading.Event()
        self.plugged.set()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        i = 0
        while not self._stop.wait(0.2):
            with self._lock:
                if self.dev.master is None:
                    continue
                try:
                    self.dev.write(_gga(i, 47.3977 + 1e-6 * i))
                except OSError:
                    continue  # the pty fills up while nobody reads it (the driver restarts)
            i += 1

    def unplug(self) -> None:
        with self._lock:
            self.dev.unplug()

    def plug(self) -> None:
        with self._lock:
            self.dev.plug()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.dev.close()


@pytest.mark.integration
@pytest.mark.slow
def test_unplugged_receiver_goes_missing_and_is_fused_again(
    tmp_path: Path, run: Callable[[str], System]
) -> None:
    dev = Pty(tmp_path / "ttyUSB0")
    receiver = Receiver(dev)
    try:
        s = run(GNSS % {"port": _free_port(), "kind": "nmea", "device": dev.path})
        s.wait(lambda: s.fused() > 10 and not s.missing(), 240, "GNSS fixes fused")
        receiver.unplug()
        s.wait(lambda: "gps" in s.missing(), 20, "the unplugged receiver reported missing")
        # the driver's node says so too: DEGRADED, with the reason
        s.wait(
            lambda: any(
                st.node == "gps" and st.health == HEALTH_DEGRADED and "device" in st.last_error
                for st in s.statuses[-10:]
            ),
            20,
            "the gps node DEGRADED with the device's error",
        )
        fused = s.fused()
        time.sleep(0.5)
        assert s.fused() == fused  # nothing fused while it is away
        receiver.plug()
        s.wait(lambda: s.fused() > fused + 5 and not s.missing(), 30, "fixes fused again")
        # the driver process never died: the device came back to the same process
        assert s.launcher.processes["gps"].restarts == 0
        pose = s.estimates[-1].pose
        assert pose is not None and abs(pose.values[0]) < 50 and abs(pose.values[1]) < 50
        log = (tmp_path / "logs" / "gps.log").read_text()
        assert "device lost" in log and "is back" in log
    finally:
        receiver.stop()


@pytest.mark.integration
@pytest.mark.slow
def test_mavlink_gnss_over_udp_is_fused(run: Callable[[str], System]) -> None:
    port = _free_port(socket.SOCK_DGRAM)
    s = run(
        GNSS.replace(", reconnect_s: 0.2", "")
        % {"port": _free_port(), "kind": "mavlink", "device": f"udp://127.0.0.1:{port}"}
    )
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    stop = threading.Event()

    def board() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            i = 0
            while not stop.wait(0.1):
                frame = mav.gps_raw_int_encode(
                    i, 3, 473977420, 85455940, 488000, 90, 150, 0, 0, 10,
                    alt_ellipsoid=488000, h_acc=800, v_acc=1500,
                ).pack(mav)  # fmt: skip
                tx.sendto(frame, ("127.0.0.1", port))
                tx.sendto(b"\x00not mavlink\x00", ("127.0.0.1", port))
                i += 1

    thread = threading.Thread(target=board, daemon=True)
    thread.start()
    try:
        s.wait(lambda: s.fused() > 20 and not s.missing(), 240, "MAVLink GNSS fused")
    finally:
        stop.set()
        thread.join(2)
    pose = s.estimates[-1].pose
    assert pose is not None
    east, north, _ = enu_from_geodetic(47.397742, 8.545594, 488.0, EnuDatum(47.3977, 8.5456, 488.0))
    # the board stands still: the estimate sits at its fix (σ 0.8 m each)
    assert abs(pose.values[0] - east) < 1.5 and abs(pose.values[1] - north) < 1.5


@pytest.mark.integration
@pytest.mark.slow
def test_the_process_driver_example_feeds_the_filter(run: Callable[[str], System]) -> None:
    text = (EXAMPLES / "process.yaml").read_text()
    text = text.replace("tcp://127.0.0.1:5550", f"tcp://127.0.0.1:{_free_port()}")
    text = text.replace("restart_s: 1.0", f"restart_s: 1.0\n          cwd: {EXAMPLES}")
    s = run(text)
    s.wait(lambda: s.fused() > 20 and not s.missing(), 240, "the JSON sensor fused")
    pose = s.estimates[-1].pose
    assert pose is not None
    assert abs((pose.values[0] ** 2 + pose.values[1] ** 2) ** 0.5 - 2.0) < 0.5  # on the circle


@pytest.mark.integration
@pytest.mark.slow
def test_a_node_api_sensor_program_feeds_the_filter(run: Callable[[str], System]) -> None:
    port = _free_port()
    text = (EXAMPLES / "node.yaml").read_text().replace("5550", str(port))
    s = run(text)
    # the external sensor has no process of vind run's: only the filter's
    assert set(s.launcher.processes) == {"ekf"}
    program = subprocess.Popen(
        [sys.executable, str(EXAMPLES / "node_sensor.py"), f"tcp://127.0.0.1:{port}"],
        env=child_environment(),
    )
    try:
        s.wait(lambda: s.fused() > 20 and not s.missing(), 240, "the Node API sensor fused")
    finally:
        program.terminate()
        assert program.wait(10) == 0  # run_until_signal: a clean stop
    pose = s.estimates[-1].pose
    assert pose is not None
    assert abs((pose.values[0] ** 2 + pose.values[1] ** 2) ** 0.5 - 2.0) < 0.5
