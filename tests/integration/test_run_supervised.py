"""vind run: simulated sensors as separate processes; a killed sensor is restarted and the
filter recovers."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from vind.msg import Estimate, FilterDiagnostics
from vind.node.launcher import Launcher
from vind.node.node import Node, NodeOptions
from vind.transport.options import DirectoryOptions

CONFIG = """\
version: 1
system: {name: run-test}
directory: {endpoint: "tcp://127.0.0.1:%(port)d", ttl_s: 2.0, refresh_s: 0.5}
topology:
  sensors:
    xsens: {message: imu, consumers: {ekf: input}}
    hexamite: {message: Pose2D, producer: trilateration, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    xsens:
      rate_hz: 100
      driver: {kind: sim, options: {sensor: xsens, duration_s: 60}}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
      timeout_s: 0.3
    hexamite:
      rate_hz: 10
      driver: {kind: sim, options: {sensor: hexamite, duration_s: 60}}
      mask: [x, y]
      noise: {diagonal: [1.0e-2, 1.0e-2]}
      time_offset_s: -0.030
      timeout_s: 1.0
      producer_options: {beacons: {r1: [4.0, 3.0, 2.8], r2: [-4.0, 3.0, 2.8],
                                   r3: [-4.0, -3.0, 2.8], r4: [4.0, -3.0, 2.8]}}
  filters:
    ekf:
      motion_model: planar_imu
      process_noise: {diagonal: [1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]}
      initial_state: {x: 0.06, y: -1.90, yaw: 0.05}
      initial_covariance: {diagonal: [0.25, 0.25, 0.01, 0.01, 0.1, 0.01, 0.01, 1.0e-4]}
      output_rate_hz: 20
"""


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait(predicate: Any, timeout_s: float, what: str, launcher: Launcher) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        launcher.poll()
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} not seen within {timeout_s} s; events: {launcher.events}")
        time.sleep(0.1)


@pytest.mark.integration
@pytest.mark.slow
def test_killed_sensor_is_restarted_and_the_filter_recovers(tmp_path: Path) -> None:
    cfg = tmp_path / "run.yaml"
    port = _free_port()
    cfg.write_text(CONFIG % {"port": port})
    launcher = Launcher(cfg, log_dir=tmp_path / "logs")
    estimates: list[Any] = []
    diagnostics: list[Any] = []
    monitor: Node | None = None
    try:
        launcher.start(start_delay_s=1.0)
        monitor = Node(
            "monitor",
            NodeOptions(
                directory=DirectoryOptions(endpoint=launcher.directory_endpoint), status_period_s=0
            ),
        )
        monitor.subscribe("ekf", estimates.append, Estimate)
        monitor.subscribe("ekf/diagnostics", diagnostics.append, FilterDiagnostics)
        monitor.start()
        _wait(
            lambda: any(not e.missing_sensors and e.measurements_fused > 20 for e in estimates),
            90,
            "an estimate fusing both sensors",
            launcher,
        )
        xsens = launcher.processes["xsens"]
        assert xsens.proc is not None
        os.kill(xsens.proc.pid, signal.SIGKILL)
        _wait(
            lambda: any(ev.what == "restarting" for ev in launcher.events), 10, "restart", launcher
        )
        # while the IMU is gone the filter reports it missing ...
        _wait(lambda: "xsens" in estimates[-1].missing_sensors, 10, "xsens missing", launcher)
        n_before = len(estimates)
        # ... and once restarted, it is fused again and the estimate is whole
        _wait(
            lambda: len(estimates) > n_before and not estimates[-1].missing_sensors,
            90,
            "recovery after the restart",
            launcher,
        )
        assert launcher.processes["xsens"].restarts == 1
        assert any(ev.node == "xsens" and ev.what == "exited" for ev in launcher.events)
        assert "SIGKILL" in next(e.detail for e in launcher.events if e.what == "exited")
        last = estimates[-1]
        assert last.pose is not None
        assert abs(last.pose.values[0]) < 5 and abs(last.pose.values[1]) < 5  # on the lab floor
        assert diagnostics and {d.sensor for d in diagnostics[-1].sensors} == {"xsens", "hexamite"}
    finally:
        if monitor is not None:
            monitor.close()
        launcher.stop()
    assert all(
        p.proc is not None and p.proc.poll() is not None for p in launcher.processes.values()
    )


@pytest.mark.integration
def test_single_process_mode_runs_every_node(tmp_path: Path) -> None:
    from vind.config import load_config
    from vind.node.launcher import run_single_process

    cfg = tmp_path / "run.yaml"
    cfg.write_text(CONFIG % {"port": _free_port()})
    filters = run_single_process(load_config(cfg), duration_s=4.0)
    ekf = filters["ekf"]
    assert ekf.estimates_published > 10
    assert ekf.core.stats["hexamite"].applied > 5
    assert ekf.core.stats["xsens/gyro"].applied > 50
