"""config.explain: the topology as text and dot, and where each option came from."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from vind.config import load_config
from vind.config.explain import (
    format_origins,
    option_origins,
    read_document,
    topology_dot,
    topology_text,
)
from vind.errors import ConfigError

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"

BASE = """\
version: 1
system: {name: bot}
topology:
  sensors:
    odom: {message: Twist2D, consumers: {ekf: measurement}}
    imu: {message: imu, host: robot, consumers: {ekf: measurement}}
  filters:
    ekf: {}
hosts: {robot: {address: 10.0.0.2}}
parameters:
  sensors:
    odom: {rate_hz: 50, driver: {kind: replay}, noise: {std: [0.1, 0.1, 0.05]}}
    imu:
      rate_hz: 100
      driver: {kind: replay}
      mask: [yaw_rate]
      noise: {std: [0.01]}
  filters:
    ekf: {motion_model: cv2d, process_noise: {scalar_identity: 0.01}}
"""

OVER = """\
extends: base.yaml
parameters:
  sensors:
    odom:
      rate_hz: 20
"""


def _files(tmp_path: Path) -> Path:
    (tmp_path / "base.yaml").write_text(BASE, encoding="utf-8")
    over = tmp_path / "over.yaml"
    over.write_text(OVER, encoding="utf-8")
    return over


def test_origins_name_the_file_the_base_or_the_default(tmp_path: Path) -> None:
    over = _files(tmp_path)
    config = load_config(over)
    origins = {o.key: o for o in option_origins(config, read_document(over))}
    rate = origins["parameters.sensors.odom.rate_hz"]
    assert (rate.value, rate.origin, rate.via_extends) == (20.0, f"{over}:5", False)
    imu_rate = origins["parameters.sensors.imu.rate_hz"]
    assert imu_rate.via_extends
    assert imu_rate.origin.endswith("base.yaml:14 (extends)")
    timeout = origins["parameters.sensors.odom.timeout_s"]
    assert (timeout.value, timeout.origin, timeout.mark) == (1.0, "default", None)
    mask = origins["parameters.sensors.imu.mask"]
    assert mask.value == ["yaw_rate"] and mask.origin.endswith("base.yaml:16 (extends)")


def test_every_option_of_the_resolved_file_is_listed(tmp_path: Path) -> None:
    over = _files(tmp_path)
    config = load_config(over)
    lines = format_origins(option_origins(config, read_document(over)))
    keys = {line.split(" = ")[0] for line in lines}
    assert "transport.recv_hwm" in keys
    assert "parameters.filters.ekf.ukf.alpha" in keys
    assert any(line.startswith('hosts.robot.address = "10.0.0.2"') for line in lines)


def test_read_document_reports_a_broken_base(tmp_path: Path) -> None:
    over = tmp_path / "over.yaml"
    over.write_text(OVER, encoding="utf-8")
    with pytest.raises(ConfigError, match=r"over\.yaml:1:10: extends: expected an existing file"):
        read_document(over)


def test_topology_text_shows_hosts_nodes_and_roles(tmp_path: Path) -> None:
    config = load_config(_files(tmp_path))
    text = topology_text(config)
    assert "  robot (10.0.0.2)\n    node imu: sensor imu" in text
    assert "[ekf] ekf · cv2d · 30 Hz ──▶ topic ekf (frames odom → base_link)" in text
    assert "◀── measurement odom (Twist2D on odom, 20 Hz): vx, vy, yaw_rate" in text
    assert "◀── measurement imu (imu on imu/gyro, 100 Hz): yaw_rate" in text


def test_topology_dot_is_valid_graphviz() -> None:
    config = load_config(EXAMPLES / "config" / "deployment_lab.yaml")
    dot = topology_dot(config)
    assert '"sensor:xsens" -> "filter:ekf_imu" [label="input", style=dashed];' in dot
    if shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not installed (make deps-system installs it)")
    done = subprocess.run(
        ["dot", "-Tsvg"], input=dot, capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    assert "<svg" in done.stdout and "ekf_imu" in done.stdout
    assert "cluster" in dot and done.stdout.count('<g id="clust') >= 2
