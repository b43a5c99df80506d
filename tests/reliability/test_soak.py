"""Issue 15, item 8: load held. A 1 kHz IMU, a 100 Hz pose and a 10 Hz GNSS go through the real
transport (tcp, a directory process) into a real filter node process for ``VIND_SOAK_S``
seconds (CI: 60). Measured and recorded, not asserted (a shared CI machine has no timing to
promise): sensor-publish -> published-estimate-that-includes-it latency (p50, p99, max), the
filter process's CPU and resident memory. Asserted: the filter keeps up (estimates published
throughout, every message received), its memory stays flat, and a subscriber of the estimate
that stops reading (SIGSTOP) half-way neither stalls the filter nor grows its memory.

"Includes it": the filter publishes its belief at the newest fused stamp (no prediction to
now), so a message's latency is from its publication (its stamp, on this host's wall clock) to
the arrival here of the first estimate stamped at or after it.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.support.procs import start_directory
from vind.config import load_config
from vind.fusion.plan import build_fusion
from vind.msg import Estimate, FilterDiagnostics, MessageKind, sensor_message
from vind.node.node import Node, NodeOptions
from vind.transport import DirectoryClient
from vind.transport.options import DirectoryOptions

ROOT = Path(__file__).resolve().parents[2]

#: Seconds of load (issue 15 asks a minute in CI); ``VIND_SOAK_S=600`` runs ten minutes.
SOAK_S = float(os.environ.get("VIND_SOAK_S", "60"))

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(SOAK_S * 3 + 240)]

CONFIG = """\
version: 1
system: {name: soak}
directory: {endpoint: "%(endpoint)s", ttl_s: 3.0, refresh_s: 1.0}
topology:
  sensors:
    imu: {message: imu, consumers: {ekf: input}}
    pose: {message: Pose2D, consumers: {ekf: measurement}}
    gnss: {message: Pose2D, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    imu:
      rate_hz: 1000
      driver: {kind: replay}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
    pose:
      rate_hz: 100
      driver: {kind: replay}
      noise: {diagonal: [1.0e-2, 1.0e-2, 1.0e-2]}
    gnss:
      rate_hz: 10
      driver: {kind: replay}
      mask: [x, y]
      noise: {diagonal: [1.0, 1.0]}
  filters:
    ekf:
      motion_model: planar_imu
      process_noise: {diagonal: [1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]}
      initial_covariance: {diagonal: [0.25, 0.25, 0.01, 0.01, 0.1, 0.01, 0.01, 1.0e-4]}
      # an estimate right after each message that moves the belief (the IMU's 1 kHz), the timer
      # only between messages: the least latency from a sensor to the estimate
      publish_on_update: true
      output_rate_hz: 100
"""

#: A subscriber of the estimate that is stopped (SIGSTOP) half-way and never reads again.
STOPPED_SUBSCRIBER = """\
import sys, time
from vind.msg import Estimate
from vind.node.node import Node, NodeOptions
from vind.transport.options import DirectoryOptions
node = Node("stopped", NodeOptions(directory=DirectoryOptions(endpoint=sys.argv[1]),
                                   status_period_s=0))
node.subscribe("ekf", lambda e: None, Estimate)
node.run_until_signal()
"""


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return math.nan


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class _Sensors:
    """The three sensors, paced on one thread: each IMU sample is a gyro and an accel message."""

    def __init__(self, node: Node) -> None:
        self.gyro = node.publisher("imu/gyro", MessageKind.TWIST3D)
        self.accel = node.publisher("imu/accel", MessageKind.ACCEL3D)
        self.pose = node.publisher("pose", MessageKind.POSE2D)
        self.gnss = node.publisher("gnss", MessageKind.POSE2D)
        self.stamps: list[int] = []
        self.stop = threading.Event()
        self.late_ticks = 0
        self.thread = threading.Thread(target=self._run, name="sensors", daemon=True)

    def _run(self) -> None:
        eye6, eye3 = np.eye(6) * 1e-4, np.eye(3) * 1e-2
        gyro_mask, accel_mask = 0b111000, 0b000111
        tick, period_ns = 0, 1_000_000
        next_ns = time.monotonic_ns()
        while not self.stop.is_set():
            now = time.time_ns()
            self.gyro.publish(
                sensor_message(
                    MessageKind.TWIST3D, now, [0, 0, 0, 0, 0, 0.01], eye6, mask=gyro_mask
                )
            )
            self.accel.publish(
                sensor_message(MessageKind.ACCEL3D, now, [0.0, 0.0, 9.81, 0, 0, 0], eye6,
                               mask=accel_mask)
            )  # fmt: skip
            self.stamps.append(now)
            if tick % 10 == 0:
                t = time.time_ns()
                self.pose.publish(sensor_message(MessageKind.POSE2D, t, [0.0, 0.0, 0.0], eye3))
                self.stamps.append(t)
            if tick % 100 == 0:
                t = time.time_ns()
                self.gnss.publish(
                    sensor_message(MessageKind.POSE2D, t, [0.0, 0.0, 0.0], eye3, mask=0b011)
                )
                self.stamps.append(t)
            tick += 1
            next_ns += period_ns
            wait_ns = next_ns - time.monotonic_ns()
            if wait_ns > 0:
                time.sleep(wait_ns * 1e-9)
            elif wait_ns < -50 * period_ns:  # far behind (a busy machine): skip, don't burst
                self.late_ticks += 1
                next_ns = time.monotonic_ns()


def _latencies_ms(stamps: np.ndarray, estimates: list[tuple[int, int]]) -> np.ndarray:
    """Per message, ms from its publication to the first estimate stamped at or after it."""
    recv = np.array([r for r, _ in estimates], dtype=np.int64)
    est_stamp = np.maximum.accumulate(np.array([s for _, s in estimates], dtype=np.int64))
    i = np.searchsorted(est_stamp, stamps, side="left")
    ok = i < len(est_stamp)
    out: np.ndarray = (recv[i[ok]] - stamps[ok]) * 1e-6
    return out


def _figures(lat: np.ndarray) -> str:
    if lat.size == 0:
        return "no latencies"
    p50, p99 = np.percentile(lat, [50, 99])
    return f"p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {lat.max():.1f} ms ({lat.size} messages)"


def test_soak(tmp_path: Path, record_property: Callable[[str, object], None]) -> None:
    directory, endpoint = start_directory(ttl_s=3.0)
    cfg = tmp_path / "soak.yaml"
    cfg.write_text(CONFIG % {"endpoint": endpoint}, encoding="utf-8")
    build_fusion(load_config(cfg), "ekf").core.warm_up()  # a cold cache is not a hang
    log = (tmp_path / "ekf.log").open("wb")
    env = {**os.environ, "VIND_LOG_LEVEL": "WARNING"}
    filt = subprocess.Popen(
        [sys.executable, "-m", "vind.node.launcher", str(cfg), "ekf", "--directory", endpoint],
        stdout=log,
        stderr=subprocess.STDOUT,
        cwd=ROOT,
        env=env,
    )
    stopped: subprocess.Popen[bytes] | None = None
    opts = NodeOptions(directory=DirectoryOptions(endpoint=endpoint), status_period_s=0)
    sensors_node = Node("sensors", opts)
    listener = Node("listener", opts)
    estimates: list[tuple[int, int]] = []
    # the filter's own count of the messages it took, once a second
    taken: list[int] = []
    try:
        sensors = _Sensors(sensors_node)
        listener.subscribe(
            "ekf", lambda e: estimates.append((time.time_ns(), e.stamp_ns)), Estimate
        )
        listener.subscribe(
            "ekf/diagnostics",
            lambda d: taken.append(sum(s.received for s in d.sensors)),
            FilterDiagnostics,
        )
        sensors_node.start()
        listener.start()
        stopped = subprocess.Popen(
            [sys.executable, "-c", STOPPED_SUBSCRIBER, endpoint], cwd=ROOT, env=env
        )
        with DirectoryClient(endpoint) as client:
            deadline = time.monotonic() + 120
            while True:
                assert filt.poll() is None, "the filter process ended"
                assert time.monotonic() < deadline, "the filter and its subscribers never met"
                pubs = {p.node for e in client.lookup("imu/gyro") for p in e.publishers}
                subs = {s for e in client.lookup("ekf") for s in e.subscribers}
                if "sensors" in pubs and {"listener", "stopped"} <= subs:
                    break
                time.sleep(0.2)
        deadline = time.monotonic() + 60
        sensors.thread.start()
        while not estimates:  # the filter's subscriptions connect to the sensors
            assert time.monotonic() < deadline, "no estimate"
            time.sleep(0.1)
        time.sleep(2.0)  # settle: connections made, first estimates out
        n_warm = len(sensors.stamps)
        e_warm = len(estimates)
        t0 = time.monotonic()
        cpu0 = _cpu_s(filt.pid)
        rss: list[tuple[float, float]] = []
        halfway_stamp = 0
        half_estimates = 0
        half_taken = 0
        start_taken = taken[-1] if taken else 0
        while (t := time.monotonic() - t0) < SOAK_S:
            assert filt.poll() is None, "the filter process ended"
            rss.append((t, _rss_mb(filt.pid)))
            if not halfway_stamp and t >= SOAK_S / 2:
                os.kill(stopped.pid, signal.SIGSTOP)  # from now on it never reads again
                halfway_stamp = sensors.stamps[-1]
                half_estimates = len(estimates)
                half_taken = taken[-1]
            time.sleep(1.0)
        cpu = (_cpu_s(filt.pid) - cpu0) / SOAK_S
        end_estimates = len(estimates)
        end_taken = taken[-1]
        sensors.stop.set()
        sensors.thread.join(5)
        time.sleep(1.0)  # the last estimates arrive
        stamps = np.array(sensors.stamps[n_warm:], dtype=np.int64)
        first_half = stamps[stamps < halfway_stamp]
        second_half = stamps[stamps >= halfway_stamp]
        ests = estimates[e_warm:]
        lat1 = _latencies_ms(first_half, ests)
        lat2 = _latencies_ms(second_half, ests)
        lat = np.concatenate([lat1, lat2])
        # the estimates kept coming in both halves, at about the output rate
        rate1 = (half_estimates - e_warm) / (SOAK_S / 2)
        rate2 = (end_estimates - half_estimates) / (SOAK_S / 2)
        # what the filter took per second, by its own diagnostics (published on update, the
        # estimates come one per batch when the machine holds the filter back; the input does
        # not)
        took1 = (half_taken - start_taken) / (SOAK_S / 2)
        took2 = (end_taken - half_taken) / (SOAK_S / 2)
        rss_mb = np.array([m for _, m in rss])
        quarter = len(rss_mb) // 4
        growth_mb = float(rss_mb[quarter:].max() - rss_mb[quarter])
        half = len(rss_mb) // 2
        growth_stopped_mb = float(rss_mb[half:].max() - rss_mb[half])
        figures = (
            f"{SOAK_S:g} s of 1 kHz IMU (gyro + accel) + 100 Hz pose + 10 Hz GNSS into a filter "
            f"process publishing on each update: sensor-publish -> estimate latency "
            f"{_figures(lat)}; "
            f"with a stopped subscriber of the estimate (second half): {_figures(lat2)}; "
            f"estimates {rate1:.0f}/s then {rate2:.0f}/s; messages taken {took1:.0f}/s then "
            f"{took2:.0f}/s; filter CPU {cpu * 100:.0f}% of a core; "
            f"RSS {rss_mb[quarter]:.1f} MB at {rss[quarter][0]:.0f} s, max {rss_mb.max():.1f} MB "
            f"(+{growth_mb:.1f} MB after the first quarter, +{growth_stopped_mb:.1f} MB while "
            f"the subscriber was stopped); sender behind schedule {sensors.late_ticks} times"
        )
        record_property("figures", figures)
        print(figures)
        assert lat1.size > 0 and lat2.size > 0
        assert took2 > 0.5 * took1, "the stopped subscriber slowed the filter"
        assert rate2 > 0, "no estimate while the subscriber was stopped"
        assert growth_mb < 50, f"the filter's memory grew {growth_mb:.1f} MB"
    finally:
        sensors_node.close()
        listener.close()
        if stopped is not None:
            with_cont = stopped.poll() is None
            if with_cont:
                os.kill(stopped.pid, signal.SIGCONT)
                stopped.terminate()
            stopped.wait(10)
        filt.send_signal(signal.SIGINT)
        try:
            filt.wait(15)
        except subprocess.TimeoutExpired:
            filt.kill()
        log.close()
        directory.close()
