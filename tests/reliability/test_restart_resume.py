"""Issue 15, item 7: a filter process SIGKILLed under ``vind run`` is restarted and resumes from
its last published estimate instead of jumping back to its initial state."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tests.integration.test_run_supervised import CONFIG, _free_port
from vind.config import load_config
from vind.fusion.plan import build_fusion
from vind.msg import Estimate
from vind.node.node import Node, NodeOptions
from vind.transport import DirectoryClient
from vind.transport.options import DirectoryOptions

ROOT = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.integration, pytest.mark.timeout(240)]


def _xy(est: Any) -> tuple[float, float]:
    return float(est.pose.values[0]), float(est.pose.values[1])


def _pid_of(client: DirectoryClient, name: str) -> int | None:
    try:
        return next((n.pid for n in client.list_nodes() if n.name == name), None)
    except Exception:  # the directory is not up yet
        return None


@pytest.mark.xdist_group("vind-run")
def test_killed_filter_resumes_from_its_last_estimate(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    port = _free_port()
    cfg = tmp_path / "run.yaml"
    cfg.write_text(CONFIG % {"port": port}, encoding="utf-8")
    config = load_config(cfg)
    build_fusion(config, "ekf").core.warm_up()  # a cold cache is not a hang
    x0, y0 = 0.06, -1.90  # the configuration's initial_state
    logs = tmp_path / "logs"
    run = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "vind",
            "run",
            str(cfg),
            "--quiet",
            "--duration-s",
            "150",
            "--log-dir",
            str(logs),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
    )
    got: list[tuple[float, Any]] = []
    monitor = None
    try:
        endpoint = f"tcp://127.0.0.1:{port}"
        with DirectoryClient(endpoint) as client:
            deadline = time.monotonic() + 90
            while (pid := _pid_of(client, "ekf")) is None:
                assert run.poll() is None, "vind run ended early"
                assert time.monotonic() < deadline, "the filter did not register"
                time.sleep(0.3)
            monitor = Node(
                "monitor",
                NodeOptions(directory=DirectoryOptions(endpoint=endpoint), status_period_s=0),
            )
            monitor.subscribe("ekf", lambda e: got.append((time.monotonic(), e)), Estimate)
            monitor.start()
            deadline = time.monotonic() + 90
            # settled: both sensors fused for a while, away from where it started
            while not (
                len(got) > 40
                and not got[-1][1].missing_sensors
                and got[-1][1].measurements_fused > 100
            ):
                assert time.monotonic() < deadline, "no settled estimate"
                time.sleep(0.1)
            time.sleep(2.0)
            os.kill(pid, signal.SIGKILL)
            t_kill = time.monotonic()
            last = got[-1][1]
            deadline = time.monotonic() + 90
            while _pid_of(client, "ekf") in (None, pid) or not [
                e for t, e in got if t > t_kill + 0.3
            ]:
                assert run.poll() is None, "vind run ended"
                assert time.monotonic() < deadline, "the filter was not restarted"
                time.sleep(0.1)
            time.sleep(1.0)
        after = [e for t, e in got if t > t_kill + 0.3]
        down_s = next(t for t, _ in got if t > t_kill + 0.3) - t_kill
        first = after[0]
        lx, ly = _xy(last)
        # the robot's speed before the kill: over the last second of estimates
        before = [e for t, e in got if t_kill - 1.5 < t < t_kill]
        span_s = (before[-1].stamp_ns - before[0].stamp_ns) * 1e-9
        speed = math.dist(_xy(before[-1]), _xy(before[0])) / span_s if span_s > 0 else 0.0
        # the restarted filter's first estimates: the resumed belief, predicted with the IMU,
        # and corrected by its first measurements to where the robot went while it was down
        jumps = [math.dist(_xy(e), (lx, ly)) for e in after[:5]]
        from_initial = math.dist((lx, ly), (x0, y0))
        moved = speed * down_s  # about how far the robot went meanwhile
        log_text = (logs / "ekf.log").read_text(encoding="utf-8", errors="replace")
        assert "resumed from its last estimate" in log_text
        # before: the first estimates of the restarted filter were its initial state, 1.5-1.7 m
        # (here several metres) from the last ones
        assert from_initial > 1.0, "the test needs a last estimate away from the initial state"
        assert max(jumps) < moved + 0.3, (
            f"first estimates {jumps} m from the last before the kill; the robot moved "
            f"about {moved:.2f} m meanwhile"
        )
        assert first.pose is not None
        record_property(
            "figures",
            f"filter down {down_s:.2f} s (robot at {speed:.2f} m/s: ~{moved:.2f} m); its first "
            f"5 estimates after the restart {min(jumps):.2f}-{max(jumps):.2f} m from the last "
            f"before SIGKILL; its initial state is {from_initial:.2f} m from it",
        )
    finally:
        if monitor is not None:
            monitor.close()
        if run.poll() is None:
            run.send_signal(signal.SIGINT)
            try:
                run.wait(timeout=15)
            except subprocess.TimeoutExpired:
                run.kill()


RESUME_CONFIG = """\
version: 1
topology:
  sensors:
    pose: {message: Pose2D, consumers: {f: measurement}}
  filters:
    f: {}
parameters:
  sensors:
    pose: {rate_hz: 10, driver: {kind: replay}, use_message_covariance: true}
  filters:
    f:
      motion_model: cv2d
      process_noise: {diagonal: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3]}
      initial_covariance: {diagonal: [10, 10, 1, 1, 1, 1]}
      output_rate_hz: 50
"""


def test_a_bad_last_estimate_file_means_the_initial_state(tmp_path: Path) -> None:
    """Whatever the file holds, the filter starts (from it only if it is sound and recent)."""
    import numpy as np

    from vind.config import load_config_text
    from vind.node.inproc import InprocSystem
    from vind.node.runtime import FilterNode

    config = load_config_text(RESUME_CONFIG, "resume.yaml")
    names = ("x", "y", "yaw", "vx", "vy", "yaw_rate")
    x = np.array([3.0, -1.0, 0.5, 0.0, 0.0, 0.0])
    P = np.eye(6) * 0.01
    path = tmp_path / "f.estimate.npz"

    def save(**fields: Any) -> None:
        with path.open("wb") as out:
            np.savez(out, **fields)

    def save_npy() -> None:
        with path.open("wb") as out:
            np.save(out, x)

    def garbage() -> None:
        path.write_bytes(b"\x00not a zip" * 100)

    def truncated() -> None:
        save(**good)
        path.write_bytes(path.read_bytes()[:50])

    with InprocSystem(status_period_s=0) as system:
        now = system.node("clock").clock.now_ns()
        good = {"x": x, "P": P, "stamp_ns": np.int64(now), "names": np.array(names)}
        old = np.int64(now - 3600 * 10**9)
        cases: list[tuple[str, Callable[[], None], bool]] = [
            ("garbage", garbage, False),
            ("truncated", truncated, False),
            ("another model", lambda: save(**{**good, "names": np.array(names[::-1])}), False),
            ("wrong shape", lambda: save(**{**good, "x": x[:3]}), False),
            ("NaN", lambda: save(**{**good, "P": P * np.nan}), False),
            ("an hour old", lambda: save(**{**good, "stamp_ns": old}), False),
            ("an .npy", save_npy, False),
            ("missing field", lambda: save(x=x, P=P), False),
            ("sound", lambda: save(**good), True),
        ]  # fmt: skip
        for i, (what, write, resumes) in enumerate(cases):
            write()
            fn = FilterNode(system.node(f"f{i}"), config, "f", state_path=path)
            assert (fn.resumed_from is not None) == resumes, what
            if resumes:
                assert fn.resumed_from is not None
                assert np.array_equal(fn.resumed_from[0], x)
