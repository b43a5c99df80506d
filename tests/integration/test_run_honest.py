"""vind run never pretends: a node that fails at every start ends the run with exit code 1 and
its last error, a run where no node registers fails, and secure mode works through vind run."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from tests.integration.test_run_supervised import CONFIG, _free_port
from vind.config import load_config
from vind.fusion.plan import build_fusion
from vind.msg import Estimate
from vind.node import Node, NodeOptions
from vind.node.launcher import Launcher, port_holder
from vind.transport import generate_keys
from vind.transport.options import DirectoryOptions, SecurityOptions

ROOT = Path(__file__).resolve().parents[2]


def _vind(*argv: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "vind", *argv],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
        cwd=ROOT,
    )


@pytest.mark.integration
@pytest.mark.xdist_group("vind-run")
def test_a_node_failing_at_every_start_ends_the_run_with_its_error(tmp_path: Path) -> None:
    missing = tmp_path / "no-such-recording.bag"
    text = (CONFIG % {"port": _free_port()}).replace(
        "driver: {kind: sim, options: {sensor: hexamite, duration_s: 60}}",
        f"driver: {{kind: replay, options: {{file: {missing}, topic: /ranges}}}}",
    )
    cfg = tmp_path / "run.yaml"
    cfg.write_text(text, encoding="utf-8")
    t0 = time.monotonic()
    r = _vind("run", str(cfg), "--quiet", "--give-up-after", "1", timeout_s=120)
    took = time.monotonic() - t0
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "vind run: failed (1):" in r.stderr
    line = next(ln for ln in r.stderr.splitlines() if "failed at start" in ln)
    assert "hexamite" in line and "2 times in a row" in line and "no-such-recording" in line
    assert took < 100  # it ended on its own, long before any duration


@pytest.mark.integration
@pytest.mark.xdist_group("vind-run")
def test_no_node_registering_fails_the_run(tmp_path: Path) -> None:
    cfg = tmp_path / "run.yaml"
    cfg.write_text(CONFIG % {"port": _free_port()}, encoding="utf-8")
    # a node process needs far more than 50 ms to import and register
    launcher = Launcher(cfg, register_timeout_s=0.05)
    launcher.start()
    launcher.run(duration_s=30)
    assert launcher.failures and "no node registered with the directory" in launcher.failures[0]
    assert all(
        p.proc is not None and p.proc.poll() is not None for p in launcher.processes.values()
    )


@pytest.mark.integration
@pytest.mark.xdist_group("vind-run")
def test_secure_mode_without_keys_starts_nothing_and_says_how(tmp_path: Path) -> None:
    keys = tmp_path / "keys"
    keys.mkdir()
    text = (CONFIG % {"port": _free_port()}).replace(
        "system: {name: run-test}",
        f"system: {{name: run-test}}\nsecurity: {{enabled: true, keys_dir: {keys}}}",
    )
    cfg = tmp_path / "run.yaml"
    cfg.write_text(text, encoding="utf-8")
    r = _vind("run", str(cfg), "--quiet", "--duration-s", "5", timeout_s=60)
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("vind: error: security.enabled: no key pair in")
    assert f"vind keys generate directory --dir {keys}" in last


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.xdist_group("vind-run")
def test_secure_mode_through_vind_run_delivers_estimates_to_an_authenticated_node(
    tmp_path: Path,
) -> None:
    keys = tmp_path / "keys"
    port = _free_port()
    text = (CONFIG % {"port": port}).replace(
        "system: {name: run-test}",
        f"system: {{name: run-test}}\nsecurity: {{enabled: true, keys_dir: {keys}}}",
    )
    cfg = tmp_path / "run.yaml"
    cfg.write_text(text, encoding="utf-8")
    config = load_config(cfg)
    for name in ["directory", "vind-tool", *config.nodes()]:
        generate_keys(keys, name)
    topic = next(f.topic for f in config.filters())
    # compile (or load) the filter node's kernels here first: from a cold cache the node
    # would otherwise spend minutes compiling before its first estimate
    build_fusion(config, "ekf").core.warm_up()
    proc = subprocess.Popen(
        [sys.executable, "-m", "vind", "run", str(cfg), "--quiet", "--duration-s", "100"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    got: list[Any] = []  # decoded estimates (EstimateData)
    opts = NodeOptions(
        directory=DirectoryOptions(endpoint=f"tcp://127.0.0.1:{port}"),
        security=SecurityOptions(enabled=True, keys_dir=keys, key_name="vind-tool"),
        status_period_s=0,
    )
    try:
        with Node("vind-tool", opts) as node:
            node.subscribe(topic, got.append, Estimate)
            node.spin_until(lambda: len(got) >= 20, timeout_s=90)
            assert node.registered and node.secure
    finally:
        proc.terminate()
        _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "failed" not in err
    assert got[-1].stamp_ns > got[0].stamp_ns


@pytest.mark.integration
@pytest.mark.xdist_group("vind-run")
def test_a_held_directory_port_names_its_holder_and_the_way_out(tmp_path: Path) -> None:
    port = _free_port()
    cfg = tmp_path / "run.yaml"
    cfg.write_text(CONFIG % {"port": port}, encoding="utf-8")
    other = subprocess.Popen(
        [sys.executable, "-m", "vind", "directory", "--endpoint", f"tcp://127.0.0.1:{port}"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while port_holder(port) is None:
            assert time.monotonic() < deadline, "the other directory never listened"
            time.sleep(0.1)
        r = _vind("run", str(cfg), "--quiet", "--duration-s", "2", timeout_s=60)
        assert r.returncode == 1
        last = r.stderr.strip().splitlines()[-1]
        assert f"tcp://127.0.0.1:{port} is in use (held by pid {other.pid} (" in last
        assert "--directory tcp://HOST:PORT" in last and "--join" in last
        # and the way out works: the same system on another port
        free = _free_port()
        r = _vind(
            "run", str(cfg), "--quiet", "--duration-s", "3", "--directory",
            f"tcp://127.0.0.1:{free}", timeout_s=90,
        )  # fmt: skip
        assert r.returncode == 0, r.stderr
    finally:
        other.terminate()
        other.wait(10)


def test_with_host_only_the_directory_s_host_runs_it(capsys: pytest.CaptureFixture[str]) -> None:
    from vind.cli.cmd_run import _runs_directory
    from vind.config import load_config_text

    text = """\
version: 1
system: {name: two-hosts}
hosts: {robot: {address: 192.168.1.20}, base: {address: 192.168.1.10}}
directory: {endpoint: "tcp://192.168.1.10:5550"}
topology:
  sensors:
    gps: {message: Pose2D, host: robot, consumers: {ekf: measurement}}
  filters:
    ekf: {host: base}
parameters:
  sensors:
    gps: {rate_hz: 1, driver: {kind: external}, noise: {diagonal: [1.0, 1.0, 1.0]}}
  filters:
    ekf: {motion_model: cv2d, process_noise: {diagonal: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]}}
"""
    config = load_config_text(text, "two.yaml")
    assert _runs_directory(config, None, False, None)
    assert _runs_directory(config, "base", False, None)
    assert not _runs_directory(config, "robot", False, None)
    assert "joining the directory at tcp://192.168.1.10:5550" in capsys.readouterr().err
    assert not _runs_directory(config, "base", True, None)
    assert _runs_directory(config, "robot", False, "tcp://192.168.1.20:6000")
