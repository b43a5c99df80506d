"""The launcher's node-process environment: the child gets the parent's sys.path."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from vind.errors import ConfigError
from vind.node.launcher import Launcher, child_environment


def test_pythonpath_first_then_this_process_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    added = tmp_path / "added"
    monkeypatch.syspath_prepend(str(added))
    env = child_environment({"PYTHONPATH": f"/opt/plugins{os.pathsep}", "HOME": "/h"})
    entries = env["PYTHONPATH"].split(os.pathsep)
    assert entries[0] == "/opt/plugins"
    assert entries[1:] == [p for p in sys.path if p and p != "/opt/plugins"]
    assert str(added) in entries and env["HOME"] == "/h"


def test_child_sees_the_parent_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "only_here_mod.py").write_text("VALUE = 7\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    code = "import only_here_mod, vind.node.launcher; print(only_here_mod.VALUE)"
    out = subprocess.run(
        [sys.executable, "-c", code], env=child_environment(), capture_output=True, check=True
    )
    assert out.stdout.strip() == b"7"


CONFIG = """\
version: 1
directory: {endpoint: "tcp://127.0.0.1:1"}
topology:
  sensors:
    pose: {message: Pose2D}
parameters:
  sensors:
    pose:
      rate_hz: 10
      driver: {kind: %s}
      noise: {std: [0.1, 0.1, 0.1]}
"""


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("simm", r"sensors.pose.driver.kind: no driver 'simm' on this machine; registered kinds: "),
        ("no_such_mod_q.x:f", r"cannot import 'no_such_mod_q' \(no such module on the node"),
    ],
)
def test_a_kind_the_nodes_will_not_find_stops_vind_run_at_once(
    tmp_path: Path, kind: str, message: str
) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CONFIG % kind)
    with pytest.raises(ConfigError, match=message) as err:
        Launcher(cfg)
    if ":" not in kind:
        assert "replay, sim" in str(err.value)


def test_kinds_found_on_the_node_path_pass(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    site = tmp_path / "site"
    info = site / "kind_plugin-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: kind-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[vind.drivers]\nserial_imu = kind_plugin:SPEC\n")
    (site / "kind_plugin.py").write_text("raise RuntimeError('never imported by the check')\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CONFIG % "sim")
    assert Launcher(cfg).node_names == ["pose"]
    for kind in ("serial_imu", "kind_plugin:make"):
        cfg.write_text(CONFIG % f'"{kind}"')
        monkeypatch.delenv("PYTHONPATH", raising=False)
        with pytest.raises(ConfigError, match="sensors.pose.driver.kind"):
            Launcher(cfg)
        monkeypatch.setenv("PYTHONPATH", str(site))  # where the node processes will find it
        assert Launcher(cfg).node_names == ["pose"]


def test_external_sensors_get_no_process(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    text = (CONFIG % "external").replace(
        "    pose: {message: Pose2D}",
        "    pose: {message: Pose2D, consumers: {ekf: measurement}}\n"
        "    other: {message: Pose2D, node: ekf_node, consumers: {ekf: measurement}}\n"
        "  filters:\n    ekf: {node: ekf_node}",
    )
    text += (
        "    other: {rate_hz: 10, driver: {kind: external}, noise: {std: [0.1, 0.1, 0.1]}}\n"
        "  filters:\n"
        "    ekf: {motion_model: cv2d, process_noise: {scalar_identity: 0.01}}\n"
    )
    cfg.write_text(text)
    # pose is published by a program of the user's; ekf_node runs a filter, so it is started
    assert Launcher(cfg).node_names == ["ekf_node"]


def test_an_option_a_built_in_kind_does_not_take_stops_vind_run_at_once(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        CONFIG.replace(
            "{kind: %s}", "{kind: nmea, options: {device: /dev/ttyUSB0, baudrate: 9600}}"
        )
    )
    with pytest.raises(ConfigError, match="driver 'nmea' takes no option 'baudrate'; its options"):
        Launcher(cfg)
