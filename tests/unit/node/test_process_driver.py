"""The process driver: a real child program writing JSON lines; bad lines are counted, the
program is started again when it exits and stopped with the node."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vind.config import VindConfig, load_config_text
from vind.errors import ConfigError
from vind.msg import MessageKind
from vind.node.drivers import make_driver
from vind.node.inproc import InprocSystem
from vind.node.process_driver import ProcessDriver

EXAMPLES = Path(__file__).resolve().parents[3] / "examples" / "drivers"

CONFIG = """\
version: 1
topology:
  sensors:
    imu: {message: imu}
parameters:
  sensors:
    imu:
      rate_hz: 10
      driver: {kind: process, options: {command: %s, restart_s: 0.1}}
      imu: {gyro_noise_density: 1.0e-3, accel_noise_density: 1.0e-2}
"""

PROGRAM = """\
import json, sys
print(json.dumps({"stream": "gyro", "values": [None, None, None, 0.1, 0.2, 0.3],
                  "stamp_ns": 1000}))
print("not json")
print(json.dumps({"stream": "accel", "values": [0.0, 0.0, 9.81, None, None, None]}))
print(json.dumps({"stream": "magnetometer", "values": [1, 2, 3]}))
print(json.dumps({"stream": "accel", "values": [1.0]}))
print(json.dumps([1, 2]))
print("a warning on stderr", file=sys.stderr)
"""


def _cfg(program: Path) -> VindConfig:
    return load_config_text(CONFIG % f"['{{python}}', '{program}']", "p.yaml")


def _collect(
    system: InprocSystem, driver: Any, node: Any, predicate: Any, timeout_s: float = 20
) -> None:
    def step() -> bool:
        driver.poll(node.clock.now_ns())
        return bool(predicate())

    system.spin_until(step, timeout_s=timeout_s)


def test_json_lines_become_messages_and_bad_lines_are_counted(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    program = tmp_path / "sensor.py"
    program.write_text(PROGRAM)
    cfg = _cfg(program)
    gyro: list[Any] = []
    accel: list[Any] = []
    with InprocSystem(status_period_s=0) as system:
        node = system.node("imu")
        driver = make_driver(node, cfg, cfg.sensor("imu"), 0)
        assert isinstance(driver, ProcessDriver)
        listener = system.node("listener")
        subs = [
            listener.subscribe("imu/gyro", gyro.append, MessageKind.TWIST3D),
            listener.subscribe("imu/accel", accel.append, MessageKind.ACCEL3D),
        ]
        system.spin_until(lambda: all(s.publishers for s in subs), timeout_s=10)
        with caplog.at_level(logging.WARNING):
            # the program exits after its lines: it is started again, and says it all again
            _collect(system, driver, node, lambda: driver.starts >= 2 and len(accel) >= 2)
        driver.close()
    assert gyro[0].stamp_ns == 1000
    np.testing.assert_allclose(gyro[0].values[3:], [0.1, 0.2, 0.3])
    assert gyro[0].mask == 0b111000  # the nulls are not measured
    # no covariance in the line: the configured noise density at the rate
    np.testing.assert_allclose(np.diag(accel[0].covariance)[:3], [1e-4 * 10] * 3)
    assert accel[0].stamp_ns > 10**18  # stamped on arrival (wall clock)
    assert driver.faults.counts["not JSON"] >= 2
    assert driver.faults.counts["bad message"] >= 4  # unknown stream, wrong length (twice)
    assert driver.faults.counts["not an object"] >= 2
    logged = [r.message for r in caplog.records if "malformed data" in r.message]
    assert len(logged) == 3  # one per kind
    assert any("exited with code 0" in r.message for r in caplog.records)


def test_the_example_program_feeds_the_driver(tmp_path: Path) -> None:
    text = (EXAMPLES / "process.yaml").read_text()
    text = text.replace(
        'command: ["{python}", json_sensor.py',
        f'command: ["{{python}}", "{EXAMPLES / "json_sensor.py"}"',
    )
    text = text.replace('--rate-hz, "10"]', '--rate-hz, "50", --bad-every, "5"]')
    cfg = load_config_text(text, "process.yaml")
    got: list[Any] = []
    with InprocSystem(status_period_s=0) as system:
        node = system.node("circle")
        driver = make_driver(node, cfg, cfg.sensor("circle"), 0)
        sub = system.node("listener").subscribe("circle", got.append, MessageKind.POSE2D)
        system.spin_until(lambda: bool(sub.publishers), timeout_s=10)
        _collect(system, driver, node, lambda: len(got) >= 20)
        assert isinstance(driver, ProcessDriver)
        proc = driver._proc
        driver.close()
    assert proc is not None and proc.poll() is not None  # stopped with the driver
    radii = [np.hypot(m.values[0], m.values[1]) for m in got]
    np.testing.assert_allclose(radii, 2.0, atol=0.3)
    assert all(m.mask == 0b011 for m in got)
    assert driver.faults.counts["not JSON"] >= 3


def test_a_command_must_be_a_command_line() -> None:
    cfg = load_config_text(CONFIG % "[1, 2]", "p.yaml")
    with (
        InprocSystem(status_period_s=0) as system,
        pytest.raises(ConfigError, match="options.command: expected a command line"),
    ):
        make_driver(system.node("imu"), cfg, cfg.sensor("imu"), 0)


def test_a_program_that_does_not_start_is_counted_and_retried(tmp_path: Path) -> None:
    cfg = load_config_text(CONFIG % f"['{tmp_path / 'no-such-program'}']", "p.yaml")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("imu")
        driver = make_driver(node, cfg, cfg.sensor("imu"), 0)
        assert isinstance(driver, ProcessDriver)
        _collect(system, driver, node, lambda: driver.faults.counts.get("cannot start", 0) >= 2)
        assert driver.starts == 0
